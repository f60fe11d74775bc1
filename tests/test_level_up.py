"""The level-up curriculum (reasoning-gym's coaching rule) by hand and in real GRPO runs: levels rise on a task's
recent accuracy, draws stay at or below the current level, and a resumed run continues exactly."""

import json

import numpy as np
import pytest
from factory import StepRecorder, grpo_trainer, text_dataset

from trl_curriculum.layout import ChunkLayout
from trl_curriculum.level_up import LevelUpRule, LevelUpSampler, level_of_rows, task_ids


def test_a_task_goes_up_on_success_down_on_failure_checked_every_interval():
    rule = LevelUpRule([3, 2], window=8, interval_steps=2, success=0.7, failure=0.1)
    solved, failed = np.ones((1, 4)), np.zeros((1, 4))
    rule.observe(0, 0, [0], solved)
    rule.observe(0, 1, [1], failed)
    assert rule.levels_through(10) == [0, 0]  # no check before step interval - 1
    rule.observe(1, 2, [0], solved)  # step 1: the check runs first, on what steps 0 saw
    assert rule.levels_through(0) == [0, 0] and rule.levels_through(1) == [1, 0]  # task 1 at level 0 cannot drop
    rule.observe(2, 3, [0], np.full((1, 4), 0.5))
    rule.observe(3, 4, [0], solved)  # window after the level change: 4 solved (step 1) + 4 halves -> 0.75
    assert rule.levels_through(3) == [2, 0]
    assert not rule.observe(3, 4, [0], failed)  # the same chunk again (a resumed run): ignored
    rule.observe(5, 5, [0], failed)
    rule.observe(5, 6, [0], failed)
    rule.observe(7, 7, [0], failed)
    assert rule.levels_through(7) == [1, 0]  # failed at the top level: down one
    with pytest.raises(ValueError, match="below curriculum_levelup_success"):
        LevelUpRule([2], window=4, interval_steps=2, success=0.5, failure=0.6)


def test_levels_are_each_tasks_distinct_difficulties_and_draws_stay_at_or_below_the_current_level():
    tasks, names = task_ids(["a", "a", "b", "a", "b", "b"] * 10)
    difficulty = np.tile([0.0, 0.5, 0.0, 1.0, 1.0, 0.0], 10)
    level, counts = level_of_rows(difficulty, tasks)
    assert names == ["a", "b"] and counts == [3, 2] and level[:6].tolist() == [0, 1, 0, 2, 1, 0]
    rule = LevelUpRule(counts, window=16, interval_steps=1, success=0.7, failure=0.1)
    sampler = LevelUpSampler(
        ChunkLayout(60, 4, 2, 1, 1), difficulty, rule=rule, tasks=tasks, total_steps=100, update_delay_steps=2
    )
    first = np.concatenate([sampler.chunk_draw(0, c).indices for c in range(3)])
    assert np.all(level[first] == 0)
    for step in range(3, 6):  # task a solved every time: its level rises, draws follow two steps later
        rule.observe(step, step, tasks[[0, 3]], np.ones((2, 2)))
    drawn = np.concatenate([sampler.chunk_draw(0, c).indices for c in range(8, 14)])
    assert set(level[drawn[tasks[drawn] == 0]].tolist()) <= {0, 1, 2} and np.any(level[drawn[tasks[drawn] == 0]] > 0)
    assert np.all(level[drawn[tasks[drawn] == 1]] == 0)  # task b never observed: still at its first level
    draw = sampler.chunk_draw(0, 9)
    assert draw.level.tolist() == [rule.levels_through(7)[t] for t in tasks[draw.indices]]


def _task_rows(n=24):
    data = text_dataset(n, difficulty=[(i % 3) / 2 for i in range(n)])
    return data.add_column("task", ["x" if i % 2 else "y" for i in range(n)])


def test_a_real_run_levels_up_and_resumes_exactly(tmp_path):
    def solved(completions, row_id, **kwargs):
        return [1.0 for _ in completions]

    class Recorder(StepRecorder):
        def __call__(self, completions, row_id, trainer_state, **kwargs):
            super().__call__(completions, row_id=row_id, trainer_state=trainer_state)
            return solved(completions, row_id)

    settings = dict(
        curriculum="levelup",
        curriculum_task_column="task",
        curriculum_levelup_interval_steps=3,
        curriculum_levelup_window_steps=2,
        max_steps=12,
        save_strategy="steps",
        save_steps=6,
    )
    full = Recorder()
    trainer = grpo_trainer(tmp_path / "full", dataset=_task_rows(), reward_funcs=full, **settings)
    trainer.train()
    assert trainer.curriculum_sampler.rule.levels_through(11) == [2, 2]  # always solved: to the top
    logged = [h["curriculum/level_mean"] for h in trainer.state.log_history if "curriculum/level_mean" in h]
    assert logged[0] == 0 and logged[-1] > 0
    state = json.loads((tmp_path / "full" / "checkpoint-6" / "curriculum_state.json").read_text())
    assert state["levelup"]["history"]
    resumed_recorder = Recorder()
    resumed = grpo_trainer(tmp_path / "resumed", dataset=_task_rows(), reward_funcs=resumed_recorder, **settings)
    resumed.train(resume_from_checkpoint=str(tmp_path / "full" / "checkpoint-6"))
    tail = {s: rows for s, rows in full.rows_by_step().items() if s >= 6}
    assert resumed_recorder.rows_by_step() == tail
    changed = grpo_trainer(tmp_path / "other", dataset=_task_rows(), **{**settings, "curriculum_levelup_success": 0.9})
    with pytest.raises(ValueError, match="levelup_success=0.7 but this run has 0.9"):
        changed.train(resume_from_checkpoint=str(tmp_path / "full" / "checkpoint-6"))


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"curriculum_levelup_failure": 0.8}, "curriculum_levelup_failure must be a finite number in"),
        ({"curriculum_levelup_window_steps": 0}, "curriculum_levelup_window_steps must be an integer >= 1"),
        ({"curriculum_levelup_interval_steps": 1.5}, "curriculum_levelup_interval_steps must be an integer >= 1"),
    ],
)
def test_bad_level_up_settings_are_refused(tmp_path, overrides, message):
    from factory import grpo_config

    with pytest.raises(ValueError, match=message):
        grpo_config(tmp_path, curriculum="levelup", **overrides)


def test_level_up_needs_its_levels_and_names_a_missing_task_column(tmp_path):
    with pytest.raises(ValueError, match="draws by difficulty, but difficulty_column is none"):
        grpo_trainer(tmp_path, curriculum="levelup", difficulty_column="none")
    with pytest.raises(ValueError, match=r"no 'tsk' column \(curriculum_task_column\).* Point curriculum_task_column"):
        grpo_trainer(tmp_path, dataset=_task_rows(), curriculum="levelup", curriculum_task_column="tsk")
