"""Each prompt's pass-rate belief, for the model-aware curricula: what the model at step t likely scores on it.

The model moves while it trains, so every piece of evidence counts less as optimizer steps pass, whether or not
its prompt is drawn again: an observation made ``a`` steps ago weighs ``2^(-a / half_life_steps)``, and a prompt
whose newest observation is older than ``HORIZON_HALF_LIVES`` half-lives holds no evidence at all (the older groups
of a prompt observed since go on fading, already below ``2^-HORIZON_HALF_LIVES``). Prompt i's belief at step t is

    Beta(a_i + c_t n0 p0_i + W_i,   b_i + c_t n0 (1 - p0_i) + L_i)

- **the column**, ``n0 = prior_strength`` pseudo-observations at ``p0_i = 1 - d_i`` (the difficulty on the
  sampler's [0, 1] axis, rounded to ``1 / PRIOR_LEVELS``): evidence about the model at step 0, so it fades from
  step 0, ``c_t = 2^(-t / column_half_life_steps)`` (0 past ``HORIZON_HALF_LIVES`` of them, like all evidence),
  on a half-life of its own: a column scored on the starting
  model goes stale within the first steps, when the model learns how to answer at all (measured:
  ``benchmarks/selection_simulation.py``), while what training observes stays informative much longer. No
  column, or a flat one (it tells prompts apart by nothing), adds no pseudo-observations.
- **the prompt's own groups**, ``W_i`` successes and ``L_i`` failures, each faded by its age and multiplied by
  ``decay`` each time the prompt is observed again (MoPPS's per-visit forgetting): its newest group outweighs
  the older ones, which the moving model has made stale (without it, an earlier failed or split group keeps a
  prompt that is now solved looking learnable for most of a half-life);
- **its peers**, the base ``Beta(a_i, b_i)``: the other prompts of its column level (plus the neighbouring levels,
  weighted by a Gaussian kernel of width ``peer_bandwidth`` on the column's axis; without a column every prompt
  is every other's peer) as a hierarchical prior ``Beta(k mu, k (1 - mu))``: ``mu`` their faded pass rate,
  ``k`` how alike their pass rates are (a method-of-moments estimate from the prompts with evidence), capped at
  ``peer_strength`` observations and at the peers' own evidence. When training shows that a level has been
  learnt, alike on its prompts, that level's prompts not drawn since move with it; a level of prompts solved or
  failed all-or-nothing stays near Jeffreys' Beta(1/2, 1/2), the base where peers tell nothing.

Rows sharing a column level and holding no evidence of their own share one belief (``BeliefAt.group_*``), so a
draw over a million rows touches the rows with evidence (bounded by the horizon) and the levels (at most
``PRIOR_LEVELS + 1``), never every row. Evidence is logged by step (``step_log.py``) for exact delayed updates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import checkpoint_fields as fields
from .beta import JEFFREYS
from .step_log import StepKeyedLog

# A row whose newest evidence is older than this many half-lives (a weight below 2^-6: a group of 8 completions
# worth an eighth of one) holds none: the rows with evidence are then those observed within the horizon, however
# long the run.
HORIZON_HALF_LIVES = 6
# The most ages a fade table holds (half a megabyte): half-lives up to ~10,900 steps, far beyond any run's.
_FADE_TABLE_AGES = 1 << 16


def _insert_sorted(arrays: tuple[np.ndarray, ...], at: np.ndarray, values: tuple) -> tuple[np.ndarray, ...]:
    """``np.insert(array, at, value)`` for each of several equally long arrays and the same few non-decreasing
    positions ``at``: the slots computed once, then one masked copy per array (under a quarter of ``np.insert``'s
    cost on the belief's arrays, where it runs every chunk)."""
    slots = at + np.arange(at.size)
    kept = np.ones(arrays[0].size + at.size, dtype=bool)
    kept[slots] = False
    merged = []
    for array, value in zip(arrays, values):
        out = np.empty(kept.size, dtype=array.dtype)
        out[kept], out[slots] = array, value
        merged.append(out)
    return tuple(merged)


def _faded(age, half_life: float | None) -> np.ndarray:
    """``2^(-age / half_life)`` (age clipped at 0), 0 past ``HORIZON_HALF_LIVES`` half-lives; 1 without one."""
    age = np.maximum(np.asarray(age, dtype=np.float64), 0.0)
    if half_life is None:
        return np.ones_like(age)
    weight = np.exp2(-age / half_life)
    beyond = age > math.ceil(HORIZON_HALF_LIVES * half_life)
    return np.where(beyond, 0.0, weight) if beyond.any() else weight


def _fade_by_age(half_life: float | None) -> np.ndarray | None:
    """``_faded`` of every whole age from 0 to one step past the horizon (0 there); None without a half-life, or
    with one so long that the table would outgrow ``_FADE_TABLE_AGES`` (the ages are then faded one by one).
    Evidence ages are whole optimizer steps, so fading them is a lookup: the same values, bit for bit, for a
    fraction of an ``exp2`` over every row with evidence at every draw."""
    if half_life is None or math.ceil(HORIZON_HALF_LIVES * half_life) + 2 > _FADE_TABLE_AGES:
        return None
    return _faded(np.arange(math.ceil(HORIZON_HALF_LIVES * half_life) + 2), half_life)


def _faded_lookup(age, by_age: np.ndarray | None, half_life: float | None):
    """``_faded(age, half_life)`` from its table ``by_age`` (``_fade_by_age``) where the ages are whole."""
    age = np.asarray(age)
    if by_age is None or age.dtype.kind not in "iu":
        return _faded(age, half_life)
    return by_age[np.minimum(np.maximum(age, 0), by_age.size - 1)]


@dataclass(frozen=True)
class PriorGroups:
    """The rows grouped by column level, built once per difficulty version.

    Attributes:
        level (`np.ndarray`): Each group's prior pass rate p0 (``1 - difficulty``, rounded).
        informative (`bool`): False without a column or with a flat one: no pseudo-observations.
        group_of_row (`np.ndarray`): Each row's group.
        members (`np.ndarray`): Every row, grouped: group g is ``members[starts[g]:][:sizes[g]]``.
        starts, sizes (`np.ndarray`): Where each group's rows lie in ``members``, and how many.
        kernel (`np.ndarray`): ``(groups, groups)`` weights of each level's evidence in another's peers (ones on
            the diagonal).
    """

    level: np.ndarray
    informative: bool
    group_of_row: np.ndarray
    members: np.ndarray
    starts: np.ndarray
    sizes: np.ndarray
    kernel: np.ndarray

    def rows_of(self, group: int) -> np.ndarray:
        start = int(self.starts[group])
        return self.members[start : start + int(self.sizes[group])]


def prior_groups(difficulty: np.ndarray | None, num_rows: int, bandwidth: float, levels: int) -> PriorGroups:
    """Group rows by their difficulty rounded to ``1 / levels`` (one group: no column, or a flat one)."""
    flat = difficulty is None or np.asarray(difficulty).size == 0 or np.ptp(difficulty) == 0
    if flat:
        level, group_of_row = np.array([0.5]), np.zeros(num_rows, dtype=np.int64)
    else:
        p0 = np.round((1.0 - np.asarray(difficulty, dtype=np.float64)) * levels) / levels
        level, group_of_row = np.unique(p0, return_inverse=True)
        group_of_row = group_of_row.reshape(-1).astype(np.int64)
    order = np.argsort(group_of_row, kind="stable")
    bounds = np.searchsorted(group_of_row[order], np.arange(level.size + 1))
    gaps = level[:, None] - level[None, :]
    kernel = np.exp(-0.5 * (gaps / bandwidth) ** 2) if bandwidth > 0 else np.eye(level.size)
    return PriorGroups(level, not flat, group_of_row, order, bounds[:-1], np.diff(bounds), kernel)


@dataclass(frozen=True)
class BeliefAt:
    """The belief in force at one step: the rows holding evidence of their own (sorted) with their Beta
    parameters, and each group's parameters for its rows that hold none (``group_free`` of them)."""

    step: int
    groups: PriorGroups
    rows: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    group_alpha: np.ndarray
    group_beta: np.ndarray
    group_free: np.ndarray

    def of(self, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(alpha, beta)`` of any rows."""
        indices = np.asarray(indices, dtype=np.int64)
        group = self.groups.group_of_row[indices]
        a, b = self.group_alpha[group], self.group_beta[group]
        if self.rows.size:
            at = np.minimum(np.searchsorted(self.rows, indices), self.rows.size - 1)
            seen = self.rows[at] == indices
            a[seen], b[seen] = self.alpha[at[seen]], self.beta[at[seen]]
        return a, b

    def full(self) -> tuple[np.ndarray, np.ndarray]:
        """Every row's ``(alpha, beta)`` (O(rows): for small datasets and tests)."""
        a = self.group_alpha[self.groups.group_of_row]
        b = self.group_beta[self.groups.group_of_row]
        a[self.rows], b[self.rows] = self.alpha, self.beta
        return a, b


class PassRateBelief(StepKeyedLog):
    """Per-prompt pass-rate beliefs from the group rewards TRL gathers (no extra rollouts): see the module.

    Evidence: each completion of an observed group adds a success and a failure of weights ``r`` and ``1 - r``,
    with ``r`` the completion's normalised reward (the default: it needs no threshold and is exactly the
    pass/fail count for a binary reward) or ``r = 1[reward >= threshold]`` when a ``success_threshold`` is set.
    It is kept for the rows observed within the horizon only (sorted sparse arrays: successes, failures and
    squared-weight trials, each faded to the step the row was last observed at, and that step), so every operation
    costs O(those rows).

    Args:
        num_rows (`int`): Rows of the training set.
        prior_strength (`float`, defaults to `2.0`): Pseudo-observations n0 behind the column (>= 0).
        half_life_steps (`float` or `None`, defaults to `64.0`): Optimizer steps after which an observed group
            counts half (> 0); `None`: what training observes never fades with the steps.
        column_half_life_steps (`float` or `None`, defaults to `8.0`): The same for the column's
            pseudo-observations, from step 0 (> 0); `None`: the column never fades.
        decay (`float`, defaults to `0.5`): Weight of a prompt's earlier evidence each time it is observed again,
            in (0, 1] (1: none beyond the fading in steps).
        peer_strength (`float`, defaults to `8.0`): The most observations a prompt's peers are worth in its
            belief (0: no pooling, Jeffreys' prior as the base; else >= 1: peers that tell anything are worth at
            least the one observation of Jeffreys' prior they replace).
        peer_bandwidth (`float`, defaults to `0.05`): Width of the kernel over the column's [0, 1] axis that
            weighs neighbouring levels' evidence in a prompt's peers (>= 0; 0: its own level only).
        success_threshold (`float` or `None`): Reward (in reward units) at or above which a completion counts as
            solved; `None`: fractional successes from the normalised reward.
    """

    PRIOR_LEVELS = 64
    ARRAYS = (("indices", np.int64), ("wins", np.float64), ("trials", np.float64))
    PREFIX = "belief"
    SETTINGS = (
        "prior_strength",
        "half_life_steps",
        "column_half_life_steps",
        "decay",
        "peer_strength",
        "peer_bandwidth",
        "success_threshold",
    )

    def __init__(
        self,
        num_rows: int,
        prior_strength: float = 2.0,
        half_life_steps: float | None = 64.0,
        column_half_life_steps: float | None = 8.0,
        decay: float = 0.5,
        peer_strength: float = 8.0,
        peer_bandwidth: float = 0.05,
        success_threshold: float | None = None,
    ):
        if not 0.0 <= prior_strength <= 1e6:
            raise ValueError(f"curriculum_prior_strength must be a number in [0, 1e6], got {prior_strength}.")
        for name, value in (("half_life_steps", half_life_steps), ("column_half_life_steps", column_half_life_steps)):
            if value is not None and not 0.0 < value < math.inf:
                raise ValueError(f"curriculum_{name} must be a finite number > 0 (or None), got {value}.")
        if not 0.0 < decay <= 1.0:
            raise ValueError(f"curriculum_posterior_decay must lie in (0, 1], got {decay}.")
        if not (peer_strength == 0.0 or 1.0 <= peer_strength <= 1e6):
            raise ValueError(
                "curriculum_peer_strength must be 0 (no pooling) or in [1, 1e6] (peers are worth at least Jeffreys' "
                f"one observation), got {peer_strength}."
            )
        if not 0.0 <= peer_bandwidth < math.inf:
            raise ValueError(f"curriculum_peer_bandwidth must be a finite number >= 0, got {peer_bandwidth}.")
        super().__init__()
        self.num_rows = int(num_rows)
        self.prior_strength, self.decay = float(prior_strength), float(decay)
        self.half_life_steps = None if half_life_steps is None else float(half_life_steps)
        self.column_half_life_steps = None if column_half_life_steps is None else float(column_half_life_steps)
        self.peer_strength, self.peer_bandwidth = float(peer_strength), float(peer_bandwidth)
        self.success_threshold = success_threshold
        self.horizon_steps = (
            None if self.half_life_steps is None else math.ceil(HORIZON_HALF_LIVES * self.half_life_steps)
        )
        self._fade_by_age = _fade_by_age(self.half_life_steps)
        self._column_fade_by_age = _fade_by_age(self.column_half_life_steps)
        # folded evidence: sorted rows, successes and failures faded to the step each row was last observed at
        self.rows = np.zeros(0, dtype=np.int64)
        self.successes = np.zeros(0)
        self.failures = np.zeros(0)
        # the trials weighted by their weight squared, sum_g w_g^2 t_g: the faded pass rate's binomial noise is
        # p (1 - p) sum_g w_g^2 t_g / (sum_g w_g t_g)^2, which the peers' concentration estimate needs
        self.squared_weight_trials = np.zeros(0)
        self.last_seen = np.zeros(0, dtype=np.int64)
        self._carried: tuple | None = None  # (key, restores, state) of the last state_through

    def settings(self) -> dict:
        return {key: getattr(self, key) for key in self.SETTINGS}

    def groups(self, difficulty: np.ndarray | None) -> PriorGroups:
        """The rows grouped by column level (``difficulty`` on [0, 1]; None: one group)."""
        return prior_groups(difficulty, self.num_rows, self.peer_bandwidth, self.PRIOR_LEVELS)

    # -- fading ---------------------------------------------------------------------------------------------
    def fade(self, age) -> np.ndarray:
        """The weight of an observed group ``age`` steps old (``2^(-age / half_life)``; 0 beyond the horizon; 1
        when nothing fades)."""
        return _faded_lookup(age, self._fade_by_age, self.half_life_steps)

    def column_weight(self, step: int) -> float:
        """What the column's pseudo-observations count at ``step`` (they describe step 0)."""
        return float(_faded_lookup(step, self._column_fade_by_age, self.column_half_life_steps))

    # -- evidence -------------------------------------------------------------------------------------------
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

    def _check_observation(self, values):
        _, wins, trials = values
        if not (np.isfinite(wins).all() and np.isfinite(trials).all()):
            return "successes and trials must be finite"
        if (wins < 0).any() or (wins > trials * (1 + 1e-9) + 1e-9).any():
            at = int(np.flatnonzero((wins < 0) | (wins > trials * (1 + 1e-9) + 1e-9))[0])
            return f"successes must lie in [0, trials], got {float(wins[at])} of {float(trials[at])}"
        return None

    def _base(self, copy):
        state = (self.rows, self.successes, self.failures, self.squared_weight_trials, self.last_seen)
        return tuple(a.copy() for a in state) if copy else state

    def _set_base(self, state):
        self.rows, self.successes, self.failures, self.squared_weight_trials, self.last_seen = state

    def _apply(self, evidence, step, indices, successes, trials):
        """One chunk's outcomes at ``step`` on top of the sparse evidence: a row seen before keeps its evidence
        faded by the steps since it was last seen (times ``decay``) plus the new outcomes; a row seen for the first
        time is inserted in order. O(rows with evidence)."""
        rows, wins, losses, squared, last = evidence
        keep = trials > 0
        order = np.argsort(indices[keep], kind="stable")
        indices, successes = indices[keep][order], successes[keep][order]
        failures = np.maximum(trials[keep][order] - successes, 0.0)
        observed = successes + failures
        at = np.searchsorted(rows, indices)
        present = np.zeros(indices.size, dtype=bool)
        inside = at < rows.size
        present[inside] = rows[at[inside]] == indices[inside]
        hit = at[present]
        carried = self.decay * self.fade(step - last[hit])
        wins[hit] = carried * wins[hit] + successes[present]
        losses[hit] = carried * losses[hit] + failures[present]
        squared[hit] = carried * carried * squared[hit] + observed[present]
        last[hit] = step
        fresh = ~present
        if not fresh.any():
            return rows, wins, losses, squared, last
        new = (indices[fresh], successes[fresh], failures[fresh], observed[fresh], step)
        return _insert_sorted((rows, wins, losses, squared, last), at[fresh], new)

    def fold(self, through_step: int) -> None:
        """Merge observations at steps <= ``through_step`` into the base, and drop the rows whose evidence is past
        the horizon for every step a draw can still be at (>= ``through_step``): they count as none already. When
        the state the last draw carried is exactly the base plus those observations (draws run a step or two ahead
        of the fold), it becomes the base (copied: the carried one goes on changing in place) instead of applying
        the same observations a second time; both give the same arrays, bit for bit."""
        key, carried = self.through_key(through_step), self._carried
        current = carried is not None and carried[1] == self.restores
        adopted = current and carried[0] == key and key > self.folded
        if adopted:
            self.pending = self.pending[key - self.folded :]
            self.folded = key
        else:
            super().fold(through_step)
        if current and self.horizon_steps is not None:  # the same rows leave it: still base + pending
            live = through_step - carried[2][-1] <= self.horizon_steps
            if not live.all():
                self._carried = carried = (carried[0], carried[1], tuple(a[live] for a in carried[2]))
        if adopted:  # already past the horizon's rows
            self._set_base(tuple(a.copy() for a in carried[2]))
        elif self.horizon_steps is not None and self.rows.size:
            live = through_step - self.last_seen <= self.horizon_steps
            if not live.all():
                self._set_base(tuple(a[live] for a in self._base(copy=False)))

    def state_through(self, step: int):
        """The evidence after every observation made at steps <= ``step``: the state of the previous call carried
        forward when it can be (draws come step after step, so that is one more observation, not the base plus all
        pending ones), else rebuilt from the base; both give the same arrays, bit for bit."""
        key = self.through_key(step)
        carried = self._carried
        if carried is not None and carried[1] == self.restores and self.folded <= carried[0] <= key:
            state = carried[2]
            for observed, *arrays in self.pending[carried[0] - self.folded : key - self.folded]:
                state = self._apply(state, observed, *arrays)
        else:
            state = super().state_through(step)
        self._carried = (key, self.restores, state)
        return state

    def evidence_through(self, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(rows, successes, failures)`` of every observation made at steps <= ``step``, faded to ``step``
        (rows whose evidence is past the horizon left out)."""
        return self._faded_evidence(step)[:3]

    def _faded_evidence(self, step: int) -> tuple[np.ndarray, ...]:
        """``evidence_through`` and each row's squared-weight trials faded to ``step`` (by the weight squared)."""
        rows, wins, losses, squared, last = self.state_through(step)
        weight = self.fade(step - last)
        live = weight > 0
        if not live.all():
            # the carried state keeps them (it stays the base plus the pending observations, for the fold); the
            # next fold drops them from the base, past the horizon for every later step
            rows, wins, losses, squared, weight = rows[live], wins[live], losses[live], squared[live], weight[live]
        return rows, wins * weight, losses * weight, squared * (weight * weight)

    # -- the belief at a step -------------------------------------------------------------------------------
    def at(self, step: int, groups: PriorGroups) -> BeliefAt:
        """The belief from every observation made at steps <= ``step``, faded to ``step``."""
        rows, wins, losses, squared = self._faded_evidence(step)
        group = groups.group_of_row[rows]
        count = groups.level.size
        prompts = np.bincount(group, minlength=count)  # per level, its rows with evidence
        column = self.prior_strength * self.column_weight(step) if groups.informative else 0.0
        if self.peer_strength > 0 and rows.size:
            sums = self._level_sums(groups, group, prompts, wins, losses, squared)
            peer_wins, peer_losses = sums[3], sums[1] - sums[3]
            # what peers can be worth: their concentration (NaN: unknown) capped by peer_strength
            kappa = self._peer_concentration(sums)
            cap = np.minimum(kappa, self.peer_strength)  # NaN stays NaN
            group_alpha, group_beta = self._peer_prior(peer_wins, peer_losses, cap)
            # a row's peers are the others: its own evidence (weight 1 on the diagonal) taken out
            row_alpha, row_beta = self._peer_prior(
                np.maximum(peer_wins[group] - wins, 0.0), np.maximum(peer_losses[group] - losses, 0.0), cap[group]
            )
        else:
            group_alpha, group_beta = np.full(count, JEFFREYS), np.full(count, JEFFREYS)
            row_alpha, row_beta = np.full(rows.size, JEFFREYS), np.full(rows.size, JEFFREYS)
        if column > 0:  # (past the column's horizon it adds nothing: the same sums without it)
            column_alpha, column_beta = column * groups.level, column * (1.0 - groups.level)
            row_alpha, row_beta = row_alpha + column_alpha[group], row_beta + column_beta[group]
            group_alpha, group_beta = group_alpha + column_alpha, group_beta + column_beta
        free = groups.sizes - prompts
        return BeliefAt(step, groups, rows, row_alpha + wins, row_beta + losses, group_alpha, group_beta, free)

    @staticmethod
    def _level_sums(groups: PriorGroups, group, prompts, wins, losses, squared) -> np.ndarray:
        """Per level, kernel-weighted over the neighbouring levels: prompts with evidence, (faded) trials ``n``,
        ``n^2``, successes, ``n * rate^2``, each rate's noise in trials ``q / n`` (``q`` its squared-weight trials:
        1 per prompt when nothing is faded) and ``q`` (rows ``0..6``); ``prompts`` the levels' rows with evidence."""
        count = groups.level.size
        trials = wins + losses
        observed = trials > 0
        squared_rate_trials = np.divide(wins * wins, trials, out=np.zeros_like(trials), where=observed)
        noise = np.divide(squared, trials, out=np.zeros_like(trials), where=observed)
        values = (trials, trials * trials, wins, squared_rate_trials, noise, squared)
        sums = [prompts.astype(np.float64)]
        sums += [np.bincount(group, v, minlength=count) for v in values]
        return np.stack(sums) @ groups.kernel.T

    @staticmethod
    def _peer_concentration(sums: np.ndarray) -> np.ndarray:
        """Each level's concentration kappa, ``theta ~ Beta(kappa mu, kappa (1 - mu))`` over its prompts, from the
        prompts with evidence by the method of moments (the spread of their observed rates beyond binomial noise;
        the neighbouring levels' moments weighted in by the kernel: ``sums`` from ``_level_sums``). Peers that agree
        (a level learnt, or failed, alike on every prompt) give a large kappa, peers that differ (solved and
        unsolved prompts mixed) a small one; NaN where fewer than two prompts hold evidence (nothing to tell).
        kappa describes the level: every prompt with evidence counts in it, the one whose base it becomes too.

        A faded rate ``p_i`` (faded trials ``n_i``, squared-weight trials ``q_i``) has binomial noise
        ``p (1 - p) / nu_i``, ``nu_i = n_i^2 / q_i`` its effective trials: fading shrinks ``n_i`` but not the noise
        of the completions behind it, so the noise is counted in ``q_i``, not in ``n_i`` (which would read faded
        evidence as noisier than it is and overstate kappa). With ``v_i = 1 / nu_i``:
        ``E[sum n_i (p_i - mean)^2] = mean (1 - mean) (s + rho (n - n2 / n - s))``, ``s = sum n_i v_i - sum q_i / n``,
        ``rho = 1 / (1 + kappa)``; unfaded (``q_i = n_i``) ``s = m - 1``, the classic estimate."""
        prompts, n, n2, x, weighted_square, noise, squared = sums
        mean = np.divide(x, n, out=np.zeros_like(n), where=n > 0)
        spread = weighted_square - n * mean * mean  # sum of n_i (p_i - mean)^2
        variance = mean * (1.0 - mean)
        expected_noise = noise - np.divide(squared, n, out=np.zeros_like(n), where=n > 0)
        room = n - np.divide(n2, n, out=np.zeros_like(n), where=n > 0) - expected_noise
        informative = (prompts >= 2.0 - 1e-9) & (room > 1e-9)
        excess = np.divide(spread, variance, out=np.zeros_like(spread), where=variance > 1e-12) - expected_noise
        rho = np.divide(excess, room, out=np.ones_like(room), where=informative).clip(0.0, 1.0)
        kappa = np.divide(1.0, rho, out=np.full_like(rho, np.inf), where=rho > 0) - 1.0
        return np.where(informative, kappa, np.nan)

    @staticmethod
    def _peer_prior(peer_wins, peer_losses, cap) -> tuple[np.ndarray, np.ndarray]:
        """The prompts' base belief from their peers, ``Beta(k mu, k (1 - mu))``: ``mu`` the peers' pass rate
        (Jeffreys-smoothed), ``k`` their concentration ``cap`` (already capped by ``peer_strength``; NaN: unknown)
        capped again by the peers' own evidence, and at least Jeffreys' 1 in all; Jeffreys' Beta(1/2, 1/2) where the
        peers tell nothing."""
        evidence = peer_wins + peer_losses
        known = (evidence > 0) & ~np.isnan(cap)
        worth = np.maximum(np.fmin(cap, evidence), 2 * JEFFREYS)  # fmin: NaN (unknown) rows are replaced below
        share = (peer_wins + JEFFREYS) / (evidence + 2 * JEFFREYS)
        if known.all():  # the usual case once training has observed a few groups
            alpha = worth * share
            return alpha, worth - alpha
        alpha = np.where(known, worth * share, JEFFREYS)
        return alpha, np.where(known, worth, 2 * JEFFREYS) - alpha

    # -- checkpoints ----------------------------------------------------------------------------------------
    def state_dict(self) -> tuple[dict, dict[str, np.ndarray]]:
        meta, arrays = self._log_state()
        # copies: later folds change the evidence in place, which would change a state dict held in memory
        names = ("rows", "successes", "failures", "squared_weight_trials", "last_seen")
        evidence = {f"belief_{name}": array for name, array in zip(names, self._base(copy=True))}
        return {**self.settings(), **meta}, {**evidence, **arrays}

    def load_state_dict(
        self, meta: dict, arrays: dict[str, np.ndarray], last_chunk_max: int, last_step_max: int
    ) -> None:
        for key in self.SETTINGS:
            if fields.field(meta, key) != getattr(self, key):
                raise ValueError(
                    f"The checkpoint's pass-rate belief has curriculum {key}={meta[key]!r} but this run has "
                    f"{getattr(self, key)!r}: resuming would not continue the same curriculum."
                )
        self._load_log(meta, arrays, self.num_rows, last_chunk_max, last_step_max)
        rows = fields.array(arrays, "belief_rows", np.int64, low=0, high=self.num_rows - 1)
        if rows.size and not (np.diff(rows) > 0).all():
            raise ValueError("array 'belief_rows' must hold distinct rows in increasing order")
        successes = fields.array(arrays, "belief_successes", np.float64, low=0.0, size=rows.size)
        failures = fields.array(arrays, "belief_failures", np.float64, low=0.0, size=rows.size)
        if "belief_squared_weight_trials" not in arrays:
            raise ValueError(
                "the pass-rate belief holds no squared-weight trials (array 'belief_squared_weight_trials'): it was "
                "written by an earlier trl-curriculum, before the belief counted them for the peers' concentration, "
                "and what they would hold cannot be rebuilt from the faded totals. Resume with the version that "
                "wrote it, or start the curriculum afresh."
            )
        squared = fields.array(arrays, "belief_squared_weight_trials", np.float64, low=0.0, size=rows.size)
        above = squared > (successes + failures) * (1 + 1e-9) + 1e-9  # every weight is at most 1
        if above.any():
            at = int(np.flatnonzero(above)[0])
            raise ValueError(
                f"array 'belief_squared_weight_trials' holds {squared[at]!r} at position {at}, more than that row's "
                f"trials {successes[at] + failures[at]!r}"
            )
        empty = successes + failures <= 0  # a row enters the evidence with its trials, and they only fade
        if empty.any():
            raise ValueError(
                f"array 'belief_rows' holds row {int(rows[empty][0])} with no trials (successes + failures 0)"
            )
        last_seen = fields.array(arrays, "belief_last_seen", np.int64, low=0, high=self.last_step, size=rows.size)
        if self.pending and last_seen.size and int(last_seen.max()) >= self.pending[0][0]:
            raise ValueError(
                f"array 'belief_last_seen' holds step {int(last_seen.max())}, not before the first pending "
                f"observation (step {self.pending[0][0]}): the folded evidence must come before what is still pending"
            )
        self._set_base((rows, successes, failures, squared, last_seen))
