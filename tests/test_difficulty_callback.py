"""DifficultyCallback inside real GRPO runs on the tiny VLM: scores at train begin, re-scores with a delay,
identically on two processes."""

import numpy as np
import pytest
import two_processes
from factory import citynav_grpo_dataset, tiny_vlm

from citynav.rewards import citynav_reward_funcs
from trl_curriculum import CurriculumGRPOConfig, CurriculumGRPOTrainer
from trl_curriculum.completions import completion_text
from trl_curriculum.difficulty import DifficultyCallback


def spread_reward(completions, **kwargs):
    """Differs within a group (a random tiny model never earns the CityNav format): so the policy moves."""
    return [float(sum(map(ord, completion_text(c))) % 7) for c in completions]


def vl_trainer(output_dir, model, processor, dataset, callback, **overrides):
    funcs, weights = citynav_reward_funcs()
    funcs, weights = funcs + [spread_reward], weights + [1.0]
    settings = dict(
        output_dir=str(output_dir),
        use_cpu=True,
        curriculum="gaussian",
        max_steps=4,
        per_device_train_batch_size=4,
        num_generations=2,
        max_completion_length=8,
        logging_steps=1,
        report_to="none",
        save_strategy="no",
        reward_weights=weights,
        learning_rate=1e-3,
        disable_tqdm=True,
        seed=0,
    )
    settings.update(overrides)
    return CurriculumGRPOTrainer(
        model=model,
        args=CurriculumGRPOConfig(**settings),
        reward_funcs=funcs,
        train_dataset=dataset,
        processing_class=processor,
        callbacks=[callback],
    )


def test_scores_at_train_begin_and_rescores_after_the_delay(city_root, vlm_cache, tmp_path):
    model, processor, _ = tiny_vlm(vlm_cache)
    dataset = citynav_grpo_dataset(city_root)
    assert "difficulty" not in dataset.column_names
    callback = DifficultyCallback(rescore_every_steps=2)
    trainer = vl_trainer(tmp_path, model, processor, dataset, callback, max_steps=6)
    sampler = trainer.curriculum_sampler
    assert not sampler.has_difficulty
    trainer.train()
    assert [step for step, _ in callback.scores] == [0, 2, 4]
    first, second = callback.scores[0][1], callback.scores[1][1]
    assert all(0.0 <= v <= 1.0 for v in first) and first != second  # the policy changed, so did its attention
    delay = sampler.update_delay_steps
    assert delay == 2
    # the version re-scored at step 4 takes effect at step 4 + delay = 6: after this 6-step run
    assert [v.effective_step for v in sampler.timeline.versions][-1] == 4 + delay
    # draws used the version in force at their step: step 4's prompts carry the step-2 scores
    step4 = sampler.chunk_draw(0, 4)
    expected = sampler.timeline.at(4).values[step4.indices]
    np.testing.assert_allclose(step4.difficulty, expected)


def test_update_reaching_an_already_drawn_step_is_refused(city_root, vlm_cache, tmp_path):
    model, processor, _ = tiny_vlm(vlm_cache)
    trainer = vl_trainer(
        tmp_path, model, processor, citynav_grpo_dataset(city_root), DifficultyCallback(), max_steps=3
    )
    trainer.train()
    with pytest.raises(
        RuntimeError, match="would take effect at step 2, but the dataloader has already drawn the prompts of step 3"
    ):
        trainer.curriculum_sampler.set_difficulty([0.5] * len(trainer.train_dataset), effective_step=2)


def test_two_processes_score_and_sample_identically(city_root, vlm_cache, tmp_path):
    tiny_vlm(vlm_cache)  # build the cache once, here
    ranks = two_processes.launch("distributed_difficulty_worker.py", tmp_path, city_root, vlm_cache, port=29532)
    assert ranks[0]["world_size"] == 2
    assert ranks[0]["scores"] == ranks[1]["scores"] and len(ranks[0]["scores"]) == 2
    assert ranks[0]["draws"] == ranks[1]["draws"]
    assert ranks[0]["scores"][0] != ranks[0]["scores"][1]
