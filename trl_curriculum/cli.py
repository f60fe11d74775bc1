"""``trl-curriculum``: score difficulties (SA-DE), plot a curriculum, and train (``grpo``, TRL's script plus the
curriculum flags)."""

from __future__ import annotations

import sys

from .cli_args import CommandParser, add_command, positive_float, positive_int
from .difficulty.attention import LAYER_FUSIONS
from .difficulty.scorer import SADE_PROTOCOLS
from .scales import DIFFICULTY_SCALES
from .schedules import SCHEDULES


def _load_dataset(name: str):
    from .grpo_script import load_named_dataset

    dataset = load_named_dataset(name)
    if hasattr(dataset, "keys"):  # a file loads as {"train": ...}
        if "train" not in dataset:
            raise ValueError(f"{name} has splits {list(dataset)}; point --dataset at one split's data.")
        dataset = dataset["train"]
    return dataset


def _score(args) -> None:
    dataset = _load_dataset(args.dataset)
    scored = _score_sade(args, dataset) if args.method == "sade" else _score_pass_rate(args, dataset)
    scored.save_to_disk(f"{args.out}/dataset")
    values = scored[args.difficulty_column]
    print(
        f"Scored {len(values)} rows ({args.method}): difficulty mean {sum(values) / len(values):.4f}, "
        f"min {min(values):.4f}, max {max(values):.4f}; saved to {args.out}/dataset"
    )


def _score_sade(args, dataset):
    from transformers import AutoModelForImageTextToText, AutoProcessor

    import trl_curriculum.offline  # noqa: F401 - registers the offline tiny processor, for models built with it

    from .difficulty import DifficultyEstimator, score_dataset

    processor = AutoProcessor.from_pretrained(args.model)
    model = AutoModelForImageTextToText.from_pretrained(args.model, dtype="auto").eval()
    estimator = DifficultyEstimator(
        model, processor, layer_fusion=args.layer_fusion, last_k=args.last_k, layer=args.layer
    )
    return score_dataset(
        estimator,
        dataset,
        image_column=args.image_column,
        prompt_column=args.prompt_column,
        target_column=args.target_column or None,
        mask_column=args.mask_column,
        difficulty_column=args.difficulty_column,
        batch_size=args.batch_size,
        out_dir=args.out,
        overlays_dir=args.overlays,
        protocol=args.sade_protocol,
    )


def _score_pass_rate(args, dataset):
    from .difficulty.pass_rate import HFSampler, VLLMSampler, score_pass_rate
    from .grpo_script import reward_function

    if not args.reward_funcs:
        raise ValueError("--method pass-rate needs --reward_funcs: the rewards that decide what 'passed' means.")
    funcs = [reward_function(name) for name in args.reward_funcs]  # named before the model loads
    if args.backend == "vllm":
        sampler = VLLMSampler(args.model, max_new_tokens=args.max_new_tokens, temperature=args.temperature)
    else:
        from transformers import AutoModelForCausalLM, AutoTokenizer

        tokenizer = AutoTokenizer.from_pretrained(args.model)
        model = AutoModelForCausalLM.from_pretrained(args.model, dtype="auto").eval()
        sampler = HFSampler(model, tokenizer, max_new_tokens=args.max_new_tokens, temperature=args.temperature)
    return score_pass_rate(
        sampler,
        dataset,
        funcs,
        reward_weights=args.reward_weights,
        num_samples=args.num_samples,
        reward_range=tuple(args.reward_range),
        prompt_column=args.prompt_column,
        difficulty_column=args.difficulty_column,
        batch_size=args.batch_size,
        out_dir=args.out,
    )


def _plot(args) -> None:
    from datasets import load_from_disk

    from .plots import plot_difficulty_distribution, plot_sampling_drift, scheduled_mus
    from .scales import scale_difficulties, validate_difficulties

    dataset = load_from_disk(args.dataset)
    if args.difficulty_column not in dataset.column_names:
        raise ValueError(
            f"{args.dataset} has no {args.difficulty_column!r} column; its columns are {dataset.column_names}."
        )
    raw = validate_difficulties(dataset[args.difficulty_column], column=args.difficulty_column, scale=args.scale)
    a = plot_difficulty_distribution(raw, f"{args.out}/difficulty_distribution.png")
    mus = scheduled_mus(args.steps, args.mu0, args.schedule, args.power)
    b = plot_sampling_drift(scale_difficulties(raw, args.scale), mus, args.sigma, f"{args.out}/sampling_drift.png")
    print(f"Wrote {a} and {b}")


def parser() -> CommandParser:
    root = CommandParser(prog="trl-curriculum", description=__doc__)
    commands = root.add_subparsers(dest="command", required=True, parser_class=CommandParser)

    score = add_command(
        commands,
        "score",
        _score,
        help="add a difficulty column: SA-DE (a VLM's text-to-image attention) or pass rate (a model's own samples)",
    )
    score.add_argument(
        "--method",
        default="sade",
        choices=("sade", "pass-rate"),
        help="sade: 1 - SoftIoU(attention, target mask); pass-rate: 1 - mean reward of "
        "--num_samples sampled completions (default: sade)",
    )
    score.add_argument(
        "--model", required=True, help="model path or hub id (sade: a vision-language model; pass-rate: a causal LM)"
    )
    score.add_argument(
        "--dataset",
        required=True,
        help="dataset: a save_to_disk directory, a .json/.jsonl/.csv/.parquet file or a hub id",
    )
    score.add_argument(
        "--out", required=True, help="output directory: dataset/, difficulty_progress.jsonl (resumable)"
    )
    score.add_argument(
        "--mask_column",
        default="target_polygon_px",
        help="target region: polygon [[x, y], ...] px or mask (default: %(default)s)",
    )
    score.add_argument(
        "--target_column",
        default="target_phrase",
        help="target phrase to find in the prompt ('' = whole instruction; default: %(default)s)",
    )
    score.add_argument("--image_column", default="image", help="column holding each row's image (default: image)")
    score.add_argument("--prompt_column", default="prompt", help="column holding each row's prompt (default: prompt)")
    score.add_argument(
        "--difficulty_column", default="difficulty", help="column to write (replaced if present; default: difficulty)"
    )
    score.add_argument("--overlays", default=None, help="directory for heatmap overlay PNGs")
    score.add_argument("--batch_size", type=positive_int, default=4, help="rows per forward pass (default: 4)")
    score.add_argument(
        "--layer_fusion",
        default="linear",
        choices=LAYER_FUSIONS,
        help="how decoder layers are combined: linear 1..L (the paper), uniform, last_k, single",
    )
    score.add_argument("--last_k", type=positive_int, default=4, help="layers fused by --layer_fusion last_k")
    score.add_argument(
        "--layer", type=int, default=-1, help="the layer of --layer_fusion single (negative: from the end)"
    )
    score.add_argument(
        "--sade_protocol",
        default="paper",
        choices=SADE_PROTOCOLS,
        help="sade: 'paper' (the target phrase's tokens in the row's prompt) or 'released' (the description as the "
        "only text, the image at half size, as the released script)",
    )
    score.add_argument(
        "--reward_funcs",
        nargs="+",
        default=None,
        help="pass-rate: reward names `trl grpo` accepts or import paths 'pkg.module.func'",
    )
    score.add_argument(
        "--reward_weights",
        nargs="+",
        type=float,
        default=None,
        help="pass-rate: one weight per reward function (default: 1 each)",
    )
    score.add_argument(
        "--reward_range",
        nargs=2,
        type=float,
        default=[0.0, 1.0],
        help="pass-rate: [low, high] of the weighted reward, normalised to [0, 1] (default: 0 1)",
    )
    score.add_argument(
        "--num_samples", type=positive_int, default=8, help="pass-rate: sampled completions per prompt (default: 8)"
    )
    score.add_argument(
        "--max_new_tokens", type=positive_int, default=256, help="pass-rate: completion budget (default: 256)"
    )
    score.add_argument(
        "--temperature",
        type=positive_float,
        default=1.0,
        help="pass-rate: sampling temperature, as in training (default: 1.0)",
    )
    score.add_argument(
        "--backend",
        default="transformers",
        choices=("transformers", "vllm"),
        help="pass-rate: how completions are generated (vllm: pip install vllm)",
    )

    plot = add_command(commands, "plot", _plot, help="difficulty distribution and sampling drift PNGs")
    plot.add_argument("--dataset", required=True, help="dataset directory (save_to_disk) with a difficulty column")
    plot.add_argument("--out", required=True, help="output directory for the PNGs")
    plot.add_argument("--difficulty_column", default="difficulty", help="column to plot (default: difficulty)")
    plot.add_argument(
        "--scale",
        default="rank",
        choices=DIFFICULTY_SCALES,
        help="how difficulties are put on [0, 1], as curriculum_difficulty_scale (default: rank)",
    )
    plot.add_argument(
        "--steps", type=positive_int, default=2000, help="optimizer steps of the run drawn (default: 2000)"
    )
    plot.add_argument("--mu0", type=float, default=0.0, help="Gaussian mean at the first step (default: 0)")
    plot.add_argument("--sigma", type=positive_float, default=0.3, help="Gaussian standard deviation (default: 0.3)")
    plot.add_argument("--schedule", default="linear", choices=SCHEDULES, help="how mu moves (default: linear)")
    plot.add_argument(
        "--power", type=positive_float, default=0.5, help="exponent of the power schedule (default: 0.5)"
    )

    commands.add_parser(
        "grpo", add_help=False, help="TRL's `trl grpo` script with the curriculum flags (trl-curriculum grpo --help)"
    )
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
