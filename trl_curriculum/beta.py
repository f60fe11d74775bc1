"""The Beta-distribution math the model-aware curricula share (one place, elementwise over arrays of shapes).

- ``moments``: mean and standard deviation;
- ``spread_probability``: the chance that a group of G completions has both a success and a failure, the only
  groups GRPO learns from;
- ``Window``: the probability of the pass rates whose distance to a target lies in a band, and draws truncated to
  such a band (both exact: by quadrature and rejection in windows narrow against the distribution, else by the
  incomplete beta function on the tail where the mass is small, and its inverse), for Thompson's window search;
- ``log_density_slope_bound`` and ``log_beta_lower``: bounds of the log density's slope and of log B(alpha, beta),
  for rejection and thinning.

The regularised incomplete beta function and its inverse are scipy's; the Gauss-Legendre nodes numpy's.
"""

from __future__ import annotations

import numpy as np
from scipy import special

# Jeffreys' Beta(1/2, 1/2), the uninformative prior of a Bernoulli rate: one pseudo-observation in all, so a
# prompt's first real outcomes decide where its belief lies.
JEFFREYS = 0.5

# Where a window is narrow against a Beta (see ``Window``): its radius at most this share of its distance to 0 and 1,
# and its log density moving by at most this much across its radius. There a 5-point Gauss-Legendre rule
# integrates the density to rounding (measured: ``tests/test_beta.py``).
_NARROW_REACH = 0.01
_NARROW_SLOPE = 0.25
# ... and for shapes of at most this many observations in all: beyond, the log density at the target (terms of ~n
# that cancel) rounds to more than the incomplete beta function's error (~1e-10 at 1e6 observations against ~1e-11)
_NARROW_OBSERVATIONS = 1e4
_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(5)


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
    band.

    Two exact ways, chosen per shape and radius:

    - a window **narrow** against its Beta (``narrow``: its radius at most ``_NARROW_REACH`` of its distance to 0
      and 1, the log density moving by at most ``_NARROW_SLOPE`` across its radius, at most
      ``_NARROW_OBSERVATIONS`` in ``alpha + beta``) is integrated by a 5-point Gauss-Legendre rule on the log
      density's change from the target (near-linear there, and analytic far beyond the window, on which the rule
      converges geometrically), to the rounding of the log density at the target: measured within 6e-15 of
      adaptive quadrature for shapes up to 60, 7e-12 at 5,000 observations a side. It is sampled by rejection from
      the uniform (at least ``exp(-2 _NARROW_SLOPE)`` of proposals kept, the bound exact: it is on the change from
      the target too): no incomplete beta function, about a tenth of its cost. Thompson's windows over large
      datasets are this narrow (a few 1e-6 at 1e6 rows);
    - any other by the regularised incomplete beta function at the window's edges (scipy's), computed once per
      radius and kept (a window search asks for the same radii again), each mass taken on the tail where it is
      small (no cancellation), and draws by inverting the CDF."""

    def __init__(self, alpha, beta, target: float):
        self.alpha, self.beta = np.asarray(alpha, dtype=np.float64), np.asarray(beta, dtype=np.float64)
        self.target = float(target)
        self._log_norm = special.betaln(self.alpha, self.beta)
        # for ``_masses``: the log density at an offset d from the target is log f(t) + (a - 1) log(1 + d / t) +
        # (b - 1) log(1 - d / (1 - t)), each shape's three factors times the offset's three terms
        self.log_density_at_target = self.log_density(self.target)
        self._terms = np.stack((self.alpha - 1.0, self.beta - 1.0, self.log_density_at_target), axis=1)
        self._edges: dict[float, tuple] = {}
        self._narrow: dict[float, tuple[np.ndarray, bool]] = {}

    def log_density(self, x: float) -> np.ndarray:
        """Every shape's log density at ``x`` in (0, 1)."""
        return (self.alpha - 1.0) * np.log(x) + (self.beta - 1.0) * np.log1p(-x) - self._log_norm

    def narrow(self, radius: float) -> np.ndarray:
        """Which shapes the window of ``radius`` is narrow for (see the class): its mass and draws need no
        incomplete beta function."""
        return self._narrowness(radius)[0]

    def _narrowness(self, radius: float) -> tuple[np.ndarray, bool]:
        """``(narrow(radius), whether any shape is)``, computed once per radius."""
        cached = self._narrow.get(radius)
        if cached is None:
            low, high = self.target - radius, self.target + radius
            if low <= 0.0 or high >= 1.0 or radius > _NARROW_REACH * min(low, 1.0 - high):
                mask = np.zeros(self.alpha.size, dtype=bool)
            else:
                mask = (radius * self._slope_bound(radius) <= _NARROW_SLOPE) & (
                    self.alpha + self.beta <= _NARROW_OBSERVATIONS
                )
            cached = self._narrow[radius] = (mask, bool(mask.any()))
        return cached

    def _slope_bound(self, radius: float, which=slice(None)) -> np.ndarray:
        """``log_density_slope_bound`` of the shapes ``which`` over the window of ``radius``."""
        return log_density_slope_bound(self.alpha[which], self.beta[which], self.target - radius, self.target + radius)

    def _masses(self, which, *offsets: tuple[float, float]) -> np.ndarray:
        """The mass of each interval ``(low, high)`` of offsets from the target (``target + low`` to ``target +
        high``) for the shapes ``which`` (indices or a mask), by the Gauss-Legendre rule, as ``(shapes,
        intervals)``: for windows narrow for them only. The log density at the rule's nodes is one product of each
        shape's ``(a - 1, b - 1, log f(t))`` with the nodes' ``(log(1 + d / t), log(1 - d / (1 - t)), 1)``."""
        t = self.target
        low, high = np.array(offsets, dtype=np.float64).T
        half = 0.5 * (high - low)
        nodes = ((0.5 * (high + low))[:, None] + half[:, None] * _GAUSS_NODES).ravel()
        basis = np.ones((3, nodes.size))
        np.log1p(nodes / t, out=basis[0])
        np.log1p(-nodes / (1.0 - t), out=basis[1])
        density = np.exp(self._terms[which] @ basis).reshape(-1, len(offsets), _GAUSS_NODES.size)
        return (density @ _GAUSS_WEIGHTS) * half

    def _at(self, radius: float) -> tuple:
        """``(F, S)`` at ``target - radius`` and ``target + radius`` (each clipped to [0, 1]): four arrays."""
        cached = self._edges.get(radius)
        if cached is None:
            n = self.alpha.size
            edges = [max(self.target - radius, 0.0), min(self.target + radius, 1.0)]
            if edges[0] == edges[1]:  # radius 0: one edge, computed once
                a, b, edges = self.alpha, self.beta, edges[:1]
            else:  # the shapes at both edges, for one call
                a, b = np.concatenate((self.alpha, self.alpha)), np.concatenate((self.beta, self.beta))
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
        mask, some = self._narrowness(outer)
        if not some:
            return self._wide_band(inner, outer, subset)
        which = np.arange(self.alpha.size)[subset]
        narrow = mask[which]
        if narrow.all():  # Thompson's windows over large datasets (the rule's masses are positive)
            return np.minimum(self._narrow_band(which, inner, outer), 1.0)
        out = np.empty(which.size)
        out[narrow] = np.minimum(self._narrow_band(which[narrow], inner, outer), 1.0)
        out[~narrow] = self._wide_band(inner, outer, which[~narrow])
        return out

    def _wide_band(self, inner: float, outer: float, subset) -> np.ndarray:
        """``band`` from the incomplete beta function at the edges."""
        fi_lo, si_lo, fi_hi, si_hi = (v[subset] for v in self._at(inner))
        fo_lo, so_lo, fo_hi, so_hi = (v[subset] for v in self._at(outer))
        left = self._side((fi_lo, si_lo), (fo_lo, so_lo))
        right = self._side((fi_hi, si_hi), (fo_hi, so_hi))
        return np.clip(left + right, 0.0, 1.0)

    def _narrow_band(self, which: np.ndarray, inner: float, outer: float) -> np.ndarray:
        """``band`` for shapes the window is narrow for: one interval (``inner = 0``) or two."""
        if inner == 0.0:
            return self._masses(which, (-outer, outer))[:, 0]
        return self._masses(which, (-outer, -inner), (inner, outer)).sum(axis=1)

    def outside(self, radius: float) -> np.ndarray:
        """``P(|p - target| > radius)``: the two tails beyond the window."""
        mask, some = self._narrowness(radius)
        if not some:
            f_lo, _, _, s_hi = self._at(radius)
            return np.clip(f_lo + s_hi, 0.0, 1.0)
        out = np.empty(self.alpha.size)
        out[mask] = 1.0 - self._masses(mask, (-radius, radius))[:, 0]
        if not mask.all():
            f_lo, _, _, s_hi = self._at(radius)
            out[~mask] = (f_lo + s_hi)[~mask]
        return np.clip(out, 0.0, 1.0)

    def sample(self, which: np.ndarray, inner: float, outer: float, rng: np.random.Generator) -> np.ndarray:
        """One draw for each index in ``which`` (into the shapes) from its Beta truncated to
        ``inner < |p - target| <= outer`` (which must hold positive mass): a side chosen by its mass, then a point
        of the side's interval, by rejection where the window is narrow, else by inverting the CDF."""
        if which.size == 0:
            return np.zeros(0)
        mask, some = self._narrowness(outer)
        if not some:
            return self._sample_by_cdf(which, inner, outer, rng)
        narrow = mask[which]
        out = np.empty(which.size)
        out[narrow] = self._sample_narrow(which[narrow], inner, outer, rng)
        if not narrow.all():
            out[~narrow] = self._sample_by_cdf(which[~narrow], inner, outer, rng)
        return out

    def _sample_narrow(self, which: np.ndarray, inner: float, outer: float, rng: np.random.Generator) -> np.ndarray:
        """``sample`` in a window narrow for the shapes, by rejection: uniform points ``t + d`` of the band (both
        sides alike, each as wide) kept with probability ``exp(g(t + d) - g(t) - r s)`` (``g`` the log kernel, ``t``
        the target, ``r`` the outer radius, ``s`` the slope bound: ``g(t + d) - g(t) <= r s`` by the mean value
        theorem, computed as that change so the bound holds to rounding), until each is kept: the side comes with
        the point, by its mass."""
        t, split = self.target, max(inner, 0.0)
        a, b = self.alpha[which] - 1.0, self.beta[which] - 1.0
        ceiling = outer * self._slope_bound(outer, which)
        out = np.empty(which.size)
        pending = np.arange(which.size)
        while pending.size:
            signed = 2.0 * rng.random(pending.size) - 1.0  # the side by its sign, the distance past inner by its size
            offset = outer * signed if split == 0.0 else np.copysign(split + np.abs(signed) * (outer - split), signed)
            change = a[pending] * np.log1p(offset / t) + b[pending] * np.log1p(-offset / (1.0 - t))
            kept = -rng.standard_exponential(pending.size) <= change - ceiling[pending]  # log of a uniform
            out[pending[kept]] = t + offset[kept]
            pending = pending[~kept]
        return out

    def _sample_by_cdf(self, which: np.ndarray, inner: float, outer: float, rng: np.random.Generator) -> np.ndarray:
        """``sample`` by inverting the CDF (or the survival function, on the upper tail) at a uniform point of the
        chosen side's interval."""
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


def log_density_slope_bound(alpha, beta, low: float, high: float) -> np.ndarray:
    """A bound of ``|d/dx log density|`` of Beta(alpha, beta) over ``[low, high]`` inside (0, 1): ``|a - 1| / x +
    |b - 1| / (1 - x)`` at the interval's worst ends."""
    return np.abs(alpha - 1.0) / low + np.abs(beta - 1.0) / (1.0 - high)


def log_beta_lower(alpha, beta) -> np.ndarray:
    """A lower bound of log B(alpha, beta) for alpha, beta > 0, without lgamma: Stirling's series gives
    lgamma(x) = S(x) + m(x) with S(x) = (x - 1/2) log x - x + log(2 pi) / 2 and 0 < m(x) < 1 / (12 x) (Binet), so
    log B(a, b) > S(a) + S(b) - S(a + b) - 1 / (12 (a + b)); within 0.35 nats of it for shapes >= 1/2."""
    alpha, beta = np.asarray(alpha, dtype=np.float64), np.asarray(beta, dtype=np.float64)
    total = alpha + beta
    bound = (alpha - 0.5) * np.log(alpha) + (beta - 0.5) * np.log(beta) - (total - 0.5) * np.log(total)
    return bound + (0.5 * np.log(2.0 * np.pi) - 1e-9) - 1.0 / (12.0 * total)  # 1e-9: rounding stays below
