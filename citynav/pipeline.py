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

from .build import build_dataset, check_view_altitude
from .data import CityNav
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
        prompt (`str`): The prompt's wording: ``appendix`` (the paper's, default) or ``released`` (the released
            training data's); see ``citynav.prompt``.
    """

    citynav_root: str | None = field(
        default=None, metadata={"help": "CityNav data root; None: synthesise a mini-CityNav."}
    )
    synth_maps: int = field(default=2, metadata={"help": "Synthetic maps (the last one is 'unseen')."})
    synth_episodes: int = field(default=40, metadata={"help": "Synthetic episodes per map."})
    synth_size_m: float = field(default=100.0, metadata={"help": "Side of each synthetic map in metres."})
    synth_seed: int = field(default=0, metadata={"help": "Seed of the synthetic city."})
    max_pixels: int = field(default=1024 * 1024, metadata={"help": "Pixel budget of each map image."})
    metres_per_pixel: float | None = field(default=None, metadata={"help": "Render at least this coarse (m/px)."})
    prompt: str = field(
        default="appendix",
        metadata={
            "help": "Prompt wording: the paper's appendix, or the released training data's.",
            "choices": ["appendix", "released"],
        },
    )


@dataclass
class CityNavTrainingArguments(CityNavDataArguments):
    """What a CityNav training recipe trains on (plus ``CityNavDataArguments``).

    Args:
        train_split (`str`): Split to train on.
        train_limit (`int` or `None`): Only the first N episodes.
        lora_scope (`str` or `None`): Which layers LoRA trains (``LORA_SCOPES``); None: ``lora_target_modules``.
        tiny_max_image_tokens (`int`): Visual tokens per image of the embedded tiny model (no model given).
        view_altitude_m (`float` or `None`): Draw the start's view box in training images as seen from this height
            above the map's ground (the released training images: 50, NavGym's ``fix_altitude``); `None`: the
            recorded start altitude. Evaluation flies at its protocol's altitude.
    """

    train_split: str = field(default="train_seen", metadata={"help": "Split to train on."})
    lora_scope: str | None = field(
        default=None,
        metadata={
            "help": "With --use_peft: 'attention' (the LM's q/k/v/o), 'language_model_linear' (every LM linear "
            "layer, MLP included: FlightGPT's SFT) or 'all_linear_but_vision' (every linear layer outside the "
            "vision tower, lm_head included: the released GRPO trainer's); None: --lora_target_modules as given.",
            "choices": [None, "attention", "language_model_linear", "all_linear_but_vision"],
        },
    )
    train_limit: int | None = field(default=None, metadata={"help": "Only the first N training episodes."})
    tiny_max_image_tokens: int = field(
        default=64, metadata={"help": "Visual tokens per image of the tiny default model."}
    )
    view_altitude_m: float | None = field(
        default=None,
        metadata={
            "help": "Draw the start's view box from this height above ground (the released images: 50); None: "
            "the recorded start altitude."
        },
    )

    def __post_init__(self):
        limit = self.train_limit
        if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int) or limit < 1):
            raise ValueError(f"train_limit must be an integer >= 1 (or None for every episode), got {limit!r}.")
        check_view_altitude(self.view_altitude_m)


def data_root(args: CityNavDataArguments, output_dir: str) -> Path:
    """The data root to use: the given one, or a synthetic city made once (by the main process) under
    ``output_dir``."""
    if args.citynav_root is not None:
        root = Path(args.citynav_root)
        if not root.is_dir():
            raise FileNotFoundError(f"--citynav_root {root} is not a directory: expected a CityNav data root.")
        return root
    root = Path(output_dir) / "data" / "city"
    state = PartialState()
    with state.main_process_first():
        if state.is_main_process and not (root / "map_meta.json").exists():
            synthesize(
                root,
                seed=args.synth_seed,
                num_maps=args.synth_maps,
                episodes_per_map=args.synth_episodes,
                size_m=args.synth_size_m,
            )
    return root


def cached_dataset(
    args: CityNavDataArguments, root: Path, output_dir: str, split: str, task: str, limit: int | None = None
):
    """Build a split's GRPO/SFT dataset once (main process), save it under ``output_dir/data``, load it everywhere."""
    scale = f"px{args.max_pixels}" + (f"-mpp{args.metres_per_pixel}" if args.metres_per_pixel else "")
    view_altitude = getattr(args, "view_altitude_m", None)  # training images only
    name = (
        f"{task}_{split}_{scale}"
        + (f"_n{limit}" if limit else "")
        + ("" if args.prompt == "appendix" else f"_{args.prompt}")
        + ("" if view_altitude is None else f"_view{view_altitude!r}m")
    )
    path = Path(output_dir) / "data" / name
    state = PartialState()
    with state.main_process_first():
        if state.is_main_process and not (path / "dataset_info.json").exists():
            build_dataset(
                CityNav(root),
                split,
                task=task,
                metres_per_pixel=args.metres_per_pixel,
                max_pixels=args.max_pixels,
                limit=limit,
                prompt=args.prompt,
                view_altitude_m=view_altitude,
            ).save_to_disk(str(path))
    return load_from_disk(str(path))


def cap_image_pixels(processor, max_pixels: int | None) -> None:
    """Let ``processor`` take images of up to ``max_pixels`` as they are (to the 28-px grid Qwen's patches need).

    ``max_pixels`` sets the size the map is rendered at; a Qwen processor has its own cap (12,845,056 px by
    default) and would shrink a larger map before the model sees it, while the prompt's and the rewards' pixel
    coordinates stay in the rendered frame. Loading it with the run's budget keeps the two frames one (the
    released README has users raise the processor's max_pixels for this reason). Its minimum is left as it is.
    """
    size = getattr(getattr(processor, "image_processor", None), "size", None)
    if max_pixels is None or size is None:
        return
    if hasattr(size, "longest_edge"):
        size.longest_edge = max(int(max_pixels), size.shortest_edge or 0)
    elif isinstance(size, dict) and "longest_edge" in size:
        size["longest_edge"] = max(int(max_pixels), size.get("shortest_edge") or 0)


def load_vision_model(model_args, tiny_max_image_tokens: int = 64, max_pixels: int | None = None):
    """``(model, processor, is_tiny)``: the model of ``model_args``, or the offline tiny Qwen2.5-VL when none is
    given; the processor takes images of up to ``max_pixels`` unresized (``cap_image_pixels``)."""
    model, processor, tiny = _load_vision_model(model_args, tiny_max_image_tokens)
    cap_image_pixels(processor, max_pixels)
    return model, processor, tiny


def _load_vision_model(model_args, tiny_max_image_tokens: int):
    from transformers import AutoModelForImageTextToText, AutoProcessor

    if model_args.model_name_or_path is None:
        from trl_curriculum.offline import tiny_vl

        from .prompt import tokenizer_corpus

        model, processor, _ = tiny_vl(tokenizer_corpus(), max_image_tokens=tiny_max_image_tokens)
        return model, processor, True
    import trl_curriculum.offline  # noqa: F401 - registers the offline tiny processor, for models built with it

    kwargs = {"revision": model_args.model_revision}
    if model_args.attn_implementation is not None:
        kwargs["attn_implementation"] = model_args.attn_implementation
    if model_args.dtype not in (None, "auto"):
        kwargs["dtype"] = model_args.dtype
    path = Path(model_args.model_name_or_path)
    if (path / "adapter_config.json").exists():  # an SFT LoRA adapter: merged into its base, as FlightGPT does
        import json

        from peft import PeftModel

        base = json.loads((path / "adapter_config.json").read_text())["base_model_name_or_path"]
        processor_source = path if (path / "preprocessor_config.json").exists() else base
        processor = AutoProcessor.from_pretrained(processor_source)
        model = PeftModel.from_pretrained(AutoModelForImageTextToText.from_pretrained(base, **kwargs), path)
        print(f"Loaded the LoRA adapter {path} onto its base {base} and merged it.")
        return merge_lora(model), processor, False
    processor = AutoProcessor.from_pretrained(model_args.model_name_or_path, **kwargs)
    model = AutoModelForImageTextToText.from_pretrained(model_args.model_name_or_path, **kwargs)
    return model, processor, False


def merge_lora(peft_model):
    """``peft_model.merge_and_unload()``, the merged model computing what the adapter did. A model whose lm_head
    shares its weight with the input embeddings (``tie_word_embeddings``: the tiny default, Qwen2.5-VL-3B) and
    carries a LoRA on lm_head (``all_linear_but_vision``) would otherwise have the lm_head update written into the
    shared matrix, changing the input embeddings too: lm_head gets its own copy first, and the config says the two
    are no longer tied, so the saved model loads as merged. PEFT leaves every base weight frozen; the merged model
    is made trainable as ``from_pretrained`` makes one, since GRPO fine-tunes it whole."""
    import torch

    base = peft_model.get_base_model()
    head, embeddings = base.get_output_embeddings(), base.get_input_embeddings()
    head_weight = getattr(getattr(head, "base_layer", None), "weight", None)  # a LoRA-wrapped lm_head's own layer
    if head_weight is not None and head_weight is embeddings.weight:
        head.base_layer.weight = torch.nn.Parameter(head_weight.detach().clone())
        for config in (base.config, base.config.get_text_config()):
            if hasattr(config, "tie_word_embeddings"):
                config.tie_word_embeddings = False
    return peft_model.merge_and_unload().requires_grad_(True)


def merge_saved_adapter(adapter_dir, model_args):
    """The LoRA adapter saved in ``adapter_dir`` merged into a fresh copy of its base (loaded on CPU, in the run's
    dtype): the merged model a sharded run (ZeRO-3, FSDP) cannot take from its live, partitioned weights."""
    import dataclasses

    model, _, _ = _load_vision_model(dataclasses.replace(model_args, model_name_or_path=str(adapter_dir)), 64)
    return model


LORA_SCOPES = {
    # the language model's attention projections (the vision tower's are named qkv / proj, so stay frozen)
    "attention": ["q_proj", "k_proj", "v_proj", "o_proj"],
    # every linear layer of the language model, MLP included (LLaMA-Factory's `lora_target: all`, FlightGPT's
    # SFT); a regex, since the vision tower's MLP shares the gate/up/down_proj names and stays frozen
    "language_model_linear": r".*language_model\..*\.(q_proj|k_proj|v_proj|o_proj|gate_proj|up_proj|down_proj)",
    # every linear layer outside the vision tower, lm_head included: the released GRPO trainer's
    # find_all_linear_names (every nn.Linear whose name does not contain "visual"; embeddings are not linear)
    "all_linear_but_vision": r"(?!.*visual).*(?:(?:q|k|v|o|gate|up|down)_proj|lm_head)",
}


def peft_config_for(model_args, lora_scope: str | None):
    """TRL's LoRA config from ``model_args``, its target modules set by ``lora_scope`` when one is given."""
    from trl import get_peft_config

    config = get_peft_config(model_args)
    if config is not None and lora_scope is not None:
        if lora_scope not in LORA_SCOPES:
            raise ValueError(f"Unknown lora_scope {lora_scope!r}; expected one of {sorted(LORA_SCOPES)}.")
        config.target_modules = LORA_SCOPES[lora_scope]
    return config


def warm_start_tiny(
    script_args: CityNavTrainingArguments,
    root: Path,
    output_dir: str,
    model,
    processor,
    *,
    steps: int,
    learning_rate: float,
    seed: int = 0,
):
    """``(model, processor)``: the tiny model after a short SFT on the synthetic city's SFT set, so the embedded
    default's GRPO starts from a policy that writes the answer format and its rewards differ within groups.

    Cached beside the tiny model, keyed by what decides the result (the tiny model, the city, the image budget,
    the SFT settings): later runs load it in a second. Main process first, like every shared file here.
    """
    import hashlib
    import json
    import shutil

    from transformers import AutoModelForImageTextToText, AutoProcessor
    from trl import SFTConfig, SFTTrainer

    from trl_curriculum.offline import TINY_VL_CACHE, save_folder

    settings = [model.name_or_path, args_key(script_args), steps, learning_rate, seed]
    key = hashlib.sha256(json.dumps(settings, default=str).encode()).hexdigest()[:16]
    path = Path(TINY_VL_CACHE) / f"tiny-qwen2.5-vl-sft-{key}"
    state = PartialState()
    with state.main_process_first():
        if state.is_main_process and not (path / "config.json").exists():
            dataset = cached_dataset(
                script_args, root, output_dir, script_args.train_split, "sft", script_args.train_limit
            )
            work = Path(output_dir) / "warm_start"
            config = SFTConfig(
                output_dir=str(work),
                max_steps=steps,
                learning_rate=learning_rate,
                seed=seed,
                per_device_train_batch_size=8,
                lr_scheduler_type="cosine",
                warmup_steps=0.05,
                logging_steps=max(steps // 5, 1),
                save_strategy="no",
                report_to="none",
                use_cpu=True,
                bf16=False,
                max_length=None,
                disable_tqdm=True,
            )
            trainer = SFTTrainer(model=model, args=config, train_dataset=dataset, processing_class=processor)
            print(
                f"Warm start: {steps} SFT steps of the tiny model on {len(dataset)} synthetic CityNav answers "
                f"(cached in {path} for later runs)"
            )
            trainer.train()
            losses = [h["loss"] for h in trainer.state.log_history if "loss" in h]
            print(f"Warm start: SFT loss {losses[0]:.3f} -> {losses[-1]:.3f}")
            shutil.rmtree(path, ignore_errors=True)  # a half-written folder of an older version
            save_folder(path, trainer.model, processor)
            shutil.rmtree(work, ignore_errors=True)
    return AutoModelForImageTextToText.from_pretrained(path), AutoProcessor.from_pretrained(path)


def args_key(args: CityNavDataArguments) -> dict:
    """The data settings that decide what a synthetic city and its images look like."""
    fields = (
        "citynav_root",
        "synth_maps",
        "synth_episodes",
        "synth_size_m",
        "synth_seed",
        "max_pixels",
        "metres_per_pixel",
        "train_split",
        "train_limit",
        "prompt",
    )
    return {name: getattr(args, name, None) for name in fields}


def training_inputs(script_args: CityNavTrainingArguments, model_args, output_dir: str, task: str):
    """``(data root, training dataset, model, processor, is_tiny)`` for a ``task`` (``citynav.build.TASKS``) recipe."""
    root = data_root(script_args, output_dir)
    dataset = cached_dataset(script_args, root, output_dir, script_args.train_split, task, script_args.train_limit)
    model, processor, tiny = load_vision_model(model_args, script_args.tiny_max_image_tokens, script_args.max_pixels)
    return root, dataset, model, processor, tiny


# -- the settings a run was trained with, for its evaluation ------------------------------------------------------
RUN_SETTINGS_FILE = "citynav_run.json"
# What an evaluation of a trained model must share with its training: the map's resolution and the wording.
EVALUATION_SETTINGS = {"max_pixels": 1024 * 1024, "metres_per_pixel": None, "prompt": "appendix"}


def save_run_settings(args: CityNavDataArguments, output_dir, **extra) -> Path:
    """Write ``<output_dir>/citynav_run.json`` (main process): the data settings a trained model's evaluation
    must reuse, and ``extra`` (the recipe's protocol, reward)."""
    import json

    path = Path(output_dir) / RUN_SETTINGS_FILE
    if PartialState().is_main_process:
        path.parent.mkdir(parents=True, exist_ok=True)
        settings = {name: getattr(args, name) for name in EVALUATION_SETTINGS}
        path.write_text(json.dumps({**settings, **extra}, indent=2))
    return path


def run_settings(model_path) -> tuple[dict, Path] | tuple[None, None]:
    """``(settings, file)`` a recipe saved beside the model (in its folder, or the run's folder above a
    ``checkpoint-N``), or ``(None, None)`` for a model no recipe trained (a hub id, a base model)."""
    import json

    if model_path is None:
        return None, None
    for folder in (Path(model_path), Path(model_path).parent):
        path = folder / RUN_SETTINGS_FILE
        if path.is_file():
            try:
                return json.loads(path.read_text()), path
            except json.JSONDecodeError as error:
                raise ValueError(f"{path} cannot be read ({error}); fix or delete it, or pass the settings.") from None
    return None, None


def evaluation_settings(given: dict, model_path) -> tuple[dict, str]:
    """The resolution and wording to evaluate ``model_path`` with: each of ``EVALUATION_SETTINGS`` as given, else
    as the model was trained (``run_settings``), else the default; and a line saying where they came from."""
    saved, path = run_settings(model_path)
    values, sources = {}, []
    for name, default in EVALUATION_SETTINGS.items():
        if given.get(name) is not None:
            values[name], source = given[name], "given"
        elif saved is not None and name in saved:
            values[name], source = saved[name], f"as trained ({path})"
        else:
            values[name], source = default, "default"
        sources.append(f"{name}={values[name]} ({source})")
    return values, ", ".join(sources)


def evaluate_baselines(root: Path, names, splits, out_dir, **settings):
    """The baselines' closed loop on the same splits and episodes as the model's, each in ``out_dir/<name>``;
    ``settings`` as for ``evaluate_splits``."""
    from .evaluate import BASELINES

    return [
        e for name in names for e in evaluate_splits(BASELINES[name](), root, splits, Path(out_dir) / name, **settings)
    ]


def evaluate_splits(
    policy,
    root: Path,
    splits,
    out_dir,
    *,
    limit=None,
    queries=2,
    max_actions=75,
    batch_size=8,
    max_pixels=1024 * 1024,
    metres_per_pixel=None,
    overwrite=False,
    protocol="strict",
    prompt="appendix",
    resume=False,
):
    """Closed-loop evaluation of a policy (a model's ``HFPolicy``, or a baseline) on each split, skipping splits
    the data root does not have; ``resume`` continues each split's interrupted evaluation of the same job."""
    from .evaluate import evaluate

    data = CityNav(root)
    evaluations = []
    for split in splits:
        if not data.episode_path(split).is_file():
            print(f"No {split} episodes under {root}: skipped.")
            continue
        evaluations.append(
            evaluate(
                data,
                split,
                policy,
                queries=queries,
                actions_per_query=max_actions,
                limit=limit,
                batch_size=batch_size,
                max_pixels=max_pixels,
                metres_per_pixel=metres_per_pixel,
                out_dir=out_dir,
                overwrite=overwrite,
                resume=resume,
                protocol=protocol,
                prompt=prompt,
            )
        )
    return evaluations


def reward_probe(
    model,
    processor,
    dataset,
    reward_funcs,
    reward_weights,
    *,
    rows: int,
    samples: int,
    max_new_tokens: int,
    temperature: float,
    seed: int = 0,
) -> dict[str, float]:
    """Mean total reward (and each component) of ``samples`` sampled completions on the first ``rows`` rows:
    the same prompts before and after training, so a curriculum that moves to harder prompts cannot hide or fake
    learning the way the training reward of the prompts it draws can."""
    import torch

    from .evaluate import HFPolicy

    probe = dataset.select(range(min(rows, len(dataset))))
    policy = HFPolicy(model, processor, max_new_tokens=max_new_tokens, batch_size=8)
    torch.manual_seed(seed)
    was_training = model.training
    model.eval()
    try:
        completions = policy.complete(
            probe["prompt"], probe["image"], samples=samples, do_sample=True, temperature=temperature
        )
    finally:
        model.train(was_training)
    columns = {name: [value for value in probe[name] for _ in range(samples)] for name in probe.column_names}
    out, per_completion = {}, [0.0] * len(completions)
    for func, weight in zip(reward_funcs, reward_weights):
        values = [0.0 if v is None else float(v) for v in func(completions, **columns)]
        out[func.__name__] = sum(values) / max(len(values), 1)
        per_completion = [t + weight * v for t, v in zip(per_completion, values)]
    out["reward"] = sum(per_completion) / max(len(per_completion), 1)
    # each prompt's mean total reward: stages compare prompt by prompt (paired), with a standard error
    out["per_prompt"] = [
        sum(per_completion[i : i + samples]) / samples for i in range(0, len(per_completion), samples)
    ]
    return out
