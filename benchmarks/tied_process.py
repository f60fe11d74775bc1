"""A child process that the kernel ends when the benchmark that started it dies.

A campaign killed while its ``trl-curriculum score`` subprocess builds a column would otherwise leave that scorer
running, writing into the folder that the next copy of the campaign scores again. On Linux the child asks for
``PR_SET_PDEATHSIG`` (SIGTERM when its parent dies) through a few lines of Python that then ``exec`` the command:
the request survives the exec. A ``preexec_fn`` would run Python between fork and exec, which CPython warns can
deadlock in a process with threads, as torch's. Elsewhere the command runs untied.
"""

from __future__ import annotations

import os
import subprocess
import sys

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>

# argv: the parent's pid, then the command. The parent may have died before the request was in place: then exit.
_TIE = (
    "import ctypes, os, signal, sys; "
    f"ctypes.CDLL(None, use_errno=True).prctl({PR_SET_PDEATHSIG}, signal.SIGTERM); "
    "os.getppid() == int(sys.argv[1]) or sys.exit(1); "
    "os.execvp(sys.argv[2], sys.argv[2:])"
)


def run_tied(command: list[str], **options) -> None:
    """``subprocess.run(command, check=True, **options)``, the child ended by the kernel when this process dies
    (Linux; elsewhere untied)."""
    if sys.platform.startswith("linux"):
        command = [sys.executable, "-c", _TIE, str(os.getpid()), *command]
    subprocess.run(command, check=True, **options)
