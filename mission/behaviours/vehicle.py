"""Behaviours that fly the vehicle: take-off, fly to a site, hold, grip, land and RTL."""
from __future__ import annotations

import numpy as np
from py_trees.common import Status

from mission import blackboard as bb
from mission.behaviours.base import Job, MissionBehaviour
from mission.behaviours.guards import low_battery
from mission.context import MissionContext
from mission.schema import Geofence
from mission.geometry import clip_to_fence, continue_from, detour_around

ALTITUDE_TOLERANCE_M = 0.1
ARRIVAL_TOLERANCE_M = 0.35  # the streamer calls a path done within 0.3 m
# A leg passes people at the stand-off plus this (the streamer's overshoot, the estimate's noise).
PEOPLE_CLEARANCE_M = 0.5
SAME_PERSON_M = 0.7         # sightings this close together are one person (already gone round)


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
            self.ctx.expected_mode = "GUIDED"
            self.feedback_message = f"at {altitude_m:.2f} m"
            return Status.SUCCESS
        self.feedback_message = f"climbing: {altitude_m:.2f} of {self.target_altitude_m:g} m"
        return Status.RUNNING


class FlyTo(MissionBehaviour):
    """Fly through ``via_ne`` to a site at the mission altitude, streaming setpoints, facing
    along each leg.

    The legs are flown on the vehicle's position estimate, which drifts (metres, over a long
    flight), and people stand where they like: anyone the camera sees near the path ahead
    bends it round them at the stand-off plus ``PEOPLE_CLEARANCE_M`` (a site too near someone
    is flown to that circle, not into it).
    """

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
        self.avoided_ne: list[np.ndarray] = []
        self._fly(np.vstack([self.position_ned(), ahead_ned]))

    def _fly(self, points_ned: np.ndarray) -> None:
        self.points_ned = points_ned
        self.goal_ne = points_ned[-1, :2]
        # facing along each leg: the camera looks ahead, and on arrival the way the site was approached
        self.ctx.streamer.fly_path(points_ned, self.ctx.mission.vehicle.speed_mps, face_along=True)

    def _keep_clear_of_people(self) -> None:
        radius_m = self.ctx.mission.safety.standoff_m + PEOPLE_CLEARANCE_M
        for person_ne in self.ctx.people_near_ne(self.now_s()):
            if any(np.linalg.norm(person_ne - ne) < SAME_PERSON_M for ne in self.avoided_ne):
                continue
            ahead_ned = continue_from(self.position_ned(), self.points_ned)
            bent_ned = detour_around(ahead_ned, person_ne, radius_m)
            if bent_ned is None:
                continue
            self.avoided_ne.append(person_ne)
            self.ctx.record(event="detour", step=self.name, person_ne=[round(float(v), 2) for v in person_ne])
            self._fly(clip_to_fence(bent_ned, self.ctx.mission.safety.geofence))

    def update(self) -> Status:
        self._keep_clear_of_people()
        done, remaining_m = self.ctx.streamer.progress
        distance_m = float(np.linalg.norm(self.position_ned()[:2] - self.goal_ne))
        if done and distance_m < ARRIVAL_TOLERANCE_M:
            self.feedback_message = f"arrived ({distance_m:.2f} m)"
            return Status.SUCCESS
        if done:   # the path ended short of the site (a detour's): fly straight on to it
            self._fly(np.vstack([self.position_ned(), self.points_ned[-1]]))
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
            self.ctx.expected_mode = self.mode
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
