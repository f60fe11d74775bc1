"""The efficacy benchmark's report: finished runs (the runs file, ``efficacy_runs.py``) into the table, the pilot's
sizing and target, the per-level tables (held-out score; where the draws went), the goal check (with what a column
costs against the goal's budget) and the plot.

Every comparison is per criterion against the baseline that is better at it (the one an arm must beat there):
area and final score against the baseline with the larger mean area, completions to the target against the one
that needed fewer in total, zero-spread groups against the one with fewer; each over the seeds the baselines share.
Differences are paired by seed (every arm of a seed shares its pool, held-out set, warm start and column) with 95%
t-intervals. Completions to the target are what the user paid (training plus the column's scoring, for the arms
that read it); a run that never reached the target counts its whole budget, a lower bound of what it would have
taken, and the cells say so (``>=``; a ratio whose reference never reached it is an upper bound, ``<=``).
"""

from __future__ import annotations

import math
import statistics
from pathlib import Path

import numpy as np
from efficacy_stats import detectable_effect, interval_cell, seeds_for_effect, t_interval

from trl_curriculum.plots import plt, save_figure


def completions_to(run: dict, target: float) -> float | None:
    """Completions the run's user paid to reach ``target`` on the held-out curve (training plus the column's
    scoring); None when it never did."""
    step = next((c["step"] for c in run["curve"] if c["reward"] >= target), None)
    return None if step is None else step * run["completions_per_step"] + run["scoring_completions"]


def completions_bound(run: dict, target: float) -> tuple[float, bool]:
    """``(completions, reached)``: to ``target``, or the run's whole budget when it never reached it (a lower bound
    of what it would have taken)."""
    reached = completions_to(run, target)
    if reached is not None:
        return reached, True
    return run["curve"][-1]["step"] * run["completions_per_step"] + run["scoring_completions"], False


def zero_spread(run: dict) -> float:
    """The share of the run's groups whose completions all scored alike (mean of its two halves)."""
    return (run["zero_spread_first"] + run["zero_spread_second"]) / 2


def mean_sd(values) -> str:
    values = [v for v in values if v is not None]
    if not values:
        return "n/a"
    if len(values) == 1:
        return f"{values[0]:.3f} (1 seed)"
    return f"{statistics.mean(values):.3f} ± {statistics.stdev(values):.3f}"


def references(by_arm: dict[str, list[dict]], baselines: tuple[str, ...], target: float | None) -> dict[str, str]:
    """Per criterion (``area``, ``completions``, ``zero_spread``), the baseline an arm must beat there: the larger
    mean area, the fewer total completions to ``target``, the fewer zero-spread groups; means over the seeds every
    present baseline ran (each baseline's own seeds when they share none)."""
    present = [b for b in baselines if by_arm.get(b)]
    if not present:
        return {}
    shared = set.intersection(*({r["seed"] for r in by_arm[b]} for b in present))

    def runs(baseline):
        return [r for r in by_arm[baseline] if r["seed"] in shared] or by_arm[baseline]

    chosen = {"area": max(present, key=lambda b: statistics.mean(r["area"] for r in runs(b)))}
    if target is not None:
        chosen["completions"] = min(present, key=lambda b: sum(completions_bound(r, target)[0] for r in runs(b)))
    if all("zero_spread_first" in r for b in present for r in by_arm[b]):
        chosen["zero_spread"] = min(present, key=lambda b: statistics.mean(zero_spread(r) for r in runs(b)))
    return chosen


def completions_ratio(runs: list[dict], reference: list[dict], target: float) -> dict | None:
    """The arm's total completions to ``target`` over the reference's, on the seeds both ran: ``ratio``, the
    ``seeds``, ``reference_total``, and ``bound`` (``">="`` when an arm's run never reached it, ``"<="`` when a
    reference run never did, ``"?"`` when both, ``""`` when every run did)."""
    theirs = {r["seed"]: completions_bound(r, target) for r in reference}
    mine = {r["seed"]: completions_bound(r, target) for r in runs if r["seed"] in theirs}
    if not mine:
        return None
    arm_total = sum(v for v, _ in mine.values())
    reference_total = sum(theirs[s][0] for s in mine)
    arm_censored = not all(ok for _, ok in mine.values())
    reference_censored = not all(theirs[s][1] for s in mine)
    bound = {(False, False): "", (True, False): ">=", (False, True): "<=", (True, True): "?"}
    return {
        "ratio": arm_total / reference_total,
        "seeds": sorted(mine),
        "reference_total": reference_total,
        "bound": bound[(arm_censored, reference_censored)],
    }


def summarise(results: list[dict], setting, target: float | None) -> tuple[str, dict]:
    arms = [arm for arm in setting.arms if any(r["arm"] == arm for r in results)]
    by_arm = {arm: [r for r in results if r["arm"] == arm] for arm in arms}
    chosen = references(by_arm, setting.baselines, target)
    reference = {key: {r["seed"]: r for r in by_arm[arm]} for key, arm in chosen.items()}
    area_ref, area_base = chosen.get("area"), reference.get("area", {})
    rows, summary = [], {"references": chosen, "target": target, "arms": {}}
    for arm, runs in by_arm.items():
        paired = [r for r in runs if r["seed"] in area_base]
        s = summary["arms"][arm] = {
            "seeds": [r["seed"] for r in runs],
            "final_reward": [r["final_reward"] for r in runs],
            "final_hard_reward": [r["final_hard_reward"] for r in runs],
            "area": [r["area"] for r in runs],
            "paired_seeds": [r["seed"] for r in paired],
            "area_minus_reference": [r["area"] - area_base[r["seed"]]["area"] for r in paired],
            "final_minus_reference": [r["final_reward"] - area_base[r["seed"]]["final_reward"] for r in paired],
            "scoring_completions": runs[0]["scoring_completions"],
            "completions_per_step": runs[0]["completions_per_step"],
            "seconds": [r["seconds"] for r in runs],
        }
        for key in ("zero_spread", "all_correct", "all_wrong"):
            for half in ("first", "second"):
                s[f"{key}_{half}"] = [r.get(f"{key}_{half}") for r in runs]
        for key in ("distinct_prompts", "repicked_solved_share", "tokens_generated"):
            s[key] = [r.get(key) for r in runs]
        reach_cell = ratio_cell = "-"
        if target is not None:
            bounds = [completions_bound(r, target) for r in runs]
            s["completions_to_target"] = [v if ok else None for v, ok in bounds]
            hits = sum(ok for _, ok in bounds)
            mean = statistics.mean(v for v, _ in bounds)
            reach_cell = f"{'>= ' if hits < len(bounds) else ''}{mean:,.0f} ({hits}/{len(bounds)} reached)"
            # no baseline finished yet (a report of the model-aware arms alone): nothing to divide by
            ratio = completions_ratio(runs, by_arm[chosen["completions"]], target) if "completions" in chosen else None
            s["completions_ratio_to_reference"] = ratio
            if arm == chosen.get("completions"):
                ratio_cell = "1"
            elif ratio is not None:
                ratio_cell = f"{ratio['bound']}{' ' if ratio['bound'] else ''}{ratio['ratio']:.2f}"
        zero_cell = "-"
        if "zero_spread" in chosen:
            base = reference["zero_spread"]
            s["zero_spread_cut_vs_reference"] = [
                zero_spread(base[r["seed"]]) - zero_spread(r)
                for r in runs
                if r["seed"] in base and "zero_spread_first" in r
            ]
            if arm != chosen["zero_spread"]:
                zero_cell = interval_cell(s["zero_spread_cut_vs_reference"])
        half_cell = " -> ".join(
            f"{statistics.mean(s[f'all_correct_{h}']):.2f} / {statistics.mean(s[f'all_wrong_{h}']):.2f}"
            for h in ("first", "second")
        )
        is_reference = arm == area_ref
        seeds_cell = str(len(runs))
        if len(paired) < len(runs) and not is_reference:
            seeds_cell += f" ({len(paired)} paired)"
        cells = [
            seeds_cell,
            mean_sd(s["final_reward"]),
            mean_sd(s["final_hard_reward"]),
            mean_sd(s["area"]),
            "-" if is_reference else interval_cell(s["area_minus_reference"]),
            "-" if is_reference else interval_cell(s["final_minus_reference"]),
            reach_cell,
            ratio_cell,
            half_cell,
            zero_cell,
            f"{statistics.mean(s['distinct_prompts']):.0f}",
            f"{statistics.mean(s['repicked_solved_share']):.2f}",
            f"{statistics.mean(s['tokens_generated']):,.0f}",
            f"{s['scoring_completions']:,}" if s["scoring_completions"] else "-",
        ]
        rows.append(f"| {arm} | " + " | ".join(cells) + " |")
    # with no baseline finished yet the reference columns name none (every cell of theirs is "-" or "n/a")
    area_ref = area_ref or "a baseline"
    completions_ref, zero_ref = chosen.get("completions", "a baseline"), chosen.get("zero_spread", "a baseline")
    target_name = (
        f"completions to {target} (incl. scoring; mean over seeds, a run that never reached it at its budget)"
        if target is not None
        else "completions to target"
    )
    header = (
        f"| arm | seeds | final {setting.metric} | hardest level | curve mean (area) | area - {area_ref} (paired, "
        f"95% CI) | final - {area_ref} (paired, 95% CI) | {target_name} | total completions x {completions_ref}'s "
        f"(same seeds; >= where a run of the arm, <= where one of {completions_ref}'s, ? where both never reached "
        "the target) | "
        "all-correct / all-wrong groups, 1st half -> 2nd half | zero-spread cut vs "
        f"{zero_ref} (paired, 95% CI) | distinct prompts | re-picks of a solved prompt | tokens generated | "
        "scoring completions |\n|" + "---|" * 15
    )
    return header + "\n" + "\n".join(rows), summary


def goal_report(summary: dict, arms: tuple[str, ...], goal: dict) -> str:
    """Whether each of ``arms`` meets ``goal`` (``completions_ratio``: at most that many times the reference's
    total completions to the target, every run of the arm reaching it; the paired area gain's 95% interval above
    zero; ``zero_spread_cut``: at least that many fewer zero-spread groups, as a mean) over at least
    ``goal["seeds"]`` paired seeds: one line per arm, every criterion with its figure."""
    lines = []
    for arm in arms:
        s = summary["arms"].get(arm)
        if s is None:
            continue
        ratio = s.get("completions_ratio_to_reference")
        area = t_interval(s["area_minus_reference"])
        cuts = s.get("zero_spread_cut_vs_reference") or []
        checks = [
            (
                ratio is not None and ratio["bound"] in ("", "<=") and ratio["ratio"] <= goal["completions_ratio"],
                "completions "
                + (f"{ratio['bound']}{ratio['ratio']:.2f}x" if ratio else "n/a")
                + f" (<= {goal['completions_ratio']}x)",
            ),
            (
                area is not None and area[1] > 0,
                "area gain " + (f"{area[0]:+.3f} [{area[1]:+.3f}, {area[2]:+.3f}]" if area else "n/a") + " (above 0)",
            ),
            (
                bool(cuts) and statistics.mean(cuts) >= goal["zero_spread_cut"],
                f"zero-spread cut {statistics.mean(cuts):+.2f}" if cuts else "zero-spread cut n/a",
            ),
        ]
        seeds = len(s["paired_seeds"])
        met = all(ok for ok, _ in checks) and seeds >= goal["seeds"]
        figures = "; ".join(f"{text}: {'yes' if ok else 'no'}" for ok, text in checks)
        cost = ""
        if ratio and s["scoring_completions"]:
            cost = scoring_share(s, ratio, goal["completions_ratio"], summary["references"]["completions"])
        lines.append(
            f"- {arm} ({seeds} paired seed{'s' if seeds != 1 else ''}, {goal['seeds']} wanted): {figures}. "
            f"Goal {'met' if met else 'not met'}.{cost}"
        )
    return "\n".join(lines)


def scoring_share(arm: dict, ratio: dict, most: float, reference: str) -> str:
    """What the arm's column costs against the goal's budget, ``most`` times the ``reference`` baseline's total
    completions to the target on the same seeds: the share the column's scoring takes, and what it leaves a seed
    for training (in completions and steps). Where a reference run never reached the target, its total is a lower
    bound: the budget is at least this, so the share is at most and what is left at least. Then the arm's training
    alone against the reference, the column left out, bounded as the ratio is: what the arm would need were the
    column free."""
    seeds = len(ratio["seeds"])
    budget = most * ratio["reference_total"]
    scoring = arm["scoring_completions"] * seeds
    low = ratio["bound"] in ("<=", "?")  # a reference run censored: the reference's total is a lower bound
    spent = (
        f" Its column's {arm['scoring_completions']:,} scoring completions a seed take {'<= ' if low else ''}"
        f"{scoring / budget:.0%} of that budget ({most}x {reference}'s {ratio['reference_total']:,.0f} over "
        f"{seeds} seed{'s' if seeds != 1 else ''} = {budget:,.0f})"
    )
    training = ratio["ratio"] - scoring / ratio["reference_total"]
    alone = f" Its training alone, the column left out, took {ratio['bound']}{training:.2f}x {reference}'s."
    if scoring >= budget and not low:
        return spent + ", before its first step." + alone
    left = max(budget - scoring, 0) / seeds
    return (
        f"{spent}, leaving {'>= ' if low else ''}{left:,.0f} completions a seed, "
        f"{left / arm['completions_per_step']:.0f} steps, to reach the target." + alone
    )


TARGET_GRID = 0.05  # targets are rounded down to this, about the held-out curves' move from one scoring to the next


def common_target(runs: list[dict]) -> float | None:
    """The highest multiple of ``TARGET_GRID`` that every run's held-out curve reaches, if above every run's
    step-0 score (None: some run never rose past the others' start, so no target tells the runs apart by speed).
    The pilot fixes the campaign's target with it, before any other arm has run."""
    reached = min(max(c["reward"] for c in r["curve"]) for r in runs)
    target = round(math.floor(reached / TARGET_GRID + 1e-9) * TARGET_GRID, 10)
    return target if target > max(r["curve"][0]["reward"] for r in runs) else None


def pilot_report(results: list[dict], baselines: tuple[str, str], effect: float, target: float | None) -> str:
    """The baselines' paired spread and the seed count it calls for (the campaign's sizing), and the target every
    run of theirs reaches (:func:`common_target`): the one to fix where the report has none (``target``)."""
    a, b = baselines
    first = {r["seed"]: r for r in results if r["arm"] == a}
    second = {r["seed"]: r for r in results if r["arm"] == b}
    seeds = sorted(set(first) & set(second))
    if len(seeds) < 2:
        return ""
    diff = [first[s]["area"] - second[s]["area"] for s in seeds]
    sd = statistics.stdev(diff)
    need = seeds_for_effect(sd, effect)
    finals = {arm: [r["final_reward"] for r in results if r["arm"] == arm] for arm in (a, b)}
    return (
        f"Pilot: area {a} - {b} over {len(seeds)} seeds: {interval_cell(diff)}, paired sd {sd:.4f}; "
        f"{len(seeds)} seeds detect {detectable_effect(sd, len(seeds)):.3f} at 80% power; a minimal detectable "
        f"area effect of {effect} needs {need} seeds. Final {a} {mean_sd(finals[a])}, {b} {mean_sd(finals[b])}."
        f" {target_sentence([first[s] for s in seeds] + [second[s] for s in seeds], target)}"
    )


def target_sentence(runs: list[dict], target: float | None) -> str:
    """The baselines' common target (:func:`common_target`), and the report's own ``target`` where it has one."""
    starts = [r["curve"][0]["reward"] for r in runs]
    common = common_target(runs)
    own = None if target is None else f"; this report's --target is {target:.2f}."
    if common is None:
        return (
            f"No common target: not every baseline run rose above the highest step-0 score ({max(starts):.3f}) by "
            f"a step of {TARGET_GRID}, so completions to a target would not rank the arms" + (own or ".")
        )
    return (
        f"Every baseline run reaches {common:.2f}, the highest multiple of {TARGET_GRID} they all reach (step 0: "
        f"{min(starts):.3f}-{max(starts):.3f})"
        + (own or ": the campaign's --target, fixed before any other arm runs.")
    )


def spread_and_area(results: list[dict], reference: str, resamples: int = 2000) -> str:
    """Whether fewer zero-spread groups went with more held-out area: every run of another arm against
    ``reference`` on its seed, area gain regressed on the zero-spread cut (least squares), the slope's 95% interval
    from resampling whole seeds (a seed's pairs share its reference run; with a handful of seeds that interval is
    rough). An association across the campaign's runs, not an experiment: a run that learns faster also changes
    which of its groups come out alike."""
    recorded = [r for r in results if "zero_spread_first" in r]  # lines from before zero-spread was recorded: out
    ref = {r["seed"]: r for r in recorded if r["arm"] == reference}
    pairs = [
        (r["seed"], zero_spread(ref[r["seed"]]) - zero_spread(r), r["area"] - ref[r["seed"]]["area"])
        for r in recorded
        if r["arm"] != reference and r["seed"] in ref
    ]
    seeds = sorted({seed for seed, _, _ in pairs})
    if len(seeds) < 2 or len(pairs) < 3:
        return ""

    def slope(chosen) -> float | None:
        x, y = np.array([p[1] for p in chosen]), np.array([p[2] for p in chosen])
        return float(np.polyfit(x, y, 1)[0]) if np.ptp(x) > 0 else None

    by_seed = {seed: [p for p in pairs if p[0] == seed] for seed in seeds}
    rng = np.random.default_rng(0)
    draws = [slope([p for s in rng.choice(seeds, len(seeds)) for p in by_seed[s]]) for _ in range(resamples)]
    low, high = np.percentile([d for d in draws if d is not None], [2.5, 97.5])
    fitted = slope(pairs)
    if fitted is None:
        return ""
    r = np.corrcoef([p[1] for p in pairs], [p[2] for p in pairs])[0, 1]
    return (
        f"Zero-spread groups and area: over {len(pairs)} runs on {len(seeds)} seeds, each against {reference} on "
        f"its seed, area gain = {fitted:+.3f} [{low:+.3f}, {high:+.3f}] x the zero-spread cut (95%, seeds "
        f"resampled; r = {r:.2f}): a cut of 10 points went with {0.1 * fitted:+.3f} area. An association across "
        "runs, not an experiment."
    )


def level_table(results: list[dict], arms: tuple[str, ...]) -> str:
    """Held-out score by level at each evaluation step, mean over the seeds scored at that step (settings whose
    scores have levels)."""
    keys = sorted(k for k in results[0]["curve"][0] if k.startswith("level"))
    if not keys:
        return ""
    lines = ["| arm | step | " + " | ".join(keys) + " | all |", "|---|---|" + "---|" * (len(keys) + 1)]
    for arm in arms:
        by_step: dict[int, list[dict]] = {}
        for run in (r for r in results if r["arm"] == arm):
            for point in run["curve"]:
                by_step.setdefault(point["step"], []).append(point)
        for step, points in sorted(by_step.items()):
            values = [np.mean([p[k] for p in points]) for k in keys + ["reward"]]
            lines.append(f"| {arm} | {step} | " + " | ".join(f"{v:.3f}" for v in values) + " |")
    return "\n".join(lines)


# Every run line written before lines recorded their curriculum's update delay ran with the trainer's default in
# this benchmark's configuration (no dataloader workers, one accumulation step): 2 steps (``update_delay_steps``).
RECORDED_BEFORE_DELAY_STEPS = 2


def solved_repick_causes(groups: list[list[dict]], pending_steps: int, top: float = 1.0) -> dict:
    """Why a run drew again a prompt whose previous group was all correct, from its recorded groups (one reward
    call a step): each cause as a share of all draws, the causes summing to the share of solved re-picks.

    - ``pending``: drawn again fewer than ``pending_steps`` steps later (the update delay: a draw at step t sees
      the groups of steps <= t - delay), before that group's rewards reached the curriculum;
    - ``after_mixed``: later, and an earlier group of the prompt had spread or was all wrong (its belief still
      holds that evidence);
    - ``solved_only``: later, and every earlier group of the prompt was all correct;

    and ``again``: the share of those re-picks whose group was all correct once more."""
    history: dict[int, list[tuple[int, list[float]]]] = {}
    causes = {"pending": 0, "after_mixed": 0, "solved_only": 0}
    draws = again = 0
    for step, call in enumerate(groups):
        for group in call:
            earlier = history.setdefault(group["row"], [])
            if earlier and min(earlier[-1][1]) >= top:
                if step - earlier[-1][0] < pending_steps:
                    causes["pending"] += 1
                elif any(min(r) < top for _, r in earlier):
                    causes["after_mixed"] += 1
                else:
                    causes["solved_only"] += 1
                again += min(group["rewards"]) >= top
            earlier.append((step, group["rewards"]))
            draws += 1
    repicks = sum(causes.values())
    return {**{k: v / max(draws, 1) for k, v in causes.items()}, "again": again / repicks if repicks else None}


def repick_table(results: list[dict], arms: tuple[str, ...]) -> str:
    """``solved_repick_causes`` per arm, mean over its seeds (runs with recorded groups)."""
    lines = [
        "| arm | seeds | re-picks of a solved prompt | before its last group was in | after an earlier mixed or "
        "wrong group | solved every time before | all correct again |",
        "|---|---|---|---|---|---|---|",
    ]
    for arm in arms:
        runs = [r for r in results if r["arm"] == arm and r.get("groups")]
        if not runs:
            continue
        causes = [
            solved_repick_causes(r["groups"], r.get("update_delay_steps", RECORDED_BEFORE_DELAY_STEPS)) for r in runs
        ]
        shares = [np.mean([c[k] for c in causes]) for k in ("pending", "after_mixed", "solved_only")]
        again = [c["again"] for c in causes if c["again"] is not None]
        cells = [f"{sum(shares):.2f}", *(f"{v:.2f}" for v in shares), f"{np.mean(again):.2f}" if again else "-"]
        lines.append(f"| {arm} | {len(runs)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) if len(lines) > 2 else ""


def draws_by_level(groups: list[list[dict]], levels: np.ndarray, count: int | None = None) -> list[dict]:
    """Where a run's draws went, per half of its steps (one reward call a step): per pool level (``count`` of
    them, default the pool's), the share of the half's groups drawn from it (``drawn``), and of those groups the
    share whose rewards had spread (``spread``) and their mean reward (``reward``; None where none was drawn)."""
    halves = (groups[: len(groups) // 2], groups[len(groups) // 2 :])
    count = int(levels.max()) + 1 if count is None else count
    out = []
    for half in halves:
        drawn, spread, reward = np.zeros(count), np.zeros(count), np.zeros(count)
        for call in half:
            for group in call:
                level, mean = levels[group["row"]], float(np.mean(group["rewards"]))
                drawn[level] += 1
                spread[level] += min(group["rewards"]) < max(group["rewards"])
                reward[level] += mean
        seen = drawn > 0
        out.append(
            {
                "drawn": drawn / max(drawn.sum(), 1),
                "spread": [spread[i] / drawn[i] if seen[i] else None for i in range(count)],
                "reward": [reward[i] / drawn[i] if seen[i] else None for i in range(count)],
            }
        )
    return out


def draws_by_level_table(results: list[dict], arms: tuple[str, ...], pool_levels) -> str:
    """``draws_by_level`` per arm and half, mean over its seeds (a level's spread and reward over the seeds that
    drew it); ``pool_levels(seed)``: each pool row's level, in the recorded rows' order."""
    levels = {seed: pool_levels(seed) for seed in sorted({r["seed"] for r in results if r.get("groups")})}
    if not levels:
        return ""
    count = max(int(v.max()) for v in levels.values()) + 1
    names = " / ".join(str(i) for i in range(count))
    lines = [
        f"| arm | seeds | half | groups drawn from level {names} | of those, with reward spread | their mean reward |",
        "|---|---|---|---|---|---|",
    ]

    def cells(values) -> str:
        return " / ".join("-" if v is None else f"{v:.2f}" for v in values)

    def mean_over(runs, key, half):  # per level, over the runs that drew it
        per_level = ([v for v in vs if v is not None] for vs in zip(*(run[half][key] for run in runs)))
        return [np.mean(values) if values else None for values in per_level]

    for arm in arms:
        runs = [
            draws_by_level(r["groups"], levels[r["seed"]], count)
            for r in results
            if r["arm"] == arm and r.get("groups")
        ]
        for half, name in enumerate(("1st", "2nd")):
            if runs:
                drawn = np.mean([run[half]["drawn"] for run in runs], axis=0)
                lines.append(
                    f"| {arm} | {len(runs)} | {name} | {cells(drawn)} | {cells(mean_over(runs, 'spread', half))} | "
                    f"{cells(mean_over(runs, 'reward', half))} |"
                )
    return "\n".join(lines) if len(lines) > 2 else ""


def plot(results: list[dict], arms: tuple[str, ...], metric: str, out_png: Path) -> None:
    """Mean held-out score (± sd over seeds) against completions generated, one line per arm."""
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for arm in arms:
        runs = [r for r in results if r["arm"] == arm]
        if not runs:
            continue
        # what the user paid: training completions plus the column's scoring, for the arms that read it
        completions = [
            c["step"] * runs[0]["completions_per_step"] + runs[0]["scoring_completions"] for c in runs[0]["curve"]
        ]
        values = np.array([[c["reward"] for c in r["curve"]] for r in runs])
        mean, sd = values.mean(0), values.std(0)
        ax.plot(completions, mean, label=arm, lw=1.8)
        ax.fill_between(completions, mean - sd, mean + sd, alpha=0.12)
    ax.set(
        xlabel="completions generated (training + the column's scoring)",
        ylabel=metric,
        title=f"{metric} vs completions (mean ± sd over seeds)",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out_png)
