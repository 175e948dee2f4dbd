"""A Kalman filter that keeps the goal alive while the person is hidden.

Constant velocity in the horizontal plane, state ``(north, east, v_north, v_east)`` on the
vehicle's clock (the caller's ``t_s``; one clock for prediction and measurements, so a SITL
running faster than real time is followed exactly). Measurements are goal positions (north,
east); one that is implausibly far from the prediction (Mahalanobis distance beyond the gate)
is rejected as an outlier. Without measurements the filter coasts on its prediction, its
covariance growing, until the coast time or the covariance bound says the track is lost.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter

TrackState = Literal["tracking", "coasting", "lost"]
UpdateResult = Literal["started", "accepted", "outlier", "stale"]

# 99% of a 2-D Gaussian lies within this squared Mahalanobis distance.
CHI2_2DOF_99 = 9.21


@dataclass(frozen=True)
class TrackerConfig:
    """Noise model and the rules for coasting and losing the track.

    measurement_std_m: standard deviation of one goal measurement, per axis.
    accel_psd_m2ps3: spectral density of a walking person's white-noise acceleration
        (process noise, m²/s³): the velocity wanders by about sqrt(psd × t) over t seconds,
        0.12 m/s over 3 s by default: people walk steadily, and trusting that is what lets
        the prediction bridge an occlusion.
    initial_speed_std_mps: how fast a newly seen person might be walking, per axis.
    gate_chi2: squared Mahalanobis distance beyond which a measurement is an outlier.
    warm_up_updates: a new track takes this many measurements ungated, while its velocity
        is still a guess that could otherwise shut out the person it follows.
    max_consecutive_outliers: this many outliers in a row, with no accepted measurement
        between them, mean the track has gone wrong: it restarts on the latest.
    tracking_timeout_s: without an accepted measurement for longer than this, the track coasts.
    coast_limit_s: ... and after this long it is lost.
    max_position_std_m: the track is lost as soon as its position uncertainty (the ellipse's
        major semi-axis at one sigma) grows past this.
    """

    measurement_std_m: float = 0.1
    accel_psd_m2ps3: float = 0.005
    initial_speed_std_mps: float = 1.0
    gate_chi2: float = CHI2_2DOF_99
    warm_up_updates: int = 10
    max_consecutive_outliers: int = 5
    tracking_timeout_s: float = 0.5
    coast_limit_s: float = 5.0
    max_position_std_m: float = 1.5


@dataclass(frozen=True)
class CovarianceEllipse:
    """The ``n_std``-sigma ellipse of the position estimate, in the north–east plane."""

    centre_ne: np.ndarray
    semi_axes_m: tuple[float, float]
    angle_rad: float  # of the major axis, from north towards east

    def points_ne(self, count: int = 64) -> np.ndarray:
        """``count`` points (N×2, north–east) around the ellipse, for plotting."""
        theta = np.linspace(0.0, 2.0 * math.pi, count)
        major, minor = self.semi_axes_m
        c, s = math.cos(self.angle_rad), math.sin(self.angle_rad)
        along, across = major * np.cos(theta), minor * np.sin(theta)
        return self.centre_ne + np.column_stack([c * along - s * across, s * along + c * across])


class GoalTracker:
    """Tracks one person's goal (north, east) through detections, misses and outliers."""

    def __init__(self, config: TrackerConfig = TrackerConfig()) -> None:
        self.config = config
        self._kf: KalmanFilter | None = None
        self._t_s = -math.inf
        self._last_update_t_s = -math.inf
        self._updates = 0
        self._consecutive_outliers = 0

    def update(self, goal_ne: np.ndarray, t_s: float) -> UpdateResult:
        """Fold in a measured goal taken at ``t_s``.

        Starts a new track when there is none (or it is lost); a measurement older than the
        filter's time is ``stale`` and ignored; one outside the gate is an ``outlier``.
        """
        goal_ne = np.asarray(goal_ne, dtype=float)[:2]
        if self._kf is not None and t_s < self._t_s:
            return "stale"
        if self._kf is None or self.state_at(t_s) == "lost":
            self._start(goal_ne, t_s)
            return "started"
        self.predict(t_s)
        gated = self._updates >= self.config.warm_up_updates
        if gated and self.mahalanobis_sq(goal_ne) > self.config.gate_chi2:
            self._consecutive_outliers += 1
            if self._consecutive_outliers >= self.config.max_consecutive_outliers:
                self._start(goal_ne, t_s)
                return "started"
            return "outlier"
        self._kf.update(goal_ne)
        self._last_update_t_s = t_s
        self._updates += 1
        self._consecutive_outliers = 0
        return "accepted"

    def predict(self, t_s: float) -> None:
        """Advance the estimate to ``t_s`` without a measurement (no-op for an earlier time)."""
        if self._kf is None or t_s <= self._t_s:
            return
        dt = t_s - self._t_s
        self._kf.F = _constant_velocity(dt)
        # The continuous model's covariance does not depend on how often predict() is called.
        self._kf.Q = Q_continuous_white_noise(2, dt, self.config.accel_psd_m2ps3, block_size=2,
                                              order_by_dim=False)
        self._kf.predict()
        self._t_s = t_s

    def mahalanobis_sq(self, goal_ne: np.ndarray) -> float:
        """Squared Mahalanobis distance of a measurement from the current prediction."""
        kf = self._require_track()
        innovation = np.asarray(goal_ne, dtype=float)[:2] - kf.H @ kf.x
        innovation_cov = kf.H @ kf.P @ kf.H.T + kf.R
        return float(innovation @ np.linalg.solve(innovation_cov, innovation))

    @property
    def state(self) -> TrackState:
        """The track's state at the filter's time (the last ``predict`` or ``update``)."""
        return self.state_at(self._t_s)

    def state_at(self, t_s: float) -> TrackState:
        if self._kf is None:
            return "lost"
        since_update_s = t_s - self._last_update_t_s
        if since_update_s > self.config.coast_limit_s or self.position_std_m > self.config.max_position_std_m:
            return "lost"
        return "tracking" if since_update_s <= self.config.tracking_timeout_s else "coasting"

    @property
    def t_s(self) -> float:
        return self._t_s

    @property
    def time_since_update_s(self) -> float:
        return self._t_s - self._last_update_t_s

    @property
    def position_ne(self) -> np.ndarray:
        return self._require_track().x[:2].copy()

    @property
    def velocity_ne(self) -> np.ndarray:
        return self._require_track().x[2:].copy()

    @property
    def covariance_ne(self) -> np.ndarray:
        """The 2×2 position covariance (m²)."""
        return self._require_track().P[:2, :2].copy()

    @property
    def position_std_m(self) -> float:
        """One-sigma position uncertainty along the worst direction."""
        return float(math.sqrt(max(np.linalg.eigvalsh(self.covariance_ne)[-1], 0.0)))

    def covariance_ellipse(self, n_std: float = 2.0) -> CovarianceEllipse:
        eigenvalues, eigenvectors = np.linalg.eigh(self.covariance_ne)
        minor, major = np.sqrt(np.maximum(eigenvalues, 0.0)) * n_std
        major_axis = eigenvectors[:, 1]
        return CovarianceEllipse(self.position_ne, (float(major), float(minor)),
                                 float(math.atan2(major_axis[1], major_axis[0])))

    def _start(self, goal_ne: np.ndarray, t_s: float) -> None:
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.x = np.array([goal_ne[0], goal_ne[1], 0.0, 0.0])
        kf.H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
        kf.R = np.eye(2) * self.config.measurement_std_m ** 2
        kf.P = np.diag([self.config.measurement_std_m ** 2] * 2
                       + [self.config.initial_speed_std_mps ** 2] * 2)
        self._kf = kf
        self._t_s = self._last_update_t_s = t_s
        self._updates, self._consecutive_outliers = 1, 0

    def _require_track(self) -> KalmanFilter:
        if self._kf is None:
            raise RuntimeError("no track yet: call update() with a measurement first")
        return self._kf


def _constant_velocity(dt: float) -> np.ndarray:
    return np.array([[1.0, 0.0, dt, 0.0], [0.0, 1.0, 0.0, dt], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
