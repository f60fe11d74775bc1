"""The Beta-distribution math the model-aware curricula share (one place, elementwise over arrays of shapes).

- ``moments``: mean and standard deviation;
- ``spread_probability``: the chance that a group of G completions has both a success and a failure, the only
  groups GRPO learns from;
- ``Window``: the probability of the pass rates whose distance to a target lies in a band, computed on the tail
  where it is small (no cancellation), and draws truncated to such a band by inverting the CDF (exact), for
  Thompson's window search;
- ``log_density``: the log density at a point.

The regularised incomplete beta function and its inverse are scipy's.
"""

from __future__ import annotations

import numpy as np
from scipy import special

# Jeffreys' Beta(1/2, 1/2), the uninformative prior of a Bernoulli rate: one pseudo-observation in all, so a
# prompt's first real outcomes decide where its belief lies.
JEFFREYS = 0.5


def moments(alpha, beta) -> tuple[np.ndarray, np.ndarray]:
    """``(mean, standard deviation)`` of Beta(alpha, beta)."""
    alpha, beta = np.asarray(alpha, dtype=np.float64), np.asarray(beta, dtype=np.float64)
    total = alpha + beta
    return alpha / total, np.sqrt(alpha * beta / (total * total * (total + 1.0)))


def spread_probability(alpha, beta, group_size: int) -> np.ndarray:
    """``P(a group of G completions has both a success and a failure)`` for ``p ~ Beta(alpha, beta)``:
    ``1 - E[p^G] - E[(1 - p)^G]``, with ``E[p^G] = prod_{j < G} (alpha + j) / (alpha + beta + j)``.

    GRPO learns nothing from a group whose rewards are all equal; this is the probability that a prompt's next
    group is not such a group (for binary rewards; a proxy for fractional ones)."""
    alpha, beta = np.asarray(alpha, dtype=np.float64), np.asarray(beta, dtype=np.float64)
    all_pass, all_fail = np.ones_like(alpha), np.ones_like(alpha)
    for j in range(int(group_size)):
        total = alpha + beta + j
        all_pass *= (alpha + j) / total
        all_fail *= (beta + j) / total
    return np.clip(1.0 - all_pass - all_fail, 0.0, 1.0)


def survival(alpha, beta, x) -> np.ndarray:
    """``P(p > x)`` for ``p ~ Beta(alpha, beta)``, as the CDF of the mirrored Beta(beta, alpha) at ``1 - x``: exact
    in the upper tail, and about ten times faster than scipy's ``betaincc``."""
    return special.betainc(beta, alpha, 1.0 - np.asarray(x, dtype=np.float64))


class Window:
    """Pass-rate windows around ``target`` for a fixed set of Beta(alpha, beta): the mass of the pass rates whose
    distance to the target lies within a radius, or in a band between two radii, and draws truncated to such a
    band. The CDF and survival function at ``target -+ r`` are computed once per radius and kept (a window search
    asks for the same radii again), and every mass is taken on the tail where it is small (no cancellation)."""

    def __init__(self, alpha, beta, target: float):
        self.alpha, self.beta = np.asarray(alpha, dtype=np.float64), np.asarray(beta, dtype=np.float64)
        self.target = float(target)
        # the shapes at both edges, for one call
        self._both = (np.concatenate((self.alpha, self.alpha)), np.concatenate((self.beta, self.beta)))
        self._edges: dict[float, tuple] = {}

    def _at(self, radius: float) -> tuple:
        """``(F, S)`` at ``target - radius`` and ``target + radius`` (each clipped to [0, 1]): four arrays."""
        cached = self._edges.get(radius)
        if cached is None:
            n = self.alpha.size
            edges = [max(self.target - radius, 0.0), min(self.target + radius, 1.0)]
            if edges[0] == edges[1]:  # radius 0: one edge, computed once
                a, b, edges = self.alpha, self.beta, edges[:1]
            else:
                a, b = self._both
            points = np.repeat(np.array(edges), n)
            below = special.betainc(a, b, points)
            above = 1.0 - below  # exact enough where below <= 0.5; the upper tail computed where it is small
            upper = below > 0.5
            if upper.any():
                above[upper] = survival(a[upper], b[upper], points[upper])
            cached = (below[:n], above[:n], below[-n:], above[-n:])
            self._edges[radius] = cached
        return cached

    def _side(self, inside, outside) -> np.ndarray:
        """Mass between an inner edge and an outer edge of one side, each ``(F, S)``, from its small tail."""
        (f_in, s_in), (f_out, s_out) = inside, outside
        from_cdf, from_sf = np.abs(f_in - f_out), np.abs(s_in - s_out)
        return np.where(np.minimum(f_in, f_out) > 0.5, from_sf, from_cdf)

    def band(self, inner: float, outer: float, subset=slice(None)) -> np.ndarray:
        """``P(inner < |p - target| <= outer)`` (``inner = 0``: the central window), for ``subset`` of the shapes."""
        fi_lo, si_lo, fi_hi, si_hi = (v[subset] for v in self._at(inner))
        fo_lo, so_lo, fo_hi, so_hi = (v[subset] for v in self._at(outer))
        left = self._side((fi_lo, si_lo), (fo_lo, so_lo))
        right = self._side((fi_hi, si_hi), (fo_hi, so_hi))
        return np.clip(left + right, 0.0, 1.0)

    def outside(self, radius: float) -> np.ndarray:
        """``P(|p - target| > radius)``: the two tails beyond the window."""
        f_lo, _, _, s_hi = self._at(radius)
        return np.clip(f_lo + s_hi, 0.0, 1.0)

    def sample(self, which: np.ndarray, inner: float, outer: float, rng: np.random.Generator) -> np.ndarray:
        """One draw for each index in ``which`` (into the shapes) from its Beta truncated to
        ``inner < |p - target| <= outer`` (which must hold positive mass): a side chosen by its mass, then the CDF
        (or the survival function, on the upper tail) inverted at a uniform point of the side's interval."""
        if which.size == 0:
            return np.zeros(0)
        fi_lo, si_lo, fi_hi, si_hi = (v[which] for v in self._at(inner))
        fo_lo, so_lo, fo_hi, so_hi = (v[which] for v in self._at(outer))
        left = self._side((fi_lo, si_lo), (fo_lo, so_lo))
        right = self._side((fi_hi, si_hi), (fo_hi, so_hi))
        go_right = rng.random(which.size) * (left + right) >= left
        u = rng.random(which.size)
        # the side's interval [lo, hi] in CDF terms (F_lo <= F_hi) and survival terms (S_lo >= S_hi)
        f_lo, f_hi = np.where(go_right, fi_hi, fo_lo), np.where(go_right, fo_hi, fi_lo)
        s_lo, s_hi = np.where(go_right, si_hi, so_lo), np.where(go_right, so_hi, si_lo)
        a, b = self.alpha[which], self.beta[which]
        upper = f_lo > 0.5
        out = np.empty(which.size)
        lower = ~upper
        if lower.any():
            out[lower] = special.betaincinv(a[lower], b[lower], f_lo[lower] + u[lower] * (f_hi[lower] - f_lo[lower]))
        if upper.any():
            out[upper] = special.betainccinv(a[upper], b[upper], s_hi[upper] + u[upper] * (s_lo[upper] - s_hi[upper]))
        low = np.where(go_right, self.target + inner, self.target - outer).clip(0.0, 1.0)
        high = np.where(go_right, self.target + outer, self.target - inner).clip(0.0, 1.0)
        return np.clip(out, low, high)


def log_beta_lower(alpha, beta) -> np.ndarray:
    """A lower bound of log B(alpha, beta) for alpha, beta > 0, without lgamma: Stirling's series gives
    lgamma(x) = S(x) + m(x) with S(x) = (x - 1/2) log x - x + log(2 pi) / 2 and 0 < m(x) < 1 / (12 x) (Binet), so
    log B(a, b) > S(a) + S(b) - S(a + b) - 1 / (12 (a + b)); within 0.35 nats of it for shapes >= 1/2."""
    alpha, beta = np.asarray(alpha, dtype=np.float64), np.asarray(beta, dtype=np.float64)
    total = alpha + beta
    bound = (alpha - 0.5) * np.log(alpha) + (beta - 0.5) * np.log(beta) - (total - 0.5) * np.log(total)
    return bound + (0.5 * np.log(2.0 * np.pi) - 1e-9) - 1.0 / (12.0 * total)  # 1e-9: rounding stays below


def log_density(x: float, alpha, beta) -> np.ndarray:
    """log of the Beta(alpha, beta) density at ``x`` in (0, 1)."""
    alpha, beta = np.asarray(alpha, dtype=np.float64), np.asarray(beta, dtype=np.float64)
    return (alpha - 1.0) * np.log(x) + (beta - 1.0) * np.log1p(-x) - special.betaln(alpha, beta)
