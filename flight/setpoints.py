"""Flying a path at a chosen speed by streaming a carrot.

ArduCopter flies a position-only target at ``WPNAV_SPEED`` and ignores ``MAV_CMD_DO_CHANGE_SPEED``
for it (the reference session: asked for 0.3 m/s, flew 1.95 m/s). So the speed has to live in
the setpoints: a carrot moves along the path on the *vehicle's* clock and is re-sent by a thread
of its own, each setpoint carrying the carrot's velocity as a feed-forward. Four rules keep the
vehicle at or under ``speed_mps``:

- the carrot speeds up and slows down at ``accel_mps2`` (a carrot that started at full speed
  would leave the vehicle behind, and catching up means flying faster than asked);
- the vehicle's position controller adds about ``lag_gain_per_s`` x (its lag behind the carrot)
  to the feed-forward, so the carrot slows by that much while the vehicle lags;
- the carrot is never more than ``lead_m`` ahead of the vehicle's progress along the path;
- one step never covers more than two stream periods of vehicle time, so a stream that falls
  behind a fast clock slows the carrot instead of letting it jump.

Flown ``face_along`` (a forward camera looking where the vehicle goes), the carrot also waits
for the heading: it slows once the vehicle's yaw is more than ``look_slowdown_rad[0]`` off the
path's direction and stops at ``look_slowdown_rad[1]``, so at a corner the vehicle turns to look
down the next leg before it flies it, and never moves far in a direction its camera has not
looked at.

The stream rate is ``rate_hz`` per second of vehicle time (and at least per wall second), so a
SITL at 10x still sees ``rate_hz`` setpoints per simulated second. Without a thread of its own
(``threaded=False``) the owner calls :meth:`PathStreamer.step` at ``rate_hz`` of vehicle time:
a lockstep dry run's executive does so once a tick, so every setpoint is sent at a known
simulated time.
"""
from __future__ import annotations

import logging
import math
import threading
import time
from typing import Protocol, Sequence

import numpy as np

from flight.errors import VehicleError
from flight.path import Polyline
from flight.telemetry import Telemetry

log = logging.getLogger(__name__)

MIN_RATE_HZ = 4.0
MAX_WALL_RATE_HZ = 200.0     # a fast SITL does not get more than this per wall second
_START_TOLERANCE_M = 0.1     # a path starting farther than this from the vehicle gets a first leg
_BACKTRACK_WINDOW_M = 1.0    # how far behind its last progress the vehicle is looked for


class _Link(Protocol):
    @property
    def telemetry(self) -> Telemetry: ...
    def send_position_target_ned(self, position_ned: Sequence[float] | np.ndarray, yaw_rad: float | None = None,
                                 velocity_ned: Sequence[float] | np.ndarray | None = None) -> None: ...
    def hold(self) -> None: ...


class PathStreamer:
    """Streams position setpoints along the current path until :meth:`stop`."""

    def __init__(self, link: _Link, rate_hz: float = 10.0, *, lead_m: float = 0.5,
                 accel_mps2: float = 1.0, lag_gain_per_s: float = 1.0, arrive_radius_m: float = 0.3,
                 velocity_feedforward: bool = True, threaded: bool = True,
                 look_slowdown_rad: tuple[float, float] = (math.radians(20.0), math.radians(45.0))) -> None:
        if rate_hz < MIN_RATE_HZ:
            raise ValueError(f"rate_hz must be at least {MIN_RATE_HZ:g} (ArduCopter GUIDED expects a stream)")
        self.link = link
        self.rate_hz = rate_hz
        self.lead_m = lead_m
        self.accel_mps2 = accel_mps2
        self.lag_gain_per_s = lag_gain_per_s
        self.arrive_radius_m = arrive_radius_m
        self.velocity_feedforward = velocity_feedforward
        self.threaded = threaded
        self.look_slowdown_rad = look_slowdown_rad
        self._lock = threading.Lock()
        self._path: Polyline | None = None
        self._speed_mps = 0.0
        self._yaw_rad: float | None = None
        self._face_along = False
        self._carrot_s = 0.0
        self._carrot_speed_mps = 0.0
        self._vehicle_s = 0.0
        self._last_vehicle_time_s: float | None = None
        self._position_ned = np.full(3, np.nan)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # --- commands -------------------------------------------------------------------------------

    def fly_path(self, waypoints_ned: np.ndarray, speed_mps: float, yaw_rad: float | None = None, *,
                 face_along: bool = False) -> None:
        """Replace the current path and fly it at ``speed_mps`` (yaw held at ``yaw_rad`` if given, or
        ``face_along`` the path: each leg flown facing the way it goes, a forward camera looking ahead).

        A path that does not start at the vehicle gets a first leg from where the vehicle is, so
        the vehicle never jumps to the path's start faster than ``speed_mps``.
        """
        if not np.isfinite(speed_mps) or speed_mps <= 0:
            raise ValueError(f"speed_mps must be positive, got {speed_mps}")
        points = np.asarray(waypoints_ned, dtype=float).reshape(-1, 3)
        telemetry = self.link.telemetry
        here_ned = telemetry.position_ned
        if np.all(np.isfinite(here_ned)) and np.linalg.norm(points[0] - here_ned) > _START_TOLERANCE_M:
            points = np.vstack([here_ned, points])
        path = Polyline(points)
        # A vehicle already flying this way keeps its speed; one flying elsewhere starts from rest.
        along_mps = float(np.dot(np.nan_to_num(telemetry.velocity_ned), path.direction_at(0.0)))
        with self._lock:
            self._path = path
            self._speed_mps = float(speed_mps)
            self._yaw_rad = yaw_rad
            self._face_along = face_along
            self._carrot_s = 0.0
            self._carrot_speed_mps = float(np.clip(along_mps, 0.0, speed_mps))
            self._vehicle_s = 0.0
            self._last_vehicle_time_s = None
        if self.threaded and self._thread is None:
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name="path-streamer", daemon=True)
            self._thread.start()

    def goto(self, position_ned: Sequence[float], speed_mps: float, yaw_rad: float | None = None) -> None:
        """Fly straight from where the vehicle is to ``position_ned`` at ``speed_mps``."""
        here_ned = self.link.telemetry.position_ned
        if not np.all(np.isfinite(here_ned)):
            raise VehicleError("cannot goto: no position estimate yet")
        self.fly_path(np.vstack([here_ned, np.asarray(position_ned, dtype=float)]), speed_mps, yaw_rad)

    def stop(self, hold: bool = True) -> None:
        """Stop streaming and (``hold``) send one setpoint at the vehicle's current position."""
        thread = self._thread
        if thread is not None:
            self._stop.set()
            thread.join(timeout=2.0)
            self._thread = None
        with self._lock:
            self._path = None
        if hold:
            self.link.hold()

    # --- state ----------------------------------------------------------------------------------

    @property
    def streaming(self) -> bool:
        with self._lock:
            return self._path is not None

    @property
    def carrot_ned(self) -> np.ndarray | None:
        """The setpoint being streamed now (``None`` when there is no path)."""
        with self._lock:
            return None if self._path is None else self._path.point_at(self._carrot_s)

    @property
    def progress(self) -> tuple[bool, float]:
        """(done, remaining_m): done once the carrot is at the end and the vehicle within
        ``arrive_radius_m`` of it; remaining is measured from the vehicle's progress."""
        with self._lock:
            path = self._path
            if path is None:
                return True, 0.0
            to_end_m = float(np.linalg.norm(self._position_ned - path.end_ned))
            if not np.isfinite(to_end_m):
                return False, path.length_m
            remaining_m = max(path.length_m - self._vehicle_s, to_end_m)
            done = self._carrot_s >= path.length_m and to_end_m <= self.arrive_radius_m
            return done, remaining_m

    # --- the streaming thread -------------------------------------------------------------------

    def _run(self) -> None:
        next_tick = time.monotonic()
        while not self._stop.is_set():
            clock_rate = 1.0
            try:
                clock_rate = self._tick()
            except (VehicleError, OSError) as error:  # keep streaming: the link may come back
                log.warning("setpoint not sent: %s", error)
            next_tick += 1.0 / min(self.rate_hz * clock_rate, MAX_WALL_RATE_HZ)
            delay_s = next_tick - time.monotonic()
            if delay_s < 0:  # fell behind (a stalled machine): restart the schedule, no burst
                next_tick, delay_s = time.monotonic(), 0.0
            self._stop.wait(delay_s)

    def step(self) -> None:
        """Advance the carrot and send one setpoint (``threaded=False``: the owner's clock)."""
        self._tick()

    def _tick(self) -> float:
        """Advance and send one setpoint; returns the vehicle clock's rate against the wall."""
        telemetry = self.link.telemetry
        clock_rate = telemetry.vehicle_clock_rate
        with self._lock:
            path = self._path
            if path is None:
                return clock_rate
            velocity_ned = self._advance(path, telemetry)
            carrot_ned = path.point_at(self._carrot_s)
            yaw_rad = self._yaw_rad
            if self._face_along:
                direction_ned = path.direction_at(self._carrot_s)
                if np.linalg.norm(direction_ned[:2]) > 1e-6:
                    yaw_rad = float(np.arctan2(direction_ned[1], direction_ned[0]))
        self.link.send_position_target_ned(
            carrot_ned, yaw_rad=yaw_rad, velocity_ned=velocity_ned if self.velocity_feedforward else None)
        return clock_rate

    def _look_factor(self, direction_ned: np.ndarray, yaw_rad: float) -> float:
        """1 while the camera looks along ``direction_ned``, down to 0 as the heading error grows
        from ``look_slowdown_rad[0]`` to ``look_slowdown_rad[1]``."""
        if np.linalg.norm(direction_ned[:2]) < 1e-6 or not np.isfinite(yaw_rad):
            return 1.0
        error_rad = abs((math.atan2(direction_ned[1], direction_ned[0]) - yaw_rad + math.pi) % (2 * math.pi) - math.pi)
        start_rad, stop_rad = self.look_slowdown_rad
        return float(np.clip((stop_rad - error_rad) / max(stop_rad - start_rad, 1e-6), 0.0, 1.0))

    def _advance(self, path: Polyline, telemetry: Telemetry) -> np.ndarray:
        """Move the carrot for the vehicle time since the last tick; returns its velocity."""
        now_s = telemetry.vehicle_time_s
        dt_s = 0.0
        if self._last_vehicle_time_s is not None and np.isfinite(now_s):
            # Never negative (a vehicle reboot must not rewind the carrot), and never more than two
            # stream periods: a stream that falls behind the vehicle clock (a SITL faster than
            # measured yet) slows the carrot down rather than letting it jump ahead.
            dt_s = min(max(0.0, now_s - self._last_vehicle_time_s), 2.0 / self.rate_hz)
        if np.isfinite(now_s):
            self._last_vehicle_time_s = now_s
        position_ned = telemetry.position_ned
        if np.all(np.isfinite(position_ned)):
            self._position_ned = np.array(position_ned)
            self._vehicle_s = path.project(position_ned, self._vehicle_s - _BACKTRACK_WINDOW_M,
                                           self._carrot_s + self.lead_m)
        if dt_s <= 0:
            return path.direction_at(self._carrot_s) * self._carrot_speed_mps
        # Speed profile: up at accel_mps2 to speed_mps, down again in time to stop at the end.
        stopping_mps = np.sqrt(2.0 * self.accel_mps2 * max(0.0, path.length_m - self._carrot_s))
        wanted_mps = min(self._speed_mps, stopping_mps)
        # The vehicle's position controller adds about lag_gain_per_s x (its lag) to the
        # feed-forward; taking that much off the carrot's speed keeps the sum at speed_mps.
        lag_m = max(0.0, self._carrot_s - self._vehicle_s)
        wanted_mps = min(wanted_mps, max(0.0, self._speed_mps - self.lag_gain_per_s * lag_m))
        if self._face_along:
            wanted_mps *= self._look_factor(path.direction_at(self._carrot_s), telemetry.yaw_rad)
        speed_mps = min(wanted_mps, self._carrot_speed_mps + self.accel_mps2 * dt_s)
        previous_s = self._carrot_s
        self._carrot_s = max(previous_s, min(previous_s + speed_mps * dt_s, self._vehicle_s + self.lead_m,
                                             path.length_m))
        # Held back by the lead, the carrot's real speed is lower; it ramps up again from there.
        self._carrot_speed_mps = (self._carrot_s - previous_s) / dt_s
        return path.direction_at(self._carrot_s) * self._carrot_speed_mps
