"""The benchmark's metrics, 2-D as in CityNav's MGP evaluation and FlightGPT.

Per episode: NE (final distance to the target), SR (NE <= 20 m), OSR (some pose within 20 m), SPL
(``S * L / max(P, L)`` with L the straight start-to-target distance and P the flown path length).
Aggregates are means over episodes, overall and per difficulty tier; rates are reported in percent.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass

from .geometry import Pose

SUCCESS_DISTANCE_M = 20.0


@dataclass(frozen=True)
class EpisodeMetrics:
    ne_m: float
    success: bool
    oracle_success: bool
    spl: float
    path_length_m: float
    shortest_m: float


def episode_metrics(
    trajectory: Sequence[Pose], target_m: tuple[float, float, float], released_spl_from: Pose | None = None
) -> EpisodeMetrics:
    """NE, SR, OSR and SPL of one flown trajectory (its first pose is the start).

    ``released_spl_from``: SPL as FlightGPT's evaluation computes it (``navgym.tools.EvalTools``): its closed loop
    overwrites the episode's start pose with the pose each later query is asked from, so L is measured from that
    pose (pass the pose the last query was asked from), and an SPL whose ``max(P, L)`` is 0 is 0, not success.
    """
    if not trajectory:
        raise ValueError("A trajectory needs at least its start pose.")
    for index, pose in enumerate(trajectory):
        if not (math.isfinite(pose.x_m) and math.isfinite(pose.y_m)):
            raise ValueError(f"Trajectory pose {index} ({pose.x_m}, {pose.y_m}) is not finite: no metric is defined.")
    if not (math.isfinite(target_m[0]) and math.isfinite(target_m[1])):
        raise ValueError(f"Target {tuple(target_m)} is not finite: no metric is defined.")
    tx, ty = target_m[0], target_m[1]
    distances = [math.hypot(p.x_m - tx, p.y_m - ty) for p in trajectory]
    path = sum(math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) for a, b in zip(trajectory, trajectory[1:]))
    success = distances[-1] <= SUCCESS_DISTANCE_M
    if released_spl_from is None:
        shortest, nothing_to_fly = distances[0], float(success)
    else:
        shortest, nothing_to_fly = math.hypot(released_spl_from.x_m - tx, released_spl_from.y_m - ty), 0.0
    spl = float(success) * shortest / max(path, shortest) if max(path, shortest) > 0 else nothing_to_fly
    return EpisodeMetrics(
        ne_m=distances[-1],
        success=success,
        oracle_success=min(distances) <= SUCCESS_DISTANCE_M,
        spl=spl,
        path_length_m=path,
        shortest_m=shortest,
    )


def aggregate(metrics: Iterable[EpisodeMetrics]) -> dict:
    """``{"episodes", "NE", "SR", "OSR", "SPL"}``: NE in metres, the rest in percent."""
    metrics = list(metrics)
    if not metrics:
        return {"episodes": 0, "NE": float("nan"), "SR": float("nan"), "OSR": float("nan"), "SPL": float("nan")}
    n = len(metrics)
    return {
        "episodes": n,
        "NE": sum(m.ne_m for m in metrics) / n,
        "SR": 100.0 * sum(m.success for m in metrics) / n,
        "OSR": 100.0 * sum(m.oracle_success for m in metrics) / n,
        "SPL": 100.0 * sum(m.spl for m in metrics) / n,
    }


def summarise(metrics: Sequence[EpisodeMetrics], tiers: Sequence[str | None]) -> dict:
    """Overall and per-tier aggregates: ``{"overall": {...}, "tiers": {tier: {...}}}``."""
    by_tier: dict[str, list[EpisodeMetrics]] = {}
    for m, tier in zip(metrics, tiers):
        if tier:
            by_tier.setdefault(tier, []).append(m)
    return {"overall": aggregate(metrics), "tiers": {t: aggregate(ms) for t, ms in sorted(by_tier.items())}}


def metrics_table(results: dict[str, dict], title: str = "Method") -> str:
    """A markdown table like the paper's: one row per method, NE / SR / OSR / SPL per split.

    ``results`` maps a row name to ``{split: aggregate}``.
    """
    splits = list(dict.fromkeys(split for row in results.values() for split in row))
    header = f"| {title} | " + " | ".join(f"{s} NE↓ | {s} SR↑ | {s} OSR↑ | {s} SPL↑" for s in splits) + " |"
    rule = "|---|" + "---|" * (4 * len(splits))
    lines = [header, rule]
    for name, row in results.items():
        cells = []
        for split in splits:
            agg = row.get(split)
            cells += (
                ["-"] * 4
                if agg is None
                else [f"{agg['NE']:.2f}", f"{agg['SR']:.2f}", f"{agg['OSR']:.2f}", f"{agg['SPL']:.2f}"]
            )
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def as_dict(metrics: EpisodeMetrics) -> dict:
    return asdict(metrics)


def json_safe(value):
    """``value`` with every non-finite float replaced by None (JSON has no NaN: a split whose every episode was
    dropped has no mean to report)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value
