"""The suite's two-rank runs: launching a worker under ``torch.distributed.run`` (gloo on CPU) and its records.

A worker builds its trainer inside a function, so that nothing holds the trainer once the function returns, and
hands what it measured to ``end_rank``. That ends the process group (``end_process_group``), lists the gloo
threads still running, and writes ``rank<r>.json``. ``launch`` runs the worker, says which ranks wrote their
record when the run fails (an abort after the work, or during it), and checks that every rank's gloo threads
were gone before the interpreter's exit: left running into it, they are the likely cause of a rare abort of
finished runs (``end_process_group``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from trl_curriculum.cli_args import end_process_group  # bound here: a script worker replaces the module's own

HERE = Path(__file__).parent


def gloo_threads() -> list[str] | None:
    """The names of this process's native threads that belong to gloo (None where /proc is not there)."""
    tasks = Path("/proc/self/task")
    if not tasks.is_dir():
        return None
    names = []
    for task in tasks.iterdir():
        try:
            names.append((task / "comm").read_text().strip())
        except OSError:  # the thread ended while being listed
            continue
    return sorted(name for name in names if "gloo" in name)


def end_rank(out: Path, rank: int, record: dict, wait_for_peers: bool = True) -> None:
    """A worker's last step: ends the process group and writes ``record`` with the gloo threads before and after."""
    record = {**record, "gloo_threads_before_end": gloo_threads()}
    end_process_group(wait_for_peers)
    record["gloo_threads_after_end"] = gloo_threads()
    (out / f"rank{rank}.json").write_text(json.dumps(record))


def launch(
    worker: str, out: Path, *args, port: int, timeout_s: int = 600, refusal: tuple[str, str] | None = None
) -> list[dict]:
    """Runs ``tests/<worker> out *args`` on two ranks and returns the records they wrote in ``out``, rank 0 first.

    With ``refusal`` = ``(prog, message)``, a run expected to be refused: ``prog: message`` printed, a rank that
    exited with status 2 and none that aborted, the message in the launcher's summary of its first failure, and
    the records of the ranks that wrote one (the launcher stops the other ranks once one has exited, so a rank may
    be stopped before its record, or in its exit)."""
    env = {
        **os.environ,
        "PYTHONPATH": str(HERE) + os.pathsep + os.environ.get("PYTHONPATH", ""),
        "PYTHONFAULTHANDLER": "1",  # an abort prints every thread's Python stack
    }
    command = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port", str(port)]
    result = subprocess.run(
        command + [str(HERE / worker), str(out), *map(str, args)],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )
    written = [r for r in (0, 1) if (out / f"rank{r}.json").exists()]
    if refusal is None:
        assert result.returncode == 0, f"ranks that wrote their record: {written}\n{result.stderr[-3000:]}"
        assert written == [0, 1], f"ranks that wrote their record: {written} (did each end its group?)"
    else:
        prog, message = refusal
        # in the text, not as a line of its own: the two ranks' writes and progress bars interleave in one stream
        assert result.returncode != 0 and f"{prog}: {message}" in result.stderr, result.stderr[-3000:]
        # a rank may be stopped (SIGTERM) in its exit once the other has exited; none aborts (SIGABRT)
        assert "exitcode  : 2 " in result.stderr and "exitcode  : -6" not in result.stderr, result.stderr[-3000:]
        first_failure = result.stderr.split("Root Cause (first observed failure):")[-1]
        assert message in first_failure, result.stderr[-3000:]  # from the rank's error file
        assert written, f"no rank wrote its record (did the refusing rank end its group?)\n{result.stderr[-3000:]}"
    records = [json.loads((out / f"rank{r}.json").read_text()) for r in written]
    for rank, record in zip(written, records):
        if record["gloo_threads_before_end"] is not None:
            assert record["gloo_threads_before_end"], f"rank {rank} saw no gloo thread: is this a gloo run?"
            assert record["gloo_threads_after_end"] == [], (
                f"rank {rank}: gloo threads outlived end_process_group: something (a trainer, a DDP model) still held"
                " the process group, so they would run into the interpreter's exit"
            )
    return records
