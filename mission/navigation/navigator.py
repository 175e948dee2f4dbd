"""Flying a leg the camera has looked at: plan on the remembered obstacles, turn to look, fly,
guard the way ahead, replan.

Every behaviour that moves the vehicle somewhere (``goto``, the search pattern, the coast, the
return home, the safe state's return) hands the :class:`Navigator` a :class:`Leg` and calls
:meth:`Navigator.update` once a tick; it answers with the leg's state. What it does:

1. **Plan** (on a worker, off the tick): a route on the planning grid (:mod:`.grid`) from where
   the vehicle is to the goal, or to the reachable point nearest it within the leg's tolerance.
   The vehicle holds still meanwhile.
2. **Turn to look** when the route sets off more than ``TURN_FIRST_RAD`` away from where the
   camera faces: the vehicle yaws on the spot (it never translates while it turns), waits for a
   frame taken facing the new way, and plans again with what that frame showed.
3. **Fly** the route facing along it (:class:`flight.setpoints.PathStreamer` slows at corners until
   the camera looks down the next stretch), and replan every ``replan_period_s`` as the map fills.
4. **Guard** every tick: when the route within ``LOOKAHEAD_M`` ahead comes inside
   ``guard_clearance_m`` of something the map holds, or the latest depth frame shows something
   in the band closer ahead than the stopping distance (as ArduCopter's proximity avoidance stops
   at its margin), the vehicle stops where it is and plans again. A camera gone dark, or frames
   that stop coming, stop it too until they return (or ``BLIND_GIVE_UP_S`` passes: the leg is
   blocked).
5. **Look round** when no route exists: turn to ``LOOK_HEADINGS_DEG`` off the goal's bearing,
   each time with a fresh frame and a new plan; when none of them shows a way, the leg is
   ``blocked`` and the behaviour fails into the safe state (or skips the point).
"""
from __future__ import annotations

import enum
import logging
import math
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import py_trees

from mission import blackboard as bb
from mission.geometry import continue_from, horizontal_distance_m
from mission.navigation.grid import KeepOut, planning_grid
from mission.proximity import nearest_ahead_m
from planner.route import Route, plan_route

if TYPE_CHECKING:
    from mission.context import MissionContext

log = logging.getLogger(__name__)

TURN_FIRST_RAD = math.radians(30.0)
ALIGNED_RAD = math.radians(8.0)
LOOK_HEADINGS_DEG = (0.0, 60.0, -60.0, 120.0, -120.0, 180.0)
LOOKAHEAD_M = 1.2
REPLAN_AHEAD_M = 4.0          # a route that new sightings bring inside its clearance this far ahead is replanned
ARRIVE_M = 0.35
HEADING_POINT_M = 0.6         # the route's heading is measured to its point this far along
BLIND_AFTER_S = 1.5           # no frame for this long: the camera is as good as dark
BLIND_GIVE_UP_S = 10.0        # blind this long, the leg is given up (its step fails safe)
BRAKING_MPS2 = 1.0
TURN_TIMEOUT_S = 15.0         # a turn that never completes (wind, a stuck yaw) is a failed look
SETTLE_S = 2.0                # after this long holding a point, what is left of the offset is the wind
DISTURBANCE_HALF_LIFE_S = 30.0
MAX_DISTURBANCE_M = 0.3
REANCHOR_M = 1.0              # a held point this far from the vehicle is not where it holds any more
MAX_TURNS = 2                 # turns to look in a row before the vehicle flies (and turns as it goes)
STUCK_STOPS = 3               # guard stops within STUCK_RADIUS_M of one another: the way is shut
STUCK_RADIUS_M = 0.5


class NavState(enum.Enum):
    PLANNING = "planning"
    TURNING = "turning"
    FLYING = "flying"
    HOLDING = "holding"       # stopped by the guard or a blind camera
    ARRIVED = "arrived"
    BLOCKED = "blocked"


@dataclass(frozen=True)
class Leg:
    """Where to go and how: the goal on the floor (flown at the mission altitude), how far from it
    the leg may end when the goal itself is out of reach, and who is kept away besides the people
    the detector sees (``avoid_ne``: centres and radii, e.g. a person sought, while only predicted)."""

    goal_ne: tuple[float, float]
    label: str
    tolerance_m: float = 0.3
    avoid_ne: tuple[tuple[float, float, float], ...] = field(default=())


@dataclass(frozen=True)
class NavStatus:
    state: NavState
    message: str

    @property
    def done(self) -> bool:
        return self.state in (NavState.ARRIVED, NavState.BLOCKED)


class Navigator:
    def __init__(self, ctx: MissionContext) -> None:
        self.ctx = ctx
        self._board = py_trees.blackboard.Client(name="Navigator")
        self._board.register_key(key=bb.ROUTE, access=py_trees.common.Access.WRITE)
        mission = ctx.mission
        self.speed_mps = mission.vehicle.speed_mps
        self.altitude_m = mission.vehicle.altitude_m
        self.clearance_m = mission.vehicle.radius_m + CLEARANCE_MARGIN_M
        self.hard_clearance_m = mission.vehicle.radius_m + HARD_MARGIN_M
        self.guard_clearance_m = mission.vehicle.radius_m + GUARD_MARGIN_M
        self.replan_period_s = mission.planner.replan_period_s
        self.straight = mission.planner.transit == "straight"   # blind: straight legs, no map, no guard
        self.drift_mps = mission.vehicle.estimate_drift_mps
        self.leg: Leg | None = None
        self.state = NavState.BLOCKED
        self.message = ""
        self.plans = 0
        self._job: Future | None = None
        self._leg_id = 0              # begin() starts a new leg; retarget() keeps the leg's id
        self._job_leg_id = -1
        self._route: Route | None = None
        self._route_ned: np.ndarray = np.zeros((0, 3))
        self._planned_s = -math.inf
        self._hold_ned: np.ndarray | None = None
        self._turn_yaw_rad = 0.0
        self._turn_began_s = 0.0
        self._aligned_s: float | None = None
        self._look = 0                 # which of LOOK_HEADINGS_DEG is being looked along
        self._turns = 0                # turns to look in a row, without flying in between
        self._stops: list[np.ndarray] = []   # where the guard stopped the vehicle, lately
        self._guard_frame_s = -math.inf
        self._blind_since_s: float | None = None
        # how far the wind pushes the vehicle off a held point (a decaying maximum): every margin
        # the legs keep grows by it, so a gusty day keeps the body as far from things as a calm one
        self.disturbance_m = 0.0
        self._disturbance_s = 0.0
        self._held_since_s = 0.0

    @property
    def active_leg(self) -> Leg:
        """The leg being flown (only asked for while there is one)."""
        if self.leg is None:
            raise RuntimeError("no leg")
        return self.leg

    # --- the behaviours' side ---------------------------------------------------------------------

    def begin(self, leg: Leg) -> None:
        """Start a new leg (dropping whatever the last one was doing)."""
        self.leg = leg
        self._leg_id += 1
        self._route, self._route_ned = None, np.zeros((0, 3))
        self._look = 0
        self._turns = 0
        self._stops = []
        self._blind_since_s = None
        self._job = None
        self._hold_here()
        self._set(NavState.PLANNING, f"planning to {leg.label}")

    def retarget(self, leg: Leg, moved_m: float = 0.3) -> None:
        """The leg's goal moved (a predicted person): once it moved ``moved_m``, fly on and plan
        again for the new one (a leg not begun yet begins)."""
        if self.leg is None or self.state in (NavState.ARRIVED, NavState.BLOCKED):
            self.begin(leg)
            return
        if math.dist(leg.goal_ne, self.active_leg.goal_ne) < moved_m:
            return
        self.leg = leg
        self._planned_s = -math.inf

    def resume(self) -> None:
        """The link is back after a quiet spell (the streamer was stopped): plan afresh from here."""
        if self.leg is not None and self.state not in (NavState.ARRIVED, NavState.BLOCKED):
            self._job = None
            self._hold_here()
            self._set(NavState.PLANNING, f"link back: planning to {self.active_leg.label}")

    def displaced(self, target_ned: np.ndarray) -> None:
        """A reflex (mission.keeper) has sent the vehicle to ``target_ned``: hold there, not at the
        old point, and plan the leg again from there (a plan under way is kept: it is continued
        from wherever the vehicle is when it comes)."""
        self._hold_ned = np.asarray(target_ned, dtype=float).copy()
        self._held_since_s = self.ctx.now_s()
        if self.leg is not None and self.state not in (NavState.ARRIVED, NavState.BLOCKED, NavState.PLANNING):
            self._set(NavState.PLANNING, f"kept clear: planning to {self.active_leg.label}")

    def halt(self) -> None:
        """Stop the leg and hold where the vehicle is."""
        self.leg = None
        self._job = None
        self.ctx.stop_flying()
        self._set(NavState.BLOCKED, "halted")

    def update(self) -> NavStatus:
        """One tick of the leg (see the module docstring); the behaviour calls it from ``update()``."""
        if self.leg is None:
            return NavStatus(self.state, self.message)
        telemetry = self.ctx.link.telemetry
        now_s = self.ctx.now_s()
        position_ned = np.asarray(telemetry.position_ned, dtype=float)
        self._collect(now_s, position_ned, float(telemetry.yaw_rad))
        if self.state in (NavState.ARRIVED, NavState.BLOCKED):
            return NavStatus(self.state, self.message)
        if self._blind(now_s):
            if self._blind_since_s is None:
                self._blind_since_s = now_s
            if now_s - self._blind_since_s > BLIND_GIVE_UP_S:
                self._set(NavState.BLOCKED, f"camera blind for {now_s - self._blind_since_s:.0f} s")
                return NavStatus(self.state, self.message)
            self._stop(position_ned, "camera blind: holding")
            self._planned_s = -math.inf           # plan afresh once it sees again
            return NavStatus(self.state, self.message)
        self._blind_since_s = None
        if self.state in (NavState.TURNING, NavState.HOLDING, NavState.PLANNING):
            self._watch_disturbance(now_s, position_ned)
        if self.state == NavState.TURNING:
            self._turn(now_s, position_ned, float(telemetry.yaw_rad))
        elif self.state == NavState.FLYING:
            self._fly(now_s, position_ned, np.asarray(telemetry.velocity_ned, dtype=float), float(telemetry.yaw_rad))
        if self.state in (NavState.PLANNING, NavState.HOLDING) and self._job is None:
            self._request(now_s, position_ned)
        return NavStatus(self.state, self.message)

    # --- planning -------------------------------------------------------------------------------------

    def _request(self, now_s: float, position_ned: np.ndarray) -> None:
        """Start a plan on a worker from where the vehicle is (with the map as of now)."""
        ctx = self.ctx
        if self.straight:
            done: Future = Future()
            done.set_result(Route(np.array([position_ned[:2], self.active_leg.goal_ne]), 0.0, True))
            self._job = done
            self._job_leg_id = self._leg_id
            self._planned_s = math.inf        # never again for this leg
            return
        push_m = self.disturbance_m
        keep = KeepOut(self.clearance_m + push_m, ctx.mission.safety.standoff_m + PERSON_MARGIN_M + push_m,
                       ctx.geofence,
                       tuple((float(ne[0]), float(ne[1])) for ne in ctx.people_near_ne(now_s)), self.active_leg.avoid_ne,
                       hard_clearance_m=self.hard_clearance_m + push_m,
                       person_hard_m=ctx.mission.safety.standoff_m + push_m,
                       never_clearance_m=ctx.mission.vehicle.radius_m,
                       person_never_m=ctx.mission.safety.standoff_m - PERSON_TOLERANCE_M,
                       drift_mps=ctx.mission.vehicle.estimate_drift_mps)
        self._job = ctx.submit(plan_leg, ctx.obstacle_map.snapshot(), position_ned[:2].copy(), self.leg, keep,
                               compute=True)
        self._job_leg_id = self._leg_id
        self._planned_s = now_s

    def _collect(self, now_s: float, position_ned: np.ndarray, yaw_rad: float) -> None:
        """Take a finished plan: fly it, turn to look along it first, or look round for one."""
        job = self._job
        if job is None or not job.done():
            return
        self._job = None
        if self._job_leg_id != self._leg_id:
            return                              # planned for a leg since replaced
        error = job.exception()
        if error is not None:
            log.warning("leg planning failed: %s", error)
            self._set(NavState.BLOCKED, f"planning failed: {error}")
            return
        route: Route | None = job.result()
        self.plans += 1
        if route is None:
            self._no_route(now_s, position_ned, yaw_rad)
            return
        route_ned = np.column_stack([route.points_ne, np.full(len(route.points_ne), -self.altitude_m)])
        route_ned = continue_from(position_ned, route_ned)
        self.ctx.record(event="route", leg=self.active_leg.label, waypoints=len(route_ned),
                        reached_goal=route.reached_goal)
        # on the blackboard so that the status log (and ``inspect --plot``) keeps every route flown
        self._board.set(bb.ROUTE, {"leg": self.active_leg.label, "time_s": now_s, "waypoints_ned": route_ned})
        heading_rad = _heading_along(route_ned, HEADING_POINT_M)
        end_m = horizontal_distance_m(position_ned, route_ned[-1])
        if end_m < ARRIVE_M:
            self._arrive(position_ned, route)
            return
        off_rad = abs(_wrap(heading_rad - yaw_rad)) if heading_rad is not None else 0.0
        if heading_rad is not None and off_rad > TURN_FIRST_RAD and self._turns < MAX_TURNS and not self.straight:
            self._turns += 1
            self._begin_turn(now_s, position_ned, heading_rad, "turning to look along the route")
            return
        if self.state != NavState.FLYING:
            self._turns = 0
        self._route, self._route_ned = route, route_ned
        self.ctx.streamer.fly_path(route_ned, self.speed_mps, face_along=True)
        self._set(NavState.FLYING, f"flying to {self.active_leg.label}: {end_m:.1f} m")

    def _no_route(self, now_s: float, position_ned: np.ndarray, yaw_rad: float) -> None:
        """No way to the goal in what the map holds: look round, heading by heading."""
        if self._look >= len(LOOK_HEADINGS_DEG):
            self._stop(position_ned, f"no way to {self.active_leg.label}: looked all round")
            self._set(NavState.BLOCKED, f"no way to {self.active_leg.label} (looked all round)")
            self.ctx.record(event="blocked", leg=self.active_leg.label, message=self.message)
            return
        bearing_rad = math.atan2(self.active_leg.goal_ne[1] - position_ned[1], self.active_leg.goal_ne[0] - position_ned[0])
        heading_rad = bearing_rad + math.radians(LOOK_HEADINGS_DEG[self._look])
        self._look += 1
        self.ctx.record(event="look", leg=self.active_leg.label, look=self._look, heading_deg=round(math.degrees(heading_rad)))
        self._begin_turn(now_s, position_ned, heading_rad, f"no way yet: looking ({self._look} of {len(LOOK_HEADINGS_DEG)})")

    # --- turning to look ------------------------------------------------------------------------------

    def _begin_turn(self, now_s: float, position_ned: np.ndarray, heading_rad: float, why: str) -> None:
        self._hold_here(position_ned)
        self._turn_yaw_rad = _wrap(heading_rad)
        self._turn_began_s = now_s
        self._aligned_s = None
        self._set(NavState.TURNING, why)

    def _turn(self, now_s: float, position_ned: np.ndarray, yaw_rad: float) -> None:
        """Yaw on the spot; once aligned and a frame taken since has reached the map, plan again."""
        self.ctx.link.send_position_target_ned(self._hold_ned, yaw_rad=self._turn_yaw_rad)
        if self._aligned_s is None:
            if abs(_wrap(yaw_rad - self._turn_yaw_rad)) <= ALIGNED_RAD:
                self._aligned_s = now_s
            elif now_s - self._turn_began_s > TURN_TIMEOUT_S:
                self._aligned_s = now_s            # as near as it gets: look from here
            return
        latest = self.ctx.obstacle_map.latest
        if latest is not None and latest.time_s > self._aligned_s:
            self._set(NavState.PLANNING, "looked: planning")

    # --- flying and the guard -------------------------------------------------------------------------

    def _fly(self, now_s: float, position_ned: np.ndarray, velocity_ned: np.ndarray, yaw_rad: float) -> None:
        done, remaining_m = self.ctx.streamer.progress
        end_m = horizontal_distance_m(position_ned, self._route_ned[-1])
        if done and end_m < ARRIVE_M and self._route is not None:
            self._arrive(position_ned, self._route)
            return
        blocked = None if self.straight else self._guard(now_s, position_ned, velocity_ned, yaw_rad)
        if blocked is not None:
            self.ctx.record(event="guard", leg=self.active_leg.label, reason=blocked)
            # stopped again and again in one place: the plans do not get past it, look round instead
            self._stops = [p for p in self._stops if horizontal_distance_m(p, position_ned) < STUCK_RADIUS_M]
            self._stops.append(position_ned.copy())
            self._stop(position_ned, f"stopped: {blocked}")
            if len(self._stops) >= STUCK_STOPS:
                self._stops = []
                self._no_route(now_s, position_ned, yaw_rad)
            return
        if self._job is None and now_s - self._planned_s >= self.replan_period_s:
            self._request(now_s, position_ned)
        self.message = f"flying to {self.active_leg.label}: {remaining_m:.1f} m"

    def _guard(self, now_s: float, position_ned: np.ndarray, velocity_ned: np.ndarray, yaw_rad: float) -> str | None:
        """Why the vehicle must stop now, or None."""
        latest = self.ctx.obstacle_map.latest
        if latest is None:
            return None
        speed_mps = float(np.linalg.norm(velocity_ned[:2]))
        stopping_m = (self.guard_clearance_m + self.disturbance_m + STOP_MARGIN_M
                      + speed_mps ** 2 / (2.0 * BRAKING_MPS2))
        heading_rad = math.atan2(velocity_ned[1], velocity_ned[0]) if speed_mps > 0.05 else yaw_rad
        ahead_m = nearest_ahead_m(latest.band_ne, position_ned, heading_rad)
        if ahead_m < stopping_m:
            return f"something {ahead_m:.2f} m ahead"
        if latest.time_s > self._guard_frame_s:     # the map changed: check the route ahead on it
            self._guard_frame_s = latest.time_s
            snapshot = self.ctx.obstacle_map.snapshot()
            # Stop only for a route that runs into something (within the invariants' clearance):
            # one that merely passes nearer than the wind's margin now asks for (the map filled in,
            # the gusts grew) is planned again while flying. Stopping on the wind's margin held
            # the vehicle in place, plan after plan, on a gusty day.
            hit_m = _route_clearance_ahead(snapshot, self._route_ned, position_ned, LOOKAHEAD_M + speed_mps,
                                           self.guard_clearance_m, self.drift_mps)
            if hit_m is not None:
                return f"the route {hit_m:.1f} m ahead runs into something"
            # what the camera just showed closes in on the route further on: plan again now
            if self._job is None and _route_clearance_ahead(snapshot, self._route_ned, position_ned, REPLAN_AHEAD_M,
                                                            self.clearance_m + self.disturbance_m,
                                                            self.drift_mps) is not None:
                self._planned_s = -math.inf
        return None

    # --- states ---------------------------------------------------------------------------------------

    def _arrive(self, position_ned: np.ndarray, route: Route) -> None:
        end_m = horizontal_distance_m(position_ned, np.array(self.active_leg.goal_ne))
        self._set(NavState.ARRIVED, f"at {self.active_leg.label} ({end_m:.2f} m)" if route.reached_goal
                  else f"as near {self.active_leg.label} as the way allows ({end_m:.2f} m)")

    def _stop(self, position_ned: np.ndarray, why: str) -> None:
        if self.state != NavState.HOLDING:
            self._hold_here(position_ned)
        self._set(NavState.HOLDING, why)

    def _hold_here(self, position_ned: np.ndarray | None = None) -> None:
        """Stop and hold. A vehicle already holding keeps its point: the wind holds it a little
        off it, and taking where it sits as the new point at every turn or look would walk it
        downwind, step by step, towards whatever stands behind it."""
        here_ned = (np.asarray(position_ned, dtype=float).copy() if position_ned is not None
                    else np.asarray(self.ctx.link.telemetry.position_ned, dtype=float).copy())
        held = (self.state in (NavState.PLANNING, NavState.TURNING, NavState.HOLDING) and self._hold_ned is not None
                and horizontal_distance_m(here_ned, self._hold_ned) < REANCHOR_M)
        self.ctx.stop_flying()
        if held:
            self.ctx.link.send_position_target_ned(self._hold_ned)
            return
        self._held_since_s = self.ctx.now_s()
        self._hold_ned = here_ned

    def _watch_disturbance(self, now_s: float, position_ned: np.ndarray) -> None:
        """Fold in how far the vehicle sits off the point it holds (once it has had time to stop)."""
        if self._hold_ned is None or now_s - self._held_since_s < SETTLE_S:
            return
        fade = 0.5 ** (max(0.0, now_s - self._disturbance_s) / DISTURBANCE_HALF_LIFE_S)
        off_m = horizontal_distance_m(position_ned, self._hold_ned)
        self.disturbance_m = min(MAX_DISTURBANCE_M, max(self.disturbance_m * fade, off_m))
        self._disturbance_s = now_s

    def _blind(self, now_s: float) -> bool:
        from mission.perception_loop import frame_blind
        frame = self.ctx.latest_frame
        return frame is None or frame_blind(frame) or now_s - frame.time_s > BLIND_AFTER_S

    def _set(self, state: NavState, message: str) -> None:
        self.state, self.message = state, message


# Margins (ours): the planning clearance over the body's radius leaves room for the controller's
# tracking error in wind; the hard one is the invariants' 0.05 m and a little.
CLEARANCE_MARGIN_M = 0.15
HARD_MARGIN_M = 0.12
GUARD_MARGIN_M = 0.05         # the invariants' margin over the body's radius: the guard stops short of it
STOP_MARGIN_M = 0.1
PERSON_MARGIN_M = 0.35        # the detector's estimate of where someone stands is this good
PERSON_TOLERANCE_M = 0.1      # the stand-off invariant's tolerance
DEEPER_TOLERANCE_M = 0.02     # a route from inside the clearance may wobble this much deeper (cell rounding)


def plan_leg(snapshot, start_ne: np.ndarray, leg: Leg, keep: KeepOut) -> Route | None:
    """The route for ``leg`` from ``start_ne`` on the map ``snapshot`` (runs on a worker): with
    the full margins, or where they close every way, with the hard limits only."""
    goal_ne = np.asarray(leg.goal_ne, dtype=float)
    for tight in (False, True):
        grid = planning_grid(snapshot, start_ne, goal_ne, keep, tight=tight)
        route = plan_route(grid.grid, start_ne, goal_ne, goal_tolerance_m=leg.tolerance_m, extra_cost=grid.extra_cost)
        if route is not None:
            return route
    return None


def _route_clearance_ahead(snapshot, route_ned: np.ndarray, position_ned: np.ndarray, lookahead_m: float,
                           clearance_m: float, drift_mps: float = 0.0) -> float | None:
    """How far along the route ahead of the vehicle it first passes within ``clearance_m`` of an
    occupied cell of ``snapshot`` (and the margin its age calls for at ``drift_mps``, as the
    planning grid has it); None: it keeps clear for ``lookahead_m``.

    A vehicle already inside that clearance (a gust, a reflex, an obstacle seen late) is only
    stopped by a route that goes deeper in than it already is: the way out of a tight spot
    starts inside it, and stopping on it would hold the vehicle there for good."""
    from mission.navigation.grid import MAX_AGE_MARGIN_M
    from planner.project import densify
    ahead_ned = continue_from(position_ned, route_ned)
    samples = densify(ahead_ned[:, :2], snapshot.resolution_m / 2)
    along_m = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(samples, axis=0), axis=1))])
    samples, along_m = samples[along_m <= lookahead_m], along_m[along_m <= lookahead_m]
    if not len(samples):
        return None
    occupied = snapshot.occupied
    reach = int(math.ceil((clearance_m + MAX_AGE_MARGIN_M) / snapshot.resolution_m))
    cells = np.asarray(snapshot.cells_of(samples))
    rows, cols = occupied.shape
    # the occupied cells within reach of any sample, then every sample against every one of them
    r0, r1 = max(int(cells[:, 0].min()) - reach, 0), min(int(cells[:, 0].max()) + reach + 1, rows)
    c0, c1 = max(int(cells[:, 1].min()) - reach, 0), min(int(cells[:, 1].max()) + reach + 1, cols)
    if r0 >= r1 or c0 >= c1:
        return None
    near = np.argwhere(occupied[r0:r1, c0:c1]) + [r0, c0]
    if not len(near):
        return None
    margin_m = np.clip(drift_mps * snapshot.age_s()[near[:, 0], near[:, 1]], 0.0, MAX_AGE_MARGIN_M)
    distance_m = np.linalg.norm(samples[:, None, :] - snapshot.centres_of(near)[None, :, :], axis=2)
    inside_m = np.max(clearance_m + margin_m[None, :] - distance_m, axis=1)
    # how far inside the clearance the route may run: as deep as where it starts (the way out)
    allowed_m = max(0.0, float(inside_m[0])) + DEEPER_TOLERANCE_M
    deeper = np.nonzero(inside_m[1:] > allowed_m)[0]
    return float(along_m[deeper[0] + 1]) if len(deeper) else None


def _heading_along(route_ned: np.ndarray, distance_m: float) -> float | None:
    """The bearing from the route's start to its point ``distance_m`` along (None: no length)."""
    offsets = route_ned[:, :2] - route_ned[0, :2]
    far = np.linalg.norm(offsets, axis=1)
    if far.max() < 0.05:
        return None
    index = int(np.argmax(far >= min(distance_m, far.max())))
    return math.atan2(offsets[index, 1], offsets[index, 0])


def _wrap(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi
