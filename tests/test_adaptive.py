"""curriculum="adaptive" in real GRPO runs: mu follows the reward, resumes exactly, agrees across ranks."""

import math

import numpy as np
import pytest
import two_processes
from factory import StepRecorder, grpo_config, grpo_trainer, text_dataset


def constant_reward(value):
    def reward(completions, **kwargs):
        # a tiny spread inside each group keeps GRPO's advantages finite; the batch mean stays ~value
        return [value + 1e-3 * (i % 2) for i in range(len(completions))]

    reward.__name__ = f"constant_{value}"
    return reward


def mus(trainer):
    return [h["curriculum/mu"] for h in trainer.state.log_history if "curriculum/mu" in h]


@pytest.mark.parametrize("reward, mu0, direction", [(1.0, 0.2, 1), (0.0, 0.8, -1)])
def test_mu_rises_when_rewards_are_high_and_falls_when_low(tmp_path, reward, mu0, direction):
    trainer = grpo_trainer(
        tmp_path,
        reward_funcs=constant_reward(reward),
        curriculum="adaptive",
        curriculum_mu0=mu0,
        curriculum_eta=0.05,
        max_steps=10,
    )
    trainer.train()
    logged = mus(trainer)
    delay = trainer.curriculum_sampler.update_delay_steps
    assert logged[:delay] == [mu0] * delay  # the first observation reaches the sampler after the delay
    step = 0.05 * math.tanh(2 * (min(reward, 1.0) - 0.5))
    np.testing.assert_allclose(np.diff(logged[delay - 1 :]), step, atol=1e-3)
    assert direction * (logged[-1] - logged[0]) > 0.25
    assert "frac_reward_zero_std" in trainer.state.log_history[0]


def test_online_difficulty_blends_in_and_none_rewards_never_make_nan(tmp_path):
    def half_none(completions, row_id, **kwargs):
        return [None if r % 2 else 1.0 for r in row_id]  # odd rows: every completion unscorable

    trainer = grpo_trainer(
        tmp_path, reward_funcs=half_none, curriculum="adaptive", curriculum_online_weight=0.5, max_steps=8
    )
    trainer.train()
    tracker, sampler = trainer.curriculum_tracker, trainer.curriculum_sampler
    ema = tracker.ema_through(100)
    seen = np.flatnonzero(~np.isnan(ema))
    assert seen.size > 0 and all(i % 2 == 0 for i in seen) and np.all(ema[seen] == 1.0)
    assert all(math.isfinite(m) for m in mus(trainer))
    _, blended = sampler.difficulty_at(100)
    prior = sampler.timeline.at(100).values
    np.testing.assert_allclose(blended[seen], 0.5 * prior[seen])  # (1 - w) prior + w (1 - 1.0)
    unseen = np.isnan(ema)
    np.testing.assert_allclose(blended[unseen], prior[unseen])


def test_resume_mid_run_continues_the_exact_stream(tmp_path):
    def row_reward(completions, row_id, **kwargs):  # the state really depends on which rows were drawn
        return [float(r % 3 == 0) + 0.01 * (len(c) % 2) for r, c in zip(row_id, completions)]

    class Recorder(StepRecorder):
        def __call__(self, completions, row_id, trainer_state, **kwargs):
            super().__call__(completions, row_id=row_id, trainer_state=trainer_state)
            return row_reward(completions, row_id)

    settings = dict(
        curriculum="adaptive",
        curriculum_online_weight=0.7,
        curriculum_eta=0.1,
        max_steps=12,
        save_strategy="steps",
        save_steps=6,
    )
    full = Recorder()
    uninterrupted = grpo_trainer(tmp_path / "full", dataset=text_dataset(12), reward_funcs=full, **settings)
    uninterrupted.train()
    resumed_recorder = Recorder()
    resumed = grpo_trainer(tmp_path / "resumed", dataset=text_dataset(12), reward_funcs=resumed_recorder, **settings)
    resumed.train(resume_from_checkpoint=str(tmp_path / "full" / "checkpoint-6"))
    tail = {s: rows for s, rows in full.rows_by_step().items() if s >= 6}
    assert resumed_recorder.rows_by_step() == tail and len(tail) == 6
    assert mus(resumed) == mus(uninterrupted)  # the resumed log starts with the checkpoint's history
    assert resumed.curriculum_sampler.controller.history == uninterrupted.curriculum_sampler.controller.history
    np.testing.assert_allclose(
        resumed.curriculum_tracker.ema_through(99), uninterrupted.curriculum_tracker.ema_through(99)
    )


def test_too_short_a_delay_for_the_prefetch_is_refused(tmp_path):
    trainer = grpo_trainer(
        tmp_path, reward_funcs=constant_reward(1.0), curriculum="adaptive", curriculum_update_delay_steps=1
    )
    with pytest.raises(RuntimeError, match="prefetches further than curriculum_update_delay_steps=1"):
        trainer.train()


def test_two_processes_keep_identical_mu_and_ema(tmp_path):
    ranks = two_processes.launch("distributed_adaptive_worker.py", tmp_path, port=29533)
    assert ranks[0]["world_size"] == 2
    assert ranks[0]["history"] == ranks[1]["history"] and len(ranks[0]["history"]) >= 4
    assert ranks[0]["ema"] == ranks[1]["ema"] and ranks[0]["draws"] == ranks[1]["draws"]
    assert len({m for _, m in ranks[0]["history"]}) > 1


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"curriculum_target_reward": 1.5}, r"lies outside the reward's range curriculum_reward_range=\[0.0, 1.0\]"),
        ({"curriculum_target_reward": 4.0, "curriculum_reward_range": [0.0, 3.0]}, "lies outside the reward's range"),
        ({"curriculum_eta": 0.0}, "curriculum_eta must be a finite number > 0"),
        ({"curriculum_eta": -0.1}, "curriculum_eta must be a finite number > 0"),
        ({"curriculum_reward_range": [1.0, 1.0]}, "low < high"),
        ({"curriculum_online_weight": 1.5}, r"curriculum_online_weight must be a finite number in \[0, 1\]"),
        ({"curriculum_reward_ema": 0.0}, r"curriculum_reward_ema must be a finite number in \(0, 1\]"),
    ],
)
def test_bad_adaptive_settings_are_named(tmp_path, overrides, message):
    with pytest.raises(ValueError, match=message):
        grpo_config(tmp_path, curriculum="adaptive", **overrides)
