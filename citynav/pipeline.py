"""What the CityNav recipes chain together: a data root, cached datasets, the model, evaluation.

Kept out of the recipe scripts so they read top to bottom (parse, build, train, save, evaluate) and so the
same steps are reachable from Python. Multi-process safe: the main process writes shared files first, the
others then read them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from accelerate import PartialState
from datasets import load_from_disk

from .build import build_dataset
from .data import CityNav
from .report import PIPELINE_ONLY_NOTE
from .synth import synthesize


@dataclass
class CityNavDataArguments:
    """Where the data comes from and how the map images are drawn.

    Args:
        citynav_root (`str` or `None`): A CityNav data root (the official files, or ``citynav synth`` output);
            `None`: a mini-CityNav is synthesised under ``<output_dir>/data/city``.
        synth_maps / synth_episodes / synth_size_m / synth_seed: The synthetic city, when one is made.
        max_pixels (`int`): Pixel budget of each map image (a full block at 0.1 m/px is ~20k visual tokens).
        metres_per_pixel (`float` or `None`): Render at least this coarse.
    """

    citynav_root: str | None = field(default=None, metadata={"help": "CityNav data root; None: synthesise a mini-CityNav."})
    synth_maps: int = field(default=2, metadata={"help": "Synthetic maps (the last one is 'unseen')."})
    synth_episodes: int = field(default=40, metadata={"help": "Synthetic episodes per map."})
    synth_size_m: float = field(default=100.0, metadata={"help": "Side of each synthetic map in metres."})
    synth_seed: int = field(default=0, metadata={"help": "Seed of the synthetic city."})
    max_pixels: int = field(default=1024 * 1024, metadata={"help": "Pixel budget of each map image."})
    metres_per_pixel: float | None = field(default=None, metadata={"help": "Render at least this coarse (m/px)."})


@dataclass
class CityNavTrainingArguments(CityNavDataArguments):
    """What a CityNav training recipe trains on (plus ``CityNavDataArguments``).

    Args:
        train_split (`str`): Split to train on.
        train_limit (`int` or `None`): Only the first N episodes.
        tiny_max_image_tokens (`int`): Visual tokens per image of the embedded tiny model (no model given).
    """

    train_split: str = field(default="train_seen", metadata={"help": "Split to train on."})
    train_limit: int | None = field(default=None, metadata={"help": "Only the first N training episodes."})
    tiny_max_image_tokens: int = field(default=64, metadata={"help": "Visual tokens per image of the tiny default model."})


def data_root(args: CityNavDataArguments, output_dir: str) -> Path:
    """The data root to use: the given one, or a synthetic city made once (by the main process) under ``output_dir``."""
    if args.citynav_root is not None:
        root = Path(args.citynav_root)
        if not root.is_dir():
            raise FileNotFoundError(f"--citynav_root {root} is not a directory: expected a CityNav data root.")
        return root
    root = Path(output_dir) / "data" / "city"
    state = PartialState()
    with state.main_process_first():
        if state.is_main_process and not (root / "map_meta.json").exists():
            synthesize(root, seed=args.synth_seed, num_maps=args.synth_maps, episodes_per_map=args.synth_episodes,
                       size_m=args.synth_size_m)
    return root


def cached_dataset(args: CityNavDataArguments, root: Path, output_dir: str, split: str, task: str, limit: int | None = None):
    """Build a split's GRPO/SFT dataset once (main process), save it under ``output_dir/data``, load it everywhere."""
    scale = f"px{args.max_pixels}" + (f"-mpp{args.metres_per_pixel}" if args.metres_per_pixel else "")
    name = f"{task}_{split}_{scale}" + (f"_n{limit}" if limit else "")
    path = Path(output_dir) / "data" / name
    state = PartialState()
    with state.main_process_first():
        if state.is_main_process and not (path / "dataset_info.json").exists():
            build_dataset(CityNav(root), split, task=task, metres_per_pixel=args.metres_per_pixel,
                          max_pixels=args.max_pixels, limit=limit).save_to_disk(str(path))
    return load_from_disk(str(path))


def load_vision_model(model_args, tiny_max_image_tokens: int = 64):
    """``(model, processor, is_tiny)``: the model of ``model_args``, or the offline tiny Qwen2.5-VL when none is given."""
    from transformers import AutoModelForImageTextToText, AutoProcessor

    if model_args.model_name_or_path is None:
        from trl_curriculum.offline import tiny_vl

        from .prompt import tokenizer_corpus

        model, processor, _ = tiny_vl(tokenizer_corpus(), max_image_tokens=tiny_max_image_tokens)
        return model, processor, True
    kwargs = {"revision": model_args.model_revision}
    if model_args.attn_implementation is not None:
        kwargs["attn_implementation"] = model_args.attn_implementation
    if model_args.dtype not in (None, "auto"):
        kwargs["dtype"] = model_args.dtype
    processor = AutoProcessor.from_pretrained(model_args.model_name_or_path, **kwargs)
    model = AutoModelForImageTextToText.from_pretrained(model_args.model_name_or_path, **kwargs)
    return model, processor, False


def training_inputs(script_args: CityNavTrainingArguments, model_args, output_dir: str, task: str):
    """``(data root, training dataset, model, processor, is_tiny)`` for a ``task`` ("grpo" or "sft") recipe."""
    root = data_root(script_args, output_dir)
    dataset = cached_dataset(script_args, root, output_dir, script_args.train_split, task, script_args.train_limit)
    model, processor, tiny = load_vision_model(model_args, script_args.tiny_max_image_tokens)
    if tiny:
        print(PIPELINE_ONLY_NOTE)
    return root, dataset, model, processor, tiny


def evaluate_splits(model, processor, root: Path, splits, out_dir, *, limit=None, queries=2, max_actions=75,
                    max_new_tokens=512, batch_size=8, max_pixels=1024 * 1024, metres_per_pixel=None,
                    overwrite=False):
    """Closed-loop evaluation of a model on each split (skipping splits the data root does not have)."""
    from .evaluate import HFPolicy, evaluate

    data = CityNav(root)
    policy = HFPolicy(model.eval(), processor, max_new_tokens=max_new_tokens, batch_size=batch_size)
    evaluations = []
    for split in splits:
        if not data.episode_path(split).is_file():
            print(f"No {split} episodes under {root}: skipped.")
            continue
        evaluations.append(evaluate(data, split, policy, queries=queries, actions_per_query=max_actions, limit=limit,
                                    batch_size=batch_size, max_pixels=max_pixels, metres_per_pixel=metres_per_pixel,
                                    out_dir=out_dir, overwrite=overwrite))
    return evaluations
