"""The model-aware curricula: draws from each prompt's pass-rate belief (``belief.py``) as of the chunk's step.

- ``LearnabilitySampler`` (``curriculum="learnability"``): without replacement, ``P_i ∝ s_i^sharpness + floor``,
  s_i the probability that prompt i's next group has reward spread;
- ``ThompsonSampler`` (``curriculum="thompson"``, MoPPS-style): a pass rate sampled from every prompt's belief,
  then the k prompts whose sample lies nearest a target.

Both have two exact paths with the same distribution: one pass over every row (small datasets, or when most rows
hold evidence), and one that touches only the rows holding evidence of their own and the belief's groups (rows of
one column level without evidence share one belief, so they are exchangeable), for large datasets.
"""

from __future__ import annotations

import math

import numpy as np

from .belief import BeliefAt, PassRateBelief, PriorGroups
from .beta import Window, log_beta_lower, log_density_slope_bound, moments, spread_probability
from .samplers import CurriculumSampler

# Datasets up to this size (or where this share of rows holds evidence) are drawn by one exact pass over every row;
# larger ones touch only the rows with evidence and the groups.
_FULL_PASS_ROWS = 1 << 16
_DENSE_OBSERVED = 0.25
# Thompson's sparse path samples the pass rates of at most about this many rows without evidence per chunk (or
# twice the chunk's prompts, if more).
_WINDOW_ROWS = 64
# The most steps that narrow Thompson's window (halving it, at worst, 2^-128 of its radius).
_SPLIT_STEPS = 128
# Rounds of uniform proposals that put free rows on a chunk's slots before a group's free rows are listed.
_PROPOSAL_ROUNDS = 8


class PassRateSampler(CurriculumSampler):
    """Base of the model-aware curricula: the belief as of a step (every observation made at steps <=
    ``step - update_delay_steps``, faded to that step).

    Args:
        belief (`PassRateBelief`): The per-prompt belief, fed by the trainer.
        Other arguments: see ``CurriculumSampler`` (the difficulty is optional: without one there are no
            pseudo-observations and every prompt is every other's peer).
    """

    def __init__(self, layout, difficulty=None, *, belief: PassRateBelief, **kwargs):
        self.belief = belief
        self._belief_cache: tuple | None = None  # (key, BeliefAt): a draw and its description share one
        super().__init__(layout, difficulty, **kwargs)

    def groups_at(self, step: int) -> PriorGroups:
        """The rows grouped by the column level in force at ``step`` (cached per difficulty version)."""

        def grouped(values: np.ndarray | None) -> PriorGroups:
            return self.belief.groups(values)

        if not self.has_difficulty:
            cached = self._indexes.get(("flat-groups",))
            if cached is None:
                cached = grouped(None)
                self._remember(("flat-groups",), cached)
            return cached
        return self.index_at(step, grouped)

    def belief_at(self, step: int) -> BeliefAt:
        """The belief in force at ``step``: the one at the last step whose rewards are in (``update_delay_steps``
        before), every piece of evidence in it, the column's too, faded to that step."""
        through = step - self.update_delay_steps
        groups = self.groups_at(step)
        key = (through, self.belief.through_key(through), self.belief.restores, id(groups))
        if self._belief_cache is None or self._belief_cache[0] != key:
            self._belief_cache = (key, self.belief.at(through, groups))
        return self._belief_cache[1]

    def full_alpha_beta(self, step: int) -> tuple[np.ndarray, np.ndarray]:
        """Every row's belief parameters at ``step`` (O(rows): for small datasets and tests)."""
        return self.belief_at(step).full()

    def describe(self, step, indices):
        mean, std = moments(*self.belief_at(step).of(indices))
        return {"pass_rate": mean, "pass_rate_std": std}

    def _dense(self, belief: BeliefAt) -> bool:
        n = self.layout.num_rows
        return n <= _FULL_PASS_ROWS or belief.rows.size > _DENSE_OBSERVED * n

    def settings(self):
        return {**super().settings(), **self.belief.settings()}

    def state_dict(self):
        meta, arrays = super().state_dict()
        meta["belief"], belief_arrays = self.belief.state_dict()
        arrays.update(belief_arrays)
        return meta, arrays

    def load_state_dict(self, meta, arrays, completed_steps=None):
        super().load_state_dict(meta, arrays, completed_steps)
        if "belief" not in meta:
            raise ValueError("field 'belief' is missing: the checkpoint holds no pass-rate belief")
        self.belief.load_state_dict(
            meta["belief"], arrays, self.last_chunk_through(completed_steps), self.last_step_through(completed_steps)
        )
        self._belief_cache = None


class LearnabilitySampler(PassRateSampler):
    """``curriculum="learnability"``: each chunk without replacement with ``P_i ∝ s_i^sharpness + floor``, s_i
    the probability under the belief that prompt i's next group of G completions has reward spread
    (``beta.spread_probability``: ``1 - E[p^G] - E[(1 - p)^G]``). GRPO learns only from groups whose rewards
    differ; a prompt solved always or never gives none, and s_i says how likely it is to give one, with the
    belief's uncertainty in it (an unseen prompt is worth exploring, one solved 8 of 8 times a step ago much
    less). The sharpness (6 by default: it selected better than 3 in every scenario of
    ``benchmarks/selection_simulation.py``) lets a few real outcomes move a prompt far from the unseen ones. The
    floor keeps every prompt reachable.

    The draw is exact sequential sampling without replacement. Large datasets never pay a pass over every row:
    rows without evidence of their own are drawn by group (its free rows times their shared weight), then
    uniformly within it; rows with evidence from their own weights.

    Args:
        floor (`float`, defaults to `0.01`): The weight floor (> 0), against weights in [0, 1].
        sharpness (`float`, defaults to `6.0`): The exponent of the spread probability (> 0; 1: the probability
            itself).
        Other arguments: see ``PassRateSampler``.
    """

    strategy = "learnability"

    def __init__(self, layout, difficulty=None, *, floor: float = 0.01, sharpness: float = 6.0, **kwargs):
        if not 0.0 < floor < math.inf:
            raise ValueError(f"curriculum_learnability_floor must be a finite number > 0, got {floor}.")
        if not 0.0 < sharpness < math.inf:
            raise ValueError(f"curriculum_learnability_sharpness must be a finite number > 0, got {sharpness}.")
        self.floor, self.sharpness = float(floor), float(sharpness)
        super().__init__(layout, difficulty, **kwargs)

    def weight(self, alpha, beta) -> np.ndarray:
        """A row's draw weight from its belief ``Beta(alpha, beta)``."""
        return spread_probability(alpha, beta, self.layout.num_generations) ** self.sharpness + self.floor

    def settings(self):
        return {**super().settings(), "floor": self.floor, "sharpness": self.sharpness}

    def draw(self, global_chunk, step, total_steps, rng):
        belief = self.belief_at(step)
        k = self.layout.prompts_per_chunk
        if self._dense(belief):
            keys = np.log(self.weight(*belief.full())) + rng.gumbel(size=self.layout.num_rows)
            top = np.argpartition(-keys, k - 1)[:k]
            return top[np.argsort(-keys[top], kind="stable")], None
        return self._sparse_draw(belief, k, rng), None

    def _sparse_draw(self, belief: BeliefAt, k: int, rng) -> np.ndarray:
        """Sequential sampling without replacement from the rows with evidence (their weights) and the groups'
        free rows (their group's weight each): a drawn row with evidence is redrawn (rejection; k is small); a
        group's free rows are exchangeable, so a draw only counts which group it fell in, and distinct free rows
        of each group are put on those slots afterwards, uniformly."""
        rows, groups = belief.rows, belief.groups
        weight = self.weight(belief.alpha, belief.beta)
        group_weight = self.weight(belief.group_alpha, belief.group_beta)
        free = belief.group_free.astype(np.float64)
        cumulative = np.cumsum(weight)
        observed_left = float(cumulative[-1]) if rows.size else 0.0
        taken: set[int] = set()
        picked = np.zeros(k, dtype=np.int64)
        slot_group = np.full(k, -1, dtype=np.int64)  # the group of a slot filled by a free row
        for slot in range(k):
            group_mass = free * group_weight
            group_left = float(group_mass.sum())
            if len(taken) == rows.size:
                observed_left = 0.0
            if rng.random() * (observed_left + group_left) < observed_left:
                while True:
                    position = int(np.searchsorted(cumulative, rng.random() * cumulative[-1], "right"))
                    position = min(position, rows.size - 1)
                    if position not in taken:
                        break
                taken.add(position)
                observed_left = max(observed_left - float(weight[position]), 0.0)
                picked[slot] = rows[position]
            else:
                g = int(np.searchsorted(np.cumsum(group_mass), rng.random() * group_left, "right"))
                g = min(g, group_mass.size - 1)
                free[g] -= 1
                slot_group[slot] = g
        slots = np.flatnonzero(slot_group >= 0)
        if slots.size:
            picked[slots] = _free_rows_for_slots(groups, slot_group[slots], rows, rng)
        return picked


class ThompsonSampler(PassRateSampler):
    """``curriculum="thompson"`` (MoPPS-style): per chunk, ``theta_i ~ Beta(alpha_i, beta_i)`` from the chunk's own
    generator, then the k prompts whose theta lies nearest ``target`` (default 0.5, where p (1 - p) peaks).

    Large datasets never sample every row. The rows of a group without evidence share one belief, so how many of
    them fall within distance r of the target is Binomial(free rows, P(|theta - target| <= r)) and, given that
    count, their thetas are independent draws truncated to the window. A window that holds at least k free rows
    holds the chunk: it is found by widening a first guess (from the groups' densities at the target) while it
    holds fewer, and narrowing it while it holds more than about ``_WINDOW_ROWS`` (or 2k), each step splitting the
    rows of a band by their conditional probabilities (exact); only the window's rows are sampled (by rejection
    from the uniform in a window narrow against their belief, as at a million rows, else by the inverse CDF:
    ``beta.Window``) and put on random free rows of their groups. The rows with evidence compete within the
    window: the few whose Thompson sample falls inside are drawn exactly by thinning (``_rows_within``), not by
    sampling every one.
    A window that cannot be narrowed below 1e-12 of its radius (rows tied at one pass rate, as a level solved alike
    is under its peers) keeps a uniform share of its band's rows, free or with evidence, up to that limit: their
    order there is a tie far below any difference of pass rate.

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

    def settings(self):
        return {**super().settings(), "target": self.target}

    def draw(self, global_chunk, step, total_steps, rng):
        belief = self.belief_at(step)
        k = self.layout.prompts_per_chunk
        if self._dense(belief):
            distance = np.abs(rng.beta(*belief.full()) - self.target)
            top = np.argpartition(distance, k - 1)[:k]
            return top[np.argsort(distance[top], kind="stable")], None
        return self._sparse_draw(belief, k, rng), None

    def _sparse_draw(self, belief: BeliefAt, k: int, rng) -> np.ndarray:
        t = self.target
        active = np.flatnonzero(belief.group_free > 0)
        a, b = belief.group_alpha[active], belief.group_beta[active]
        free = belief.group_free[active].astype(np.int64)
        window = Window(a, b, t)
        widest = max(t, 1.0 - t)  # every pass rate lies within it of the target
        # A window of free rows holding at least k of them holds the chunk: the rows with evidence compete within
        # it afterwards. A first guess where about 2k free rows are expected (the densities near the target).
        rate = 2.0 * float((free * np.exp(window.log_density_at_target)).sum())
        outer_r = min(widest, 2.0 * k / rate) if rate > 0 else widest
        outer = rng.binomial(free, window.band(0.0, outer_r))
        inner_r, inner = 0.0, np.zeros_like(outer)
        while outer.sum() < k and outer_r < widest:  # widen: the rows beyond, by their conditional chance
            wider = min(widest, 4.0 * outer_r)
            beyond = window.outside(outer_r)
            chance = np.divide(window.band(outer_r, wider), beyond, out=np.zeros_like(beyond), where=beyond > 0)
            inner_r, inner = outer_r, outer
            outer_r, outer = wider, outer + rng.binomial(free - outer, chance.clip(0.0, 1.0))
        # narrow: split the band between the radii (fewer than k within inner_r, k within outer_r) where about 2k
        # rows are expected (at least 1/64 of the band), reaching twice as far after each split that found too few:
        # rows piled far from the target (a level solved alike, a 0/1 column) are then reached in a few steps
        limit, streak = max(_WINDOW_ROWS, 2 * k), 0
        for _ in range(_SPLIT_STEPS):
            band = outer - inner
            if outer.sum() <= limit or outer_r - inner_r <= 1e-12 * outer_r:
                break
            share = min(max((2 * k - int(inner.sum())) / max(int(band.sum()), 1), 1 / 64) * 2.0**streak, 0.5)
            middle_r = inner_r + share * (outer_r - inner_r)
            split = np.flatnonzero(band > 0)
            chance = np.zeros(band.size)
            whole = window.band(inner_r, outer_r, split)
            chance[split] = np.divide(
                window.band(inner_r, middle_r, split), whole, out=np.zeros_like(whole), where=whole > 0
            )
            middle = inner + rng.binomial(band, chance.clip(0.0, 1.0))
            if middle.sum() >= k:
                outer_r, outer, streak = middle_r, middle, 0
            else:
                inner_r, inner, streak = middle_r, middle, streak + 1
        kept_share = 1.0  # of the band's rows, free or with evidence, whose pass rates are sampled
        if outer.sum() > limit:  # a band 1e-12 of its radius wide and still too full: its rows tie far below any
            # difference of pass rate, so which come first is a uniform choice: a uniform share of them, sampled
            band = outer - inner
            kept = rng.multivariate_hypergeometric(band, limit - int(inner.sum()))
            kept_share, outer = kept.sum() / band.sum(), inner + kept
        # the window's free rows: `inner` within inner_r, the rest of `outer` in the band beyond it
        centre = np.repeat(np.arange(active.size), inner)
        ring = np.repeat(np.arange(active.size), outer - inner)
        label = np.concatenate([centre, ring])
        theta = np.concatenate([window.sample(centre, 0.0, inner_r, rng), window.sample(ring, inner_r, outer_r, rng)])
        own_theta, own_rows = self._rows_within(belief, outer_r, rng)
        if kept_share < 1.0:  # the rows with evidence in the band are thinned alike
            keep = (np.abs(own_theta - t) <= inner_r) | (rng.random(own_theta.size) < kept_share)
            own_theta, own_rows = own_theta[keep], own_rows[keep]
        distance = np.concatenate([np.abs(theta - t), np.abs(own_theta - t)])
        is_free = np.concatenate([np.ones(label.size, dtype=bool), np.zeros(own_rows.size, dtype=bool)])
        source = np.concatenate([active[label], own_rows])
        top = np.argpartition(distance, k - 1)[:k]
        top = top[np.argsort(distance[top], kind="stable")]
        chosen = source[top].copy()
        slots = np.flatnonzero(is_free[top])  # free rows of their groups, uniformly
        if slots.size:
            chosen[slots] = _free_rows_for_slots(belief.groups, chosen[slots], belief.rows, rng)
        return chosen

    def _rows_within(self, belief: BeliefAt, radius: float, rng) -> tuple[np.ndarray, np.ndarray]:
        """``(theta, row)`` of the rows with evidence whose Thompson sample falls within ``radius`` of the target,
        drawn exactly without sampling every row (a narrow window holds few): each row is flagged with probability
        ``width * M`` (M an upper bound of its density over the window: the kernel's peak there over a lower bound
        of its Beta function), given a uniform point of the window, kept with probability ``density / M``; a row
        whose bound exceeds 1 is sampled from its Beta directly."""
        alpha, beta, rows = belief.alpha, belief.beta, belief.rows
        if rows.size == 0:
            return np.zeros(0), rows
        low, high = max(0.0, self.target - radius), min(1.0, self.target + radius)
        width = high - low
        if low <= 0.0 or high >= 1.0:  # a window reaching an end (where the density may be unbounded): sample all
            theta = rng.beta(alpha, beta)
            keep = np.abs(theta - self.target) <= radius
            return theta[keep], rows[keep]
        # the kernel's peak over the window: at the target, plus the half-width times its largest slope there
        # (|a - 1| / x + |b - 1| / (1 - x) at the window's worst ends: the mean value theorem)
        at_target = (alpha - 1.0) * math.log(self.target) + (beta - 1.0) * math.log1p(-self.target)
        slope = log_density_slope_bound(alpha, beta, low, high)
        log_bound = at_target + radius * slope - log_beta_lower(alpha, beta)
        # flagged with probability width * exp(log_bound): an exponential variate above -log of it (no exp per row)
        log_flag = log_bound + math.log(width)
        direct = np.flatnonzero(log_flag >= 0.0)
        flagged = np.flatnonzero((log_flag < 0.0) & (rng.standard_exponential(rows.size) > -log_flag))
        x = low + width * rng.random(flagged.size)
        a, b = alpha[flagged], beta[flagged]
        exact = np.array([math.lgamma(u) + math.lgamma(v) - math.lgamma(u + v) for u, v in zip(a, b)])
        log_actual = (a - 1.0) * np.log(x) + (b - 1.0) * np.log1p(-x) - exact
        accepted = rng.random(flagged.size) < np.exp(log_actual - log_bound[flagged])
        if direct.size == 0:
            return x[accepted], rows[flagged[accepted]]
        direct_theta = rng.beta(alpha[direct], beta[direct])
        near = np.abs(direct_theta - self.target) <= radius
        theta = np.concatenate([x[accepted], direct_theta[near]])
        return theta, np.concatenate([rows[flagged[accepted]], rows[direct[near]]])


def _free_rows_for_slots(groups: PriorGroups, slot_group: np.ndarray, observed: np.ndarray, rng) -> np.ndarray:
    """One distinct row per slot, uniformly among the rows of the slot's group that hold no evidence
    (``observed``, sorted): a uniform proposal per open slot, round after round, a proposal kept unless it holds
    evidence or is a row already taken (most rows are free, so a round or two fill every slot); slots still open
    after ``_PROPOSAL_ROUNDS`` rounds (a group nearly exhausted) are filled from their group's remaining free rows,
    listed. Sequential uniform draws without replacement either way: every assignment of distinct free rows to
    the slots is equally likely."""
    picked = np.full(slot_group.size, -1, dtype=np.int64)
    taken: set[int] = set()
    open_slots = np.arange(slot_group.size)
    for _ in range(_PROPOSAL_ROUNDS):
        group = slot_group[open_slots]
        proposal = groups.members[
            groups.starts[group] + (rng.random(group.size) * groups.sizes[group]).astype(np.int64)
        ]
        free = ~_holds_evidence(proposal, observed)
        still = []
        for slot, row, ok in zip(open_slots.tolist(), proposal.tolist(), free.tolist()):
            if ok and row not in taken:
                taken.add(row)
                picked[slot] = row
            else:
                still.append(slot)
        if not still:
            return picked
        open_slots = np.asarray(still, dtype=np.int64)
    for g in np.unique(slot_group[open_slots]).tolist():
        slots = open_slots[slot_group[open_slots] == g]
        members = groups.rows_of(g)
        left = members[~_holds_evidence(members, observed) & ~np.isin(members, list(taken))]
        picked[slots] = rng.choice(left, size=slots.size, replace=False)
    return picked


def _holds_evidence(rows: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """Which of ``rows`` are among ``observed`` (sorted)."""
    if observed.size == 0:
        return np.zeros(rows.size, dtype=bool)
    return observed[np.minimum(np.searchsorted(observed, rows), observed.size - 1)] == rows
