"""The paper's Tables 2 and 3 in one command: every RL row trained in its own folder, checkpoints swept on
Test-Unseen for the SR-vs-step figure, and the table in the paper's layout with its published numbers beside ours.

    python recipes/paper_table.py --citynav_root /data/citynav --dry-run        # print every command
    python recipes/paper_table.py --citynav_root /data/citynav                  # run them (GPUs)
    python recipes/paper_table.py --tiny --max_steps 2                          # the tiny model, CPU, minutes

Rows: Qwen2.5-VL-7B base, Qwen2.5-VL-7B-SFT (after the SFT stage, from its merged model) and Qwen2.5-VL-3B base,
each x {Random, Naive CL, SA-GCS}, with ``config_<strategy>.yaml`` (the released setup, ``--setup released``) or
``config_<strategy>_ours.yaml`` (``--setup ours``). Every row writes ``<out>/<row>/``: the trained model, its
checkpoints every ``--eval_every`` steps, ``sweep/step-N`` (Test-Unseen at each checkpoint) and ``eval/`` (the
final model on Val-Seen, Val-Unseen and Test-Unseen). At the end ``<out>/table.md`` and ``sr_vs_step.png``.
The commands are printed before they run, so a long campaign can be resumed by hand from any of them.
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).parent
SPLITS = ("val_seen", "val_unseen", "test_unseen")
STRATEGIES = {"uniform": "Random", "naive": "Naive CL", "gaussian": "SA-GCS"}
MODELS = {"7B": "Qwen2.5-VL-7B-Instruct", "3B": "Qwen2.5-VL-3B-Instruct"}
# The paper's Tables 2 and 3: (NE, SR, OSR, SPL) on Val-Seen, Val-Unseen, Test-Unseen.
PUBLISHED = {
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
    ("3B", "base", "uniform"): [(79.84, 11.41, 23.85, 10.25), (87.30, 5.31, 17.06, 4.75), (93.78, 10.94, 23.31, 9.95)],
    ("3B", "base", "naive"): [(77.15, 12.05, 23.26, 10.89), (90.07, 7.21, 20.13, 6.50), (89.43, 11.71, 24.27, 10.67)],
    ("3B", "base", "gaussian"): [
        (73.93, 12.10, 24.49, 11.55),
        (83.04, 7.64, 21.48, 6.88),
        (85.58, 12.92, 25.56, 11.68),
    ],
}


@dataclass(frozen=True)
class Row:
    model: str  # "7B" or "3B"
    start: str  # "base" or "sft"
    strategy: str

    @property
    def name(self) -> str:
        suffix = "-SFT" if self.start == "sft" else ""
        return f"Qwen2.5-VL-{self.model}{suffix} + RL ({STRATEGIES[self.strategy]})"

    @property
    def folder(self) -> str:
        return f"{MODELS[self.model]}-{self.start}-{self.strategy}"


ROWS = [Row(m, s, k) for m, s in (("7B", "base"), ("7B", "sft"), ("3B", "base")) for k in STRATEGIES]


def plan(args) -> list[tuple[str, list[str]]]:
    """``(what, argv)`` for every step, in order."""
    out = Path(args.out)
    launch = [sys.executable] if args.tiny else shlex.split(args.launcher)
    tiny = HERE / "configs" / "tiny-cpu"
    commands = []
    root = args.citynav_root
    if root is None:  # one synthetic city for every row and evaluation, so all of them see the same episodes
        root = str(out / "city")
        synth = ["--maps", "2", "--episodes", "12", "--size_m", "100"] if args.tiny else []
        commands.append(("a synthetic CityNav", [sys.executable, "-m", "citynav.cli", "synth", "--out", root, *synth]))
    data = ["--citynav_root", root] + (["--max_pixels", "50176"] if args.tiny else [])
    steps = [] if args.max_steps is None else ["--max_steps", str(args.max_steps)]
    sft = out / "sft-7B"
    if any(r.start == "sft" for r in ROWS):
        config = (
            tiny / "sft" / "config_citynav.yaml"
            if args.tiny
            else HERE / "configs" / MODELS["7B"] / "sft" / "config_citynav.yaml"
        )
        tiny_peft = (
            [
                "--use_peft",
                "true",
                "--lora_r",
                "4",
                "--lora_alpha",
                "8",
                "--lora_scope",
                "language_model_linear",
                "--merge_adapter",
                "true",
            ]
            if args.tiny
            else []
        )
        commands.append(
            (
                "SFT warm start (7B)",
                launch
                + [
                    str(HERE / "sft_citynav.py"),
                    "--config",
                    str(config),
                    "--output_dir",
                    str(sft),
                    *tiny_peft,
                    *data,
                    *steps,
                ],
            )
        )
    for row in ROWS:
        folder = out / row.folder
        if args.tiny:
            config = tiny / "grpo" / "config_citynav.yaml"
            model = ["--curriculum", row.strategy, "--tiny_warm_start_steps", "0", "--reward_probe_rows", "0"]
            if row.start == "sft":
                model += ["--model_name_or_path", str(sft / "merged")]
        else:
            suffix = "" if args.setup == "released" else "_ours"
            config = HERE / "configs" / MODELS[row.model] / "grpo" / f"config_{row.strategy}{suffix}.yaml"
            model = ["--model_name_or_path", str(sft / "merged")] if row.start == "sft" else []
        commands.append(
            (
                f"GRPO: {row.name}",
                launch
                + [
                    str(HERE / "grpo_citynav.py"),
                    "--config",
                    str(config),
                    *model,
                    "--output_dir",
                    str(folder),
                    "--save_strategy",
                    "steps",
                    "--save_steps",
                    str(args.eval_every),
                    "--eval_splits",
                    "[]",
                    *data,
                    *steps,
                ],
            )
        )
        evaluate = [
            sys.executable,
            str(HERE / "eval_citynav.py"),
            *data,
            "--protocol",
            args.protocol,
            "--prompt",
            args.prompt,
            "--overwrite",
            "true",
        ]
        if args.tiny:
            evaluate += ["--limit", "1"]
        total = args.max_steps or 2000
        for step in range(args.eval_every, total, args.eval_every):  # the last step is the final model's
            commands.append(
                (
                    f"sweep: {row.name}, step {step}",
                    evaluate
                    + [
                        "--model_name_or_path",
                        str(folder / f"checkpoint-{step}"),
                        "--splits",
                        "test_unseen",
                        "--output_dir",
                        str(folder / "sweep" / f"step-{step}"),
                    ],
                )
            )
        commands.append(
            (
                f"evaluate: {row.name}",
                evaluate
                + [
                    "--model_name_or_path",
                    str(folder),
                    "--splits",
                    *SPLITS,
                    "--output_dir",
                    str(folder / "eval"),
                ],
            )
        )
    return commands


def _summary(folder: Path, split: str) -> dict | None:
    path = folder / f"summary_{split}.json"
    return json.loads(path.read_text())["overall"] if path.exists() else None


def write_table(args) -> Path:
    """``table.md`` in the paper's layout, each cell "published / measured", and the SR-vs-step figure."""
    out = Path(args.out)
    header = "| Method | " + " | ".join(f"{s} {m}" for s in SPLITS for m in ("NE↓", "SR↑", "OSR↑", "SPL↑")) + " |"
    lines = [
        f"# Tables 2 and 3: published / measured ({args.setup} setup, protocol {args.protocol})",
        "",
        header,
        "|---|" + "---|" * 12,
    ]
    curves = {}
    for row in ROWS:
        cells = []
        for split, published in zip(SPLITS, PUBLISHED[(row.model, row.start, row.strategy)]):
            measured = _summary(out / row.folder / "eval", split)
            for key, value in zip(("NE", "SR", "OSR", "SPL"), published):
                cells.append(f"{value:.2f} / " + ("-" if measured is None else f"{measured[key]:.2f}"))
        lines.append(f"| {row.name} | " + " | ".join(cells) + " |")
        points = []
        for step_dir in sorted((out / row.folder / "sweep").glob("step-*"), key=lambda p: int(p.name[5:])):
            measured = _summary(step_dir, "test_unseen")
            if measured is not None:
                points.append((int(step_dir.name[5:]), measured["SR"]))
        final = _summary(out / row.folder / "eval", "test_unseen")
        if final is not None:
            points.append((args.max_steps or 2000, final["SR"]))
        curves[row.name] = points
    (out / "table.md").write_text("\n".join(lines) + "\n")
    from trl_curriculum.plots import plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for name, points in curves.items():
        if points:
            ax.plot([p[0] for p in points], [p[1] for p in points], marker="o", label=name)
    ax.set(xlabel="training step", ylabel="SR on Test-Unseen (%)", title="SR vs training step")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "sr_vs_step.png", dpi=120)
    plt.close(fig)
    return out / "table.md"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--citynav_root", default=None, help="CityNav data root (default: one synthetic city)")
    parser.add_argument("--out", default="outputs/paper_table", help="where every row's folder and the table go")
    parser.add_argument(
        "--setup",
        default="released",
        choices=("released", "ours"),
        help="config_<strategy>.yaml (the released setup) or config_<strategy>_ours.yaml",
    )
    parser.add_argument(
        "--protocol",
        default="flightgpt",
        choices=("flightgpt", "strict"),
        help="evaluation protocol (default: FlightGPT's, as the paper's numbers were measured)",
    )
    parser.add_argument(
        "--prompt",
        default="released",
        choices=("released", "appendix"),
        help="prompt wording at evaluation (default: the released one, as trained)",
    )
    parser.add_argument("--eval_every", type=int, default=250, help="checkpoint and Test-Unseen sweep interval")
    parser.add_argument("--max_steps", type=int, default=None, help="override the configs' 2,000 steps")
    parser.add_argument(
        "--launcher",
        default="accelerate launch --config_file recipes/accelerate_configs/zero2.yaml",
        help="how the training scripts start (default: 2 GPUs, ZeRO-2, as the paper)",
    )
    parser.add_argument("--tiny", action="store_true", help="every row on the embedded tiny model, on CPU")
    parser.add_argument("--dry-run", action="store_true", help="print every command and stop")
    args = parser.parse_args(argv)
    if args.eval_every < 1 or (args.max_steps is not None and args.max_steps < 1):
        parser.error("--eval_every and --max_steps must be >= 1")
    if args.tiny:
        args.protocol, args.prompt = "strict", "appendix"
    commands = plan(args)
    for what, argv_ in commands:
        print(f"# {what}\n{shlex.join(argv_)}")
        if not args.dry_run:
            subprocess.run(argv_, check=True)
    if args.dry_run:
        print(f"# {sum(w.startswith('GRPO') for w, _ in commands)} rows, {len(commands)} commands")
        return None
    table = write_table(args)
    print(table.read_text())
    return table


if __name__ == "__main__":
    main()
