"""The observed rows' pass-rate posterior as a draw needs it, carried forward one chunk at a time.

A model-aware draw at step t needs, for every row observed so far, its posterior ``Beta(alpha, beta)`` as of
``t - update_delay_steps`` and the values its curriculum derives from it (learnability's weights, Thompson's
density bounds). Between two consecutive steps only the rows of a chunk or two change, so ``ObservedPosterior``
keeps those arrays and applies each new observation of ``PassRatePosterior``'s log to them in place: O(chunk)
arithmetic and one insertion per array for the rows seen for the first time, instead of rebuilding
O(observed rows) arrays (and gathering every observed row's prior from the whole dataset) at every draw.

It is a cache of the log, never state of its own: it is rebuilt from ``PassRatePosterior.evidence_through``
whenever it cannot be carried forward (the first draw, a new difficulty prior, a step earlier than its own,
observations the log has folded already, or a checkpoint loaded into the log since), and the rebuilt arrays are
bit-identical to the carried ones (the same elementwise operations on the same values), so a resumed run draws
exactly what the uninterrupted one drew.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import numpy as np

from .online import PassRatePosterior, insert_sorted

if TYPE_CHECKING:
    from .samplers import PriorIndex

RowValues = Callable[[np.ndarray, np.ndarray], dict[str, np.ndarray]]


class ObservedPosterior:
    """Sorted observed rows with their evidence, posterior parameters and derived values, as of one point
    (``key``: observations included) of a ``PassRatePosterior``'s log.

    Attributes:
        prior (`PriorIndex`): The prior the parameters are built on.
        key (`int`): How many of the log's observations the arrays include.
        rows (`np.ndarray`): Observed rows, increasing.
        alpha, beta (`np.ndarray`): Their posterior parameters (prior plus evidence).
        values (`dict[str, np.ndarray]`): What the curriculum derives from ``(alpha, beta)`` per row.
        prior_weight (`np.ndarray` or `None`): The rows' weights under the prior alone (curricula with weights).
        group_counts (`np.ndarray`): Observed rows per prior group.
    """

    def __init__(self, posterior: PassRatePosterior, prior: PriorIndex, row_values: RowValues, step: int):
        rows, wins, losses = posterior.evidence_through(step)
        self.posterior, self.prior, self.row_values = posterior, prior, row_values
        self.key, self.restores = posterior.through_key(step), posterior.restores
        self.rows, self.wins, self.losses = rows.copy(), wins.copy(), losses.copy()  # the log's arrays stay intact
        self.alpha, self.beta = prior.alpha0[rows] + wins, prior.beta0[rows] + losses
        self.values = row_values(self.alpha, self.beta)
        self.prior_weight = None if prior.weight0 is None else prior.weight0[rows]
        self.group_counts = np.bincount(prior.group_of_row[rows], minlength=prior.group_sizes.size)

    @classmethod
    def at(
        cls,
        cached: ObservedPosterior | None,
        posterior: PassRatePosterior,
        prior: PriorIndex,
        row_values: RowValues,
        step: int,
    ) -> ObservedPosterior:
        """The state after every observation at steps <= ``step``: ``cached`` carried forward when it can be,
        else rebuilt from the log."""
        key = posterior.through_key(step)
        same_log = cached is not None and cached.posterior is posterior and cached.restores == posterior.restores
        if same_log and cached.prior is prior:
            observations = posterior.observations(cached.key, key)
            if observations is not None:
                for indices, successes, trials in observations:
                    cached._add(indices, successes, trials)
                cached.key = key
                return cached
        return cls(posterior, prior, row_values, step)

    def _add(self, indices: np.ndarray, successes: np.ndarray, trials: np.ndarray) -> None:
        self.rows, self.wins, self.losses, at = self.posterior.merge(
            self.rows, self.wins, self.losses, indices, successes, trials
        )
        if at.size:  # room for the rows seen for the first time, filled below with the changed ones
            self.alpha, self.beta = insert_sorted(self.alpha, at, 0.0), insert_sorted(self.beta, at, 0.0)
            self.values = {name: insert_sorted(value, at, 0.0) for name, value in self.values.items()}
            fresh = self.rows[at + np.arange(at.size)]
            if self.prior_weight is not None:
                self.prior_weight = insert_sorted(self.prior_weight, at, self.prior.weight0[fresh])
            np.add.at(self.group_counts, self.prior.group_of_row[fresh], 1)
        changed = np.searchsorted(self.rows, indices[trials > 0])
        rows = self.rows[changed]
        self.alpha[changed] = self.prior.alpha0[rows] + self.wins[changed]
        self.beta[changed] = self.prior.beta0[rows] + self.losses[changed]
        for name, value in self.row_values(self.alpha[changed], self.beta[changed]).items():
            self.values[name][changed] = value
