"""The Beta math the model-aware curricula share, by hand and against sampling."""

import numpy as np
import pytest
from scipy import stats

from trl_curriculum.beta import Window, log_density, moments, spread_probability


def test_spread_probability_by_hand():
    # Beta(1, 1), G = 4: E[p^4] = 1/5, so P(spread) = 1 - 2/5; Jeffreys: E[p^4] = (1/2)(3/2)(5/2)(7/2) / 4!
    assert spread_probability(1.0, 1.0, 4) == pytest.approx(0.6)
    assert spread_probability(0.5, 0.5, 4) == pytest.approx(1 - 2 * 6.5625 / 24)
    assert spread_probability(0.5, 0.5, 1) == pytest.approx(0.0)  # one completion never has a spread
    assert spread_probability(1e6, 1.0, 8) < 1e-4  # all but certainly solved: no spread


def test_moments_and_density_by_hand():
    mean, std = moments(np.array([2.0]), np.array([6.0]))
    assert mean[0] == pytest.approx(0.25) and std[0] == pytest.approx(np.sqrt(12 / (64 * 9)))
    assert log_density(0.3, 2.0, 5.0) == pytest.approx(stats.beta(2.0, 5.0).logpdf(0.3))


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
