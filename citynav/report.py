"""The run report: closed-loop metrics (markdown table + JSON) and the training curves as PNGs.

Reads what the trainer logged (``trainer.state.log_history``: TRL's reward metrics, ``citynav/goal_success``,
``curriculum/mu`` and the trained difficulty) and the evaluations of ``citynav.evaluate``; writes them under
``<out>/``: ``metrics.md``, ``metrics.json``, ``reward.png``, ``success.png``, ``mu.png``,
``sampled_difficulty.png`` and, for Gaussian curricula, ``sampling_drift.png``.
"""

from __future__ import annotations

import json
from pathlib import Path

from trl_curriculum.plots import plot_curves, plot_sampling_drift

from .metrics import metrics_table

PIPELINE_ONLY_NOTE = (
    "This run used a tiny model with random weights (the embedded default): its metrics check that the pipeline "
    "works end to end, not that the method does. Pass --model_name_or_path to train a real model."
)


def series(log_history: list[dict], key: str) -> tuple[list[int], list[float]]:
    """``(steps, values)`` of one logged key."""
    points = [(h["step"], h[key]) for h in log_history if key in h and h.get(key) is not None and "step" in h]
    return [s for s, _ in points], [v for _, v in points]


def write_report(out_dir, log_history: list[dict], evaluations: list, title: str, note: str | None = None,
                 scaled_difficulty=None, sigma: float | None = None) -> Path:
    """Write the report; ``evaluations`` are ``citynav.evaluate.Evaluation`` objects (one per split)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table = metrics_table({title: {e.split: e.summary["overall"] for e in evaluations}}) if evaluations else ""
    summaries = {e.split: e.summary for e in evaluations}
    lines = [f"# {title}", ""]
    if note:
        lines += [f"> {note}", ""]
    if table:
        lines += ["## Closed-loop evaluation (NE in m; SR, OSR, SPL in %)", "", table, ""]
        for e in evaluations:
            tiers = e.summary["tiers"]
            if tiers:
                lines.append(f"- {e.split} by tier: " + ", ".join(f"{t}: SR {a['SR']:.1f}% (n={a['episodes']})" for t, a in tiers.items()))
            if e.summary["failures"]:
                lines.append(f"- {e.split} failed episodes by reason: {e.summary['failures']}")
        lines.append("")
    plots = {}
    steps, reward = series(log_history, "reward")
    if reward:
        curves = {"total reward": reward}
        for key in ("rewards/goal_accuracy_reward/mean", "rewards/landmark_iou_reward/mean", "rewards/format_reward/mean"):
            if series(log_history, key)[1]:
                curves[key.split("/")[1]] = series(log_history, key)[1]
        plots["reward"] = plot_curves(curves, out / "reward.png", ylabel="reward", title="Reward over training", steps=steps)
    steps, success = series(log_history, "citynav/goal_success")
    if success:
        plots["success"] = plot_curves({"goal within 20 m": success}, out / "success.png", ylabel="fraction of completions",
                                       title="Goal success over training", steps=steps)
    steps, mu = series(log_history, "curriculum/mu")
    if mu:
        plots["mu"] = plot_curves({"mu(t)": mu}, out / "mu.png", ylabel="mu", title="Curriculum mean", steps=steps)
    steps, sampled = series(log_history, "curriculum/difficulty_mean")
    if sampled:
        plots["sampled_difficulty"] = plot_curves({"mean trained difficulty": sampled}, out / "sampled_difficulty.png",
                                                  ylabel="difficulty (sampler's axis)", title="Difficulty trained per step", steps=steps)
    if mu and scaled_difficulty is not None and sigma is not None:
        plots["sampling_drift"] = plot_sampling_drift(scaled_difficulty, mu, sigma, out / "sampling_drift.png", sampled_mean=sampled)
    if plots:
        lines += ["## Training curves", ""] + [f"![{name}]({path.name})" for name, path in plots.items()] + [""]
    (out / "metrics.md").write_text("\n".join(lines))
    (out / "metrics.json").write_text(json.dumps({"title": title, "evaluations": summaries, "plots": sorted(plots)}, indent=2))
    return out
