"""The model-aware curricula (learnability, Thompson): the pass-rate posterior, the draws' distributions on both
paths (one pass over every row; observed rows plus the prior's structures), and real GRPO runs that resume
exactly and agree across ranks."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from factory import StepRecorder, grpo_config, grpo_trainer, text_dataset

import trl_curriculum.samplers as samplers
from trl_curriculum.layout import ChunkLayout
from trl_curriculum.online import PassRatePosterior
from trl_curriculum.samplers import LearnabilitySampler, ThompsonSampler

HERE = Path(__file__).parent


def layout(rows, prompts=1):
    return ChunkLayout(
        num_rows=rows, prompts_per_chunk=prompts, num_generations=4, repeat_count=1, gradient_accumulation_steps=1
    )


def sampler(cls, rows, difficulty=None, prompts=1, strength=2.0, decay=1.0, **kwargs):
    posterior = PassRatePosterior(rows, prior_strength=strength, decay=decay)
    return cls(
        layout(rows, prompts), difficulty, posterior=posterior, difficulty_scale="raw", total_steps=10**6, **kwargs
    )


def test_the_posterior_converges_to_each_prompts_true_pass_rate():
    rng = np.random.default_rng(0)
    true = np.linspace(0.05, 0.95, 10)
    posterior = PassRatePosterior(10, prior_strength=2.0, decay=1.0)
    for step in range(400):
        wins = rng.random((10, 8)) < true[:, None]  # 8 completions of every prompt, binary reward
        successes, trials = posterior.outcomes(wins.astype(float), wins.astype(float))
        posterior.observe(step, step, np.arange(10), successes, trials)
    rows, s, f = posterior.evidence_through(10**6)
    alpha0, beta0 = posterior.prior(None)
    mean = (alpha0[rows] + s) / (alpha0[rows] + beta0[rows] + s + f)
    np.testing.assert_allclose(mean, true, atol=0.02)


def test_outcomes_fractional_by_default_or_thresholded_and_none_is_not_a_trial():
    normalised = np.array([[1.0, 0.5, np.nan, 0.0]])
    raw = normalised * 3
    fractional = PassRatePosterior(1).outcomes(normalised, raw)
    assert fractional[0].tolist() == [1.5] and fractional[1].tolist() == [3.0]
    thresholded = PassRatePosterior(1, success_threshold=1.5).outcomes(normalised, raw)
    assert thresholded[0].tolist() == [2.0] and thresholded[1].tolist() == [3.0]


def test_decay_forgets_earlier_outcomes_each_time_a_prompt_is_seen_again():
    posterior = PassRatePosterior(3, decay=0.5)
    posterior.observe(0, 0, [1], [4.0], [4.0])
    posterior.observe(1, 1, [1], [0.0], [4.0])
    rows, s, f = posterior.evidence_through(5)
    assert rows.tolist() == [1] and s.tolist() == [2.0] and f.tolist() == [4.0]
    assert posterior.through_key(0) == 1 and posterior.through_key(5) == 2


def _frequencies(draw_sampler, draws):
    counts = np.zeros(draw_sampler.layout.num_rows)
    for chunk in range(draws):
        counts[draw_sampler.chunk_draw(0, chunk).indices] += 1
    return counts / draws


@pytest.mark.parametrize("path", ["full pass", "sparse"])
def test_learnability_draws_match_p_times_one_minus_p_plus_floor(monkeypatch, path):
    if path == "sparse":
        monkeypatch.setattr(samplers, "_FULL_PASS_ROWS", 0)
    difficulty = np.repeat([0.0, 0.25, 0.5, 0.75, 1.0], 8)  # p0 = 1, .75, .5, .25, 0
    draw = sampler(LearnabilitySampler, 40, difficulty, strength=1000.0, floor=0.01)
    # a few observed rows (the sparse path draws them from their posterior, the rest from the prior)
    draw.posterior.observe(0, 0, [0, 9, 17], [0.0, 400.0, 1000.0], [1000.0, 800.0, 1000.0])
    alpha, beta = draw.full_alpha_beta(10**6)
    p = alpha / (alpha + beta)
    expected = p * (1 - p) + 0.01
    expected /= expected.sum()
    n = 20000
    got = _frequencies(draw, n)
    sigma = np.sqrt(expected * (1 - expected) / n)
    assert np.all(np.abs(got - expected) < 5 * sigma + 1e-4), np.c_[got, expected][:10]
    assert got[0] > 10 * got[1]  # solved by its prior, unsolved when observed: p ~ 0.5 now, and drawn for it


@pytest.mark.parametrize("path", ["full pass", "sparse"])
def test_thompson_picks_prompts_near_the_target(monkeypatch, path):
    if path == "sparse":
        monkeypatch.setattr(samplers, "_FULL_PASS_ROWS", 0)
    difficulty = np.repeat(np.linspace(0, 1, 9), 50)
    draw = sampler(ThompsonSampler, difficulty.size, difficulty, prompts=8, strength=30.0, target=0.5)
    picked = np.concatenate([draw.chunk_draw(0, c).indices for c in range(400)])
    p0 = 1 - difficulty[picked]
    assert abs(p0.mean() - 0.5) < 0.02 and np.mean(np.abs(p0 - 0.5) <= 0.125) > 0.8
    assert len(set(draw.chunk_draw(0, 0).indices.tolist())) == 8  # distinct


def test_thompsons_two_paths_draw_the_same_distribution(monkeypatch):
    difficulty = np.repeat([0.1, 0.4, 0.6, 0.9], 100)
    dense = sampler(ThompsonSampler, 400, difficulty, prompts=4, strength=6.0, target=0.3)
    sparse = sampler(ThompsonSampler, 400, difficulty, prompts=4, strength=6.0, target=0.3)
    histograms = []
    for draw, rows in ((dense, 1 << 30), (sparse, 0)):
        draw.posterior.observe(0, 0, [0, 150, 399], [3.0, 0.0, 8.0], [8.0, 8.0, 8.0])
        monkeypatch.setattr(samplers, "_FULL_PASS_ROWS", rows)
        picked = np.concatenate([draw.chunk_draw(0, c).indices for c in range(3000)])
        groups = np.searchsorted([100, 200, 300], picked, side="right")
        histograms.append(np.bincount(groups, minlength=4) / picked.size)
        histograms.append(np.mean(np.isin(picked, [0, 150, 399])))  # the observed rows, drawn as often
    np.testing.assert_allclose(histograms[0], histograms[2], atol=0.02)
    assert abs(histograms[1] - histograms[3]) < 0.01


@pytest.mark.parametrize("curriculum", ["learnability", "thompson"])
def test_resume_mid_run_continues_the_exact_stream(tmp_path, curriculum):
    def row_reward(completions, row_id, **kwargs):
        return [float(r % 3 == 0) + 0.01 * (len(c) % 2) for r, c in zip(row_id, completions)]

    class Recorder(StepRecorder):
        def __call__(self, completions, row_id, trainer_state, **kwargs):
            super().__call__(completions, row_id=row_id, trainer_state=trainer_state)
            return row_reward(completions, row_id)

    settings = dict(curriculum=curriculum, max_steps=12, save_strategy="steps", save_steps=6)
    full = Recorder()
    uninterrupted = grpo_trainer(tmp_path / "full", dataset=text_dataset(12), reward_funcs=full, **settings)
    uninterrupted.train()
    assert (tmp_path / "full" / "checkpoint-6" / "curriculum_state.npz").exists()
    resumed_recorder = Recorder()
    resumed = grpo_trainer(tmp_path / "resumed", dataset=text_dataset(12), reward_funcs=resumed_recorder, **settings)
    resumed.train(resume_from_checkpoint=str(tmp_path / "full" / "checkpoint-6"))
    tail = {s: rows for s, rows in full.rows_by_step().items() if s >= 6}
    assert resumed_recorder.rows_by_step() == tail and len(tail) == 6
    for a, b in zip(
        resumed.curriculum_sampler.posterior.evidence_through(99),
        uninterrupted.curriculum_sampler.posterior.evidence_through(99),
    ):
        np.testing.assert_allclose(a, b)
    logged = [h for h in uninterrupted.state.log_history if "loss" in h]
    assert all(0 <= h["curriculum/pass_rate_mean"] <= 1 and h["curriculum/pass_rate_std"] > 0 for h in logged)


def test_the_posterior_learns_which_prompts_are_solved_in_a_real_run(tmp_path):
    def solved_if_even(completions, row_id, **kwargs):
        return [float(r % 2 == 0) for r in row_id]

    trainer = grpo_trainer(
        tmp_path,
        dataset=text_dataset(12),
        reward_funcs=solved_if_even,
        curriculum="learnability",
        max_steps=12,
        curriculum_prior_strength=0.0,
    )
    trainer.train()
    rows, wins, losses = trainer.curriculum_sampler.posterior.evidence_through(99)
    assert rows.size > 4
    assert np.all(losses[rows % 2 == 0] == 0) and np.all(wins[rows % 2 == 1] == 0)


@pytest.mark.parametrize("curriculum", ["learnability", "thompson"])
def test_two_processes_keep_identical_posteriors_and_draws(tmp_path, curriculum):
    env = {**os.environ, "PYTHONPATH": str(HERE) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    port = "29535" if curriculum == "learnability" else "29536"
    command = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--nproc_per_node",
        "2",
        "--master_port",
        port,
        str(HERE / "distributed_pass_rate_worker.py"),
        str(tmp_path),
        curriculum,
    ]
    result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    ranks = [json.loads((tmp_path / f"rank{r}.json").read_text()) for r in (0, 1)]
    assert ranks[0]["world_size"] == 2 and ranks[0]["evidence"][0]
    assert ranks[0]["evidence"] == ranks[1]["evidence"] and ranks[0]["draws"] == ranks[1]["draws"]


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"curriculum_prior_strength": -1.0}, "curriculum_prior_strength must be a finite number >= 0"),
        ({"curriculum_posterior_decay": 0.0}, r"curriculum_posterior_decay must be a finite number in \(0, 1\]"),
        ({"curriculum_learnability_floor": 0.0}, "curriculum_learnability_floor must be a finite number > 0"),
        ({"curriculum_target_pass_rate": 1.0}, r"curriculum_target_pass_rate must be a finite number in \(0, 1\)"),
        ({"curriculum_success_threshold": float("nan")}, "curriculum_success_threshold must be a finite number"),
    ],
)
def test_bad_settings_are_refused_before_the_first_step(tmp_path, overrides, message):
    with pytest.raises(ValueError, match=message):
        grpo_config(tmp_path, curriculum="thompson", **overrides)


def test_no_difficulty_column_gives_a_flat_prior(tmp_path):
    trainer = grpo_trainer(
        tmp_path, dataset=text_dataset(20).remove_columns("difficulty"), curriculum="thompson", max_steps=2
    )
    trainer.train()
    alpha, beta = trainer.curriculum_sampler.posterior.prior(None)
    assert np.all(alpha == 1) and np.all(beta == 1)
