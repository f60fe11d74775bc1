"""Command-line conventions shared by ``trl-curriculum`` and ``citynav``: TRL's flag spelling, help on every
option, checked sizes, and errors that show the sub-command's own usage.

TRL's scripts take ``--snake_case`` flags (its dataclass fields); shells and older habits write
``--kebab-case``. ``CommandParser`` registers both spellings of every long option, so ``--difficulty_column``
and ``--difficulty-column`` are the same flag in every command of this project.
"""

from __future__ import annotations

import argparse


def spellings(flag: str) -> list[str]:
    """``--max_pixels`` -> ``["--max_pixels", "--max-pixels"]`` (snake first: TRL's spelling)."""
    body = flag[2:]
    return list(dict.fromkeys(["--" + body.replace("-", "_"), "--" + body.replace("_", "-")]))


class CommandParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose long options accept both spellings and must say what they are for."""

    def add_argument(self, *names, **kwargs):
        if not kwargs.get("help") and names and names[0] not in ("-h", "--help"):
            raise TypeError(f"Option {names[0]} of {self.prog!r} has no help text.")
        expanded = [spelling for name in names for spelling in (spellings(name) if name.startswith("--") else [name])]
        return super().add_argument(*dict.fromkeys(expanded), **kwargs)

    def parse_command(self, argv):
        """Parse ``argv``; an unknown option is reported with the usage of the sub-command it was given to."""
        args, extra = self.parse_known_args(argv)
        if extra:
            getattr(args, "command_parser", self).error(f"unrecognized arguments: {' '.join(extra)}")
        return args


def add_command(commands, name: str, run, **kwargs) -> CommandParser:
    """A sub-command that runs ``run(args)`` and reports its own usage on errors."""
    sub = commands.add_parser(name, **kwargs)
    sub.set_defaults(run=run, command_parser=sub)
    return sub


def _integer_at_least(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {value}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return _integer_at_least(text, 1)


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    return _integer_at_least(text, 0)


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def unit_float(text: str) -> float:
    """argparse type: a number in [0, 1] (NaN refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number in [0, 1], got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be a number in [0, 1], got {text}")
    return value


# What a script's user can fix from its message alone: shown as one line, not a traceback (OSError covers
# transformers' "not a local folder and not a valid model identifier").
REFUSALS = (ValueError, FileNotFoundError, FileExistsError, NotADirectoryError, ImportError, OSError)


def parse_config(parser, argv, **kwargs):
    """``TrlParser.parse_args_and_config`` with a bad ``--config`` named: YAML that does not parse, or a value
    of the wrong type for its field."""
    import yaml

    config = argv[argv.index("--config") + 1] if "--config" in argv[:-1] else "the --config file"
    try:
        return parser.parse_args_and_config(argv, **kwargs)
    except yaml.YAMLError as error:
        raise ValueError(f"{config} is not valid YAML: {error}") from None
    except TypeError as error:  # a YAML value of the wrong type reaching a dataclass field
        raise ValueError(f"{config}: {error}") from None


def run_command(call, prog: str) -> None:
    """Runs ``call()``, then ends a multi-process run's process group (``end_process_group``). What ``call``
    returns (a recipe's trainer, for tests that call the recipe's ``main`` themselves) is dropped first: a model it
    holds would keep the group alive. A refusal is printed as ``prog: message`` and exits with status 2, after
    the group is freed without waiting for the other ranks (which may not refuse, or not at the same point): a
    group left running into the interpreter's exit can abort it, and the refusal would read as a crash. If freeing
    it fails, that is said on a second line and the status is still 2."""
    import sys

    try:
        call()
    except REFUSALS as error:
        refusal = f"{prog}: {error}"
        _record_for_the_launcher(refusal)
    else:
        end_process_group()
        return
    # out of the except block: the refusal's traceback, and the trainer its frames hold, are no longer referenced
    print(refusal, file=sys.stderr)
    try:
        end_process_group(wait_for_peers=False)
    except Exception as error:  # the refusal stays the run's outcome: a group that would not end is a second line
        print(f"{prog}: the process group could not be ended after the refusal: {error!r}", file=sys.stderr)
    raise SystemExit(2)


def _record_for_the_launcher(refusal: str) -> None:
    """Writes ``refusal`` to the error file that torchrun (and ``accelerate launch``, which runs it) gives each rank,
    where there is one, in its documented form (a message and a timestamp): the launcher's failure summary then
    shows the refusal's line for this rank, not a bare exit status, and names this rank the first failure when its
    refusal came before the other ranks' failures (as when the others fail on the connection it closes)."""
    import json
    import os
    import time

    from .files import write_atomic

    path = os.environ.get("TORCHELASTIC_ERROR_FILE")
    if path:
        record = {"message": {"message": refusal, "extraInfo": {"timestamp": str(int(time.time()))}}}
        try:
            write_atomic(path, json.dumps(record))
        except OSError:  # the summary is a courtesy: the refusal's own line is printed whatever happens here
            pass


def run_script(main, parser, argv, prog: str) -> None:
    """A recipe's entry point: ``main(*parsed)`` through ``run_command``."""
    run_command(lambda: main(*parse_config(parser, argv)), prog)


def end_process_group(wait_for_peers: bool = True) -> None:
    """Ends the default process group once every rank has reached this point (without ``wait_for_peers``: at
    once, as a rank that refused to go on does), and frees it.

    Call it once nothing references the trainer any more. A DDP-wrapped model holds the group, and a group still
    held when it is destroyed (by ``destroy_process_group`` or ``Trainer.end``) keeps its gloo threads (the run
    loops and the TCP loop) running until it is freed, at the latest in the interpreter's teardown, where the order
    in which things are freed is not fixed. That is the likely cause of a rare abort of finished two-process CPU
    runs ("terminate called without an active exception", exit -6): seen about once in tens in the test suite,
    never on demand; the threads' survival is what was measured. The garbage collection frees a trainer left in
    reference cycles, and with it the group, whose threads are then joined here; the barrier keeps a rank from
    tearing its connections down while a peer is still in its last collective."""
    import gc

    import torch.distributed as dist

    gc.collect()  # also frees a group that Trainer.end destroyed while the trainer still held it
    if dist.is_available() and dist.is_initialized():
        if wait_for_peers:
            dist.barrier()
        dist.destroy_process_group()
