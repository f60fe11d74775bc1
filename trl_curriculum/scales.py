"""Difficulty scales: how a dataset's difficulty column is mapped onto the [0, 1] axis the Gaussian moves along.

- ``raw``: the values as given, which must already lie in [0, 1] (the paper, literally).
- ``rank``: quantile-normalised, ``rank_i / (N - 1)`` with ties sharing their mean rank; the default, because
  attention-based difficulties cluster near 1 (the paper's public code scored examples at 0.998) and a schedule
  over raw [0, 1] would then sample almost nothing but the same few prompts for most of the run.
- ``minmax``: ``(d - min) / (max - min)``; a constant column maps to 0.5.

Validation lives here too, so every user of a difficulty column (samplers, callbacks) rejects the same bad
values with the same message, and so does what a column says about itself: ``trl-curriculum score --method
pass-rate`` tags its column as a pass rate of k samples in the dataset's features (``pass_rate_feature``), and
a curriculum reads such a column on the raw scale unless told otherwise (``resolve_scale``).
"""

from __future__ import annotations

import numpy as np

DIFFICULTY_SCALES = ("raw", "rank", "minmax")
PASS_RATE_FEATURE_ID = "trl_curriculum.pass_rate"


def pass_rate_feature(num_samples: int) -> str:
    """The feature id of a pass-rate column estimated from ``num_samples`` samples per row."""
    return f"{PASS_RATE_FEATURE_ID}:{int(num_samples)}"


def pass_rate_samples(dataset, column: str) -> int | None:
    """Samples per row behind ``column`` when a pass-rate scorer tagged it, else None."""
    features = getattr(dataset, "features", None) or {}
    feature_id = getattr(features.get(column), "id", None) if column in features else None
    if not isinstance(feature_id, str) or not feature_id.startswith(PASS_RATE_FEATURE_ID + ":"):
        return None
    try:
        return max(1, int(feature_id.rpartition(":")[2]))
    except ValueError:
        return None


def resolve_scale(requested: str | None, pass_rate_column: bool) -> str:
    """The scale a column is read on: ``requested``, or when None ``raw`` for a tagged pass-rate column (its
    values are already on [0, 1] and mean something there) and ``rank`` for anything else."""
    if requested is not None:
        if requested not in DIFFICULTY_SCALES:
            raise ValueError(f"Unknown difficulty scale {requested!r}; expected one of {DIFFICULTY_SCALES}.")
        return requested
    return "raw" if pass_rate_column else "rank"


def _numeric_text(value: str) -> bool:
    """Whether ``value`` is a number written as text (``"0.5"``, ``"nan"``)."""
    try:
        float(value)
    except ValueError:
        return False
    return True


def _first_non_number(values: list):
    """``(row, problem)`` of the first value that is not a number, or None: a missing value (None: what Arrow and
    pandas store a NaN or an empty cell as), text, bytes or a sequence. Text that is not a number comes before
    numbers written as text, so a CSV column read as text because of one word names that word's row."""
    text = None
    for row, value in enumerate(values):
        if value is None:
            return row, "is missing (null: how a NaN or an empty cell is stored), not a number"
        if isinstance(value, str) and _numeric_text(value):
            text = text or (row, f"{value!r} is text, not a number (the column holds numbers written as text)")
        elif isinstance(value, (str, bytes, list, tuple, dict)):
            return row, f"{value!r:.80} is not a number"
    return text


def validate_difficulties(
    values, column: str = "difficulty", scale: str = "raw", source: str | None = None
) -> np.ndarray:
    """Return ``values`` as a float64 array, or raise ``ValueError`` naming the first bad row and value (and
    ``source``, the file or folder the column was read from, when given).

    Rejects None, NaN, inf, text and sequences anywhere, and values outside [0, 1] when ``scale == "raw"``.
    """
    if scale not in DIFFICULTY_SCALES:
        raise ValueError(f"Unknown difficulty scale {scale!r}; expected one of {DIFFICULTY_SCALES}.")
    where = f"{source}, column {column!r}" if source else f"Column {column!r}"
    if not isinstance(values, np.ndarray) or values.dtype.kind in "OSU":  # objects or text: checked one by one
        values = values.tolist() if isinstance(values, np.ndarray) else list(values)
        bad = _first_non_number(values)
        if bad is not None:
            raise ValueError(f"{where}, row {bad[0]}: difficulty {bad[1]}.")
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{where} must hold one number per row: {error}") from None
    if array.ndim != 1:
        raise ValueError(f"{where} must hold one number per row, got an array of shape {array.shape}.")
    bad = ~np.isfinite(array)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{where}, row {row}: difficulty {float(array[row])} is not finite "
            f"({int(bad.sum())} non-finite value(s) in all). Fill or drop these rows before training."
        )
    if scale == "raw":
        outside = (array < 0.0) | (array > 1.0)
        if outside.any():
            row = int(np.flatnonzero(outside)[0])
            raise ValueError(
                f"{where}, row {row}: difficulty {float(array[row])} is outside [0, 1], which "
                f"curriculum_difficulty_scale='raw' requires. Use 'rank' or 'minmax' to rescale it."
            )
    return array


def rank_scale(difficulty: np.ndarray) -> np.ndarray:
    """Quantile-normalise to [0, 1]: the i-th smallest value maps to i / (N - 1); ties get their mean rank."""
    d = np.asarray(difficulty, dtype=np.float64)
    n = d.size
    if n <= 1:
        return np.zeros(n)
    order = np.argsort(d, kind="stable")
    sorted_d = d[order]
    # Each run of equal values [start, end) gets the mean of the ranks it spans.
    starts = np.flatnonzero(np.r_[True, sorted_d[1:] != sorted_d[:-1]])
    ends = np.r_[starts[1:], n]
    mean_rank = (starts + ends - 1) / 2.0
    ranks = np.empty(n)
    ranks[order] = np.repeat(mean_rank, ends - starts)
    return ranks / (n - 1)


def minmax_scale(difficulty: np.ndarray) -> np.ndarray:
    """Min-max normalise to [0, 1]; a constant column maps to 0.5 everywhere."""
    d = np.asarray(difficulty, dtype=np.float64)
    if d.size == 0:
        return d.copy()
    low, high = d.min(), d.max()
    if high == low:
        return np.full_like(d, 0.5)
    return (d - low) / (high - low)


def scale_difficulties(difficulty: np.ndarray, scale: str) -> np.ndarray:
    """Map validated difficulties onto [0, 1] by the named scale."""
    if scale == "raw":
        return np.asarray(difficulty, dtype=np.float64)
    if scale == "rank":
        return rank_scale(difficulty)
    if scale == "minmax":
        return minmax_scale(difficulty)
    raise ValueError(f"Unknown difficulty scale {scale!r}; expected one of {DIFFICULTY_SCALES}.")


def scale_like_column(values, column: np.ndarray, scale: str) -> np.ndarray:
    """``values`` (entries of ``column``) put on the [0, 1] axis ``scale_difficulties(column, scale)`` gives the
    whole column, without knowing their rows: what a batch without row indices (TRL's own sampler) needs."""
    v = np.asarray(values, dtype=np.float64)
    col = np.asarray(column, dtype=np.float64)
    if scale == "raw":
        return v
    if scale == "minmax":
        low, high = col.min(), col.max()
        return np.full_like(v, 0.5) if high == low else (v - low) / (high - low)
    if scale == "rank":
        if col.size <= 1:
            return np.zeros_like(v)
        ordered = np.sort(col)
        left, right = np.searchsorted(ordered, v, "left"), np.searchsorted(ordered, v, "right")
        return (left + right - 1) / 2.0 / (col.size - 1)  # the mean rank of the value's ties, as rank_scale
    raise ValueError(f"Unknown difficulty scale {scale!r}; expected one of {DIFFICULTY_SCALES}.")
