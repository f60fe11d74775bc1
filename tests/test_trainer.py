"""Real GRPOTrainer / RLOOTrainer runs on the tiny offline model."""

import json
from pathlib import Path

import numpy as np
import pytest
import two_processes
from factory import StepRecorder, grpo_trainer, text_dataset
from trl.trainer.utils import RepeatSampler

from trl_curriculum import (
    ChunkLayout,
    CurriculumRLOOConfig,
    CurriculumRLOOTrainer,
    GaussianCurriculumSampler,
)
from trl_curriculum.trainer import CURRICULUM_STATE_NAME


def expected_rows_by_step(layout: ChunkLayout, difficulty, total_steps: int, seed: int = 0):
    """What a standalone sampler says each optimizer step trains on (the 1-process layout)."""
    sampler = GaussianCurriculumSampler(layout, difficulty, total_steps=total_steps, seed=seed)
    by_step: dict[int, list[int]] = {}
    for global_chunk in range(layout.chunks_in_run(total_steps)):
        epoch, chunk = divmod(global_chunk, layout.chunks_per_epoch)
        draw = sampler.chunk_draw(epoch, chunk)
        by_step.setdefault(draw.step, []).extend(np.repeat(draw.indices, layout.num_generations).tolist())
    return by_step


@pytest.mark.parametrize(
    "settings, rows",
    [
        ({}, 40),
        ({"gradient_accumulation_steps": 2, "steps_per_generation": 1, "per_device_train_batch_size": 2}, 40),
        ({"num_iterations": 2}, 40),
        ({"gradient_accumulation_steps": 2, "steps_per_generation": 4, "per_device_train_batch_size": 2}, 40),
        ({"max_steps": -1, "num_train_epochs": 2, "per_device_train_batch_size": 2}, 10),
    ],
    ids=["default", "spg<GA", "num_iterations=2", "spg>GA", "epochs"],
)
def test_trained_prompts_are_the_ones_the_sampler_assigned(tmp_path, settings, rows):
    recorder = StepRecorder()
    dataset = text_dataset(rows)
    trainer = grpo_trainer(tmp_path, dataset=dataset, reward_funcs=recorder, curriculum="gaussian", **settings)
    trainer.train()
    total = trainer.state.max_steps
    layout = trainer.curriculum_sampler.layout
    assert total == trainer.state.global_step > 0
    assert recorder.rows_by_step() == expected_rows_by_step(layout, dataset["difficulty"], total)


def test_none_keeps_trls_repeat_sampler(tmp_path):
    trainer = grpo_trainer(tmp_path, curriculum="none")
    sampler = trainer._get_train_sampler()
    assert isinstance(sampler, RepeatSampler)
    reference = RepeatSampler(trainer.train_dataset, 2, batch_size=2, repeat_count=1, shuffle=True, seed=0)
    assert list(sampler) == list(reference)
    assert trainer.curriculum_sampler is None


def test_none_logs_the_trained_difficulty_on_the_curriculum_axis(tmp_path):
    recorder = StepRecorder()
    trainer = grpo_trainer(tmp_path, curriculum="none", reward_funcs=recorder, max_steps=4)
    trainer.train()
    rank = {row: row / 39 for row in range(40)}  # text_dataset's difficulty rises with the row: rank = row / 39
    for step, rows in recorder.rows_by_step().items():
        expected = np.mean([rank[r] for r in rows])
        assert trainer.curriculum_steps[step]["difficulty_mean"] == pytest.approx(expected)
    logged = [h for h in trainer.state.log_history if "loss" in h]
    assert all("curriculum/difficulty_mean" in h and "curriculum/mu" not in h for h in logged)


def run_difficulty_means(tmp_path, curriculum, steps=30):
    trainer = grpo_trainer(
        tmp_path / curriculum,
        dataset=text_dataset(120),
        curriculum=curriculum,
        max_steps=steps,
        per_device_train_batch_size=4,
    )
    trainer.train()
    logged = [h["curriculum/difficulty_mean"] for h in trainer.state.log_history if "curriculum/difficulty_mean" in h]
    assert len(logged) == steps
    return float(np.mean(logged[: steps // 3])), float(np.mean(logged[-steps // 3 :])), trainer


def test_mean_sampled_difficulty_rises_under_gaussian_and_naive_not_uniform(tmp_path):
    early, late, trainer = run_difficulty_means(tmp_path, "gaussian")
    assert late - early > 0.3, (early, late)
    mus = [h["curriculum/mu"] for h in trainer.state.log_history if "curriculum/mu" in h]
    assert mus[0] == 0.0 and mus[-1] == 1.0 and mus == sorted(mus)
    early, late, _ = run_difficulty_means(tmp_path, "naive")
    assert early < 0.25 and late > 0.75, (early, late)
    early, late, _ = run_difficulty_means(tmp_path, "uniform")
    assert abs(late - early) < 0.15, (early, late)


def test_every_logged_step_carries_the_curriculum_even_without_generation(tmp_path):
    trainer = grpo_trainer(tmp_path, curriculum="gaussian", num_iterations=2, max_steps=4)
    trainer.train()
    steps = [h for h in trainer.state.log_history if "loss" in h]
    assert len(steps) == 4
    for entry in steps:
        assert {"curriculum/mu", "curriculum/difficulty_mean", "curriculum/difficulty_std"} <= entry.keys()


def test_difficulty_column_survives_remove_unused_columns(tmp_path):
    def length_reward(completions, **kwargs):
        return [float(len(c)) for c in completions]

    trainer = grpo_trainer(
        tmp_path, reward_funcs=length_reward, curriculum="naive", remove_unused_columns=True, max_steps=3
    )
    trainer.train()
    assert trainer.curriculum_sampler.has_difficulty
    logged = [h["curriculum/difficulty_mean"] for h in trainer.state.log_history if "curriculum/difficulty_mean" in h]
    assert logged == sorted(logged) and len(logged) == 3


@pytest.mark.parametrize("curriculum", ["gaussian", "none"])
def test_resume_mid_run_trains_exactly_what_the_uninterrupted_run_trains(tmp_path, curriculum):
    # 10 rows, 2 unique prompts per step: 5 steps per epoch, so the run crosses epochs and resumes mid-epoch (in
    # its second epoch: TRL's own sampler, under "none", must replay the first epoch's permutation)
    settings = dict(
        curriculum=curriculum, max_steps=12, per_device_train_batch_size=4, save_strategy="steps", save_steps=7
    )
    full = StepRecorder()
    grpo_trainer(tmp_path / "full", dataset=text_dataset(10), reward_funcs=full, **settings).train()
    checkpoint = tmp_path / "full" / "checkpoint-7"
    if curriculum != "none":
        state = json.loads((checkpoint / CURRICULUM_STATE_NAME).read_text())
        assert state["strategy"] == "gaussian" and state["seed"] == 0

    resumed = StepRecorder()
    trainer = grpo_trainer(tmp_path / "resumed", dataset=text_dataset(10), reward_funcs=resumed, **settings)
    trainer.train(resume_from_checkpoint=str(checkpoint))
    tail = {step: rows for step, rows in full.rows_by_step().items() if step >= 7}
    assert resumed.rows_by_step() == tail and len(tail) == 5
    # a tied checkpoint stores no lm_head tensor (transformers warns of it as missing): the resumed head must be the
    # embeddings' own tensor, not a fresh one
    model = trainer.model
    assert model.config.tie_word_embeddings
    assert model.get_output_embeddings().weight.data_ptr() == model.get_input_embeddings().weight.data_ptr()


def test_resume_refuses_a_checkpoint_from_another_curriculum(tmp_path):
    grpo_trainer(tmp_path / "a", curriculum="gaussian", max_steps=2, save_strategy="steps", save_steps=2).train()
    trainer = grpo_trainer(tmp_path / "b", curriculum="gaussian", max_steps=4, seed=1)
    with pytest.raises(ValueError, match="seed=0"):
        trainer.train(resume_from_checkpoint=str(tmp_path / "a" / "checkpoint-2"))


def test_rloo_trainer_follows_the_curriculum(tmp_path):
    recorder = StepRecorder()
    args = CurriculumRLOOConfig(
        output_dir=str(tmp_path),
        use_cpu=True,
        per_device_train_batch_size=4,
        num_generations=2,
        max_completion_length=4,
        max_steps=4,
        report_to="none",
        save_strategy="no",
        disable_tqdm=True,
        curriculum="gaussian",
        logging_steps=1,
        seed=0,
        beta=0.0,  # beta > 0 would build a reference model from the hub
    )
    dataset = text_dataset(40)
    trainer = grpo_trainer(
        tmp_path, dataset=dataset, reward_funcs=recorder, trainer_cls=CurriculumRLOOTrainer, args=args
    )
    trainer.train()
    assert recorder.rows_by_step() == expected_rows_by_step(
        trainer.curriculum_sampler.layout, dataset["difficulty"], 4
    )
    assert any("curriculum/mu" in h for h in trainer.state.log_history)


def test_two_processes_train_the_groups_the_one_process_layout_predicts(tmp_path):
    ranks = two_processes.launch("distributed_worker.py", tmp_path, port=29531)
    layout = ChunkLayout(**ranks[0]["layout"])
    expected = expected_rows_by_step(layout, text_dataset(40)["difficulty"], ranks[0]["total_steps"])
    for rank, record in enumerate(ranks):
        assert record["world_size"] == 2
        # rank r scores the r-th contiguous slice of every chunk
        got = {int(step): rows for step, rows in record["rows_by_step"].items()}
        half = {step: rows[rank * len(rows) // 2 : (rank + 1) * len(rows) // 2] for step, rows in expected.items()}
        assert got == half
    assert ranks[0]["draws"] == ranks[1]["draws"]
    assert ranks[0]["mu"] == ranks[1]["mu"]


@pytest.mark.parametrize(
    "dataset, overrides, message",
    [
        (
            text_dataset(40).remove_columns("difficulty"),
            {},
            r"no 'difficulty' column .* columns are \['prompt', 'row_id'\]",
        ),
        (text_dataset(40, difficulty=[0.1] * 39 + [float("nan")]), {}, "row 39: difficulty nan is not finite"),
        (text_dataset(40, difficulty=[0.5] * 39 + [float("inf")]), {}, "row 39: difficulty inf"),
        (
            text_dataset(40, difficulty=[0.5] * 10 + [3.0] * 30),
            {"curriculum_difficulty_scale": "raw"},
            r"row 10: difficulty 3.0 is outside \[0, 1\]",
        ),
        (text_dataset(1), {}, "1 rows, fewer than the 2 unique prompts"),
    ],
    ids=["missing-column", "nan", "inf", "raw-out-of-range", "too-few-rows"],
)
def test_bad_input_fails_before_training(tmp_path, dataset, overrides, message):
    with pytest.raises(ValueError, match=message):
        grpo_trainer(tmp_path, dataset=dataset, curriculum="gaussian", **overrides)


def test_iterable_dataset_is_refused(tmp_path):
    stream = text_dataset(40).to_iterable_dataset()
    with pytest.raises(ValueError, match="map-style dataset .* IterableDataset"):
        grpo_trainer(tmp_path, dataset=stream, curriculum="gaussian")


def test_resume_refuses_a_curriculum_checkpoint_with_curriculum_none(tmp_path):
    grpo_trainer(tmp_path / "a", curriculum="gaussian", max_steps=2, save_strategy="steps", save_steps=2).train()
    trainer = grpo_trainer(tmp_path / "b", curriculum="none", max_steps=4)
    with pytest.raises(ValueError, match="curriculum='gaussian' run, but this run has curriculum='none'"):
        trainer.train(resume_from_checkpoint=str(tmp_path / "a" / "checkpoint-2"))


def test_a_kill_while_saving_leaves_the_last_good_checkpoint(tmp_path, monkeypatch):
    import trl_curriculum.trainer as trainer_module

    real_write = trainer_module.write_atomic
    writes = []

    def dying_write(path, data):
        writes.append(Path(path).name)
        if "checkpoint-2" in str(path):
            raise KeyboardInterrupt  # killed while the second checkpoint's curriculum state is written
        return real_write(path, data)

    monkeypatch.setattr(trainer_module, "write_atomic", dying_write)
    settings = dict(curriculum="gaussian", max_steps=3, save_strategy="steps", save_steps=1, save_total_limit=1)
    with pytest.raises(KeyboardInterrupt):
        grpo_trainer(tmp_path / "run", dataset=text_dataset(10), **settings).train()
    first, second = tmp_path / "run" / "checkpoint-1", tmp_path / "run" / "checkpoint-2"
    assert (first / CURRICULUM_STATE_NAME).exists() and (first / "trainer_state.json").exists()  # not rotated away
    assert not (second / "trainer_state.json").exists() and not (second / CURRICULUM_STATE_NAME).exists()
    assert not list(second.glob(".*partial*"))  # nothing half-written left beside
    monkeypatch.setattr(trainer_module, "write_atomic", real_write)
    resumed = grpo_trainer(tmp_path / "again", dataset=text_dataset(10), **settings)
    resumed.train(resume_from_checkpoint=str(first))
    assert resumed.state.global_step == 3
    with pytest.raises(FileNotFoundError, match="checkpoint-2/trainer_state.json"):  # transformers' own refusal
        grpo_trainer(tmp_path / "bad", dataset=text_dataset(10), **settings).train(resume_from_checkpoint=str(second))


@pytest.mark.parametrize("change", ["shuffled", "difficulty reversed"])
def test_resume_refuses_another_dataset_of_the_same_size(tmp_path, change):
    settings = dict(curriculum="thompson", max_steps=2, save_strategy="steps", save_steps=2)
    grpo_trainer(tmp_path / "a", dataset=text_dataset(12), **settings).train()
    data = text_dataset(12)
    data = (
        data.shuffle(seed=3) if change == "shuffled" else text_dataset(12, difficulty=[1 - i / 12 for i in range(12)])
    )
    resumed = grpo_trainer(tmp_path / "b", dataset=data, **{**settings, "max_steps": 4})
    with pytest.raises(ValueError, match="data_fingerprint="):
        resumed.train(resume_from_checkpoint=str(tmp_path / "a" / "checkpoint-2"))


def test_a_changed_max_steps_is_refused_where_the_schedule_depends_on_it(tmp_path):
    settings = dict(max_steps=2, save_strategy="steps", save_steps=2)
    for curriculum in ("gaussian", "uniform"):
        grpo_trainer(tmp_path / curriculum, dataset=text_dataset(12), curriculum=curriculum, **settings).train()
    longer = grpo_trainer(tmp_path / "g2", dataset=text_dataset(12), curriculum="gaussian", max_steps=6)
    with pytest.raises(ValueError, match="total_steps=2 but this run has 6"):
        longer.train(resume_from_checkpoint=str(tmp_path / "gaussian" / "checkpoint-2"))
    extended = grpo_trainer(tmp_path / "u2", dataset=text_dataset(12), curriculum="uniform", max_steps=4)
    extended.train(resume_from_checkpoint=str(tmp_path / "uniform" / "checkpoint-2"))  # draws need no T: fine
    assert extended.state.global_step == 4
