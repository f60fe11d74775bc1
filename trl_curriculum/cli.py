"""``trl-curriculum``: score difficulties (SA-DE), plot a curriculum, and train (``grpo``, TRL's script plus the
curriculum flags)."""

from __future__ import annotations

import sys

from .cli_args import CommandParser, add_command, positive_float, positive_int
from .difficulty.attention import LAYER_FUSIONS
from .scales import DIFFICULTY_SCALES
from .schedules import SCHEDULES


def _score(args) -> None:
    from datasets import load_from_disk
    from transformers import AutoModelForImageTextToText, AutoProcessor

    import trl_curriculum.offline  # noqa: F401 - registers the offline tiny processor, for models built with it

    from .difficulty import DifficultyEstimator, score_dataset

    dataset = load_from_disk(args.dataset)
    processor = AutoProcessor.from_pretrained(args.model)
    model = AutoModelForImageTextToText.from_pretrained(args.model, dtype="auto").eval()
    estimator = DifficultyEstimator(model, processor, layer_fusion=args.layer_fusion, last_k=args.last_k, layer=args.layer)
    scored = score_dataset(
        estimator, dataset, image_column=args.image_column, prompt_column=args.prompt_column,
        target_column=args.target_column or None, mask_column=args.mask_column, difficulty_column=args.difficulty_column,
        batch_size=args.batch_size, out_dir=args.out, overlays_dir=args.overlays,
    )
    scored.save_to_disk(f"{args.out}/dataset")
    values = scored[args.difficulty_column]
    print(f"Scored {len(values)} rows: difficulty mean {sum(values) / len(values):.4f}, min {min(values):.4f}, "
          f"max {max(values):.4f}; saved to {args.out}/dataset")


def _plot(args) -> None:
    from datasets import load_from_disk

    from .plots import plot_difficulty_distribution, plot_sampling_drift, scheduled_mus
    from .scales import scale_difficulties, validate_difficulties

    dataset = load_from_disk(args.dataset)
    if args.difficulty_column not in dataset.column_names:
        raise ValueError(f"{args.dataset} has no {args.difficulty_column!r} column; its columns are {dataset.column_names}.")
    raw = validate_difficulties(dataset[args.difficulty_column], column=args.difficulty_column, scale=args.scale)
    a = plot_difficulty_distribution(raw, f"{args.out}/difficulty_distribution.png")
    mus = scheduled_mus(args.steps, args.mu0, args.schedule, args.power)
    b = plot_sampling_drift(scale_difficulties(raw, args.scale), mus, args.sigma, f"{args.out}/sampling_drift.png")
    print(f"Wrote {a} and {b}")


def parser() -> CommandParser:
    root = CommandParser(prog="trl-curriculum", description=__doc__)
    commands = root.add_subparsers(dest="command", required=True, parser_class=CommandParser)

    score = add_command(commands, "score", _score,
                        help="SA-DE: add a difficulty column from a VLM's text-to-image attention")
    score.add_argument("--model", required=True, help="vision-language model path or hub id")
    score.add_argument("--dataset", required=True, help="dataset directory (save_to_disk)")
    score.add_argument("--out", required=True, help="output directory: dataset/, difficulty_progress.jsonl (resumable)")
    score.add_argument("--mask_column", default="target_polygon_px",
                       help="target region: polygon [[x, y], ...] px or mask (default: %(default)s)")
    score.add_argument("--target_column", default="target_phrase",
                       help="target phrase to find in the prompt ('' = whole instruction; default: %(default)s)")
    score.add_argument("--image_column", default="image", help="column holding each row's image (default: image)")
    score.add_argument("--prompt_column", default="prompt", help="column holding each row's prompt (default: prompt)")
    score.add_argument("--difficulty_column", default="difficulty",
                       help="column to write (replaced if present; default: difficulty)")
    score.add_argument("--overlays", default=None, help="directory for heatmap overlay PNGs")
    score.add_argument("--batch_size", type=positive_int, default=4, help="rows per forward pass (default: 4)")
    score.add_argument("--layer_fusion", default="linear", choices=LAYER_FUSIONS,
                       help="how decoder layers are combined: linear 1..L (the paper), uniform, last_k, single")
    score.add_argument("--last_k", type=positive_int, default=4, help="layers fused by --layer_fusion last_k")
    score.add_argument("--layer", type=int, default=-1, help="the layer of --layer_fusion single (negative: from the end)")

    plot = add_command(commands, "plot", _plot, help="difficulty distribution and sampling drift PNGs")
    plot.add_argument("--dataset", required=True, help="dataset directory (save_to_disk) with a difficulty column")
    plot.add_argument("--out", required=True, help="output directory for the PNGs")
    plot.add_argument("--difficulty_column", default="difficulty", help="column to plot (default: difficulty)")
    plot.add_argument("--scale", default="rank", choices=DIFFICULTY_SCALES,
                      help="how difficulties are put on [0, 1], as curriculum_difficulty_scale (default: rank)")
    plot.add_argument("--steps", type=positive_int, default=2000, help="optimizer steps of the run drawn (default: 2000)")
    plot.add_argument("--mu0", type=float, default=0.0, help="Gaussian mean at the first step (default: 0)")
    plot.add_argument("--sigma", type=positive_float, default=0.3, help="Gaussian standard deviation (default: 0.3)")
    plot.add_argument("--schedule", default="linear", choices=SCHEDULES, help="how mu moves (default: linear)")
    plot.add_argument("--power", type=positive_float, default=0.5, help="exponent of the power schedule (default: 0.5)")

    commands.add_parser("grpo", add_help=False,
                        help="TRL's `trl grpo` script with the curriculum flags (trl-curriculum grpo --help)")
    return root


def main(argv=None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["grpo"]:  # TRL's own parser takes it from here (dataclass flags, --config YAML)
        from .grpo_script import run

        try:
            return run(argv[1:])
        except (FileNotFoundError, ValueError) as error:
            print(f"trl-curriculum grpo: {error}", file=sys.stderr)
            raise SystemExit(2) from None
    args = parser().parse_command(argv)
    try:
        args.run(args)
    except (FileNotFoundError, ValueError) as error:
        print(f"trl-curriculum {args.command}: {error}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
