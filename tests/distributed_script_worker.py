"""One rank of a script's 2-process run (argv: out dir, then a recipe's path or ``-m`` and a module, then the
script's own arguments). The script's own ``end_process_group`` call is where this rank's record is written
(``end_rank``): a script that never ends its group writes none, and one whose trainer still holds the group
leaves gloo's threads running, which the launch reports."""

import os
import runpy
import sys
from pathlib import Path

from two_processes import end_rank

import trl_curriculum.cli_args as cli_args

out, target, *rest = sys.argv[1:]
cli_args.end_process_group = lambda wait_for_peers=True: end_rank(
    Path(out), int(os.environ["RANK"]), {"ended_by": target, "waited_for_peers": wait_for_peers}, wait_for_peers
)
if target == "-m":
    module, *arguments = rest
    sys.argv = [module, *arguments]
    runpy.run_module(module, run_name="__main__", alter_sys=True)
else:
    sys.path.insert(0, str(Path(target).parent))
    sys.argv = [target, *rest]
    runpy.run_path(target, run_name="__main__")
