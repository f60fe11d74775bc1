"""Closed-loop CityNav evaluation of a trained model (or a baseline) over several splits, as the paper's table.

    python recipes/eval_citynav.py --model_name_or_path outputs/my-run --citynav_root /data/citynav
    python recipes/eval_citynav.py --policy oracle --citynav_root /data/citynav      # check the loop: SR ~100%

Writes per-episode JSONL, summaries and ``report/metrics.md`` (NE, SR, OSR, SPL per split) under --output_dir.
Without a model or policy it evaluates the embedded tiny default on a synthetic mini-CityNav.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from trl import ModelConfig, TrlParser

from citynav.evaluate import BASELINES, PROTOCOLS, HFPolicy, refuse_existing_results
from citynav.pipeline import CityNavDataArguments, data_root, evaluate_splits, load_vision_model
from citynav.report import PIPELINE_ONLY_NOTE, write_report


@dataclass
class EvalCityNavArguments(CityNavDataArguments):
    """Script arguments of the evaluation recipe (plus ``CityNavDataArguments``)."""

    output_dir: str = field(default="outputs/eval-citynav", metadata={"help": "Where results and the report go."})
    overwrite: bool = field(default=False, metadata={"help": "Replace results already in output_dir."})
    protocol: str = field(
        default="strict",
        metadata={
            "help": "How episodes count: strict (ours) or flightgpt (FlightGPT's released evaluation: "
            "2,000 new tokens unless max_new_tokens is set).",
            "choices": ["strict", "flightgpt"],
        },
    )
    policy: str | None = field(
        default=None, metadata={"help": "A baseline instead of a model.", "choices": sorted(BASELINES)}
    )
    splits: list[str] = field(
        default_factory=lambda: ["val_seen", "val_unseen", "test_unseen"], metadata={"help": "Splits to evaluate."}
    )
    limit: int | None = field(default=None, metadata={"help": "Only the first N episodes of each split."})
    queries: int = field(default=2, metadata={"help": "Goal queries per episode (FlightGPT: 2)."})
    max_actions: int = field(default=75, metadata={"help": "Planner actions per query (FlightGPT: 75)."})
    max_new_tokens: int | None = field(
        default=None, metadata={"help": "Completion budget of each query; None: the protocol's (512 or 2,000)."}
    )
    batch_size: int = field(default=8, metadata={"help": "Queries per generate() call."})
    tiny_max_image_tokens: int = field(
        default=64, metadata={"help": "Visual tokens per image of the tiny default model."}
    )


def main(args, model_args):
    root = data_root(args, args.output_dir)
    out = Path(args.output_dir)
    if not args.overwrite:  # before a model is loaded: a collision costs nothing
        refuse_existing_results(out, args.splits)
    if args.max_new_tokens is None:
        args.max_new_tokens = PROTOCOLS[args.protocol].max_new_tokens
    note = None
    if args.policy is not None:
        policy = BASELINES[args.policy]()
        title = f"baseline: {args.policy}"
    else:
        model, processor, tiny = load_vision_model(model_args, args.tiny_max_image_tokens)
        note = PIPELINE_ONLY_NOTE if tiny else None
        policy = HFPolicy(model.eval(), processor, max_new_tokens=args.max_new_tokens, batch_size=args.batch_size)
        title = model_args.model_name_or_path or "tiny default model"
    evaluations = evaluate_splits(
        policy,
        root,
        args.splits,
        out,
        limit=args.limit,
        queries=args.queries,
        max_actions=args.max_actions,
        batch_size=args.batch_size,
        max_pixels=args.max_pixels,
        metres_per_pixel=args.metres_per_pixel,
        overwrite=args.overwrite,
        protocol=args.protocol,
        prompt=args.prompt,
    )
    report = write_report(out / "report", [], evaluations, title=title, note=note)
    print((report / "metrics.md").read_text())
    return evaluations


if __name__ == "__main__":
    main(*TrlParser((EvalCityNavArguments, ModelConfig)).parse_args_and_config())
