import math

import numpy as np
import pytest

from trl_curriculum.schedules import (
    gaussian_log_weights,
    gaussian_probabilities,
    mu_at_step,
    mu_cosine,
    mu_linear,
    mu_power,
    progress,
)


def test_linear_starts_at_mu0_and_reaches_one_on_the_last_step():
    total = 2000
    assert mu_at_step(0, total, 0.0) == 0.0
    assert mu_at_step(total - 1, total, 0.0) == 1.0
    assert mu_at_step(0, total, 0.2) == pytest.approx(0.2)
    assert mu_at_step(999, 1999, 0.2) == pytest.approx(0.2 + 0.5 * 0.8)


def test_progress_clips_prefetched_steps_and_handles_one_step_runs():
    assert progress(12, 10) == 1.0
    assert progress(0, 1) == 0.0
    assert progress(5, 11) == 0.5


def test_schedule_shapes_by_hand():
    assert mu_linear(0.25, 0.0) == 0.25
    assert mu_cosine(0.5, 0.0) == pytest.approx(0.5)
    assert mu_cosine(0.25, 0.0) == pytest.approx((1 - math.cos(math.pi / 4)) / 2)
    assert mu_power(0.25, 0.0, 0.5) == pytest.approx(0.5)
    assert mu_power(0.25, 0.2, 2.0) == pytest.approx(0.2 + 0.8 / 16)


def test_unknown_schedule_is_named():
    with pytest.raises(ValueError, match="'zigzag'"):
        mu_at_step(0, 10, 0.0, schedule="zigzag")


def test_gaussian_weights_by_hand():
    d = np.array([0.0, 0.3, 0.6])
    np.testing.assert_allclose(gaussian_log_weights(d, 0.3, 0.3), [-0.5, 0.0, -0.5])
    p = gaussian_probabilities(d, 0.3, 0.3)
    e = math.exp(-0.5)
    np.testing.assert_allclose(p, [e / (1 + 2 * e), 1 / (1 + 2 * e), e / (1 + 2 * e)])


def test_tiny_sigma_never_gives_zero_or_nan_probabilities():
    d = np.linspace(0, 1, 1001)
    p = gaussian_probabilities(d, mu=0.33333, sigma=1e-9)
    assert np.isfinite(p).all() and p.sum() == pytest.approx(1.0)
    assert p.argmax() == 333 and p.max() == pytest.approx(1.0)
    # far from every row, the naive exp(-(d-mu)^2/2s^2) underflows to all zeros; log space does not
    p_far = gaussian_probabilities(np.array([0.0, 0.1]), mu=1.0, sigma=1e-3)
    np.testing.assert_allclose(p_far, [0.0, 1.0])


def test_sigma_must_be_positive():
    with pytest.raises(ValueError, match="sigma"):
        gaussian_log_weights(np.zeros(3), 0.0, 0.0)
