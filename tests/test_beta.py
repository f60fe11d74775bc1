"""The Beta math the model-aware curricula share, by hand and against sampling."""

import numpy as np
import pytest
from scipy import integrate, stats

from trl_curriculum import beta
from trl_curriculum.beta import Window, moments, spread_probability


def test_spread_probability_by_hand():
    # Beta(1, 1), G = 4: E[p^4] = 1/5, so P(spread) = 1 - 2/5; Jeffreys: E[p^4] = (1/2)(3/2)(5/2)(7/2) / 4!
    assert spread_probability(1.0, 1.0, 4) == pytest.approx(0.6)
    assert spread_probability(0.5, 0.5, 4) == pytest.approx(1 - 2 * 6.5625 / 24)
    assert spread_probability(0.5, 0.5, 1) == pytest.approx(0.0)  # one completion never has a spread
    assert spread_probability(1e6, 1.0, 8) < 1e-4  # all but certainly solved: no spread


def test_moments_and_density_by_hand():
    mean, std = moments(np.array([2.0]), np.array([6.0]))
    assert mean[0] == pytest.approx(0.25) and std[0] == pytest.approx(np.sqrt(12 / (64 * 9)))
    assert Window([2.0], [5.0], 0.5).log_density(0.3)[0] == pytest.approx(stats.beta(2.0, 5.0).logpdf(0.3))


def test_band_masses_match_the_distribution_even_deep_in_a_tail():
    a, b = np.array([0.5, 3.0, 400.0, 2.0]), np.array([0.5, 7.0, 2.0, 900.0])
    dist = stats.beta(a, b)
    # a mass of ~1e-30 below 0.9 of a distribution piled near 1 is kept, not lost to 1 - 1 cancellation
    tail = Window(np.array([400.0]), np.array([2.0]), 0.5).band(0.0, 0.4)
    assert 0 < tail[0] == pytest.approx(stats.beta(400.0, 2.0).cdf(0.9), rel=1e-6)
    window = Window(a, b, 0.5)
    band = window.band(0.1, 0.3)
    expected = dist.cdf(0.4) - dist.cdf(0.2) + dist.cdf(0.8) - dist.cdf(0.6)
    np.testing.assert_allclose(band[:2], expected[:2], rtol=1e-9)
    tail = stats.beta(2.0, 900.0).sf(0.2) - stats.beta(2.0, 900.0).sf(0.4)  # Beta(2, 900) lies far below 0.2
    assert 0 < tail and band[3] == pytest.approx(tail, rel=1e-6)  # taken from the small tail, not 1 - 1
    np.testing.assert_allclose(window.outside(0.1) + window.band(0.0, 0.1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(window.band(0.1, 0.2, [1, 3]), window.band(0.1, 0.2)[[1, 3]])


@pytest.mark.parametrize("shape", [(0.5, 0.5), (3.0, 7.0), (60.0, 20.0)])
def test_draws_truncated_to_a_band_follow_the_truncated_distribution(shape):
    rng = np.random.default_rng(0)
    a, b = shape
    n = 20000
    draws = Window(np.full(n, a), np.full(n, b), 0.5).sample(np.arange(n), 0.05, 0.25, rng)
    distance = np.abs(draws - 0.5)
    assert np.all((distance >= 0.05 - 1e-12) & (distance <= 0.25 + 1e-12))
    # compare with rejection sampling from the distribution itself
    reference = rng.beta(a, b, size=4_000_000)
    reference = reference[(np.abs(reference - 0.5) > 0.05) & (np.abs(reference - 0.5) <= 0.25)][:n]
    assert reference.size > 2000
    assert stats.ks_2samp(draws, reference).pvalue > 1e-3


@pytest.mark.parametrize("shape", [(0.5, 0.5), (3.0, 7.0), (60.0, 20.0), (2.0, 40.0), (5000.0, 5000.0)])
def test_narrow_windows_integrate_the_density_to_rounding(shape):
    # at the edge of the narrow regime (the log density moving by _NARROW_SLOPE over the radius) and well inside it,
    # one window and one band of two sides, against adaptive quadrature of the density itself
    a, b = shape
    window = Window([a], [b], 0.5)
    slope = abs(a - 1.0) / 0.5 + abs(b - 1.0) / 0.5  # the bound at the target; the window's ends are steeper
    edge = min(beta._NARROW_SLOPE / max(slope * 1.02, 1e-9), beta._NARROW_REACH * 0.49)
    for outer in (edge, edge / 1000):
        assert window.narrow(outer).all()
        dist = stats.beta(a, b)
        for inner in (0.0, outer / 3):
            expected = sum(  # over offsets from the target: 0.5 - outer would round the band's width
                integrate.quad(lambda d: dist.pdf(0.5 + d), lo, hi, epsabs=0, epsrel=1e-13)[0]
                for lo, hi in ((-outer, -inner), (inner, outer))
            )
            assert window.band(inner, outer)[0] == pytest.approx(expected, rel=1e-10, abs=1e-300)


def test_windows_are_narrow_only_away_from_the_ends_and_where_the_density_is_flat_enough():
    window = Window([3.0, 3.0, 5000.0], [7.0, 7.0, 5000.0], 0.5)
    assert window.narrow(1e-4).tolist() == [True, True, False]  # 5000 observations: the density moves too fast
    # past 1e4 observations the log density at the target rounds worse than the incomplete beta function: never
    assert Window([6000.0, 4000.0], [5000.0, 5000.0], 0.5).narrow(1e-9).tolist() == [False, True]
    assert not Window([3.0], [7.0], 0.995).narrow(1e-4).any()  # the window reaches within 100 radii of 1
    # a search over mixed shapes takes each its own way, and agrees with the incomplete beta function
    np.testing.assert_allclose(
        window.band(0.0, 1e-4),
        stats.beta([3.0, 3.0, 5000.0], [7.0, 7.0, 5000.0]).cdf(0.5 + 1e-4)
        - stats.beta([3.0, 3.0, 5000.0], [7.0, 7.0, 5000.0]).cdf(0.5 - 1e-4),
        rtol=1e-9,
    )


@pytest.mark.parametrize("inner", [0.0, 5e-4])
def test_draws_in_a_narrow_window_match_the_inverse_cdf_ones(monkeypatch, inner):
    # the rejection draws of a narrow window against the CDF's inversion of the same band (narrowness switched off)
    a, b, target, outer = 40.0, 1.5, 0.6, 2.5e-3  # far below the mode: the density rises ~40% across the window
    n = 20000
    window = Window(np.full(n, a), np.full(n, b), target)
    assert window.narrow(outer).all()
    draws = window.sample(np.arange(n), inner, outer, np.random.default_rng(0))
    distance = np.abs(draws - target)
    assert np.all((distance >= inner) & (distance <= outer))
    monkeypatch.setattr(beta, "_NARROW_REACH", 0.0)
    reference = Window(np.full(n, a), np.full(n, b), target).sample(
        np.arange(n), inner, outer, np.random.default_rng(1)
    )
    assert stats.ks_2samp(draws, reference).pvalue > 1e-3
    # the density rises across the window: more draws on its upper side, as many as its mass says
    upper = integrate.quad(stats.beta(a, b).pdf, target + inner, target + outer)[0]
    lower = integrate.quad(stats.beta(a, b).pdf, target - outer, target - inner)[0]
    share = upper / (upper + lower)
    assert abs(np.mean(draws > target) - share) < 4 * np.sqrt(share * (1 - share) / n)
