"""The model-aware curricula (learnability, Thompson): the pass-rate posterior, the draws' distributions on both
paths (one pass over every row; observed rows plus the prior's structures), and real GRPO runs that resume
exactly and agree across ranks."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from factory import StepRecorder, grpo_config, grpo_trainer, text_dataset

import trl_curriculum.samplers as samplers
from trl_curriculum.layout import ChunkLayout
from trl_curriculum.observed_posterior import ObservedPosterior
from trl_curriculum.online import PassRatePosterior, spread_probability
from trl_curriculum.samplers import LearnabilitySampler, ThompsonSampler

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE.parent / "benchmarks"))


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


def _observe_chunks(draw, chunks, delay):
    """Draw, observe and fold chunks as the trainer does; outcomes are a function of (row, chunk) alone, some
    groups with no scored completion. Returns the chunks' rows."""
    picked = []
    for chunk in chunks:
        indices = draw.chunk_draw(0, chunk).indices
        trials = np.where((indices + chunk) % 7 == 0, 0.0, 4.0)
        successes = np.minimum(trials, (indices * 3 + chunk) % 5)
        draw.posterior.observe(chunk, chunk, indices, successes, trials)
        draw.posterior.fold(chunk - delay)
        picked.append(indices.tolist())
    return picked


@pytest.mark.parametrize("cls", [LearnabilitySampler, ThompsonSampler])
def test_the_posterior_carried_from_draw_to_draw_is_the_rebuilt_one_bit_for_bit(monkeypatch, cls):
    monkeypatch.setattr(samplers, "_FULL_PASS_ROWS", 0)  # the path large datasets take
    difficulty = np.random.default_rng(5).integers(0, 9, 400) / 8.0
    draw = sampler(cls, 400, difficulty, prompts=8, strength=8.0, decay=0.8, update_delay_steps=2)
    carried = None
    for start in range(0, 240, 40):
        _observe_chunks(draw, range(start, start + 40), delay=2)
        step = start + 40
        state = draw.posterior_at(step)
        assert carried is None or state is carried  # carried forward, not rebuilt
        carried = state
        rebuilt = ObservedPosterior(draw.posterior, state.prior, draw.row_values, step - 2)
        assert rebuilt is not state and 100 < state.rows.size < 400
        for name in ("rows", "wins", "losses", "alpha", "beta", "group_counts"):
            assert np.array_equal(getattr(state, name), getattr(rebuilt, name)), name
        assert state.values.keys() == rebuilt.values.keys() and state.values
        for name, values in state.values.items():
            assert np.array_equal(values, rebuilt.values[name]), name
        if cls is LearnabilitySampler:
            assert np.array_equal(state.prior_weight, rebuilt.prior_weight)


@pytest.mark.parametrize("cls", [LearnabilitySampler, ThompsonSampler])
def test_a_sampler_restored_mid_stream_draws_what_the_running_one_draws(monkeypatch, cls):
    # the running sampler carries its posterior forward; the restored one rebuilds it from the checkpoint
    monkeypatch.setattr(samplers, "_FULL_PASS_ROWS", 0)
    difficulty = np.random.default_rng(6).integers(0, 9, 400) / 8.0

    def make():
        return sampler(cls, 400, difficulty, prompts=8, strength=8.0, decay=0.8, update_delay_steps=2)

    running = make()
    _observe_chunks(running, range(100), delay=2)
    meta, arrays = running.state_dict()
    restored = make()
    restored.load_state_dict(json.loads(json.dumps(meta)), arrays, completed_steps=100)
    assert _observe_chunks(restored, range(100, 200), delay=2) == _observe_chunks(running, range(100, 200), delay=2)
    # a checkpoint loaded into the log itself: what was carried before is not continued, even at an equal key
    carried = running.posterior_at(200)
    running.posterior.load_state_dict(meta["posterior"], arrays, last_chunk_max=99)
    assert running.posterior_at(200) is not carried


def test_bernoulli_positions_flag_each_row_with_the_probability_asked():
    rng = np.random.default_rng(0)
    counts = np.zeros(200)
    for _ in range(5000):
        positions = samplers._bernoulli_positions(200, 0.03, rng)
        assert np.all(np.diff(positions) > 0) and (positions.size == 0 or 0 <= positions[0] <= positions[-1] < 200)
        counts[positions] += 1
    frequency = counts / 5000
    assert abs(frequency.mean() - 0.03) < 0.002 and np.all(np.abs(frequency - 0.03) < 0.015)


def _frequencies(draw_sampler, draws):
    counts = np.zeros(draw_sampler.layout.num_rows)
    for chunk in range(draws):
        counts[draw_sampler.chunk_draw(0, chunk).indices] += 1
    return counts / draws


def test_spread_probability_by_hand():
    # Beta(1, 1), G = 4: E[p^4] = 1/5, so P(spread) = 1 - 2/5; Jeffreys: E[p^4] = (1/2)(3/2)(5/2)(7/2) / 4!
    assert spread_probability(1.0, 1.0, 4) == pytest.approx(0.6)
    assert spread_probability(0.5, 0.5, 4) == pytest.approx(1 - 2 * 6.5625 / 24)
    assert spread_probability(0.5, 0.5, 1) == pytest.approx(0.0)  # one completion never has a spread
    assert spread_probability(1e6, 1.0, 8) < 1e-4  # all but certainly solved: no spread


def test_a_flat_or_absent_column_adds_no_pseudo_observations():
    posterior = PassRatePosterior(4, prior_strength=2.0)
    for difficulty in (None, np.full(4, 0.3)):
        alpha, beta = posterior.prior(difficulty)
        assert alpha.tolist() == [0.5] * 4 and beta.tolist() == [0.5] * 4  # Jeffreys' alone
    alpha, beta = posterior.prior(np.array([0.0, 0.25, 0.75, 1.0]))  # informative: n0 observations at 1 - d
    assert alpha.tolist() == [2.5, 2.0, 1.0, 0.5] and beta.tolist() == [0.5, 1.0, 2.0, 2.5]


def test_four_solved_outcomes_move_a_prompt_well_below_an_unseen_one():
    # the rule before weighted p(1 - p) of the Beta(2, 2)-plus-evidence mean: 0.19 (4 of 4 solved) vs 0.25 unseen
    draw = sampler(LearnabilitySampler, 3, np.full(3, 0.5), floor=0.01)
    draw.posterior.observe(0, 0, [0, 1], [4.0, 2.0], [4.0, 4.0])  # row 0 solved 4 of 4, row 1 2 of 4, row 2 unseen
    weight = draw.weight(*draw.full_alpha_beta(10**6))
    assert weight[0] < 0.35 * weight[2] and weight[1] > 3 * weight[2]  # before: 0.77x and 1.3x


def test_learnability_trains_the_sometimes_solved_third_like_thompson():
    # the simulated pool (never / always / sometimes solved, flat column), short: 4 seeds
    bench = pytest.importorskip("learnability_selection")
    means = {}
    for name in ("uniform", "learnability (now)", "thompson", "learnability (before: p(1-p) of the mean)"):
        means[name] = np.mean([bench.simulate(bench.arms(seed)[name], seed, "flat")[0] for seed in range(4)])
    assert means["learnability (now)"] >= 1.5 * means["uniform"]
    assert means["learnability (now)"] >= 0.9 * means["thompson"]
    assert means["learnability (before: p(1-p) of the mean)"] < 1.5 * means["uniform"]  # what this replaced


@pytest.mark.parametrize("path", ["full pass", "sparse"])
def test_learnability_draws_match_the_spread_probability_weights(monkeypatch, path):
    if path == "sparse":
        monkeypatch.setattr(samplers, "_FULL_PASS_ROWS", 0)
    difficulty = np.repeat([0.0, 0.25, 0.5, 0.75, 1.0], 8)  # p0 = 1, .75, .5, .25, 0
    draw = sampler(LearnabilitySampler, 40, difficulty, strength=1000.0, floor=0.01)
    # a few observed rows (the sparse path draws them from their posterior, the rest from the prior)
    draw.posterior.observe(0, 0, [0, 9, 17], [0.0, 400.0, 1000.0], [1000.0, 800.0, 1000.0])
    alpha, beta = draw.full_alpha_beta(10**6)
    expected = spread_probability(alpha, beta, 4) ** 3 + 0.01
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


@pytest.mark.parametrize("thinning", ["one bound for all rows", "a bound per row"])
def test_thompsons_thinned_observed_rows_are_drawn_as_often_as_by_a_full_pass(monkeypatch, thinning):
    # many observed rows with varied posteriors, and large prior groups near the target: a narrow window, so the
    # sparse path thins the observed rows (flag, propose, accept) instead of sampling each one; flagged by one
    # probability for all rows then each row's own, or by each row's own directly
    monkeypatch.setattr(samplers, "_THIN_COMMON_MAX", math.inf if thinning == "one bound for all rows" else 0.0)
    rng = np.random.default_rng(3)
    difficulty = np.repeat([0.2, 0.5, 0.8], 400)
    observed = rng.choice(difficulty.size, 300, replace=False)
    wins = rng.integers(0, 9, observed.size).astype(float)
    frequencies = []
    for rows in (1 << 30, 0):
        monkeypatch.setattr(samplers, "_FULL_PASS_ROWS", rows)
        draw = sampler(ThompsonSampler, difficulty.size, difficulty, prompts=4, strength=4.0, target=0.5)
        draw.posterior.observe(0, 0, observed, wins, np.full(observed.size, 8.0))
        picked = np.concatenate([draw.chunk_draw(0, c).indices for c in range(4000)])
        counts = np.bincount(picked, minlength=difficulty.size)
        by_outcome = [counts[observed[wins == w]].sum() / picked.size for w in range(9)]
        frequencies.append((np.isin(picked, observed).mean(), by_outcome))
    (dense_share, dense_by), (sparse_share, sparse_by) = frequencies
    assert 0.05 < dense_share < 0.95  # both kinds of rows compete
    assert abs(dense_share - sparse_share) < 0.02
    np.testing.assert_allclose(dense_by, sparse_by, atol=0.015)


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


def test_the_posterior_learns_which_prompts_are_solved_in_a_real_run(tmp_path, monkeypatch):
    def solved_if_even(completions, row_id, **kwargs):
        return [float(r % 2 == 0) for r in row_id]

    builds = []  # the trainer observes and folds between draws the way the carried posterior keeps up with
    original = ObservedPosterior.__init__
    monkeypatch.setattr(ObservedPosterior, "__init__", lambda self, *a: builds.append(a[-1]) or original(self, *a))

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
    assert len(builds) == 1, builds  # built at the first draw, then carried through all 12 steps
    assert trainer.curriculum_sampler.posterior_at(11).key == trainer.curriculum_sampler.posterior.through_key(
        11 - trainer.curriculum_sampler.update_delay_steps
    )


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
        ({"curriculum_prior_strength": -1.0}, r"curriculum_prior_strength must be a finite number in \[0, 1e6\]"),
        ({"curriculum_prior_strength": 1e308}, r"curriculum_prior_strength must be a finite number in \[0, 1e6\]"),
        ({"curriculum_learnability_sharpness": 0.0}, "curriculum_learnability_sharpness must be a finite number > 0"),
        ({"curriculum_success_threshold": 5.0}, r"outside \(low, high\].*every completion would count as failed"),
        ({"curriculum_success_threshold": -5.0}, r"outside \(low, high\].*every completion would count as solved"),
        ({"curriculum_posterior_decay": 0.0}, r"curriculum_posterior_decay must be a finite number in \(0, 1\]"),
        ({"curriculum_learnability_floor": 0.0}, "curriculum_learnability_floor must be a finite number > 0"),
        ({"curriculum_target_pass_rate": 1.0}, r"curriculum_target_pass_rate must be a finite number in \(0, 1\)"),
        ({"curriculum_success_threshold": float("nan")}, "curriculum_success_threshold must be a finite number"),
    ],
)
def test_bad_settings_are_refused_before_the_first_step(tmp_path, overrides, message):
    with pytest.raises(ValueError, match=message):
        grpo_config(tmp_path, curriculum="thompson", **overrides)


def test_no_difficulty_column_gives_jeffreys_prior_and_a_misspelled_one_is_an_error(tmp_path):
    no_column = text_dataset(20).remove_columns("difficulty")
    trainer = grpo_trainer(tmp_path, dataset=no_column, curriculum="thompson", max_steps=2, difficulty_column="none")
    trainer.train()
    alpha, beta = trainer.curriculum_sampler.prior_index(0).alpha0, trainer.curriculum_sampler.prior_index(0).beta0
    assert np.all(alpha == 0.5) and np.all(beta == 0.5)
    for curriculum in ("thompson", "learnability", "uniform", "gaussian"):  # unless told there is none: an error
        with pytest.raises(ValueError, match="no 'dificulty' column"):
            grpo_trainer(tmp_path, curriculum=curriculum, difficulty_column="dificulty")
    with pytest.raises(ValueError, match="draws by difficulty, but difficulty_column is none"):
        grpo_trainer(tmp_path, curriculum="gaussian", difficulty_column="none")


def test_a_pass_rate_column_is_read_raw_and_counts_as_its_samples(tmp_path, caplog):
    from trl_curriculum.difficulty.progress import with_difficulty
    from trl_curriculum.scales import pass_rate_feature

    values = [1.0] * 14 + [0.5] * 4 + [0.0] * 2  # most never solved: the rank scale would squash them together
    dataset = with_difficulty(text_dataset(20), "difficulty", values, pass_rate_feature(8))
    trainer = grpo_trainer(tmp_path, dataset=dataset, curriculum="thompson", max_steps=1)
    sampler = trainer.curriculum_sampler
    assert sampler.difficulty_scale == "raw" and sampler.posterior.prior_strength == 8.0
    alpha, beta = sampler.prior_index(0).alpha0, sampler.prior_index(0).beta0
    assert alpha[0] == 0.5 and beta[0] == 8.5  # never solved in 8 samples: Jeffreys + 8 failures
    gaussian = grpo_trainer(tmp_path, dataset=dataset, curriculum="gaussian", max_steps=1)
    assert gaussian.curriculum_sampler.difficulty_scale == "raw"
    with caplog.at_level("WARNING"):
        ranked = grpo_trainer(
            tmp_path, dataset=dataset, curriculum="gaussian", max_steps=1, curriculum_difficulty_scale="rank"
        )
    assert ranked.curriculum_sampler.difficulty_scale == "rank" and "is a pass rate" in caplog.text
    caplog.clear()
    with caplog.at_level("WARNING"):
        grpo_trainer(tmp_path, curriculum="thompson", max_steps=1)  # an untagged column on the rank scale
    assert "curriculum_difficulty_scale raw" in caplog.text


@pytest.mark.parametrize(
    "curriculum, setting, value",
    [
        ("thompson", "curriculum_target_pass_rate", 0.3),
        ("learnability", "curriculum_learnability_floor", 0.05),
        ("learnability", "curriculum_learnability_sharpness", 1.0),
        ("thompson", "curriculum_reward_range", [0.0, 2.0]),
        ("gaussian", "curriculum_sigma", 0.2),
        ("gaussian", "curriculum_mu0", 0.1),
        ("gaussian", "curriculum_schedule", "cosine"),
    ],
)
def test_resume_refuses_every_changed_setting_naming_both_values(tmp_path, curriculum, setting, value):
    settings = dict(curriculum=curriculum, max_steps=2, save_strategy="steps", save_steps=2)
    grpo_trainer(tmp_path / "a", dataset=text_dataset(12), **settings).train()
    changed = grpo_trainer(tmp_path / "b", dataset=text_dataset(12), **{**settings, "max_steps": 4, setting: value})
    with pytest.raises(ValueError, match="has .*=.* but this run has"):
        changed.train(resume_from_checkpoint=str(tmp_path / "a" / "checkpoint-2"))


def _damage(checkpoint, field=None, value=None, json_edit=None):
    path = checkpoint / "curriculum_state.npz"
    with np.load(path) as stored:
        arrays = {name: stored[name] for name in stored.files}
    if field is not None:
        arrays[field] = value(arrays[field])
    np.savez(path, **arrays)
    if json_edit is not None:
        meta = json.loads((checkpoint / "curriculum_state.json").read_text())
        json_edit(meta)
        (checkpoint / "curriculum_state.json").write_text(json.dumps(meta))


@pytest.mark.parametrize(
    "damage, message",
    [
        (
            dict(field="posterior_indices_0", value=lambda a: np.where(np.arange(a.size) == 0, -1, a)),
            "posterior_indices_0",
        ),
        (dict(field="posterior_wins_0", value=lambda a: np.full_like(a, np.nan)), "posterior_wins_0"),
        (dict(field="timeline_0", value=lambda a: np.full_like(a, np.nan)), "timeline_0"),
        (dict(json_edit=lambda m: m["posterior"].update(last_chunk=99)), "last_chunk"),
        (dict(json_edit=lambda m: m["posterior"].pop("folded")), "'folded' is missing"),
    ],
)
def test_a_damaged_checkpoint_state_names_the_file_and_field(tmp_path, damage, message):
    settings = dict(curriculum="thompson", max_steps=3, save_strategy="steps", save_steps=3)
    grpo_trainer(tmp_path / "a", dataset=text_dataset(12), **settings).train()
    checkpoint = tmp_path / "a" / "checkpoint-3"
    _damage(checkpoint, **damage)
    resumed = grpo_trainer(tmp_path / "b", dataset=text_dataset(12), **{**settings, "max_steps": 6})
    with pytest.raises(
        ValueError, match=f"checkpoint-3 \\(curriculum_state.json / curriculum_state.npz\\): .*{message}"
    ):
        resumed.train(resume_from_checkpoint=str(checkpoint))


@pytest.mark.parametrize("name", ["curriculum_state.json", "curriculum_state.npz"])
def test_a_torn_checkpoint_file_is_named(tmp_path, name):
    settings = dict(curriculum="learnability", max_steps=2, save_strategy="steps", save_steps=2)
    grpo_trainer(tmp_path / "a", dataset=text_dataset(12), **settings).train()
    path = tmp_path / "a" / "checkpoint-2" / name
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])
    resumed = grpo_trainer(tmp_path / "b", dataset=text_dataset(12), **{**settings, "max_steps": 4})
    with pytest.raises(ValueError, match=f"{name} cannot be read"):
        resumed.train(resume_from_checkpoint=str(tmp_path / "a" / "checkpoint-2"))
