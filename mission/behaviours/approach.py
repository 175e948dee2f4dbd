"""Approach a tracked person to the stand-off distance along planned paths.

It replans on a period and whenever the tracked goal has moved more than a threshold; planning
runs on a worker and its path is handed to the path streamer when it arrives. It succeeds when
the horizontal distance to the person is within ``STANDOFF_TOLERANCE_M`` beyond the stand-off;
every path it flies ends on the stand-off circle plus a margin, so it never aims closer, and
inside the geofence less its margin: someone standing at the fence line is approached as near
as the fence allows, and the approach succeeds once settled there.

The goal is an estimate and may be wrong, so every tick the latest depth frame is checked too
(:mod:`mission.proximity`): anything standing closer than the stand-off in the direction of
travel stops the vehicle where it is. Stopped so while the estimate puts the person near, it
is at the stand-off and succeeds; otherwise it holds (the step's timeout then ends it).
"""
from __future__ import annotations

import numpy as np
from py_trees.common import Status

from mission import blackboard as bb
from mission.behaviours.base import Job, MissionBehaviour
from mission.context import MissionContext
from mission.geometry import continue_from, horizontal_distance_m, path_inside_fence, yaw_towards_rad
from mission.schema import PlannerConfig

STANDOFF_TOLERANCE_M = 0.2
# Aim this far outside the stand-off: tracking noise and overshoot stay on the safe side.
STANDOFF_MARGIN_M = 0.15
# The last stretch is left to the autopilot's position controller (one position target, no
# velocity feed-forward), which stops on the point instead of coasting past it.
SETTLE_DISTANCE_M = 0.5
SETTLED_SPEED_MPS = 0.1
# Blocked by something this close to the goal estimate: that is the person, the approach is done.
BLOCKED_BY_PERSON_M = 1.0
# Settled this near the end of a path the geofence cut short: the approach is done.
FENCE_ARRIVAL_M = 0.2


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

    def initialise(self) -> None:
        self.job = None
        self.planned_s = -np.inf
        self.planned_goal_ned = None
        self.final_ned = None
        self.settling = False
        self.blocked_m = None
        self.fence_limited = False

    def update(self) -> Status:
        target = self.read(bb.target_key(self.role)) or {}
        if target.get("goal_ned") is None:
            self.feedback_message = f"no goal for {self.role}"
            return Status.FAILURE
        goal_ned = np.asarray(target["goal_ned"], dtype=float)
        position_ned = self.position_ned()
        distance_m = horizontal_distance_m(position_ned, goal_ned)
        if self.job is not None and not self.job.running:
            self._fly(goal_ned)
        self._guard(position_ned, goal_ned)
        self._settle(position_ned)
        if self._arrived(distance_m):
            self.ctx.stop_flying()
            self.feedback_message = f"at {distance_m:.2f} m from {self.role}" + (
                ", as near as the geofence allows" if self.fence_limited else "")
            return Status.SUCCESS
        if self.blocked_m is not None:
            self.feedback_message = f"holding: something {self.blocked_m:.2f} m ahead, {distance_m:.2f} m from goal"
            return Status.RUNNING
        if self.job is None and self._needs_plan(goal_ned):
            self.job = Job(self.ctx, self.ctx.planner.plan, self.ctx.latest_frame, position_ned, goal_ned,
                           self.standoff_m + STANDOFF_MARGIN_M, self.ctx.mission.vehicle.altitude_m, compute=True)
            self.planned_s, self.planned_goal_ned = self.now_s(), goal_ned
        self.feedback_message = f"{distance_m:.2f} m from {self.role}, plan {self.plans} ({self.last_source})"
        return Status.RUNNING

    def _needs_plan(self, goal_ned: np.ndarray) -> bool:
        if self.ctx.latest_frame is None:
            return False
        if self.planned_goal_ned is None or self.now_s() - self.planned_s >= self.replan_period_s:
            return True
        return horizontal_distance_m(goal_ned, self.planned_goal_ned) > self.replan_goal_moved_m

    def _fly(self, goal_ned: np.ndarray) -> None:
        job, self.job = self.job, None
        if job.error is not None:
            self.logger.warning(f"planning failed: {job.error}")
            return
        plan = job.result()
        self.plans += 1
        self.last_source = plan.source
        # on the blackboard so that the status log (and ``inspect --plot``) keeps every path flown
        self.board.set(bb.PLAN, {"role": self.role, "source": plan.source, "time_s": self.now_s(),
                                 "goal_ned": plan.goal_ned, "waypoints_ned": plan.waypoints_ned})
        self.ctx.record(event="plan", role=self.role, source=plan.source, waypoints=len(plan.waypoints_ned),
                        duration_s=round(plan.duration_s, 4))
        # planned from where the vehicle was: fly on from where it is now, inside the geofence
        waypoints_ned = path_inside_fence(continue_from(self.position_ned(), plan.waypoints_ned[1:]), goal_ned,
                                          self.standoff_m + STANDOFF_MARGIN_M, self.ctx.mission.safety.geofence)
        # someone at (or past) the fence line: the stand-off circle lies outside it, the path ends short
        self.fence_limited = (horizontal_distance_m(waypoints_ned[-1], goal_ned)
                              > self.standoff_m + STANDOFF_MARGIN_M + STANDOFF_TOLERANCE_M / 2)
        settled_near = (self.settling and self.final_ned is not None
                        and horizontal_distance_m(waypoints_ned[-1], self.final_ned) < SETTLE_DISTANCE_M)
        self.final_ned = waypoints_ned[-1]
        self.final_yaw_rad = yaw_towards_rad(waypoints_ned[0], goal_ned)
        if settled_near or self.blocked_m is not None:  # keep holding: never stream closer
            return
        self.settling = False
        self.ctx.streamer.fly_path(waypoints_ned, self.ctx.mission.vehicle.speed_mps, yaw_rad=self.final_yaw_rad)

    def _guard(self, position_ned: np.ndarray, goal_ned: np.ndarray) -> None:
        """Stop and hold where the vehicle is once the depth frame shows something inside the
        stand-off in the direction of travel (or of the camera, when hovering)."""
        if self.blocked_m is not None:
            return
        ahead_m = self.standoff_intrusion_m(position_ned, goal_ned, self.standoff_m)
        if ahead_m is None:
            return
        self.blocked_m = ahead_m
        self.ctx.stop_flying()
        self.final_ned = position_ned.copy()
        self.final_yaw_rad = yaw_towards_rad(position_ned, goal_ned)
        self.settling = True
        self.ctx.record(event="proximity", role=self.role, ahead_m=round(ahead_m, 3),
                        goal_distance_m=round(horizontal_distance_m(position_ned, goal_ned), 3))

    def _settle(self, position_ned: np.ndarray) -> None:
        """Near the path's end, hold a position target on it instead of streaming the carrot."""
        if self.final_ned is None:
            return
        if not self.settling and horizontal_distance_m(position_ned, self.final_ned) < SETTLE_DISTANCE_M:
            self.ctx.stop_flying()
            self.settling = True
        if self.settling:
            self.ctx.link.send_position_target_ned(self.final_ned, yaw_rad=self.final_yaw_rad)

    def _arrived(self, distance_m: float) -> bool:
        """Stopped inside the stand-off band at the end of a path flown for this goal."""
        speed_mps = float(np.linalg.norm(np.asarray(self.read(bb.VELOCITY_NED, [0.0, 0.0, 0.0]))[:2]))
        if not self.settling or speed_mps >= SETTLED_SPEED_MPS:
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
