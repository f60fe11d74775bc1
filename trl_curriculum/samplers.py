"""Step-aware curriculum samplers in TRL's ``RepeatSampler`` layout.

Each sampler yields the same stream shape as ``trl.trainer.utils.RepeatSampler`` (see ``layout.py``), so
GRPOTrainer and RLOOTrainer consume it unchanged; what differs is how each chunk's unique prompts are chosen:

- ``GaussianCurriculumSampler`` (SA-GCS): draws the chunk without replacement from
  ``P_i(t) ∝ exp(-(d_i - mu(t))^2 / (2 sigma^2))``, with mu(t) from ``schedules.py``;
- ``NaiveCurriculumSampler`` (the paper's Naive CL): walks all prompts ranked easy to hard over the run;
- ``UniformSampler`` (the paper's Random baseline): draws the chunk uniformly without replacement;
- ``AdaptiveCurriculumSampler``: the Gaussian whose mean follows the observed reward (``adaptive.py``);
- ``LearnabilitySampler``: draws with ``P_i ∝ p_i (1 - p_i) + floor`` from each prompt's pass-rate posterior;
- ``ThompsonSampler``: Thompson-samples each prompt's pass rate and takes the prompts nearest a target.

The step t of a chunk comes from its position in the stream (``ChunkLayout.step_of_chunk``), never from the
trainer's live step counter, because the dataloader prefetches. Every draw is a pure function of
``(seed, position in the stream)`` and of the curriculum state as of that step (difficulty versions, the
reward tracker, the adaptive mean; all updated identically on every rank and delayed by
``update_delay_steps``): all ranks draw the same indices without communicating, and a resumed run (which
replays the stream from the start of its epoch and skips what was trained) continues it exactly.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from torch.utils.data import Sampler

from .adaptive import AdaptiveMu
from .layout import ChunkLayout
from .observed_posterior import ObservedPosterior
from .online import PassRatePosterior, RewardTracker, blend, spread_probability
from .scales import scale_difficulties, validate_difficulties
from .schedules import gaussian_log_weights, mu_at_step
from .timeline import DifficultyTimeline

# Draws keep this many recent chunks so the trainer can look up what it is training on (prefetch is a few).
_DRAW_CACHE_SIZE = 64
# A prompt whose log-weight is this far below the k-th most likely one is never worth drawing (e^-50 ~ 2e-22).
_NEGLIGIBLE_LOG_WEIGHT = 50.0
# Windows of plausible prompts up to this size are drawn exactly by Gumbel-top-k; larger ones by rejection.
_EXACT_WINDOW_ROWS = 4096
_TARGET_BLOCKS = 2048
_REJECTION_ROUNDS = 64


@dataclass(frozen=True)
class ChunkDraw:
    """What the sampler put into one chunk of the stream.

    Args:
        epoch (`int`): Epoch of the chunk.
        chunk (`int`): Chunk position within the epoch.
        step (`int`): Optimizer step (0-based, whole run) the chunk is generated at.
        indices (`np.ndarray`): The chunk's unique dataset rows, in stream order.
        difficulty (`np.ndarray` or `None`): Their difficulty on the sampler's [0, 1] scale, when known.
        mu (`float` or `None`): The Gaussian mean used for the draw (Gaussian curricula only).
        pass_rate (`np.ndarray` or `None`): Posterior mean pass rate of each row (model-aware curricula only).
        pass_rate_std (`np.ndarray` or `None`): Posterior standard deviation of each row's pass rate.
    """

    epoch: int
    chunk: int
    step: int
    indices: np.ndarray
    difficulty: np.ndarray | None
    mu: float | None = None
    pass_rate: np.ndarray | None = None
    pass_rate_std: np.ndarray | None = None


class SortedDifficulty:
    """Difficulties in sorted order, split into blocks, for drawing from a Gaussian over them in O(blocks + k).

    A draw is exact sequential sampling without replacement with probabilities ``P_i ∝ exp(log_w_i)`` (the
    distribution Gumbel-top-k gives): proposals pick a block by an upper bound of its mass, a row uniformly in
    it, and are accepted with ``w_i / bound``; duplicates are rejected, which is what sampling without
    replacement means. When few rows are plausible (narrow sigma), the window of rows within
    ``_NEGLIGIBLE_LOG_WEIGHT`` nats of the k-th most likely one is drawn directly by Gumbel-top-k instead.
    """

    def __init__(self, difficulty: np.ndarray):
        d = np.asarray(difficulty, dtype=np.float64)
        self.order = np.argsort(d, kind="stable")
        self.sorted = d[self.order]
        n = d.size
        block_rows = max(1, math.ceil(n / _TARGET_BLOCKS))
        self.block_starts = np.arange(0, n, block_rows)
        self.block_sizes = np.minimum(self.block_starts + block_rows, n) - self.block_starts
        self.block_lows = self.sorted[self.block_starts]
        self.block_highs = self.sorted[self.block_starts + self.block_sizes - 1]

    def __len__(self) -> int:
        return self.sorted.size

    def draw(self, mu: float, sigma: float, k: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``k`` distinct dataset rows with ``P_i ∝ exp(-(d_i - mu)^2 / (2 sigma^2))``."""
        n = self.sorted.size
        if k > n:
            raise ValueError(f"Cannot draw {k} distinct rows from {n}.")
        # Distance from mu to its k-th nearest row bounds the window of rows that can matter.
        pos = int(np.searchsorted(self.sorted, mu))
        near = self.sorted[max(0, pos - k) : min(n, pos + k)]
        kth = np.partition(np.abs(near - mu), k - 1)[k - 1]
        reach = math.sqrt(kth * kth + 2.0 * sigma * sigma * _NEGLIGIBLE_LOG_WEIGHT)
        lo = int(np.searchsorted(self.sorted, mu - reach, side="left"))
        hi = int(np.searchsorted(self.sorted, mu + reach, side="right"))
        if hi - lo <= _EXACT_WINDOW_ROWS:
            picked = lo + self._gumbel_top_k(self.sorted[lo:hi], mu, sigma, k, rng)
            return self.order[picked]
        picked = self._rejection(mu, sigma, k, rng, nearest=float(np.abs(near - mu).min()))
        if len(picked) < k:
            # Rare (a very uneven block): finish exactly over the window, excluding what was already drawn.
            window = np.arange(lo, hi)
            window = window[~np.isin(window, picked)]
            rest = self._gumbel_top_k(self.sorted[window], mu, sigma, k - len(picked), rng)
            picked = picked + window[rest].tolist()
        return self.order[np.asarray(picked, dtype=np.int64)]

    @staticmethod
    def _gumbel_top_k(values: np.ndarray, mu: float, sigma: float, k: int, rng) -> np.ndarray:
        keys = gaussian_log_weights(values, mu, sigma) + rng.gumbel(size=values.size)
        top = np.argpartition(-keys, k - 1)[:k]
        return top[np.argsort(-keys[top], kind="stable")]

    def _rejection(self, mu: float, sigma: float, k: int, rng, nearest: float) -> list[int]:
        gap = np.maximum(np.maximum(self.block_lows - mu, mu - self.block_highs), nearest)
        log_bound = gaussian_log_weights(gap, 0.0, sigma)  # the largest log-weight any row of the block can have
        mass = np.cumsum(self.block_sizes * np.exp(log_bound - log_bound.max()))
        picked: list[int] = []
        seen: set[int] = set()
        for _ in range(_REJECTION_ROUNDS):
            m = 4 * (k - len(picked)) + 16
            block = np.minimum(np.searchsorted(mass, rng.random(m) * mass[-1], side="right"), mass.size - 1)
            offset = np.minimum(
                (rng.random(m) * self.block_sizes[block]).astype(np.int64), self.block_sizes[block] - 1
            )
            pos = self.block_starts[block] + offset
            log_w = gaussian_log_weights(self.sorted[pos], mu, sigma)
            accepted = pos[rng.random(m) < np.exp(log_w - log_bound[block])]
            for p in accepted.tolist():
                if p not in seen:
                    seen.add(p)
                    picked.append(p)
                    if len(picked) == k:
                        return picked
        return picked


class CurriculumSampler(Sampler[int]):
    """Base class: a ``RepeatSampler``-layout stream whose chunks a subclass chooses with ``draw``.

    Args:
        layout (`ChunkLayout`): The stream's shape (TRL's batch accounting).
        difficulty (`array-like` or `None`): One difficulty per dataset row; validated and put on ``difficulty_scale``.
            May come later through ``set_difficulty`` (e.g. from a DifficultyCallback), before iteration.
        difficulty_scale (`str`, defaults to `"rank"`): ``"raw"``, ``"rank"`` or ``"minmax"`` (see ``scales.py``).
        seed (`int`, defaults to `0`): Seed of every draw, with the chunk's position in the stream.
        total_steps (`int` or `Callable[[], int]`): Optimizer steps of the whole run, T. A callable is read when a
            chunk is drawn, so a trainer can hand over ``lambda: trainer.state.max_steps`` before it is known.
        epoch_source (`Callable[[], int]`, *optional*): Returns the epoch at ``__iter__``. A trainer derives it
            from its completed steps, because after a multi-process mid-epoch resume ``set_epoch`` is never
            called. Without it, ``set_epoch`` sets the epoch, as for any torch sampler.
        difficulty_column (`str`, defaults to `"difficulty"`): Only used to name the column in errors.
        update_delay_steps (`int`, defaults to `0`): Steps between a state change (observation, difficulty
            update) and the first draw it affects; must exceed the dataloader's prefetch (checked).
        tracker (`RewardTracker`, *optional*): Online per-prompt reward EMA, blended in with ``online_weight``.
        online_weight (`float`, defaults to `0.0`): Weight of the online difficulty ``1 - EMA`` in the blend.
    """

    strategy = "base"

    def __init__(
        self,
        layout: ChunkLayout,
        difficulty=None,
        *,
        difficulty_scale: str = "rank",
        seed: int = 0,
        total_steps: int | Callable[[], int],
        epoch_source: Callable[[], int] | None = None,
        difficulty_column: str = "difficulty",
        update_delay_steps: int = 0,
        tracker: RewardTracker | None = None,
        online_weight: float = 0.0,
    ):
        if update_delay_steps < 0:
            raise ValueError(f"update_delay_steps must be >= 0, got {update_delay_steps}.")
        if not 0.0 <= online_weight <= 1.0:
            raise ValueError(f"curriculum_online_weight must lie in [0, 1], got {online_weight}.")
        if online_weight > 0 and tracker is None:
            raise ValueError("Blending an online difficulty (online_weight > 0) needs a RewardTracker.")
        self.layout = layout
        self.seed = int(seed)
        self.difficulty_scale = difficulty_scale
        self.difficulty_column = difficulty_column
        self.update_delay_steps = int(update_delay_steps)
        self.tracker = tracker
        self.online_weight = float(online_weight)
        self.timeline = DifficultyTimeline()
        self.max_drawn_step = -1
        self._total_steps = total_steps
        self._epoch_source = epoch_source
        self._epoch = 0
        self._draws: OrderedDict[int, ChunkDraw] = OrderedDict()
        self._indexes: OrderedDict[tuple, object] = OrderedDict()
        if difficulty is not None:
            self.set_difficulty(difficulty, effective_step=0)

    # -- difficulty ---------------------------------------------------------------------------------------------
    def set_difficulty(self, difficulty, effective_step: int) -> None:
        """Validate, scale and schedule difficulties for draws at steps >= ``effective_step``."""
        raw = validate_difficulties(difficulty, column=self.difficulty_column, scale=self.difficulty_scale)
        if raw.size != self.layout.num_rows:
            raise ValueError(
                f"Got {raw.size} difficulties for a dataset of {self.layout.num_rows} rows "
                f"(column {self.difficulty_column!r})."
            )
        self.check_not_drawn(effective_step, "a difficulty update")
        self.timeline.schedule(scale_difficulties(raw, self.difficulty_scale), effective_step)

    @property
    def has_difficulty(self) -> bool:
        return bool(self.timeline)

    def check_not_drawn(self, step: int, what: str) -> None:
        """Refuse a change that would reach a step whose prompts may already have been drawn (prefetched)."""
        if step <= self.max_drawn_step:
            raise RuntimeError(
                f"{what} would take effect at step {step}, but the dataloader has already drawn the prompts of step "
                f"{self.max_drawn_step}: it prefetches further than curriculum_update_delay_steps="
                f"{self.update_delay_steps}. Raise curriculum_update_delay_steps (or lower dataloader_num_workers / "
                "dataloader_prefetch_factor)."
            )

    def difficulty_at(self, step: int) -> tuple[tuple, np.ndarray]:
        """``(key, difficulties on [0, 1])`` in force at ``step``: the timeline's version, blended with the reward
        tracker's EMA as of ``step - update_delay_steps`` when ``online_weight > 0``."""
        prior = self.timeline.at(step)
        if self.online_weight == 0.0:
            return (prior.version, -1), prior.values
        through = step - self.update_delay_steps
        key = (prior.version, self.tracker.through_key(through))
        cached = self._indexes.get(("values",) + key)
        if cached is None:
            cached = blend(prior.values, self.tracker.ema_through(through), self.online_weight)
            self._remember(("values",) + key, cached)
        return key, cached

    def index_at(self, step: int, build: Callable[[np.ndarray], object]):
        """A structure built from the difficulties at ``step`` (sorted order, blocks), cached per version."""
        key, values = self.difficulty_at(step)
        full = (build.__name__,) + key
        index = self._indexes.get(full)
        if index is None:
            index = build(values)
            self._remember(full, index)
        return index

    def _remember(self, key, value) -> None:
        self._indexes[key] = value
        while len(self._indexes) > 8:
            self._indexes.popitem(last=False)

    # -- the stream ---------------------------------------------------------------------------------------------
    @property
    def total_steps(self) -> int:
        total = self._total_steps() if callable(self._total_steps) else self._total_steps
        if total is None or total < 1:
            raise ValueError(
                f"The {self.strategy} curriculum needs the run's total number of optimizer steps, got {total!r}. "
                "Set max_steps or num_train_epochs on the trainer, or pass total_steps to the sampler."
            )
        return int(total)

    @property
    def epoch(self) -> int:
        return self._epoch_source() if self._epoch_source is not None else self._epoch

    def set_epoch(self, epoch: int) -> None:
        self._epoch = int(epoch)

    def __len__(self) -> int:
        return self.layout.samples_per_epoch

    def __iter__(self) -> Iterator[int]:
        epoch = self.epoch
        g, r = self.layout.num_generations, self.layout.repeat_count
        for chunk in range(self.layout.chunks_per_epoch):
            block = np.repeat(self.chunk_draw(epoch, chunk).indices, g).tolist()
            for _ in range(r):
                yield from block

    def chunk_draw(self, epoch: int, chunk: int) -> ChunkDraw:
        """The chunk at ``(epoch, chunk)`` of the stream: drawn once, then served from a small cache."""
        key = self.layout.global_chunk(epoch, chunk)
        cached = self._draws.get(key)
        if cached is not None:
            return cached
        step = self.layout.step_of_chunk(epoch, chunk)
        self.max_drawn_step = max(self.max_drawn_step, step)
        rng = np.random.default_rng([self.seed, key])
        indices, mu = self.draw(key, step, self.total_steps, rng)
        indices = np.asarray(indices, dtype=np.int64)
        difficulty = self.difficulty_at(step)[1][indices] if self.has_difficulty else None
        draw = ChunkDraw(
            epoch=epoch,
            chunk=chunk,
            step=step,
            indices=indices,
            difficulty=difficulty,
            mu=mu,
            **self.describe(step, indices),
        )
        self._draws[key] = draw
        while len(self._draws) > _DRAW_CACHE_SIZE:
            self._draws.popitem(last=False)
        return draw

    def draw(self, global_chunk: int, step: int, total_steps: int, rng: np.random.Generator):
        """Return ``(unique row indices, mu or None)`` for one chunk. Must depend only on its arguments and on
        the curriculum state as of ``step``."""
        raise NotImplementedError

    def describe(self, step: int, indices: np.ndarray) -> dict:
        """Extra ``ChunkDraw`` fields a curriculum reports about the rows it drew (none by default)."""
        return {}

    # -- checkpoints --------------------------------------------------------------------------------------------
    def settings(self) -> dict:
        """Every setting that decides the stream: a resume compares each with the checkpoint's (subclasses add
        theirs)."""
        return {
            "strategy": self.strategy,
            "seed": self.seed,
            "difficulty_scale": self.difficulty_scale,
            "num_rows": self.layout.num_rows,
            "update_delay_steps": self.update_delay_steps,
            "online_weight": self.online_weight,
            "layout": {
                "prompts_per_chunk": self.layout.prompts_per_chunk,
                "num_generations": self.layout.num_generations,
                "repeat_count": self.layout.repeat_count,
                "gradient_accumulation_steps": self.layout.gradient_accumulation_steps,
            },
        }

    def state_dict(self) -> tuple[dict, dict[str, np.ndarray]]:
        """``(json-able metadata, arrays)``: everything a resumed run needs to continue the same stream."""
        timeline_meta, arrays = self.timeline.state_dict()
        meta = {**self.settings(), "timeline": timeline_meta}
        if self.tracker is not None:
            meta["tracker"], tracker_arrays = self.tracker.state_dict()
            arrays.update(tracker_arrays)
        return meta, arrays

    def load_state_dict(self, meta: dict, arrays: dict[str, np.ndarray], completed_steps: int | None = None) -> None:
        """Restore from ``state_dict``; refuses a state saved for a different stream (naming the setting and
        both values) and a damaged one (naming the field). ``completed_steps``: the optimizer steps the
        checkpoint completed, which bounds the chunks it can have observed."""
        for key, mine in self.settings().items():
            if key in meta and meta[key] != mine:
                raise ValueError(
                    f"The checkpoint's curriculum state has {key}={meta[key]!r} but this run has {mine!r}: resuming "
                    "would not continue the same stream. Resume with the original settings and dataset."
                )
        if self.tracker is not None and "tracker" not in meta:
            raise ValueError("The checkpoint's curriculum state has no reward tracker, which this run keeps.")
        self.timeline.load_state_dict(meta["timeline"], arrays, self.layout.num_rows)
        if self.tracker is not None:
            self.tracker.load_state_dict(meta["tracker"], arrays, self.last_chunk_through(completed_steps))
        self._draws.clear()
        self._indexes.clear()

    def last_chunk_through(self, completed_steps: int | None) -> int:
        """The last chunk of the stream generated within ``completed_steps`` optimizer steps (unbounded: None)."""
        if completed_steps is None:
            return 2**62
        return self.layout.chunks_in_run(completed_steps) - 1


class UniformSampler(CurriculumSampler):
    """The paper's Random baseline: each chunk uniformly without replacement, independently of difficulty.

    Chunks are independent draws, like the Gaussian sampler's, so comparing the two isolates the weighting.
    (``curriculum="none"`` keeps TRL's own per-epoch permutation instead.)
    """

    strategy = "uniform"

    def draw(self, global_chunk, step, total_steps, rng):
        return rng.choice(self.layout.num_rows, size=self.layout.prompts_per_chunk, replace=False), None


class GaussianCurriculumSampler(CurriculumSampler):
    """SA-GCS: each chunk drawn without replacement from ``P_i(t) ∝ exp(-(d_i - mu(t))^2 / (2 sigma^2))``.

    Args:
        mu0 (`float`, defaults to `0.0`): Gaussian mean at the first step.
        sigma (`float`, defaults to `0.3`): Gaussian standard deviation on the [0, 1] difficulty scale.
        schedule (`str`, defaults to `"linear"`): ``"linear"``, ``"cosine"`` or ``"power"``.
        power (`float`, defaults to `0.5`): Exponent of the ``"power"`` schedule.
        Other arguments: see ``CurriculumSampler``.
    """

    strategy = "gaussian"

    def __init__(self, layout, difficulty=None, *, mu0=0.0, sigma=0.3, schedule="linear", power=0.5, **kwargs):
        if not 0 < sigma < math.inf:
            raise ValueError(f"curriculum_sigma must be a finite number > 0, got {sigma}.")
        self.mu0, self.sigma, self.schedule, self.power = float(mu0), float(sigma), schedule, float(power)
        mu_at_step(0, 2, self.mu0, schedule, self.power)  # rejects an unknown schedule now, not mid-run
        super().__init__(layout, difficulty, **kwargs)

    def mu(self, step: int, total_steps: int) -> float:
        """The Gaussian's mean at ``step``."""
        return mu_at_step(step, total_steps, self.mu0, self.schedule, self.power)

    def draw(self, global_chunk, step, total_steps, rng):
        mu = self.mu(step, total_steps)
        if not math.isfinite(mu):
            raise RuntimeError(
                f"The {self.strategy} curriculum's mean is {mu} at step {step}: refusing to draw from it."
            )
        sorted_difficulty = self.index_at(step, SortedDifficulty)
        return sorted_difficulty.draw(mu, self.sigma, self.layout.prompts_per_chunk, rng), mu

    def settings(self):
        return {
            **super().settings(),
            "mu0": self.mu0,
            "sigma": self.sigma,
            "schedule": self.schedule,
            "power": self.power,
        }


class AdaptiveCurriculumSampler(GaussianCurriculumSampler):
    """The same Gaussian, with mu driven by observed rewards (``AdaptiveMu``) instead of by t / T.

    The mean used at step t is the controller's after every observation made at steps
    ``<= t - update_delay_steps``.

    Args:
        controller (`AdaptiveMu`): The mean's controller; it starts at its own ``mu0``.
        Other arguments: see ``GaussianCurriculumSampler`` (``schedule`` and ``power`` are not used).
    """

    strategy = "adaptive"

    def __init__(self, layout, difficulty=None, *, controller: AdaptiveMu, **kwargs):
        self.controller = controller
        super().__init__(layout, difficulty, mu0=controller.mu0, **kwargs)

    def mu(self, step: int, total_steps: int) -> float:
        return self.controller.mu_through(step - self.update_delay_steps)

    def state_dict(self):
        meta, arrays = super().state_dict()
        meta["controller"] = self.controller.state_dict()
        return meta, arrays

    def load_state_dict(self, meta, arrays, completed_steps=None):
        super().load_state_dict(meta, arrays, completed_steps)
        self.controller.load_state_dict(meta["controller"])


def _ranking(values: np.ndarray) -> np.ndarray:
    return np.argsort(values, kind="stable")


class NaiveCurriculumSampler(CurriculumSampler):
    """The paper's Naive CL: all rows ranked by difficulty and walked easy to hard over the whole run.

    Chunk ``j`` of the ``C`` chunks the run trains on takes the ``U`` rows starting at rank
    ``round(j / (C - 1) * (N - U))``, so the first chunk holds the easiest rows and the last the hardest, even
    when the run sees fewer rows than the dataset holds (it then strides over the ranking) or more (windows
    overlap). Ties keep dataset order.
    """

    strategy = "naive"

    def draw(self, global_chunk, step, total_steps, rng):
        n, u = self.layout.num_rows, self.layout.prompts_per_chunk
        chunks = self.layout.chunks_in_run(total_steps)
        position = min(global_chunk / (chunks - 1), 1.0) if chunks > 1 else 0.0
        start = int(round(position * (n - u)))
        return self.index_at(step, _ranking)[start : start + u], None


# Datasets up to this size (or whose observed rows are this dense) are drawn by one exact pass over every row;
# larger ones touch only the observed rows and the prior's precomputed structures.
_FULL_PASS_ROWS = 1 << 16
_DENSE_OBSERVED = 0.25
_THOMPSON_GRID = 4096
_CURVE_OFFSET = 2.0  # between prior groups' distance CDFs (values in [0, 1]) on the one axis they share
_THIN_COMMON_MAX = 0.05  # above this flag probability, thinning every observed row with its own bound is cheaper


@dataclass(frozen=True)
class PriorIndex:
    """The pass-rate prior of every row and what the draws precompute from it, built once per difficulty
    version: ``alpha0`` / ``beta0``, the curriculum's weights under the prior and their cumulative sums (None
    for a curriculum without weights), and the rows grouped by prior (few groups: priors come from
    ``PassRatePosterior.PRIOR_LEVELS`` levels)."""

    alpha0: np.ndarray
    beta0: np.ndarray
    weight0: np.ndarray | None
    cumulative0: np.ndarray | None
    group_of_row: np.ndarray
    group_members: np.ndarray  # every row, grouped: group g is group_members[group_starts[g]:][:group_sizes[g]]
    group_starts: np.ndarray
    group_sizes: np.ndarray
    group_prior: np.ndarray  # (groups, 2)


def _beta_moments(alpha: np.ndarray, beta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    total = alpha + beta
    return alpha / total, np.sqrt(alpha * beta / (total * total * (total + 1.0)))


class PassRateSampler(CurriculumSampler):
    """Base of the model-aware curricula: each prompt's pass-rate posterior as of a step (``PassRatePosterior``:
    the difficulty prior, updated from the rewards observed at steps <= ``step - update_delay_steps``).

    Args:
        posterior (`PassRatePosterior`): The per-prompt Beta posterior, fed by the trainer.
        Other arguments: see ``CurriculumSampler`` (the difficulty is optional: without one the prior is flat).
    """

    def __init__(self, layout, difficulty=None, *, posterior: PassRatePosterior, **kwargs):
        self.posterior = posterior
        # Kept apart from the difficulty indexes: a new posterior every step must not evict the prior's
        # structures (O(rows) to rebuild).
        self._observed: ObservedPosterior | None = None
        self._curves_cache: tuple | None = None  # (prior, Thompson's distance CDFs)
        super().__init__(layout, difficulty, **kwargs)

    def prior_index(self, step: int) -> PriorIndex:
        def prior(values: np.ndarray | None) -> PriorIndex:
            alpha0, beta0 = self.posterior.prior(values)
            weight0 = self.weight(alpha0, beta0)
            pairs, group_of_row = np.unique(np.stack([alpha0, beta0], axis=1), axis=0, return_inverse=True)
            group_of_row = group_of_row.reshape(-1)
            order = np.argsort(group_of_row, kind="stable")
            bounds = np.searchsorted(group_of_row[order], np.arange(len(pairs) + 1))
            cumulative0 = None if weight0 is None else np.cumsum(weight0)
            return PriorIndex(
                alpha0, beta0, weight0, cumulative0, group_of_row, order, bounds[:-1], np.diff(bounds), pairs
            )

        if not self.has_difficulty:
            cached = self._indexes.get(("flat-prior",))
            if cached is None:
                cached = prior(None)
                self._remember(("flat-prior",), cached)
            return cached
        return self.index_at(step, prior)

    def weight(self, alpha: np.ndarray, beta: np.ndarray) -> np.ndarray | None:
        """A row's draw weight from its posterior ``Beta(alpha, beta)``, for curricula that draw by weight."""
        return None

    def row_values(self, alpha: np.ndarray, beta: np.ndarray) -> dict[str, np.ndarray]:
        """What the draw needs per observed row from its posterior, elementwise (kept up to date by
        ``ObservedPosterior`` as rows change): the weight, for curricula that draw by weight."""
        weight = self.weight(alpha, beta)
        return {} if weight is None else {"weight": weight}

    def posterior_at(self, step: int) -> ObservedPosterior:
        """The observed rows' posterior in force at ``step`` (as of ``step - update_delay_steps``). One object
        carried from call to call: a later step's call updates it in place."""
        self._observed = ObservedPosterior.at(
            self._observed, self.posterior, self.prior_index(step), self.row_values, step - self.update_delay_steps
        )
        return self._observed

    def full_alpha_beta(self, step: int) -> tuple[np.ndarray, np.ndarray]:
        """Every row's posterior parameters (O(rows): for small datasets and tests)."""
        observed = self.posterior_at(step)
        full_alpha, full_beta = observed.prior.alpha0.copy(), observed.prior.beta0.copy()
        full_alpha[observed.rows], full_beta[observed.rows] = observed.alpha, observed.beta
        return full_alpha, full_beta

    def describe(self, step, indices):
        observed = self.posterior_at(step)
        prior, rows, alpha, beta = observed.prior, observed.rows, observed.alpha, observed.beta
        a, b = prior.alpha0[indices].copy(), prior.beta0[indices].copy()
        at = np.searchsorted(rows, indices)
        seen = (at < rows.size) & (rows[np.minimum(at, max(rows.size - 1, 0))] == indices) if rows.size else at < 0
        a[seen], b[seen] = alpha[at[seen]], beta[at[seen]]
        mean, std = _beta_moments(a, b)
        return {"pass_rate": mean, "pass_rate_std": std}

    def _dense(self, observed: int) -> bool:
        n = self.layout.num_rows
        return n <= _FULL_PASS_ROWS or observed > _DENSE_OBSERVED * n

    def state_dict(self):
        meta, arrays = super().state_dict()
        meta["posterior"], posterior_arrays = self.posterior.state_dict()
        arrays.update(posterior_arrays)
        return meta, arrays

    def load_state_dict(self, meta, arrays, completed_steps=None):
        super().load_state_dict(meta, arrays, completed_steps)
        self.posterior.load_state_dict(meta["posterior"], arrays, self.last_chunk_through(completed_steps))
        self._observed = self._curves_cache = None


class LearnabilitySampler(PassRateSampler):
    """``curriculum="learnability"``: each chunk without replacement with ``P_i ∝ s_i^sharpness + floor``, s_i
    the posterior probability that prompt i's next group of G completions has reward spread
    (``online.spread_probability``: ``1 - E[p^G] - E[(1 - p)^G]``). GRPO learns only from groups whose rewards
    differ; a prompt solved always or never gives none, and s_i says how likely it is to give one, with the
    posterior's uncertainty in it (an unseen prompt is worth exploring, one solved 4 of 4 times much less).
    The sharpness (3 by default) lets a few real outcomes move a prompt far from the unseen ones: on a pool of
    never / always / sometimes solved prompts it trains the sometimes-solved third about as often as Thompson
    sampling does (``benchmarks/learnability_selection.py``), where P ∝ p (1 - p) of the posterior mean barely
    moved off uniform. The floor keeps every prompt reachable.

    The draw is exact sequential sampling without replacement. Large datasets never pay a pass over every row:
    unobserved rows keep their prior weight, drawn from the prior's cumulative sums by rejection (a row that
    was observed or already drawn is redrawn), observed rows from their current weights.

    Args:
        floor (`float`, defaults to `0.01`): The weight floor (> 0), against weights in [0, 1].
        sharpness (`float`, defaults to `3.0`): The exponent of the spread probability (> 0; 1: the probability
            itself).
        Other arguments: see ``PassRateSampler``.
    """

    strategy = "learnability"

    def __init__(self, layout, difficulty=None, *, floor: float = 0.01, sharpness: float = 3.0, **kwargs):
        if not 0.0 < floor < math.inf:
            raise ValueError(f"curriculum_learnability_floor must be a finite number > 0, got {floor}.")
        if not 0.0 < sharpness < math.inf:
            raise ValueError(f"curriculum_learnability_sharpness must be a finite number > 0, got {sharpness}.")
        self.floor, self.sharpness = float(floor), float(sharpness)
        super().__init__(layout, difficulty, **kwargs)

    def weight(self, alpha, beta):
        return spread_probability(alpha, beta, self.layout.num_generations) ** self.sharpness + self.floor

    def settings(self):
        return {**super().settings(), "floor": self.floor, "sharpness": self.sharpness}

    def draw(self, global_chunk, step, total_steps, rng):
        observed = self.posterior_at(step)
        prior, rows, weight = observed.prior, observed.rows, observed.values["weight"]
        k = self.layout.prompts_per_chunk
        if self._dense(rows.size):
            full = prior.weight0.copy()
            full[rows] = weight
            keys = np.log(full) + rng.gumbel(size=full.size)
            top = np.argpartition(-keys, k - 1)[:k]
            return top[np.argsort(-keys[top], kind="stable")], None
        return self._sparse_draw(observed, k, rng), None

    def _sparse_draw(self, observed: ObservedPosterior, k: int, rng) -> np.ndarray:
        """Sequential sampling without replacement from observed rows (their weights) and unobserved ones (their
        prior weights): one cumulative sum each, a drawn or observed row redrawn (rejection; k is small)."""
        prior, rows, weight = observed.prior, observed.rows, observed.values["weight"]
        observed_cumulative = np.cumsum(weight)
        observed_total = float(observed_cumulative[-1]) if rows.size else 0.0
        observed_left = observed_total
        prior_left = prior.cumulative0[-1] - observed.prior_weight.sum()
        picked: list[int] = []
        taken: set[int] = set()
        while len(picked) < k:
            if rng.random() * (prior_left + observed_left) < observed_left:
                while True:
                    position = int(np.searchsorted(observed_cumulative, rng.random() * observed_total, "right"))
                    row = int(rows[min(position, rows.size - 1)])
                    if row not in taken:
                        break
                observed_left -= float(weight[min(position, rows.size - 1)])
            else:
                while True:  # a prior-weighted row that is neither observed nor drawn
                    row = int(np.searchsorted(prior.cumulative0, rng.random() * prior.cumulative0[-1], "right"))
                    row = min(row, prior.cumulative0.size - 1)
                    at = int(np.searchsorted(rows, row))
                    if row not in taken and not (at < rows.size and rows[at] == row):
                        break
                prior_left -= prior.weight0[row]
            taken.add(row)
            picked.append(row)
        return np.asarray(picked, dtype=np.int64)


class ThompsonSampler(PassRateSampler):
    """``curriculum="thompson"`` (MoPPS-style): per chunk, ``theta_i ~ Beta(alpha_i, beta_i)`` from the chunk's own
    generator, then the k prompts whose theta lies nearest ``target`` (default 0.5, where p (1 - p) peaks).

    Large datasets never sample every row. Rows sharing a prior are exchangeable, so the k nearest thetas of a
    group of n unobserved rows are drawn as order statistics (the k smallest of n uniforms, mapped through the
    inverse CDF of |theta - target|, tabulated on a grid of ``_THOMPSON_GRID`` points once per prior). Their
    k-th smallest distance r over all groups bounds the chunk: only the order statistics within r are put on
    random rows of their groups, and an observed row can only enter with |theta - target| < r, which with many
    rows is a narrow window. Each observed row is thinned against the window exactly: flagged with probability
    ``width * M`` (M an upper bound of its Beta density over the window: the density at the target, with
    Stirling's lower bound of log B, raised by the mean value theorem over the window), then a uniform proposal
    in the window accepted with probability ``density / M``: the accepted rows and their thetas are distributed
    exactly as the rows whose Thompson sample falls in the window. The flags are drawn in two stages when the
    window is narrow: every row with one probability bounding all rows' (its positions found by geometric gaps,
    so the cost follows the few flagged, not the observed rows), then each candidate kept with its own bound
    over that one. The observed rows' density terms at the target are kept per row by ``ObservedPosterior``.

    Args:
        target (`float`, defaults to `0.5`): The pass rate aimed at, in (0, 1).
        Other arguments: see ``PassRateSampler``.
    """

    strategy = "thompson"

    def __init__(self, layout, difficulty=None, *, target: float = 0.5, **kwargs):
        if not 0.0 < target < 1.0:
            raise ValueError(f"curriculum_target_pass_rate must lie strictly inside (0, 1), got {target}.")
        self.target = float(target)
        super().__init__(layout, difficulty, **kwargs)

    def row_values(self, alpha, beta):
        """The log of a lower bound of each row's Beta density at the target (``_observed_within``'s bound
        starts there)."""
        log_density = (alpha - 1.0) * math.log(self.target) + (beta - 1.0) * math.log1p(-self.target)
        return {"log_at_target": log_density - _log_beta_lower(alpha, beta)}

    def draw(self, global_chunk, step, total_steps, rng):
        observed = self.posterior_at(step)
        prior, rows, alpha, beta = observed.prior, observed.rows, observed.alpha, observed.beta
        k = self.layout.prompts_per_chunk
        if self._dense(rows.size):
            full_alpha, full_beta = prior.alpha0.copy(), prior.beta0.copy()
            full_alpha[rows], full_beta[rows] = alpha, beta
            distance = np.abs(rng.beta(full_alpha, full_beta) - self.target)
            top = np.argpartition(distance, k - 1)[:k]
            return top[np.argsort(distance[top], kind="stable")], None
        grouped, row_ids, reach = self._grouped_nearest(observed, k, rng)
        near, near_rows = self._observed_within(observed, reach, rng)
        distance = np.concatenate([grouped, near])
        candidates = np.concatenate([row_ids, near_rows])
        top = np.argpartition(distance, k - 1)[:k]
        return candidates[top[np.argsort(distance[top], kind="stable")]], None

    def _grouped_nearest(self, observed: ObservedPosterior, k: int, rng) -> tuple[np.ndarray, np.ndarray, float]:
        """``(|theta - target|, row, reach)`` of the unobserved rows that can enter the chunk, all prior groups at
        once: the k nearest of every group, as order statistics of its free rows mapped through its distance CDF;
        of those, the ones within ``reach`` (the k-th smallest distance; inf when fewer) are put on random free
        rows of their groups (the others cannot be among the chunk's k nearest)."""
        prior = observed.prior
        free = prior.group_sizes - observed.group_counts
        counts = np.minimum(k, free)
        active = np.flatnonzero(counts > 0)
        counts = counts[active]
        starts = np.cumsum(counts) - counts
        group = np.repeat(active, counts)
        within = np.arange(group.size) - np.repeat(starts, counts)
        # the smallest uniforms of n free rows, in order: 1 - U_(j) = prod_{i <= j} V_i^(1 / (n - i)), V_i ~ U(0, 1),
        # as a cumulative sum of logs restarted at each group's segment
        steps = np.log(rng.random(group.size)) / (free[group] - within)
        running = np.cumsum(steps)
        running -= np.repeat(running[starts] - steps[starts], counts)
        uniforms = -np.expm1(running)
        cdfs, grids = self._distance_curves(prior)
        distance = np.interp(uniforms + _CURVE_OFFSET * group, cdfs, grids)
        if distance.size < k:
            reach = math.inf
        else:
            reach = float(np.partition(distance, k - 1)[k - 1])
            within = distance <= reach
            distance, group = distance[within], group[within]
        groups, counts = np.unique(group, return_counts=True)  # in group order, like the distances
        return distance, _free_rows_of_groups(prior, groups, counts, observed.rows, rng), reach

    def _observed_within(self, observed: ObservedPosterior, reach: float, rng) -> tuple[np.ndarray, np.ndarray]:
        """``(|theta - target|, row)`` of the observed rows whose Thompson sample lies within ``reach`` of the
        target, drawn exactly (see the class docstring); all of them sampled directly when the window is wide."""
        rows, alpha, beta = observed.rows, observed.alpha, observed.beta
        if rows.size == 0:
            return np.zeros(0), rows
        lo, hi = max(0.0, self.target - reach), min(1.0, self.target + reach)
        if hi - lo >= 0.5 or lo <= 0.0 or hi >= 1.0:  # a wide window (or one touching an end): sample them all
            distance = np.abs(rng.beta(alpha, beta) - self.target)
            keep = distance < reach
            return distance[keep], rows[keep]
        # An upper bound of the log density over the window: its value at the target (with a lower bound of
        # log B, from Stirling's series) plus the window's half-width times the largest slope of the log
        # density there (|a - 1| / x + |b - 1| / (1 - x) at the window's worst end): the mean value theorem.
        width, log_at_target = hi - lo, observed.values["log_at_target"]

        def log_sup(at):  # the rows' own bounds (a subset of positions, or all of them)
            return log_at_target[at] + reach * (np.abs(alpha[at] - 1.0) / lo + np.abs(beta[at] - 1.0) / (1.0 - hi))

        # The same bound with every row's largest terms: one flag probability for all rows, so the few rows it
        # flags are found by geometric gaps, not by a uniform per row, and only they get their own bound.
        largest_slope = max(alpha.max() - 1.0, 1.0 - alpha.min()) / lo + max(beta.max() - 1.0, 1.0 - beta.min()) / (
            1.0 - hi
        )
        # (raised by 1e-9 relative: math.exp and np.exp may round apart; the second thinning stays exact)
        common = width * math.exp(min(float(log_at_target.max()) + reach * largest_slope, 700.0)) * (1.0 + 1e-9)
        if common < _THIN_COMMON_MAX:
            common = max(common, 1e-9)  # a floor keeps the gaps finite; the second thinning stays exact
            candidates = _bernoulli_positions(rows.size, common, rng)
            sup = log_sup(candidates)
            keep = rng.random(candidates.size) * common < width * np.exp(sup)
            flagged, sup = candidates[keep], sup[keep]
            direct = np.zeros(0, dtype=np.int64)
        else:
            sup = log_sup(slice(None))
            bound = width * np.exp(sup)  # >= P(theta in the window)
            certain = bound >= 1.0  # the window holds too much of its density to thin with one proposal
            flagged = np.flatnonzero(~certain & (rng.random(rows.size) < bound))
            sup = sup[flagged]
            direct = np.flatnonzero(certain)
        x = lo + width * rng.random(flagged.size)
        a, b = alpha[flagged], beta[flagged]
        exact = np.array([math.lgamma(u) + math.lgamma(v) - math.lgamma(u + v) for u, v in zip(a, b)])
        accept = rng.random(flagged.size) < np.exp(_log_beta_density(x, a, b, exact) - sup)
        theta = rng.beta(alpha[direct], beta[direct])
        distance = np.concatenate([np.abs(x[accept] - self.target), np.abs(theta - self.target)])
        chosen = np.concatenate([rows[flagged[accept]], rows[direct]])
        keep = distance < reach
        return distance[keep], chosen[keep]

    def _distance_curves(self, prior: PriorIndex) -> tuple[np.ndarray, np.ndarray]:
        """Every prior group's distance CDF on one axis, ``(P(|theta - target| <= r) + offset g, r)``: group g's
        curve shifted by ``_CURVE_OFFSET * g``, so one ``np.interp`` inverts all groups' curves at once."""
        if self._curves_cache is None or self._curves_cache[0] is not prior:
            curves = [_distance_cdf(a, b, self.target) for a, b in prior.group_prior]
            cdfs = np.concatenate([cdf + _CURVE_OFFSET * g for g, (_, cdf) in enumerate(curves)])
            self._curves_cache = (prior, cdfs, np.concatenate([grid for grid, _ in curves]))
        return self._curves_cache[1:]

    def settings(self):
        return {**super().settings(), "target": self.target}


def _distance_cdf(alpha: float, beta: float, target: float) -> tuple[np.ndarray, np.ndarray]:
    """``(r, P(|theta - target| <= r))`` on a grid, theta ~ Beta(alpha, beta) (any alpha, beta > 0: the CDF is
    the regularised incomplete beta function, exact where a density integral is not, e.g. Jeffreys' prior)."""
    r = np.linspace(0.0, max(target, 1.0 - target), _THOMPSON_GRID + 1)
    within = beta_cdf(np.minimum(target + r, 1.0), alpha, beta) - beta_cdf(np.maximum(target - r, 0.0), alpha, beta)
    return r, np.maximum.accumulate(np.clip(within, 0.0, 1.0))


def beta_cdf(x: np.ndarray, a: float, b: float) -> np.ndarray:
    """The regularised incomplete beta function I_x(a, b) (the Beta(a, b) CDF) at each x in [0, 1]: its
    continued fraction by the modified Lentz method, on the side of (a + 1) / (a + b + 2) where it converges fast."""
    x = np.asarray(x, dtype=np.float64)
    out = np.where(x >= 1.0, 1.0, 0.0)
    inside = (x > 0.0) & (x < 1.0)
    if not inside.any():
        return out
    xi = x[inside]
    log_beta = math.lgamma(a) + math.lgamma(b) - math.lgamma(a + b)
    front = np.exp(a * np.log(xi) + b * np.log1p(-xi) - log_beta)
    direct = xi < (a + 1.0) / (a + b + 2.0)
    values = np.empty_like(xi)
    values[direct] = front[direct] / a * _beta_fraction(xi[direct], a, b)
    values[~direct] = 1.0 - front[~direct] / b * _beta_fraction(1.0 - xi[~direct], b, a)
    out[inside] = np.clip(values, 0.0, 1.0)
    return out


def _beta_fraction(x: np.ndarray, a: float, b: float, tolerance: float = 1e-12) -> np.ndarray:
    tiny = 1e-300
    c = np.ones_like(x)
    d = 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / np.where(np.abs(d) < tiny, tiny, d)
    h = d.copy()
    for m in range(1, 10_000):
        for numerator in (
            m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m)),
            -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1)),
        ):
            d = 1.0 + numerator * d
            d = 1.0 / np.where(np.abs(d) < tiny, tiny, d)
            c = 1.0 + numerator / c
            c = np.where(np.abs(c) < tiny, tiny, c)
            step = c * d
            h *= step
        if np.all(np.abs(step - 1.0) < tolerance):
            break
    return h


def _free_rows_of_groups(prior: PriorIndex, groups: np.ndarray, counts: np.ndarray, observed: np.ndarray, rng):
    """``counts[i]`` distinct rows of prior group ``groups[i]`` each, uniformly among its rows not observed (in
    group order): proposals for all groups in one draw, observed and repeated rows rejected (most are free)."""
    extra = 2 * counts + 8
    group = np.repeat(groups, extra)
    proposal = prior.group_members[
        prior.group_starts[group] + (rng.random(group.size) * prior.group_sizes[group]).astype(np.int64)
    ]
    keep = np.ones(proposal.size, dtype=bool)
    if observed.size:
        at = np.minimum(np.searchsorted(observed, proposal), observed.size - 1)
        keep = observed[at] != proposal
    _, first = np.unique(proposal, return_index=True)  # rows belong to one group: repeats are within a group
    first = np.sort(first[keep[first]])
    group_of_first = group[first]
    rank = np.arange(first.size) - np.searchsorted(group_of_first, group_of_first)
    chosen = first[rank < counts[np.searchsorted(groups, group_of_first)]]
    got = np.bincount(np.searchsorted(groups, group[chosen]), minlength=groups.size)
    if (got < counts).any():  # rare: a group whose proposals were mostly observed or repeated; redraw it alone
        parts = []
        for i, g in enumerate(groups.tolist()):
            members = prior.group_members[prior.group_starts[g] : prior.group_starts[g] + prior.group_sizes[g]]
            parts.append(_free_rows(members, observed, int(counts[i]), rng))
        return np.concatenate(parts)
    return proposal[chosen]


def _free_rows(members: np.ndarray, observed: np.ndarray, m: int, rng) -> np.ndarray:
    """m distinct rows of a prior group, uniformly among those not yet observed (rejection: most are free)."""
    picked: list[int] = []
    taken: set[int] = set()
    while len(picked) < m:
        proposal = members[rng.integers(members.size, size=2 * m + 8)]
        if observed.size:
            at = np.minimum(np.searchsorted(observed, proposal), observed.size - 1)
            proposal = proposal[observed[at] != proposal]
        for row in proposal.tolist():
            if row not in taken:
                taken.add(row)
                picked.append(row)
                if len(picked) == m:
                    break
    return np.asarray(picked, dtype=np.int64)


def _bernoulli_positions(n: int, p: float, rng) -> np.ndarray:
    """The positions of the successes among ``n`` independent Bernoulli(p) trials, from geometric gaps
    (O(n p) work, not O(n))."""
    expected = n * p
    size = int(expected + 6.0 * math.sqrt(expected) + 16)
    positions = np.cumsum(rng.geometric(p, size=size)) - 1
    while positions[-1] < n:  # rare: more successes than gaps drawn
        positions = np.concatenate([positions, positions[-1] + np.cumsum(rng.geometric(p, size=size))])
    return positions[positions < n]


def _log_beta_lower(alpha: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """A lower bound of log B(alpha, beta) for alpha, beta > 0, from Stirling's series: lgamma(x) = S(x) + mu(x)
    with S(x) = (x - 1/2) log x - x + log(2 pi) / 2 and 0 < mu(x) < 1 / (12 x) (Binet's remainder), so
    log B(a, b) > S(a) + S(b) - S(a + b) - 1 / (12 (a + b)); within 0.35 nats of it for shapes >= 1/2."""
    total = alpha + beta
    bound = (alpha - 0.5) * np.log(alpha) + (beta - 0.5) * np.log(beta) - (total - 0.5) * np.log(total)
    return bound + (0.5 * math.log(2.0 * math.pi) - 1e-9) - 1.0 / (12.0 * total)  # 1e-9: rounding stays below


def _log_beta_density(x, alpha, beta, log_norm) -> np.ndarray:
    """log of the Beta(alpha, beta) density at x in (0, 1), given log B(alpha, beta)."""
    return (alpha - 1.0) * np.log(x) + (beta - 1.0) * np.log1p(-x) - log_norm


SAMPLERS = {
    cls.strategy: cls
    for cls in (
        UniformSampler,
        GaussianCurriculumSampler,
        NaiveCurriculumSampler,
        AdaptiveCurriculumSampler,
        LearnabilitySampler,
        ThompsonSampler,
    )
}
