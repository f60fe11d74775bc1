"""The efficacy benchmark's resumable campaign (``curriculum_efficacy.py``): the runs file (one line per finished
run, headed by the job's settings; another job's, or an arm whose settings changed, refused by name), the order
runs are trained in, the locks through which copies of the command side by side share the campaign, and each
run's progress record beside its trainer checkpoints, so that a run killed mid-way resumes where it stopped."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from efficacy_arms import BASE_ARMS, CURRICULUM_DEFAULTS, changed_keys, resolved_belief

from trl_curriculum.files import append_line, cut_torn_tail, locked, write_atomic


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
        self.recorder = None  # set by run_arm: a GroupRecorder, whose groups are saved with each record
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
