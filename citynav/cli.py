"""``citynav``: synthesise, build, render (and evaluate) CityNav data from the command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .data import SPLITS, TIERS


def _synth(args) -> None:
    from .synth import synthesize

    root = synthesize(args.out, seed=args.seed, num_maps=args.maps, episodes_per_map=args.episodes, size_m=args.size_m)
    print(f"Wrote a synthetic CityNav ({args.maps} maps x {args.episodes} episodes, seed {args.seed}) to {root}")


def _build(args) -> None:
    from .build import build_dataset
    from .data import CityNav

    data = CityNav(args.root)
    dataset = build_dataset(
        data, args.split, task=args.task, tier=args.tier, metres_per_pixel=args.metres_per_pixel,
        max_pixels=args.max_pixels, limit=args.limit, strict=not args.skip_malformed,
    )
    dataset.save_to_disk(args.out)
    print(f"Saved {len(dataset)} {args.task} rows of {args.split} to {args.out}")


def _render(args) -> None:
    import cv2

    from .data import CityNav
    from .render import render_episode

    data = CityNav(args.root)
    episode = data.episode(args.episode, split=args.split)
    rendered = render_episode(data, episode, metres_per_pixel=args.metres_per_pixel, max_pixels=args.max_pixels)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(args.out), cv2.cvtColor(rendered.image, cv2.COLOR_RGB2BGR)):
        raise SystemExit(f"Could not write {args.out}: use a .png path in a writable folder.")
    width, height = rendered.frame.size_px
    print(f"Rendered {episode.key} at {rendered.frame.metres_per_pixel:.3f} m/px ({width}x{height}) to {args.out}")


def _eval(args) -> None:
    from .data import CityNav
    from .evaluate import BASELINES, HFPolicy, VLLMPolicy, evaluate

    if args.policy is not None:
        policy = BASELINES[args.policy]()
    elif args.backend == "vllm":
        policy = VLLMPolicy(args.model, max_new_tokens=args.max_new_tokens)
    else:
        from transformers import AutoModelForImageTextToText, AutoProcessor

        import trl_curriculum.offline  # noqa: F401 - registers the offline tiny processor class, if a model uses it

        processor = AutoProcessor.from_pretrained(args.model)
        model = AutoModelForImageTextToText.from_pretrained(args.model, dtype="auto")
        policy = HFPolicy(model.eval(), processor, max_new_tokens=args.max_new_tokens, batch_size=args.batch_size)
    data = CityNav(args.data)
    evaluation = evaluate(
        data, args.split, policy, tier=args.tier, queries=args.queries, actions_per_query=args.max_actions,
        metres_per_pixel=args.metres_per_pixel, max_pixels=args.max_pixels, batch_size=args.batch_size,
        limit=args.limit, out_dir=args.out,
    )
    print(evaluation.table())
    failures = evaluation.summary["failures"]
    if failures:
        print(f"failed episodes by reason: {failures}")
    print(f"Wrote per-episode results and the summary to {args.out}")


def _add_scale(parser) -> None:
    parser.add_argument("--metres-per-pixel", type=float, default=None, help="render at least this coarse (m/px)")
    parser.add_argument("--max-pixels", type=int, default=1024 * 1024, help="pixel budget of the map image")


def parser() -> argparse.ArgumentParser:
    root = argparse.ArgumentParser(prog="citynav", description="CityNav data: synthesise, build datasets, render, evaluate.")
    commands = root.add_subparsers(dest="command", required=True)

    synth = commands.add_parser("synth", help="write a procedural mini-CityNav in the official layout")
    synth.add_argument("--out", required=True, help="output data root")
    synth.add_argument("--seed", type=int, default=0)
    synth.add_argument("--maps", type=int, default=2, help="maps; the last is 'unseen' when there are several")
    synth.add_argument("--episodes", type=int, default=60, help="episodes per map")
    synth.add_argument("--size-m", type=float, default=160.0, help="side of each square map in metres")
    synth.set_defaults(run=_synth)

    build = commands.add_parser("build", help="build a GRPO or SFT datasets.Dataset (save_to_disk)")
    build.add_argument("--root", required=True, help="CityNav data root")
    build.add_argument("--split", required=True, choices=SPLITS)
    build.add_argument("--out", required=True, help="output dataset directory")
    build.add_argument("--task", default="grpo", choices=("grpo", "sft"))
    build.add_argument("--tier", default=None, choices=TIERS)
    build.add_argument("--limit", type=int, default=None, help="only the first N episodes")
    build.add_argument("--skip-malformed", action="store_true", help="skip and count malformed episodes instead of failing")
    _add_scale(build)
    build.set_defaults(run=_build)

    render = commands.add_parser("render", help="render the map image of one episode to a PNG")
    render.add_argument("--root", required=True)
    render.add_argument("--episode", required=True, help="episode id 'map_name:object_id:desc_id'")
    render.add_argument("--split", default=None, choices=SPLITS, help="where to look (default: every split)")
    render.add_argument("--out", required=True, help="output PNG")
    _add_scale(render)
    render.set_defaults(run=_render)

    evaluation = commands.add_parser("eval", help="closed-loop evaluation: NE, SR, OSR, SPL")
    evaluation.add_argument("--data", required=True, help="CityNav data root")
    evaluation.add_argument("--split", required=True, choices=SPLITS)
    who = evaluation.add_mutually_exclusive_group(required=True)
    who.add_argument("--model", help="model path or hub id (a vision-language model with its processor)")
    who.add_argument("--policy", choices=("random", "landmark", "oracle"), help="a baseline instead of a model")
    evaluation.add_argument("--out", required=True, help="output directory (episodes_*.jsonl, summary_*.json, metrics_*.md)")
    evaluation.add_argument("--backend", default="transformers", choices=("transformers", "vllm"))
    evaluation.add_argument("--tier", default=None, choices=TIERS)
    evaluation.add_argument("--queries", type=int, default=2, help="goal queries per episode (FlightGPT: 2)")
    evaluation.add_argument("--max-actions", type=int, default=75, help="planner actions per query (FlightGPT: 75)")
    evaluation.add_argument("--max-new-tokens", type=int, default=256)
    evaluation.add_argument("--batch-size", type=int, default=8)
    evaluation.add_argument("--limit", type=int, default=None, help="only the first N episodes")
    _add_scale(evaluation)
    evaluation.set_defaults(run=_eval)
    return root


def main(argv=None) -> None:
    args = parser().parse_args(argv)
    try:
        args.run(args)
    except (FileNotFoundError, ValueError, KeyError) as error:
        message = error.args[0] if isinstance(error, KeyError) and error.args else error
        print(f"citynav {args.command}: {message}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
