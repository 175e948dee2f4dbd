"""The goal tracker: reacquisition after occlusion, outlier gating, coasting and loss."""
import math

import numpy as np
import pytest

from perception.tracker import GoalTracker, TrackerConfig

RATE_HZ = 10.0
START_NE = np.array([3.0, -1.0])
VELOCITY_NE = np.array([0.3, 0.4])  # 0.5 m/s towards north-east
NOISE_M = 0.05  # per axis: box jitter and depth noise of a person a few metres away


def _truth(t_s):
    return START_NE + VELOCITY_NE * t_s


def _track(tracker, rng, t0_s, t1_s):
    """Feed noisy measurements of the walking person from t0_s to t1_s; the update results."""
    results = []
    for k in range(int(round((t1_s - t0_s) * RATE_HZ)) + 1):
        t_s = t0_s + k / RATE_HZ
        results.append(tracker.update(_truth(t_s) + rng.normal(0.0, NOISE_M, 2), t_s))
    return results


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_walking_person_hidden_3s_is_reacquired_within_0_3m(seed):
    rng = np.random.default_rng(seed)
    tracker = GoalTracker()
    results = _track(tracker, rng, 0.0, 5.0)
    assert results[0] == "started" and set(results[1:]) == {"accepted"}
    np.testing.assert_allclose(tracker.velocity_ne, VELOCITY_NE, atol=0.08)

    # Hidden for 3 s: predict-only at the camera rate, the covariance growing.
    stds = []
    for k in range(1, 31):
        tracker.predict(5.0 + k / RATE_HZ)
        stds.append(tracker.position_std_m)
    assert tracker.state == "coasting"
    assert all(b > a for a, b in zip(stds, stds[1:]))

    reacquire_t_s = 8.0 + 1 / RATE_HZ
    tracker.predict(reacquire_t_s)
    assert np.linalg.norm(tracker.position_ne - _truth(reacquire_t_s)) <= 0.3
    assert tracker.update(_truth(reacquire_t_s) + rng.normal(0.0, NOISE_M, 2), reacquire_t_s) == "accepted"
    assert tracker.state == "tracking"


def test_gating_rejects_an_outlier_and_keeps_the_estimate():
    rng = np.random.default_rng(4)
    tracker = GoalTracker()
    _track(tracker, rng, 0.0, 3.0)
    before = tracker.position_ne
    # A false positive 2 m to the side, one frame later.
    assert tracker.update(_truth(3.1) + np.array([0.0, 2.0]), 3.1) == "outlier"
    assert tracker.mahalanobis_sq(_truth(3.1) + np.array([0.0, 2.0])) > tracker.config.gate_chi2
    assert np.linalg.norm(tracker.position_ne - _truth(3.1)) < 0.1
    assert np.linalg.norm(tracker.position_ne - before - VELOCITY_NE * 0.1) < 0.05
    assert tracker.update(_truth(3.2), 3.2) == "accepted"


def test_persistent_outliers_restart_the_track():
    rng = np.random.default_rng(5)
    tracker = GoalTracker()
    _track(tracker, rng, 0.0, 2.0)
    jumped_ne = np.array([10.0, 10.0])
    results = [tracker.update(jumped_ne, 2.0 + k / RATE_HZ) for k in range(1, 6)]
    assert results == ["outlier"] * 4 + ["started"]
    np.testing.assert_allclose(tracker.position_ne, jumped_ne)


def test_lost_after_the_coast_limit():
    tracker = GoalTracker(TrackerConfig(coast_limit_s=2.0))
    _track(tracker, np.random.default_rng(6), 0.0, 2.0)
    tracker.predict(2.4)
    assert tracker.state == "tracking"
    tracker.predict(3.9)
    assert tracker.state == "coasting"
    tracker.predict(4.1)
    assert tracker.state == "lost"
    # A measurement after the loss starts a new track there.
    assert tracker.update(np.array([0.0, 0.0]), 4.2) == "started"
    assert tracker.state == "tracking"


def test_lost_when_the_covariance_outgrows_its_bound():
    tracker = GoalTracker(TrackerConfig(max_position_std_m=0.3, coast_limit_s=60.0))
    _track(tracker, np.random.default_rng(7), 0.0, 2.0)
    t_s = 2.0
    while tracker.state != "lost":
        t_s += 0.1
        tracker.predict(t_s)
        assert t_s < 60.0
    assert tracker.position_std_m > 0.3
    assert tracker.time_since_update_s < 60.0


def test_covariance_does_not_depend_on_how_often_predict_is_called():
    trackers = [GoalTracker(), GoalTracker()]
    for tracker in trackers:
        _track(tracker, np.random.default_rng(8), 0.0, 2.0)
    for k in range(1, 31):
        trackers[0].predict(2.0 + k / RATE_HZ)
    trackers[1].predict(5.0)
    np.testing.assert_allclose(trackers[0].covariance_ne, trackers[1].covariance_ne, rtol=1e-9)
    np.testing.assert_allclose(trackers[0].position_ne, trackers[1].position_ne, rtol=1e-9)


def test_late_measurement_is_stale_and_earlier_predict_is_a_no_op():
    tracker = GoalTracker()
    tracker.update(np.array([1.0, 1.0]), 10.0)
    tracker.predict(10.5)
    assert tracker.update(np.array([1.0, 1.0]), 10.2) == "stale"
    tracker.predict(10.1)
    assert tracker.t_s == 10.5


def test_covariance_ellipse_matches_the_covariance():
    tracker = GoalTracker()
    _track(tracker, np.random.default_rng(9), 0.0, 2.0)
    tracker.predict(4.0)
    ellipse = tracker.covariance_ellipse(n_std=2.0)
    points = ellipse.points_ne(90) - tracker.position_ne
    # Every point of the 2-sigma ellipse is at squared Mahalanobis distance 4.
    d2 = np.einsum("ni,ij,nj->n", points, np.linalg.inv(tracker.covariance_ne), points)
    np.testing.assert_allclose(d2, 4.0, rtol=1e-6)
    assert ellipse.semi_axes_m[0] >= ellipse.semi_axes_m[1]
    assert ellipse.semi_axes_m[0] == pytest.approx(2.0 * tracker.position_std_m)
    assert -math.pi <= ellipse.angle_rad <= math.pi


def test_no_track_is_lost_and_has_no_position():
    tracker = GoalTracker()
    assert tracker.state == "lost"
    with pytest.raises(RuntimeError, match="no track yet"):
        _ = tracker.position_ne
