"""Keeping the world frame on the world while the autopilot's estimate drifts.

The mission's sites, fence and home are surveyed in the world; the autopilot flies on an
estimate that walks off it (``vehicle.estimate_drift_mps``, up to a few centimetres a second:
four metres over a search). Left alone, a site near the fence ends up outside it, and home
somewhere in a wall. Two parts put it right:

- :class:`Relocaliser`, on the perception worker: each depth frame's standing points are matched
  against the reference survey (:mod:`perception.scan_match`), and frames taken while the frame
  was known well are added to it. Its :class:`Fix` is a measurement of the offset.
- :class:`DriftFilter`, on the tick: a Kalman filter on the offset and the rate it drifts at, fed
  the fixes; between fixes it predicts on the rate (where the correction stays on the
  executive's side; where the fixes go to the autopilot it learns no rate, see :meth:`fed`).

Where the fix goes depends on the autopilot. One whose EKF takes external navigation (ArduPilot
with ``VISO_TYPE`` 1 and ``EK3_SRC1_POSXY`` 6, as on a GPS-denied copter) is sent each fix as a
VISION_POSITION_ESTIMATE and corrects its own estimate: its frame, its fence, its RTL and its
log all come back onto the world. Any other has the correction kept on the companion: the
filter moves the link's world frame (:class:`flight.world_frame.WorldFrame`) toward its estimate
at no more than ``MAX_SHIFT_RATE_MPS`` (a correction never jerks the vehicle), and the geofence
is kept in both frames (:meth:`mission.context.MissionContext.fence_in_world`), since the
autopilot's own fence still goes by its estimate.

The filter starts at zero offset: the autopilot's origin is where the world frame was set at boot.
A camera without depth, a featureless field, or a drift of zero in the mission leave it there.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from perception.scan_match import ReferenceMap, ShiftFix

MAX_SHIFT_RATE_MPS = 0.1      # how fast the applied correction may move (a gentle drift of the target)
# What one fix sent to the autopilot may correct. The vehicle's position controller follows its
# estimate: a correction of c moves the real vehicle by c. Within NEAR_PERSON_M of someone that
# is a lurch toward or past them: there the steps are CAREFUL_STEP_M (two fixes a second: 0.1
# m/s, five times the drift a vehicle is declared for by default); elsewhere FREE_STEP_M, a
# push like the wind's, so that the drift gathered out of the surveyed area is made up quickly
# (at 5 cm everywhere, a vehicle coming home 2 m off took its own home for a wall: "no way").
NEAR_PERSON_M = 3.0
CAREFUL_STEP_M = 0.05
FREE_STEP_M = 0.25
INSERT_SIGMA_M = 0.12         # frames are surveyed into the reference only while the frame is known this well
GATE_CHI2 = 9.21              # a fix farther than this (squared Mahalanobis, 2 dof, 99 %) is discarded
PERSON_CLEAR_M = 0.6          # points this near a detected person are not surveyed (people walk)
MIN_WINDOW_M = 0.4
MAX_WINDOW_M = 2.5
# The drift rate itself wanders: it may change by about its own size over this long
RATE_CHANGE_S = 120.0
OFFSET_NOISE_MPS = 0.005      # and the offset wanders this much beside it (per √s)
UNTAKEN_SHARE = 0.5           # of a correction sent to the autopilot, this much may not have been taken
# The drift declared for the vehicle bounds how far its estimate can have gone: a fix that puts
# it farther than this many times the declared rate times the time since the start (and
# PLAUSIBLE_SLACK_M) is a false match, however well it scored, and is dropped.
SENT_MEMORY_S = 30.0          # corrections sent are remembered this long (a frame is never older)
PLAUSIBLE_FACTOR = 3.0
PLAUSIBLE_SLACK_M = 0.3


@dataclass(frozen=True)
class FramePrior:
    """What the world frame was when a frame was taken: the offset applied to the pose, and the
    filter's estimate of the true offset with its covariance (all NE, m)."""

    applied_ne: np.ndarray
    mean_ne: np.ndarray
    covariance_ne: np.ndarray


@dataclass(frozen=True)
class Fix:
    """A measurement of the offset from one frame (m, NE) at vehicle time ``time_s``."""

    time_s: float
    offset_ne: np.ndarray
    covariance_ne: np.ndarray
    score: float


class Relocaliser:
    """Matches frames against the reference survey and extends it (perception worker only)."""

    def __init__(self, origin_ne: np.ndarray, resolution_m: float, shape: tuple[int, int]) -> None:
        self.reference = ReferenceMap(origin_ne, resolution_m, shape)
        self.fixes = 0
        self.rejected = 0

    def observe(self, standing_ne: np.ndarray, people_ne: list[list[float]], prior: FramePrior,
                time_s: float) -> Fix | None:
        """One frame's standing points (N×2, world frame as posed with ``prior.applied_ne``)."""
        points = np.asarray(standing_ne, dtype=float).reshape(-1, 2)
        if len(people_ne) and len(points):
            people = np.asarray(people_ne, dtype=float).reshape(-1, 2)
            near = np.min(np.linalg.norm(points[:, None, :] - people[None, :, :], axis=2), axis=1)
            points = points[near > PERSON_CLEAR_M]
        cells = self.reference.cells_of(points)
        expected_shift = prior.mean_ne - prior.applied_ne
        sigma_m = _largest_sigma(prior.covariance_ne)
        window_m = float(np.clip(np.linalg.norm(expected_shift) + 3.0 * sigma_m + 0.3, MIN_WINDOW_M, MAX_WINDOW_M))
        shift = self.reference.match(cells, window_m)
        fix = None if shift is None else self._gated(shift, prior, time_s)
        # survey the frame in, laid where the best estimate of the offset puts it
        if fix is not None:
            posterior = _posterior_covariance(prior.covariance_ne, fix.covariance_ne)
            self._survey(points, fix.offset_ne - prior.applied_ne, posterior)
        else:
            self._survey(points, expected_shift, prior.covariance_ne)
        return fix

    def _gated(self, shift: ShiftFix, prior: FramePrior, time_s: float) -> Fix | None:
        offset = prior.applied_ne + shift.shift_ne
        innovation = offset - prior.mean_ne
        spread = prior.covariance_ne + shift.covariance_ne
        if float(innovation @ np.linalg.solve(spread, innovation)) > GATE_CHI2:
            self.rejected += 1
            return None
        self.fixes += 1
        return Fix(float(time_s), offset, shift.covariance_ne, shift.score)

    def _survey(self, points_ne: np.ndarray, shift_ne: np.ndarray, covariance_ne: np.ndarray) -> None:
        if _largest_sigma(covariance_ne) <= INSERT_SIGMA_M and np.linalg.norm(shift_ne) <= INSERT_SIGMA_M:
            self.reference.insert(self.reference.cells_of(points_ne - shift_ne))


class DriftFilter:
    """The offset (autopilot minus world, NE) and its rate: a constant-velocity Kalman filter."""

    def __init__(self, drift_mps: float, start_s: float = 0.0) -> None:
        self.drift_mps = float(drift_mps)
        self.x = np.zeros(4)                     # offset n, e (m); rate n, e (m/s)
        self.P = np.diag([1e-6, 1e-6, self.drift_mps ** 2, self.drift_mps ** 2])
        self.time_s = float(start_s)
        self.start_s = float(start_s)
        self.applied_ne = np.zeros(2)
        self.corrected_ne = np.zeros(2)         # the corrections sent to the autopilot, summed
        self.fixes = 0
        self.implausible = 0
        self.largest_step_m = 0.0
        self._sent: list[tuple[float, np.ndarray]] = []   # (vehicle time, correction) sent to the autopilot

    @property
    def enabled(self) -> bool:
        return self.drift_mps > 0.0

    def predict(self, t_s: float) -> None:
        dt = t_s - self.time_s
        if dt <= 0:
            return
        F = np.eye(4)
        F[0, 2] = F[1, 3] = dt
        q_rate = self.drift_mps ** 2 / RATE_CHANGE_S * dt
        q_offset = OFFSET_NOISE_MPS ** 2 * dt
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + np.diag([q_offset, q_offset, q_rate, q_rate])
        self.time_s = t_s

    def plausible(self, fix: Fix) -> bool:
        """Whether the drift the fix implies since the start is within the declared rate's reach
        (where the fixes go to the autopilot, the offset it shows now: the corrections sent add
        up to more than the drift where the EKF takes a part of each)."""
        drift_m = float(np.linalg.norm(fix.offset_ne))
        if drift_m <= PLAUSIBLE_FACTOR * self.drift_mps * (fix.time_s - self.start_s) + PLAUSIBLE_SLACK_M:
            return True
        self.implausible += 1
        return False

    def update(self, fix: Fix) -> None:
        """Fold in a fix (taken at or before now: its time is not replayed, the lag is a tick)."""
        if self.plausible(fix):
            self._fold(fix)

    def _fold(self, fix: Fix) -> None:
        H = np.zeros((2, 4))
        H[0, 0] = H[1, 1] = 1.0
        S = H @ self.P @ H.T + fix.covariance_ne
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x = self.x + K @ (fix.offset_ne - H @ self.x)
        self.P = (np.eye(4) - K @ H) @ self.P
        self.P = 0.5 * (self.P + self.P.T)
        self.fixes += 1

    def fed(self, fix: Fix, max_step_m: float = CAREFUL_STEP_M, now_s: float | None = None) -> np.ndarray | None:
        """Fold in a fix that goes to the autopilot's EKF: returns the correction to send (the
        offset's estimate beyond the applied one, at most ``max_step_m``). The EKF corrects its
        estimate by it, so the filter takes it off its own; how much of it the EKF took is not
        known, which ``UNTAKEN_SHARE`` of it adds to the uncertainty. None when the fix is not
        plausible.

        No drift rate is learnt here: the correction is the fix's own weight times what it
        measured. With a rate, every correction would also carry the drift the filter expects
        since the last one, and that drift, sent to the EKF, is what the next fix measures: a
        loop that feeds itself (a rate learnt once, wrongly, runs the estimate away). The rate
        stays unknown, as wide as the declared drift, and only widens the next match's window.

        A fix is of its frame's moment, and the frame may be a second or more old by the time
        its match is done (a loaded host, a slow detector): corrections sent since then were not
        in what it saw, so they come off what it measured before it is folded in. Folded as they
        were, each late fix asked again for what had been sent, and the corrections fed on
        themselves (a default dry run under load corrected 3.7 m with no drift at all and flew
        into the partition wall). ``now_s`` (vehicle time) stamps the correction sent."""
        if not self.plausible(fix):
            return None
        self._forget_rate()
        since_ne = sum((sent_ne for sent_s, sent_ne in self._sent if sent_s > fix.time_s), np.zeros(2))
        self._fold(replace(fix, offset_ne=np.asarray(fix.offset_ne, dtype=float) - since_ne))
        correction_ne = self.x[:2] - self.applied_ne
        step_m = float(np.linalg.norm(correction_ne))
        if step_m > max_step_m:       # the rest stays the filter's, for the next fixes to send
            correction_ne = correction_ne * (max_step_m / step_m)
        self.corrected_ne = self.corrected_ne + correction_ne
        sent_s = fix.time_s if now_s is None else now_s
        self._sent = [(t_s, c_ne) for t_s, c_ne in self._sent if t_s > sent_s - SENT_MEMORY_S] + [(sent_s, correction_ne)]
        self.x[:2] = self.x[:2] - correction_ne
        self._forget_rate()
        self.P[:2, :2] += np.outer(correction_ne, correction_ne) * UNTAKEN_SHARE ** 2
        return correction_ne

    def _forget_rate(self) -> None:
        self.x[2:] = 0.0
        self.P[2:, :] = 0.0
        self.P[:, 2:] = 0.0
        self.P[2:, 2:] = np.eye(2) * self.drift_mps ** 2

    def prior(self) -> FramePrior:
        return FramePrior(self.applied_ne.copy(), self.x[:2].copy(), self.P[:2, :2].copy())

    def step_applied(self, dt_s: float) -> np.ndarray:
        """Move the applied offset toward the estimate, at most ``MAX_SHIFT_RATE_MPS``; returns it."""
        gap = self.x[:2] - self.applied_ne
        distance = float(np.linalg.norm(gap))
        limit = MAX_SHIFT_RATE_MPS * max(dt_s, 0.0)
        step = gap if distance <= limit else gap * (limit / distance)
        self.applied_ne = self.applied_ne + step
        self.largest_step_m = max(self.largest_step_m, distance)
        return self.applied_ne

    def summary(self) -> dict:
        return {"offset_ne": [round(float(v), 3) for v in self.applied_ne],
                "rate_ne_mps": [round(float(v), 4) for v in self.x[2:]],
                "sigma_m": round(_largest_sigma(self.P[:2, :2]), 3), "fixes": self.fixes,
                "implausible_fixes": self.implausible,
                "corrected_ne": [round(float(v), 3) for v in self.corrected_ne],
                "largest_gap_m": round(self.largest_step_m, 3)}


def _largest_sigma(covariance: np.ndarray) -> float:
    return math.sqrt(max(float(np.max(np.linalg.eigvalsh(covariance))), 0.0))


def _posterior_covariance(prior: np.ndarray, measurement: np.ndarray) -> np.ndarray:
    return np.linalg.inv(np.linalg.inv(prior + np.eye(2) * 1e-12) + np.linalg.inv(measurement))
