"""Curriculum GRPO on reasoning-gym tasks over their own curriculum levels, in one command.

    # embedded default: a tiny random model on chain_sum's first levels, CPU, no downloads (checks the pipeline)
    python recipes/grpo_reasoning_gym.py

    # SmolLM2-135M-Instruct on chain_sum, SA-GCS over the task's levels (recipes/configs/smollm2/)
    accelerate launch recipes/grpo_reasoning_gym.py --config recipes/configs/smollm2/reasoning_gym_chain_sum.yaml \
        --model_name_or_path $(trl-curriculum real-model)

    # several tasks, reasoning-gym's own level-up rule instead
    accelerate launch recipes/grpo_reasoning_gym.py --config my.yaml --curriculum levelup \
        --tasks chain_sum:num_digits=0-3 products:num_digits=0-2

Each ``--tasks`` entry is ``task:attribute=first-last[,attribute=first-last]``
(``trl_curriculum.reasoning_gym_tasks``): the pool holds ``--per_level`` problems of every level, the held-out set
``--held_out_per_level`` others, the ``difficulty`` column is each row's level on its task's [0, 1] axis, and the
task column is ``task`` (what ``curriculum="levelup"`` reads). The reward is the tasks' own verifiers on the
answer read from the completion. The held-out score (greedy; the verifiers' mean, and the share of exact answers)
is printed per level before and after training. The same dataset for TRL's own script or ``trl-curriculum grpo``:
``trl-curriculum reasoning-gym --tasks ... --out DIR``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

from embedded_default import with_embedded_default
from trl import ModelConfig, TrlParser

from trl_curriculum import CurriculumGRPOConfig, CurriculumGRPOTrainer
from trl_curriculum.cli_args import run_script  # noqa: E402
from trl_curriculum.reasoning_gym_tasks import TaskLevels, build_splits, held_out_scores, reasoning_gym_reward

DEFAULT_CONFIG = Path(__file__).parent / "configs" / "tiny-cpu" / "grpo" / "config_reasoning_gym.yaml"


@dataclass
class ReasoningGymArguments:
    """What to train on.

    Args:
        tasks (`list[str]`, *optional*, defaults to `["chain_sum:num_digits=0-3"]`):
            ``task:attribute=first-last[,...]`` per task (reasoning-gym's curriculum attributes and levels).
        per_level (`int`, *optional*, defaults to `50`): Pool problems per task level.
        held_out_per_level (`int`, *optional*, defaults to `20`): Held-out problems per task level (0: none).
        dataset_seed (`int`, *optional*, defaults to `0`): Seed of the problems (pool and held-out streams apart).
        answer_format (`str`, *optional*, defaults to `"plain"`): ``plain`` (the task's own words; the answer read
            as a number or the last line) or ``tag`` (the prompt asks for ``<answer>...</answer>``).
    """

    tasks: list[str] = field(
        default_factory=lambda: ["chain_sum:num_digits=0-3"],
        metadata={"help": "task:attribute=first-last[,attribute=first-last] per task."},
    )
    per_level: int = field(default=50, metadata={"help": "Pool problems per task level."})
    held_out_per_level: int = field(default=20, metadata={"help": "Held-out problems per task level (0: none)."})
    dataset_seed: int = field(default=0, metadata={"help": "Seed of the problems."})
    answer_format: str = field(
        default="plain", metadata={"help": "plain (the task's words) or tag (asks for <answer>...</answer>)."}
    )

    def __post_init__(self):
        tasks = self.tasks
        if isinstance(tasks, str) or not isinstance(tasks, list | tuple) or not tasks:
            raise ValueError(
                f"tasks must be a list of one or more task specs, got {tasks!r}; in a --config YAML write it as a "
                "list (tasks: [chain_sum:num_digits=0-3], or one '- spec' line each)."
            )


def main(task_args, training_args, model_args):
    tasks = [TaskLevels.parse(spec) for spec in task_args.tasks]
    pool, held_out = build_splits(
        tasks, task_args.per_level, task_args.held_out_per_level, task_args.dataset_seed, task_args.answer_format
    )
    if training_args.curriculum == "levelup" and training_args.curriculum_task_column is None:
        training_args.curriculum_task_column = "task"
    if model_args.model_name_or_path is None:
        from trl_curriculum.offline import build_causal_lm, build_tokenizer

        print(
            "No --model_name_or_path: building a tiny random model offline (it checks the pipeline, not the method)."
        )
        corpus = [p[0]["content"] for p in pool["prompt"]] + list(pool["answer"])
        tokenizer = build_tokenizer(corpus, vocab_size=512)
        model = build_causal_lm(tokenizer, seed=training_args.seed)
    else:
        from transformers import AutoModelForCausalLM, AutoTokenizer

        tokenizer = AutoTokenizer.from_pretrained(model_args.model_name_or_path)
        model = AutoModelForCausalLM.from_pretrained(model_args.model_name_or_path)
    budget = training_args.max_completion_length
    before = held_out_scores(model, tokenizer, held_out, budget) if len(held_out) else None
    trainer = CurriculumGRPOTrainer(
        model=model,
        args=training_args,
        reward_funcs=[reasoning_gym_reward],
        train_dataset=pool,
        processing_class=tokenizer,
    )
    trainer.train(resume_from_checkpoint=training_args.resume_from_checkpoint)
    trainer.save_model(training_args.output_dir)
    print(
        f"Trained {trainer.state.global_step} steps on {len(pool)} problems ({', '.join(task_args.tasks)}) with "
        f"curriculum={training_args.curriculum!r}; saved to {training_args.output_dir}"
    )
    if before is not None:
        after = held_out_scores(trainer.model, tokenizer, held_out, budget)
        print("held-out score (greedy; the verifiers' mean, exact answers' share), before -> after:")
        for key in (k for k in before if not k.endswith(" exact")):
            exact = f"{key} exact"
            print(f"  {key}: {before[key]:.3f} -> {after[key]:.3f} (exact {before[exact]:.3f} -> {after[exact]:.3f})")
    return trainer


if __name__ == "__main__":
    parser = TrlParser((ReasoningGymArguments, CurriculumGRPOConfig, ModelConfig))
    run_script(main, parser, with_embedded_default(sys.argv[1:], DEFAULT_CONFIG), "grpo_reasoning_gym.py")
