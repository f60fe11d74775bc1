"""Does the learnability curriculum select? A simulated pool, the real samplers and posterior, no model.

A third of the prompts is never solved, a third always, a third sometimes (pass rate q ~ U(0.2, 0.8)). Each
chunk draws 8 prompts; each drawn prompt gets 4 Bernoulli(q) completions, which the pass-rate posterior
observes (decay 0.8, the default) one step later, as training would. The run lasts long enough for every prompt
to be seen about 3 times under uniform sampling. The difficulty column is flat (every row the same value) or
absent: it carries no information, so whatever selection happens comes from the observed outcomes.

Reported per arm, over ``--seeds`` seeds: the mean q (1 - q) of the prompts drawn in the run's second half (the
expected reward variance of a trained group: GRPO's signal) and the share of them from the sometimes-solved
third. Arms: uniform; learnability as it is now (P ∝ P(spread)^3 + floor under Jeffreys' prior); learnability as
it was before (P ∝ p(1 - p) + floor of the posterior mean; a flat column read as Beta(2, 2), none as Beta(1, 1));
Thompson.

    python benchmarks/learnability_selection.py [--seeds 20]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from trl_curriculum.layout import ChunkLayout
from trl_curriculum.online import PassRatePosterior
from trl_curriculum.samplers import LearnabilitySampler, ThompsonSampler, UniformSampler

ROWS_PER_KIND, PROMPTS_PER_CHUNK, GROUP, VISITS = 100, 8, 4, 3


class FlatBetaTwoPosterior(PassRatePosterior):
    """The prior before this change: Beta(1 + n0 p0, 1 + n0 (1 - p0)) (a flat column read as p0 = 0.5), and
    Beta(1, 1) without a column."""

    def prior(self, difficulty):
        if difficulty is None:
            return np.ones(self.num_rows), np.ones(self.num_rows)
        p0 = 1.0 - np.asarray(difficulty, dtype=np.float64)
        return 1.0 + self.prior_strength * p0, 1.0 + self.prior_strength * (1.0 - p0)


class MeanLearnabilitySampler(LearnabilitySampler):
    """The weight before this change: p (1 - p) + floor, p the posterior mean."""

    def weight(self, alpha, beta):
        p = alpha / (alpha + beta)
        return p * (1.0 - p) + self.floor


def pool(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.concatenate([np.zeros(ROWS_PER_KIND), np.ones(ROWS_PER_KIND), rng.uniform(0.2, 0.8, ROWS_PER_KIND)])


def simulate(make_sampler, seed: int, column: str) -> tuple[float, float]:
    """``(mean q (1 - q), share from the sometimes-solved third)`` of the second half's drawn prompts."""
    q = pool(seed)
    rows = q.size
    layout = ChunkLayout(rows, PROMPTS_PER_CHUNK, GROUP, 1, 1)
    steps = math.ceil(VISITS * rows / PROMPTS_PER_CHUNK)
    difficulty = None if column == "absent" else np.full(rows, 0.5)
    sampler = make_sampler(layout, difficulty, steps)
    rng = np.random.default_rng([seed, 7])
    drawn = []
    for step in range(steps):
        epoch, chunk = divmod(step, layout.chunks_per_epoch)
        draw = sampler.chunk_draw(epoch, chunk)
        posterior = getattr(sampler, "posterior", None)
        if posterior is not None:
            wins = rng.binomial(GROUP, q[draw.indices]).astype(float)
            posterior.observe(step, step, draw.indices, wins, np.full(draw.indices.size, float(GROUP)))
            posterior.fold(step - sampler.update_delay_steps)
        if step >= steps // 2:
            drawn.append(draw.indices)
    picked = np.concatenate(drawn)
    return float(np.mean(q[picked] * (1 - q[picked]))), float(np.mean(picked >= 2 * ROWS_PER_KIND))


def arms(seed: int) -> dict:
    common = {"seed": seed, "update_delay_steps": 1, "difficulty_scale": "rank"}

    def model_aware(cls, posterior_cls=PassRatePosterior, **extra):
        return lambda layout, difficulty, steps: cls(
            layout,
            difficulty,
            posterior=posterior_cls(layout.num_rows, prior_strength=2.0, decay=0.8),
            total_steps=steps,
            **common,
            **extra,
        )

    return {
        "uniform": lambda layout, difficulty, steps: UniformSampler(layout, difficulty, total_steps=steps, **common),
        "learnability (now)": model_aware(LearnabilitySampler),
        "learnability (before: p(1-p) of the mean)": model_aware(MeanLearnabilitySampler, FlatBetaTwoPosterior),
        "thompson": model_aware(ThompsonSampler),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args()
    print(
        f"{3 * ROWS_PER_KIND} prompts (never / always / sometimes solved), {PROMPTS_PER_CHUNK} per chunk, "
        f"{GROUP} completions each, ~{VISITS} visits per prompt, decay 0.8, {args.seeds} seeds"
    )
    print(f"{'column':>7} {'arm':>46} {'mean q(1-q)':>16} {'x uniform':>9} {'sometimes-solved share':>23}")
    for column in ("flat", "absent"):
        results = {}
        for name in arms(0):
            values = np.array([simulate(arms(seed)[name], seed, column) for seed in range(args.seeds)])
            results[name] = values
        base = results["uniform"][:, 0].mean()
        for name, values in results.items():
            mean, se = values[:, 0].mean(), values[:, 0].std(ddof=1) / math.sqrt(len(values))
            print(f"{column:>7} {name:>46} {mean:>9.3f} ± {se:.3f} {mean / base:>9.2f} {values[:, 1].mean():>23.2f}")


if __name__ == "__main__":
    main()
