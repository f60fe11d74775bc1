"""The run report: closed-loop metrics (markdown table + JSON) and the training curves as PNGs.

Reads what the trainer logged (``trainer.state.log_history``: TRL's reward metrics, each reward component,
``frac_reward_zero_std``, ``citynav/goal_success``), the curriculum's exact per-step values
(``CurriculumTrainerMixin.curriculum_steps``: mu and the trained difficulty of every optimizer step, not a
logging window's average) and the evaluations of ``citynav.evaluate`` (the trained model and any baselines,
one row each); writes them under ``<out>/``: ``metrics.md``, ``metrics.json``, ``reward.png``, ``success.png``,
``mu.png``, ``sampled_difficulty.png`` and, for Gaussian curricula, ``sampling_drift.png``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from trl_curriculum.plots import plot_curves, plot_sampling_drift

from .metrics import json_safe, metrics_table

PIPELINE_ONLY_NOTE = (
    "This run used a tiny model with random weights (the embedded default): its metrics check that the pipeline "
    "works end to end, not that the method does. Pass --model_name_or_path to train a real model."
)
WARM_STARTED_TINY_NOTE = (
    "This run used the embedded default: a tiny model built offline (random initialisation, then a short SFT warm "
    "start on the synthetic city) on a synthetic mini-CityNav. It shows the pipeline learning at toy scale, not "
    "the paper's numbers. Pass --model_name_or_path to train a real model."
)
REWARD_COMPONENTS = ("goal_accuracy_reward", "landmark_iou_reward", "format_reward")


def series(log_history: list[dict], key: str) -> tuple[list[int], list[float]]:
    """``(steps, values)`` of one logged key."""
    points = [(h["step"], h[key]) for h in log_history if key in h and h.get(key) is not None and "step" in h]
    return [s for s, _ in points], [v for _, v in points]


def thirds(values) -> tuple[float, float]:
    """Mean of the first and of the last third of a series (what "it learned" means in the summary)."""
    v = np.asarray(values, dtype=np.float64)
    third = max(len(v) // 3, 1)
    return float(v[:third].mean()), float(v[-third:].mean())


def training_summary(log_history: list[dict], curriculum_steps: dict | None) -> dict:
    """Per-step training numbers: total reward and each component, zero-spread groups, mu and difficulty."""
    summary: dict = {}
    for key, name in [("reward", "reward"), ("frac_reward_zero_std", "frac_reward_zero_std")] + [
        (f"rewards/{c}/mean", c) for c in REWARD_COMPONENTS
    ]:
        steps, values = series(log_history, key)
        if values:
            first, last = thirds(values)
            summary[name] = {"steps": steps, "values": values, "first_third_mean": first, "last_third_mean": last}
    if curriculum_steps:
        ordered = sorted(curriculum_steps.items())
        for key in ("mu", "difficulty_mean", "difficulty_std"):
            points = [(step + 1, rec[key]) for step, rec in ordered if key in rec]  # 1-based, as TRL logs steps
            if points:
                summary[f"curriculum/{key}"] = {"steps": [s for s, _ in points], "values": [v for _, v in points]}
    return summary


def paired_change(before, after) -> tuple[float, float] | None:
    """``(mean, standard error)`` of the per-prompt change between two probe stages (the same prompts: paired);
    None without per-prompt values for at least two prompts."""
    if not before or not after or len(before) != len(after) or len(before) < 2:
        return None
    diffs = np.asarray(after, dtype=np.float64) - np.asarray(before, dtype=np.float64)
    return float(diffs.mean()), float(diffs.std(ddof=1) / np.sqrt(diffs.size))


def probe_reading(before: str, after: str, change: tuple[float, float]) -> str:
    """One sentence on whether the paired change between two probe stages is told apart from noise (two
    standard errors)."""
    mean, error = change
    told = abs(mean) > 2 * error
    verdict = (
        "beyond two standard errors"
        if told
        else "within two standard errors of zero: this run does not show a change (one smaller than "
        f"{2 * error:.2f} cannot be told from sampling noise with this many prompts and samples)"
    )
    return f"From '{before}' to '{after}' the probe's reward changed by {mean:+.3f} ± {error:.3f}, {verdict}."


def write_report(
    out_dir,
    log_history: list[dict],
    evaluations: list,
    title: str,
    note: str | None = None,
    scaled_difficulty=None,
    sigma: float | None = None,
    curriculum_steps: dict | None = None,
    probe: dict | None = None,
) -> Path:
    """Write the report; ``evaluations`` are ``citynav.evaluate.Evaluation`` objects (a row per policy: the
    trained model's is named ``title``, baselines by their names)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows: dict[str, dict] = {}
    how: list[str] = []  # one line per evaluation: its protocol, what it left out, its settings
    for e in evaluations:
        name = title if e.policy in ("model", "vllm") else f"baseline: {e.policy}"
        rows.setdefault(name, {})[e.split] = e.summary
        how.append(f"- {name}, {e.split}: {e.counts_line()}; {e.settings_line()}")
    table = metrics_table({name: {s: v["overall"] for s, v in row.items()} for name, row in rows.items()})
    summary = training_summary(log_history, curriculum_steps)
    lines = [f"# {title}", ""]
    if note:
        lines += [f"> {note}", ""]
    if rows:
        lines += ["## Closed-loop evaluation (NE in m; SR, OSR, SPL in %)", "", table, ""]
        for name, row in rows.items():
            for split, s in row.items():
                if s["tiers"]:
                    tiers = ", ".join(f"{t}: SR {a['SR']:.1f}% (n={a['episodes']})" for t, a in s["tiers"].items())
                    lines.append(f"- {name}, {split} by tier: {tiers}")
                if s["failures"]:
                    lines.append(f"- {name}, {split} failed episodes by reason: {s['failures']}")
        lines += how + [""]
    if "reward" in summary:
        lines += [
            "## Training",
            "",
            "| per step | first third (mean) | last third (mean) | last step |",
            "|---|---|---|---|",
        ]
        for name in ("reward", *REWARD_COMPONENTS, "frac_reward_zero_std"):
            if name in summary:
                entry = summary[name]
                lines.append(
                    f"| {name} | {entry['first_third_mean']:.3f} | {entry['last_third_mean']:.3f} | "
                    f"{entry['values'][-1]:.3f} |"
                )
        for key in ("curriculum/mu", "curriculum/difficulty_mean"):
            if key in summary:
                values = summary[key]["values"]
                lines.append(f"| {key} (exact, per step) | first {values[0]:.3f} | - | {values[-1]:.3f} |")
        lines.append("")
    if probe:
        names = [n for n in next(iter(probe.values())) if n != "per_prompt"]
        lines += [
            "## Reward probe: the same prompts at each stage (sampled as in training)",
            "",
            "| stage | " + " | ".join(names) + " | change vs the stage before (paired, ± s.e. over prompts) |",
            "|---|" + "---|" * (len(names) + 1),
        ]
        previous, reading = None, None
        for stage, values in probe.items():
            change = (
                None
                if previous is None
                else paired_change(probe[previous].get("per_prompt"), values.get("per_prompt"))
            )
            cell = "-" if previous is None else "n/a" if change is None else f"{change[0]:+.3f} ± {change[1]:.3f}"
            lines.append(f"| {stage} | " + " | ".join(f"{values[n]:.3f}" for n in names) + f" | {cell} |")
            reading = None if change is None else probe_reading(previous, stage, change)
            previous = stage
        lines.append("")
        if reading is not None:
            lines += [reading, ""]  # the last stage's: what the run's own training did
    plots = {}
    if "reward" in summary:
        curves = {"total reward": summary["reward"]["values"]}
        curves.update({c: summary[c]["values"] for c in REWARD_COMPONENTS if c in summary})
        plots["reward"] = plot_curves(
            curves, out / "reward.png", ylabel="reward", title="Reward over training", steps=summary["reward"]["steps"]
        )
    steps, success = series(log_history, "citynav/goal_success")
    if success:
        plots["success"] = plot_curves(
            {"goal within 20 m": success},
            out / "success.png",
            ylabel="fraction of completions",
            title="Goal success over training",
            steps=steps,
        )
    mu = summary.get("curriculum/mu")
    if mu:
        plots["mu"] = plot_curves(
            {"mu(t)": mu["values"]}, out / "mu.png", ylabel="mu", title="Curriculum mean", steps=mu["steps"]
        )
    sampled = summary.get("curriculum/difficulty_mean")
    if sampled:
        plots["sampled_difficulty"] = plot_curves(
            {"mean trained difficulty": sampled["values"]},
            out / "sampled_difficulty.png",
            ylabel="difficulty (sampler's axis)",
            title="Difficulty trained per step",
            steps=sampled["steps"],
        )
    if mu and scaled_difficulty is not None and sigma is not None:
        plots["sampling_drift"] = plot_sampling_drift(
            scaled_difficulty,
            mu["values"],
            sigma,
            out / "sampling_drift.png",
            sampled_mean=sampled["values"] if sampled else None,
        )
    if plots:
        lines += ["## Training curves", ""] + [f"![{name}]({path.name})" for name, path in plots.items()] + [""]
    (out / "metrics.md").write_text("\n".join(lines))
    report = {
        "title": title,
        "evaluations": {s: v for name, row in rows.items() if name == title for s, v in row.items()},
        "baselines": {name: row for name, row in rows.items() if name != title},
        "training": summary,
        "reward_probe": probe,
        "plots": sorted(plots),
    }
    (out / "metrics.json").write_text(json.dumps(json_safe(report), indent=2, allow_nan=False))
    return out
