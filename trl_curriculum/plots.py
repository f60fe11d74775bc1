"""Pictures of a curriculum: the training set's difficulty distribution (the paper's appendix figure) and how
the sampling distribution drifts over the run (P(difficulty) per step, with mu(t) on top).

Rendered with matplotlib's Agg backend to PNG files; nothing here needs a display.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .files import write_atomic  # noqa: E402
from .scales import scale_difficulties  # noqa: E402
from .schedules import gaussian_probabilities, mu_at_step  # noqa: E402


def plot_difficulty_distribution(
    difficulty: Sequence[float], out_png, bins: int = 40, title: str = "Difficulty of the training set"
) -> Path:
    """Histogram of raw difficulties (and of their rank-normalised values, which is what the sampler sees)."""
    raw = np.asarray(difficulty, dtype=np.float64)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    axes[0].hist(raw, bins=bins, color="#3b75af")
    axes[0].set(xlabel="difficulty (raw)", ylabel="samples", title=title)
    axes[1].hist(scale_difficulties(raw, "rank"), bins=bins, color="#ef8636")
    axes[1].set(xlabel="difficulty (rank-normalised)", title="on the sampler's axis")
    fig.tight_layout()
    return save_figure(fig, out_png)


def sampling_drift(scaled_difficulty: np.ndarray, mus: Sequence[float], sigma: float, bins: int = 40) -> np.ndarray:
    """``(bins, steps)``: probability mass the Gaussian puts on each difficulty bin at each step."""
    d = np.asarray(scaled_difficulty, dtype=np.float64)
    which = np.minimum((d * bins).astype(int), bins - 1)
    return np.stack(
        [np.bincount(which, weights=gaussian_probabilities(d, mu, sigma), minlength=bins) for mu in mus], axis=1
    )


def plot_sampling_drift(
    scaled_difficulty,
    mus: Sequence[float],
    sigma: float,
    out_png,
    sampled_mean: Sequence[float] | None = None,
    bins: int = 40,
    title: str = "Sampling distribution over training",
    steps: Sequence[int] | None = None,
) -> Path:
    """Heatmap of P(difficulty bin | step) with mu(t) and, when given, the mean difficulty actually trained.

    ``steps``: the optimizer step of each of ``mus``, evenly spaced (``drawn_steps``; default every step,
    ``0 .. len(mus) - 1``)."""
    drift = sampling_drift(scaled_difficulty, mus, sigma, bins)
    steps = np.arange(len(mus)) if steps is None else np.asarray(steps)
    fig, ax = plt.subplots(figsize=(7, 3.8))
    extent = (steps[0], max(steps[-1], steps[0] + 1), 0, 1)
    image = ax.imshow(drift, origin="lower", aspect="auto", cmap="viridis", extent=extent)
    ax.plot(steps, mus, color="white", lw=2, label="mu(t)")
    if sampled_mean is not None:
        ax.plot(
            np.arange(len(sampled_mean)),
            sampled_mean,
            color="#ff7f0e",
            lw=1,
            alpha=0.9,
            label="trained difficulty (mean)",
        )
    ax.set(xlabel="optimizer step", ylabel="difficulty (sampler's axis)", title=title)
    ax.legend(loc="upper left", fontsize=8)
    fig.colorbar(image, ax=ax, label="probability mass")
    fig.tight_layout()
    return save_figure(fig, out_png)


# Steps a drift plot evaluates at most: more columns than a PNG of the run has pixels add cost, not detail.
DRIFT_STEPS = 1000


def drawn_steps(total_steps: int, limit: int = DRIFT_STEPS) -> np.ndarray:
    """The steps of a run of ``total_steps`` that a drift plot evaluates: every one up to ``limit`` steps, else
    ``limit`` evenly spaced ones from the first to the last, so a plot costs the same for any run length."""
    if total_steps <= limit:
        return np.arange(total_steps)
    return np.unique(np.linspace(0, total_steps - 1, limit).round().astype(np.int64))


def scheduled_mus(
    total_steps: int, mu0: float, schedule: str = "linear", power: float = 0.5, steps: Sequence[int] | None = None
) -> list[float]:
    """mu(t) for every step of a run of ``total_steps``, or for the given ``steps`` of it (``drawn_steps``)."""
    steps = range(total_steps) if steps is None else steps
    return [mu_at_step(int(t), total_steps, mu0, schedule, power) for t in steps]


def plot_curves(
    curves: dict[str, Sequence[float]],
    out_png,
    xlabel: str = "optimizer step",
    ylabel: str = "",
    title: str = "",
    steps: Sequence[float] | None = None,
) -> Path:
    """Line plot of named series against a shared step axis."""
    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    for name, values in curves.items():
        x = steps if steps is not None else np.arange(len(values))
        ax.plot(x[: len(values)], values, label=name, lw=1.6)
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    if len(curves) > 1:
        ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, out_png)


def save_figure(fig, out_png) -> Path:
    """Write ``fig`` to ``out_png`` whole (rendered in memory, then written beside and renamed: a kill cannot
    leave half a picture) and close it."""
    path = Path(out_png)
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    plt.close(fig)
    return write_atomic(path, buffer.getvalue())


def plot_scale_comparison(raw_difficulty, sigma: float, out_png, mus: Sequence[float] = (0.0, 0.5, 1.0)) -> Path:
    """What sigma means on each scale: the Gaussian's sampling probability of every prompt (ordered by
    difficulty) at several mu, on the raw scores and on their ranks. Raw attention scores cluster near 1, where
    a sigma of 0.3 is nearly flat; ranks spread them over [0, 1]."""
    raw = np.sort(np.asarray(raw_difficulty, dtype=np.float64))
    quantile = np.linspace(0.0, 1.0, raw.size)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), sharey=True)
    for ax, scale in zip(axes, ("raw", "rank")):
        values = scale_difficulties(raw, scale)
        for mu in mus:
            p = gaussian_probabilities(values, mu, sigma) * raw.size  # 1 = uniform
            ax.plot(quantile, p, lw=1.8, label=f"mu = {mu:g} (max/min {p.max() / p.min():.2f}x)")
        ax.set(xlabel="prompts ordered by difficulty (quantile)", title=f"{scale} scale, sigma {sigma:g}")
        ax.axhline(1.0, color="grey", lw=0.8, ls="--")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("sampling weight (1 = uniform)")
    fig.suptitle(f"raw scores in [{raw.min():.4f}, {raw.max():.4f}]", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, out_png)
