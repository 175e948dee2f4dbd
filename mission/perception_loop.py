"""Perception beside the tree: frame at the reported pose → detect → pick the target → track.

Each tick the executive offers the latest telemetry; a frame is taken every
``1 / frame_rate_hz`` seconds of the *vehicle's* clock (a camera's fixed rate, not as fast as
the host happens to manage), and its work runs on the perception worker, so a slow detector
never lowers the tick rate. On a real flight a frame that falls due while the last one is still
being worked on is skipped; in a lockstep dry run the executive waits for the work
(:meth:`PerceptionLoop.finish`) before the simulated clock moves on, so every due frame is
taken and its result is posted one tick later, however loaded the host. Results come back as
plain per-role target states for the blackboard.
"""
from __future__ import annotations

import logging
from concurrent.futures import Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np

from mission.context import Frame
from mission.relocalise import Fix, FramePrior, Relocaliser
from perception.camera import CameraIntrinsics, CameraMount, CameraPose, camera_pose_from_vehicle
from perception.obstacle_map import ObstacleMap
from perception.target import GoalConfig, estimate_goal, select_target
from perception.tracker import GoalTracker, TrackerConfig

log = logging.getLogger(__name__)

# The camera's rate on the vehicle clock. A D455 streams 30 fps; the pipeline here (grab, detect
# with YOLO11n, about 50 ms on one CPU core, locate, track) takes a frame every half second,
# which confirms a person (CONFIRM_FRAMES) within 1.5 s and leaves the companion's CPU free for
# the planner.
FRAME_RATE_HZ = 2.0
TRACKING_TIMEOUT_S = 1.5
# A new track is only "tracking" after this many frames agree: one stray box is not a person.
CONFIRM_FRAMES = 3
CONFIRM_GATE_M = 0.6         # each confirming detection this near the track (a walker moves 0.3 m a frame)
# A live track is moved only by detections near it. Someone else near the site takes the track
# over only after this many frames in a row show them and nobody near the track (the person was
# lost without the track noticing), so one false box cannot drag the goal metres away.
TAKEOVER_FRAMES = 4
# While the person is hidden the filter's uncertainty grows; allow it to grow this far before
# the track counts as lost, so the coast time (not the covariance) bounds the coast.
COAST_MAX_STD_M = 5.0
DEFAULT_MOUNT = CameraMount()   # forward, pitched 30° down (perception.camera)
# Ticks come at 0.1 s steps of a float clock: a frame due "now" is taken a hair early.
FRAME_TIME_SLACK_S = 1e-6


@dataclass(frozen=True)
class Capture:
    """One camera frame; ``people`` is the simulator's ground truth (None on a real camera)."""

    rgb: np.ndarray
    depth_m: np.ndarray | None
    people: Any = None


# (camera pose, vehicle time) -> Capture
CaptureFn = Callable[[Any, float], Capture]


def _autopilot_pose(pose: CameraPose, prior: FramePrior | None) -> CameraPose:
    if prior is None or not np.any(prior.applied_ne):
        return pose
    return replace(pose, position_ned=np.asarray(pose.position_ned, dtype=float) + [*prior.applied_ne, 0.0])


def frame_blind(frame: Frame | None) -> bool:
    """No frame yet, a depth image with no valid pixel, or (a camera without depth) a black image."""
    if frame is None:
        return True
    if frame.depth_m is not None:
        return not np.any(frame.depth_m > 0)
    return int(frame.rgb.max(initial=0)) < 8


@dataclass
class PerceptionResult:
    frame: Frame
    targets: dict[str, dict]      # role -> {"state", "goal_ned", "last_seen_s"}
    detections: int
    people_ne: list[list[float]] = field(default_factory=list)   # where everyone detected stands
    map_update: Any = None        # perception.obstacle_map.MapUpdate: what the frame's depth shows
    drift_fix: Fix | None = None  # what the frame's depth says of the estimate's drift


class PerceptionLoop:
    def __init__(self, capture: CaptureFn, detector: Any, intrinsics: CameraIntrinsics, *,
                 mount: CameraMount = DEFAULT_MOUNT, confidence_min: float = 0.4,
                 coast_s: float = 8.0, match_radius_m: float = 4.0,
                 frame_rate_hz: float = FRAME_RATE_HZ, obstacle_map: ObstacleMap | None = None,
                 relocaliser: Relocaliser | None = None) -> None:
        self.capture = capture
        self.detector = detector
        self.obstacle_map = obstacle_map
        self.relocaliser = relocaliser
        self.intrinsics = intrinsics
        self.mount = mount
        self.confidence_min = confidence_min
        self.goal_config = GoalConfig(site_radius_m=match_radius_m)
        # Frames arrive every few tenths of a second of vehicle time (more with a fast SITL):
        # a track stays "tracking" across one or two frames without the person.
        self.tracker_config = TrackerConfig(coast_limit_s=coast_s, tracking_timeout_s=TRACKING_TIMEOUT_S,
                                            max_position_std_m=COAST_MAX_STD_M)
        self.trackers: dict[str, GoalTracker] = {}
        self.last_seen_s: dict[str, float] = {}
        self.confirmations: dict[str, int] = {}    # role -> frames that agreed since the track started
        self.strays: dict[str, int] = {}           # role -> frames in a row with someone else only
        self.detections_ne: dict[str, tuple[float, list[float]]] = {}  # role -> (time, goal) the filter last took
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="perception")
        self._future: Future | None = None
        self.frame_period_s = 1.0 / frame_rate_hz
        self._next_frame_s: float | None = None
        self.frames = 0

    def offer(self, telemetry: Any, t_s: float, look_for: dict | None,
              prior: FramePrior | None = None) -> PerceptionResult | None:
        """Collect the last frame's result if its work is done, and take a new frame if one is
        due at ``t_s`` (vehicle time) and the worker is free. ``telemetry`` is in the world frame;
        ``prior`` says how it was corrected from the autopilot's (None: it was not)."""
        result = None
        if self._future is not None:
            if not self._future.done():
                return None
            future, self._future = self._future, None
            error = future.exception()
            if error is not None:
                log.warning("perception failed: %s", error)
            else:
                result = future.result()
        if self._next_frame_s is None:
            self._next_frame_s = t_s
        if t_s >= self._next_frame_s - FRAME_TIME_SLACK_S:
            # The next frame is due a period on; frames missed while the worker was busy are skipped.
            missed = max(0, int((t_s - self._next_frame_s) / self.frame_period_s + FRAME_TIME_SLACK_S))
            self._next_frame_s += (missed + 1) * self.frame_period_s
            self._future = self._worker.submit(self._perceive, telemetry, t_s, dict(look_for) if look_for else None,
                                               prior)
        return result

    def finish(self) -> None:
        """Wait for the frame being worked on (a lockstep dry run's clock waits for it)."""
        if self._future is not None:
            wait([self._future])

    def close(self) -> None:
        self._worker.shutdown(wait=True, cancel_futures=True)

    def _perceive(self, telemetry: Any, t_s: float, look_for: dict | None,
                  prior: FramePrior | None) -> PerceptionResult:
        pose = camera_pose_from_vehicle(telemetry.position_ned, telemetry.roll_rad, telemetry.pitch_rad,
                                        telemetry.yaw_rad, self.mount)
        # The camera is asked for the frame at the autopilot's own pose (a simulator renders from
        # there plus its estimate's error); everything the frame shows is placed at the world pose.
        shot = self.capture(_autopilot_pose(pose, prior), t_s)
        if shot.people is not None and hasattr(self.detector, "set_ground_truth"):
            self.detector.set_ground_truth(shot.people)
        frame = Frame(shot.rgb, shot.depth_m, pose, t_s)
        # a dark frame (a camera dropout) shows nobody: whatever a detector reports on it is noise
        detections = [] if frame_blind(frame) else [
            d for d in self.detector.detect(shot.rgb) if d.confidence >= self.confidence_min]
        if look_for is not None:
            self._track(look_for, detections, frame)
        self.frames += 1
        people_ne = [estimate.goal_ne.tolist() for estimate in
                     (estimate_goal(d, frame.depth_m, self.intrinsics, pose) for d in detections) if estimate is not None]
        # what the depth shows of the way ahead, worked out here; the tick folds it into the map
        map_update = (self.obstacle_map.observe(frame.depth_m, self.intrinsics, pose, t_s)
                      if self.obstacle_map is not None and frame.depth_m is not None and not frame_blind(frame) else None)
        drift_fix = None
        if map_update is not None and self.obstacle_map is not None and self.relocaliser is not None and prior is not None:
            drift_fix = self.relocaliser.observe(self.obstacle_map.centres_of_flat(map_update.top_cells),
                                                 people_ne, prior, t_s)
        return PerceptionResult(frame, {role: self._target_state(role, t_s) for role in self.trackers},
                                len(detections), people_ne, map_update, drift_fix)

    def _track(self, look_for: dict, detections: list, frame: Frame) -> None:
        role = look_for["role"]
        tracker = self.trackers.setdefault(role, GoalTracker(self.tracker_config))
        live = tracker.state_at(frame.time_s) != "lost"
        track_ne = tracker.position_ne if live else None
        near_ned = np.array([*look_for["near_ne"], 0.0])
        config = self.goal_config
        if look_for.get("radius_m") is not None:     # widened for the estimate's drift (LookFor)
            config = replace(config, site_radius_m=float(look_for["radius_m"]))
        # someone the mission already knows as another role is not this one (the doctor is not
        # the victim), and the step may ask for a person by place (find: the one nearest the site)
        others_ne = [other.position_ne for other_role, other in self.trackers.items()
                     if other_role != role and other_role in self.last_seen_s]
        prefer_ne = look_for.get("prefer_ne")
        estimate = select_target(detections, frame.depth_m, self.intrinsics, frame.pose,
                                 expected_ned=near_ned, track_ne=track_ne, config=config,
                                 prefer_ne=None if prefer_ne is None else np.asarray(prefer_ne, dtype=float),
                                 exclude_ne=others_ne)
        if estimate is None:
            self.strays[role] = 0
            if live:  # a lost track keeps its last estimate: extrapolating it on would only run away
                tracker.predict(frame.time_s)
            return
        on_track = estimate.selected_by == "track" or (
            estimate.selected_by == "preferred" and track_ne is not None
            and float(np.linalg.norm(estimate.goal_ne - np.asarray(track_ne))) <= CONFIRM_GATE_M)
        if estimate.selected_by == "preferred" and not on_track:
            # the person asked for takes the track over at once: the step chose them from what it saw
            tracker = self.trackers[role] = GoalTracker(self.tracker_config)
            live, on_track = False, True
        unconfirmed = live and self.confirmations.get(role, 0) < CONFIRM_FRAMES
        if live and not unconfirmed and not on_track:
            self.strays[role] = self.strays.get(role, 0) + 1
            if self.strays[role] < TAKEOVER_FRAMES:
                tracker.predict(frame.time_s)
                return
            tracker = self.trackers[role] = GoalTracker(self.tracker_config)
        self.strays[role] = 0
        if unconfirmed and (not on_track
                            or float(np.linalg.norm(estimate.goal_ne - np.asarray(track_ne))) > CONFIRM_GATE_M):
            # Nobody near the unconfirmed track: what started it did not come back. Start again
            # on this detection, so that scattered boxes (false positives anywhere near the site)
            # never confirm one another into a target. The gate to confirm is tighter than the
            # one to follow: false boxes on a wall a metre ahead all land within the follow gate
            # of one another, a person's own detections within a few tenths of a metre.
            tracker = self.trackers[role] = GoalTracker(self.tracker_config)
        result = tracker.update(estimate.goal_ne, frame.time_s)
        if result == "started":
            self.confirmations[role] = 0
        if result in ("started", "accepted"):
            self.detections_ne[role] = (frame.time_s, [float(v) for v in estimate.goal_ne])
            self.confirmations[role] = self.confirmations.get(role, 0) + 1
            if self.confirmations[role] >= CONFIRM_FRAMES:
                self.last_seen_s[role] = frame.time_s

    def _target_state(self, role: str, t_s: float) -> dict:
        """The track as of the frame just processed (the goal is the filter's estimate).

        ``tentative``: seen, not yet confirmed by ``CONFIRM_FRAMES`` frames; ``unseen``: never
        confirmed; otherwise the tracker's ``tracking``, ``coasting`` or ``lost``.
        """
        tracker = self.trackers[role]
        state = tracker.state_at(t_s)
        if state == "tracking" and self.confirmations.get(role, 0) < CONFIRM_FRAMES:
            return {"state": "tentative", "goal_ned": None, "last_seen_s": self.last_seen_s.get(role)}
        if role not in self.last_seen_s:
            return {"state": "unseen", "goal_ned": None, "last_seen_s": None}
        detected = self.detections_ne.get(role)
        return {"state": state, "goal_ned": [*tracker.position_ne.tolist(), 0.0],
                "last_seen_s": self.last_seen_s[role], "covariance_ne": tracker.covariance_ne.tolist(),
                # this frame's detection (the measurement the filter took), for the log's map
                "detected_ne": detected[1] if detected is not None and detected[0] == t_s else None}
