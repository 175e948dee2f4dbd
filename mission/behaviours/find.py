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
from mission.context import MissionContext, tracked_goals_ne
from mission.geometry import clip_to_fence, standoff_point_inside, yaw_towards_rad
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
# Choosing whom a site names (TargetTracked): someone nearer the site than the track by this
# much, seen in this many frames within this long, is looked for this long before being passed over.
NEARER_BY_M = 1.0
NEARER_HITS = 5
NEARER_WITHIN_S = 60.0
PREFER_S = 25.0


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
    """Succeeds while the tracker has a fresh detection of the role.

    Given the site (``near_ne``, in a find step), it also chooses whom: the person a site names
    is the one nearest it. A track that someone the camera has seen (``NEARER_HITS`` frames, in
    the last ``NEARER_WITHIN_S``) stands nearer the site than, by ``NEARER_BY_M``, is not the one
    yet: the perception is asked for that person by place (``prefer_ne`` in what it looks for)
    and the vehicle turns on the spot to face them (RUNNING), for up to ``PREFER_S``.
    Not seen again by then, they are passed over and the track is taken as it is. People known
    to be someone else (another role's track) are never the one.
    """

    def __init__(self, ctx: MissionContext, role: str, near_ne: tuple[float, float] | None = None) -> None:
        super().__init__(f"{role.capitalize()} tracked?", ctx, reads=(bb.target_key(role), bb.LOOK_FOR),
                         writes=(bb.LOOK_FOR,) if near_ne is not None else ())
        self.role = role
        self.near_ne = None if near_ne is None else np.asarray(near_ne, dtype=float)
        self.preferring: tuple[np.ndarray, float, np.ndarray] | None = None   # (whom, since when, held where)
        self.passed_over: list[np.ndarray] = []

    def update(self) -> Status:
        target = self.read(bb.target_key(self.role)) or {}
        state = target.get("state", "unseen")
        self.feedback_message = state
        if self.preferring is not None:
            return self._choosing(target, state)
        if state != TRACKING:
            return Status.FAILURE
        if self.near_ne is None or target.get("goal_ned") is None:
            return Status.SUCCESS
        nearer_ne = self._someone_nearer(np.asarray(target["goal_ned"], dtype=float)[:2])
        if nearer_ne is None:
            return Status.SUCCESS
        self.preferring = (nearer_ne, self.now_s(), self.position_ned())
        self.ctx.record(event="someone nearer", role=self.role, at_ne=[round(float(v), 2) for v in nearer_ne])
        self._prefer(nearer_ne)
        return self._choosing(target, state)

    def _choosing(self, target: dict, state: str) -> Status:
        """Turned on the spot towards the person preferred, until the perception has them (or the
        time is up and they are passed over)."""
        assert self.preferring is not None
        prefer_ne, since_s, hold_ned = self.preferring
        goal_ned = target.get("goal_ned")
        if state == TRACKING and goal_ned is not None and float(
                np.linalg.norm(np.asarray(goal_ned, dtype=float)[:2] - prefer_ne)) < NEARER_BY_M:
            self.preferring = None        # the track is theirs now
            self._prefer(None)
            return Status.SUCCESS
        if self.now_s() - since_s > PREFER_S:
            self.passed_over.append(prefer_ne)     # not seen again: not there, or not a person
            self.preferring = None
            self._prefer(None)
            return Status.SUCCESS if state == TRACKING else Status.FAILURE
        if state == "tentative":
            return Status.FAILURE   # the search holds its heading while a sighting is confirmed
        # hover where the choice began, facing them: the camera must see who stands there
        hold_ned, _ = self.held_point(hold_ned, since_s)
        self.ctx.link.send_position_target_ned(hold_ned, yaw_rad=yaw_towards_rad(hold_ned, np.array([*prefer_ne, 0.0])))
        self.feedback_message = (f"someone stands nearer the site, at ({prefer_ne[0]:.1f}, {prefer_ne[1]:.1f}): "
                                 "turning to them")
        return Status.RUNNING

    def _someone_nearer(self, track_ne: np.ndarray) -> np.ndarray | None:
        """The person nearest the site, if they stand nearer it than the track by ``NEARER_BY_M``."""
        assert self.near_ne is not None
        look_for = self.read(bb.LOOK_FOR) or {}
        radius_m = float(look_for.get("radius_m", math.inf))
        others_ne = tracked_goals_ne(exclude_role=self.role)
        track_m = float(np.linalg.norm(track_ne - self.near_ne))
        best: tuple[float, np.ndarray] | None = None
        for place_ne in self.ctx.people.recent_ne(self.now_s(), NEARER_WITHIN_S, min_hits=NEARER_HITS):
            place_ne = np.asarray(place_ne, dtype=float)
            site_m = float(np.linalg.norm(place_ne - self.near_ne))
            if (site_m > radius_m or site_m > track_m - NEARER_BY_M
                    or float(np.linalg.norm(place_ne - track_ne)) < NEARER_BY_M
                    or any(float(np.linalg.norm(place_ne - other)) < NEARER_BY_M
                           for other in (*others_ne, *self.passed_over))):
                continue
            if best is None or site_m < best[0]:
                best = (site_m, place_ne)
        return None if best is None else best[1]

    def _prefer(self, prefer_ne: np.ndarray | None) -> None:
        look_for = self.read(bb.LOOK_FOR)
        if not look_for or look_for.get("role") != self.role:
            return
        wanted = None if prefer_ne is None else [round(float(prefer_ne[0]), 2), round(float(prefer_ne[1]), 2)]
        if look_for.get("prefer_ne") != wanted:
            self.board.set(bb.LOOK_FOR, {**look_for, "prefer_ne": wanted})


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
