"""Does the curriculum learn faster? uniform vs naive vs gaussian (SA-GCS) vs adaptive vs the model-aware
learnability and thompson arms, measured, in three settings.

The same task (``route_task.py``), warm start, difficulty estimate, held-out set, seeds and step budget for every
arm; only the sampler differs. Per seed: build the pool and a held-out set, warm-start the model by SFT on the
easiest 30%, estimate each pool prompt's difficulty with the warm-started model (1 - its mean reward over 8
samples), then run CurriculumGRPOTrainer once per arm from that same warm start, scoring the held-out set
(greedy) every ``--eval-every`` steps. Reported per arm, mean +- sd over seeds: final held-out reward and
success, the hard third's reward, the curve's mean (area), steps to reach ``--threshold``, and the mean fraction
of prompt groups with zero reward spread (TRL's ``frac_reward_zero_std``: groups GRPO learns nothing from), the
completions generated to reach the threshold, and the steps each arm takes to reach uniform's final held-out
reward of the same seed (the "same score in fewer steps" figure; paired by seed).

Settings (``--setting``): ``balanced`` (the route pool as generated, partial-credit reward), ``skewed`` (a pool
shaped like real RL pools from the warm-started model's own pass-rate estimate: ~45% solved, ~45% unsolved,
~10% frontier; ``route_task.skewed_pool``) and ``skewed-binary`` (the same with an exact-match reward, where an
unsolved prompt's groups are all empty). The held-out set is the same in every setting; its reward is the
setting's. The model-aware arms read the difficulty on the raw scale, so their prior is the pass-rate estimate.

    python benchmarks/curriculum_efficacy.py --setting skewed --steps 200   # 6 arms x 5 seeds: ~15 min
    python benchmarks/curriculum_efficacy.py --quick    # smoke test (CI): 1 seed, 30 steps, no claim

Writes ``<out>/curriculum_efficacy[_<setting>].md``, ``.json`` and ``.png`` (held-out reward vs step).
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
    # the difficulty is a pass rate over 8 samples: a prior worth those 8 observations
    "learnability": {
        "curriculum": "learnability",
        "curriculum_difficulty_scale": "raw",
        "curriculum_prior_strength": 8.0,
    },
    "thompson": {"curriculum": "thompson", "curriculum_difficulty_scale": "raw", "curriculum_prior_strength": 8.0},
}
SETTINGS = ("balanced", "skewed", "skewed-binary")


class HeldOut(TrainerCallback):
    """Scores the held-out set at the start and every ``every`` optimizer steps."""

    def __init__(self, tokenizer, dataset, every: int, binary: bool):
        self.tokenizer, self.dataset, self.every, self.binary = tokenizer, dataset, every, binary
        self.thirds = task.difficulty_thirds(dataset)
        self.curve: list[dict] = []

    def _score(self, model, step):
        scores = task.held_out_scores(model, self.tokenizer, self.dataset, self.thirds, self.binary)
        self.curve.append({"step": step, **scores})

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
    binary = args.setting.endswith("binary")
    held = HeldOut(tokenizer, held_out, args.eval_every, binary)
    trainer = CurriculumGRPOTrainer(
        model=task.clone(warm),
        args=config,
        reward_funcs=task.make_reward(tokenizer, binary),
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
        "completions_to_threshold": None if reached is None else reached * args.prompts_per_step * args.generations,
        "frac_reward_zero_std": float(np.mean(zero)) if zero else float("nan"),
        "train_reward": float(np.mean([h["reward"] for h in history if "reward" in h])),
        "mu_first_last": [mus[0], mus[-1]] if mus else None,
        "seconds": time.perf_counter() - start,
    }


def mean_se(values) -> str:
    values = [v for v in values if v is not None]
    if len(values) < 2:
        return "n/a"
    return f"{statistics.mean(values):+.3f} ± {statistics.stdev(values) / len(values) ** 0.5:.3f}"


def steps_to_reach(curve: list[dict], level: float) -> int | None:
    return next((c["step"] for c in curve if c["reward"] >= level), None)


def mean_sd(values) -> str:
    values = [v for v in values if v is not None]
    if not values:
        return "n/a"
    sd = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{statistics.mean(values):.3f} ± {sd:.3f}"


def summarise(results: list[dict], args) -> tuple[str, dict]:
    by_arm = {arm: [r for r in results if r["arm"] == arm] for arm in ARMS}
    # the same seed shares pool, warm start and held-out set across arms: paired differences cancel that noise
    baseline = {r["seed"]: r for r in by_arm.get("uniform", [])}
    rows, summary = [], {}
    for arm, runs in by_arm.items():
        reached = [r["steps_to_threshold"] for r in runs]
        hit = [s for s in reached if s is not None]
        paired = [r["area"] - baseline[r["seed"]]["area"] for r in runs if r["seed"] in baseline]
        zero_cut = [
            baseline[r["seed"]]["frac_reward_zero_std"] - r["frac_reward_zero_std"]
            for r in runs
            if r["seed"] in baseline
        ]
        # steps to the score uniform ends at (same seed); uniform itself: the step it first got there
        to_uniform = [
            steps_to_reach(r["curve"], baseline[r["seed"]]["final_reward"]) for r in runs if r["seed"] in baseline
        ]
        summary[arm] = {
            "final_reward": [r["final_reward"] for r in runs],
            "final_success": [r["final_success"] for r in runs],
            "final_hard_reward": [r["final_hard_reward"] for r in runs],
            "area": [r["area"] for r in runs],
            "area_minus_uniform": paired,
            "steps_to_threshold": reached,
            "completions_to_threshold": [r["completions_to_threshold"] for r in runs],
            "steps_to_uniform_final": to_uniform,
            "frac_reward_zero_std": [r["frac_reward_zero_std"] for r in runs],
            "zero_std_cut_vs_uniform": zero_cut,
        }
        steps_cell = f"{statistics.mean(hit):.0f} ({len(hit)}/{len(runs)} seeds)" if hit else f"never (0/{len(runs)})"
        completions = [c for c in summary[arm]["completions_to_threshold"] if c is not None]
        reached_uniform = [s for s in to_uniform if s is not None]
        uniform_cell = (
            f"{statistics.mean(reached_uniform):.0f} ({len(reached_uniform)}/{len(to_uniform)})"
            if reached_uniform
            else f"never (0/{len(to_uniform)})"
        )
        completions_cell = f"{statistics.mean(completions):,.0f}" if completions else "-"
        cells = [
            mean_sd(summary[arm]["final_reward"]),
            mean_sd(summary[arm]["final_hard_reward"]),
            mean_sd(summary[arm]["area"]),
            mean_se(paired) if arm != "uniform" else "-",
            steps_cell,
            completions_cell,
            uniform_cell,
            mean_sd(summary[arm]["frac_reward_zero_std"]),
        ]
        rows.append(f"| {arm} | " + " | ".join(cells) + " |")
    header = (
        f"| arm | final held-out reward | hard-third reward | curve mean (area) | area - uniform (paired, ± s.e.) | "
        f"steps to reward >= {args.threshold} | completions to it | steps to uniform's final reward | "
        "frac_reward_zero_std |\n|---|---|---|---|---|---|---|---|---|"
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
    parser.add_argument(
        "--threshold",
        type=float,
        default=None,
        help="held-out reward to reach (default: 0.6 with partial credit, 0.4 exact-match)",
    )
    parser.add_argument("--setting", default="balanced", choices=SETTINGS, help="pool shape and reward (see above)")
    parser.add_argument("--arms", nargs="+", default=list(ARMS), choices=list(ARMS))
    parser.add_argument("--sigma", type=float, default=0.3, help="sigma of the gaussian and adaptive arms")
    parser.add_argument("--online-weight", type=float, default=0.0, help="adaptive arm: blend of the reward EMA")
    parser.add_argument("--out", default="benchmarks/results")
    args = parser.parse_args()
    if args.quick:
        args.seeds, args.steps, args.eval_every, args.pool, args.held_out, args.sft_steps = 1, 30, 10, 400, 100, 120
    binary = args.setting.endswith("binary")
    if args.threshold is None:
        args.threshold = 0.4 if binary else 0.6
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
            skewed = args.setting.startswith("skewed")
            candidates = task.route_dataset(int(args.pool * (2.5 if skewed else 1)), seed=1000 + seed)
            held_out = task.route_dataset(args.held_out, seed=5000 + seed)
            warm, loss = task.warm_start(
                task.route_model(tokenizer, seed), tokenizer, candidates, args.sft_steps, seed
            )
            difficulty = task.pass_rate_difficulty(warm, tokenizer, candidates, seed=seed, binary=binary)
            if skewed:
                pool, composition = task.skewed_pool(candidates, difficulty, args.pool, seed)
                print(f"seed {seed}: skewed pool {composition}")
            else:
                pool = candidates.add_column("difficulty", difficulty)
            start = task.held_out_scores(warm, tokenizer, held_out, task.difficulty_thirds(held_out), binary)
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
        f"setting {args.setting}: {args.seeds} seed(s) x {args.steps} steps, {args.prompts_per_step} prompts x "
        f"{args.generations} generations per step, lr {args.lr}, sigma {args.sigma}, "
        f"adaptive online weight {args.online_weight}, pool {args.pool}, held-out {args.held_out}; {minutes:.1f} min"
    )
    text = "\n".join(
        [f"# Curriculum efficacy{' (quick smoke run: no claim)' if args.quick else ''}", "", setting, "", table, ""]
    )
    stem = "curriculum_efficacy" + ("" if args.setting == "balanced" else f"_{args.setting.replace('-', '_')}")
    (out / f"{stem}.md").write_text(text)
    (out / f"{stem}.json").write_text(json.dumps({"setting": setting, "summary": summary, "runs": results}, indent=1))
    plot(results, out / f"{stem}.png")
    print(text)
    print(f"Wrote {out / stem}.md, .json and .png")


if __name__ == "__main__":
    main()
