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
from mission.geometry import clip_to_fence, standoff_point_inside
from mission.navigation.navigator import Leg, NavState
from mission.schema import Geofence

TRACKING = "tracking"
COASTING = "coasting"
# A predicted person is kept at the stand-off plus twice the prediction's spread, and at least
# this much beyond it; the search pattern keeps at most SEARCH_SPREAD_CAP_M beyond (a spread of
# metres says the estimate is lost, not that the person fills the room).
COAST_MARGIN_M = 0.5
SEARCH_SPREAD_CAP_M = 1.0
COAST_TOLERANCE_M = 1.0
SEARCH_TOLERANCE_M = 0.8
MAX_WIDENING_M = 5.0         # the most the drift widens where a person is looked for


class LookFor(MissionBehaviour):
    """Tell the perception whom to look for, where they are expected and how far from there.

    The site is a place in the world; the vehicle knows where it is only as well as its estimate,
    which drifts (``vehicle.estimate_drift_mps``). After t seconds the site, as the vehicle sees
    it, may lie that rate × t away from where the person really is, so the person is looked for
    within the perception's ``match_radius_m`` widened by that much (at most ``MAX_WIDENING_M``).
    """

    def __init__(self, ctx: MissionContext, role: str, near: str, near_ne: tuple[float, float]) -> None:
        super().__init__(f"Look for {role} near {near}", ctx, writes=(bb.LOOK_FOR,))
        self.look_for = {"role": role, "near_ne": [float(near_ne[0]), float(near_ne[1])]}

    def update(self) -> Status:
        mission = self.ctx.mission
        widening_m = min(MAX_WIDENING_M, mission.vehicle.estimate_drift_mps * self.now_s())
        self.board.set(bb.LOOK_FOR, {**self.look_for, "radius_m": round(mission.perception.match_radius_m + widening_m, 1)})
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
    """While the target is hidden, fly towards its predicted goal, never nearer than the
    stand-off plus twice the prediction's spread (at least ``COAST_MARGIN_M``): a prediction is
    not a sighting, and only a fresh one lets the approach close in.

    The leg is planned and guarded like every other (:mod:`mission.navigation.navigator`), with
    the predicted person kept out of it at that distance. Bounded: it fails once the target has
    been unseen for longer than ``coast_s``. Arrived, it waits there for the person to show.
    """

    def __init__(self, ctx: MissionContext, role: str, coast_s: float, standoff_m: float) -> None:
        super().__init__(f"Coast to last known {role} goal", ctx, reads=(bb.target_key(role),))
        self.role = role
        self.coast_s = coast_s
        self.standoff_m = standoff_m
        self.begun = False

    def initialise(self) -> None:
        self.begun = False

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
        keep_m = self.standoff_m + max(COAST_MARGIN_M, 2.0 * spread_m(target))
        aim_ned = standoff_point_inside(goal_ned, self.position_ned(), keep_m, self.ctx.geofence)
        leg = Leg((float(aim_ned[0]), float(aim_ned[1])), f"last known {self.role}", COAST_TOLERANCE_M,
                  ((float(goal_ned[0]), float(goal_ned[1]), keep_m - 0.1),))
        if not self.begun:
            self.ctx.navigator.begin(leg)
            self.begun = True
        else:
            self.ctx.navigator.retarget(leg)
        status = self.ctx.navigator.update()
        if status.state == NavState.BLOCKED:
            self.feedback_message = f"coasting: {status.message}"
            return Status.FAILURE
        waiting = ", waiting for a sighting" if status.state == NavState.ARRIVED else ""
        self.feedback_message = f"coasting, unseen for {unseen_s:.1f} s, {keep_m:.1f} m off the prediction{waiting}"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if self.status == Status.RUNNING:
            self.ctx.navigator.halt()


def spread_m(target: dict) -> float:
    """The prediction's spread: the standard deviation along its longest axis (0 if unknown)."""
    covariance = target.get("covariance_ne")
    if covariance is None:
        return 0.0
    return float(math.sqrt(max(0.0, float(np.max(np.linalg.eigvalsh(np.asarray(covariance, dtype=float)))))))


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
        self.anchored_s = 0.0
        self.first_yaw_rad = 0.0

    def initialise(self) -> None:
        self.last_s = self.now_s()
        self.looked_s = 0.0
        self.hold_ned = self.position_ned()
        self.anchored_s = self.now_s()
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
        self.hold_ned, self.anchored_s = self.held_point(self.hold_ned, self.anchored_s)
        self.ctx.link.send_position_target_ned(self.hold_ned, yaw_rad=yaw_rad)
        self.feedback_message = f"heading {heading + 1} of {self.headings}"
        return Status.RUNNING


class ExpandingSquare(MissionBehaviour):
    """Fly an expanding square around a site (legs 1, 1, 2, 2, 3, 3, ... × spacing), inside the
    fence, one corner at a time, each leg planned and guarded (:mod:`mission.navigation.navigator`)
    and flown facing along it. A corner the way leaves no route to (inside a shelf, behind a
    wall) is skipped: the pattern is for looking, not for reaching every point of it. The
    person sought, if ever seen, is kept at the stand-off plus a margin from where they were."""

    def __init__(self, ctx: MissionContext, site: str, site_ne: tuple[float, float], *, spacing_m: float = 1.5,
                 legs: int = 8, fence: Geofence | None = None, role: str | None = None,
                 standoff_m: float = 1.0) -> None:
        super().__init__(f"Expanding square around {site}", ctx,
                         reads=(bb.target_key(role),) if role is not None else ())
        self.site = site
        self.site_ne = np.asarray(site_ne, dtype=float)
        self.spacing_m = spacing_m
        self.legs = legs
        self.fence = fence
        self.role = role
        self.standoff_m = standoff_m
        self.corners_ne = np.zeros((0, 2))
        self.leg = 0
        self.skipped = 0

    def initialise(self) -> None:
        self.corners_ne = clip_to_fence(square_pattern_ne(self.site_ne, self.spacing_m, self.legs),
                                        self.ctx.fence_in_world(self.fence))
        self.leg = 0
        self.skipped = 0
        self._begin_leg()

    def _begin_leg(self) -> None:
        avoid: tuple[tuple[float, float, float], ...] = ()
        target = (self.read(bb.target_key(self.role)) or {}) if self.role is not None else {}
        if target.get("goal_ned") is not None:
            keep_m = self.standoff_m + min(SEARCH_SPREAD_CAP_M, max(COAST_MARGIN_M, 2.0 * spread_m(target)))
            avoid = ((float(target["goal_ned"][0]), float(target["goal_ned"][1]), keep_m),)
        corner = self.corners_ne[self.leg]
        self.ctx.navigator.begin(Leg((float(corner[0]), float(corner[1])),
                                     f"corner {self.leg + 1} of the search", SEARCH_TOLERANCE_M, avoid))

    def update(self) -> Status:
        status = self.ctx.navigator.update()
        if status.done:
            if status.state == NavState.BLOCKED:
                self.skipped += 1
                self.ctx.record(event="corner skipped", step=self.name, message=status.message)
            self.leg += 1
            if self.leg >= len(self.corners_ne):
                self.feedback_message = "pattern flown" + (f" ({self.skipped} corners out of reach)"
                                                           if self.skipped else "")
                return Status.SUCCESS
            self._begin_leg()
            status = self.ctx.navigator.update()
        self.feedback_message = f"searching, leg {self.leg + 1} of {len(self.corners_ne)}: {status.message}"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if self.status == Status.RUNNING:
            self.ctx.navigator.halt()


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
