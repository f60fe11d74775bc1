"""Do the model-aware curricula select well? The project's samplers and belief fed simulated rewards, no model.

Each drawn prompt gets ``G`` Bernoulli(q_i(t)) completions, observed by the belief with the trainer's delay, so a
draw sees what training would have seen. Two scenarios:

- ``moving`` (the model learns while it trains): five levels of prompts; level 0 solved from the start, levels 1-3
  learnt one after another (each prompt's pass rate rises along a logistic around its level's step, with its own
  start, end and timing), level 4 never. The difficulty column is what a user gets: each prompt's pass rate over
  ``--column-samples`` samples at step 0 (``trl-curriculum score --method pass-rate``), counted as that many
  observations. Sizes: ``small`` (200 prompts, 100 steps of 4 prompts: the real-model benchmark's shape, each
  prompt drawn about twice) and ``large`` (2,000 prompts, 300 steps of 8). A third run adds what the untrained
  real model did (the first real-model benchmark): it learns to state an answer at all within its first 10
  steps, on every level at once, so a column scored at step 0 (over 8 samples) underrates every prompt.
- ``static`` (a pool that does not move): a third never solved, a third always, a third sometimes
  (q ~ U(0.2, 0.8)); a flat column (it says nothing), each prompt drawn about 3 times.

Reported per arm, over ``--seeds`` seeds (mean ± s.e.): the mean q(1 - q) of the prompts drawn in the second half
(q at the step they were drawn: the reward variance of a trained group, GRPO's signal), against uniform's and an
oracle's (the k prompts of largest true q(1 - q) at every step); zero-spread groups (all completions equal); the
share of draws that re-picked a prompt whose previous group was all correct; distinct prompts drawn. Arms:
``uniform``, ``oracle``, learnability and Thompson with the trainer's defaults, with and without the column, and
with the previous rule (no fading in steps, no peers, the column at full weight forever, per-visit decay 0.8,
learnability's sharpness 3); ``--grid`` adds the settings the defaults were chosen from (half-lives, peer
strength, bandwidth, decay, sharpness), each varied alone around the defaults.

    python benchmarks/selection_simulation.py [--seeds 20] [--grid]
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from trl_curriculum import CurriculumGRPOConfig
from trl_curriculum.belief import PassRateBelief
from trl_curriculum.config import default_belief_settings
from trl_curriculum.layout import ChunkLayout
from trl_curriculum.model_aware import LearnabilitySampler, ThompsonSampler
from trl_curriculum.samplers import UniformSampler

GROUP = 8
DELAY = 2  # the trainer's default curriculum_update_delay_steps
SIZES = {"small": (40, 100, 4), "large": (400, 300, 8)}  # prompts per level, steps, prompts per step
# the previous rule, expressed in today's settings: nothing fades with the steps, no peers, per-visit decay 0.8,
# learnability's sharpness 3
PREVIOUS_RULE = {"half_life_steps": None, "column_half_life_steps": None, "peer_strength": 0.0, "decay": 0.8}
PREVIOUS_SHARPNESS = 3.0


_CONFIG = {f.name: f.default for f in dataclasses.fields(CurriculumGRPOConfig)}


def defaults(kind: str) -> dict:
    """The trainer's default belief and draw settings for a curriculum (what a user gets without a flag)."""
    return {
        "belief": default_belief_settings(kind),
        "sampler": {"sharpness": _CONFIG["curriculum_learnability_sharpness"]} if kind == "learnability" else {},
    }


@dataclasses.dataclass
class Scenario:
    """A pool's true pass rates over the run, and the column a user would score at step 0."""

    steps: int
    prompts_per_step: int
    column: np.ndarray | None  # difficulty on [0, 1] (1 - pass rate over the samples), None: no column
    column_samples: int
    start: np.ndarray
    end: np.ndarray
    when: np.ndarray  # the step each prompt's pass rate crosses halfway (inf: never moves)
    width: float
    answer_mode: float | None = None  # the step by which the model has learnt to state an answer at all (None: it has)

    def q(self, step: int) -> np.ndarray:
        rise = 1.0 / (1.0 + np.exp(-(step - self.when) / self.width))
        q = self.start + (self.end - self.start) * rise
        if self.answer_mode is not None:  # states a result in 15% of completions at first, nearly all after
            q = q * (0.15 + 0.85 / (1.0 + math.exp(-(step - self.answer_mode / 2) / (self.answer_mode / 8))))
        return q

    @property
    def rows(self) -> int:
        return self.start.size


def moving(seed: int, size: str = "small", column_samples: int = 4, answer_mode: float | None = None) -> Scenario:
    """Levels learnt one after another; ``answer_mode``: also the answer format learnt on every level at once in
    the first steps (the untrained real model's dynamics), so a step-0 column underrates every prompt."""
    per_level, steps, k = SIZES[size]
    rng = np.random.default_rng([seed, 1])
    # (start, end, when as a share of the run) per level: solved, learnt early / midway / late, never
    levels = [(0.92, 0.97, None), (0.35, 0.95, 0.15), (0.12, 0.9, 0.4), (0.03, 0.85, 0.65), (0.005, 0.01, None)]
    start, end, when = [], [], []
    for mean_start, mean_end, share in levels:
        start.append(rng.beta(20 * mean_start + 0.5, 20 * (1 - mean_start) + 0.5, per_level))
        end.append(rng.beta(20 * mean_end + 0.5, 20 * (1 - mean_end) + 0.5, per_level))
        timing = math.inf if share is None else share * steps
        when.append(np.full(per_level, timing) + rng.normal(0, 0.1 * steps, per_level))
    start, end, when = np.concatenate(start), np.concatenate(end), np.concatenate(when)
    order = rng.permutation(start.size)
    start, end, when = start[order], end[order], when[order]
    # a level rises over about half the run (the real model's levels did: README, the first real-model benchmark)
    scenario = Scenario(steps, k, None, column_samples, start, end, when, 0.1 * steps, answer_mode)
    scored = rng.binomial(column_samples, scenario.q(0)) / column_samples
    scenario.column = 1.0 - scored
    return scenario


def static(seed: int) -> Scenario:
    rng = np.random.default_rng(seed)
    per_kind = 100
    q = np.concatenate([np.zeros(per_kind), np.ones(per_kind), rng.uniform(0.2, 0.8, per_kind)])
    steps = math.ceil(3 * q.size / 8)
    return Scenario(steps, 8, np.full(q.size, 0.5), 1, q, q, np.full(q.size, math.inf), 1.0)


def sampler(kind: str, scenario: Scenario, seed: int, column: bool, sharpness: float | None = None, **belief):
    """A sampler as the trainer builds it with its defaults; ``belief`` (and ``sharpness``) override them."""
    layout = ChunkLayout(scenario.rows, scenario.prompts_per_step, GROUP, 1, 1)
    common = {"seed": seed, "update_delay_steps": DELAY, "difficulty_scale": "raw", "total_steps": scenario.steps}
    difficulty = scenario.column if column else None
    if kind == "uniform":
        return UniformSampler(layout, difficulty, **common)
    chosen = defaults(kind)
    settings = {**chosen["belief"], "prior_strength": float(scenario.column_samples), **belief}
    extra = {**chosen["sampler"], **({} if sharpness is None else {"sharpness": sharpness})}
    cls = LearnabilitySampler if kind == "learnability" else ThompsonSampler
    return cls(layout, difficulty, belief=PassRateBelief(scenario.rows, **settings), **common, **extra)


def simulate(make, scenario: Scenario, seed: int) -> dict:
    """One run: the second half's mean q(1 - q), zero-spread groups, re-picks of solved prompts, distinct."""
    rng = np.random.default_rng([seed, 7])
    draw_sampler = make() if make is not None else None
    k = scenario.prompts_per_step
    last_all_correct = np.zeros(scenario.rows, dtype=bool)
    seen = np.zeros(scenario.rows, dtype=bool)
    signal, zero, repicked = [], [], []
    for step in range(scenario.steps):
        q = scenario.q(step)
        if draw_sampler is None:  # the oracle: the k prompts of largest true q(1 - q), ties broken at random
            keys = q * (1 - q) + 1e-9 * rng.random(q.size)
            indices = np.argsort(-keys)[:k]
        else:
            epoch, chunk = divmod(step, draw_sampler.layout.chunks_per_epoch)
            indices = draw_sampler.chunk_draw(epoch, chunk).indices
        wins = rng.binomial(GROUP, q[indices]).astype(float)
        repicked.extend(last_all_correct[indices] & seen[indices])
        seen[indices] = True
        last_all_correct[indices] = wins == GROUP
        zero.extend((wins == 0) | (wins == GROUP))
        belief = getattr(draw_sampler, "belief", None)
        if belief is not None:
            belief.observe(step, step, indices, wins, np.full(indices.size, float(GROUP)))
            belief.fold(step - DELAY)
        if step >= scenario.steps // 2:
            signal.extend(q[indices] * (1 - q[indices]))
    return {
        "signal": float(np.mean(signal)),
        "zero_spread": float(np.mean(zero)),
        "repicked_solved": float(np.mean(repicked)),
        "distinct": int(seen.sum()),
    }


def arms(grid: bool) -> dict:
    """name -> (kind, uses the column, settings overriding the defaults)."""
    out = {"uniform": ("uniform", False, {}), "oracle": ("oracle", False, {})}
    for kind in ("learnability", "thompson"):
        previous = {**PREVIOUS_RULE, **({"sharpness": PREVIOUS_SHARPNESS} if kind == "learnability" else {})}
        out[kind] = (kind, True, {})
        out[f"{kind}-no-column"] = (kind, False, {})
        out[f"{kind}-previous-rule"] = (kind, True, previous)
    if grid:
        for kind in ("learnability", "thompson"):
            for half_life in (None, 16.0, 32.0, 128.0):
                out[f"{kind} half-life {half_life}"] = (kind, True, {"half_life_steps": half_life})
            for half_life in (None, 4.0, 16.0, 64.0):
                out[f"{kind} column half-life {half_life}"] = (kind, True, {"column_half_life_steps": half_life})
            for peers in (0.0, 2.0, 8.0, 32.0):
                out[f"{kind} peers {peers}"] = (kind, True, {"peer_strength": peers})
            for bandwidth in (0.0, 0.1, 0.2):
                out[f"{kind} bandwidth {bandwidth}"] = (kind, True, {"peer_bandwidth": bandwidth})
            for decay in (1.0, 0.8, 0.25):  # 1: the default before 0.5
                out[f"{kind} decay {decay}"] = (kind, True, {"decay": decay})
        for sharpness in (3.0, 12.0):
            out[f"learnability sharpness {sharpness}"] = ("learnability", True, {"sharpness": sharpness})
    return out


def run(scenario_of, seeds: int, grid: bool, only=None) -> dict:
    results = {}
    for name, (kind, column, settings) in arms(grid).items():
        if only is not None and name not in only:
            continue
        rows = []
        for seed in range(seeds):
            scenario = scenario_of(seed)
            make = None if kind == "oracle" else (lambda: sampler(kind, scenario, seed, column, **settings))
            rows.append(simulate(make, scenario, seed))
        results[name] = {key: np.array([r[key] for r in rows], dtype=float) for key in rows[0]}
    return results


def report(title: str, results: dict) -> None:
    base, best = results["uniform"]["signal"].mean(), results["oracle"]["signal"].mean()
    print(f"\n{title}")
    print(
        f"{'arm':>34} {'q(1-q), 2nd half':>17} {'x uniform':>9} {'x oracle':>8} {'zero-spread':>11} "
        f"{'re-picks solved':>15} {'distinct':>8}"
    )
    for name, values in results.items():
        signal = values["signal"]
        se = signal.std(ddof=1) / math.sqrt(signal.size) if signal.size > 1 else 0.0
        print(
            f"{name:>34} {signal.mean():>9.4f} ± {se:.4f} {signal.mean() / base:>9.2f} {signal.mean() / best:>8.2f} "
            f"{values['zero_spread'].mean():>11.3f} {values['repicked_solved'].mean():>15.3f} "
            f"{values['distinct'].mean():>8.1f}"
        )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--grid", action="store_true", help="also the settings the defaults were chosen from")
    parser.add_argument("--column-samples", type=int, default=4, help="moving: samples behind the step-0 column")
    parser.add_argument("--sizes", nargs="+", default=list(SIZES), choices=list(SIZES))
    args = parser.parse_args()
    for kind in ("learnability", "thompson"):
        print(f"{kind} defaults: {defaults(kind)}")
    print(f"{GROUP} completions per group, delay {DELAY}, {args.seeds} seeds")
    for size in args.sizes:
        per_level, steps, k = SIZES[size]
        results = run(lambda seed: moving(seed, size, args.column_samples), args.seeds, args.grid)
        report(
            f"moving, {size}: {5 * per_level} prompts, {steps} steps x {k}, column over {args.column_samples} "
            "samples at step 0",
            results,
        )
    results = run(lambda seed: moving(seed, "small", 8, answer_mode=10.0), args.seeds, args.grid)
    report(
        "moving with the answer mode learnt in the first 10 steps (the untrained real model), small, column over "
        "8 samples at step 0",
        results,
    )
    static_arms = {"uniform", "oracle", "learnability", "thompson"}
    results = run(static, args.seeds, grid=False, only=static_arms | {f"{k}-previous-rule" for k in static_arms})
    report("static: never / always / sometimes solved thirds, flat column", results)


if __name__ == "__main__":
    main()
