"""Approach a tracked person to the stand-off distance along planned paths.

It replans on a period and whenever the tracked goal has moved more than a threshold; planning
runs on a worker and its path is handed to the path streamer when it arrives. Each plan (the
diffusion planner's, or A*'s on the frame's depth) is checked against the obstacle map, which
remembers what the frame no longer shows; one that runs into something is replaced by a route
on the map to the stand-off ring (``ApproachPlanner.plan_on_map``). It succeeds when the
horizontal distance to the person is within ``STANDOFF_TOLERANCE_M`` beyond the stand-off;
every path it flies ends on the stand-off circle plus a margin, so it never aims closer, and
inside the geofence less its margin: someone standing at the fence line is approached as near
as the fence allows, and the approach succeeds once settled there.

The goal is an estimate and may be wrong, so the approach keeps to rules that hold whatever the
estimate does:

- **fresh sightings only for the last metres**: within ``CLOSE_IN_M`` of the stand-off it only
  moves while the person is tracked on a detection at most ``FRESH_S`` old; otherwise it holds;
- **the depth guard** (:mod:`mission.proximity`): anything standing in the flight band inside
  the stand-off in the direction of travel, near the goal, stops the vehicle where it is.
  Stopped so while the estimate puts the person near, it is at the stand-off; otherwise what
  stopped it is kept out of the next plan (at the stand-off: it may be the person), and after
  ``MAX_GUARD_STOPS`` such stops the approach fails rather than hold until its timeout;
- **never inside**: when the vehicle's own measurement (a fresh detection) puts the person
  inside the stand-off, it backs off to the stand-off and fails: a step never succeeds inside it;
- **a dark camera stops it**: no frame, or a blind one, and the vehicle holds.
"""
from __future__ import annotations

import math

import numpy as np
from py_trees.common import Status

from mission import blackboard as bb
from mission.behaviours.base import Job, MissionBehaviour
from mission.context import MissionContext
from mission.geometry import continue_from, horizontal_distance_m, path_inside_fence, yaw_towards_rad
from mission.keeper import way_out
from mission.navigation.grid import KeepOut
from mission.navigation.navigator import CLEARANCE_MARGIN_M, HARD_MARGIN_M, PERSON_MARGIN_M, PERSON_TOLERANCE_M
from mission.perception_loop import frame_blind
from mission.proximity import BODY_FRONT_M
from mission.schema import PlannerConfig

STANDOFF_TOLERANCE_M = 0.35
# Aim this far outside the stand-off: the estimate's error (a tenth or two of a metre under a
# noisy detector), the wind's push on a hovering vehicle and overshoot stay on the safe side.
STANDOFF_MARGIN_M = 0.25
# The last stretch is left to the autopilot's position controller (one position target, no
# velocity feed-forward), which stops on the point instead of coasting past it.
SETTLE_DISTANCE_M = 0.5
SETTLED_SPEED_MPS = 0.1
# Blocked by something this close to the goal estimate: that is the person, the approach is done.
BLOCKED_BY_PERSON_M = 1.0
# Settled this near the end of a path the geofence cut short: the approach is done.
FENCE_ARRIVAL_M = 0.2
# Within this of the stand-off, only a fresh detection moves the vehicle closer.
CLOSE_IN_M = 1.0
FRESH_S = 1.0
# A detection inside the stand-off by more than this: back off and fail.
INSIDE_TOLERANCE_M = 0.1
INSIDE_DETECTIONS = 3
MAX_GUARD_STOPS = 3
MAX_NO_WAY = 3              # plans in a row that found no way to the ring
GOAL_BODY_REACH_M = 0.8     # the person's own body on the map: spared round the goal estimate
BLIND_AFTER_S = 1.5


class ApproachTarget(MissionBehaviour):
    def __init__(self, ctx: MissionContext, role: str, standoff_m: float, planner: PlannerConfig) -> None:
        super().__init__(f"Fly to {standoff_m:g} m from {role}", ctx, reads=(bb.target_key(role),),
                         writes=(bb.PLAN,))
        self.role = role
        self.standoff_m = standoff_m
        self.replan_period_s = planner.replan_period_s
        self.replan_goal_moved_m = planner.replan_goal_moved_m
        self.job: Job | None = None
        self.planned_s = -np.inf
        self.planned_goal_ned: np.ndarray | None = None
        self.plans = 0
        self.last_source = ""
        self.final_ned: np.ndarray | None = None
        self.final_yaw_rad = 0.0
        self.settling = False
        self.blocked_m: float | None = None   # the depth distance that stopped the vehicle
        self.fence_limited = False            # the last path ends short of the stand-off: the fence
        self.avoid_ne: list[tuple[float, float, float]] = []   # what stopped the guard, kept out of plans
        self.guard_stops = 0
        self.no_way = 0
        self.holding_ned: np.ndarray | None = None   # held for a fresh sighting, a blind camera
        self.anchored_s = -np.inf                     # when the point held was last set
        self.backing_off_ned: np.ndarray | None = None
        self.failure: str | None = None
        self.detected_m: list[float] = []     # the distances the latest detections put the person at
        self.last_detected_ne: list[float] | None = None

    def initialise(self) -> None:
        self.job = None
        self.planned_s = -np.inf
        self.planned_goal_ned = None
        self.final_ned = None
        self.settling = False
        self.blocked_m = None
        self.fence_limited = False
        self.avoid_ne = []
        self.guard_stops = 0
        self.no_way = 0
        self.holding_ned = None
        self.backing_off_ned = None
        self.failure = None
        self.detected_m = []
        self.last_detected_ne = None

    def update(self) -> Status:
        if self.backing_off_ned is not None:
            return self._back_off()
        if self.failure is not None:
            self.feedback_message = self.failure
            return Status.FAILURE
        target = self.read(bb.target_key(self.role)) or {}
        if target.get("goal_ned") is None:
            self.feedback_message = f"no goal for {self.role}"
            return Status.FAILURE
        goal_ned = np.asarray(target["goal_ned"], dtype=float)
        position_ned = self.position_ned()
        distance_m = horizontal_distance_m(position_ned, goal_ned)
        if self._measured_inside(target, position_ned):
            return self._back_off()
        if self.job is not None and not self.job.running:
            self._fly(goal_ned)
            if self.failure is not None:
                self.feedback_message = self.failure
                return Status.FAILURE
        self._guard(position_ned, goal_ned)
        if self.backing_off_ned is not None:
            return self._back_off()
        if self.failure is not None:
            self.feedback_message = self.failure
            return Status.FAILURE
        self._settle(position_ned)
        if self._arrived(distance_m):
            self.ctx.stop_flying()
            self.feedback_message = f"at {distance_m:.2f} m from {self.role}" + (
                ", as near as the geofence allows" if self.fence_limited else "")
            return Status.SUCCESS
        if self.blocked_m is not None:
            self.feedback_message = f"holding: something {self.blocked_m:.2f} m ahead, {distance_m:.2f} m from goal"
            return Status.RUNNING
        why = self._must_hold(target, distance_m)
        if why is not None:
            self._hold(position_ned, goal_ned)
            self.feedback_message = f"holding {distance_m:.2f} m from {self.role}: {why}"
            return Status.RUNNING
        if self.holding_ned is not None or self.ctx.link_resumed_s >= self.planned_s:
            # free to move again (held, or the link was quiet and the path dropped): plan afresh
            self.holding_ned = None
            self.planned_goal_ned = None
            self.settling = False
        if self.job is None and self._needs_plan(goal_ned):
            self.job = Job(self.ctx, self.ctx.planner.plan_on_map, self.ctx.latest_frame, position_ned, goal_ned,
                           self.standoff_m + STANDOFF_MARGIN_M, self.ctx.mission.vehicle.altitude_m,
                           self.ctx.obstacle_map.snapshot(), self._keep_out(goal_ned), compute=True)
            self.planned_s, self.planned_goal_ned = self.now_s(), goal_ned
        self.feedback_message = f"{distance_m:.2f} m from {self.role}, plan {self.plans} ({self.last_source})"
        return Status.RUNNING

    # --- planning and flying ------------------------------------------------------------------------

    def _keep_out(self, goal_ned: np.ndarray) -> KeepOut:
        mission = self.ctx.mission
        goal = (float(goal_ned[0]), float(goal_ned[1]))
        return KeepOut(mission.vehicle.radius_m + CLEARANCE_MARGIN_M, mission.safety.standoff_m + PERSON_MARGIN_M,
                       mission.safety.geofence,
                       tuple((float(ne[0]), float(ne[1])) for ne in self.ctx.people_near_ne(self.now_s())),
                       discs=((*goal, self.standoff_m), *self.avoid_ne), spare=((*goal, GOAL_BODY_REACH_M),),
                       hard_clearance_m=mission.vehicle.radius_m + HARD_MARGIN_M,
                       person_hard_m=mission.safety.standoff_m, never_clearance_m=mission.vehicle.radius_m,
                       person_never_m=mission.safety.standoff_m - PERSON_TOLERANCE_M,
                       drift_mps=mission.vehicle.estimate_drift_mps)

    def _needs_plan(self, goal_ned: np.ndarray) -> bool:
        if self.ctx.latest_frame is None:
            return False
        if self.planned_goal_ned is None or self.now_s() - self.planned_s >= self.replan_period_s:
            return True
        return horizontal_distance_m(goal_ned, self.planned_goal_ned) > self.replan_goal_moved_m

    def _fly(self, goal_ned: np.ndarray) -> None:
        job, self.job = self.job, None
        if job is None:
            return
        if job.error is not None:
            self.logger.warning(f"planning failed: {job.error}")
            return
        plan = job.result()
        if plan is None:     # the map leaves no way to the stand-off ring
            self.no_way += 1
            self.ctx.stop_flying()
            if self.no_way >= MAX_NO_WAY:
                self.failure = f"no way to {self.role}: the map shows none round what stands in the way"
            return
        self.no_way = 0
        self.plans += 1
        self.last_source = plan.source
        # on the blackboard so that the status log (and ``inspect --plot``) keeps every path flown
        self.board.set(bb.PLAN, {"role": self.role, "source": plan.source, "time_s": self.now_s(),
                                 "goal_ned": plan.goal_ned, "waypoints_ned": plan.waypoints_ned})
        self.ctx.record(event="plan", role=self.role, source=plan.source, waypoints=len(plan.waypoints_ned),
                        duration_s=round(plan.duration_s, 4))
        if self.holding_ned is not None:
            return          # held for a fresh sighting or a blind camera: the next plan flies
        # planned from where the vehicle was: fly on from where it is now, inside the geofence
        waypoints_ned = path_inside_fence(continue_from(self.position_ned(), plan.waypoints_ned[1:]), goal_ned,
                                          self.standoff_m + STANDOFF_MARGIN_M, self.ctx.geofence)
        # someone at (or past) the fence line: the stand-off circle lies outside it, the path ends short
        self.fence_limited = (horizontal_distance_m(waypoints_ned[-1], goal_ned)
                              > self.standoff_m + STANDOFF_MARGIN_M + STANDOFF_TOLERANCE_M / 2)
        settled_near = (self.settling and self.final_ned is not None
                        and horizontal_distance_m(waypoints_ned[-1], self.final_ned) < SETTLE_DISTANCE_M)
        self.final_ned = waypoints_ned[-1]
        self.final_yaw_rad = yaw_towards_rad(self.final_ned, goal_ned)
        if settled_near or self.blocked_m is not None:  # keep holding: never stream closer
            return
        self.settling = False
        # facing along the path, so the camera (and the guard) sees where the vehicle goes; a path
        # that backs away from the person is flown facing them (it is short, and the way the
        # vehicle came: turning round would lose the person it is about to reach)
        backing = float((waypoints_ned[-1, :2] - waypoints_ned[0, :2]) @ (goal_ned[:2] - waypoints_ned[0, :2])) < 0
        if backing:
            self.ctx.streamer.fly_path(waypoints_ned, self.ctx.mission.vehicle.speed_mps, yaw_rad=self.final_yaw_rad)
        else:
            self.ctx.streamer.fly_path(waypoints_ned, self.ctx.mission.vehicle.speed_mps, face_along=True)

    # --- the rules that hold whatever the estimate does ---------------------------------------------

    def _must_hold(self, target: dict, distance_m: float) -> str | None:
        """Why the vehicle must not move now (None: it may)."""
        frame = self.ctx.latest_frame
        if frame is None or frame_blind(frame) or self.now_s() - frame.time_s > BLIND_AFTER_S:
            return "camera blind"
        fresh = (target.get("state") == "tracking" and target.get("last_seen_s") is not None
                 and self.now_s() - float(target["last_seen_s"]) <= FRESH_S)
        if distance_m < self.standoff_m + STANDOFF_MARGIN_M + CLOSE_IN_M and not fresh:
            return "waiting for a fresh sighting to close in"
        return None

    def _hold(self, position_ned: np.ndarray, goal_ned: np.ndarray) -> None:
        if self.holding_ned is None:
            self.ctx.stop_flying()
            self.settling = False
            self.holding_ned, self.anchored_s = position_ned.copy(), self.now_s()
        self.holding_ned, self.anchored_s = self.held_point(self.holding_ned, self.anchored_s)
        self.ctx.link.send_position_target_ned(self.holding_ned, yaw_rad=yaw_towards_rad(self.holding_ned, goal_ned))

    def _measured_inside(self, target: dict, position_ned: np.ndarray) -> bool:
        """Fresh detections put the person inside the stand-off (by more than the tolerance): the
        median of the last ``INSIDE_DETECTIONS`` (one box's jitter is not a measurement)."""
        detected = target.get("detected_ne")
        if detected is None:
            return False
        if list(detected) == self.last_detected_ne:
            return False            # the same frame's detection, seen again on a later tick
        self.last_detected_ne = list(detected)
        distance_m = horizontal_distance_m(position_ned, np.array([*detected, 0.0]))
        self.detected_m = [*self.detected_m, distance_m][-INSIDE_DETECTIONS:]
        if len(self.detected_m) < INSIDE_DETECTIONS or float(np.median(self.detected_m)) >= \
                self.standoff_m - INSIDE_TOLERANCE_M:
            return False
        self._back_off_from(np.array([*detected, 0.0]), position_ned,
                            f"{distance_m:.2f} m from {self.role}, inside the {self.standoff_m:g} m stand-off")
        return True

    def _back_off_from(self, body_ned: np.ndarray, position_ned: np.ndarray, why: str) -> None:
        """Start backing off to the stand-off (and its margin) from ``body_ned``, over floor the
        camera has seen (or, with no such way, hold where it is); the step then fails."""
        self.ctx.stop_flying()
        out_ne = way_out(self.ctx, position_ned[:2], np.asarray(body_ned, dtype=float)[:2],
                         self.standoff_m + STANDOFF_MARGIN_M)
        self.backing_off_ned = (np.array([out_ne[0], out_ne[1], position_ned[2]]) if out_ne is not None
                                else position_ned.copy())
        self.ctx.record(event="inside standoff", role=self.role, reason=why)
        self.failure = f"{why}: backed off"

    def _back_off(self) -> Status:
        """Fly back out to the stand-off (a position target: straight back along the way in), then fail."""
        assert self.backing_off_ned is not None
        if horizontal_distance_m(self.position_ned(), self.backing_off_ned) < FENCE_ARRIVAL_M:
            self.ctx.stop_flying()
            self.backing_off_ned = None
            self.feedback_message = self.failure or "backed off"
            return Status.FAILURE
        self.ctx.link.send_position_target_ned(self.backing_off_ned, yaw_rad=self.read(bb.YAW_RAD, 0.0))
        self.feedback_message = f"backing off: {self.failure}"
        return Status.RUNNING

    def _guard(self, position_ned: np.ndarray, goal_ned: np.ndarray) -> None:
        """Stop and hold where the vehicle is once the depth frame shows something inside the
        stand-off in the direction of travel (or of the camera, when hovering); what is not the
        person is kept out of the next plan."""
        if self.blocked_m is not None:
            if horizontal_distance_m(position_ned, goal_ned) > self.standoff_m + BLOCKED_BY_PERSON_M \
                    and self._settled():
                # not the person: plan round it (at the stand-off, for it may be a person too)
                self.blocked_m = None
                self.settling = False
                self.planned_goal_ned = None
            return
        ahead_m = self.standoff_intrusion_m(position_ned, goal_ned, self.standoff_m)
        if ahead_m is None:
            return
        if ahead_m + BODY_FRONT_M < self.standoff_m - INSIDE_TOLERANCE_M:
            # the depth puts a body inside the stand-off: out again, and the step fails
            self._back_off_from(position_ned + ahead_m * _heading(self.travel_heading_rad()), position_ned,
                                f"something {ahead_m:.2f} m ahead, inside the {self.standoff_m:g} m stand-off")
            return
        self.blocked_m = ahead_m
        self.ctx.stop_flying()
        self.final_ned = position_ned.copy()
        self.final_yaw_rad = yaw_towards_rad(position_ned, goal_ned)
        self.settling = True
        self.ctx.record(event="proximity", role=self.role, ahead_m=round(ahead_m, 3),
                        goal_distance_m=round(horizontal_distance_m(position_ned, goal_ned), 3))
        if horizontal_distance_m(position_ned, goal_ned) > self.standoff_m + BLOCKED_BY_PERSON_M:
            self.guard_stops += 1
            blocker_ne = position_ned[:2] + ahead_m * _heading(self.travel_heading_rad())[:2]
            self.avoid_ne.append((float(blocker_ne[0]), float(blocker_ne[1]), self.standoff_m))
            if self.guard_stops > MAX_GUARD_STOPS:
                self.failure = (f"stopped {self.guard_stops} times short of {self.role} by something in the way "
                                f"({ahead_m:.2f} m ahead, {horizontal_distance_m(position_ned, goal_ned):.2f} m from goal)")

    def _settle(self, position_ned: np.ndarray) -> None:
        """Near the path's end, hold a position target on it instead of streaming the carrot."""
        if self.final_ned is None:
            return
        if not self.settling and horizontal_distance_m(position_ned, self.final_ned) < SETTLE_DISTANCE_M:
            self.ctx.stop_flying()
            self.settling = True
            self.anchored_s = self.now_s()
        if self.settling:
            self.final_ned, self.anchored_s = self.held_point(self.final_ned, self.anchored_s)
            self.ctx.link.send_position_target_ned(self.final_ned, yaw_rad=self.final_yaw_rad)

    def _settled(self) -> bool:
        speed_mps = float(np.linalg.norm(np.asarray(self.read(bb.VELOCITY_NED, [0.0, 0.0, 0.0]))[:2]))
        return self.settling and speed_mps < SETTLED_SPEED_MPS

    def _arrived(self, distance_m: float) -> bool:
        """Stopped inside the stand-off band at the end of a path flown for this goal."""
        if not self._settled():
            return False
        if self.blocked_m is not None:  # stopped by the depth guard: done if that was the person
            return distance_m <= self.standoff_m + BLOCKED_BY_PERSON_M
        if self.fence_limited:   # stopped where the fenced path ends, as near as the fence allows
            return (distance_m >= self.standoff_m and self.final_ned is not None
                    and horizontal_distance_m(self.position_ned(), self.final_ned) <= FENCE_ARRIVAL_M)
        return self.standoff_m <= distance_m <= self.standoff_m + STANDOFF_TOLERANCE_M

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            self.ctx.stop_flying()


def _heading(heading_rad: float) -> np.ndarray:
    """The unit NED vector of a horizontal heading."""
    return np.array([math.cos(heading_rad), math.sin(heading_rad), 0.0])
