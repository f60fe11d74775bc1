"""Curriculum schedules: where the Gaussian's mean sits at each step, and the Gaussian's log-weights.

This module owns the paper's formulas as pure functions (numbers in, numbers out). It knows nothing about
datasets, samplers or trainers: `samplers.py` turns these numbers into draws, `layout.py` says which step a
chunk of prompts trains at.

Progress convention: optimizer steps are counted ``t = 0 .. T-1`` and progress is ``p = t / (T - 1)``, so mu
starts at ``mu0`` on the first step and reaches exactly 1 on the last one. The paper writes
``mu(t) = mu0 + t/T (1 - mu0)`` with ``t = 1 .. T`` (Algorithm 1), which also ends at 1 but never uses mu0
itself; with 0-based steps, ``t/T`` would stop at ``mu0 + (T-1)/T (1 - mu0)`` and never reach 1.
"""

from __future__ import annotations

import math

import numpy as np

SCHEDULES = ("linear", "cosine", "power")


def progress(step: int, total_steps: int) -> float:
    """Training progress ``p = t / (T - 1)`` in [0, 1] for 0-based step ``t`` of ``T`` steps.

    Steps past the end (the dataloader prefetches a little beyond ``T``) are clipped to 1; a one-step run
    has progress 0.
    """
    if total_steps <= 1:
        return 0.0
    return min(max(step / (total_steps - 1), 0.0), 1.0)


def mu_linear(p: float, mu0: float) -> float:
    """The paper's linear schedule, ``mu = mu0 + p (1 - mu0)``."""
    return mu0 + p * (1.0 - mu0)


def mu_cosine(p: float, mu0: float) -> float:
    """Cosine ease-in-out, ``mu = mu0 + (1 - mu0) (1 - cos(pi p)) / 2``: slow at both ends."""
    return mu0 + (1.0 - mu0) * (1.0 - math.cos(math.pi * p)) / 2.0


def mu_power(p: float, mu0: float, power: float) -> float:
    """Power schedule as in E2H, ``mu = mu0 + (1 - mu0) p^power``; power < 1 moves to hard prompts early."""
    return mu0 + (1.0 - mu0) * p**power


def mu_at_step(step: int, total_steps: int, mu0: float, schedule: str = "linear", power: float = 0.5) -> float:
    """Gaussian mean mu(t) for 0-based ``step`` of ``total_steps``, by the named schedule."""
    p = progress(step, total_steps)
    if schedule == "linear":
        return mu_linear(p, mu0)
    if schedule == "cosine":
        return mu_cosine(p, mu0)
    if schedule == "power":
        return mu_power(p, mu0, power)
    raise ValueError(f"Unknown curriculum schedule {schedule!r}; expected one of {SCHEDULES}.")


def gaussian_log_weights(difficulty: np.ndarray, mu: float, sigma: float) -> np.ndarray:
    """Unnormalised log-probabilities ``log P_i = -(d_i - mu)^2 / (2 sigma^2)`` (the paper's Eq. for P_i(t)).

    Kept in log space: however small sigma is, the largest weight is finite and ``gaussian_probabilities``
    never returns all zeros or NaN.
    """
    if not sigma > 0:
        raise ValueError(f"sigma must be > 0, got {sigma}.")
    d = np.asarray(difficulty, dtype=np.float64)
    return -np.square(d - mu) / (2.0 * sigma * sigma)


def gaussian_probabilities(difficulty: np.ndarray, mu: float, sigma: float) -> np.ndarray:
    """Normalised sampling probabilities ``P_i(t) = exp(log P_i) / Z``, computed stably (max subtracted)."""
    log_w = gaussian_log_weights(difficulty, mu, sigma)
    w = np.exp(log_w - log_w.max())
    return w / w.sum()
