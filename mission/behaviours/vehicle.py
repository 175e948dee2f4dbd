"""Behaviours that fly the vehicle: take-off, fly to a site, hold, grip, land and RTL."""
from __future__ import annotations

import numpy as np
from py_trees.common import Status

from flight.errors import CommandRejected, CommandTimeout
from mission import blackboard as bb
from mission.behaviours.base import Job, MissionBehaviour
from mission.behaviours.guards import low_battery
from mission.context import MissionContext
from mission.schema import Geofence
from mission.geometry import clip_to_fence
from mission.navigation.grid import clear_line
from mission.navigation.navigator import Leg, NavState

ALTITUDE_TOLERANCE_M = 0.1
# Landing: the ground under the body (its radius and this) must be floor the map saw, found at most
# LAND_SEARCH_M away; nearer than LAND_MOVE_MIN_M the vehicle lands where it is.
LAND_MARGIN_M = 0.1
LAND_SEARCH_M = 2.0
LAND_MOVE_MIN_M = 0.1
# The move ends once over the spot, or after the time it takes at the mission's speed and this
# much more: wind holds a vehicle off a point by more than LAND_MOVE_MIN_M, and a move that waits
# for it to settle there hovers on until the battery runs out.
LAND_MOVE_SPARE_S = 10.0
# Modes in which the autopilot brings the vehicle home or down by itself.
AUTOPILOT_ENDINGS = ("SMART_RTL", "RTL", "LAND")
# Temporary refusals and unanswered commands are tried again for this long (vehicle seconds).
COMMAND_BUDGET_S = 10.0
GROUND_COMMAND_BUDGET_S = 30.0   # GUIDED and arming, on the ground: waiting there costs nothing
# A site the clearance keeps the vehicle from is flown to the nearest point it allows within this.
SITE_TOLERANCE_M = 1.0
# Home behind something the camera shows (a drifted estimate puts it past a wall): as near as the
# way allows, within this, and land there over clear floor.
HOME_TOLERANCE_M = 2.0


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
        link.retrying(lambda: link.set_mode("GUIDED"), what="GUIDED", budget_s=GROUND_COMMAND_BUDGET_S,
                      on_retry=self.retried)
        deadline_s = link.vehicle_time_s() + GROUND_COMMAND_BUDGET_S
        attempt = 1
        while True:
            link.retrying(link.arm, what="arming", budget_s=GROUND_COMMAND_BUDGET_S, on_retry=self.retried)
            try:
                link.retrying(lambda: link.takeoff(self.target_altitude_m), what="take-off",
                              budget_s=max(0.0, deadline_s - link.vehicle_time_s()), on_retry=self.retried)
                return
            except (CommandRejected, CommandTimeout) as error:
                # ArduCopter disarms a vehicle left armed on the ground (DISARM_DELAY): a take-off
                # whose acks were lost until then finds it disarmed. Arm again, within the budget.
                if link.telemetry.armed or link.vehicle_time_s() >= deadline_s:
                    raise
                self.retried(attempt, error, 0.0)
                attempt += 1

    def update(self) -> Status:
        assert self.job is not None       # made in initialise()
        status = self.job.poll("arming and take-off", self)
        if status is not None:
            return status
        altitude_m = self.altitude_m()
        if altitude_m >= self.target_altitude_m - ALTITUDE_TOLERANCE_M:
            self.ctx.expected_modes = ("GUIDED",)
            self.feedback_message = f"at {altitude_m:.2f} m"
            return Status.SUCCESS
        self.feedback_message = f"climbing: {altitude_m:.2f} of {self.target_altitude_m:g} m"
        return Status.RUNNING


class FlyTo(MissionBehaviour):
    """Fly to a site at the mission altitude, through the ``via`` points if the mission gives any
    (hints: one the navigator finds no way to is skipped), each leg planned round what the
    camera has shown and flown facing along it (:mod:`mission.navigation.navigator`).

    A site in or beside an obstacle is flown to the nearest point the clearance allows, within
    ``SITE_TOLERANCE_M``; a site on the fence line to the fence less its margin.
    """

    def __init__(self, ctx: MissionContext, site: str, site_ne: tuple[float, float],
                 via_ne: tuple[tuple[float, float], ...] = ()) -> None:
        super().__init__(f"Fly to {site}", ctx)
        self.site = site
        self.site_ne = np.asarray(site_ne, dtype=float)
        self.via_ne = via_ne
        self.points_ne: list[np.ndarray] = []
        self.leg = 0

    def initialise(self) -> None:
        points_ne = np.array([*self.via_ne, self.site_ne], dtype=float).reshape(-1, 2)
        self.points_ne = list(clip_to_fence(points_ne, self.ctx.geofence))
        self.leg = 0
        self._begin_leg()

    def _begin_leg(self) -> None:
        last = self.leg == len(self.points_ne) - 1
        label = self.site if last else f"via point {self.leg + 1} to {self.site}"
        north, east = (float(v) for v in self.points_ne[self.leg])
        self.ctx.navigator.begin(Leg((north, east), label, SITE_TOLERANCE_M))

    def update(self) -> Status:
        status = self.ctx.navigator.update()
        last = self.leg == len(self.points_ne) - 1
        if status.state == NavState.BLOCKED and not last:
            self.ctx.record(event="via skipped", step=self.name, message=status.message)
        if status.done and (status.state == NavState.ARRIVED or not last):
            if last:
                self.feedback_message = status.message
                return Status.SUCCESS
            self.leg += 1
            self._begin_leg()
            status = self.ctx.navigator.update()
        if status.state == NavState.BLOCKED:
            self.feedback_message = status.message
            return Status.FAILURE
        distance_m = float(np.linalg.norm(self.position_ned()[:2] - self.site_ne))
        self.feedback_message = f"{distance_m:.1f} m to go: {status.message}"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:  # preempted: do not leave a path streaming
            self.ctx.navigator.halt()


class ReturnHome(MissionBehaviour):
    """Fly home (where the autopilot armed) on a planned route at the mission speed, as ``FlyTo``
    flies to a site; a landing at home follows in the tree.

    It does not move a vehicle the mission no longer flies: on the ground it has nothing to do,
    and with the link down, or the autopilot in a mode of its own (a failsafe's RTL), it fails at
    once so that the tree's last resort (the autopilot's RTL or LAND) takes over.
    """

    def __init__(self, ctx: MissionContext, name: str = "Fly home") -> None:
        super().__init__(name, ctx)
        self.on_ground = False

    def initialise(self) -> None:
        self.on_ground = not self.read(bb.ARMED, False)
        if self.on_ground or not self._flying_guided():
            return
        home_ned = self.ctx.link.telemetry.home_ned
        home_ne = home_ned[:2] if home_ned is not None else self.ctx.mission.sites_ne.get("home")
        if home_ne is None:
            return
        home_ne = clip_to_fence(np.asarray(home_ne, dtype=float), self.ctx.geofence)
        self.ctx.navigator.begin(Leg((float(home_ne[0]), float(home_ne[1])), "home", HOME_TOLERANCE_M))

    def _flying_guided(self) -> bool:
        return bool(self.read(bb.LINK_OK, True)) and self.read(bb.MODE) == "GUIDED"

    def update(self) -> Status:
        if self.on_ground:
            self.feedback_message = "on the ground"
            return Status.SUCCESS
        if not self._flying_guided():
            self.ctx.navigator.halt()
            self.feedback_message = (f"the autopilot flies ({self.read(bb.MODE)})" if self.read(bb.LINK_OK, True)
                                     else "link down: left to the autopilot")
            return Status.FAILURE
        status = self.ctx.navigator.update()
        self.feedback_message = status.message
        if status.state == NavState.ARRIVED:
            return Status.SUCCESS
        return Status.FAILURE if status.state == NavState.BLOCKED else Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            self.ctx.navigator.halt()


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
            inside_ned = clip_to_fence(position_ned, self.ctx.fence_in_world(self.fence))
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
    """Command the gripper and wait for the autopilot's acknowledgement; a temporary refusal or
    no answer is tried again for up to ``COMMAND_BUDGET_S`` (:mod:`flight.retry`)."""

    def __init__(self, ctx: MissionContext, grab: bool) -> None:
        super().__init__("Grab" if grab else "Release", ctx, writes=(bb.GRIPPER_HOLDING,))
        self.grab = grab
        self.job: Job | None = None

    def initialise(self) -> None:
        link = self.ctx.link
        self.job = Job(self.ctx, link.retrying, lambda: link.gripper(self.grab), what=self.name,
                       budget_s=COMMAND_BUDGET_S, on_retry=self.retried)

    def update(self) -> Status:
        assert self.job is not None       # made in initialise()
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
    A vehicle the autopilot already brings home or down on its own (its failsafe's SmartRTL, RTL
    or LAND) is left to it: switching would only throw away the way back it is flying.

    Before a LAND it makes sure of the ground: where the obstacle map saw something standing
    under the body (a low crate, a mound), it first moves (at most ``LAND_SEARCH_M``, along a
    way the map shows clear) over the nearest floor it saw, so it sets down on the floor.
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
        self.spot_ned: np.ndarray | None = None
        self.spot_deadline_s = 0.0
        if not self.on_ground:
            self.ctx.stop_flying()
            if self.mode == "LAND":
                self.spot_ned = self._landing_spot()
            if self.spot_ned is not None:
                moved_m = float(np.linalg.norm(self.spot_ned[:2] - self.position_ned()[:2]))
                self.spot_deadline_s = self.now_s() + moved_m / self.ctx.mission.vehicle.speed_mps + LAND_MOVE_SPARE_S

    def _landing_spot(self) -> np.ndarray | None:
        """Where to move before landing, if the ground under the vehicle is not clear floor."""
        obstacle_map = self.ctx.obstacle_map
        if obstacle_map is None or self.read(bb.MODE) in AUTOPILOT_ENDINGS:
            return None
        snapshot = obstacle_map.snapshot()
        position_ned = self.position_ned()
        radius_m = self.ctx.mission.vehicle.radius_m + LAND_MARGIN_M
        spot_ne = snapshot.landing_spot(position_ned[:2], radius_m, LAND_SEARCH_M)
        if spot_ne is None or float(np.linalg.norm(spot_ne - position_ned[:2])) < LAND_MOVE_MIN_M:
            return None
        if not clear_line(snapshot, position_ned[:2], spot_ne, radius_m):
            return None
        self.ctx.record(event="landing spot", moved_m=round(float(np.linalg.norm(spot_ne - position_ned[:2])), 2))
        return np.array([spot_ne[0], spot_ne[1], position_ned[2]])

    def update(self) -> Status:
        if self.on_ground:
            self.feedback_message = "on the ground"
            return Status.SUCCESS
        if self.spot_ned is not None and self.read(bb.LINK_OK, True):
            position_ned = self.position_ned()
            speed_mps = float(np.linalg.norm(np.asarray(self.read(bb.VELOCITY_NED, [0.0, 0.0, 0.0]))[:2]))
            moving = (float(np.linalg.norm(position_ned[:2] - self.spot_ned[:2])) > LAND_MOVE_MIN_M
                      or speed_mps > 0.1)
            if moving and self.now_s() < self.spot_deadline_s:
                self.ctx.link.send_position_target_ned(self.spot_ned)
                self.feedback_message = "moving over clear floor to land"
                return Status.RUNNING
            self.spot_ned = None
        if self.job is None and self.read(bb.MODE) in AUTOPILOT_ENDINGS:
            if not self.read(bb.ARMED, False):
                self.feedback_message = "landed and disarmed"
                return Status.SUCCESS
            self.feedback_message = f"left to the autopilot's {self.read(bb.MODE)}, at {self.altitude_m():.2f} m"
            return Status.RUNNING
        if self.job is None and self.read(bb.LINK_OK, True):
            self.ctx.expected_modes = (*self.ctx.expected_modes, self.mode)   # both, until it shows
            link = self.ctx.link
            self.job = Job(self.ctx, link.retrying, link.rtl if self.mode == "RTL" else link.land, what=self.mode,
                           budget_s=COMMAND_BUDGET_S, on_retry=self.retried)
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
        self.ctx.expected_modes = (self.mode,)
        if not self.read(bb.ARMED, False):
            self.feedback_message = "landed and disarmed"
            return Status.SUCCESS
        self.feedback_message = f"{self.read(bb.MODE)} at {self.altitude_m():.2f} m"
        return Status.RUNNING
