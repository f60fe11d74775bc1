"""Does the curriculum learn faster? TRL's own sampler, uniform, naive, gaussian (SA-GCS), adaptive, the
model-aware learnability and thompson arms and reasoning-gym's level-up rule, measured, in five settings: three on
a task trained from scratch, two on a real pretrained language model.

Within a seed every arm shares the pool, the difficulty column, the starting model, the held-out set and the step
budget; only the sampler differs. Per seed and arm: one CurriculumGRPOTrainer run, the held-out set scored
(greedy) at the start and every ``--eval-every`` steps, and every training group's rewards recorded (by prompt).
Reported per arm over seeds: final held-out score, the hardest level's, the curve's mean (area), completions
generated to reach ``--target`` (the column's scoring included for the arms that read it), zero-spread groups
(all correct / all wrong, first and second half), distinct prompts trained, tokens generated; and the per-seed
differences against the setting's baselines, each criterion against the baseline better at it, with 95%
t-intervals (df = seeds - 1); where the draws went by the pool's level, per half (settings whose pools have
levels); the report, the goal check and the plot are ``efficacy_report.py``.

Settings (``--setting``):

- ``balanced``, ``skewed``, ``skewed-binary``: the route task (``route_task.py``), a model trained from scratch,
  an SFT warm start on the easiest 30% and a pass-rate estimate by the warm-started model; ``balanced`` is the
  route pool as generated with partial credit, ``skewed`` a pool shaped like real RL pools from that estimate
  (~45% solved, ~45% unsolved, ~10% frontier), ``skewed-binary`` the same with an exact-match reward.
- ``smollm2-warm``: addition asked in words of SmolLM2-135M-Instruct (``sums_task.py``), per seed its own pool
  (2+1 to 4+4 digits), held-out set, format warm start and pass-rate column scored on the warm-started model
  (``trl-curriculum score --method pass-rate``); TRL's own sampler (``none``) and ``uniform`` as the baselines.
  Its four first model-aware arms keep the belief's per-visit decay at 1, the default when the campaign began,
  and run once every seed of the other arms has run; the ``-decay-0.5`` arms, with and without the column, run
  today's default. ``--pilot`` runs the baselines only and reports the seed count their spread calls for and
  the target they all reach.
- ``reasoning-gym``: reasoning-gym's ``chain_sum`` over its own levels on SmolLM2-135M-Instruct (no warm start),
  per seed its own pool and held-out set; every curriculum reads the level column (no scoring cost), ``levelup``
  (reasoning-gym's coaching rule) among the arms; the held-out score is the verifier's mean, its success the
  share of exact answers.

    python benchmarks/curriculum_efficacy.py --setting skewed --steps 200          # 6 arms x 5 seeds: ~25 min
    python benchmarks/curriculum_efficacy.py --setting smollm2-warm --pilot        # 2 arms x 3 seeds: ~2.5 h
    python benchmarks/curriculum_efficacy.py --setting smollm2-warm --seeds 8      # the campaign (resumable)
    python benchmarks/curriculum_efficacy.py --setting smollm2-warm --device cuda  # the same on a GPU
    python benchmarks/curriculum_efficacy.py --setting smollm2-warm --report       # the table of the runs so far
    CUDA_VISIBLE_DEVICES=0 python benchmarks/curriculum_efficacy.py --setting smollm2-warm --device cuda &
    CUDA_VISIBLE_DEVICES=1 python benchmarks/curriculum_efficacy.py --setting smollm2-warm --device cuda &
                                                     # one copy per GPU: the copies share the campaign's runs
    python benchmarks/curriculum_efficacy.py --quick    # smoke test (CI): 1 seed, 12 steps, no claim (files _quick)

Each finished run is appended to ``<out>/<stem>.runs.jsonl`` (headed by the job's settings): an interrupted
benchmark resumes where it stopped (in the real-model settings a run killed mid-way, too: it checkpoints at every
held-out scoring under ``<cache>/runs/<stem>/<arm>-<seed>`` and resumes from its latest checkpoint; the folder is
removed once the run's line is written; ``--no-run-checkpoints`` turns it off), a larger ``--seeds`` adds seeds
to the same job, and a job with other settings is refused, naming them; so is a run of an arm whose curriculum
settings (every ``curriculum_*`` field, defaults included) are no longer those it ran with. Copies of the command
started side by side share the job: each run is trained by the copy that locks it first (``claimed_runs``), the
others pass it over and come back to it at the end, taking over (from its checkpoint) a run whose copy died. Writes
``<out>/<stem>.md``, ``.json`` and ``.png`` (held-out score against completions generated).

The arms are ``efficacy_arms.py``, the settings ``efficacy_settings.py``, the runs file, its locks and each run's
progress record ``efficacy_runs.py``, the report ``efficacy_report.py``; this file trains and scores the runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import tempfile
import time
from collections.abc import Sequence
from contextlib import nullcontext
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

import numpy as np  # noqa: E402
import route_task  # noqa: E402
import torch  # noqa: E402
from efficacy_arms import BASE_ARMS, chosen_arms, resolved_arm, resolved_belief  # noqa: E402
from efficacy_report import (  # noqa: E402
    draws_by_level_table,
    goal_report,
    level_table,
    pilot_report,
    plot,
    repick_table,
    spread_and_area,
    summarise,
)
from efficacy_runs import (  # noqa: E402
    RunProgress,
    check_same_start,
    claimed_runs,
    finished_runs,
    job_of,
    record_run,
    run_order,
)
from efficacy_settings import SETTINGS  # noqa: E402
from transformers import TrainerCallback  # noqa: E402
from transformers.trainer_callback import PrinterCallback, ProgressCallback  # noqa: E402

from trl_curriculum import CurriculumGRPOConfig, CurriculumGRPOTrainer  # noqa: E402
from trl_curriculum.config import update_delay_steps  # noqa: E402
from trl_curriculum.files import locked, write_atomic  # noqa: E402
from trl_curriculum.precision import cpu_has_native_bf16  # noqa: E402


class HeldOut(TrainerCallback):
    """Scores the held-out set at the start and every ``every`` optimizer steps (a progress line each time); with
    a ``progress`` record (``RunProgress``), each scoring is saved before the step's checkpoint, and a resumed run
    starts from the saved curve instead of scoring step 0 again. ``on_start`` is handed step 0's scores (a check
    that may stop the run before it trains)."""

    def __init__(self, score, every: int, label: str = "", progress: RunProgress | None = None, on_start=None):
        self.score, self.every, self.label, self.progress = score, every, label, progress
        self.on_start = on_start
        self.curve: list[dict] = [] if progress is None else list(progress.curve)
        self.started = time.perf_counter()

    def elapsed(self) -> float:
        """Seconds of training so far, the interrupted parts of a resumed run included."""
        return (0.0 if self.progress is None else self.progress.seconds) + time.perf_counter() - self.started

    def on_train_begin(self, args, state, control, model=None, **kwargs):
        self.started = time.perf_counter()
        if not self.curve:
            self.curve.append({"step": 0, **self.score(model)})
            self._report(state.max_steps)
            if self.on_start is not None:
                self.on_start(self.curve[0])

    def on_step_end(self, args, state, control, model=None, **kwargs):
        if state.global_step % self.every == 0:
            self.curve.append({"step": state.global_step, **self.score(model)})
            self._report(state.max_steps)
            if self.progress is not None:  # before the trainer saves this step's checkpoint
                self.progress.save(state.global_step, self.curve, self.elapsed())

    def _report(self, max_steps: int) -> None:
        """A progress line for the last scoring (step 0's too: a run starting afresh says so at once)."""
        print(
            f"    {self.label} step {self.curve[-1]['step']}/{max_steps}: held-out "
            f"{self.curve[-1]['reward']:.3f} ({self.elapsed():.0f} s)",
            flush=True,
        )


class GroupRecorder:
    """The setting's reward function, recording every call's rewards by prompt (the pool's ``row_id`` column):
    one call per generation batch, ``num_generations`` consecutive completions per prompt (one process)."""

    def __init__(self, reward, generations: int, groups: list[list[dict]] | None = None):
        self.reward, self.generations = reward, generations
        self.__name__ = reward.__name__  # TRL names its reward columns after it
        self.groups: list[list[dict]] = list(groups or [])  # per call: [{"row", "rewards"}] in batch order

    def __call__(self, completions, row_id, **kwargs):
        rewards = self.reward(completions, **kwargs)
        g = self.generations
        call = []
        for start in range(0, len(rewards), g):
            rows = set(row_id[start : start + g])
            if len(rows) != 1:
                raise RuntimeError(f"A group of {g} completions spans rows {sorted(rows)}: the layout changed.")
            call.append({"row": int(row_id[start]), "rewards": [float(r) for r in rewards[start : start + g]]})
        self.groups.append(call)
        return rewards


def group_statistics(groups: list[list[dict]], top: float = 1.0) -> dict:
    """What the recorded groups say about the prompts a run trained on: zero-spread groups split into all correct
    (every reward ``>= top``) and all wrong (every reward ``<= 0``) by half of the run, distinct prompts, and the
    share of draws that re-picked a prompt whose previous group was all correct."""
    halves = {"first": groups[: len(groups) // 2], "second": groups[len(groups) // 2 :]}
    out = {}
    for half, calls in halves.items():
        flat = [g["rewards"] for call in calls for g in call]
        n = max(len(flat), 1)
        out[f"zero_spread_{half}"] = sum(min(r) == max(r) for r in flat) / n
        out[f"all_correct_{half}"] = sum(min(r) >= top for r in flat) / n
        out[f"all_wrong_{half}"] = sum(max(r) <= 0.0 for r in flat) / n
    last: dict[int, list[float]] = {}
    repicked_solved = draws = 0
    for call in groups:
        for g in call:
            previous = last.get(g["row"])
            repicked_solved += previous is not None and min(previous) >= top
            draws += 1
            last[g["row"]] = g["rewards"]
    out["distinct_prompts"] = len(last)
    out["repicked_solved_share"] = repicked_solved / max(draws, 1)
    return out


# transformers 5.23 renamed gradient checkpointing to activation checkpointing (the old name warns from then on)
CHECKPOINTING_FIELD = next(
    name
    for name in ("activation_checkpointing", "gradient_checkpointing")
    if name in {f.name for f in dataclasses.fields(CurriculumGRPOConfig)}
)


def run_arm(
    arm: str,
    seed: int,
    setting,
    trial: dict,
    args,
    workdir,
    progress: RunProgress | None = None,
    paired: Sequence[dict] = (),
) -> dict:
    """One training run of ``arm`` on ``seed``'s trial. With ``progress``, the run checkpoints at every held-out
    scoring into ``progress.folder`` and resumes from its latest complete checkpoint there. ``paired``: the
    seed's finished runs, whose starting model this run's must be (``check_same_start``, at step 0)."""
    overrides = setting.arm_overrides(arm)
    saving = {} if progress is None else dict(save_strategy="steps", save_steps=args.eval_every, save_total_limit=1)
    config = CurriculumGRPOConfig(
        output_dir=str(Path(workdir) / f"{arm}-{seed}" if progress is None else progress.folder),
        use_cpu=args.device == "cpu",
        bf16=args.bf16,
        # TRL's default recomputes every layer's forward in the backward; this model needs no memory trade, and the
        # gradients are bit-identical without it (benchmarks/gradient_checkpointing.py: 0.84x the time, float32)
        **{CHECKPOINTING_FIELD: False},
        seed=seed,
        data_seed=seed,
        max_steps=args.steps,
        per_device_train_batch_size=args.prompts_per_step * args.generations,
        num_generations=args.generations,
        lr_scheduler_type="constant",
        beta=0.0,
        temperature=1.0,
        logging_steps=1,
        report_to="none",
        disable_tqdm=True,
        **{"save_strategy": "no", **saving},
        **setting.training_config(),
        **overrides,
    )
    held = HeldOut(
        trial["score"],
        args.eval_every,
        label=f"seed {seed} {arm}",
        progress=progress,
        on_start=lambda scores: check_same_start(seed, scores, paired),
    )
    recorder = GroupRecorder(trial["reward"], args.generations, None if progress is None else progress.groups)
    if progress is not None:
        progress.recorder = recorder
    pool = trial["pool"]
    resume = None if progress is None or progress.checkpoint is None else str(progress.checkpoint)
    if resume and held.curve[-1]["step"] >= args.steps:  # killed after its last checkpoint: nothing left to train
        print(f"    seed {seed} {arm}: finished at {resume}", flush=True)
        history = progress.log_history
    else:
        trainer = CurriculumGRPOTrainer(
            model=trial["model"](),
            args=config,
            reward_funcs=recorder,
            train_dataset=pool.add_column("row_id", list(range(len(pool)))),
            processing_class=trial["tokenizer"],
            callbacks=[held],
        )
        for quiet in (PrinterCallback, ProgressCallback):
            trainer.remove_callback(quiet)
        if resume:
            print(f"    seed {seed} {arm}: resuming from {resume} (step {held.curve[-1]['step']})", flush=True)
        trainer.train(resume_from_checkpoint=resume)
        history = trainer.state.log_history
    zero = [h["frac_reward_zero_std"] for h in history if "frac_reward_zero_std" in h]
    lengths = [h["completions/mean_length"] for h in history if "completions/mean_length" in h]
    rewards = [c["reward"] for c in held.curve]
    steps = [c["step"] for c in held.curve]
    per_step = args.prompts_per_step * args.generations
    uses_column = config.curriculum not in ("none", "uniform") and config.difficulty_column is not None
    return {
        "arm": arm,
        "arm_config": resolved_arm(overrides),
        "belief": resolved_belief(overrides),
        "seed": seed,
        "device": args.device,
        "threads": torch.get_num_threads(),  # what the seconds depend on (benchmarks/parallel_runs.py)
        "curve": held.curve,
        "final_reward": rewards[-1],
        "final_success": held.curve[-1]["success"],
        "final_hard_reward": held.curve[-1]["hard_reward"],
        "area": route_task.auc(steps, rewards),
        "completions_per_step": per_step,
        "update_delay_steps": update_delay_steps(config),  # a re-pick within it was drawn before its group was in
        "scoring_completions": trial["scoring_completions"] if uses_column else 0,
        "tokens_generated": float(sum(lengths) * per_step),
        "frac_reward_zero_std": float(np.mean(zero)) if zero else float("nan"),
        "frac_reward_zero_std_per_step": zero,
        "groups": recorder.groups,
        **group_statistics(recorder.groups),
        "train_reward": float(np.mean([h["reward"] for h in history if "reward" in h])),
        "seconds": held.elapsed(),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick",
        action="store_true",
        help="smoke test: 1 seed, 12 steps, float32 unless --bf16, small sets (no claim; its files named _quick)",
    )
    parser.add_argument("--setting", default="balanced", choices=list(SETTINGS), help="pool, model and reward")
    parser.add_argument("--pilot", action="store_true", help="the baselines only: seed count, target")
    parser.add_argument(
        "--report",
        action="store_true",
        help="write the report from the runs file's finished runs and train nothing (a campaign's state so far)",
    )
    parser.add_argument("--seeds", type=int, default=None, help="seeds (default: 5; the real-model settings: 3)")
    parser.add_argument("--steps", type=int, default=None, help="steps per run (default 300; real model 100)")
    parser.add_argument("--eval-every", type=int, default=None, help="held-out scoring interval (25; real model 10)")
    parser.add_argument("--pool", type=int, default=2000, help="route task: pool size")
    parser.add_argument("--held-out", type=int, default=300, help="route task: held-out size")
    parser.add_argument("--pool-per-level", type=int, default=40, help="real model: pool prompts per level")
    parser.add_argument("--held-out-per-level", type=int, default=30, help="real model: held-out prompts per level")
    parser.add_argument("--sft-steps", type=int, default=300, help="route task: warm-start steps")
    parser.add_argument("--prompts-per-step", type=int, default=None, help="unique prompts per step (8; real model 4)")
    parser.add_argument("--generations", type=int, default=8)
    parser.add_argument("--lr", type=float, default=None, help="learning rate (route 1e-4, real model 1e-5)")
    parser.add_argument("--target", type=float, default=None, help="held-out score to reach (a setting default)")
    parser.add_argument("--effect", type=float, default=0.05, help="--pilot: the area effect to size seeds for")
    parser.add_argument(
        "--arms",
        nargs="+",
        default=None,
        choices=list(BASE_ARMS),
        help="the arms to train (default: the setting's); the report covers the setting's arms and these",
    )
    parser.add_argument("--sigma", type=float, default=0.3, help="sigma of the gaussian and adaptive arms")
    parser.add_argument("--online-weight", type=float, default=0.0, help="adaptive arm: blend of the reward EMA")
    parser.add_argument("--device", default="cpu", help="cpu, or cuda on a GPU machine (the same job)")
    parser.add_argument(
        "--threads",
        type=int,
        default=None,
        help="CPU threads of this process (default: torch's, one per core), for copies of the command side by "
        "side on one CPU, which share the campaign's runs as copies on separate GPUs do (on this project's 2-core "
        "machine two one-thread copies trained the real-model campaign no faster than one copy: README, Benchmarks)",
    )
    parser.add_argument(
        "--bf16",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="train under bf16 autocast, TRL's default (--no-bf16: float32, a job of its own, its files named _fp32; "
        "--quick defaults to float32, which trains its tiny model ~10x faster on a CPU without native bfloat16)",
    )
    parser.add_argument(
        "--run-checkpoints",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="checkpoint every run at each held-out scoring under <cache>/runs, so a killed run resumes mid-way "
        "(default: on for the real-model settings, whose runs take most of an hour here)",
    )
    parser.add_argument("--out", default="benchmarks/results")
    parser.add_argument(
        "--cache",
        default=str(Path.home() / ".cache" / "trl_curriculum" / "efficacy"),
        help="where the warm-started models go (large; reused by a resumed campaign)",
    )
    args = parser.parse_args()
    if args.bf16 is None:
        args.bf16 = not args.quick
    real = args.setting in ("smollm2-warm", "reasoning-gym")
    defaults = {"seeds": 3 if real else 5, "steps": 100 if real else 300, "eval_every": 10 if real else 25}
    defaults["prompts_per_step"] = 4 if real else 8
    # before any model is loaded or converted
    if real and args.bf16 and args.device == "cpu" and not args.report and not cpu_has_native_bf16():
        raise SystemExit(
            f"The {args.setting} job trains under bf16 autocast (TRL's default), and this CPU "
            f"({torch.backends.cpu.get_cpu_capability()}) has no native bfloat16 kernels: a run would take many "
            "times as long (benchmarks/cpu_precision.py measures the ratio). Run it on a CPU with native bfloat16 "
            "(AVX-512 or newer) or a GPU, or pass --no-bf16 for a float32 job of its own (its own runs file)."
        )
    for key, value in defaults.items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    if args.threads is not None:
        if args.threads < 1:
            raise SystemExit(f"--threads {args.threads}: a process needs at least one thread.")
        torch.set_num_threads(args.threads)
        os.environ["OMP_NUM_THREADS"] = str(args.threads)  # the column's scoring runs as a command of its own
    if args.quick:
        if real:
            raise SystemExit(
                f"--quick is the route task's CI smoke run; the {args.setting} setting has no quick form."
            )
        if args.report:
            raise SystemExit("--report reads a runs file; the --quick smoke run keeps none.")
        args.seeds, args.steps, args.eval_every, args.pool, args.held_out, args.sft_steps = 1, 12, 4, 400, 100, 120
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    setting = SETTINGS[args.setting](args.setting, args)
    if args.pilot:
        if not hasattr(setting, "pilot_arms"):
            raise SystemExit(f"--pilot sizes a real-model campaign; the {args.setting} setting has none.")
        setting.arms = setting.pilot_arms
    trained_arms, setting.arms = chosen_arms(setting.arms, args.arms)
    for arm in ("gaussian", "adaptive"):
        BASE_ARMS[arm]["curriculum_sigma"] = args.sigma
    BASE_ARMS["adaptive"]["curriculum_online_weight"] = args.online_weight
    target = args.target if args.target is not None else setting.default_target[args.setting]
    # a smoke run's files are its own: never a real job's report, overwritten with a no-claim one
    quick = "_quick" if args.quick else ""
    stem = "curriculum_efficacy" + setting.stem_suffix[args.setting] + quick + ("" if args.bf16 else "_fp32")
    runs_path = out / f"{stem}.runs.jsonl"
    job = job_of(args, setting)

    def arm_config(arm):
        return resolved_arm(setting.arm_overrides(arm))

    runs_folder = Path(args.cache) / "runs" / stem
    # beside the runs file, which copies of the command side by side read and append in turn
    lock_folder = out / ".locks" / stem
    runs_file_lock = lock_folder / "runs-file.lock"

    def finished(read_only: bool = False) -> list[dict]:
        if args.quick:
            return results
        if read_only:
            return finished_runs(runs_path, job, arm_config, read_only=True)
        with locked(runs_file_lock):
            return finished_runs(runs_path, job, arm_config)

    results: list[dict] = [] if args.quick else finished(read_only=args.report)
    done = {(r["arm"], r["seed"]) for r in results}
    if args.report and not results:
        raise SystemExit(f"--report: {runs_path} holds no finished run of this job yet.")
    checkpointing = (real if args.run_checkpoints is None else args.run_checkpoints) and not args.quick
    if checkpointing and args.steps % args.eval_every:
        raise SystemExit(
            f"--run-checkpoints checkpoints at each held-out scoring, so --steps ({args.steps}) must be a multiple "
            f"of --eval-every ({args.eval_every}), or pass --no-run-checkpoints."
        )

    def progress_of(arm, seed):
        identity = {"job": job, "arm": arm, "arm_config": arm_config(arm), "seed": seed, "device": args.device}
        return RunProgress(runs_folder / f"{arm}-{seed}", json.loads(json.dumps(identity)))

    # a finished run's checkpoints (a kill after its line was written) are not needed; a report touches nothing
    for arm, seed in () if args.report else done:
        shutil.rmtree(runs_folder / f"{arm}-{seed}", ignore_errors=True)
    started = time.perf_counter()
    order = [] if args.report else run_order(trained_arms, getattr(setting, "deferred_arms", ()), args.seeds, done)
    with tempfile.TemporaryDirectory() as workdir:
        trial_seed, trial = None, None  # the seed being trained (a copy moves through the seeds in order, twice
        # when the setting defers arms)
        for arm, seed, results in claimed_runs(order, None if args.quick else lock_folder, finished):
            if seed != trial_seed:
                trial_seed, trial = seed, setting.prepare(seed, Path(workdir))
            progress = progress_of(arm, seed) if checkpointing else None
            paired = [r for r in results if r["seed"] == seed]
            result = run_arm(arm, seed, setting, trial, args, workdir, progress, paired)
            if args.quick:
                results.append(result)
            else:
                record_run(runs_path, runs_file_lock, job, arm_config, result)
            if progress is not None:
                shutil.rmtree(progress.folder, ignore_errors=True)
            print(
                f"  seed {seed} {arm:>22}: final {result['final_reward']:.3f}, area {result['area']:.3f}, "
                f"zero-spread groups {result['frac_reward_zero_std']:.2f}, {result['seconds']:.0f} s",
                flush=True,
            )
    # the report: every copy's runs as the file holds them now, written while no copy appends (no older report
    # written over a newer one)
    with nullcontext() if args.quick else locked(runs_file_lock):
        if not args.quick:
            results = finished(read_only=True)
        write_report(results, setting, args, target, out / (stem + ("_pilot" if args.pilot else "")), started)


def write_report(results: list[dict], setting, args, target, stem_out: Path, started: float) -> None:
    """The table, pilot sizing, goal check and level tables of ``results`` into ``stem_out``.md, .json and .png."""
    results = [r for r in results if r["seed"] < args.seeds and r["arm"] in setting.arms]
    table, summary = summarise(results, setting, target)
    minutes = sum(r["seconds"] for r in results) / 60
    described = (
        f"setting {args.setting}: {args.seeds} seed(s) x {args.steps} steps, {args.prompts_per_step} prompts x "
        f"{args.generations} generations per step, lr {setting.training_config()['learning_rate']}, sigma "
        f"{args.sigma}, {'bf16 autocast' if args.bf16 else 'float32'}; {len(results)} of "
        f"{len(setting.arms) * args.seeds} runs finished; training time "
        f"{minutes:.1f} min in all (this invocation {(time.perf_counter() - started) / 60:.1f} min)"
    )
    pilot = pilot_report(results, setting.baselines, args.effect, target) if len(setting.baselines) == 2 else ""
    area_reference = summary["references"].get("area")
    spread = spread_and_area(results, area_reference) if area_reference else ""
    levels = level_table(results, setting.arms)
    repicks = repick_table(results, setting.arms)
    splits = getattr(setting, "splits", None)  # settings whose pools have levels and are built without a model
    draws = ""
    if splits:
        draws = draws_by_level_table(results, setting.arms, lambda seed: np.asarray(splits(seed)[0]["level"]))
    goal = getattr(setting, "goal", None)
    verdict = goal_report(summary, setting.model_aware_arms, goal) if goal and target is not None else ""
    text = "\n".join(
        [f"# Curriculum efficacy{' (quick smoke run: no claim)' if args.quick else ''}", "", described, "", table, ""]
        + ([pilot, ""] if pilot else [])
        + ([spread, ""] if spread else [])
        + ([f"## The goal: {goal['text']}", "", verdict, ""] if verdict else [])
        + (["## Held-out score by level (mean over seeds)", "", levels, ""] if levels else [])
        + (["## Where the draws went, by the pool's level (mean over seeds)", "", draws, ""] if draws else [])
        + (
            ["## Re-picks of a solved prompt, by cause (share of draws, mean over seeds)", "", repicks, ""]
            if repicks
            else []
        )
    )
    write_atomic(stem_out.with_suffix(".md"), text)
    compact = [{k: v for k, v in r.items() if k != "groups"} for r in results]  # the groups stay in the runs file
    write_atomic(
        stem_out.with_suffix(".json"),
        json.dumps({"setting": described, "summary": summary, "runs": compact}, indent=1),
    )
    plot(results, setting.arms, setting.metric, stem_out.with_suffix(".png"))
    print(text)
    print(f"Wrote {stem_out}.md, .json and .png")


if __name__ == "__main__":
    main()
