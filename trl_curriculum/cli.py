"""``trl-curriculum``: score difficulties (``score``: SA-DE or pass rates), plot a curriculum (``plot``), train
(``grpo``, TRL's script plus the curriculum flags), build reasoning-gym datasets (``reasoning-gym``) and fetch the
real model offline (``real-model``)."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import NoReturn

from .cli_args import (
    CommandParser,
    add_command,
    non_negative_int,
    positive_float,
    positive_int,
    run_command,
    unit_float,
)
from .difficulty.attention import LAYER_FUSIONS
from .difficulty.scorer import SADE_FEATURE_ID, SADE_PROTOCOLS
from .scales import DIFFICULTY_SCALES, PASS_RATE_FEATURE_ID
from .schedules import SCHEDULES


def _load_dataset(name: str):
    """The one split ``--dataset`` names, refused when it has no rows (as an empty data file is)."""
    from .grpo_script import load_named_dataset

    dataset = load_named_dataset(name)
    if hasattr(dataset, "keys"):  # a file loads as {"train": ...}
        if "train" not in dataset:
            raise ValueError(f"{name} has splits {list(dataset)}; point --dataset at one split's data.")
        dataset = dataset["train"]
    if len(dataset) == 0:
        raise ValueError(f"{name} is empty: there are no rows to load.")
    return dataset


# Options of one scoring method only: given to the other, they would be silently ignored (refused instead).
# Their argparse default is None so that "given" can be told from "left at the default" (filled in below).
SADE_OPTIONS = {
    "mask_column": "target_polygon_px",
    "target_column": "target_phrase",
    "image_column": "image",
    "overlays": None,
    "layer_fusion": "linear",
    "last_k": 4,
    "layer": -1,
    "sade_protocol": "paper",
}
PASS_RATE_OPTIONS = {
    "reward_funcs": None,
    "reward_weights": None,
    "reward_range": [0.0, 1.0],
    "num_samples": 8,
    "max_new_tokens": 256,
    "temperature": 1.0,
    "backend": "transformers",
    "seed": 0,
}
SCORED_DATA = "data/train.parquet"


def _method_options(args) -> None:
    """Refuse options of the other method, then fill in this method's defaults."""
    mine, other = (SADE_OPTIONS, PASS_RATE_OPTIONS) if args.method == "sade" else (PASS_RATE_OPTIONS, SADE_OPTIONS)
    given = [f"--{name}" for name in other if getattr(args, name) is not None]
    if given:
        raise ValueError(
            f"{', '.join(given)} only apply to --method {'pass-rate' if args.method == 'sade' else 'sade'}."
        )
    for name, default in mine.items():
        if getattr(args, name) is None:
            setattr(args, name, default)


def _device(name: str) -> str:
    import torch

    if name != "auto":
        return name
    if torch.cuda.is_available():
        return "cuda"
    if getattr(torch.backends, "mps", None) is not None and torch.backends.mps.is_available():
        return "mps"
    return "cpu"


def _load_kwargs(args) -> dict:
    import torch

    dtype = args.dtype if args.dtype == "auto" else getattr(torch, args.dtype)
    return {"dtype": dtype}


def _refuse_a_file_on_the_way(out: str, folder: Path) -> None:
    """Refuse, before any work, an ``--out`` whose ``folder`` cannot be made: a file stands on its path."""
    for part in (folder, *folder.parents):
        if part.exists():
            if not part.is_dir():
                raise ValueError(f"--out {out}: {part} is a file, not a folder; the output needs a folder.")
            return


def _score(args) -> None:
    from .files import replace_atomically

    _method_options(args)
    _refuse_a_file_on_the_way(args.out, Path(args.out) / SCORED_DATA.split("/")[0])
    dataset = _load_dataset(args.dataset)
    _check_output_column(dataset, args)
    _check_scored_output(args)
    scored = _score_sade(args, dataset) if args.method == "sade" else _score_pass_rate(args, dataset)
    target = Path(args.out) / SCORED_DATA
    target.parent.mkdir(parents=True, exist_ok=True)
    # scoring in place (--dataset <out>/data) never sees a half-written file
    replace_atomically(target, lambda partial: scored.to_parquet(str(partial)))
    values = scored[args.difficulty_column]
    print(
        f"Scored {len(values)} rows ({args.method}): difficulty mean {sum(values) / len(values):.4f}, "
        f"min {min(values):.4f}, max {max(values):.4f}; saved to {target}\n"
        f"Train on it: --dataset_name {target.parent} (TRL's scripts, trl-curriculum grpo), or "
        f"datasets.load_dataset({str(target.parent)!r}, split='train')"
    )


def _refuse_replacing(out, written: list[Path], why: str = "") -> NoReturn:
    """Refuse to write over the dataset files ``written`` in ``--out`` (what ``reasoning-gym`` and ``score`` do
    without ``--overwrite``), naming them and, when given, ``why`` they are not the command's own to replace."""
    raise ValueError(
        f"--out {out} already holds a dataset ({', '.join(str(p) for p in written)}){why}: choose another "
        "folder, or pass --overwrite to replace it."
    )


def _recorded_rows(progress: Path) -> str | None:
    """The dataset fingerprint in the job record heading the progress file ``progress``; None without one."""
    try:
        with open(progress, encoding="utf-8") as f:
            return json.loads(f.readline())["job"]["dataset"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _check_scored_output(args) -> None:
    """Refuse, without ``--overwrite``, to write over a dataset at ``<out>/data/train.parquet`` that is not this
    job's own output.

    It is the job's own when ``--out`` holds this method's progress file and the job it records was on the same
    rows (the file's content fingerprint, every column but the difficulty column, is the one recorded). The rest
    of the job (the input's rows, model, settings) is compared with that same record as scoring starts, and any
    other job is refused there, before anything is written: so a resumed or repeated job, and scoring in place
    (``--dataset <out>/data``), replace only what that job wrote, and a dataset put there by hand or by another
    command is never replaced unasked."""
    from .difficulty.pass_rate import PROGRESS_FILE as PASS_RATE_PROGRESS
    from .difficulty.scorer import PROGRESS_FILE as SADE_PROGRESS
    from .fingerprint import dataset_fingerprint

    target = Path(args.out) / SCORED_DATA
    if args.overwrite or not target.exists():
        return
    progress = Path(args.out) / (SADE_PROGRESS if args.method == "sade" else PASS_RATE_PROGRESS)
    recorded = _recorded_rows(progress)
    if recorded is None:
        _refuse_replacing(args.out, [target], f", and no {progress.name} there says a {args.method} job wrote it")
    try:
        rows = dataset_fingerprint(_load_dataset(str(target)), exclude=(args.difficulty_column,))
    except ValueError:  # unreadable or empty: not what a finished job wrote
        rows = None
    if rows != recorded:
        _refuse_replacing(args.out, [target], f", whose rows are not those the job in {progress} scored")


def _check_output_column(dataset, args) -> None:
    """Refuse to write the difficulty over a column the dataset uses for something else (the prompt, the answer a
    reward reads...): only a difficulty column a scorer of ours wrote is replaced without ``--overwrite_column``."""
    column = args.difficulty_column
    if column not in dataset.column_names or args.overwrite_column:
        return
    feature_id = getattr(dataset.features.get(column), "id", None)
    ours = isinstance(feature_id, str) and (
        feature_id.startswith(PASS_RATE_FEATURE_ID) or feature_id == SADE_FEATURE_ID
    )
    if column == args.prompt_column or not ours:
        raise ValueError(
            f"{args.dataset} already has a {column!r} column ({dataset.features[column]}), which this score would "
            f"replace. Write the difficulty to another column (--difficulty_column), or pass --overwrite_column."
        )


def _score_sade(args, dataset):
    from transformers import AutoModelForImageTextToText, AutoProcessor

    import trl_curriculum.offline  # noqa: F401 - registers the offline tiny processor, for models built with it

    from .difficulty import DifficultyEstimator, score_dataset

    processor = AutoProcessor.from_pretrained(args.model)
    model = AutoModelForImageTextToText.from_pretrained(args.model, **_load_kwargs(args))
    model = model.to(_device(args.device)).eval()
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
    from .difficulty.pass_rate import HFSampler, VLLMSampler, check_scoring_inputs, score_pass_rate
    from .grpo_script import reward_function

    if not args.reward_funcs:
        raise ValueError("--method pass-rate needs --reward_funcs: the rewards that decide what 'passed' means.")
    if args.reward_weights is not None and not all(math.isfinite(w) for w in args.reward_weights):
        raise ValueError(f"--reward_weights must be finite numbers, got {args.reward_weights}.")
    if args.reward_weights is not None and len(args.reward_weights) != len(args.reward_funcs):
        raise ValueError(
            f"Got {len(args.reward_weights)} --reward_weights for {len(args.reward_funcs)} --reward_funcs."
        )
    low, high = args.reward_range
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise ValueError(f"--reward_range must be two finite numbers low < high, got {args.reward_range}.")
    funcs = [reward_function(name) for name in args.reward_funcs]  # named before the model loads
    check_scoring_inputs(dataset, funcs, args.prompt_column, source=args.dataset)  # so are bad rows and columns
    if args.backend == "vllm":
        sampler = VLLMSampler(
            args.model,
            max_new_tokens=args.max_new_tokens,
            temperature=args.temperature,
            dtype=args.dtype,
        )
    else:
        from transformers import AutoModelForCausalLM, AutoTokenizer

        tokenizer = AutoTokenizer.from_pretrained(args.model)
        model = AutoModelForCausalLM.from_pretrained(args.model, **_load_kwargs(args))
        model = model.to(_device(args.device)).eval()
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
        seed=args.seed,
    )


def _reasoning_gym(args) -> None:
    from importlib.metadata import version

    from .files import replace_atomically, write_atomic
    from .reasoning_gym_tasks import TaskLevels, build_splits

    tasks = [TaskLevels.parse(spec) for spec in args.tasks]
    if not args.out.strip():
        raise ValueError("--out is empty: name the folder the dataset goes to.")
    data = Path(args.out) / SCORED_DATA.split("/")[0]
    _refuse_a_file_on_the_way(args.out, data)
    written = [data / f"{split}.parquet" for split in ("train", "test") if (data / f"{split}.parquet").exists()]
    if written and not args.overwrite:
        _refuse_replacing(args.out, written)
    pool, held_out = build_splits(tasks, args.per_level, args.held_out_per_level, args.seed, args.answer_format)
    data.mkdir(parents=True, exist_ok=True)
    for split, rows in (("train", pool), ("test", held_out)):
        if len(rows):
            replace_atomically(data / f"{split}.parquet", lambda partial, rows=rows: rows.to_parquet(str(partial)))
        else:  # no held-out split: an earlier job's (replaced under --overwrite) must not be read as this one's
            (data / f"{split}.parquet").unlink(missing_ok=True)
    made_with = {  # what remakes these rows
        "tasks": args.tasks,
        "seed": args.seed,
        "per_level": args.per_level,
        "held_out_per_level": args.held_out_per_level,
        "answer_format": args.answer_format,
        "reasoning_gym": version("reasoning-gym"),
    }
    write_atomic(data.parent / "tasks.json", json.dumps(made_with, indent=2))
    levels = ", ".join(f"{t.task} {t.count} levels" for t in tasks)
    print(
        f"Wrote {len(pool)} training and {len(held_out)} held-out problems ({levels}) to {data}\n"
        f"Train on it: --dataset_name {data} --reward_funcs trl_curriculum.reasoning_gym_tasks.reasoning_gym_reward "
        "(TRL's scripts, trl-curriculum grpo; --curriculum levelup --curriculum_task_column task for the level-up "
        "rule)"
    )


def _real_model(args) -> None:
    from .pretrained import real_model_path

    print(real_model_path(args.name, cache_dir=args.cache_dir))


def _plot(args) -> None:
    from .plots import drawn_steps, plot_difficulty_distribution, plot_sampling_drift, scheduled_mus
    from .scales import scale_difficulties, validate_difficulties

    dataset = _load_dataset(args.dataset)
    if args.difficulty_column not in dataset.column_names:
        raise ValueError(
            f"{args.dataset} has no {args.difficulty_column!r} column; its columns are {dataset.column_names}."
        )
    raw = validate_difficulties(
        dataset[args.difficulty_column], column=args.difficulty_column, scale=args.scale, source=args.dataset
    )
    a = plot_difficulty_distribution(raw, f"{args.out}/difficulty_distribution.png")
    steps = drawn_steps(args.steps)  # a bounded number of columns, however long the run
    mus = scheduled_mus(args.steps, args.mu0, args.schedule, args.power, steps=steps)
    b = plot_sampling_drift(
        scale_difficulties(raw, args.scale), mus, args.sigma, f"{args.out}/sampling_drift.png", steps=steps
    )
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
        help="dataset: a save_to_disk or data-file directory, a .json/.jsonl/.csv/.parquet file or a hub id",
    )
    score.add_argument(
        "--out",
        required=True,
        help=f"output directory: {SCORED_DATA} (what load_dataset and TRL's --dataset_name read: pass "
        "--dataset_name <out>/data) and the resumable progress file (sade: difficulty_progress.jsonl, pass-rate: "
        "pass_rate_progress.jsonl); a rerun continues the same job and refuses a different one",
    )
    score.add_argument("--prompt_column", default="prompt", help="column holding each row's prompt (default: prompt)")
    score.add_argument(
        "--difficulty_column",
        default="difficulty",
        help="column to write (default: difficulty); a column the dataset already has is refused unless a scorer of "
        "ours wrote it or --overwrite_column is given",
    )
    score.add_argument(
        "--overwrite_column",
        action="store_true",
        help="replace --difficulty_column even when the dataset holds another column of that name",
    )
    score.add_argument(
        "--overwrite",
        action="store_true",
        help=f"replace a dataset already at <out>/{SCORED_DATA} that this job did not write (a rerun of the same "
        "job, resumed or in place, replaces its own output without it)",
    )
    score.add_argument("--batch_size", type=positive_int, default=4, help="rows per forward pass (default: 4)")
    score.add_argument(
        "--device",
        default="auto",
        help="where the model runs: auto (cuda, else mps, else cpu), cpu, cuda, cuda:1, ...",
    )
    score.add_argument(
        "--dtype",
        default="auto",
        choices=("auto", "float32", "bfloat16", "float16"),
        help="weights' dtype (auto: the checkpoint's; default: auto)",
    )
    sade = "sade only: "
    score.add_argument(
        "--mask_column",
        default=None,
        help=f"{sade}target region, a polygon [[x, y], ...] px or a mask (default: {SADE_OPTIONS['mask_column']})",
    )
    score.add_argument(
        "--target_column",
        default=None,
        help=f"{sade}target phrase to find in the prompt ('' = whole instruction; default: "
        f"{SADE_OPTIONS['target_column']})",
    )
    score.add_argument("--image_column", default=None, help=f"{sade}column holding each row's image (default: image)")
    score.add_argument("--overlays", default=None, help=f"{sade}directory for heatmap overlay PNGs")
    score.add_argument(
        "--layer_fusion",
        default=None,
        choices=LAYER_FUSIONS,
        help=f"{sade}how decoder layers are combined: linear 1..L (the paper; default), uniform, last_k, single",
    )
    score.add_argument("--last_k", type=positive_int, default=None, help=f"{sade}layers fused by last_k (default: 4)")
    score.add_argument(
        "--layer", type=int, default=None, help=f"{sade}the layer of --layer_fusion single (negative: from the end)"
    )
    score.add_argument(
        "--sade_protocol",
        default=None,
        choices=SADE_PROTOCOLS,
        help=f"{sade}'paper' (the target phrase's tokens in the row's prompt; default) or 'released' (the "
        "description as the only text, the image at half size, as the released script)",
    )
    rate = "pass-rate only: "
    score.add_argument(
        "--reward_funcs",
        nargs="+",
        default=None,
        help=f"{rate}reward names `trl grpo` accepts or import paths 'pkg.module.func' (required)",
    )
    score.add_argument(
        "--reward_weights",
        nargs="+",
        type=float,
        default=None,
        help=f"{rate}one finite weight per reward function (default: 1 each)",
    )
    score.add_argument(
        "--reward_range",
        nargs=2,
        type=float,
        default=None,
        help=f"{rate}[low, high] of the weighted reward, normalised to [0, 1] (default: 0 1)",
    )
    score.add_argument(
        "--num_samples", type=positive_int, default=None, help=f"{rate}sampled completions per prompt (default: 8)"
    )
    score.add_argument(
        "--max_new_tokens", type=positive_int, default=None, help=f"{rate}completion budget (default: 256)"
    )
    score.add_argument(
        "--temperature",
        type=positive_float,
        default=None,
        help=f"{rate}sampling temperature, as in training (default: 1.0)",
    )
    score.add_argument(
        "--seed",
        type=int,
        default=None,
        help=f"{rate}seed of the samples; a row's samples depend on the row and this seed only (default: 0)",
    )
    score.add_argument(
        "--backend",
        default=None,
        choices=("transformers", "vllm"),
        help=f"{rate}how completions are generated (default: transformers; vllm: see the README's vLLM section)",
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
    plot.add_argument(
        "--mu0", type=unit_float, default=0.0, help="Gaussian mean at the first step, in [0, 1] (default: 0)"
    )
    plot.add_argument("--sigma", type=positive_float, default=0.3, help="Gaussian standard deviation (default: 0.3)")
    plot.add_argument("--schedule", default="linear", choices=SCHEDULES, help="how mu moves (default: linear)")
    plot.add_argument(
        "--power", type=positive_float, default=0.5, help="exponent of the power schedule (default: 0.5)"
    )

    gym = add_command(
        commands,
        "reasoning-gym",
        _reasoning_gym,
        help="reasoning-gym tasks over their curriculum levels as a training and held-out parquet dataset",
    )
    gym.add_argument(
        "--tasks",
        nargs="+",
        required=True,
        help="task:attribute=first-last[,attribute=first-last] per task, e.g. chain_sum:num_digits=0-3",
    )
    gym.add_argument("--out", required=True, help="output directory: data/train.parquet and data/test.parquet")
    gym.add_argument("--per_level", type=positive_int, default=50, help="training problems per level (default: 50)")
    gym.add_argument(
        "--held_out_per_level",
        type=non_negative_int,
        default=20,
        help="held-out problems per level (default: 20; 0: no held-out split)",
    )
    gym.add_argument("--seed", type=int, default=0, help="seed of the problems (default: 0)")
    gym.add_argument(
        "--answer_format",
        default="plain",
        choices=("plain", "tag"),
        help="plain: the task's own words; tag: the prompt asks for <answer>...</answer> (default: plain)",
    )
    gym.add_argument("--overwrite", action="store_true", help="replace a dataset already in --out")

    real = add_command(
        commands,
        "real-model",
        _real_model,
        help="print the folder of a real pretrained model shipped as GGUF in a registry package (built on first use)",
    )
    real.add_argument("--name", default="smollm2-135m-instruct", help="which model (default: smollm2-135m-instruct)")
    real.add_argument(
        "--cache_dir", default=None, help="where the folder goes (default: $TRL_CURRICULUM_CACHE or ~/.cache/...)"
    )

    commands.add_parser(
        "grpo", add_help=False, help="TRL's `trl grpo` script with the curriculum flags (trl-curriculum grpo --help)"
    )
    return root


def main(argv=None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["grpo"]:  # TRL's own parser takes it from here (dataclass flags, --config YAML)
        from .grpo_script import run

        # the trainer is dropped: a console script exits with sys.exit(main())
        run_command(lambda: run(argv[1:]), "trl-curriculum grpo")
        return
    args = parser().parse_command(argv)
    run_command(lambda: args.run(args), f"trl-curriculum {args.command}")


if __name__ == "__main__":
    main()
