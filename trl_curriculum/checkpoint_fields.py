"""Reading a curriculum checkpoint's fields back: every value checked before it is used, a bad one named.

A checkpoint's ``curriculum_state.json`` / ``.npz`` may be edited by hand, torn by a crash or copied from
another run. What the curriculum state loads from them (``timeline.py``, ``online.py``, ``adaptive.py``) goes
through these readers, so a missing field, a row index outside the dataset or a NaN count fails at load with
the field named (the trainer adds the file), instead of dropping observations silently or failing steps later
inside numpy.
"""

from __future__ import annotations

import math

import numpy as np


def field(meta: dict, name: str):
    """``meta[name]``, or an error naming the missing field."""
    if not isinstance(meta, dict) or name not in meta:
        raise ValueError(f"field {name!r} is missing")
    return meta[name]


def integer(meta: dict, name: str, low: int | None = None, high: int | None = None) -> int:
    """An integer field in ``[low, high]`` (either bound optional)."""
    value = field(meta, name)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"field {name!r} must be an integer, got {value!r}")
    if (low is not None and value < low) or (high is not None and value > high):
        raise ValueError(f"field {name!r} = {value} lies outside [{low}, {high}]")
    return value


def number(meta: dict, name: str, low: float = -math.inf, high: float = math.inf) -> float:
    """A finite number field in ``[low, high]``."""
    value = field(meta, name)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"field {name!r} must be a finite number, got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"field {name!r} = {value} lies outside [{low}, {high}]")
    return float(value)


def array(
    arrays: dict,
    name: str,
    dtype,
    *,
    low: float = -math.inf,
    high: float = math.inf,
    size: int | None = None,
    nan_ok: bool = False,
) -> np.ndarray:
    """A 1-d array field of ``dtype`` whose values are finite (NaN too when ``nan_ok``) and in ``[low, high]``."""
    if name not in arrays:
        raise ValueError(f"array {name!r} is missing")
    values = np.asarray(arrays[name])
    if values.ndim != 1 or (size is not None and values.size != size):
        raise ValueError(f"array {name!r} has shape {values.shape}, expected ({size if size is not None else 'n'},)")
    if np.issubdtype(dtype, np.integer) and not np.issubdtype(values.dtype, np.integer):
        raise ValueError(f"array {name!r} must hold integers, got {values.dtype}")
    values = values.astype(dtype)
    missing = np.isnan(values) if nan_ok else np.zeros(values.shape, dtype=bool)
    bad = ~missing & (~np.isfinite(values) | (values < low) | (values > high))
    if bad.any():
        at = int(np.flatnonzero(bad)[0])
        raise ValueError(f"array {name!r} holds {values[at]!r} at position {at}, outside [{low}, {high}]")
    return values
