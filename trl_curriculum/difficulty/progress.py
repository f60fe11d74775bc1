"""Resumable scoring: the rows a difficulty estimator has scored, kept in a JSONL file as they finish.

Shared by SA-DE (``scorer.py``) and pass-rate scoring (``pass_rate.py``): each finished batch is appended, one
``{"row", "difficulty", ...}`` object per line, so an interrupted run loses at most the batch it was in and a
rerun skips the rows already there. A torn last line (a crash mid-write) is ignored, not fatal.
"""

from __future__ import annotations

import json
from pathlib import Path

from tqdm.auto import tqdm


class ScoringProgress:
    """``done``: row -> difficulty, from ``out_dir/filename`` when ``out_dir`` is given (else in memory only)."""

    def __init__(self, out_dir, filename: str):
        self.done: dict[int, float] = {}
        self.path = None if out_dir is None else Path(out_dir) / filename
        if self.path is None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.exists():
            for line in self.path.read_text().splitlines():
                try:
                    entry = json.loads(line)
                except json.JSONDecodeError:
                    continue  # the torn end of an interrupted write: that row is scored again
                self.done[int(entry["row"])] = float(entry["difficulty"])

    def batches(self, dataset, batch_size: int, desc: str, show_progress: bool = True):
        """The rows not scored yet, ``batch_size`` at a time, as ``(row indices, dataset.select(rows))``, with a
        progress bar that starts at the rows already done and advances as each batch comes back."""
        todo = [i for i in range(len(dataset)) if i not in self.done]
        with tqdm(total=len(dataset), initial=len(self.done), desc=desc, unit="row", disable=not show_progress) as bar:
            for start in range(0, len(todo), batch_size):
                rows = todo[start : start + batch_size]
                yield rows, dataset.select(rows)
                bar.update(len(rows))

    def record(self, entries: list[dict]) -> None:
        """Keep a finished batch's ``{"row", "difficulty", ...}`` entries (and append them to the file)."""
        for entry in entries:
            self.done[int(entry["row"])] = float(entry["difficulty"])
        if self.path is not None:
            with open(self.path, "a", encoding="utf-8") as f:
                for entry in entries:
                    f.write(json.dumps(entry) + "\n")

    def values(self, num_rows: int) -> list[float]:
        return [self.done[i] for i in range(num_rows)]
