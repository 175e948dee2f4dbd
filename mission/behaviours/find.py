"""Keeping a person in sight: is the target tracked, coast on its last known goal, search.

A ``find`` step is a fallback over these, in priority order: the target is tracked (done) →
fly towards the Kalman filter's predicted goal while it coasts, for a bounded time → search
around the site where the person is expected (a yaw scan, then an expanding square) → fail.
"""
from __future__ import annotations

import math

import numpy as np
from py_trees.common import Status

from mission import blackboard as bb
from mission.behaviours.base import MissionBehaviour
from mission.context import MissionContext
from mission.geometry import clip_to_fence, standoff_point_inside, yaw_towards_rad
from mission.perception_loop import frame_blind
from mission.schema import Geofence

TRACKING = "tracking"
COASTING = "coasting"
# Re-send the coasting path only when the predicted goal has moved this far: a new path
# restarts the streamer's carrot.
COAST_REPATH_M = 0.2
STANDOFF_MARGIN_M = 0.1


class LookFor(MissionBehaviour):
    """Tell the perception whom to look for and where they are expected."""

    def __init__(self, ctx: MissionContext, role: str, near: str, near_ne: tuple[float, float]) -> None:
        super().__init__(f"Look for {role} near {near}", ctx, writes=(bb.LOOK_FOR,))
        self.look_for = {"role": role, "near_ne": [float(near_ne[0]), float(near_ne[1])]}

    def update(self) -> Status:
        self.board.set(bb.LOOK_FOR, dict(self.look_for))
        return Status.SUCCESS


class TargetTracked(MissionBehaviour):
    """Succeeds while the tracker has a fresh detection of the role."""

    def __init__(self, ctx: MissionContext, role: str) -> None:
        super().__init__(f"{role.capitalize()} tracked?", ctx, reads=(bb.target_key(role),))
        self.role = role

    def update(self) -> Status:
        target = self.read(bb.target_key(self.role)) or {}
        state = target.get("state", "unseen")
        self.feedback_message = state
        return Status.SUCCESS if state == TRACKING else Status.FAILURE


class CoastToLastKnownGoal(MissionBehaviour):
    """While the target is hidden, fly towards its predicted goal (never inside the stand-off).

    Bounded: it fails once the target has been unseen for longer than ``coast_s``. The predicted
    goal may be wrong, so the depth proximity guard (:mod:`mission.proximity`) also watches the
    way ahead: anything inside the stand-off there stops the coast, which then holds.
    """

    def __init__(self, ctx: MissionContext, role: str, coast_s: float, standoff_m: float) -> None:
        super().__init__(f"Coast to last known {role} goal", ctx, reads=(bb.target_key(role),))
        self.role = role
        self.coast_s = coast_s
        self.standoff_m = standoff_m
        self.flying_to_ne: np.ndarray | None = None
        self.hold_ned: np.ndarray | None = None      # where the guard stopped the coast

    def initialise(self) -> None:
        self.flying_to_ne = None
        self.hold_ned = None

    def update(self) -> Status:
        target = self.read(bb.target_key(self.role)) or {}
        if target.get("state") != COASTING or target.get("goal_ned") is None:
            self.feedback_message = f"no goal to coast on ({target.get('state', 'unseen')})"
            return Status.FAILURE
        unseen_s = self.now_s() - float(target.get("last_seen_s", -math.inf))
        if unseen_s > self.coast_s:
            self.feedback_message = f"unseen for {unseen_s:.1f} s: stop coasting"
            return Status.FAILURE
        goal_ned = np.asarray(target["goal_ned"], dtype=float)
        position_ned = self.position_ned()
        if self.hold_ned is None and self._blocked(position_ned, goal_ned):
            self.ctx.stop_flying()
            self.hold_ned = position_ned.copy()
        if self.hold_ned is not None:
            self.ctx.link.send_position_target_ned(self.hold_ned, yaw_rad=yaw_towards_rad(self.hold_ned, goal_ned))
            self.feedback_message = f"holding: something inside the stand-off ahead, unseen for {unseen_s:.1f} s"
            return Status.RUNNING
        aim_ned = standoff_point_inside(goal_ned, position_ned, self.standoff_m + STANDOFF_MARGIN_M,
                                        self.ctx.mission.safety.geofence)
        if self.flying_to_ne is None or np.linalg.norm(aim_ned[:2] - self.flying_to_ne) > COAST_REPATH_M:
            self.ctx.streamer.fly_path(np.array([position_ned, aim_ned]), self.ctx.mission.vehicle.speed_mps,
                                       yaw_rad=yaw_towards_rad(position_ned, goal_ned))
            self.flying_to_ne = aim_ned[:2].copy()
        self.feedback_message = f"coasting, unseen for {unseen_s:.1f} s"
        return Status.RUNNING

    def _blocked(self, position_ned: np.ndarray, goal_ned: np.ndarray) -> bool:
        ahead_m = self.standoff_intrusion_m(position_ned, goal_ned, self.standoff_m)
        if ahead_m is None:
            return False
        self.ctx.record(event="proximity", role=self.role, ahead_m=round(ahead_m, 3))
        return True

    def terminate(self, new_status: Status) -> None:
        if self.status == Status.RUNNING:
            self.ctx.stop_flying()


class YawScan(MissionBehaviour):
    """Turn on the spot through a full circle, pausing at each heading so the camera can look.

    While the perception has a sighting it has not confirmed yet (``tentative``) the scan stays
    on its heading: turning away would lose what it is about to confirm.
    """

    def __init__(self, ctx: MissionContext, role: str, headings: int = 8, dwell_s: float = 2.5) -> None:
        super().__init__("Yaw scan", ctx, reads=(bb.target_key(role),))
        self.role = role
        self.headings = headings
        self.dwell_s = dwell_s
        self.last_s = 0.0
        self.looked_s = 0.0          # time spent looking, not counting pauses on a sighting
        self.hold_ned = np.zeros(3)
        self.first_yaw_rad = 0.0

    def initialise(self) -> None:
        self.last_s = self.now_s()
        self.looked_s = 0.0
        self.hold_ned = self.position_ned()
        self.first_yaw_rad = float(self.read(bb.YAW_RAD, 0.0))
        self.ctx.stop_flying()

    def update(self) -> Status:
        now_s = self.now_s()
        target = self.read(bb.target_key(self.role)) or {}
        if target.get("state") != "tentative":
            self.looked_s += now_s - self.last_s
        self.last_s = now_s
        heading = int(self.looked_s // self.dwell_s)  # the heading it started on is looked at first
        if heading >= self.headings:
            self.feedback_message = "scanned all round"
            return Status.SUCCESS
        yaw_rad = self.first_yaw_rad + heading * 2.0 * math.pi / self.headings
        self.ctx.link.send_position_target_ned(self.hold_ned, yaw_rad=yaw_rad)
        self.feedback_message = f"heading {heading + 1} of {self.headings}"
        return Status.RUNNING


class ExpandingSquare(MissionBehaviour):
    """Fly an expanding square around a site (legs 1, 1, 2, 2, 3, 3, ... × spacing), inside the
    fence, one leg at a time with the camera facing along the leg."""

    def __init__(self, ctx: MissionContext, site: str, site_ne: tuple[float, float], *, spacing_m: float = 1.5,
                 legs: int = 8, fence: Geofence | None = None) -> None:
        super().__init__(f"Expanding square around {site}", ctx)
        self.site_ne = np.asarray(site_ne, dtype=float)
        self.spacing_m = spacing_m
        self.legs = legs
        self.fence = fence
        self.corners_ned = np.zeros((0, 3))
        self.leg = 0
        self.holding_blind = False

    def initialise(self) -> None:
        down_m = -self.ctx.mission.vehicle.altitude_m
        points_ne = clip_to_fence(square_pattern_ne(self.site_ne, self.spacing_m, self.legs), self.fence)
        self.corners_ned = np.column_stack([points_ne, np.full(len(points_ne), down_m)])
        self.leg = 0
        self.holding_blind = False
        self._fly_leg()

    def _fly_leg(self) -> None:
        start_ned = self.position_ned() if self.leg == 0 else self.corners_ned[self.leg - 1]
        end_ned = self.corners_ned[self.leg]
        yaw_rad = (yaw_towards_rad(start_ned, end_ned) if np.linalg.norm(end_ned[:2] - start_ned[:2]) > 0.1
                   else float(self.read(bb.YAW_RAD, 0.0)))
        self.ctx.streamer.fly_path(np.array([self.position_ned(), end_ned]), self.ctx.mission.vehicle.speed_mps,
                                   yaw_rad=yaw_rad)

    def update(self) -> Status:
        if frame_blind(self.ctx.latest_frame):
            # A pattern flown without eyes can take the vehicle into the very person it looks
            # for: hold until the camera sees again (the step's time limit ends a long blackout).
            if not self.holding_blind:
                self.ctx.stop_flying()
                self.holding_blind = True
            self.feedback_message = "camera blind: holding"
            return Status.RUNNING
        if self.holding_blind:
            self.holding_blind = False
            self._fly_leg()
        done, remaining_m = self.ctx.streamer.progress
        if done:
            self.leg += 1
            if self.leg >= len(self.corners_ned):
                self.feedback_message = "pattern flown"
                return Status.SUCCESS
            self._fly_leg()
        self.feedback_message = f"searching, leg {self.leg + 1} of {len(self.corners_ned)}"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if self.status == Status.RUNNING:
            self.ctx.stop_flying()


class NotFound(MissionBehaviour):
    """The last resort of a search: fail the step with a clear reason (the safe state follows)."""

    def __init__(self, ctx: MissionContext, role: str, near: str) -> None:
        super().__init__(f"{role.capitalize()} not found", ctx)
        self.role, self.near = role, near

    def update(self) -> Status:
        self.feedback_message = f"no {self.role} found near {self.near} after the search"
        return Status.FAILURE


def square_pattern_ne(centre_ne: np.ndarray, spacing_m: float, legs: int) -> np.ndarray:
    """The corners of an expanding square starting at ``centre_ne``: east, south, west, north, ..."""
    directions_ne = np.array([[0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [1.0, 0.0]])
    points = [np.asarray(centre_ne, dtype=float)]
    for leg in range(legs):
        length_m = spacing_m * (leg // 2 + 1)
        points.append(points[-1] + directions_ne[leg % 4] * length_m)
    return np.array(points)
