"""The model-aware curricula (learnability, Thompson): the draws' distributions on both paths (one pass over every
row; the rows with evidence plus the belief's groups), what they select when the model moves (the simulation), and
real GRPO runs that resume exactly and agree across ranks."""

import functools
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import two_processes
from factory import StepRecorder, grpo_config, grpo_trainer, text_dataset

import trl_curriculum.model_aware as model_aware
from trl_curriculum.belief import PassRateBelief, prior_groups
from trl_curriculum.beta import spread_probability
from trl_curriculum.layout import ChunkLayout
from trl_curriculum.model_aware import LearnabilitySampler, ThompsonSampler

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE.parent / "benchmarks"))


def sampler(cls, rows, difficulty=None, prompts=1, strength=2.0, **kwargs):
    """A model-aware sampler whose belief keeps everything (no fading, no peers) unless told otherwise: the draws'
    distributions are what these tests check, against the belief they draw from."""
    names = ("half_life_steps", "column_half_life_steps", "peer_strength", "decay")
    settings = {key: kwargs.pop(key) for key in names if key in kwargs}
    kept = {"half_life_steps": None, "column_half_life_steps": None, "peer_strength": 0.0, "decay": 1.0}
    belief = PassRateBelief(rows, prior_strength=strength, **{**kept, **settings})
    layout = ChunkLayout(rows, prompts, 4, 1, 1)
    return cls(layout, difficulty, belief=belief, difficulty_scale="raw", total_steps=10**6, **kwargs)


def _frequencies(draw_sampler, draws):
    counts = np.zeros(draw_sampler.layout.num_rows)
    for chunk in range(draws):
        counts[draw_sampler.chunk_draw(0, chunk).indices] += 1
    return counts / draws


def test_four_solved_outcomes_move_a_prompt_well_below_an_unseen_one():
    draw = sampler(LearnabilitySampler, 3, np.full(3, 0.5), floor=0.01)
    draw.belief.observe(0, 0, [0, 1], [4.0, 2.0], [4.0, 4.0])  # row 0 solved 4 of 4, row 1 2 of 4, row 2 unseen
    weight = draw.weight(*draw.full_alpha_beta(10**6)) - draw.floor  # above the floor every prompt shares
    assert weight[0] < 0.1 * weight[2] and weight[1] > 10 * weight[2]


@pytest.mark.parametrize("path", ["full pass", "sparse"])
def test_learnability_draws_match_the_spread_probability_weights(monkeypatch, path):
    if path == "sparse":
        monkeypatch.setattr(model_aware, "_FULL_PASS_ROWS", 0)
    difficulty = np.repeat([0.0, 0.25, 0.5, 0.75, 1.0], 8)  # p0 = 1, .75, .5, .25, 0
    draw = sampler(LearnabilitySampler, 40, difficulty, strength=1000.0, floor=0.01, peer_strength=4.0)
    # a few rows with evidence (the sparse path draws them from their belief, the rest by group)
    draw.belief.observe(0, 0, [0, 9, 17], [0.0, 400.0, 1000.0], [1000.0, 800.0, 1000.0])
    alpha, beta = draw.full_alpha_beta(10**6)
    expected = spread_probability(alpha, beta, 4) ** draw.sharpness + 0.01
    expected /= expected.sum()
    n = 20000
    got = _frequencies(draw, n)
    sigma = np.sqrt(expected * (1 - expected) / n)
    assert np.all(np.abs(got - expected) < 5 * sigma + 1e-4), np.c_[got, expected][:10]
    assert got[0] > 10 * got[1]  # solved by its column, unsolved when observed: p ~ 0.5 now, and drawn for it


@pytest.mark.parametrize("path", ["full pass", "sparse"])
def test_thompson_picks_prompts_near_the_target(monkeypatch, path):
    if path == "sparse":
        monkeypatch.setattr(model_aware, "_FULL_PASS_ROWS", 0)
    difficulty = np.repeat(np.linspace(0, 1, 9), 50)
    draw = sampler(ThompsonSampler, difficulty.size, difficulty, prompts=8, strength=30.0, target=0.5)
    picked = np.concatenate([draw.chunk_draw(0, c).indices for c in range(400)])
    p0 = 1 - difficulty[picked]
    assert abs(p0.mean() - 0.5) < 0.02 and np.mean(np.abs(p0 - 0.5) <= 0.125) > 0.8
    assert len(set(draw.chunk_draw(0, 0).indices.tolist())) == 8  # distinct


@pytest.mark.parametrize("target, strength", [(0.3, 6.0), (0.5, 200.0)])
def test_thompsons_two_paths_draw_the_same_distribution(monkeypatch, target, strength):
    # groups of rows without evidence (drawn by windows of counts on the sparse path) against rows with evidence;
    # a strong column makes the windows narrow (many bisections), a weak one wide
    rng = np.random.default_rng(3)
    difficulty = np.repeat([0.1, 0.4, 0.6, 0.9], 300)
    observed = rng.choice(difficulty.size, 200, replace=False)
    wins = rng.integers(0, 9, observed.size).astype(float)
    histograms = []
    for rows in (1 << 30, 0):
        monkeypatch.setattr(model_aware, "_FULL_PASS_ROWS", rows)
        draw = sampler(ThompsonSampler, 1200, difficulty, prompts=4, strength=strength, target=target)
        draw.belief.observe(0, 0, observed, wins, np.full(observed.size, 8.0))
        picked = np.concatenate([draw.chunk_draw(0, c).indices for c in range(3000)])
        assert all(len(set(draw.chunk_draw(0, c).indices.tolist())) == 4 for c in range(50))
        groups = np.searchsorted([300, 600, 900], picked, side="right")
        seen = np.isin(picked, observed)
        histograms.append(
            (
                np.bincount(groups[~seen], minlength=4) / picked.size,
                [seen[np.isin(picked, observed[wins == w])].sum() / picked.size for w in range(9)],
            )
        )
    (dense_groups, dense_by), (sparse_groups, sparse_by) = histograms
    np.testing.assert_allclose(dense_groups, sparse_groups, atol=0.02)
    np.testing.assert_allclose(dense_by, sparse_by, atol=0.015)


def test_thompsons_two_paths_agree_where_its_windows_are_narrow(monkeypatch):
    # 20,000 rows: the sparse path's windows are narrow against every level's belief, so it counts and samples
    # them by quadrature and rejection (no incomplete beta function), against the pass over every row
    rng = np.random.default_rng(4)
    difficulty = np.repeat([0.1, 0.4, 0.6, 0.9], 5000)
    observed = rng.choice(difficulty.size, 2000, replace=False)  # a tenth: they compete for the window
    wins = rng.integers(0, 9, observed.size).astype(float)
    narrow = []
    decide = model_aware.Window._narrowness  # (mask, any) per radius asked
    monkeypatch.setattr(
        model_aware.Window, "_narrowness", lambda self, r: narrow.append(decide(self, r)[0].all()) or decide(self, r)
    )
    histograms = []
    for rows in (1 << 30, 0):
        monkeypatch.setattr(model_aware, "_FULL_PASS_ROWS", rows)
        draw = sampler(ThompsonSampler, difficulty.size, difficulty, prompts=4, strength=6.0, target=0.3)
        draw.belief.observe(0, 0, observed, wins, np.full(observed.size, 8.0))
        picked = np.concatenate([draw.chunk_draw(0, c).indices for c in range(4000)])
        seen = np.isin(picked, observed)
        histograms.append(
            (
                np.bincount(picked[~seen] // 5000, minlength=4) / picked.size,
                [seen[np.isin(picked, observed[wins == w])].sum() / picked.size for w in range(9)],
                seen.mean(),
            )
        )
    assert narrow and np.mean(narrow) > 0.99  # nearly every window of the sparse draws was narrow
    (dense_groups, dense_by, dense_seen), (sparse_groups, sparse_by, sparse_seen) = histograms
    np.testing.assert_allclose(dense_groups, sparse_groups, atol=0.02)
    np.testing.assert_allclose(dense_by, sparse_by, atol=0.015)
    assert abs(dense_seen - sparse_seen) < 0.012  # 3.3 standard errors of the difference over 16,000 picks each


def test_the_sparse_thompson_draw_widens_past_groups_far_from_the_target(monkeypatch):
    # every row far from the target and no evidence: the first window is empty, it widens until k rows are in it
    monkeypatch.setattr(model_aware, "_FULL_PASS_ROWS", 0)
    draw = sampler(
        ThompsonSampler, 5000, np.full(5000, 0.99) + np.r_[np.zeros(4999), 0.01], prompts=8, strength=500.0, target=0.5
    )
    picked = draw.chunk_draw(0, 0).indices
    assert len(set(picked.tolist())) == 8


def sampled_rows(monkeypatch):
    """The number of free rows whose pass rates the sparse Thompson draw samples, call by call."""
    counts = []
    sample = model_aware.Window.sample
    monkeypatch.setattr(
        model_aware.Window, "sample", lambda self, which, *a: counts.append(which.size) or sample(self, which, *a)
    )
    return counts


def test_rows_piled_far_from_the_target_are_not_all_sampled(monkeypatch):
    # a 0/1 column worth 100 observations, and a level learnt alike (its peers put every unseen row near 1): 64
    # narrowing steps of 1/64 left 37% of the band, and the draw sampled every row
    monkeypatch.setattr(model_aware, "_FULL_PASS_ROWS", 0)
    counts = sampled_rows(monkeypatch)
    rows = 20_000
    binary = sampler(ThompsonSampler, rows, np.r_[np.zeros(rows // 2), np.ones(rows // 2)], prompts=8, strength=100.0)
    assert len(set(binary.chunk_draw(0, 0).indices.tolist())) == 8
    assert sum(counts) <= model_aware._WINDOW_ROWS  # centre and ring together: at most the window's limit
    counts.clear()
    learnt = sampler(ThompsonSampler, rows, prompts=40, strength=0.0, peer_strength=8.0)
    seen = np.arange(0, rows, 100)
    learnt.belief.observe(0, 0, seen, np.full(seen.size, 8.0), np.full(seen.size, 8.0))
    picked = np.concatenate([learnt.chunk_draw(0, chunk).indices for chunk in range(1, 51)])
    assert sum(counts) <= 50 * 2 * 40  # at most 2k rows a chunk (k = 40 > 32), centre and ring together
    # every unseen row ties at a pass rate of ~1: a uniform choice among them, not the same rows chunk after chunk
    assert np.isin(picked, seen).mean() < 0.05 and np.unique(picked).size > 0.9 * picked.size


def test_thompsons_two_paths_agree_on_rows_piled_far_from_the_target(monkeypatch):
    # rows near 0 and 1 (strong column levels at 0.02 and 0.98 beside 0 and 1), where the sparse path narrows far,
    # against the pass over every row
    difficulty = np.repeat([0.0, 0.02, 0.98, 1.0], 300)
    observed = np.arange(0, difficulty.size, 7)
    wins = np.where(difficulty[observed] < 0.5, 8.0, 0.0)
    shares = []
    for rows in (1 << 30, 0):
        monkeypatch.setattr(model_aware, "_FULL_PASS_ROWS", rows)
        draw = sampler(ThompsonSampler, difficulty.size, difficulty, prompts=4, strength=100.0)
        draw.belief.observe(0, 0, observed, wins, np.full(observed.size, 8.0))
        picked = np.concatenate([draw.chunk_draw(0, c).indices for c in range(1500)])
        shares.append(np.bincount(picked // 300, minlength=4) / picked.size)
    np.testing.assert_allclose(shares[0], shares[1], atol=0.035)  # ~4 standard errors of 6,000 picks


@pytest.mark.parametrize("cls", [LearnabilitySampler, ThompsonSampler])
def test_a_sampler_restored_mid_stream_draws_what_the_running_one_draws(monkeypatch, cls):
    monkeypatch.setattr(model_aware, "_FULL_PASS_ROWS", 0)
    difficulty = np.random.default_rng(6).integers(0, 9, 400) / 8.0

    def make():
        return sampler(
            cls, 400, difficulty, prompts=8, strength=8.0, half_life_steps=4.0, peer_strength=8.0, update_delay_steps=2
        )

    def run(draw, chunks):
        picked = []
        for chunk in chunks:
            indices = draw.chunk_draw(0, chunk).indices
            trials = np.where((indices + chunk) % 7 == 0, 0.0, 4.0)
            draw.belief.observe(chunk, chunk, indices, np.minimum(trials, (indices * 3 + chunk) % 5), trials)
            draw.belief.fold(chunk - 2)
            picked.append(indices.tolist())
        return picked

    running = make()
    run(running, range(100))
    meta, arrays = running.state_dict()
    restored = make()
    restored.load_state_dict(json.loads(json.dumps(meta)), arrays, completed_steps=100)
    assert run(restored, range(100, 200)) == run(running, range(100, 200))


def test_the_defaults_follow_a_moving_model_where_the_previous_rule_does_not():
    # the simulation's "answer mode" scenario (the untrained real model's dynamics): the step-0 column underrates
    # every prompt; the previous rule keeps re-drawing prompts it has seen solved
    sim = pytest.importorskip("selection_simulation")
    results = sim.run(
        lambda seed: sim.moving(seed, "small", 8, answer_mode=10.0),
        seeds=4,
        grid=False,
        only={"uniform", "learnability", "learnability-previous-rule", "thompson", "thompson-previous-rule"},
    )
    uniform = results["uniform"]
    for kind in ("learnability", "thompson"):
        new, old = results[kind], results[f"{kind}-previous-rule"]
        assert new["signal"].mean() > 1.05 * uniform["signal"].mean()
        assert new["signal"].mean() > old["signal"].mean()
        assert new["zero_spread"].mean() < uniform["zero_spread"].mean()
        assert new["repicked_solved"].mean() < 0.6 * old["repicked_solved"].mean()


def test_the_default_per_visit_decay_stops_old_groups_keeping_a_solved_prompt_learnable():
    # with decay 1 (the earlier default) an earlier failed or split group keeps a prompt that is now solved
    # looking learnable: more re-picks of prompts whose last group was all correct, and learnability selects worse
    sim = pytest.importorskip("selection_simulation")
    arms = {"learnability", "learnability decay 1.0", "thompson", "thompson decay 1.0"}
    for answer_mode, column_samples in ((None, 4), (10.0, 8)):
        scenario = functools.partial(sim.moving, size="small", column_samples=column_samples, answer_mode=answer_mode)
        results = sim.run(scenario, seeds=4, grid=True, only=arms)
        assert results["learnability"]["signal"].mean() > results["learnability decay 1.0"]["signal"].mean()
        for kind in ("learnability", "thompson"):
            new, old = results[kind]["repicked_solved"].mean(), results[f"{kind} decay 1.0"]["repicked_solved"].mean()
            assert new < 0.8 * old


@pytest.mark.parametrize("curriculum", ["learnability", "thompson"])
def test_resume_mid_run_continues_the_exact_stream(tmp_path, curriculum):
    def row_reward(completions, row_id, **kwargs):
        return [float(r % 3 == 0) + 0.01 * (len(c) % 2) for r, c in zip(row_id, completions)]

    class Recorder(StepRecorder):
        def __call__(self, completions, row_id, trainer_state, **kwargs):
            super().__call__(completions, row_id=row_id, trainer_state=trainer_state)
            return row_reward(completions, row_id)

    settings = dict(
        curriculum=curriculum, max_steps=12, save_strategy="steps", save_steps=6, curriculum_half_life_steps=3.0
    )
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
        resumed.curriculum_sampler.belief.evidence_through(99),
        uninterrupted.curriculum_sampler.belief.evidence_through(99),
    ):
        np.testing.assert_allclose(a, b)
    logged = [h for h in uninterrupted.state.log_history if "loss" in h]
    assert all(0 <= h["curriculum/pass_rate_mean"] <= 1 and h["curriculum/pass_rate_std"] > 0 for h in logged)


def test_the_belief_learns_which_prompts_are_solved_in_a_real_run(tmp_path):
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
    rows, wins, losses = trainer.curriculum_sampler.belief.evidence_through(99)
    assert rows.size > 4
    assert np.all(losses[rows % 2 == 0] == 0) and np.all(wins[rows % 2 == 1] == 0)


def test_two_processes_keep_identical_beliefs_and_draws(tmp_path):
    curricula = ("learnability", "thompson")
    ranks = two_processes.launch("distributed_pass_rate_worker.py", tmp_path, *curricula, port=29535)
    for curriculum in curricula:
        first, second = ranks[0][curriculum], ranks[1][curriculum]
        assert first["world_size"] == 2 and first["evidence"][0], curriculum
        assert first["evidence"] == second["evidence"] and first["draws"] == second["draws"], curriculum
    assert ranks[0]["learnability"]["draws"] != ranks[0]["thompson"]["draws"]  # two curricula, not one twice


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
        ({"curriculum_half_life_steps": -2.0}, "curriculum_half_life_steps must be a finite number > 0"),
        ({"curriculum_peer_strength": float("inf")}, r"curriculum_peer_strength must be a finite number that is 0"),
        # peers that tell anything are worth at least 1 (Jeffreys' mass): a cap below it would cap nothing
        ({"curriculum_peer_strength": 0.5}, r"0 \(no pooling\) or in \[1, 1e6\].*got 0.5"),
        ({"curriculum_peer_bandwidth": -0.1}, "curriculum_peer_bandwidth must be a finite number >= 0"),
    ],
)
def test_bad_settings_are_refused_before_the_first_step(tmp_path, overrides, message):
    with pytest.raises(ValueError, match=message):
        grpo_config(tmp_path, curriculum="thompson", **overrides)


def test_no_difficulty_column_pools_the_whole_pool_and_a_misspelled_one_is_an_error(tmp_path):
    no_column = text_dataset(20).remove_columns("difficulty")
    trainer = grpo_trainer(tmp_path, dataset=no_column, curriculum="thompson", max_steps=2, difficulty_column="none")
    trainer.train()
    groups = trainer.curriculum_sampler.groups_at(0)
    assert groups.level.size == 1 and not groups.informative  # one group: every prompt every other's peer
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
    sampler_ = trainer.curriculum_sampler
    assert sampler_.difficulty_scale == "raw" and sampler_.belief.prior_strength == 8.0
    alpha, beta = sampler_.belief.at(0, sampler_.groups_at(0)).full()
    assert alpha[0] == 0.5 and beta[0] == 8.5  # never solved in 8 samples: Jeffreys + 8 failures, at step 0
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
        ("thompson", "curriculum_half_life_steps", 3.0),
        ("learnability", "curriculum_peer_strength", 1.0),
        ("learnability", "curriculum_peer_bandwidth", 0.3),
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
        (dict(field="belief_indices_0", value=lambda a: np.where(np.arange(a.size) == 0, -1, a)), "belief_indices_0"),
        (dict(field="belief_wins_0", value=lambda a: np.full_like(a, np.nan)), "belief_wins_0"),
        (dict(field="belief_wins_0", value=lambda a: a + 100.0), r"successes must lie in \[0, trials\]"),
        (dict(field="timeline_0", value=lambda a: np.full_like(a, np.nan)), "timeline_0"),
        (dict(json_edit=lambda m: m["belief"].update(last_chunk=99)), "last_chunk"),
        (dict(json_edit=lambda m: m["belief"].update(pending_steps=[0, 9])), "pending_steps"),
        (dict(json_edit=lambda m: m["belief"].pop("folded")), "'folded' is missing"),
        (dict(json_edit=lambda m: m.pop("seed")), "'seed' is missing"),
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


def test_an_infinite_reward_is_not_scored_as_the_scorer_reads_it(tmp_path):
    def infinite_if_even(completions, row_id, **kwargs):
        return [math.inf if r % 2 == 0 else 1.0 for r in row_id]

    trainer = grpo_trainer(
        tmp_path, dataset=text_dataset(12), reward_funcs=infinite_if_even, curriculum="learnability", max_steps=6
    )
    trainer.train()
    rows, wins, losses = trainer.curriculum_sampler.belief.evidence_through(99)
    assert rows.size and np.all(rows % 2 == 1)  # an infinite reward is no trial, never a success


def test_free_rows_go_on_slots_distinct_and_uniform_even_when_a_group_is_nearly_exhausted():
    groups = prior_groups(np.repeat([0.0, 1.0], [10, 1000]), 1010, 0.05, PassRateBelief.PRIOR_LEVELS)
    observed = np.r_[np.arange(4), np.arange(10, 1008)]  # 6 of the first level free, 2 of the second
    rng = np.random.default_rng(0)
    counts = np.zeros(1010)
    for _ in range(3000):
        # p0 = 1 - difficulty: level 1.0 is group 1 (the ten rows), level 0.0 group 0 (the thousand)
        rows = model_aware._free_rows_for_slots(groups, np.array([1, 0, 1, 1, 0]), observed, rng)
        assert len(set(rows.tolist())) == 5 and not np.isin(rows, observed).any()
        counts[rows] += 1
    assert set(np.flatnonzero(counts).tolist()) == {4, 5, 6, 7, 8, 9, 1008, 1009}
    np.testing.assert_allclose(counts[4:10] / 3000, 0.5, atol=0.04)  # 3 of 6 free rows each time
    assert counts[1008] == counts[1009] == 3000  # the only two free rows of the thousand: both, every time
