"""Does the curriculum learn faster? TRL's own sampler, uniform, naive, gaussian (SA-GCS), adaptive and the
model-aware learnability and thompson arms, measured, in four settings: three on a task trained from scratch, one
on a real pretrained language model.

Within a seed every arm shares the pool, the difficulty column, the starting model, the held-out set and the step
budget; only the sampler differs. Per seed and arm: one CurriculumGRPOTrainer run, the held-out set scored
(greedy) at the start and every ``--eval-every`` steps, and every training group's rewards recorded (by prompt).
Reported per arm over seeds: final held-out score, the hardest level's, the curve's mean (area), completions
generated to reach ``--target`` (the column's scoring included for the arms that read it), zero-spread groups
(all correct / all wrong, first and second half), distinct prompts trained, tokens generated; and the per-seed
differences against the setting's baselines, each criterion against the baseline better at it, with 95%
t-intervals (df = seeds - 1); the report, the goal check and the plot are ``efficacy_report.py``.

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
  today's default. ``--pilot`` runs the baselines only and reports the seed count their spread calls for.

    python benchmarks/curriculum_efficacy.py --setting skewed --steps 200          # 6 arms x 5 seeds: ~25 min
    python benchmarks/curriculum_efficacy.py --setting smollm2-warm --pilot        # 2 arms x 3 seeds: ~2.5 h
    python benchmarks/curriculum_efficacy.py --setting smollm2-warm --seeds 8      # the campaign (resumable)
    python benchmarks/curriculum_efficacy.py --setting smollm2-warm --device cuda  # the same on a GPU
    python benchmarks/curriculum_efficacy.py --setting smollm2-warm --report       # the table of the runs so far
    CUDA_VISIBLE_DEVICES=0 python benchmarks/curriculum_efficacy.py --setting smollm2-warm --device cuda &
    CUDA_VISIBLE_DEVICES=1 python benchmarks/curriculum_efficacy.py --setting smollm2-warm --device cuda &
                                                     # one copy per GPU: the copies share the campaign's runs
    python benchmarks/curriculum_efficacy.py --quick    # smoke test (CI): 1 seed, 30 steps, no claim

Each finished run is appended to ``<out>/<stem>.runs.jsonl`` (headed by the job's settings): an interrupted
benchmark resumes where it stopped (in the real-model settings a run killed mid-way, too: it checkpoints at every
held-out scoring under ``<cache>/runs/<stem>/<arm>-<seed>`` and resumes from its latest checkpoint; the folder is
removed once the run's line is written; ``--no-run-checkpoints`` turns it off), a larger ``--seeds`` adds seeds
to the same job, and a job with other settings is refused, naming them; so is a run of an arm whose curriculum
settings (every ``curriculum_*`` field, defaults included) are no longer those it ran with. Copies of the command
started side by side share the job: each run is trained by the copy that locks it first (``claimed_runs``), the
others pass it over and come back to it at the end, taking over (from its checkpoint) a run whose copy died. Writes
``<out>/<stem>.md``, ``.json`` and ``.png`` (held-out score against completions generated).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import nullcontext
from pathlib import Path
from types import SimpleNamespace

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

import numpy as np  # noqa: E402
import route_task  # noqa: E402
import torch  # noqa: E402
from efficacy_report import goal_report, level_table, pilot_report, plot, repick_table, summarise  # noqa: E402
from transformers import TrainerCallback  # noqa: E402
from transformers.trainer_callback import PrinterCallback, ProgressCallback  # noqa: E402

from trl_curriculum import CurriculumGRPOConfig, CurriculumGRPOTrainer  # noqa: E402
from trl_curriculum.config import (  # noqa: E402
    CURRICULUM_SETTINGS,
    MODEL_AWARE,
    belief_settings,
    update_delay_steps,
)
from trl_curriculum.files import append_line, cut_torn_tail, locked, write_atomic  # noqa: E402
from trl_curriculum.precision import cpu_has_native_bf16  # noqa: E402

BASE_ARMS = {
    "none": {"curriculum": "none"},  # TRL's own sampler: a fresh permutation of the pool every epoch
    "uniform": {"curriculum": "uniform"},
    "naive": {"curriculum": "naive"},
    "gaussian": {"curriculum": "gaussian", "curriculum_mu0": 0.0, "curriculum_sigma": 0.3},
    "adaptive": {"curriculum": "adaptive", "curriculum_mu0": 0.0, "curriculum_sigma": 0.3, "curriculum_eta": 0.05},
    "learnability": {"curriculum": "learnability"},
    "thompson": {"curriculum": "thompson"},
    "levelup": {"curriculum": "levelup"},  # reasoning-gym's coaching rule over the levels
    # the model-aware arms with no difficulty column: what training observes, pooled over the whole pool
    "learnability-no-column": {"curriculum": "learnability", "difficulty_column": None},
    "thompson-no-column": {"curriculum": "thompson", "difficulty_column": None},
    # the per-visit decay the trainer's defaults now carry, named, for a campaign begun before they did
    "learnability-decay-0.5": {"curriculum": "learnability", "curriculum_posterior_decay": 0.5},
    "thompson-decay-0.5": {"curriculum": "thompson", "curriculum_posterior_decay": 0.5},
    "learnability-no-column-decay-0.5": {
        "curriculum": "learnability",
        "difficulty_column": None,
        "curriculum_posterior_decay": 0.5,
    },
    "thompson-no-column-decay-0.5": {
        "curriculum": "thompson",
        "difficulty_column": None,
        "curriculum_posterior_decay": 0.5,
    },
}
# The fields a run's curriculum is made of: an arm is its overrides on top of these fields' defaults.
CURRICULUM_FIELDS = [
    f
    for f in dataclasses.fields(CurriculumGRPOConfig)
    if f.name.startswith("curriculum") or f.name == "difficulty_column"
]


CURRICULUM_DEFAULTS = json.loads(
    json.dumps(
        {f.name: f.default if f.default is not dataclasses.MISSING else f.default_factory() for f in CURRICULUM_FIELDS}
    )
)


def resolved_arm(overrides: dict) -> dict:
    """The curriculum and every field it reads (``CURRICULUM_SETTINGS``) of a run with ``overrides``, defaults
    filled in, as JSON stores it: what an arm means, compared when a runs file is resumed."""
    config = {**CURRICULUM_DEFAULTS, **overrides}
    read = set(CURRICULUM_SETTINGS[config["curriculum"]])
    return json.loads(json.dumps({k: v for k, v in config.items() if k == "curriculum" or k in read}))


def changed_keys(then: dict, now: dict) -> list[str]:
    """The keys whose values differ between two records (one missing from either counts), sorted."""
    return sorted(k for k in set(then) | set(now) if then.get(k) != now.get(k))


def resolved_belief(arm_config: dict) -> dict | None:
    """The belief settings the trainer resolves for a model-aware arm (``belief_settings``: a setting left None,
    e.g. the peers' strength, becomes its curriculum's default), as JSON stores them; None for other arms. A run
    records them, so a changed per-curriculum default is refused on resume like a changed setting."""
    config = {**CURRICULUM_DEFAULTS, **arm_config}
    if config["curriculum"] not in MODEL_AWARE:
        return None
    return json.loads(json.dumps(belief_settings(SimpleNamespace(**config), config["curriculum"])))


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


def _trainer_state(checkpoint: Path) -> dict | None:
    """A checkpoint's ``trainer_state.json``, or None when it is missing or torn."""
    try:
        state = json.loads((checkpoint / "trainer_state.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return state if isinstance(state, dict) else None


class RunProgress:
    """What a run has recorded by a step, beside its trainer checkpoints, so that a run killed mid-way (a session
    ending) resumes from its last checkpoint instead of from step 0: the held-out curve, every training group's
    rewards and the seconds spent, in ``progress-<step>.json`` next to ``checkpoint-<step>`` (written atomically,
    before the checkpoint, so a checkpoint with a trainer state always has its record). The record names its job,
    arm, arm settings and seed; a folder holding another run's is refused, naming the difference.
    """

    def __init__(self, folder: Path, identity: dict):
        self.folder, self.identity = Path(folder), identity
        self.curve: list[dict] = []
        self.groups: list[list[dict]] = []
        self.seconds, self.checkpoint, self.log_history = 0.0, None, []
        self.recorder: GroupRecorder | None = None  # set by run_arm: its groups are saved with each record
        self._load()

    def _load(self) -> None:
        """The latest complete checkpoint with its record, if the folder holds one."""
        if not self.folder.exists():
            return
        complete = []
        for checkpoint in self.folder.glob("checkpoint-*"):
            step = checkpoint.name.removeprefix("checkpoint-")
            record = self.folder / f"progress-{step}.json"
            if step.isdigit() and record.exists():
                trainer_state = _trainer_state(checkpoint)  # written last: a checkpoint killed mid-save has none
                if trainer_state is not None and trainer_state.get("global_step") == int(step):
                    complete.append((int(step), checkpoint, record, trainer_state))
        if not complete:
            parts = sorted(p.name for p in self.folder.iterdir())
            if parts:  # checkpoints without their records (or the reverse): nothing to resume from
                print(f"    {self.folder}: no checkpoint with its record among {parts}; the run starts from step 0.")
                shutil.rmtree(self.folder)
            return
        step, checkpoint, record, trainer_state = max(complete, key=lambda found: found[0])
        try:
            saved = json.loads(record.read_text())
        except (OSError, json.JSONDecodeError) as error:
            raise SystemExit(f"{record}: unreadable ({error}); delete {self.folder} to run it from step 0.")
        if not isinstance(saved, dict) or saved.get("identity") != self.identity:
            theirs = saved.get("identity") if isinstance(saved, dict) else None
            theirs = theirs if isinstance(theirs, dict) else {}
            changed = changed_keys(theirs, self.identity)
            raise SystemExit(
                f"{record} belongs to another run (differs in {changed}); delete {self.folder} to run this one "
                "from step 0."
            )
        curve, groups, seconds = saved.get("curve"), saved.get("groups"), saved.get("seconds")
        if not (
            isinstance(curve, list)
            and curve
            and all(isinstance(c, dict) and "step" in c for c in curve)
            and curve[-1]["step"] == step
            and isinstance(groups, list)
            and isinstance(seconds, (int, float))
        ):
            raise SystemExit(
                f"{record}: expected the held-out curve through step {step}, the groups and the seconds spent; "
                f"delete {self.folder} to run it from step 0."
            )
        self.curve, self.groups, self.seconds, self.checkpoint = curve, groups, float(seconds), checkpoint
        self.log_history = trainer_state.get("log_history", [])

    def save(self, step: int, curve: list[dict], seconds: float) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        record = {
            "identity": self.identity,
            "step": step,
            "curve": curve,
            "groups": self.recorder.groups if self.recorder is not None else [],
            "seconds": seconds,
        }
        write_atomic(self.folder / f"progress-{step}.json", json.dumps(record))
        for older in self.folder.glob("progress-*.json"):  # the trainer keeps one checkpoint before this one
            number = older.stem.removeprefix("progress-")
            if number.isdigit() and int(number) < step and not (self.folder / f"checkpoint-{number}").exists():
                older.unlink()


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


class RouteSetting:
    """The route task trained from scratch (``route_task.py``)."""

    stem_suffix = {"balanced": "", "skewed": "_skewed", "skewed-binary": "_skewed_binary"}
    arms = ("uniform", "naive", "gaussian", "adaptive", "learnability", "thompson")
    baselines = ("uniform",)
    metric = "held-out reward (greedy)"
    default_target = {"balanced": 0.6, "skewed": 0.6, "skewed-binary": 0.4}

    def __init__(self, name: str, args):
        self.name, self.args = name, args
        self.binary = name.endswith("binary")
        self.skewed = name.startswith("skewed")
        self.tokenizer = route_task.route_tokenizer()

    def arm_overrides(self, arm: str) -> dict:
        config = dict(BASE_ARMS[arm])
        if arm in ("learnability", "thompson"):
            # the column is a pass rate over 8 samples (added by hand, so not tagged): say so
            config.update(curriculum_difficulty_scale="raw", curriculum_prior_strength=8.0)
        return config

    def training_config(self) -> dict:
        return {"max_completion_length": 4, "learning_rate": self.args.lr or 1e-4}

    def job(self) -> dict:
        a = self.args
        return {"pool": a.pool, "held_out": a.held_out, "sft_steps": a.sft_steps, "online_weight": a.online_weight}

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
            "scoring_completions": 0,  # the route column is the warm start's own estimate, not a user's scoring run
        }


class WarmSumsSetting:
    """Addition on SmolLM2-135M-Instruct after a format warm start (``sums_task.py``): everything drawn per seed."""

    stem_suffix = {"smollm2-warm": "_smollm2_warm"}
    arms = (
        "none",
        "uniform",
        "gaussian",
        "learnability",
        "learnability-no-column",
        "thompson",
        "thompson-no-column",
        "learnability-decay-0.5",
        "thompson-decay-0.5",
        "learnability-no-column-decay-0.5",
        "thompson-no-column-decay-0.5",
    )
    pilot_arms = ("none", "uniform")
    baselines = ("uniform", "none")
    model_aware_arms = tuple(a for a in arms if BASE_ARMS[a]["curriculum"] in ("learnability", "thompson"))
    # the campaign began when the belief's per-visit decay defaulted to 1 (off): its first four model-aware arms
    # keep that, so that their seeds stay paired; the -decay-0.5 arms run today's default. The decay-1 arms are
    # the earlier rule, run once every seed of the others has run (the "if the budget allows")
    campaign_decay_arms = ("learnability", "learnability-no-column", "thompson", "thompson-no-column")
    deferred_arms = campaign_decay_arms
    goal = {  # issue 25's, for a model-aware arm
        "text": "a model-aware arm reaches the target with <= 0.7x the total completions of the better baseline, "
        "its paired area gain's 95% interval above zero and >= 10 points fewer zero-spread groups, over >= 5 seeds",
        "completions_ratio": 0.7,
        "zero_spread_cut": 0.10,
        "seeds": 5,
    }
    metric = "held-out accuracy (greedy)"
    default_target = {"smollm2-warm": None}  # chosen from the pilot: see main()
    score_samples = 4

    def __init__(self, name: str, args):
        import sums_task
        from transformers import AutoTokenizer

        from trl_curriculum.pretrained import real_model_path

        self.name, self.args, self.task = name, args, sums_task
        self.model_path = real_model_path()
        self.tokenizer = AutoTokenizer.from_pretrained(self.model_path)
        self.cache = Path(args.cache) / "smollm2_warm"

    def arm_overrides(self, arm: str) -> dict:
        config = dict(BASE_ARMS[arm])  # the column is tagged as a pass rate: raw scale, its samples' worth
        if arm in self.campaign_decay_arms:
            config["curriculum_posterior_decay"] = 1.0
        return config

    def training_config(self) -> dict:
        return {"max_completion_length": self.task.COMPLETION_TOKENS, "learning_rate": self.args.lr or 1e-5}

    def job(self) -> dict:
        source = json.loads((Path(self.model_path) / "source.json").read_text())["source"]
        return {
            "pool_per_level": self.args.pool_per_level,
            "held_out_per_level": self.args.held_out_per_level,
            "levels": {str(k): list(v) for k, v in self.task.LEVELS.items()},
            "score_samples": self.score_samples,
            "completion_tokens": self.task.COMPLETION_TOKENS,
            "model": source,
        }

    def prepare(self, seed: int, workdir: Path) -> dict:
        from transformers import AutoModelForCausalLM

        task, args = self.task, self.args
        held_out = task.sums_dataset(args.held_out_per_level, seed=5000 + seed)
        pool = task.sums_dataset(args.pool_per_level, seed=1000 + seed, exclude=task.operand_pairs(held_out))
        # copies of the command side by side: one at a time builds a seed's warm start and column, the others find
        # them made (the bf16 and float32 jobs share both)
        build_lock = Path(args.out) / ".locks" / f"{self.name}-seed{seed}.lock"
        with locked(build_lock):
            warm = task.format_warm_start(
                self.model_path, self.cache / f"seed{seed}" / "warm", seed, device=args.device
            )
        tokenizer = self.tokenizer

        def score(model):
            return task.held_out_scores(model, tokenizer, held_out, task.COMPLETION_TOKENS)

        model = AutoModelForCausalLM.from_pretrained(warm).to(args.device)
        start = score(model)
        del model
        if start["format"] < 0.9:
            raise SystemExit(
                f"seed {seed}: after the format warm start only {start['format']:.0%} of the greedy held-out "
                f"completions state a result within {task.COMPLETION_TOKENS} tokens: the column would measure the "
                f"format, not the skill. Delete {warm} and raise its steps."
            )
        folder = Path(args.out) / "smollm2_warm_scores" / f"seed{seed}"
        with locked(build_lock):
            scored = task.pass_rate_column(
                *(warm, pool, folder, self.score_samples, task.COMPLETION_TOKENS),
                seed=seed,
                device=args.device,
                recheck_dir=warm.parent / "recheck",
            )
        d, levels = np.asarray(scored["difficulty"]), np.asarray(scored["level"])
        by_level = ", ".join(f"{lv}: {1 - d[levels == lv].mean():.2f}" for lv in task.LEVELS)
        held = ", ".join(f"{lv}: {start[f'level{lv}_accuracy']:.2f}" for lv in task.LEVELS)
        print(
            f"seed {seed}: warm start states a result in {start['format']:.0%} of greedy held-out completions, "
            f"accuracy {start['reward']:.3f} (by level {held}); pool pass rate ({self.score_samples} samples) "
            f"by level {by_level}; never solved {(d == 1).mean():.0%}, always {(d == 0).mean():.0%}",
            flush=True,
        )
        return {
            "model": lambda: AutoModelForCausalLM.from_pretrained(warm),
            "tokenizer": tokenizer,
            "pool": scored,
            "reward": task.last_integer_reward,
            "score": score,
            "scoring_completions": len(pool) * self.score_samples,
        }


class ReasoningGymSetting:
    """reasoning-gym's ``chain_sum`` over its own levels on SmolLM2-135M-Instruct, asked in the task's own words
    (``trl_curriculum.reasoning_gym_tasks``): per seed its own pool and held-out set; every curriculum reads the
    level column (no scoring cost), reasoning-gym's own level-up rule among them."""

    stem_suffix = {"reasoning-gym": "_reasoning_gym"}
    arms = ("none", "uniform", "gaussian", "adaptive", "levelup", "learnability", "thompson")
    pilot_arms = ("none", "uniform")
    baselines = ("uniform", "none")
    metric = "held-out score (greedy, the task's verifier)"
    default_target = {"reasoning-gym": None}
    tasks = ("chain_sum:num_digits=0-3",)
    completion_tokens = 32

    def __init__(self, name: str, args):
        from transformers import AutoTokenizer

        from trl_curriculum.pretrained import real_model_path
        from trl_curriculum.reasoning_gym_tasks import TaskLevels

        self.name, self.args = name, args
        self.model_path = real_model_path()
        self.tokenizer = AutoTokenizer.from_pretrained(self.model_path)
        self.specs = [TaskLevels.parse(spec) for spec in self.tasks]

    def arm_overrides(self, arm: str) -> dict:
        config = dict(BASE_ARMS.get(arm, {"curriculum": arm}))
        if arm != "none":  # the level column as it is written (levels on [0, 1]); levelup's tasks from its column
            config.update(curriculum_difficulty_scale="raw", curriculum_task_column="task")
        return config

    def training_config(self) -> dict:
        return {"max_completion_length": self.completion_tokens, "learning_rate": self.args.lr or 1e-5}

    def job(self) -> dict:
        source = json.loads((Path(self.model_path) / "source.json").read_text())["source"]
        return {
            "tasks": list(self.tasks),
            "pool_per_level": self.args.pool_per_level,
            "held_out_per_level": self.args.held_out_per_level,
            "completion_tokens": self.completion_tokens,
            "model": source,
        }

    def prepare(self, seed: int, workdir: Path) -> dict:
        from transformers import AutoModelForCausalLM

        from trl_curriculum.reasoning_gym_tasks import build_splits, held_out_accuracy, reasoning_gym_reward

        args, tokenizer = self.args, self.tokenizer
        pool, held_out = build_splits(self.specs, args.pool_per_level, args.held_out_per_level, seed=seed)
        levels = sorted(set(held_out["level"]))

        def score(model):
            scores = held_out_accuracy(model, tokenizer, held_out, self.completion_tokens)
            out = {"reward": scores["all"], "success": scores["all"]}
            for level in levels:
                out[f"level{level}_accuracy"] = scores[f"{held_out['task'][0]} level {level}"]
            out["hard_reward"] = out[f"level{levels[-1]}_accuracy"]
            return out

        print(f"seed {seed}: {len(pool)} training and {len(held_out)} held-out problems ({', '.join(self.tasks)})")
        return {
            "model": lambda: AutoModelForCausalLM.from_pretrained(self.model_path),
            "tokenizer": tokenizer,
            "pool": pool,
            "reward": reasoning_gym_reward,
            "score": score,
            "scoring_completions": 0,
        }


# transformers 5.23 renamed gradient checkpointing to activation checkpointing (the old name warns from then on)
CHECKPOINTING_FIELD = next(
    name
    for name in ("activation_checkpointing", "gradient_checkpointing")
    if name in {f.name for f in dataclasses.fields(CurriculumGRPOConfig)}
)

SETTINGS = {
    "balanced": RouteSetting,
    "skewed": RouteSetting,
    "skewed-binary": RouteSetting,
    "smollm2-warm": WarmSumsSetting,
    "reasoning-gym": ReasoningGymSetting,
}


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


def check_same_start(seed: int, now: dict, runs: list[dict]) -> None:
    """A seed's arms are paired only while they start from one model. Models are rebuilt from their recipe in
    each session (a warm start, a converted checkpoint), and another machine's float rounding changes their bits,
    so a run's held-out scores at step 0 (``now``, scored in the trainer as every curve point is) must equal
    those of each finished run of ``seed``: the same greedy answers; otherwise the campaign stops, naming it."""
    for run in runs:
        then = run["curve"][0]
        if then != now:
            changed = changed_keys(then, now)
            raise SystemExit(
                f"seed {seed}: the finished {run['arm']!r} run started from a model scoring "
                f"{ {k: then.get(k) for k in changed} } on the held-out set at step 0, the model prepared now "
                f"{ {k: now.get(k) for k in changed} }: not the same starting model, so its arms would not be "
                f"paired. Delete seed {seed}'s lines (and its column, if it has one) to run them again."
            )


def job_of(args, setting) -> dict:
    keys = ("setting", "steps", "eval_every", "prompts_per_step", "generations", "lr", "sigma", "bf16")
    return {**{k: getattr(args, k) for k in keys}, **setting.job()}


def finished_runs(path: Path, job: dict, arm_config, read_only: bool = False) -> list[dict]:
    """Runs a previous invocation of the same job finished, each (arm, seed) once; another job's file is refused,
    naming the change, and so is a run of an arm whose settings (``arm_config(arm)``) are no longer those it ran
    with. A torn last line (a kill mid-append) is cut off, so the next run appends on a line of its own.
    ``read_only`` (a report beside a running campaign): the file is not touched, a last line without its newline
    (being written) is left out and a missing file holds no runs."""
    if not path.exists() or path.stat().st_size == 0:
        if not read_only:
            write_atomic(path, json.dumps({"job": job}) + "\n")
        return []
    if read_only:
        text = path.read_text()
        lines = text[: text.rfind("\n") + 1].splitlines()
    else:
        torn = cut_torn_tail(path)
        if torn:
            print(f"{path}: cut a torn last line ({torn} bytes, a run killed while it was written); it is run again.")
        lines = path.read_text().splitlines()
    if not lines:
        if not read_only:
            write_atomic(path, json.dumps({"job": job}) + "\n")
        return []
    try:
        header = json.loads(lines[0])
    except json.JSONDecodeError:
        header = None
    saved = header.get("job") if isinstance(header, dict) else None
    if not isinstance(saved, dict):
        raise SystemExit(f'{path}, line 1: expected the job record {{"job": {{...}}}}, got {lines[0][:120]!r}.')
    if saved != job:
        changed = changed_keys(saved, job)
        raise SystemExit(
            f"{path} holds runs of another job (differs in {changed}: {[saved.get(k) for k in changed]} there, "
            f"{[job.get(k) for k in changed]} now). Use another --out, or delete the file to start over."
        )
    runs, seen = [], set()
    for number, line in enumerate(lines[1:], start=2):
        try:
            run = json.loads(line)
        except json.JSONDecodeError:
            raise SystemExit(f"{path}, line {number}: not JSON ({line[:120]!r}); delete that line to run it again.")
        if not isinstance(run, dict) or "arm" not in run or "seed" not in run:
            raise SystemExit(f"{path}, line {number}: a run must name its arm and seed, got {line[:120]!r}.")
        if (run["arm"], run["seed"]) in seen:
            print(f"{path}, line {number}: arm {run['arm']!r} seed {run['seed']} again; the first one counts.")
            continue
        seen.add((run["arm"], run["seed"]))
        runs.append(run)
    for run in runs:  # an arm is reused by name only while it still means the same settings
        now = json.loads(json.dumps(arm_config(run["arm"]))) if run["arm"] in BASE_ARMS else None
        recorded = run.get("arm_config")
        if isinstance(recorded, dict) and now is not None:  # the fields the curriculum reads, as the run recorded
            recorded = {k: v for k, v in recorded.items() if k in now}
            # a field added since the run, at its default, is what the run did before the field existed
            recorded.update({k: now[k] for k in now if k not in recorded and now[k] == CURRICULUM_DEFAULTS.get(k)})
        if recorded != now:
            raise SystemExit(
                f"{path} holds arm {run['arm']!r} (seed {run['seed']}) run with {run.get('arm_config')}, but "
                f"the arm is now {now}. Use another --out, or delete its lines to run it again."
            )
        # the belief a model-aware run resolved (lines older than this record recorded none: the committed
        # campaigns' are pinned by a test)
        then, belief = run.get("belief"), resolved_belief(now) if now is not None else None
        if isinstance(then, dict) and isinstance(belief, dict) and belief != then:
            changed = changed_keys(then, belief)
            raise SystemExit(
                f"{path} holds arm {run['arm']!r} (seed {run['seed']}) run with belief settings "
                f"{ {k: then.get(k) for k in changed} }, which the arm resolves to "
                f"{ {k: belief.get(k) for k in changed} } now. Use another --out, or delete its lines to run it "
                "again."
            )
    return runs


def holds(runs: list[dict], arm: str, seed: int) -> bool:
    """Whether ``runs`` hold a finished run of ``arm`` on ``seed``."""
    return any(r["arm"] == arm and r["seed"] == seed for r in runs)


def run_order(
    arms: Sequence[str], deferred: Sequence[str], seeds: int, done: set[tuple[str, int]]
) -> list[tuple[int, str]]:
    """The (seed, arm) runs left to train: seed by seed, every arm of ``arms`` not in ``deferred`` first, then
    seed by seed the deferred ones, so a campaign cut short has its main arms over the most seeds."""
    tiers = ([a for a in arms if a not in deferred], [a for a in arms if a in deferred])
    return [(s, a) for tier in tiers for s in range(seeds) for a in tier if (a, s) not in done]


def claimed_runs(
    order: Sequence[tuple[int, str]], lock_folder: Path | None, finished: Callable[[], list[dict]]
) -> Iterator[tuple[str, int, list[dict]]]:
    """The runs of ``order`` (seed, arm) this process is to train, each yielded (arm, seed, the finished runs)
    while it holds the run's lock in ``lock_folder``: so copies of the command started side by side (e.g.
    one per GPU) share a campaign. A run another copy holds is passed over, then waited for once the others are
    done: when its copy finishes it, it is in the runs file and skipped; when its copy dies (the kernel releases
    the lock), this copy takes it over and resumes it from its checkpoint. A run a copy finished since this one
    last read the runs file (``finished()``, read again once the lock is held) is not run twice. ``lock_folder``
    None: no lock (a job without a runs file)."""

    def unfinished(seed, arm):
        results = finished()
        return None if holds(results, arm, seed) else results

    passed_over = []
    for seed, arm in order:
        if lock_folder is None:
            if (results := unfinished(seed, arm)) is not None:
                yield arm, seed, results
            continue
        with locked(lock_folder / f"{arm}-{seed}.lock", wait=False) as mine:
            if not mine:
                print(f"  seed {seed} {arm}: another copy of this command is training it; passed over", flush=True)
                passed_over.append((seed, arm))
            elif (results := unfinished(seed, arm)) is not None:
                yield arm, seed, results
    for seed, arm in passed_over:
        with locked(lock_folder / f"{arm}-{seed}.lock"):  # until its copy finishes it or dies
            if (results := unfinished(seed, arm)) is not None:
                print(f"  seed {seed} {arm}: the copy that was training it stopped; taken over", flush=True)
                yield arm, seed, results


def record_run(path: Path, lock: Path, job: dict, arm_config, result: dict) -> bool:
    """Append a finished run's line to the runs file at ``path``, holding its ``lock``: after the lines other
    copies wrote (a torn one, a copy killed mid-write, cut off first), and only if the run started from the model
    its seed's runs finished so far started from (``check_same_start``: two copies may start a seed's arms at
    once). A run the file already holds is not appended again (False)."""
    with locked(lock):
        runs = finished_runs(path, job, arm_config)
        seed, arm = result["seed"], result["arm"]
        if holds(runs, arm, seed):
            print(f"{path} already holds arm {arm!r} seed {seed}; this run's line is not added again.", flush=True)
            return False
        check_same_start(seed, result["curve"][0], [r for r in runs if r["seed"] == seed])
        append_line(path, json.dumps(result))
        return True


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke test: 1 seed, 30 steps, small sets (no claim)")
    parser.add_argument("--setting", default="balanced", choices=list(SETTINGS), help="pool, model and reward")
    parser.add_argument("--pilot", action="store_true", help="the baselines only, and the seed count they call for")
    parser.add_argument(
        "--report",
        action="store_true",
        help="write the report from the runs file's finished runs and train nothing (a campaign's state so far)",
    )
    parser.add_argument("--seeds", type=int, default=None, help="seeds (default: 5; smollm2-warm: 3)")
    parser.add_argument("--steps", type=int, default=None, help="optimizer steps per run (default 300; smollm2 100)")
    parser.add_argument("--eval-every", type=int, default=None, help="held-out evaluation interval (25; smollm2 10)")
    parser.add_argument("--pool", type=int, default=2000, help="route task: pool size")
    parser.add_argument("--held-out", type=int, default=300, help="route task: held-out size")
    parser.add_argument("--pool-per-level", type=int, default=40, help="smollm2: pool prompts per level")
    parser.add_argument("--held-out-per-level", type=int, default=30, help="smollm2: held-out prompts per level")
    parser.add_argument("--sft-steps", type=int, default=300, help="route task: warm-start steps")
    parser.add_argument("--prompts-per-step", type=int, default=None, help="unique prompts per step (8; smollm2 4)")
    parser.add_argument("--generations", type=int, default=8)
    parser.add_argument("--lr", type=float, default=None, help="learning rate (route 1e-4, smollm2 1e-5)")
    parser.add_argument("--target", type=float, default=None, help="held-out score to reach (a setting default)")
    parser.add_argument("--effect", type=float, default=0.05, help="--pilot: the area effect to size seeds for")
    parser.add_argument("--arms", nargs="+", default=None, choices=list(BASE_ARMS), help="default: the setting's")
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
        default=True,
        help="train under bf16 autocast, TRL's default (--no-bf16: float32, a job of its own, its files named _fp32)",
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
        args.seeds, args.steps, args.eval_every, args.pool, args.held_out, args.sft_steps = 1, 30, 10, 400, 100, 120
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    setting = SETTINGS[args.setting](args.setting, args)
    if args.pilot:
        if not hasattr(setting, "pilot_arms"):
            raise SystemExit(f"--pilot sizes a real-model campaign; the {args.setting} setting has none.")
        setting.arms = setting.pilot_arms
    if args.arms:
        setting.arms = tuple(a for a in setting.arms if a in args.arms) + tuple(
            a for a in args.arms if a not in setting.arms
        )
    for arm in ("gaussian", "adaptive"):
        BASE_ARMS[arm]["curriculum_sigma"] = args.sigma
    BASE_ARMS["adaptive"]["curriculum_online_weight"] = args.online_weight
    target = args.target if args.target is not None else setting.default_target[args.setting]
    stem = "curriculum_efficacy" + setting.stem_suffix[args.setting] + ("" if args.bf16 else "_fp32")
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
    order = [] if args.report else run_order(setting.arms, getattr(setting, "deferred_arms", ()), args.seeds, done)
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
    """The table, pilot sizing, goal check and level table of ``results`` into ``stem_out``.md, .json and .png."""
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
    pilot = pilot_report(results, setting.baselines, args.effect) if len(setting.baselines) == 2 else ""
    levels = level_table(results, setting.arms)
    repicks = repick_table(results, setting.arms)
    goal = getattr(setting, "goal", None)
    verdict = goal_report(summary, setting.model_aware_arms, goal) if goal and target is not None else ""
    text = "\n".join(
        [f"# Curriculum efficacy{' (quick smoke run: no claim)' if args.quick else ''}", "", described, "", table, ""]
        + ([pilot, ""] if pilot else [])
        + ([f"## The goal: {goal['text']}", "", verdict, ""] if verdict else [])
        + (["## Held-out score by level (mean over seeds)", "", levels, ""] if levels else [])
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
