"""Per-chunk draw time of the curriculum samplers against TRL's RepeatSampler, at N = 1e3, 1e5, 1e6 rows.

A chunk is one generation batch of unique prompts (here 8, each repeated 4 times). RepeatSampler pays one
``randperm(N)`` per epoch and then slices it, so its per-chunk cost is that permutation amortised over the
epoch's chunks plus the slicing; ours draw each chunk on its own. Prints milliseconds and ratios measured in
this process (the machine is noisy: compare ratios, not absolute times across runs).

    python benchmarks/sampler_draw.py [--chunks 200]

The model-aware samplers (learnability, thompson) are timed per chunk as training runs them: the draw plus the
belief's update of the chunk before (observe one chunk's outcomes, fold what no draw needs apart), after
``--history`` chunks of observations (the rows with evidence are what their cost grows with; the rest of the
dataset shares its group's belief), with the trainer's default belief (evidence fading with the steps, peers
pooled by column level), on a pass-rate difficulty column (1 - k/8) and on a continuous one (``cont.``: as many
groups as the belief has levels); ``no fade`` rows keep every observation (``curriculum_half_life_steps None``),
so the rows with evidence grow with the run. ``thomp. 0/1 col.`` and ``thomp. learnt`` time Thompson's draw alone
on pools whose free rows all lie far from the target (``piled_ms``), with the pass rates it samples per chunk.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from trl.trainer.utils import RepeatSampler

from trl_curriculum import (
    ChunkLayout,
    GaussianCurriculumSampler,
    NaiveCurriculumSampler,
    UniformSampler,
)
from trl_curriculum.belief import PassRateBelief
from trl_curriculum.beta import Window
from trl_curriculum.config import default_belief_settings
from trl_curriculum.model_aware import LearnabilitySampler, ThompsonSampler

UNIQUE, GENERATIONS = 8, 4


def per_chunk_ms(iterator, chunks: int) -> float:
    per_chunk = UNIQUE * GENERATIONS
    start = time.perf_counter()
    for _ in range(chunks * per_chunk):
        next(iterator)
    return (time.perf_counter() - start) / chunks * 1e3


def model_aware_ms(
    cls, layout, difficulty, total, history: int, chunks: int, delay: int = 2, **belief
) -> tuple[float, int]:
    """``(ms per chunk: draw + the update of an observation, rows with evidence)`` after ``history`` chunks."""
    rng = np.random.default_rng(1)
    sampler = cls(
        layout,
        difficulty,
        belief=PassRateBelief(
            layout.num_rows, prior_strength=8.0, **{**default_belief_settings(cls.strategy), **belief}
        ),
        difficulty_scale="raw",
        total_steps=total,
        update_delay_steps=delay,
    )

    def one(chunk):
        draw = sampler.chunk_draw(0, chunk)
        successes = rng.binomial(GENERATIONS, 0.5, size=draw.indices.size).astype(float)
        sampler.belief.observe(chunk, chunk, draw.indices, successes, np.full(draw.indices.size, GENERATIONS))
        sampler.belief.fold(chunk - delay)

    for chunk in range(history):
        one(chunk)
    start = time.perf_counter()
    for chunk in range(history, history + chunks):
        one(chunk)
    return (time.perf_counter() - start) / chunks * 1e3, int(sampler.belief.rows.size)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chunks", type=int, default=200, help="chunks timed per sampler")
    parser.add_argument("--history", type=int, default=2000, help="chunks observed before the model-aware timing")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(f"{'rows':>9} {'sampler':>13} {'ms/chunk':>9} {'x RepeatSampler':>16} {'setup ms':>9}")
    for rows in (1_000, 100_000, 1_000_000):
        # attention-based scores cluster near 1: the realistic case for the 'rank' default
        difficulty = 1.0 - rng.beta(1.0, 60.0, size=rows)
        layout = ChunkLayout(rows, UNIQUE, GENERATIONS, 1, 1)
        chunks = min(args.chunks, layout.chunks_per_epoch - 1)
        total = layout.chunks_per_epoch

        # Amortise RepeatSampler's permutation over a whole epoch, as training does.
        start = time.perf_counter()
        reference = RepeatSampler(
            list(range(rows)) if rows <= 1000 else range(rows), GENERATIONS, batch_size=UNIQUE, seed=0
        )
        stream = iter(reference)
        first = time.perf_counter()
        next(stream)
        permutation_ms = (time.perf_counter() - first) * 1e3
        base_ms = per_chunk_ms(stream, chunks) + permutation_ms / total
        print(f"{rows:>9} {'repeat':>13} {base_ms:>9.4f} {1.0:>16.2f} {(first - start) * 1e3:>9.1f}")

        factories = {
            "uniform": lambda: UniformSampler(layout, difficulty, total_steps=total),
            "naive": lambda: NaiveCurriculumSampler(layout, difficulty, total_steps=total),
            "gaussian": lambda: GaussianCurriculumSampler(layout, difficulty, total_steps=total),
        }
        for name, factory in factories.items():
            # setup: validation, scaling and the sorted index (built at the first draw), once per run
            start = time.perf_counter()
            stream = iter(factory())
            next(stream)
            setup_ms = (time.perf_counter() - start) * 1e3
            ms = per_chunk_ms(stream, chunks)
            print(f"{rows:>9} {name:>13} {ms:>9.4f} {ms / base_ms:>16.2f} {setup_ms:>9.1f}")
        stream = iter(GaussianCurriculumSampler(layout, difficulty, total_steps=total, sigma=0.01))
        next(stream)
        narrow = per_chunk_ms(stream, chunks)
        print(f"{rows:>9} {'gauss s=.01':>13} {narrow:>9.4f} {narrow / base_ms:>16.2f}")
        # a pass-rate column (9 levels: 9 prior groups), and a continuous one (the prior's 64 levels: 65 groups)
        columns = {"": 1.0 - rng.integers(0, 9, size=rows) / 8.0, " cont.": rng.random(rows)}
        variants = [(suffix, column, {}) for suffix, column in columns.items()]
        variants.append((" no fade", columns[""], {"half_life_steps": None}))
        for suffix, column, belief in variants:
            for name, cls in (("learnabil.", LearnabilitySampler), ("thompson", ThompsonSampler)):
                history = min(args.history, total - chunks - 1)
                ms, observed = model_aware_ms(cls, layout, column, total, history, chunks, **belief)
                label = (name[:5] + suffix) if suffix else name
                print(
                    f"{rows:>9} {label:>13} {ms:>9.4f} {ms / base_ms:>16.2f}   "
                    f"(+ update; {observed} rows with evidence)"
                )
        for pool, (ms, sampled) in (piled_ms(layout, min(chunks, 20)) if rows > 1 << 16 else {}).items():
            print(
                f"{rows:>9} {'thomp. ' + pool:>13} {ms:>9.4f} {ms / base_ms:>16.2f}   ({sampled} pass rates sampled)"
            )


def piled_ms(layout, chunks: int) -> dict[str, tuple[float, int]]:
    """Thompson's sparse draw (datasets above 65,536 rows) where every free row lies far from the target, each
    pool's belief held fixed:
    ``{pool: (ms per chunk, pass rates sampled per chunk)}``. ``0/1 col.``: a column of 0s and 1s worth 100
    observations, at step 0; ``learnt``: no column, every hundredth row observed 8 of 8 (its peers put the unseen
    rows at a pass rate of ~1). The window search once stopped with every row still inside in both."""
    rows = layout.num_rows
    sampled = []
    sample = Window.sample
    Window.sample = lambda self, which, *a: sampled.append(which.size) or sample(self, which, *a)
    try:
        out = {}
        for pool in ("0/1 col.", "learnt"):
            column, strength = (np.arange(rows) % 2.0, 100.0) if pool == "0/1 col." else (None, 0.0)
            belief = PassRateBelief(rows, prior_strength=strength, **default_belief_settings("thompson"))
            sampler = ThompsonSampler(layout, column, belief=belief, difficulty_scale="raw", total_steps=10**6)
            if pool == "learnt":
                seen = np.arange(0, rows, 100)
                belief.observe(0, 0, seen, np.full(seen.size, 8.0), np.full(seen.size, 8.0))
            sampler.chunk_draw(0, 0)  # setup: the groups, the first belief
            sampled.clear()
            start = time.perf_counter()
            for chunk in range(1, chunks + 1):
                sampler.chunk_draw(0, chunk)
            out[pool] = ((time.perf_counter() - start) / chunks * 1e3, sum(sampled) // chunks)
        return out
    finally:
        Window.sample = sample


if __name__ == "__main__":
    main()
