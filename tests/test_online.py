"""The reward tracker, the adaptive mean and the difficulty timeline, by hand."""

import math

import numpy as np
import pytest

from trl_curriculum.adaptive import AdaptiveMu
from trl_curriculum.online import RewardTracker, blend, normalise_rewards
from trl_curriculum.timeline import DifficultyTimeline


def test_tracker_ema_by_step_and_nan_rewards_are_ignored():
    tracker = RewardTracker(5, weight=0.5)
    assert tracker.observe(0, 0, [0, 1], [1.0, float("nan")])
    assert tracker.observe(1, 1, [0, 2], [0.0, 0.4])
    assert not tracker.observe(1, 1, [0, 2], [0.9, 0.9])  # the same chunk again (resume): ignored
    np.testing.assert_allclose(tracker.ema_through(0), [1.0, np.nan, np.nan, np.nan, np.nan])
    np.testing.assert_allclose(tracker.ema_through(1), [0.5, np.nan, 0.4, np.nan, np.nan])
    assert tracker.through_key(0) == 1 and tracker.through_key(1) == 2
    before = tracker.ema_through(5)
    tracker.fold(0)
    np.testing.assert_allclose(tracker.ema_through(5), before)
    assert tracker.through_key(1) == 2 and len(tracker.pending) == 1
    meta, arrays = tracker.state_dict()
    restored = RewardTracker(5, weight=0.5)
    restored.load_state_dict(meta, arrays, last_chunk_max=1, last_step_max=1)
    np.testing.assert_allclose(restored.ema_through(9), before)
    assert restored.last_chunk == 1
    with pytest.raises(ValueError, match="last_chunk"):  # a chunk the checkpoint's steps never generated
        RewardTracker(5, weight=0.5).load_state_dict(meta, arrays, last_chunk_max=0, last_step_max=1)
    held = arrays["tracker_base"].copy()
    tracker.fold(1)  # changes the base in place: the state dict taken before keeps what it held
    np.testing.assert_array_equal(arrays["tracker_base"], held)


def test_observations_out_of_step_order_are_refused():
    # the log numbers observations in the order they arrive, and a state "through step s" is a prefix of them
    tracker = RewardTracker(3)
    tracker.observe(5, 0, [0], [1.0])
    with pytest.raises(ValueError, match="step 3 came after one at step 5"):
        tracker.observe(3, 1, [1], [1.0])
    assert tracker.observe(5, 1, [1], [1.0])  # the same step again (gradient accumulation's chunks): in order
    tracker.fold(5)  # nothing pending: the order is still kept
    with pytest.raises(ValueError, match="step 4 came after one at step 5"):
        tracker.observe(4, 2, [2], [1.0])
    with pytest.raises(ValueError, match="rows must be distinct"):
        tracker.observe(6, 2, [2, 2], [1.0, 0.0])


def test_a_checkpointed_log_out_of_step_order_or_with_repeated_rows_is_refused():
    tracker = RewardTracker(3)
    tracker.observe(1, 0, [0], [1.0])
    tracker.observe(2, 1, [1, 2], [1.0, 0.0])
    meta, arrays = tracker.state_dict()
    RewardTracker(3).load_state_dict(meta, arrays, last_chunk_max=1, last_step_max=2)  # as saved: fine
    with pytest.raises(ValueError, match="'pending_steps' must be in step order"):
        RewardTracker(3).load_state_dict({**meta, "pending_steps": [2, 1]}, arrays, last_chunk_max=1, last_step_max=2)
    repeated = {**arrays, "tracker_indices_1": np.array([2, 2])}
    with pytest.raises(ValueError, match="observation 1's rows must be distinct"):
        RewardTracker(3).load_state_dict(meta, repeated, last_chunk_max=1, last_step_max=2)


def test_blend_and_normalise():
    np.testing.assert_allclose(blend(np.array([0.2, 0.8]), np.array([np.nan, 1.0]), 0.5), [0.2, 0.4])
    np.testing.assert_allclose(
        normalise_rewards([0.0, 1.5, 3.0, 4.0, np.nan], (0.0, 3.0)), [0.0, 0.5, 1.0, 1.0, np.nan]
    )


def test_adaptive_mu_follows_adarft_and_never_goes_nan():
    mu = AdaptiveMu(mu0=0.5, eta=0.1, alpha=2.0, target=0.5)
    assert mu.observe(0, 1.0) == pytest.approx(0.5 + 0.1 * math.tanh(1.0))
    assert mu.observe(1, float("nan")) == pytest.approx(0.5 + 0.1 * math.tanh(1.0))  # unchanged
    mu.observe(2, 0.0)
    assert mu.mu == pytest.approx(0.5)
    assert (
        mu.mu_through(-1) == 0.5
        and mu.mu_through(0) == pytest.approx(0.5761594)
        and mu.mu_through(1) == mu.mu_through(0)
    )
    for step in range(3, 200):
        mu.observe(step, 1.0)
    assert mu.mu == 1.0  # clipped
    for bad in (dict(eta=0.0), dict(eta=-1.0), dict(alpha=0.0), dict(target=1.0), dict(target=-0.1)):
        with pytest.raises(ValueError):
            AdaptiveMu(**bad)


def test_timeline_versions_by_effective_step():
    timeline = DifficultyTimeline()
    with pytest.raises(ValueError, match="No difficulties yet"):
        timeline.at(0)
    timeline.schedule(np.zeros(3), 0)
    timeline.schedule(np.ones(3), 5)
    assert timeline.at(4).values[0] == 0 and timeline.at(5).values[0] == 1
    with pytest.raises(ValueError, match="in order"):
        timeline.schedule(np.ones(3), 2)
    timeline.prune(5)
    assert [v.effective_step for v in timeline.versions] == [5] and timeline.at(0).values[0] == 1
