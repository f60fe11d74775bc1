"""Writing the project's files so that a kill at any moment cannot tear them.

- ``write_atomic``: a whole file written beside its destination, flushed to disk, then renamed over it (a
  reader sees the old file or the new one, never half of one);
- ``append_line``: one record appended to a log and flushed to disk; a kill mid-append leaves at most a torn
  last line, which ``cut_torn_tail`` removes before the next append, so no record is glued to a fragment;
- ``locked``: an exclusive lock on a file that processes sharing a job hold while they touch what it guards; the
  kernel releases it when its holder exits or is killed, so no lock outlives a dead process.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path


def _sync_folder(folder: Path) -> None:
    try:
        descriptor = os.open(folder, os.O_RDONLY)
    except OSError:  # a platform or file system without directory handles
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)


def replace_atomically(path, write: Callable[[Path], object]) -> Path:
    """Make ``path`` whole or not at all: ``write(partial)`` writes a temporary file beside it, which is fsynced
    and renamed over ``path``; a failure (or a kill) leaves ``path`` as it was and the temporary file removed."""
    path = Path(path)
    partial = path.with_name(f".{path.name}.partial-{os.getpid()}")
    try:
        write(partial)
        descriptor = os.open(partial, os.O_RDONLY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)
        os.replace(partial, path)
    finally:
        if partial.exists():
            partial.unlink()
    _sync_folder(path.parent)
    return path


def write_atomic(path, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` as a whole (``replace_atomically``)."""
    payload = data.encode("utf-8") if isinstance(data, str) else data
    return replace_atomically(path, lambda partial: partial.write_bytes(payload))


def cut_torn_tail(path) -> int:
    """Truncate ``path`` after its last newline (a record a kill tore mid-write); returns the bytes removed."""
    path = Path(path)
    if not path.exists():
        return 0
    data = path.read_bytes()
    torn = len(data) - (data.rfind(b"\n") + 1)
    if torn:
        with open(path, "r+b") as f:
            f.truncate(len(data) - torn)
            f.flush()
            os.fsync(f.fileno())
    return torn


def append_line(path, line: str) -> None:
    """Append one record (a line without newlines) to ``path`` and flush it to disk."""
    if "\n" in line:
        raise ValueError("A record appended as a line must not hold a newline.")
    with open(path, "a", encoding="utf-8") as f:
        f.write(line + "\n")
        f.flush()
        os.fsync(f.fileno())


@contextmanager
def locked(path, wait: bool = True) -> Iterator[bool]:
    """Hold an exclusive advisory lock (``flock``) on ``path``, created if missing, for the block. With ``wait``,
    block until it is free and yield True; without, yield False at once when another holder has it. Two opens of
    the file conflict even within one process; the lock goes with the process (exit, kill), never stale. POSIX
    only: elsewhere it raises, naming the platform."""
    try:
        import fcntl
    except ImportError:
        raise OSError(f"Locking a file shared by processes needs POSIX flock, which {os.name!r} lacks.") from None
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
            held = True
        except BlockingIOError:
            held = False
        yield held  # outside the except: an error in the block is not chained to the busy lock
    finally:
        os.close(descriptor)
