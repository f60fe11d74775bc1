"""GRPO step time with curriculum="gaussian" against curriculum="none" on the tiny offline model.

Each repeat trains both arms for the same number of steps (order alternating), timing whole optimizer steps
including the dataloader fetch where the sampler draws, and prints the median time ratio gaussian / none
over the repeats. Ratios are measured in this process; the machine is noisy, so look at the median.

    python benchmarks/step_overhead.py [--steps 30 --repeats 7 --rows 100000]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np  # noqa: E402
from datasets import Dataset  # noqa: E402
from transformers import TrainerCallback  # noqa: E402
from transformers.trainer_callback import PrinterCallback  # noqa: E402

from trl_curriculum import CurriculumGRPOConfig, CurriculumGRPOTrainer  # noqa: E402
from trl_curriculum.offline import build_causal_lm, build_tokenizer  # noqa: E402


class StepClock(TrainerCallback):
    """Wall time between consecutive step ends: covers fetch (sampler draw), generation and update."""

    def __init__(self):
        self.ends: list[float] = []

    def on_step_end(self, args, state, control, **kwargs):
        self.ends.append(time.perf_counter())


def length_reward(completions, **kwargs):
    return [float(len(c)) for c in completions]


def median_step_s(curriculum, dataset, tokenizer, steps, output_dir):
    args = CurriculumGRPOConfig(
        output_dir=output_dir,
        use_cpu=True,
        curriculum=curriculum,
        max_steps=steps,
        per_device_train_batch_size=8,
        num_generations=4,
        max_completion_length=8,
        learning_rate=1e-4,
        logging_steps=steps,
        save_strategy="no",
        report_to="none",
        disable_tqdm=True,
        seed=0,
    )
    clock = StepClock()
    trainer = CurriculumGRPOTrainer(
        model=build_causal_lm(tokenizer),
        args=args,
        reward_funcs=length_reward,
        train_dataset=dataset,
        processing_class=tokenizer,
        callbacks=[clock],
    )
    trainer.remove_callback(PrinterCallback)
    trainer.train()
    return statistics.median(np.diff(clock.ends[2:]))  # the first steps warm up


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--rows", type=int, default=100_000)
    args = parser.parse_args()
    prompts = [f"item {i} : say something" for i in range(args.rows)]
    dataset = Dataset.from_dict({"prompt": prompts, "difficulty": np.random.default_rng(0).random(args.rows)})
    tokenizer = build_tokenizer(prompts[:2000], vocab_size=400)
    with tempfile.TemporaryDirectory() as tmp:
        median_step_s("gaussian", dataset, tokenizer, 5, tmp)  # warm-up
        ratios, times = [], {"none": [], "gaussian": []}
        for repeat in range(args.repeats):
            order = ("none", "gaussian") if repeat % 2 == 0 else ("gaussian", "none")
            step = {arm: median_step_s(arm, dataset, tokenizer, args.steps, tmp) for arm in order}
            for arm in order:
                times[arm].append(step[arm])
            ratios.append(step["gaussian"] / step["none"])
            print(
                f"repeat {repeat}: none {step['none'] * 1e3:.1f} ms/step, "
                f"gaussian {step['gaussian'] * 1e3:.1f} ms/step, "
                f"ratio {ratios[-1]:.3f}"
            )
    print(f"rows={args.rows} steps={args.steps} repeats={args.repeats}")
    print(
        f"median step: none {statistics.median(times['none']) * 1e3:.1f} ms, "
        f"gaussian {statistics.median(times['gaussian']) * 1e3:.1f} ms"
    )
    print(
        f"median ratio gaussian/none: {statistics.median(ratios):.3f} "
        f"(overhead {100 * (statistics.median(ratios) - 1):+.1f}%)"
    )


if __name__ == "__main__":
    main()
