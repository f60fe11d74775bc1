"""Observations kept by the optimizer step they were made at: what makes delayed curriculum updates exact.

Both online signals (the reward EMA of ``online.py`` and the pass-rate belief of ``belief.py``) are fed whole
chunks of observations by the trainer, and a draw at step t must see exactly the observations made at steps
<= t - update_delay_steps, on every rank and after a resume. ``StepKeyedLog`` keeps recent observations apart
(``pending``) until no draw can need them apart, then folds them into a base state.
"""

from __future__ import annotations

import numpy as np

from . import checkpoint_fields as fields


class StepKeyedLog:
    """Whole chunks' observations, kept by the step they were made at until no draw can need them apart.

    A draw at step t sees the state after every observation made at steps <= t - update_delay_steps
    (``state_through``), so observations stay in ``pending`` until the run has passed them by the delay, then are
    folded into the base state. A chunk observed twice (a resumed run regenerating the chunk it stopped in) is
    ignored the second time. Subclasses say what the state is (``_base`` / ``_set_base``), how one observation
    at a step changes it (``_apply``, which may change the state it is given and returns the new one), what a
    valid observation holds (``_check_observation``) and name an observation's arrays (``ARRAYS``) and the
    checkpoint's keys (``PREFIX``).
    """

    ARRAYS: tuple[tuple[str, type], ...] = ()
    PREFIX = ""
    NAN_OK = False  # may an observation's values be NaN (a group every reward function returned None for)?

    def __init__(self):
        self.folded = 0
        self.pending: list[tuple] = []  # (step, *arrays)
        self.last_chunk = -1
        self.last_step = -1  # observations arrive in step order: the state "through step s" is a prefix of them
        self.restores = 0  # checkpoints loaded into this log: a state derived before one is not continued

    def _base(self, copy: bool):
        raise NotImplementedError

    def _set_base(self, state) -> None:
        raise NotImplementedError

    def _apply(self, state, step: int, *arrays):
        raise NotImplementedError

    def _check_observation(self, values: tuple[np.ndarray, ...]) -> str | None:
        """What is wrong with one observation's arrays (a sentence), or None. Rows are checked by the log."""
        return None

    def _record(self, step: int, chunk_key: int, *arrays) -> bool:
        if chunk_key <= self.last_chunk:
            return False
        if step < self.last_step:
            raise ValueError(
                f"An observation at step {step} came after one at step {self.last_step}: observations must "
                "arrive in step order (chunks are generated in stream order)."
            )
        values = tuple(np.asarray(a, dtype=kind) for a, (_, kind) in zip(arrays, self.ARRAYS))
        if len(set(values[0].ravel().tolist())) != values[0].size:  # a chunk's few rows: cheaper than np.unique
            raise ValueError(
                f"An observation's rows must be distinct (a chunk draws without replacement), got {values[0]}."
            )
        problem = self._check_observation(values)
        if problem is not None:
            raise ValueError(f"An observation at step {step}: {problem}.")
        self.last_chunk, self.last_step = int(chunk_key), int(step)
        self.pending.append((int(step), *values))
        return True

    def state_through(self, step: int):
        """The state after every observation made at steps <= ``step``."""
        state = self._base(copy=True)
        for observed, *arrays in self.pending:
            if observed <= step:
                state = self._apply(state, observed, *arrays)
        return state

    def through_key(self, step: int) -> int:
        """An id of ``state_through(step)``: how many observations it includes (observations arrive in step
        order, so they are the first ones made)."""
        return self.folded + sum(1 for entry in self.pending if entry[0] <= step)

    def fold(self, through_step: int) -> None:
        """Merge observations at steps <= ``through_step`` into the base (no future draw needs them apart)."""
        keep = []
        for observed, *arrays in self.pending:
            if observed <= through_step:
                self._set_base(self._apply(self._base(copy=False), observed, *arrays))
                self.folded += 1
            else:
                keep.append((observed, *arrays))
        self.pending = keep

    def _log_state(self) -> tuple[dict, dict[str, np.ndarray]]:
        meta = {
            "last_chunk": self.last_chunk,
            "last_step": self.last_step,
            "folded": self.folded,
            "pending_steps": [e[0] for e in self.pending],
        }
        arrays = {}
        for i, (_, *values) in enumerate(self.pending):
            for (name, _), value in zip(self.ARRAYS, values):
                arrays[f"{self.PREFIX}_{name}_{i}"] = value
        return meta, arrays

    def _load_log(
        self, meta: dict, arrays: dict[str, np.ndarray], num_rows: int, last_chunk_max: int, last_step_max: int
    ) -> None:
        """Restore the log; its observations must name rows of the dataset, hold valid values and come from chunks
        and steps the run had generated (``last_chunk_max`` / ``last_step_max``: the last chunk and step of the
        steps the checkpoint completed)."""
        last_chunk = fields.integer(meta, "last_chunk", -1, last_chunk_max)
        last_step = fields.integer(meta, "last_step", -1, last_step_max)
        folded = fields.integer(meta, "folded", 0)
        steps = fields.field(meta, "pending_steps")
        if not isinstance(steps, list):
            raise ValueError(f"field 'pending_steps' must be a list, got {steps!r}")
        if folded + len(steps) > last_chunk + 1:  # every observation is a chunk of its own, keyed in stream order
            raise ValueError(
                f"fields 'folded' ({folded}) and 'pending_steps' ({len(steps)} observations) hold more chunks than "
                f"field 'last_chunk' ({last_chunk}) reached: a resume would count some chunks twice"
            )
        pending = []
        for i, step in enumerate(steps):
            step = fields.integer({"pending_steps": step}, "pending_steps", 0, last_step)
            values = [
                self._checked(arrays, f"{self.PREFIX}_{name}_{i}", name, kind, num_rows) for name, kind in self.ARRAYS
            ]
            if len({v.size for v in values}) != 1:
                raise ValueError(f"observation {i}'s arrays differ in length")
            if len(set(values[0].ravel().tolist())) != values[0].size:  # a chunk's few rows: cheaper than np.unique
                raise ValueError(f"observation {i}'s rows must be distinct, got {values[0]}")
            problem = self._check_observation(tuple(values))
            if problem is not None:
                raise ValueError(f"observation {i} ({self.PREFIX}_*_{i}): {problem}")
            if pending and step < pending[-1][0]:
                raise ValueError(f"field 'pending_steps' must be in step order, got {steps!r}")
            pending.append((step, *values))
        if pending and pending[-1][0] != last_step:  # a fold keeps the newest observations, the last one among them
            raise ValueError(
                f"field 'last_step' ({last_step}) is not the step of the newest pending observation ({pending[-1][0]})"
            )
        self.last_chunk, self.last_step, self.folded, self.pending = last_chunk, last_step, folded, pending
        self.restores += 1

    def _checked(self, arrays, key: str, name: str, kind, num_rows: int) -> np.ndarray:
        """One stored array, checked by what it holds: row indices, or finite non-negative values."""
        if name == "indices":
            return fields.array(arrays, key, kind, low=0, high=num_rows - 1)
        return fields.array(arrays, key, kind, low=0.0, nan_ok=self.NAN_OK)
