"""The paper's Tables 2 and 3 in one command: every row trained or evaluated in its own folder, RL checkpoints
swept on Test-Unseen for the SR-vs-step figure, and the table in the paper's layout with its published numbers
beside ours.

    python recipes/paper_table.py --citynav_root /data/citynav --dry-run        # print every command
    python recipes/paper_table.py --citynav_root /data/citynav                  # run them (GPUs)
    python recipes/paper_table.py --tiny --max_steps 2 --eval_every 1           # the tiny model, CPU, minutes

Rows (the paper's order): the random-action baseline; Qwen2.5-VL-7B without RL and x {Random, Naive CL, SA-GCS};
Qwen2.5-VL-7B-SFT (the SFT stage's merged model) without RL and x the three strategies; Qwen2.5-VL-3B likewise
(Table 3). The methods the paper quotes from elsewhere (Seq2Seq, CMA, MGP, Qwen2.5-VL-32B, LLaMA-3.2-11B-Vision,
GPT-4o, FlightGPT) are listed with their published numbers only. ``--setup released`` (default) trains with
``config_<strategy>.yaml`` and the released SFT config, ``--setup ours`` with the ``_ours`` configs.

Every run and evaluation has its own folder: ``<out>/<setup>/<row>/`` holds the trained model and its
checkpoints (every ``--eval_every`` steps), ``sweep-<protocol>/step-N`` (Test-Unseen at each checkpoint) and
``eval-<protocol>/`` (the three splits). Each evaluation runs at the resolution its model was trained at (passed
explicitly, and read from the run's citynav_run.json too) and with the wording it was trained on; the protocol
is the setup's (released: FlightGPT's, ours: strict) unless ``--protocol`` says otherwise. A step whose results
are already there is skipped and an interrupted evaluation continues per split and per episode (the same model and
settings only), so an interrupted campaign resumes by running it again; a training stage interrupted after a
checkpoint is refused with the command that resumes it; nothing is replaced unless ``--overwrite``. At the end
``<out>/<setup>/table-<protocol>.md`` and ``sr_vs_step-<protocol>.png``.
"""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).parent.parent))
from trl_curriculum.cli_args import CommandParser, positive_int  # noqa: E402
from trl_curriculum.files import write_atomic  # noqa: E402

HERE = Path(__file__).parent
SPLITS = ("val_seen", "val_unseen", "test_unseen")
STRATEGIES = {"uniform": "Random", "naive": "Naive CL", "gaussian": "SA-GCS"}
MODELS = {"7B": "Qwen2.5-VL-7B-Instruct", "3B": "Qwen2.5-VL-3B-Instruct"}
SETUP_PROTOCOL = {"released": "flightgpt", "ours": "strict"}
SETUP_PROMPT = {"released": "released", "ours": "appendix"}  # the wording the setup trains on
# how the SFT stage starts: FlightGPT's LLaMA-Factory SFT ran ZeRO-3 (ds_z3_config.json); ours fits ZeRO-2
SETUP_SFT_LAUNCHER = {
    "released": "accelerate launch --config_file recipes/accelerate_configs/zero3.yaml",
    "ours": "accelerate launch --config_file recipes/accelerate_configs/zero2.yaml",
}

# The paper's Tables 2 and 3: (NE, SR, OSR, SPL) on Val-Seen, Val-Unseen, Test-Unseen.
PUBLISHED = {
    ("random",): [(222.30, 0.00, 1.15, 0.00), (223.00, 0.00, 0.90, 0.00), (208.80, 0.00, 1.44, 0.00)],
    ("7B", "base", None): [(116.10, 4.72, 12.89, 4.15), (123.20, 5.52, 13.98, 4.92), (124.60, 4.59, 12.75, 3.99)],
    ("7B", "base", "uniform"): [
        (74.90, 13.27, 27.13, 12.59),
        (71.40, 12.87, 25.82, 12.27),
        (76.50, 19.80, 32.26, 18.91),
    ],
    ("7B", "base", "naive"): [
        (66.99, 15.53, 27.90, 14.16),
        (68.73, 15.78, 30.49, 14.22),
        (76.09, 21.05, 33.71, 19.23),
    ],
    ("7B", "base", "gaussian"): [
        (62.40, 18.25, 31.59, 16.94),
        (63.86, 16.56, 29.30, 15.25),
        (75.18, 22.20, 33.93, 20.61),
    ],
    ("7B", "sft", None): [(97.60, 10.29, 18.45, 9.46), (101.70, 10.51, 18.54, 9.70), (117.40, 11.20, 21.24, 10.78)],
    ("7B", "sft", "uniform"): [
        (67.75, 15.54, 27.22, 13.98),
        (67.58, 15.49, 29.01, 13.90),
        (75.32, 21.06, 35.09, 19.21),
    ],
    ("7B", "sft", "naive"): [(71.19, 16.93, 28.26, 15.81), (72.47, 15.86, 28.02, 14.76), (75.61, 23.03, 34.59, 21.36)],
    ("7B", "sft", "gaussian"): [
        (59.68, 18.69, 31.98, 17.26),
        (63.76, 16.88, 31.48, 15.89),
        (68.42, 24.55, 37.36, 22.86),
    ],
    ("3B", "base", None): [(171.16, 1.48, 3.36, 1.44), (181.64, 1.17, 3.36, 1.10), (165.56, 1.45, 2.90, 1.41)],
    ("3B", "base", "uniform"): [(79.84, 11.41, 23.85, 10.25), (87.30, 5.31, 17.06, 4.75), (93.78, 10.94, 23.31, 9.95)],
    ("3B", "base", "naive"): [(77.15, 12.05, 23.26, 10.89), (90.07, 7.21, 20.13, 6.50), (89.43, 11.71, 24.27, 10.67)],
    ("3B", "base", "gaussian"): [
        (73.93, 12.10, 24.49, 11.55),
        (83.04, 7.64, 21.48, 6.88),
        (85.58, 12.92, 25.56, 11.68),
    ],
}
# Table 2's rows from other work: published numbers only (nothing here runs them).
EXTERNAL = {
    "Seq2Seq": [(148.40, 4.52, 10.61, 4.47), (201.40, 1.04, 8.03, 1.02), (174.50, 1.73, 8.57, 1.69)],
    "CMA": [(151.70, 3.74, 10.77, 3.70), (205.20, 1.08, 7.89, 1.06), (179.10, 1.61, 10.07, 1.57)],
    "MGP": [(59.70, 8.69, 35.51, 8.28), (75.10, 5.84, 22.19, 5.56), (93.80, 6.38, 26.04, 6.08)],
    "Qwen2.5-VL-32B": [(84.70, 12.65, 24.14, 11.30), (91.90, 10.12, 20.52, 9.00), (83.28, 11.98, 23.48, 10.76)],
    "LLaMA-3.2-11B-Vision": [(198.90, 1.16, 5.16, 1.06), (215.10, 0.50, 4.35, 0.46), (191.10, 1.26, 4.59, 1.15)],
    "GPT-4o": [(155.80, 2.42, 9.62, 2.17), (170.40, 2.17, 7.77, 1.98), (144.40, 3.90, 11.79, 3.42)],
    "FlightGPT": [(66.10, 17.57, 30.26, 15.78), (68.10, 14.69, 29.33, 13.24), (76.20, 21.20, 35.38, 19.24)],
}


@dataclass(frozen=True)
class Row:
    model: str | None  # "7B" or "3B"; None: the random-action baseline
    start: str  # "base", "sft" or "random"
    strategy: str | None  # None: evaluated without RL

    @property
    def key(self) -> tuple:
        return ("random",) if self.model is None else (self.model, self.start, self.strategy)

    @property
    def name(self) -> str:
        if self.model is None:
            return "Random"
        base = f"Qwen2.5-VL-{self.model}" + ("-SFT" if self.start == "sft" else "")
        return base if self.strategy is None else f"{base} + RL ({STRATEGIES[self.strategy]})"

    @property
    def folder(self) -> str:
        if self.model is None:
            return "random-actions"
        return f"{MODELS[self.model]}-{self.start}" + ("" if self.strategy is None else f"-{self.strategy}")


ROWS = [Row(None, "random", None)] + [
    Row(model, start, strategy)
    for model, start in (("7B", "base"), ("7B", "sft"), ("3B", "base"))
    for strategy in (None, *STRATEGIES)
]


@dataclass(frozen=True)
class Step:
    """One command of the campaign, and the file that says it is done (it is skipped when that exists)."""

    what: str
    argv: list[str]
    done_when: Path

    def is_done(self) -> bool:
        return self.done_when.exists()


def _config(args, row: Row) -> Path:
    if args.tiny:
        return HERE / "configs" / "tiny-cpu" / "grpo" / "config_citynav.yaml"
    suffix = "" if args.setup == "released" else "_ours"
    return HERE / "configs" / MODELS[row.model] / "grpo" / f"config_{row.strategy}{suffix}.yaml"


def _sft_config(args) -> Path:
    if args.tiny:
        return HERE / "configs" / "tiny-cpu" / "sft" / "config_citynav.yaml"
    suffix = "" if args.setup == "released" else "_ours"
    return HERE / "configs" / MODELS["7B"] / "sft" / f"config_citynav{suffix}.yaml"


def _yaml(path: Path) -> dict:
    return yaml.safe_load(path.read_text()) or {}


def _training_steps(args, config: Path, folder: Path) -> int | None:
    """The steps a row trains for: --max_steps, else its config's (the configs' 2,000; the tiny one's own). A
    released config runs by epochs over its list: the Gaussian list's steps are in the config, the others' (the
    whole pool, ranked or not) are known once the run has started (its checkpoints' ``trainer_state.json``), and
    until then None."""
    if args.max_steps:
        return args.max_steps
    settings = _yaml(config)
    if int(settings.get("max_steps", 2000)) > 0:
        return int(settings.get("max_steps", 2000))
    epochs = settings.get("num_train_epochs", 1)
    if settings.get("curriculum") == "gaussian" and settings.get("curriculum_list_steps"):
        return int(settings["curriculum_list_steps"] * epochs)  # 2 prompts per list step, 2 per optimizer step
    for state in sorted(folder.glob("checkpoint-*/trainer_state.json")):
        return int(json.loads(state.read_text())["max_steps"])
    return None


def _resolution(args, config: Path) -> list[str]:
    """The evaluation's resolution: the one its model trains at (the config's, or the tiny campaign's)."""
    if args.tiny:
        return ["--max_pixels", str(TINY_MAX_PIXELS)]
    settings = _yaml(config)
    flags = ["--max_pixels", str(settings.get("max_pixels", 1024 * 1024))]
    if settings.get("metres_per_pixel") is not None:
        flags += ["--metres_per_pixel", str(settings["metres_per_pixel"])]
    return flags


TINY_MAX_PIXELS = 50176


def setup_folder(args) -> Path:
    return Path(args.out) / args.setup


def selected_rows(args) -> list[Row]:
    """The rows ``--rows`` names (their folder names), in the paper's order; all of them by default."""
    return [row for row in ROWS if not args.rows or row.folder in args.rows]


def plan(args) -> list[Step]:
    """Every step of the campaign (of the ``--rows`` it runs), in order."""
    out = setup_folder(args)
    rows = selected_rows(args)
    launch = [sys.executable] if args.tiny else shlex.split(args.launcher)
    sft_launch = [sys.executable] if args.tiny else shlex.split(args.sft_launcher or SETUP_SFT_LAUNCHER[args.setup])
    steps: list[Step] = []
    root = args.citynav_root
    if root is None:  # one synthetic city for every row and evaluation, so all of them see the same episodes
        root = str(Path(args.out) / "city")
        synth = ["--maps", "2", "--episodes", "12", "--size_m", "100"] if args.tiny else []
        synth_argv = [sys.executable, "-m", "citynav.cli", "synth", "--out", root, *synth]
        steps.append(Step("a synthetic CityNav", synth_argv, Path(root) / "map_meta.json"))
    data = ["--citynav_root", root] + (["--max_pixels", str(TINY_MAX_PIXELS)] if args.tiny else [])
    limit = ["--max_steps", str(args.max_steps)] if args.max_steps is not None else []
    protocol = args.protocol
    sft = out / "sft-7B"
    tiny_peft = (
        ["--use_peft", "true", "--lora_r", "4", "--lora_alpha", "8", "--lora_scope", "language_model_linear"]
        + ["--merge_adapter", "true"]
        if args.tiny
        else []
    )
    sft_argv = [str(HERE / "sft_citynav.py"), "--config", str(_sft_config(args)), "--output_dir", str(sft)]
    if any(row.start == "sft" for row in rows):
        demonstrations = Path(root) / "cleaned_final.json"
        if _yaml(_sft_config(args)).get("sft_answers") == "released" and not demonstrations.exists():
            print(
                f"# note: the SFT stage trains on FlightGPT's released demonstrations, and {demonstrations} is "
                "missing: put cleaned_final.json there (FlightGPT's README) before running it"
            )
        steps.append(
            Step(
                "SFT warm start (7B)", sft_launch + sft_argv + tiny_peft + data + limit, sft / "merged" / "config.json"
            )
        )
    evaluate = [sys.executable, str(HERE / "eval_citynav.py"), "--citynav_root", root, "--protocol", protocol]
    if args.tiny:
        evaluate += ["--limit", "1"]
    # an interrupted evaluation continues per split and per episode; --overwrite starts every one over
    evaluate += ["--overwrite", "true"] if args.overwrite else ["--resume", "true"]
    for row in rows:
        folder = out / row.folder
        results = folder / f"eval-{protocol}"
        final = [evaluate[0], *evaluate[1:], "--splits", *SPLITS, "--output_dir", str(results)]
        done = results / f"summary_{SPLITS[-1]}.json"
        if row.model is None:
            steps.append(Step(f"evaluate: {row.name}", final + ["--policy", "random"], done))
            continue
        config = _config(args, row) if row.strategy else _config(args, Row(row.model, row.start, "gaussian"))
        resolution = _resolution(args, config)
        if row.strategy is None:  # the model as it starts RL, no run settings beside it: the setup's, given
            model = (
                ""
                if args.tiny and row.start == "base"
                else str(sft / "merged")
                if row.start == "sft"
                else (f"Qwen/{MODELS[row.model]}")
            )
            prompt = ["--prompt", "appendix" if args.tiny else SETUP_PROMPT[args.setup]]
            model_flag = ["--model_name_or_path", model] if model else []
            steps.append(Step(f"evaluate: {row.name}", final + model_flag + resolution + prompt, done))
            continue
        total = _training_steps(args, config, folder)
        if args.tiny:
            model = ["--curriculum", row.strategy, "--tiny_warm_start_steps", "0", "--reward_probe_rows", "0"]
            model += ["--model_name_or_path", str(sft / "merged")] if row.start == "sft" else []
        else:
            model = ["--model_name_or_path", str(sft / "merged")] if row.start == "sft" else []
        train = [str(HERE / "grpo_citynav.py"), "--config", str(config), *model, "--output_dir", str(folder)]
        train += ["--save_strategy", "steps", "--save_steps", str(args.eval_every), "--eval_splits", "[]"]
        # the recipe writes its report last: a run that got there finished (model saved)
        steps.append(Step(f"GRPO: {row.name}", launch + train + data + limit, folder / "report" / "metrics.md"))
        if total is None:  # one epoch over the pool: planned again once the run has written a checkpoint
            note = f"sweep: {row.name}, every {args.eval_every} steps of its epoch (planned once it has trained)"
            steps.append(Step(note, [], folder / "report" / "metrics.md"))
        for step in sweep_steps(args, total or 0):  # the last step is the final model's
            sweep = folder / f"sweep-{protocol}" / f"step-{step}"
            argv = evaluate + ["--model_name_or_path", str(folder / f"checkpoint-{step}"), "--splits", "test_unseen"]
            argv += ["--output_dir", str(sweep), *resolution]
            steps.append(Step(f"sweep: {row.name}, step {step}", argv, sweep / "summary_test_unseen.json"))
        steps.append(Step(f"evaluate: {row.name}", final + ["--model_name_or_path", str(folder), *resolution], done))
    return steps


def sweep_steps(args, total: int) -> list[int]:
    return list(range(args.eval_every, total, args.eval_every))


def _summary(folder: Path, split: str) -> dict | None:
    path = folder / f"summary_{split}.json"
    return json.loads(path.read_text())["overall"] if path.exists() else None


def _cells(published, measured_folder: Path | None) -> list[str]:
    cells = []
    for split, values in zip(SPLITS, published):
        measured = None if measured_folder is None else _summary(measured_folder, split)
        for key, value in zip(("NE", "SR", "OSR", "SPL"), values):
            got = "-" if measured is None or measured.get(key) is None else f"{measured[key]:.2f}"
            cells.append(f"{value:.2f} / {got}")
    return cells


def write_table(args) -> Path:
    """``table-<protocol>.md`` in the paper's layout, each cell "published / measured", and the SR-vs-step figure
    (from this campaign's planned checkpoints only)."""
    out = setup_folder(args)
    protocol = args.protocol
    header = "| Method | " + " | ".join(f"{s} {m}" for s in SPLITS for m in ("NE↓", "SR↑", "OSR↑", "SPL↑")) + " |"
    rule = "|---|" + "---|" * 12
    lines = [f"# Tables 2 and 3: published / measured ({args.setup} setup, protocol {protocol})", "", header, rule]
    curves = {}
    for row in ROWS:
        folder = out / row.folder
        lines.append(f"| {row.name} | " + " | ".join(_cells(PUBLISHED[row.key], folder / f"eval-{protocol}")) + " |")
        if row.model is None or row.strategy is None:
            continue
        total = _training_steps(args, _config(args, row), folder)
        points = []
        for step in sweep_steps(args, total):
            measured = _summary(folder / f"sweep-{protocol}" / f"step-{step}", "test_unseen")
            if measured is not None:
                points.append((step, measured["SR"]))
        final = _summary(folder / f"eval-{protocol}", "test_unseen")
        if final is not None and total is not None:
            points.append((total, final["SR"]))
        curves[row.name] = points
    lines += ["", "Published only (other work, not run here):", "", header, rule]
    lines += [f"| {name} | " + " | ".join(_cells(values, None)) + " |" for name, values in EXTERNAL.items()]
    table = out / f"table-{protocol}.md"
    write_atomic(table, "\n".join(lines) + "\n")
    from trl_curriculum.plots import plt, save_figure

    fig, ax = plt.subplots(figsize=(7, 4))
    for name, points in curves.items():
        if points:
            ax.plot([p[0] for p in points], [p[1] for p in points], marker="o", label=name)
    ax.set(xlabel="training step", ylabel="SR on Test-Unseen (%)", title=f"SR vs training step ({protocol})")
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / f"sr_vs_step-{protocol}.png")
    return table


def _refuse_half_finished(steps: list[Step], overwrite: bool) -> None:
    """A training stage (GRPO row or SFT) whose folder has checkpoints but no finished model would be trained again
    from scratch over them: refused (resume it by hand, or pass --overwrite)."""
    for step in steps:
        if step.what.startswith(("GRPO", "SFT")) and not step.is_done() and not overwrite:
            folder = step.done_when.parent.parent
            checkpoints = sorted(folder.glob("checkpoint-*")) if folder.is_dir() else []
            if checkpoints:
                raise SystemExit(
                    f"{folder} holds {len(checkpoints)} checkpoint(s) of an unfinished {step.what}. Resume it with "
                    f"the printed command plus --resume_from_checkpoint {checkpoints[-1]}, or pass --overwrite to "
                    "start over."
                )


def main(argv=None):
    parser = CommandParser(prog="paper_table.py", description=__doc__.splitlines()[0])
    parser.add_argument("--citynav_root", default=None, help="CityNav data root (default: one synthetic city)")
    parser.add_argument("--out", default="outputs/paper_table", help="where every setup's rows and tables go")
    parser.add_argument(
        "--setup",
        default="released",
        choices=("released", "ours"),
        help="config_<strategy>.yaml and the released SFT config (the released setup), or the _ours configs",
    )
    parser.add_argument(
        "--protocol",
        default=None,
        choices=("flightgpt", "strict"),
        help="evaluation protocol (default: the setup's: released -> flightgpt, as the paper measured; "
        "ours -> strict)",
    )
    parser.add_argument(
        "--eval_every", type=positive_int, default=250, help="checkpoint and Test-Unseen sweep interval (250)"
    )
    parser.add_argument(
        "--max_steps", type=positive_int, default=None, help="override the configs' steps (2,000; tiny: its own)"
    )
    parser.add_argument(
        "--launcher",
        default="accelerate launch --config_file recipes/accelerate_configs/zero2.yaml",
        help="how the GRPO runs start (default: 2 GPUs, ZeRO-2, as FlightGPT's GRPO)",
    )
    parser.add_argument(
        "--sft_launcher",
        default=None,
        help="how the SFT stage starts (default: the setup's: released ZeRO-3 as FlightGPT's SFT, ours ZeRO-2)",
    )
    parser.add_argument(
        "--rows",
        nargs="+",
        default=None,
        choices=[row.folder for row in ROWS],
        metavar="ROW",
        help="run only these rows, by folder name (" + ", ".join(row.folder for row in ROWS) + "); the table "
        "still lists every row, '-' where nothing was measured (default: all)",
    )
    parser.add_argument("--tiny", action="store_true", help="every row on the embedded tiny model, on CPU")
    parser.add_argument("--dry_run", action="store_true", help="print every command and stop")
    parser.add_argument("--overwrite", action="store_true", help="run every step, replacing results already there")
    args = parser.parse_command(argv)
    if args.protocol is None:
        args.protocol = "strict" if args.tiny else SETUP_PROTOCOL[args.setup]
        if args.tiny:
            print("# --tiny: evaluated with the strict protocol (the tiny model trains on the appendix prompt)")
    steps = plan(args)
    if not args.dry_run:
        _refuse_half_finished(steps, args.overwrite)
    index = 0
    while index < len(steps):
        step = steps[index]
        index += 1
        if not step.argv:  # a note: the steps it stands for are planned once a run has started
            print(f"# {step.what}")
            continue
        skip = step.is_done() and not args.overwrite
        print(f"# {step.what}" + (" (done: skipped)" if skip else "") + f"\n{shlex.join(step.argv)}")
        if not args.dry_run and not skip:
            subprocess.run(step.argv, check=True)
            steps = steps[:index] + plan(args)[index:]  # a trained epoch now says how many steps its sweep has
    if args.dry_run:
        kinds = ("GRPO", "sweep", "evaluate")
        commands = [s for s in steps if s.argv]
        counts = ", ".join(f"{sum(s.what.startswith(k) for s in commands)} {k}" for k in kinds)
        later = len(steps) - len(commands)
        print(
            f"# {sum(s.what.startswith('GRPO') for s in steps)} rows trained; {counts}; {len(commands)} commands"
            + (f"; {later} row(s)' sweeps planned once their run has trained" if later else "")
        )
        return None
    table = write_table(args)
    print(table.read_text())
    return table


if __name__ == "__main__":
    main()
