"""Behaviours that fly the vehicle: take-off, fly to a site, hold, grip, land and RTL."""
from __future__ import annotations

import numpy as np
from py_trees.common import Status

from mission import blackboard as bb
from mission.behaviours.base import Job, MissionBehaviour
from mission.behaviours.guards import low_battery
from mission.context import MissionContext
from mission.schema import Geofence
from mission.geometry import clip_to_fence, yaw_towards_rad

ALTITUDE_TOLERANCE_M = 0.1
ARRIVAL_TOLERANCE_M = 0.35  # the streamer calls a path done within 0.3 m


class Takeoff(MissionBehaviour):
    """GUIDED, arm, take off; succeeds once the vehicle is within 0.1 m of the altitude."""

    def __init__(self, ctx: MissionContext, altitude_m: float) -> None:
        super().__init__(f"Take off to {altitude_m:g} m", ctx)
        self.target_altitude_m = altitude_m
        self.job: Job | None = None

    def initialise(self) -> None:
        self.job = Job(self.ctx, self._take_off)

    def _take_off(self) -> None:
        link = self.ctx.link
        link.set_mode("GUIDED")
        link.arm()
        link.takeoff(self.target_altitude_m)

    def update(self) -> Status:
        status = self.job.poll("arming and take-off", self)
        if status is not None:
            return status
        altitude_m = self.altitude_m()
        if altitude_m >= self.target_altitude_m - ALTITUDE_TOLERANCE_M:
            self.feedback_message = f"at {altitude_m:.2f} m"
            return Status.SUCCESS
        self.feedback_message = f"climbing: {altitude_m:.2f} of {self.target_altitude_m:g} m"
        return Status.RUNNING


class FlyTo(MissionBehaviour):
    """Fly through ``via_ne`` to a site at the mission altitude, streaming setpoints."""

    def __init__(self, ctx: MissionContext, site: str, site_ne: tuple[float, float],
                 via_ne: tuple[tuple[float, float], ...] = ()) -> None:
        super().__init__(f"Fly to {site}", ctx)
        self.site_ne = np.asarray(site_ne, dtype=float)
        self.goal_ne = self.site_ne
        self.via_ne = via_ne

    def initialise(self) -> None:
        down_m = -self.ctx.mission.vehicle.altitude_m
        ahead_ned = [np.array([n, e, down_m]) for n, e in self.via_ne]
        ahead_ned.append(np.array([self.site_ne[0], self.site_ne[1], down_m]))
        # a site or waypoint on the fence line is flown to the fence less its margin
        ahead_ned = clip_to_fence(np.array(ahead_ned), self.ctx.mission.safety.geofence)
        self.goal_ne = ahead_ned[-1, :2]
        points = np.vstack([self.position_ned(), ahead_ned])
        # face along the last leg: on arrival the camera looks the way the site was approached
        self.ctx.streamer.fly_path(points, self.ctx.mission.vehicle.speed_mps,
                                   yaw_rad=yaw_towards_rad(points[-2], points[-1]))

    def update(self) -> Status:
        done, remaining_m = self.ctx.streamer.progress
        distance_m = float(np.linalg.norm(self.position_ned()[:2] - self.goal_ne))
        if done and distance_m < ARRIVAL_TOLERANCE_M:
            self.feedback_message = f"arrived ({distance_m:.2f} m)"
            return Status.SUCCESS
        self.feedback_message = f"{distance_m:.1f} m to go"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:  # preempted: do not leave a path streaming
            self.ctx.stop_flying()


class Hold(MissionBehaviour):
    """Hold position for a time on the mission clock.

    As part of the safe state (``only_if_armed``) it does nothing on the ground, it does not
    hold at all after a low-battery trip (the return starts within the tick: holding only spends
    the reserve), and it holds inside the geofence: a vehicle that tripped the fence guard on its
    way out is brought back in (to the fence less its margin) rather than left hovering on the
    line for the wind to push.
    """

    def __init__(self, ctx: MissionContext, seconds: float, *, only_if_armed: bool = False,
                 fence: Geofence | None = None) -> None:
        super().__init__(f"Hold {seconds:g} s", ctx, reads=(bb.SAFETY_TRIPPED,) if only_if_armed else ())
        self.seconds = seconds
        self.only_if_armed = only_if_armed
        self.fence = fence
        self.start_s = 0.0

    def initialise(self) -> None:
        self.start_s = self.now_s()
        self.ctx.stop_flying()
        if self.fence is not None and self.read(bb.ARMED, False):
            position_ned = self.position_ned()
            inside_ned = clip_to_fence(position_ned, self.fence)
            if not np.allclose(inside_ned, position_ned):
                self.ctx.link.send_position_target_ned(inside_ned)

    def update(self) -> Status:
        if self.only_if_armed and not self.read(bb.ARMED, False):
            self.feedback_message = "on the ground"
            return Status.SUCCESS
        if self.only_if_armed and low_battery(self.read(bb.SAFETY_TRIPPED)):
            self.feedback_message = "battery low: no hold"
            return Status.SUCCESS
        left_s = self.seconds - (self.now_s() - self.start_s)
        if left_s <= 0:
            self.feedback_message = "held"
            return Status.SUCCESS
        self.feedback_message = f"holding, {left_s:.1f} s left"
        return Status.RUNNING


class Grip(MissionBehaviour):
    """Command the gripper and wait for the autopilot's acknowledgement."""

    def __init__(self, ctx: MissionContext, grab: bool) -> None:
        super().__init__("Grab" if grab else "Release", ctx, writes=(bb.GRIPPER_HOLDING,))
        self.grab = grab
        self.job: Job | None = None

    def initialise(self) -> None:
        self.job = Job(self.ctx, self.ctx.link.gripper, self.grab)

    def update(self) -> Status:
        status = self.job.poll("gripper acknowledgement", self)
        if status is not None:
            return status
        self.board.set(bb.GRIPPER_HOLDING, self.grab)
        self.feedback_message = "grabbed" if self.grab else "released"
        return Status.SUCCESS


class EndFlight(MissionBehaviour):
    """Switch to RTL or LAND and wait until the vehicle has landed and disarmed.

    On the ground already (a refused preflight, say) there is nothing to do. With the link down
    the command cannot go through: the autopilot's own GCS failsafe (checked before take-off)
    flies the vehicle home; it keeps trying while the link may come back, for ``LINK_WAIT_S``.
    """

    LINK_WAIT_S = 15.0

    def __init__(self, ctx: MissionContext, mode: str, name: str | None = None) -> None:
        assert mode in ("RTL", "LAND")
        super().__init__(name or ("Return to launch" if mode == "RTL" else "Land"), ctx)
        self.mode = mode
        self.job: Job | None = None
        self.start_s = 0.0
        self.on_ground = False

    def initialise(self) -> None:
        self.job = None
        self.start_s = self.now_s()
        self.on_ground = not self.read(bb.ARMED, False)
        if not self.on_ground:
            self.ctx.stop_flying()

    def update(self) -> Status:
        if self.on_ground:
            self.feedback_message = "on the ground"
            return Status.SUCCESS
        if self.job is None and self.read(bb.LINK_OK, True):
            self.job = Job(self.ctx, self.ctx.link.rtl if self.mode == "RTL" else self.ctx.link.land)
        if self.job is None or (not self.job.running and self.job.error is not None):
            self.job = None
            if self.now_s() - self.start_s > self.LINK_WAIT_S:
                self.feedback_message = f"could not command {self.mode}: left to the autopilot's failsafe"
                return Status.FAILURE
            self.feedback_message = f"link down: waiting to command {self.mode} (the autopilot's failsafe acts)"
            return Status.RUNNING
        if self.job.running:
            self.feedback_message = f"waiting for {self.mode} acknowledgement"
            return Status.RUNNING
        if not self.read(bb.ARMED, False):
            self.feedback_message = "landed and disarmed"
            return Status.SUCCESS
        self.feedback_message = f"{self.read(bb.MODE)} at {self.altitude_m():.2f} m"
        return Status.RUNNING
