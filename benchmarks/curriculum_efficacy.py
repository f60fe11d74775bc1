"""Does the curriculum learn faster? uniform vs naive vs gaussian (SA-GCS) vs adaptive vs the model-aware
learnability and thompson arms, measured, in four settings: three on a task trained from scratch, one on a real
pretrained language model.

The same pool, difficulty column, starting model, held-out set, seeds and step budget for every arm of a
setting; only the sampler differs. Per seed: run CurriculumGRPOTrainer once per arm, scoring the held-out set
(greedy) at the start and every ``--eval-every`` steps. Reported per arm, mean +- sd over seeds: final held-out
score, the hardest level's, the curve's mean (area), steps and completions to reach ``--threshold`` and to reach
uniform's final score of the same seed (the "same score for fewer completions" figure; paired by seed), and
``frac_reward_zero_std`` (groups GRPO learns nothing from), with paired differences against uniform (+- s.e.).

Settings (``--setting``):

- ``balanced``, ``skewed``, ``skewed-binary``: the route task (``route_task.py``), a model trained from scratch,
  an SFT warm start on the easiest 30% and a pass-rate estimate by the warm-started model; ``balanced`` is the
  route pool as generated with partial credit, ``skewed`` a pool shaped like real RL pools from that estimate
  (~45% solved, ~45% unsolved, ~10% frontier), ``skewed-binary`` the same with an exact-match reward.
- ``smollm2``: addition asked in words of SmolLM2-135M-Instruct (``sums_task.py``; the real model from
  ``trl_curriculum.pretrained``, full fine-tune, no warm start), a binary last-integer reward, the difficulty
  column from ``trl-curriculum score --method pass-rate`` with the same model (its cost in completions is
  reported beside the arms that use it), and two more arms that use no column at all.

    python benchmarks/curriculum_efficacy.py --setting skewed --steps 200   # 6 arms x 5 seeds: ~25 min
    python benchmarks/curriculum_efficacy.py --setting smollm2               # 6 arms x 3 seeds x 40 steps: ~3.5 h
    python benchmarks/curriculum_efficacy.py --quick    # smoke test (CI): 1 seed, 30 steps, no claim

Each finished run is appended to ``<out>/<stem>.runs.jsonl`` (headed by the job's settings): an interrupted
benchmark resumes where it stopped, a larger ``--seeds`` adds seeds to the same job, and a job with other
settings is refused, naming them. Writes ``<out>/<stem>.md``, ``.json`` and ``.png`` (held-out score against
completions generated).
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
import route_task  # noqa: E402
from transformers import TrainerCallback  # noqa: E402
from transformers.trainer_callback import PrinterCallback, ProgressCallback  # noqa: E402

from trl_curriculum import CurriculumGRPOConfig, CurriculumGRPOTrainer  # noqa: E402
from trl_curriculum.plots import plt  # noqa: E402

BASE_ARMS = {
    "uniform": {"curriculum": "uniform"},
    "naive": {"curriculum": "naive"},
    "gaussian": {"curriculum": "gaussian", "curriculum_mu0": 0.0, "curriculum_sigma": 0.3},
    "adaptive": {"curriculum": "adaptive", "curriculum_mu0": 0.0, "curriculum_sigma": 0.3, "curriculum_eta": 0.05},
    "learnability": {"curriculum": "learnability"},
    "thompson": {"curriculum": "thompson"},
    # the model-aware arms with no difficulty column: Jeffreys' prior, only what training observes
    "learnability-no-column": {"curriculum": "learnability", "difficulty_column": None},
    "thompson-no-column": {"curriculum": "thompson", "difficulty_column": None},
    # the column's prior worth 2 observations instead of the 8 samples it was estimated from: a test of the
    # reading that the starting model's pass rates go stale faster than training revisits the prompts
    "learnability-prior2": {"curriculum": "learnability", "curriculum_prior_strength": 2.0},
    "thompson-prior2": {"curriculum": "thompson", "curriculum_prior_strength": 2.0},
}


class HeldOut(TrainerCallback):
    """Scores the held-out set at the start and every ``every`` optimizer steps."""

    def __init__(self, score, every: int):
        self.score, self.every = score, every
        self.curve: list[dict] = []

    def on_train_begin(self, args, state, control, model=None, **kwargs):
        self.curve.append({"step": 0, **self.score(model)})

    def on_step_end(self, args, state, control, model=None, **kwargs):
        if state.global_step % self.every == 0:
            self.curve.append({"step": state.global_step, **self.score(model)})


class RouteSetting:
    """The route task trained from scratch (``route_task.py``)."""

    stem_suffix = {"balanced": "", "skewed": "_skewed", "skewed-binary": "_skewed_binary"}
    arms = ("uniform", "naive", "gaussian", "adaptive", "learnability", "thompson")
    metric = "held-out reward (greedy)"

    def __init__(self, name: str, args):
        self.name, self.args = name, args
        self.binary = name.endswith("binary")
        self.skewed = name.startswith("skewed")
        self.tokenizer = route_task.route_tokenizer()
        self.threshold = args.threshold if args.threshold is not None else (0.4 if self.binary else 0.6)

    def arm_config(self, arm: str) -> dict:
        config = dict(BASE_ARMS[arm])
        if arm in ("learnability", "thompson"):
            # the column is a pass rate over 8 samples (added by hand, so not tagged): say so
            config.update(curriculum_difficulty_scale="raw", curriculum_prior_strength=8.0)
        return config

    def training_config(self) -> dict:
        return {"max_completion_length": 4, "learning_rate": self.args.lr or 1e-4}

    def prepare(self, seed: int, workdir: Path) -> dict:
        args = self.args
        candidates = route_task.route_dataset(int(args.pool * (2.5 if self.skewed else 1)), seed=1000 + seed)
        held_out = route_task.route_dataset(args.held_out, seed=5000 + seed)
        tokenizer = self.tokenizer
        warm, loss = route_task.warm_start(
            route_task.route_model(tokenizer, seed), tokenizer, candidates, args.sft_steps, seed
        )
        difficulty = route_task.pass_rate_difficulty(warm, tokenizer, candidates, seed=seed, binary=self.binary)
        note = ""
        if self.skewed:
            pool, composition = route_task.skewed_pool(candidates, difficulty, args.pool, seed)
            note = f"skewed pool {composition}; "
        else:
            pool = candidates.add_column("difficulty", difficulty)
        thirds = route_task.difficulty_thirds(held_out)

        def score(model):
            return route_task.held_out_scores(model, tokenizer, held_out, thirds, self.binary)

        start = score(warm)
        print(
            f"seed {seed}: {note}warm start loss {loss:.3f}, held-out reward {start['reward']:.3f} "
            f"(easy {start['easy_reward']:.2f}, hard {start['hard_reward']:.2f}); difficulty mean "
            f"{np.mean(pool['difficulty']):.3f}, corr. with proxy "
            f"{np.corrcoef(pool['difficulty'], pool['proxy_difficulty'])[0, 1]:.2f}",
            flush=True,
        )
        return {
            "model": lambda: route_task.clone(warm),
            "tokenizer": tokenizer,
            "pool": pool,
            "reward": route_task.make_reward(tokenizer, self.binary),
            "score": score,
            "scoring_completions": 0,
        }


class SumsSetting:
    """Addition on SmolLM2-135M-Instruct (``sums_task.py``); pool and column shared by every seed."""

    stem_suffix = {"smollm2": "_smollm2"}
    arms = ("uniform", "gaussian", "learnability", "thompson", "learnability-no-column", "thompson-no-column")
    metric = "held-out accuracy (greedy)"
    completion_tokens = 16
    score_samples = 8

    def __init__(self, name: str, args):
        import sums_task
        from transformers import AutoTokenizer

        from trl_curriculum.pretrained import real_model_path

        self.name, self.args, self.task = name, args, sums_task
        self.model_path = real_model_path()
        self.tokenizer = AutoTokenizer.from_pretrained(self.model_path)
        self.threshold = args.threshold if args.threshold is not None else 0.5
        self.held_out = sums_task.sums_dataset(args.held_out_per_level, seed=5000)
        self.pool = sums_task.sums_dataset(args.pool_per_level, seed=1000, exclude=sums_task.questions(self.held_out))
        self._scored = None

    def arm_config(self, arm: str) -> dict:
        return dict(BASE_ARMS[arm])  # the column is tagged as a pass rate: raw scale, 8 observations, by default

    def training_config(self) -> dict:
        return {"max_completion_length": self.completion_tokens, "learning_rate": self.args.lr or 1e-5}

    def prepare(self, seed: int, workdir: Path) -> dict:
        from transformers import AutoModelForCausalLM

        if self._scored is None:
            folder = Path(self.args.out) / "smollm2_pool_scores"
            self._scored = self.task.pass_rate_column(
                self.model_path, self.pool, folder, self.score_samples, self.completion_tokens
            )
            d = np.asarray(self._scored["difficulty"])
            levels = np.asarray(self.pool["level"])
            by_level = ", ".join(f"level {lv} {1 - d[levels == lv].mean():.2f}" for lv in self.task.LEVELS)
            print(
                f"pool: {len(d)} prompts; pass rate at temperature 1 ({self.score_samples} samples): never solved "
                f"{(d == 1).mean():.0%}, always {(d == 0).mean():.0%}, in between {((d > 0) & (d < 1)).mean():.0%}; "
                f"mean by level: {by_level}",
                flush=True,
            )
        tokenizer = self.tokenizer

        def score(model):
            return self.task.held_out_scores(model, tokenizer, self.held_out, self.completion_tokens)

        return {
            "model": lambda: AutoModelForCausalLM.from_pretrained(self.model_path),
            "tokenizer": tokenizer,
            "pool": self._scored,
            "reward": self.task.last_integer_reward,
            "score": score,
            "scoring_completions": len(self.pool) * self.score_samples,
        }


SETTINGS = {"balanced": RouteSetting, "skewed": RouteSetting, "skewed-binary": RouteSetting, "smollm2": SumsSetting}


def run_arm(arm: str, seed: int, setting, trial: dict, args, workdir) -> dict:
    config = CurriculumGRPOConfig(
        output_dir=str(Path(workdir) / f"{arm}-{seed}"),
        use_cpu=True,
        seed=seed,
        data_seed=seed,
        max_steps=args.steps,
        per_device_train_batch_size=args.prompts_per_step * args.generations,
        num_generations=args.generations,
        lr_scheduler_type="constant",
        beta=0.0,
        temperature=1.0,
        logging_steps=1,
        save_strategy="no",
        report_to="none",
        disable_tqdm=True,
        **setting.training_config(),
        **setting.arm_config(arm),
    )
    held = HeldOut(trial["score"], args.eval_every)
    trainer = CurriculumGRPOTrainer(
        model=trial["model"](),
        args=config,
        reward_funcs=trial["reward"],
        train_dataset=trial["pool"],
        processing_class=trial["tokenizer"],
        callbacks=[held],
    )
    for quiet in (PrinterCallback, ProgressCallback):
        trainer.remove_callback(quiet)
    start = time.perf_counter()
    trainer.train()
    history = trainer.state.log_history
    zero = [h["frac_reward_zero_std"] for h in history if "frac_reward_zero_std" in h]
    rewards = [c["reward"] for c in held.curve]
    steps = [c["step"] for c in held.curve]
    per_step = args.prompts_per_step * args.generations
    reached = steps_to_reach(held.curve, setting.threshold)
    uses_column = arm != "uniform" and config.difficulty_column is not None
    return {
        "arm": arm,
        "arm_config": setting.arm_config(arm),
        "seed": seed,
        "curve": held.curve,
        "final_reward": rewards[-1],
        "final_success": held.curve[-1]["success"],
        "final_hard_reward": held.curve[-1]["hard_reward"],
        "area": route_task.auc(steps, rewards),
        "steps_to_threshold": reached,
        "completions_to_threshold": None if reached is None else reached * per_step,
        "completions_per_step": per_step,
        "scoring_completions": trial["scoring_completions"] if uses_column else 0,
        "frac_reward_zero_std": float(np.mean(zero)) if zero else float("nan"),
        "frac_reward_zero_std_per_step": zero,
        "train_reward": float(np.mean([h["reward"] for h in history if "reward" in h])),
        "seconds": time.perf_counter() - start,
    }


def steps_to_reach(curve: list[dict], level: float) -> int | None:
    return next((c["step"] for c in curve if c["reward"] >= level), None)


def mean_se(values) -> str:
    values = [v for v in values if v is not None]
    if len(values) < 2:
        return "n/a"
    return f"{statistics.mean(values):+.3f} ± {statistics.stdev(values) / len(values) ** 0.5:.3f}"


def mean_sd(values) -> str:
    values = [v for v in values if v is not None]
    if not values:
        return "n/a"
    sd = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{statistics.mean(values):.3f} ± {sd:.3f}"


def reached_cell(values: list, scale: int = 1) -> str:
    hit = [v for v in values if v is not None]
    if not hit:
        return f"never (0/{len(values)})"
    return f"{statistics.mean(hit) * scale:,.0f} ({len(hit)}/{len(values)})"


def summarise(results: list[dict], setting, args) -> tuple[str, dict]:
    arms = [arm for arm in setting.arms if any(r["arm"] == arm for r in results)]
    by_arm = {arm: [r for r in results if r["arm"] == arm] for arm in arms}
    # the same seed shares pool, starting model and held-out set across arms: paired differences cancel that
    baseline = {r["seed"]: r for r in by_arm.get("uniform", [])}
    rows, summary = [], {}
    for arm, runs in by_arm.items():
        paired = [r for r in runs if r["seed"] in baseline]
        to_uniform = [steps_to_reach(r["curve"], baseline[r["seed"]]["final_reward"]) for r in paired]
        # completions to uniform's final score relative to uniform's own (paired: the seed's uniform run)
        ratio = []
        for r, s in zip(paired, to_uniform):
            own = steps_to_reach(baseline[r["seed"]]["curve"], baseline[r["seed"]]["final_reward"])
            ratio.append(None if s is None or not own else s / own)
        summary[arm] = {
            "final_reward": [r["final_reward"] for r in runs],
            "final_hard_reward": [r["final_hard_reward"] for r in runs],
            "area": [r["area"] for r in runs],
            "area_minus_uniform": [r["area"] - baseline[r["seed"]]["area"] for r in paired],
            "final_minus_uniform": [r["final_reward"] - baseline[r["seed"]]["final_reward"] for r in paired],
            "steps_to_threshold": [r["steps_to_threshold"] for r in runs],
            "steps_to_uniform_final": to_uniform,
            "completions_ratio_to_uniform_final": ratio,
            "frac_reward_zero_std": [r["frac_reward_zero_std"] for r in runs],
            "zero_std_cut_vs_uniform": [
                baseline[r["seed"]]["frac_reward_zero_std"] - r["frac_reward_zero_std"] for r in paired
            ],
            "scoring_completions": runs[0]["scoring_completions"],
            "seconds": [r["seconds"] for r in runs],
        }
        per_step = runs[0]["completions_per_step"]
        cells = [
            mean_sd(summary[arm]["final_reward"]),
            mean_sd(summary[arm]["final_hard_reward"]),
            mean_se(summary[arm]["final_minus_uniform"]) if arm != "uniform" else "-",
            mean_sd(summary[arm]["area"]),
            mean_se(summary[arm]["area_minus_uniform"]) if arm != "uniform" else "-",
            reached_cell(summary[arm]["steps_to_threshold"], per_step),
            reached_cell(to_uniform, per_step),
            (mean_sd(ratio) + f" ({sum(v is not None for v in ratio)}/{len(ratio)})") if arm != "uniform" else "1",
            mean_sd(summary[arm]["frac_reward_zero_std"]),
            mean_se(summary[arm]["zero_std_cut_vs_uniform"]) if arm != "uniform" else "-",
            f"{summary[arm]['scoring_completions']:,}" if summary[arm]["scoring_completions"] else "-",
        ]
        rows.append(f"| {arm} | " + " | ".join(cells) + " |")
    header = (
        f"| arm | final {setting.metric} | hardest level | final - uniform (paired, ± s.e.) | curve mean (area) | "
        "area - uniform (paired, ± s.e.) | "
        f"completions to {setting.threshold} (seeds) | completions to uniform's final (seeds) | "
        "x uniform's completions to it (paired) | frac_reward_zero_std | zero-spread cut vs uniform (± s.e.) | "
        "scoring completions |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
    )
    return header + "\n" + "\n".join(rows), summary


def level_table(results: list[dict], setting) -> str:
    """Held-out score by level at each evaluation, mean over seeds (settings whose scores have levels)."""
    keys = sorted(k for k in results[0]["curve"][0] if k.startswith("level"))
    if not keys:
        return ""
    lines = ["| arm | step | " + " | ".join(keys) + " | all |", "|---|---|" + "---|" * (len(keys) + 1)]
    for arm in setting.arms:
        curves = [r["curve"] for r in results if r["arm"] == arm]
        if not curves:
            continue
        for i, point in enumerate(curves[0]):
            values = [np.mean([c[i][k] for c in curves]) for k in keys + ["reward"]]
            lines.append(f"| {arm} | {point['step']} | " + " | ".join(f"{v:.3f}" for v in values) + " |")
    return "\n".join(lines)


def plot(results: list[dict], setting, out_png: Path) -> None:
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for arm in setting.arms:
        runs = [r for r in results if r["arm"] == arm]
        if not runs:
            continue
        completions = [c["step"] * runs[0]["completions_per_step"] for c in runs[0]["curve"]]
        values = np.array([[c["reward"] for c in r["curve"]] for r in runs])
        mean, sd = values.mean(0), values.std(0)
        ax.plot(completions, mean, label=arm, lw=1.8)
        ax.fill_between(completions, mean - sd, mean + sd, alpha=0.12)
    ax.set(
        xlabel="completions generated in training",
        ylabel=setting.metric,
        title=f"{setting.metric} vs completions (mean ± sd over seeds)",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_png, dpi=120)
    plt.close(fig)


def job_of(args) -> dict:
    keys = ("setting", "steps", "eval_every", "prompts_per_step", "generations", "lr", "sigma")
    job = {k: getattr(args, k) for k in keys}
    if args.setting == "smollm2":
        job.update(pool_per_level=args.pool_per_level, held_out_per_level=args.held_out_per_level)
    else:
        job.update(pool=args.pool, held_out=args.held_out, sft_steps=args.sft_steps, online_weight=args.online_weight)
    return job


def finished_runs(path: Path, job: dict, arm_config) -> list[dict]:
    """Runs a previous invocation of the same job finished; another job's file is refused, naming the change, and
    so is a run of an arm whose settings (``arm_config(arm)``) are no longer those it ran with."""
    if not path.exists():
        path.write_text(json.dumps({"job": job}) + "\n")
        return []
    lines = path.read_text().splitlines()
    saved = json.loads(lines[0]).get("job") if lines else None
    if saved != job:
        saved = saved or {}
        changed = sorted(k for k in set(saved) | set(job) if saved.get(k) != job.get(k))
        raise SystemExit(
            f"{path} holds runs of another job (differs in {changed}: {[saved.get(k) for k in changed]} there, "
            f"{[job.get(k) for k in changed]} now). Use another --out, or delete the file to start over."
        )
    runs = []
    for line in lines[1:]:
        try:
            runs.append(json.loads(line))
        except json.JSONDecodeError:
            break  # a torn last line: that run is done again
    for run in runs:  # an arm is reused by name only while it still means the same settings
        now = json.loads(json.dumps(arm_config(run["arm"]))) if run["arm"] in BASE_ARMS else None
        if run.get("arm_config") != now:
            raise SystemExit(
                f"{path} holds arm {run['arm']!r} (seed {run['seed']}) run with {run.get('arm_config')}, but "
                f"the arm is now {now}. Use another --out, or delete its lines to run it again."
            )
    return runs


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke test: 1 seed, 30 steps, small sets (no claim)")
    parser.add_argument("--setting", default="balanced", choices=list(SETTINGS), help="pool, model and reward")
    parser.add_argument("--seeds", type=int, default=None, help="seeds (default: 5; smollm2: 3)")
    parser.add_argument("--steps", type=int, default=None, help="optimizer steps per run (default 300; smollm2 40)")
    parser.add_argument("--eval-every", type=int, default=None, help="held-out evaluation interval (25; smollm2 5)")
    parser.add_argument("--pool", type=int, default=2000, help="route task: pool size")
    parser.add_argument("--held-out", type=int, default=300, help="route task: held-out size")
    parser.add_argument("--pool-per-level", type=int, default=32, help="smollm2: pool prompts per level")
    parser.add_argument("--held-out-per-level", type=int, default=24, help="smollm2: held-out prompts per level")
    parser.add_argument("--sft-steps", type=int, default=300, help="route task: warm-start steps")
    parser.add_argument("--prompts-per-step", type=int, default=None, help="unique prompts per step (8; smollm2 4)")
    parser.add_argument("--generations", type=int, default=8)
    parser.add_argument("--lr", type=float, default=None, help="learning rate (route 1e-4, smollm2 1e-5)")
    parser.add_argument("--threshold", type=float, default=None, help="held-out score to reach")
    parser.add_argument("--arms", nargs="+", default=None, choices=list(BASE_ARMS), help="default: the setting's")
    parser.add_argument("--sigma", type=float, default=0.3, help="sigma of the gaussian and adaptive arms")
    parser.add_argument("--online-weight", type=float, default=0.0, help="adaptive arm: blend of the reward EMA")
    parser.add_argument("--out", default="benchmarks/results")
    args = parser.parse_args()
    real = args.setting == "smollm2"
    defaults = {"seeds": 3 if real else 5, "steps": 40 if real else 300, "eval_every": 5 if real else 25}
    defaults["prompts_per_step"] = 4 if real else 8
    for key, value in defaults.items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    if args.quick:
        if real:
            raise SystemExit("--quick is the route task's CI smoke run; the smollm2 setting has no quick form.")
        args.seeds, args.steps, args.eval_every, args.pool, args.held_out, args.sft_steps = 1, 30, 10, 400, 100, 120
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    setting = SETTINGS[args.setting](args.setting, args)
    if args.arms:
        setting.arms = tuple(a for a in setting.arms if a in args.arms) + tuple(
            a for a in args.arms if a not in setting.arms
        )
    if "gaussian" in BASE_ARMS:
        BASE_ARMS["gaussian"]["curriculum_sigma"] = BASE_ARMS["adaptive"]["curriculum_sigma"] = args.sigma
    BASE_ARMS["adaptive"]["curriculum_online_weight"] = args.online_weight
    stem = "curriculum_efficacy" + setting.stem_suffix[args.setting]
    runs_path = out / f"{stem}.runs.jsonl"
    job = job_of(args)
    results = [] if args.quick else finished_runs(runs_path, job, setting.arm_config)
    done = {(r["arm"], r["seed"]) for r in results}
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as workdir:
        for seed in range(args.seeds):
            todo = [arm for arm in setting.arms if (arm, seed) not in done]
            if not todo:
                continue
            trial = setting.prepare(seed, Path(workdir))
            for arm in todo:
                result = run_arm(arm, seed, setting, trial, args, workdir)
                results.append(result)
                if not args.quick:
                    with open(runs_path, "a") as f:
                        f.write(json.dumps(result) + "\n")
                print(
                    f"  seed {seed} {arm:>22}: final {result['final_reward']:.3f}, area {result['area']:.3f}, "
                    f"zero-spread groups {result['frac_reward_zero_std']:.2f}, {result['seconds']:.0f} s",
                    flush=True,
                )
    results = [r for r in results if r["seed"] < args.seeds and r["arm"] in setting.arms]
    table, summary = summarise(results, setting, args)
    minutes = sum(r["seconds"] for r in results) / 60
    described = (
        f"setting {args.setting}: {args.seeds} seed(s) x {args.steps} steps, {args.prompts_per_step} prompts x "
        f"{args.generations} generations per step, lr {setting.training_config()['learning_rate']}, sigma "
        f"{args.sigma}; training time {minutes:.1f} min in all "
        f"(this invocation {(time.perf_counter() - started) / 60:.1f} min)"
    )
    levels = level_table(results, setting)
    text = "\n".join(
        [f"# Curriculum efficacy{' (quick smoke run: no claim)' if args.quick else ''}", "", described, "", table, ""]
        + (["## Held-out score by level (mean over seeds)", "", levels, ""] if levels else [])
    )
    (out / f"{stem}.md").write_text(text)
    (out / f"{stem}.json").write_text(
        json.dumps({"setting": described, "summary": summary, "runs": results}, indent=1)
    )
    plot(results, setting, out / f"{stem}.png")
    print(text)
    print(f"Wrote {out / stem}.md, .json and .png")


if __name__ == "__main__":
    main()
