"""Point-mass quadrotor with ArduCopter-like position and velocity control.

The vehicle is a point in local NED with a jerk-limited acceleration: the position loop is
ArduPilot's square-root controller (``PSC_POSXY_P``, braking at ``WPNAV_ACCEL``), the velocity
loop a proportional-integral one (``PSC_VELXY_P``, ``PSC_VELXY_I`` up to ``PSC_VELXY_IMAX``: the
integrator is what holds ArduCopter on its point in a steady wind), acceleration is capped by the navigation limits and
its change by ``PSC_JERK_XY``. Roll and pitch follow from the acceleration the thrust must
produce. Plain floats, not numpy: one step is a few microseconds, so hundreds of steps per
simulated second stay cheap even at a large speedup.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

GRAVITY_MPS2 = 9.80665
# Drag of the airframe, 1/s: wind of w m/s pushes the vehicle with DRAG_PER_S * w m/s^2.
DRAG_PER_S = 0.3
YAW_SLEW_RADPS = math.radians(60.0)
INTEGRATE_BELOW_MPS = 0.2   # the velocity integrator runs while the wanted speed is under this   # ATC_SLEW_YAW default (6000 cdeg/s)


def sqrt_controller(error: float, p_gain: float, accel_max: float) -> float:
    """ArduPilot's sqrt_controller: linear near the target, constant deceleration far from it."""
    if accel_max <= 0.0 or p_gain <= 0.0:
        return error * p_gain
    linear_dist = accel_max / (p_gain * p_gain)
    if error > linear_dist:
        return math.sqrt(2.0 * accel_max * (error - 0.5 * linear_dist))
    if error < -linear_dist:
        return -math.sqrt(2.0 * accel_max * (-error - 0.5 * linear_dist))
    return error * p_gain


@dataclass
class Setpoint:
    """What the flight mode wants this step. ``None`` fields are not controlled.

    Horizontal: a position target (``north_m``/``east_m``, flown at up to ``speed_xy_mps``, plus
    an optional velocity feed-forward) or, without one, a velocity target (``vel_north_mps``...).
    Vertical: ``down_m`` target or ``vel_down_mps``. ``motors_off`` makes it a falling mass.
    """

    north_m: float | None = None
    east_m: float | None = None
    vel_north_mps: float = 0.0
    vel_east_mps: float = 0.0
    speed_xy_mps: float = 10.0
    accel_xy_mps2: float = 2.5
    down_m: float | None = None
    vel_down_mps: float = 0.0
    speed_up_mps: float = 2.5
    speed_down_mps: float = 1.5
    accel_z_mps2: float = 1.0
    yaw_rad: float | None = None
    yaw_rate_radps: float = 0.0
    motors_off: bool = False


@dataclass
class Gains:
    pos_xy_p: float = 1.0
    vel_xy_p: float = 2.0
    vel_xy_i: float = 1.0
    vel_xy_imax_mps2: float = 10.0
    pos_z_p: float = 1.0
    vel_z_p: float = 5.0
    jerk_xy_mps3: float = 5.0
    jerk_z_mps3: float = 5.0
    angle_max_rad: float = math.radians(30.0)


class PointMass:
    """True state of the vehicle: position/velocity/acceleration in local NED and yaw."""

    def __init__(self, north_m: float, east_m: float, down_m: float, yaw_rad: float) -> None:
        self.n, self.e, self.d = north_m, east_m, down_m
        self.vn = self.ve = self.vd = 0.0
        self.an = self.ae = self.ad = 0.0   # acceleration the thrust produces (gravity removed)
        self.i_n = self.i_e = 0.0           # the velocity loop's integrator, m/s^2
        self.yaw = yaw_rad
        self.yaw_rate = 0.0
        self.on_ground = down_m >= 0.0
        self.last_impact_mps = 0.0

    def step(self, sp: Setpoint, gains: Gains, dt: float, est_offset: tuple[float, float, float],
             wind_ned: tuple[float, float, float]) -> None:
        """Advance ``dt`` seconds. The controller flies on the estimate = truth + ``est_offset``."""
        if sp.motors_off:
            self.an = self.ae = 0.0
            self.ad = GRAVITY_MPS2
        else:
            self._control_xy(sp, gains, dt, est_offset)
            self._control_z(sp, gains, dt, est_offset[2])
        self._control_yaw(sp, dt)
        # The controllers cancel the airframe's own drag (ArduPilot's integrators do), so only
        # the wind's push is left as a disturbance.
        drag_n, drag_e, drag_d = (DRAG_PER_S * wind_ned[0], DRAG_PER_S * wind_ned[1],
                                  DRAG_PER_S * wind_ned[2])
        if self.on_ground and (sp.motors_off or self.ad >= 0.0):
            drag_n = drag_e = drag_d = 0.0   # resting on the floor: friction holds it
        self.vn += (self.an + drag_n) * dt
        self.ve += (self.ae + drag_e) * dt
        self.vd += (self.ad + drag_d) * dt
        self.n += self.vn * dt
        self.e += self.ve * dt
        self.d += self.vd * dt
        self._ground_contact()

    def _control_xy(self, sp: Setpoint, gains: Gains, dt: float,
                    est_offset: tuple[float, float, float]) -> None:
        want_n, want_e = sp.vel_north_mps, sp.vel_east_mps
        if sp.north_m is not None and sp.east_m is not None:
            err_n = sp.north_m - (self.n + est_offset[0])
            err_e = sp.east_m - (self.e + est_offset[1])
            dist = math.hypot(err_n, err_e)
            if dist > 1e-6:
                speed = min(sqrt_controller(dist, gains.pos_xy_p, sp.accel_xy_mps2), sp.speed_xy_mps)
                want_n += err_n / dist * speed
                want_e += err_e / dist * speed
        want_speed = math.hypot(want_n, want_e)
        if want_speed > sp.speed_xy_mps > 0.0:
            want_n *= sp.speed_xy_mps / want_speed
            want_e *= sp.speed_xy_mps / want_speed
        err_vn, err_ve = want_n - self.vn, want_e - self.ve
        if self.on_ground:
            self.i_n = self.i_e = 0.0       # ArduPilot resets it on the ground: nothing to hold against
        elif want_speed < INTEGRATE_BELOW_MPS:
            # Integrating while holding a point (or nearly) only: ArduPilot shapes its velocity
            # target so the error stays small while it speeds up; this bare PI, integrating a
            # speed step, would overshoot the speed limit. Moving, it keeps what it holds, so
            # the wind it learnt to hold against is still countered on the way.
            self.i_n += err_vn * gains.vel_xy_i * dt
            self.i_e += err_ve * gains.vel_xy_i * dt
            held = math.hypot(self.i_n, self.i_e)
            if held > gains.vel_xy_imax_mps2:
                self.i_n *= gains.vel_xy_imax_mps2 / held
                self.i_e *= gains.vel_xy_imax_mps2 / held
        acc_n = err_vn * gains.vel_xy_p + self.i_n
        acc_e = err_ve * gains.vel_xy_p + self.i_e
        acc_max = min(sp.accel_xy_mps2, GRAVITY_MPS2 * math.tan(gains.angle_max_rad))
        acc = math.hypot(acc_n, acc_e)
        if acc > acc_max:
            acc_n *= acc_max / acc
            acc_e *= acc_max / acc
        step_max = gains.jerk_xy_mps3 * dt
        self.an += max(-step_max, min(step_max, acc_n - self.an))
        self.ae += max(-step_max, min(step_max, acc_e - self.ae))

    def _control_z(self, sp: Setpoint, gains: Gains, dt: float, est_offset_d: float) -> None:
        want_d = sp.vel_down_mps
        if sp.down_m is not None:
            want_d += sqrt_controller(sp.down_m - (self.d + est_offset_d), gains.pos_z_p, sp.accel_z_mps2)
        want_d = max(-sp.speed_up_mps, min(sp.speed_down_mps, want_d))
        acc_d = (want_d - self.vd) * gains.vel_z_p
        acc_d = max(-sp.accel_z_mps2 * 2.0, min(sp.accel_z_mps2 * 2.0, acc_d))
        step_max = gains.jerk_z_mps3 * dt
        self.ad += max(-step_max, min(step_max, acc_d - self.ad))

    def _control_yaw(self, sp: Setpoint, dt: float) -> None:
        if sp.yaw_rad is not None:
            error = (sp.yaw_rad - self.yaw + math.pi) % (2.0 * math.pi) - math.pi
            rate = max(-YAW_SLEW_RADPS, min(YAW_SLEW_RADPS, error / max(dt, 1e-3)))
        else:
            rate = max(-YAW_SLEW_RADPS, min(YAW_SLEW_RADPS, sp.yaw_rate_radps))
        self.yaw_rate = rate
        self.yaw = (self.yaw + rate * dt + math.pi) % (2.0 * math.pi) - math.pi

    def _ground_contact(self) -> None:
        # The floor is at down = 0 in the world frame.
        if self.d >= 0.0:
            if not self.on_ground:
                self.last_impact_mps = max(self.vd, 0.0)
            self.d = 0.0
            self.vn = self.ve = 0.0
            self.vd = min(self.vd, 0.0)
            self.an = self.ae = 0.0
            self.ad = min(self.ad, 0.0)
            self.on_ground = True
        elif self.d < -0.02:
            self.on_ground = False

    def attitude(self, angle_max_rad: float) -> tuple[float, float]:
        """Roll and pitch (rad) that tilt the thrust to produce the current horizontal acceleration."""
        cos_y, sin_y = math.cos(self.yaw), math.sin(self.yaw)
        fwd = self.an * cos_y + self.ae * sin_y
        right = -self.an * sin_y + self.ae * cos_y
        lift = GRAVITY_MPS2 - self.ad
        pitch = -math.atan2(fwd, lift)
        roll = math.atan2(right, lift)
        return (max(-angle_max_rad, min(angle_max_rad, roll)),
                max(-angle_max_rad, min(angle_max_rad, pitch)))
