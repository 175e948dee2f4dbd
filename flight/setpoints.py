"""Flying a path at a chosen speed by streaming a carrot.

ArduCopter flies a position-only target at ``WPNAV_SPEED`` and ignores ``MAV_CMD_DO_CHANGE_SPEED``
for it (the reference session: asked for 0.3 m/s, flew 1.95 m/s). So the speed has to live in
the setpoints: a carrot moves along the path at ``speed_mps`` on the *vehicle's* clock (a SITL
running faster than real time moves it faster in wall time, as it should) and is re-sent
several times a second by a thread of its own. The carrot never gets more than ``lead_m`` ahead
of the vehicle's own progress along the path, so a vehicle that fell behind catches up gently
instead of sprinting, and each setpoint carries the carrot's velocity as a feed-forward so the
vehicle keeps pace without lagging.
"""
from __future__ import annotations

import logging
import threading
import time
from typing import Protocol, Sequence

import numpy as np

from flight.errors import VehicleError
from flight.path import Polyline
from flight.telemetry import Telemetry

log = logging.getLogger(__name__)

MIN_RATE_HZ = 4.0
_START_TOLERANCE_M = 0.1     # a path starting farther than this from the vehicle gets a first leg
_BACKTRACK_WINDOW_M = 1.0    # how far behind its last progress the vehicle is looked for


class _Link(Protocol):
    @property
    def telemetry(self) -> Telemetry: ...
    def send_position_target_ned(self, position_ned: Sequence[float], yaw_rad: float | None = None,
                                 velocity_ned: Sequence[float] | None = None) -> None: ...
    def hold(self) -> None: ...


class PathStreamer:
    """Streams position setpoints along the current path until :meth:`stop`."""

    def __init__(self, link: _Link, rate_hz: float = 10.0, *, lead_m: float = 0.5,
                 arrive_radius_m: float = 0.3, velocity_feedforward: bool = True) -> None:
        if rate_hz < MIN_RATE_HZ:
            raise ValueError(f"rate_hz must be at least {MIN_RATE_HZ:g} (ArduCopter GUIDED expects a stream)")
        self.link = link
        self.rate_hz = rate_hz
        self.lead_m = lead_m
        self.arrive_radius_m = arrive_radius_m
        self.velocity_feedforward = velocity_feedforward
        self._lock = threading.Lock()
        self._path: Polyline | None = None
        self._speed_mps = 0.0
        self._yaw_rad: float | None = None
        self._carrot_s = 0.0
        self._vehicle_s = 0.0
        self._last_vehicle_time_s: float | None = None
        self._position_ned = np.full(3, np.nan)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # --- commands -------------------------------------------------------------------------------

    def fly_path(self, waypoints_ned: np.ndarray, speed_mps: float, yaw_rad: float | None = None) -> None:
        """Replace the current path and fly it at ``speed_mps`` (yaw held at ``yaw_rad`` if given).

        A path that does not start at the vehicle gets a first leg from where the vehicle is, so
        the vehicle never jumps to the path's start faster than ``speed_mps``.
        """
        if not np.isfinite(speed_mps) or speed_mps <= 0:
            raise ValueError(f"speed_mps must be positive, got {speed_mps}")
        points = np.asarray(waypoints_ned, dtype=float).reshape(-1, 3)
        here_ned = self.link.telemetry.position_ned
        if np.all(np.isfinite(here_ned)) and np.linalg.norm(points[0] - here_ned) > _START_TOLERANCE_M:
            points = np.vstack([here_ned, points])
        path = Polyline(points)
        with self._lock:
            self._path = path
            self._speed_mps = float(speed_mps)
            self._yaw_rad = yaw_rad
            self._carrot_s = 0.0
            self._vehicle_s = 0.0
            self._last_vehicle_time_s = None
        if self._thread is None:
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name="path-streamer", daemon=True)
            self._thread.start()

    def goto(self, position_ned: Sequence[float], speed_mps: float, yaw_rad: float | None = None) -> None:
        """Fly straight from where the vehicle is to ``position_ned`` at ``speed_mps``."""
        here_ned = self.link.telemetry.position_ned
        if not np.all(np.isfinite(here_ned)):
            raise VehicleError("cannot goto: no position estimate yet")
        self.fly_path(np.vstack([here_ned, np.asarray(position_ned, dtype=float)]), speed_mps, yaw_rad)

    def stop(self) -> None:
        """Stop streaming and hold at the vehicle's current position."""
        thread = self._thread
        if thread is not None:
            self._stop.set()
            thread.join(timeout=2.0)
            self._thread = None
        with self._lock:
            self._path = None
        self.link.hold()

    # --- state ----------------------------------------------------------------------------------

    @property
    def streaming(self) -> bool:
        return self._thread is not None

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
        period_s = 1.0 / self.rate_hz
        next_tick = time.monotonic()
        while not self._stop.is_set():
            try:
                self._tick()
            except (VehicleError, OSError) as error:  # keep streaming: the link may come back
                log.warning("setpoint not sent: %s", error)
            next_tick += period_s
            delay_s = next_tick - time.monotonic()
            if delay_s < 0:  # fell behind (a stalled machine): restart the schedule, no burst
                next_tick, delay_s = time.monotonic(), 0.0
            self._stop.wait(delay_s)

    def _tick(self) -> None:
        telemetry = self.link.telemetry
        with self._lock:
            path = self._path
            if path is None:
                return
            velocity_ned = self._advance(path, telemetry)
            carrot_ned = path.point_at(self._carrot_s)
            yaw_rad = self._yaw_rad
        self.link.send_position_target_ned(
            carrot_ned, yaw_rad=yaw_rad, velocity_ned=velocity_ned if self.velocity_feedforward else None)

    def _advance(self, path: Polyline, telemetry: Telemetry) -> np.ndarray:
        """Move the carrot for the vehicle time since the last tick; returns its velocity."""
        now_s = telemetry.vehicle_time_s
        dt_s = 0.0
        if self._last_vehicle_time_s is not None and np.isfinite(now_s):
            dt_s = max(0.0, now_s - self._last_vehicle_time_s)  # a vehicle reboot must not rewind
        if np.isfinite(now_s):
            self._last_vehicle_time_s = now_s
        position_ned = telemetry.position_ned
        if np.all(np.isfinite(position_ned)):
            self._position_ned = np.array(position_ned)
            self._vehicle_s = path.project(position_ned, self._vehicle_s - _BACKTRACK_WINDOW_M,
                                           self._carrot_s + self.lead_m)
        previous_s = self._carrot_s
        self._carrot_s = min(previous_s + self._speed_mps * dt_s, self._vehicle_s + self.lead_m, path.length_m)
        if dt_s <= 0 or self._carrot_s <= previous_s:
            return np.zeros(3)
        carrot_speed_mps = min(self._speed_mps, (self._carrot_s - previous_s) / dt_s)
        return path.direction_at(self._carrot_s) * carrot_speed_mps
