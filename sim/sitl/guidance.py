"""What each ArduCopter flight mode asks of the vehicle, step by step, as a :class:`Setpoint`.

One small class per mode (or family of modes) with ``enter()`` and ``setpoint()``; the shared
view of the vehicle is the :class:`FlightContext` protocol (estimated position, velocity,
parameters, home). Speeds follow ArduCopter's parameters: WPNAV_* for guided and RTL flight,
LAND_* for landing, PILOT_SPEED_UP for a throttle stick resting at minimum (no RC fitted).
"""
from __future__ import annotations

import math
from typing import Protocol

from sim.sitl.dynamics import Setpoint
from sim.sitl.params import ParamStore

TAKEOFF_SPOOL_S = 3.3      # reference: NAV_TAKEOFF at 43.55 s, climbing (> 0.1 m/s) 3.5 s later
ARRIVED_M = 0.2
BRAKE_ACCEL_MPS2 = 5.0     # BRAKE uses a harder deceleration than WPNAV_ACCEL


class FlightContext(Protocol):
    params: ParamStore
    home_ned: list[float]
    now_s: float
    land_complete: bool

    def est_position(self) -> tuple[float, float, float]: ...
    def velocity(self) -> tuple[float, float, float]: ...
    def yaw(self) -> float: ...


def _nav_setpoint(ctx: FlightContext, **fields: float | None) -> Setpoint:
    p = ctx.params
    sp = Setpoint(speed_xy_mps=p["WPNAV_SPEED"] / 100.0, accel_xy_mps2=p["WPNAV_ACCEL"] / 100.0,
                  speed_up_mps=p["WPNAV_SPEED_UP"] / 100.0, speed_down_mps=p["WPNAV_SPEED_DN"] / 100.0,
                  accel_z_mps2=p["WPNAV_ACCEL_Z"] / 100.0)
    for key, value in fields.items():
        setattr(sp, key, value)
    return sp


def stopping_point(ctx: FlightContext, accel_mps2: float) -> tuple[float, float, float]:
    """Where the vehicle comes to rest braking at ``accel_mps2`` (ArduPilot's get_stopping_point)."""
    n, e, d = ctx.est_position()
    vn, ve, vd = ctx.velocity()
    speed = math.hypot(vn, ve)
    reach = speed * speed / (2.0 * accel_mps2) if speed > 0.0 else 0.0
    stop_n = n + (vn / speed * reach if speed > 0.0 else 0.0)
    stop_e = e + (ve / speed * reach if speed > 0.0 else 0.0)
    stop_d = d + vd * abs(vd) / (2.0 * 1.0)
    return stop_n, stop_e, stop_d


class HoldMode:
    """LOITER and BRAKE without sticks: hold the stopping point (LOITER sinks with the throttle at minimum)."""

    def __init__(self, brake: bool) -> None:
        self.brake = brake
        self.target: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def enter(self, ctx: FlightContext) -> None:
        accel = BRAKE_ACCEL_MPS2 if self.brake else ctx.params["WPNAV_ACCEL"] / 100.0
        self.target = stopping_point(ctx, accel)

    def setpoint(self, ctx: FlightContext) -> Setpoint:
        sp = _nav_setpoint(ctx, north_m=self.target[0], east_m=self.target[1], down_m=self.target[2])
        if self.brake:
            sp.accel_xy_mps2 = BRAKE_ACCEL_MPS2
        else:
            # No RC: the throttle channel rests at its minimum (RC3 1000 in the reference), and
            # LOITER reads that as "descend at the pilot's maximum rate".
            sp.down_m = None
            sp.vel_down_mps = _pilot_descent_mps(ctx)
        return sp


def _pilot_descent_mps(ctx: FlightContext) -> float:
    speed_dn = ctx.params["PILOT_SPEED_UP"]   # PILOT_SPEED_DN 0 means "same as up"
    return speed_dn / 100.0


class ManualMode:
    """STABILIZE and ALT_HOLD with no RC: throttle at minimum; ALT_HOLD sinks, STABILIZE drops."""

    def __init__(self, alt_hold: bool) -> None:
        self.alt_hold = alt_hold

    def enter(self, ctx: FlightContext) -> None:
        pass

    def setpoint(self, ctx: FlightContext) -> Setpoint:
        if not self.alt_hold and not ctx.land_complete:
            return Setpoint(motors_off=True)
        sp = _nav_setpoint(ctx, vel_north_mps=0.0, vel_east_mps=0.0)
        sp.vel_down_mps = _pilot_descent_mps(ctx)
        return sp


class LandMode:
    """Hold the horizontal position and descend: WPNAV_SPEED_DN above LAND_ALT_LOW, LAND_SPEED below."""

    def __init__(self) -> None:
        self.north_m = 0.0
        self.east_m = 0.0

    def enter(self, ctx: FlightContext) -> None:
        self.north_m, self.east_m, _ = stopping_point(ctx, ctx.params["WPNAV_ACCEL"] / 100.0)

    def setpoint(self, ctx: FlightContext) -> Setpoint:
        p = ctx.params
        height_m = -ctx.est_position()[2]
        if height_m > p["LAND_ALT_LOW"] / 100.0:
            speed = (p["LAND_SPEED_HIGH"] or p["WPNAV_SPEED_DN"]) / 100.0
        else:
            speed = p["LAND_SPEED"] / 100.0
        sp = _nav_setpoint(ctx, north_m=self.north_m, east_m=self.east_m, vel_down_mps=speed)
        sp.speed_down_mps = speed
        return sp


class RtlMode:
    """ArduCopter RTL: climb to the return altitude, fly home, loiter RTL_LOIT_TIME, land."""

    def __init__(self) -> None:
        self.phase = "climb"
        self.return_down_m = 0.0
        self.hold_ne = (0.0, 0.0)
        self._loiter_until_s = 0.0
        self.land = LandMode()

    def enter(self, ctx: FlightContext) -> None:
        n, e, d = ctx.est_position()
        self.hold_ne = (n, e)
        self.return_down_m = ctx.home_ned[2] - return_altitude_m(ctx)
        self.phase = "land" if ctx.land_complete else "climb"
        if self.phase == "land":
            self.land.enter(ctx)

    def setpoint(self, ctx: FlightContext) -> Setpoint:
        p = ctx.params
        n, e, d = ctx.est_position()
        if self.phase == "climb":
            if abs(d - self.return_down_m) < ARRIVED_M:
                self.phase = "return"
            return _nav_setpoint(ctx, north_m=self.hold_ne[0], east_m=self.hold_ne[1],
                                 down_m=self.return_down_m)
        home_n, home_e = ctx.home_ned[0], ctx.home_ned[1]
        if self.phase == "return":
            speed = math.hypot(*ctx.velocity()[:2])
            if math.hypot(home_n - n, home_e - e) < ARRIVED_M and speed < ARRIVED_M:
                self.phase = "loiter"
                self._loiter_until_s = ctx.now_s + p["RTL_LOIT_TIME"] / 1000.0
            sp = _nav_setpoint(ctx, north_m=home_n, east_m=home_e, down_m=self.return_down_m)
            if p["RTL_SPEED"] > 0:
                sp.speed_xy_mps = p["RTL_SPEED"] / 100.0
            return sp
        if self.phase == "loiter":
            if ctx.now_s >= self._loiter_until_s:
                self.phase = "land"
                self.land.enter(ctx)
            return _nav_setpoint(ctx, north_m=home_n, east_m=home_e, down_m=self.return_down_m)
        if p["RTL_ALT_FINAL"] > 0:
            return _nav_setpoint(ctx, north_m=home_n, east_m=home_e,
                                 down_m=ctx.home_ned[2] - p["RTL_ALT_FINAL"] / 100.0)
        return self.land.setpoint(ctx)


class SmartRtlMode:
    """ArduCopter SmartRTL: back along the path flown (``SmartRtlPath``), at the height it was
    flown, then land at home. Entering it with no path recorded fails (the caller falls back
    to RTL), as ArduCopter's does when the path is empty or was lost."""

    def __init__(self, path: SmartRtlPath) -> None:
        self.path = path
        self.points: list[tuple[float, float, float]] = []
        self.phase = "return"
        self.land = LandMode()

    def enter(self, ctx: FlightContext) -> None:
        self.points = self.path.return_points()
        self.phase = "return" if self.points else "land"
        if self.phase == "land":
            self.land.enter(ctx)

    def setpoint(self, ctx: FlightContext) -> Setpoint:
        n, e, d = ctx.est_position()
        while self.phase == "return" and self.points:
            target = self.points[0]
            if math.dist((n, e, d), target) > ARRIVED_M or len(self.points) == 1:
                break
            self.points.pop(0)
        if self.phase == "return":
            target = self.points[0]
            speed = math.hypot(*ctx.velocity()[:2])
            if len(self.points) == 1 and math.dist((n, e, d), target) < ARRIVED_M and speed < ARRIVED_M:
                self.phase = "land"
                self.land.enter(ctx)
            else:
                return _nav_setpoint(ctx, north_m=target[0], east_m=target[1], down_m=target[2])
        return self.land.setpoint(ctx)


class SmartRtlPath:
    """The breadcrumbs SmartRTL flies back along: a point each SRTL_ACCURACY metres of the
    estimated position while flying, up to SRTL_POINTS; where the path comes back within
    SRTL_ACCURACY of an earlier point the loop in between is pruned (ArduCopter's loop pruning).
    A full path is lost (SmartRTL unavailable: RTL instead), as ArduCopter's is."""

    def __init__(self) -> None:
        self.points: list[tuple[float, float, float]] = []
        self.lost = False

    def clear(self) -> None:
        self.points, self.lost = [], False

    def record(self, position: tuple[float, float, float], params: ParamStore) -> None:
        if self.lost:
            return
        accuracy_m = max(0.1, params["SRTL_ACCURACY"])
        if self.points and math.dist(self.points[-1], position) < accuracy_m:
            return
        for index, point in enumerate(self.points[:-2]):
            if math.dist(point, position) < accuracy_m:
                del self.points[index + 1:]      # back near an earlier point: the loop goes
                break
        self.points.append(position)
        if len(self.points) > params["SRTL_POINTS"]:
            self.lost = True

    def return_points(self) -> list[tuple[float, float, float]]:
        return [] if self.lost or len(self.points) < 2 else list(reversed(self.points))


def return_altitude_m(ctx: FlightContext) -> float:
    """RTL's return height above home (ArduCopter ModeRTL::compute_return_target).

    max(RTL_ALT, current + RTL_CLIMB_MIN), reduced inside the cone RTL_CONE_SLOPE x distance but
    never below the current height or 2.5 m, and kept under an enabled altitude fence.
    """
    p = ctx.params
    n, e, d = ctx.est_position()
    current_m = ctx.home_ned[2] - d
    target_m = max(p["RTL_ALT"] / 100.0, current_m + p["RTL_CLIMB_MIN"] / 100.0)
    min_m = max(2.5, current_m, current_m + p["RTL_CLIMB_MIN"] / 100.0)
    if p["RTL_CONE_SLOPE"] > 0:
        dist_m = math.hypot(n - ctx.home_ned[0], e - ctx.home_ned[1])
        target_m = min(target_m, max(dist_m * p["RTL_CONE_SLOPE"], min_m))
    if p["FENCE_ENABLE"] == 1 and int(p["FENCE_TYPE"]) & 1:
        target_m = min(target_m, p["FENCE_ALT_MAX"] - p["FENCE_MARGIN"])
    return max(target_m, current_m)


class GuidedMode:
    """GUIDED: takeoff, then position and/or velocity targets from SET_POSITION_TARGET_*.

    A velocity target lapses GUID_TIMEOUT after the last one: the vehicle brakes to a stop and
    holds there. DO_CHANGE_SPEED does not limit position targets (reference session: 1.95 m/s
    after a 0.3 m/s change-speed), so targets are flown at WPNAV_SPEED / WPNAV_ACCEL.
    """

    def __init__(self) -> None:
        self.kind = "hold"              # hold | takeoff | position | velocity | posvel
        self.target_ned = (0.0, 0.0, 0.0)
        self.velocity_ned = (0.0, 0.0, 0.0)
        self.yaw_rad: float | None = None
        self.yaw_rate_radps = 0.0
        self.updated_s = 0.0
        self._spool_until_s = 0.0

    def enter(self, ctx: FlightContext) -> None:
        self.kind = "hold"
        self.target_ned = stopping_point(ctx, ctx.params["WPNAV_ACCEL"] / 100.0)
        self.yaw_rad = None
        self.yaw_rate_radps = 0.0

    def takeoff(self, ctx: FlightContext, altitude_m: float) -> None:
        n, e, _ = ctx.est_position()
        self.kind = "takeoff"
        self.target_ned = (n, e, ctx.home_ned[2] - altitude_m)
        self.yaw_rad = ctx.yaw()
        self._spool_until_s = ctx.now_s + TAKEOFF_SPOOL_S

    @property
    def taking_off(self) -> bool:
        return self.kind == "takeoff"

    def set_target(self, ctx: FlightContext, position_ned: tuple[float, float, float] | None,
                   velocity_ned: tuple[float, float, float] | None, yaw_rad: float | None,
                   yaw_rate_radps: float | None) -> None:
        if position_ned is not None:
            n, e, _ = ctx.est_position()
            if yaw_rad is None and yaw_rate_radps is None and math.hypot(
                    position_ned[0] - n, position_ned[1] - e) > 1.0:
                # WP_YAW_BEHAVIOR 2: face the destination (reference: yaw went to the target's bearing)
                yaw_rad = math.atan2(position_ned[1] - e, position_ned[0] - n)
            self.target_ned = position_ned
        self.velocity_ned = velocity_ned or (0.0, 0.0, 0.0)
        if position_ned is not None:
            self.kind = "posvel" if velocity_ned is not None else "position"
        else:
            self.kind = "velocity"
        if yaw_rad is not None:
            self.yaw_rad, self.yaw_rate_radps = yaw_rad, 0.0
        elif yaw_rate_radps is not None:
            self.yaw_rad, self.yaw_rate_radps = None, yaw_rate_radps
        self.updated_s = ctx.now_s

    def set_yaw(self, yaw_rad: float) -> None:
        self.yaw_rad, self.yaw_rate_radps = yaw_rad, 0.0

    def setpoint(self, ctx: FlightContext) -> Setpoint:
        timeout_s = ctx.params["GUID_TIMEOUT"]
        if self.kind in ("velocity", "posvel") and ctx.now_s - self.updated_s > timeout_s:
            if self.kind == "velocity":
                self.kind = "stopping"
            else:
                self.kind = "position"
            self.velocity_ned = (0.0, 0.0, 0.0)
        if self.kind == "takeoff":
            if ctx.now_s < self._spool_until_s:
                return Setpoint(motors_off=True, yaw_rad=self.yaw_rad)
            if abs(ctx.est_position()[2] - self.target_ned[2]) < 0.05:
                self.kind = "position"
        if self.kind == "stopping":
            if math.hypot(*ctx.velocity()) < 0.05:
                self.kind = "position"
                self.target_ned = ctx.est_position()
            sp = _nav_setpoint(ctx, vel_north_mps=0.0, vel_east_mps=0.0, vel_down_mps=0.0)
        elif self.kind == "velocity":
            vn, ve, vd = self.velocity_ned
            sp = _nav_setpoint(ctx, vel_north_mps=vn, vel_east_mps=ve, vel_down_mps=vd)
        else:
            n, e, d = self.target_ned
            vn, ve, vd = self.velocity_ned
            sp = _nav_setpoint(ctx, north_m=n, east_m=e, down_m=d, vel_north_mps=vn,
                               vel_east_mps=ve, vel_down_mps=vd)
        sp.yaw_rad, sp.yaw_rate_radps = self.yaw_rad, self.yaw_rate_radps
        return sp
