"""Does the curriculum learn faster? uniform vs naive vs gaussian (SA-GCS) vs adaptive, measured.

The same task (``route_task.py``), warm start, difficulty estimate, held-out set, seeds and step budget for every
arm; only the sampler differs. Per seed: build the pool and a held-out set, warm-start the model by SFT on the
easiest 30%, estimate each pool prompt's difficulty with the warm-started model (1 - its mean reward over 8
samples), then run CurriculumGRPOTrainer once per arm from that same warm start, scoring the held-out set
(greedy) every ``--eval-every`` steps. Reported per arm, mean +- sd over seeds: final held-out reward and
success, the hard third's reward, the curve's mean (area), steps to reach ``--threshold``, and the mean fraction
of prompt groups with zero reward spread (TRL's ``frac_reward_zero_std``: groups GRPO learns nothing from).

    python benchmarks/curriculum_efficacy.py            # 4 arms x 5 seeds x 300 steps: ~15-20 min on 2 cores
    python benchmarks/curriculum_efficacy.py --quick    # smoke test (CI): 1 seed, 30 steps, no claim

Writes ``<out>/curriculum_efficacy.md``, ``.json`` and ``.png`` (held-out reward vs step, mean and spread).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

import numpy as np  # noqa: E402
import route_task as task  # noqa: E402
from transformers import TrainerCallback  # noqa: E402
from transformers.trainer_callback import PrinterCallback, ProgressCallback  # noqa: E402

from trl_curriculum import CurriculumGRPOConfig, CurriculumGRPOTrainer  # noqa: E402
from trl_curriculum.plots import plt  # noqa: E402

ARMS = {
    "uniform": {"curriculum": "uniform"},
    "naive": {"curriculum": "naive"},
    "gaussian": {"curriculum": "gaussian", "curriculum_mu0": 0.0, "curriculum_sigma": 0.3},
    "adaptive": {"curriculum": "adaptive", "curriculum_mu0": 0.0, "curriculum_sigma": 0.3, "curriculum_eta": 0.05},
}


class HeldOut(TrainerCallback):
    """Scores the held-out set at the start and every ``every`` optimizer steps."""

    def __init__(self, tokenizer, dataset, every: int):
        self.tokenizer, self.dataset, self.every = tokenizer, dataset, every
        self.thirds = task.difficulty_thirds(dataset)
        self.curve: list[dict] = []

    def _score(self, model, step):
        self.curve.append({"step": step, **task.held_out_scores(model, self.tokenizer, self.dataset, self.thirds)})

    def on_train_begin(self, args, state, control, model=None, **kwargs):
        self._score(model, 0)

    def on_step_end(self, args, state, control, model=None, **kwargs):
        if state.global_step % self.every == 0:
            self._score(model, state.global_step)


def run_arm(arm: str, seed: int, warm, tokenizer, pool, held_out, args, workdir) -> dict:
    config = CurriculumGRPOConfig(
        output_dir=str(Path(workdir) / f"{arm}-{seed}"),
        use_cpu=True,
        seed=seed,
        data_seed=seed,
        max_steps=args.steps,
        per_device_train_batch_size=args.prompts_per_step * args.generations,
        num_generations=args.generations,
        max_completion_length=4,
        learning_rate=args.lr,
        lr_scheduler_type="constant",
        beta=0.0,
        temperature=1.0,
        logging_steps=1,
        save_strategy="no",
        report_to="none",
        disable_tqdm=True,
        **ARMS[arm],
    )
    held = HeldOut(tokenizer, held_out, args.eval_every)
    trainer = CurriculumGRPOTrainer(
        model=task.clone(warm),
        args=config,
        reward_funcs=task.make_reward(tokenizer),
        train_dataset=pool,
        processing_class=tokenizer,
        callbacks=[held],
    )
    for quiet in (PrinterCallback, ProgressCallback):
        trainer.remove_callback(quiet)
    start = time.perf_counter()
    trainer.train()
    history = trainer.state.log_history
    zero = [h["frac_reward_zero_std"] for h in history if "frac_reward_zero_std" in h]
    mus = [h["curriculum/mu"] for h in history if "curriculum/mu" in h]
    steps = [c["step"] for c in held.curve]
    rewards = [c["reward"] for c in held.curve]
    reached = next((c["step"] for c in held.curve if c["reward"] >= args.threshold), None)
    return {
        "arm": arm,
        "seed": seed,
        "curve": held.curve,
        "final_reward": rewards[-1],
        "final_success": held.curve[-1]["success"],
        "final_hard_reward": held.curve[-1]["hard_reward"],
        "area": task.auc(steps, rewards),
        "steps_to_threshold": reached,
        "frac_reward_zero_std": float(np.mean(zero)) if zero else float("nan"),
        "train_reward": float(np.mean([h["reward"] for h in history if "reward" in h])),
        "mu_first_last": [mus[0], mus[-1]] if mus else None,
        "seconds": time.perf_counter() - start,
    }


def mean_sd(values) -> str:
    values = [v for v in values if v is not None]
    if not values:
        return "n/a"
    sd = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{statistics.mean(values):.3f} ± {sd:.3f}"


def summarise(results: list[dict], args) -> tuple[str, dict]:
    by_arm = {arm: [r for r in results if r["arm"] == arm] for arm in ARMS}
    rows, summary = [], {}
    for arm, runs in by_arm.items():
        reached = [r["steps_to_threshold"] for r in runs]
        hit = [s for s in reached if s is not None]
        summary[arm] = {
            "final_reward": [r["final_reward"] for r in runs],
            "final_success": [r["final_success"] for r in runs],
            "final_hard_reward": [r["final_hard_reward"] for r in runs],
            "area": [r["area"] for r in runs],
            "steps_to_threshold": reached,
            "frac_reward_zero_std": [r["frac_reward_zero_std"] for r in runs],
        }
        steps_cell = f"{statistics.mean(hit):.0f} ({len(hit)}/{len(runs)} seeds)" if hit else f"never (0/{len(runs)})"
        # the same seed shares pool, warm start and held-out set across arms: paired differences cancel that noise
        baseline = {r["seed"]: r for r in by_arm.get("uniform", [])}
        paired = [r["area"] - baseline[r["seed"]]["area"] for r in runs if r["seed"] in baseline]
        summary[arm]["area_minus_uniform"] = paired
        rows.append(
            f"| {arm} | {mean_sd(summary[arm]['final_reward'])} | {mean_sd(summary[arm]['final_success'])} | "
            f"{mean_sd(summary[arm]['final_hard_reward'])} | {mean_sd(summary[arm]['area'])} | "
            f"{mean_sd(paired) if arm != 'uniform' else '-'} | {steps_cell} | "
            f"{mean_sd(summary[arm]['frac_reward_zero_std'])} |"
        )
    header = (
        f"| arm | final held-out reward | final success | hard-third reward | curve mean (area) | "
        f"area - uniform (paired) | steps to reward >= {args.threshold} | frac_reward_zero_std |\n"
        "|---|---|---|---|---|---|---|---|"
    )
    return header + "\n" + "\n".join(rows), summary


def plot(results: list[dict], out_png: Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 4))
    for arm in ARMS:
        curves = [r["curve"] for r in results if r["arm"] == arm]
        steps = [c["step"] for c in curves[0]]
        values = np.array([[c["reward"] for c in curve] for curve in curves])
        mean, sd = values.mean(0), values.std(0)
        ax.plot(steps, mean, label=arm, lw=1.8)
        ax.fill_between(steps, mean - sd, mean + sd, alpha=0.15)
    ax.set(
        xlabel="training step",
        ylabel="held-out reward (greedy)",
        title="Held-out reward vs training step (mean ± sd over seeds)",
    )
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out_png, dpi=120)
    plt.close(fig)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke test: 1 seed, 30 steps, small sets (no claim)")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--eval-every", type=int, default=25)
    parser.add_argument("--pool", type=int, default=2000)
    parser.add_argument("--held-out", type=int, default=300)
    parser.add_argument("--sft-steps", type=int, default=300)
    parser.add_argument("--prompts-per-step", type=int, default=8)
    parser.add_argument("--generations", type=int, default=8)
    parser.add_argument("--lr", type=float, default=1e-4)
    parser.add_argument("--threshold", type=float, default=0.6)
    parser.add_argument("--arms", nargs="+", default=list(ARMS), choices=list(ARMS))
    parser.add_argument("--sigma", type=float, default=0.3, help="sigma of the gaussian and adaptive arms")
    parser.add_argument("--online-weight", type=float, default=0.0, help="adaptive arm: blend of the reward EMA")
    parser.add_argument("--out", default="benchmarks/results")
    args = parser.parse_args()
    if args.quick:
        args.seeds, args.steps, args.eval_every, args.pool, args.held_out, args.sft_steps = 1, 30, 10, 400, 100, 120
    for arm in list(ARMS):
        if arm not in args.arms:
            del ARMS[arm]
        elif arm in ("gaussian", "adaptive"):
            ARMS[arm]["curriculum_sigma"] = args.sigma
    if "adaptive" in ARMS:
        ARMS["adaptive"]["curriculum_online_weight"] = args.online_weight
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tokenizer = task.route_tokenizer()
    results, started = [], time.perf_counter()
    with tempfile.TemporaryDirectory() as workdir:
        for seed in range(args.seeds):
            pool = task.route_dataset(args.pool, seed=1000 + seed)
            held_out = task.route_dataset(args.held_out, seed=5000 + seed)
            warm, loss = task.warm_start(task.route_model(tokenizer, seed), tokenizer, pool, args.sft_steps, seed)
            pool = pool.add_column("difficulty", task.pass_rate_difficulty(warm, tokenizer, pool, seed=seed))
            start = task.held_out_scores(warm, tokenizer, held_out, task.difficulty_thirds(held_out))
            print(
                f"seed {seed}: warm start loss {loss:.3f}, held-out reward {start['reward']:.3f} "
                f"(easy {start['easy_reward']:.2f}, hard {start['hard_reward']:.2f}); "
                f"difficulty mean {np.mean(pool['difficulty']):.3f}, corr. with proxy "
                f"{np.corrcoef(pool['difficulty'], pool['proxy_difficulty'])[0, 1]:.2f}"
            )
            for arm in ARMS:
                result = run_arm(arm, seed, warm, tokenizer, pool, held_out, args, workdir)
                results.append(result)
                print(
                    f"  {arm:>9}: final reward {result['final_reward']:.3f}, area {result['area']:.3f}, "
                    f"zero-spread groups {result['frac_reward_zero_std']:.2f}, {result['seconds']:.0f} s"
                )
    table, summary = summarise(results, args)
    minutes = (time.perf_counter() - started) / 60
    setting = (
        f"{args.seeds} seed(s) x {args.steps} steps, {args.prompts_per_step} prompts x {args.generations} "
        f"generations per step, lr {args.lr}, sigma {args.sigma}, adaptive online weight {args.online_weight}, "
        f"pool {args.pool}, held-out {args.held_out}; {minutes:.1f} min"
    )
    text = "\n".join(
        [f"# Curriculum efficacy{' (quick smoke run: no claim)' if args.quick else ''}", "", setting, "", table, ""]
    )
    (out / "curriculum_efficacy.md").write_text(text)
    (out / "curriculum_efficacy.json").write_text(
        json.dumps({"setting": setting, "summary": summary, "runs": results}, indent=1)
    )
    plot(results, out / "curriculum_efficacy.png")
    print(text)
    print(f"Wrote {out / 'curriculum_efficacy.md'}, .json and .png")


if __name__ == "__main__":
    main()
