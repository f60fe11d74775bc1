"""The online per-prompt difficulty signal: an EMA of each prompt's group reward, from the rewards TRL gathers.

Every generation, the trainer hands the tracker the chunk's unique prompts and each one's mean reward over its
``num_generations`` completions (normalised to [0, 1] by ``curriculum_reward_range``); rows where every reward
function returned None are NaN and leave the EMA untouched, so it never becomes NaN. The first observation of
a prompt sets its EMA; later ones move it by ``weight``: ``ema <- (1 - weight) ema + weight r``.

Observations are logged by the step they were made at, so the state "as of step s" can be rebuilt exactly for
the delayed updates of ``timeline.py``; observations no future draw can need are folded into a base array.
The same tracker serves ``curriculum="adaptive"`` and the DifficultyCallback's blending: there is one.
``PassRatePosterior`` beside it is the model-aware curricula's state (``learnability``, ``thompson``): a Beta
posterior of each prompt's pass rate from the same gathered rewards, logged and delayed the same way.
"""

from __future__ import annotations

import numpy as np

from . import checkpoint_fields as fields


class StepKeyedLog:
    """Whole chunks' observations, kept by the step they were made at until no draw can need them apart.

    A draw at step t sees the state after every observation made at steps <= t - update_delay_steps
    (``state_through``), so observations stay in ``pending`` until the run has passed them by the delay, then are
    folded into the base state. A chunk observed twice (a resumed run regenerating the chunk it stopped in) is
    ignored the second time. Subclasses say what the state is (``_base`` / ``_set_base``), how one observation
    changes it (``_apply``, which may change the state it is given and returns the new one) and name an
    observation's arrays (``ARRAYS``) and the checkpoint's keys (``PREFIX``).
    """

    ARRAYS: tuple[tuple[str, type], ...] = ()
    PREFIX = ""
    NAN_OK = False  # may an observation's values be NaN (a group every reward function returned None for)?

    def __init__(self):
        self.folded = 0
        self.pending: list[tuple] = []  # (step, *arrays)
        self.last_chunk = -1
        self.last_step = -1  # observations arrive in step order: the state "through step s" is a prefix of them
        self.restores = 0  # checkpoints loaded into this log: a state derived before one is not continued

    def _base(self, copy: bool):
        raise NotImplementedError

    def _set_base(self, state) -> None:
        raise NotImplementedError

    def _apply(self, state, *arrays):
        raise NotImplementedError

    def _record(self, step: int, chunk_key: int, *arrays) -> bool:
        if chunk_key <= self.last_chunk:
            return False
        if step < self.last_step:
            raise ValueError(
                f"An observation at step {step} came after one at step {self.last_step}: observations must "
                "arrive in step order (chunks are generated in stream order)."
            )
        values = tuple(np.asarray(a, dtype=kind) for a, (_, kind) in zip(arrays, self.ARRAYS))
        if np.unique(values[0]).size != values[0].size:
            raise ValueError(
                f"An observation's rows must be distinct (a chunk draws without replacement), got {values[0]}."
            )
        self.last_chunk, self.last_step = int(chunk_key), int(step)
        self.pending.append((int(step), *values))
        return True

    def state_through(self, step: int):
        """The state after every observation made at steps <= ``step``."""
        state = self._base(copy=True)
        for observed, *arrays in self.pending:
            if observed <= step:
                state = self._apply(state, *arrays)
        return state

    def through_key(self, step: int) -> int:
        """An id of ``state_through(step)``: how many observations it includes (observations arrive in step
        order, so they are the first ones made)."""
        return self.folded + sum(1 for entry in self.pending if entry[0] <= step)

    def observations(self, start: int, stop: int) -> list[tuple] | None:
        """The arrays of observations ``start .. stop - 1`` (numbered in the order they were made), to carry a
        state of key ``start`` forward to key ``stop``; None when some are folded already (or stop < start)."""
        if start < self.folded or stop < start or stop > self.folded + len(self.pending):
            return None
        return [arrays for _, *arrays in self.pending[start - self.folded : stop - self.folded]]

    def fold(self, through_step: int) -> None:
        """Merge observations at steps <= ``through_step`` into the base (no future draw needs them apart)."""
        keep = []
        for observed, *arrays in self.pending:
            if observed <= through_step:
                self._set_base(self._apply(self._base(copy=False), *arrays))
                self.folded += 1
            else:
                keep.append((observed, *arrays))
        self.pending = keep

    def _log_state(self) -> tuple[dict, dict[str, np.ndarray]]:
        meta = {"last_chunk": self.last_chunk, "folded": self.folded, "pending_steps": [e[0] for e in self.pending]}
        arrays = {}
        for i, (_, *values) in enumerate(self.pending):
            for (name, _), value in zip(self.ARRAYS, values):
                arrays[f"{self.PREFIX}_{name}_{i}"] = value
        return meta, arrays

    def _load_log(self, meta: dict, arrays: dict[str, np.ndarray], num_rows: int, last_chunk_max: int) -> None:
        """Restore the log; its observations must name rows of the dataset, hold finite values and come from
        chunks the run had generated (``last_chunk_max``: the last chunk of the steps the checkpoint completed)."""
        last_chunk = fields.integer(meta, "last_chunk", -1, last_chunk_max)
        folded = fields.integer(meta, "folded", 0)
        steps = fields.field(meta, "pending_steps")
        if not isinstance(steps, list):
            raise ValueError(f"field 'pending_steps' must be a list, got {steps!r}")
        pending = []
        for i, step in enumerate(steps):
            step = fields.integer({"pending_steps": step}, "pending_steps", 0)
            values = [
                self._checked(arrays, f"{self.PREFIX}_{name}_{i}", name, kind, num_rows) for name, kind in self.ARRAYS
            ]
            if len({v.size for v in values}) != 1:
                raise ValueError(f"observation {i}'s arrays differ in length")
            if np.unique(values[0]).size != values[0].size:
                raise ValueError(f"observation {i}'s rows must be distinct, got {values[0]}")
            if pending and step < pending[-1][0]:
                raise ValueError(f"field 'pending_steps' must be in step order, got {steps!r}")
            pending.append((step, *values))
        self.last_chunk, self.folded, self.pending = last_chunk, folded, pending
        self.last_step = pending[-1][0] if pending else -1
        self.restores += 1

    def _checked(self, arrays, key: str, name: str, kind, num_rows: int) -> np.ndarray:
        """One stored array, checked by what it holds: row indices, or finite non-negative values."""
        if name == "indices":
            return fields.array(arrays, key, kind, low=0, high=num_rows - 1)
        return fields.array(arrays, key, kind, low=0.0, nan_ok=self.NAN_OK)


class RewardTracker(StepKeyedLog):
    """Per-prompt reward EMA with a step-keyed log.

    Args:
        num_rows (`int`): Rows of the training set.
        weight (`float`, defaults to `0.3`): Weight of the newest observation in the EMA, in (0, 1].
    """

    ARRAYS = (("indices", np.int64), ("rewards", np.float64))
    PREFIX = "tracker"
    NAN_OK = True

    def __init__(self, num_rows: int, weight: float = 0.3):
        if not 0.0 < weight <= 1.0:
            raise ValueError(f"curriculum_reward_ema must lie in (0, 1], got {weight}.")
        super().__init__()
        self.weight = float(weight)
        self.base = np.full(num_rows, np.nan)

    def observe(self, step: int, chunk_key: int, indices, rewards) -> bool:
        """Record one chunk's group rewards at ``step``; False (ignored) when that chunk was already observed
        (a resumed run regenerating the chunk it stopped in)."""
        return self._record(step, chunk_key, indices, rewards)

    def _base(self, copy):
        return self.base.copy() if copy else self.base

    def _set_base(self, state):
        self.base = state

    def _apply(self, ema: np.ndarray, indices: np.ndarray, rewards: np.ndarray) -> np.ndarray:
        seen = np.isfinite(rewards)
        indices, rewards = indices[seen], rewards[seen]
        fresh = np.isnan(ema[indices])
        ema[indices[fresh]] = rewards[fresh]
        old = indices[~fresh]
        ema[old] = (1.0 - self.weight) * ema[old] + self.weight * rewards[~fresh]
        return ema

    def ema_through(self, step: int) -> np.ndarray:
        """The EMA after every observation made at steps <= ``step`` (NaN: not seen yet)."""
        return self.state_through(step)

    def state_dict(self) -> tuple[dict, dict[str, np.ndarray]]:
        meta, arrays = self._log_state()
        return {"weight": self.weight, **meta}, {"tracker_base": self.base, **arrays}

    def load_state_dict(self, meta: dict, arrays: dict[str, np.ndarray], last_chunk_max: int) -> None:
        weight = fields.number(meta, "weight", 0.0, 1.0)
        if weight != self.weight:
            raise ValueError(
                f"The checkpoint's reward tracker has curriculum_reward_ema={weight} but this run has {self.weight}: "
                "resuming would not continue the same curriculum."
            )
        base = fields.array(arrays, "tracker_base", np.float64, low=0.0, high=1.0, size=self.base.size, nan_ok=True)
        self._load_log(meta, arrays, self.base.size, last_chunk_max)
        self.base = base


def blend(prior: np.ndarray, ema: np.ndarray, weight: float) -> np.ndarray:
    """Difficulty the sampler uses: ``(1 - w) prior + w (1 - ema)`` where a prompt was seen, the prior elsewhere."""
    return np.where(np.isnan(ema), prior, (1.0 - weight) * prior + weight * (1.0 - ema))


def normalise_rewards(rewards, reward_range: tuple[float, float]) -> np.ndarray:
    """Map rewards from ``[low, high]`` onto [0, 1] (clipped); NaN stays NaN."""
    low, high = reward_range
    return np.clip((np.asarray(rewards, dtype=np.float64) - low) / (high - low), 0.0, 1.0)


# The base prior of every pass rate: Jeffreys' Beta(1/2, 1/2), the uninformative prior of a Bernoulli rate. It
# adds one pseudo-observation in all, so a prompt's first real outcomes decide where its posterior lies.
JEFFREYS = 0.5


def spread_probability(alpha, beta, group_size: int) -> np.ndarray:
    """``P(a group of G completions has both a success and a failure)`` for ``p ~ Beta(alpha, beta)``:
    ``1 - E[p^G] - E[(1 - p)^G]``, with ``E[p^G] = prod_{j < G} (alpha + j) / (alpha + beta + j)``.

    GRPO learns nothing from a group whose rewards are all equal; this is the posterior probability that a
    prompt's next group is not such a group (for binary rewards; a proxy for fractional ones)."""
    alpha, beta = np.asarray(alpha, dtype=np.float64), np.asarray(beta, dtype=np.float64)
    all_pass, all_fail = np.ones_like(alpha), np.ones_like(alpha)
    for j in range(int(group_size)):
        total = alpha + beta + j
        all_pass *= (alpha + j) / total
        all_fail *= (beta + j) / total
    return np.clip(1.0 - all_pass - all_fail, 0.0, 1.0)


def insert_sorted(array: np.ndarray, at: np.ndarray, values) -> np.ndarray:
    """``np.insert(array, at, values)`` for a few non-decreasing positions ``at``: one concatenation of the
    slices between them (about half ``np.insert``'s cost on the posterior's arrays, where it runs every chunk)."""
    values = np.asarray(values, dtype=array.dtype).reshape(-1)
    parts, start = [], 0
    for i, position in enumerate(at.tolist()):
        parts += [array[start:position], values[i : i + 1] if values.size > 1 else values]
        start = position
    parts.append(array[start:])
    return np.concatenate(parts)


class PassRatePosterior(StepKeyedLog):
    """Per-prompt Beta posterior of the pass rate, from the group rewards TRL gathers (no extra rollouts).

    Prior: ``Beta(1/2 + n0 p0, 1/2 + n0 (1 - p0))``: Jeffreys' prior plus ``n0 = prior_strength``
    pseudo-observations at ``p0 = 1 - d`` (the prompt's difficulty on the sampler's [0, 1] axis, rounded to
    ``1 / PRIOR_LEVELS``). A pass-rate column estimated from k samples is worth ``n0 = k`` (the trainer's
    default for a column ``trl-curriculum score --method pass-rate`` wrote). Without a difficulty column, or
    with one whose values are all equal (it tells prompts apart by nothing), the prior is Jeffreys' alone:
    pseudo-observations at p0 = 0.5 that no data supports would outweigh a prompt's first real outcomes.
    Evidence: each completion of an observed group adds a success and a failure of weights ``r`` and ``1 - r``,
    with ``r`` the completion's normalised reward (the default: it needs no threshold and is exactly the
    pass/fail count for a binary reward) or ``r = 1[reward >= threshold]`` when a ``success_threshold`` is set
    (partial-credit rewards, where "solved" means a score). A prompt's earlier evidence is multiplied by
    ``decay`` each time it is observed again (MoPPS's forgetting): the model moves, so old outcomes count less.

    Evidence is kept for observed rows only (sorted sparse arrays), so every operation costs O(observed rows),
    not O(dataset). Observations are logged by step like ``RewardTracker``'s, for the delayed updates.

    Args:
        num_rows (`int`): Rows of the training set.
        prior_strength (`float`, defaults to `2.0`): Pseudo-observations n0 behind the difficulty prior (>= 0).
        decay (`float`, defaults to `0.8`): Weight of a prompt's earlier evidence when it is observed again.
        success_threshold (`float` or `None`): Reward (in reward units) at or above which a completion counts as
            solved; `None`: fractional successes from the normalised reward.
    """

    PRIOR_LEVELS = 64
    ARRAYS = (("indices", np.int64), ("wins", np.float64), ("trials", np.float64))
    PREFIX = "posterior"

    def __init__(
        self, num_rows: int, prior_strength: float = 2.0, decay: float = 0.8, success_threshold: float | None = None
    ):
        if not 0.0 <= prior_strength <= 1e6:
            raise ValueError(f"curriculum_prior_strength must be a number in [0, 1e6], got {prior_strength}.")
        if not 0.0 < decay <= 1.0:
            raise ValueError(f"curriculum_posterior_decay must lie in (0, 1], got {decay}.")
        super().__init__()
        self.num_rows = int(num_rows)
        self.prior_strength, self.decay = float(prior_strength), float(decay)
        self.success_threshold = success_threshold
        self.rows = np.zeros(0, dtype=np.int64)  # folded evidence: sorted observed rows, successes, failures
        self.successes = np.zeros(0)
        self.failures = np.zeros(0)

    # -- the prior ----------------------------------------------------------------------------------------------
    def prior(self, difficulty: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """``(alpha0, beta0)`` per row from difficulties on [0, 1] (None, or all equal: Jeffreys' alone)."""
        flat = np.full(self.num_rows, JEFFREYS)
        if difficulty is None:
            return flat, flat.copy()
        d = np.asarray(difficulty, dtype=np.float64)
        if d.size == 0 or d.min() == d.max():
            return flat, flat.copy()
        p0 = np.round((1.0 - d) * self.PRIOR_LEVELS) / self.PRIOR_LEVELS
        return JEFFREYS + self.prior_strength * p0, JEFFREYS + self.prior_strength * (1.0 - p0)

    # -- evidence -----------------------------------------------------------------------------------------------
    def outcomes(self, normalised: np.ndarray, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(successes, trials)`` per group from ``(groups, generations)`` rewards; NaN completions (every reward
        function returned None) are not trials."""
        scored = np.isfinite(normalised)
        if self.success_threshold is None:
            wins = np.where(scored, normalised, 0.0)
        else:
            wins = np.where(scored, (raw >= self.success_threshold).astype(np.float64), 0.0)
        return wins.sum(axis=1), scored.sum(axis=1).astype(np.float64)

    def observe(self, step: int, chunk_key: int, indices, successes, trials) -> bool:
        """Record one chunk's outcomes at ``step``; False when that chunk was already observed (a resumed run)."""
        return self._record(step, chunk_key, indices, successes, trials)

    def _base(self, copy):
        return (self.rows, self.successes, self.failures)  # never changed in place: no copy needed

    def _set_base(self, state):
        self.rows, self.successes, self.failures = state

    def _apply(self, evidence, indices, successes, trials):
        rows, wins, losses = evidence
        return self.merge(rows, wins.copy(), losses.copy(), indices, successes, trials)[:3]

    def merge(self, rows, wins, losses, indices, successes, trials):
        """One chunk's outcomes on top of the sparse evidence ``(rows, wins, losses)``: ``wins`` and ``losses``
        are updated in place where a row was observed before; rows seen for the first time are inserted in
        order (new arrays). Returns ``(rows, wins, losses, at)``, ``at`` the positions in the old arrays where
        the new rows went (``np.insert``'s). O(observed rows) copies, no sort (a chunk's prompts are distinct,
        since draws are without replacement, and few)."""
        keep = trials > 0
        order = np.argsort(indices[keep], kind="stable")
        indices, successes = indices[keep][order], successes[keep][order]
        failures = trials[keep][order] - successes
        at = np.searchsorted(rows, indices)
        present = np.zeros(indices.size, dtype=bool)
        inside = at < rows.size
        present[inside] = rows[at[inside]] == indices[inside]
        hit = at[present]
        wins[hit] = self.decay * wins[hit] + successes[present]
        losses[hit] = self.decay * losses[hit] + failures[present]
        fresh = ~present
        if not fresh.any():
            return rows, wins, losses, at[fresh]
        at = at[fresh]
        return (
            insert_sorted(rows, at, indices[fresh]),
            insert_sorted(wins, at, successes[fresh]),
            insert_sorted(losses, at, failures[fresh]),
            at,
        )

    def evidence_through(self, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(rows, successes, failures)`` after every observation made at steps <= ``step`` (sparse, sorted)."""
        return self.state_through(step)

    # -- checkpoints --------------------------------------------------------------------------------------------
    def state_dict(self) -> tuple[dict, dict[str, np.ndarray]]:
        meta, arrays = self._log_state()
        settings = {
            "prior_strength": self.prior_strength,
            "decay": self.decay,
            "success_threshold": self.success_threshold,
        }
        evidence = {
            "posterior_rows": self.rows,
            "posterior_successes": self.successes,
            "posterior_failures": self.failures,
        }
        return {**settings, **meta}, {**evidence, **arrays}

    def load_state_dict(self, meta: dict, arrays: dict[str, np.ndarray], last_chunk_max: int) -> None:
        for key in ("prior_strength", "decay", "success_threshold"):
            if fields.field(meta, key) != getattr(self, key):
                raise ValueError(
                    f"The checkpoint's pass-rate posterior has {key}={meta[key]!r} but this run has "
                    f"{getattr(self, key)!r}: resuming would not continue the same curriculum."
                )
        rows = fields.array(arrays, "posterior_rows", np.int64, low=0, high=self.num_rows - 1)
        if rows.size and not (np.diff(rows) > 0).all():
            raise ValueError("array 'posterior_rows' must hold distinct rows in increasing order")
        successes = fields.array(arrays, "posterior_successes", np.float64, low=0.0, size=rows.size)
        failures = fields.array(arrays, "posterior_failures", np.float64, low=0.0, size=rows.size)
        self._load_log(meta, arrays, self.num_rows, last_chunk_max)
        self.rows, self.successes, self.failures = rows, successes, failures
