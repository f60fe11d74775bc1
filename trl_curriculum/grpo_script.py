"""``trl-curriculum grpo``: TRL's ``trl grpo`` script with the curriculum flags, on any dataset.

It takes TRL's own arguments (``GRPOScriptArguments``, ``ModelConfig``, ``DatasetMixtureConfig``, ``--config``
YAML) with ``CurriculumGRPOConfig`` in place of ``GRPOConfig``, so a TRL CLI user gains SA-GCS with one flag::

    trl-curriculum grpo --model_name_or_path Qwen/Qwen2.5-0.5B-Instruct --dataset_name my/data \
        --reward_funcs accuracy_reward --curriculum gaussian --difficulty_column difficulty

Rewards: every name TRL's own ``trl grpo`` accepts (``trl_reward_registry``) or dotted import paths;
``--reward_model_name_or_path`` adds a reward model. ``--dataset_name`` may also be a local ``save_to_disk``
directory or a .json/.jsonl/.csv/.parquet file.
"""

from __future__ import annotations

import ast
import contextlib
import importlib
import logging
import os
import re
import sys
from pathlib import Path

from .cli_args import parse_config


def trl_reward_registry() -> dict:
    """The reward functions ``trl grpo`` accepts by name, built as TRL builds them.

    TRL assembles its registry inside ``trl.scripts.grpo.main``, where nothing can import it; the names and the
    factory arguments it uses are stated in its ``GRPOScriptArguments.reward_funcs`` help, which is read here,
    so a TRL release that adds a reward adds it here too (``get_soft_overlong_punishment`` is built with the
    values that help states: ``max_completion_len=1280``, ``soft_punish_cache=256``).
    """
    import dataclasses

    from trl import rewards
    from trl.scripts.grpo import GRPOScriptArguments

    help_text = next(f for f in dataclasses.fields(GRPOScriptArguments) if f.name == "reward_funcs").metadata["help"]
    registry = {}
    for match in re.finditer(r"`(\w+)`(?: \(used values are ((?:`\w+=[^`]+`(?:, )?)+)\))?", help_text):
        name, used = match.group(1), match.group(2)
        function = getattr(rewards, name, None)
        if not callable(function):
            continue
        if used:
            kwargs = {k: ast.literal_eval(v) for k, v in re.findall(r"`(\w+)=([^`]+)`", used)}
            function = function(**kwargs)
        registry[name] = function
    return registry


def reward_function(name: str):
    """A reward ``trl grpo`` accepts by name (``trl_reward_registry``), or any ``module.function`` import path."""
    named = trl_reward_registry()
    if name in named:
        return named[name]
    module, _, attribute = name.rpartition(".")
    if not module:
        raise ValueError(
            f"Unknown reward function {name!r}: use one of {sorted(named)} or an import path 'pkg.module.func'."
        )
    sys.path.insert(0, os.getcwd())
    try:
        return getattr(importlib.import_module(module), attribute)
    except (ImportError, AttributeError) as error:
        raise ValueError(f"Cannot import reward function {name!r}: {error}") from None


def _saved_without_rows(folder: Path) -> bool:
    """Whether ``folder`` is a ``save_to_disk`` dataset of no rows: its ``state.json`` lists no data files (an
    unreadable one is left to ``load_from_disk`` to name)."""
    import json

    try:
        state = json.loads((folder / "state.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(state, dict) and state.get("_data_files") == []


def _where_json_breaks(path: Path) -> str | None:
    """Where a .json/.jsonl file stops being JSON, as ``line L, column C (row R): why``, found in one linear pass
    with Python's own parser; ``None`` if it parses (the fault is then one that only pyarrow names).

    pyarrow's errors may name no row ("JSON document was truncated"), so the row is found here. A file that is
    one JSON document (an array, or an object spread over lines) is parsed whole; JSON Lines line by line, with
    R the row's index in the dataset (from 0; blank lines hold no row).
    """
    import json

    def whole_document() -> str | None:
        try:
            json.loads(path.read_bytes().decode("utf-8"))
        except UnicodeDecodeError as error:
            return f"byte {error.start} is not UTF-8"
        except json.JSONDecodeError as error:
            return f"line {error.lineno}, column {error.colno}: {error.msg}"
        except RecursionError:  # a hostile nesting depth: named, never a traceback
            return "its arrays or objects nest too deeply to parse"
        return None

    row = 0
    with path.open("rb") as lines:
        for line_number, raw in enumerate(lines, start=1):
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError as error:
                return f"line {line_number}, column {error.start + 1} (row {row}): not UTF-8"
            if not text.strip():
                continue
            try:
                record = json.loads(text)
            except json.JSONDecodeError as error:
                if row == 0:  # not JSON Lines from its first record: perhaps one document over several lines
                    return whole_document()
                return f"line {line_number}, column {error.colno} (row {row}): {error.msg}"
            except RecursionError:
                return f"line {line_number} (row {row}): arrays or objects nested too deeply to parse"
            if not isinstance(record, dict):
                if row == 0:  # perhaps one document: an array of the rows
                    return whole_document()
                return f"line {line_number} (row {row}): a JSON {type(record).__name__}, where a row is an object"
            row += 1
    return None


@contextlib.contextmanager
def _builder_errors_unlogged(kind: str):
    """Hold back the ERROR line datasets' ``kind`` builder logs as it fails: the error raised instead says more."""
    builder_log = logging.getLogger(f"datasets.packaged_modules.{kind}.{kind}")

    def drop_errors(record: logging.LogRecord) -> bool:
        return record.levelno < logging.ERROR

    builder_log.addFilter(drop_errors)
    try:
        yield
    finally:
        builder_log.removeFilter(drop_errors)


def load_named_dataset(name: str, config: str | None = None, streaming: bool = False):
    """A ``save_to_disk`` directory, a .json/.jsonl/.csv/.parquet file, or a hub dataset, by name."""
    from datasets import load_dataset, load_from_disk

    path = Path(name)
    formats = {".jsonl": "json", ".json": "json", ".csv": "csv", ".parquet": "parquet"}
    if path.is_dir() and (path / "dataset_info.json").exists():
        if _saved_without_rows(path):  # datasets' own loader fails on it with an IndexError
            raise ValueError(f"{name} is empty: there are no rows to load.")
        return load_from_disk(name)
    if path.is_file():
        kind = formats.get(path.suffix)
        if kind is None:
            raise ValueError(f"Cannot tell the format of {name}: use .jsonl, .json, .csv or .parquet.")
        if path.stat().st_size == 0:
            raise ValueError(f"{name} is empty: there are no rows to load.")
        try:
            with _builder_errors_unlogged(kind):
                return load_dataset(kind, data_files=name)
        except Exception as error:  # datasets' own errors name neither the file nor the line clearly
            cause = error.__cause__ or error.__context__ or error  # the parser's own error
            breaks_at = _where_json_breaks(path) if kind == "json" else None
            located = f"{breaks_at} " if breaks_at else ""
            parser_says = f"({type(cause).__name__}: {str(cause).strip()})"
            raise ValueError(f"{name} cannot be read as {kind}: {located}{parser_says}.") from None
    # a data file's suffix, an explicit path or a deeper path than a hub id's "owner/name": meant as local
    if not path.exists() and (path.suffix in formats or name.startswith((".", "/", "~")) or name.count("/") > 1):
        raise FileNotFoundError(f"{name} does not exist (no such local file or folder).")
    try:
        return load_dataset(name, name=config, streaming=streaming)
    except FileNotFoundError:
        raise
    except Exception as error:
        where = "a local folder of data files" if path.is_dir() else "a hub dataset (the hub may be offline)"
        raise ValueError(f"{name} could not be loaded as {where}: {type(error).__name__}: {error}") from None


def load_train_dataset(script_args, dataset_args=None):
    """``(train, eval or None)`` from a dataset mixture or ``--dataset_name`` (see ``load_named_dataset``)."""
    from trl import get_dataset

    if dataset_args is not None and dataset_args.datasets:
        loaded = get_dataset(dataset_args)
    elif script_args.dataset_name is None:
        raise ValueError("Give --dataset_name (or a --datasets mixture) to train on.")
    else:
        loaded = load_named_dataset(
            script_args.dataset_name, script_args.dataset_config, script_args.dataset_streaming
        )
    if not hasattr(loaded, "keys"):
        return loaded, None
    if script_args.dataset_train_split not in loaded:
        raise ValueError(f"The dataset has no {script_args.dataset_train_split!r} split; it has {list(loaded)}.")
    return loaded[script_args.dataset_train_split], loaded.get(script_args.dataset_test_split)


def main(script_args, training_args, model_args, dataset_args):
    from trl import get_peft_config, get_quantization_config

    from .trainer import CurriculumGRPOTrainer

    funcs = [script_args.reward_model_name_or_path] if script_args.reward_model_name_or_path else []
    funcs += [reward_function(name) for name in script_args.reward_funcs or []]
    if not funcs:
        raise ValueError("Give at least one --reward_funcs (or --reward_model_name_or_path).")
    init = {
        "revision": model_args.model_revision,
        "trust_remote_code": training_args.trust_remote_code,
        "attn_implementation": model_args.attn_implementation,
        "dtype": model_args.dtype,
    }
    training_args.model_init_kwargs = {**init, **(training_args.model_init_kwargs or {})}
    train, evaluation = load_train_dataset(script_args, dataset_args)
    trainer = CurriculumGRPOTrainer(
        model=model_args.model_name_or_path,
        reward_funcs=funcs,
        args=training_args,
        train_dataset=train,
        eval_dataset=evaluation if training_args.eval_strategy != "no" else None,
        quantization_config=get_quantization_config(model_args),
        peft_config=get_peft_config(model_args),
    )
    trainer.train(resume_from_checkpoint=training_args.resume_from_checkpoint)
    trainer.save_model(training_args.output_dir)
    trainer.accelerator.print(
        f"Trained {trainer.state.global_step} steps with curriculum={training_args.curriculum!r}; "
        f"saved to {training_args.output_dir}"
    )
    if training_args.push_to_hub:
        trainer.push_to_hub(dataset_name=script_args.dataset_name)
    # The trackers and the process group end, as in `trl grpo`; the group, still held by the trainer's model, is
    # freed (and gloo's threads joined) once the trainer is gone: cli.main's end_process_group.
    trainer.end()
    return trainer


def run(argv: list[str]):
    from trl import DatasetMixtureConfig, ModelConfig, TrlParser
    from trl.scripts.grpo import GRPOScriptArguments

    from .config import CurriculumGRPOConfig

    # What to train and on what is checked first, from the flags and any --config YAML, before the training
    # config is built (whose own checks, e.g. bf16 without a GPU, would otherwise speak first).
    if "-h" not in argv and "--help" not in argv:
        first = TrlParser((GRPOScriptArguments, ModelConfig, DatasetMixtureConfig), prog="trl-curriculum grpo")
        script_args, model_args, dataset_args, *_ = parse_config(
            first, argv, return_remaining_strings=True, fail_with_unknown_args=False
        )
        if model_args.model_name_or_path is None:
            raise ValueError("Give --model_name_or_path: the model to train (a path or a hub id).")
        model = model_args.model_name_or_path
        if model.startswith((".", "/", "~")) and not Path(model).expanduser().exists():
            raise FileNotFoundError(f"--model_name_or_path {model} does not exist (no such local folder).")
        if script_args.dataset_name is None and not dataset_args.datasets:
            raise ValueError("Give --dataset_name (or a --datasets mixture): the data to train on.")
    parser = TrlParser(
        (GRPOScriptArguments, CurriculumGRPOConfig, ModelConfig, DatasetMixtureConfig), prog="trl-curriculum grpo"
    )
    # An unknown --config key is an error, like an unknown flag (a typo such as `curriculm: gaussian` would
    # otherwise train with curriculum='none' without a word).
    return main(*parse_config(parser, argv, fail_with_unknown_args=True))
