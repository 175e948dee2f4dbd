"""The telemetry cache: what the vehicle last said about itself.

Heartbeat ages and :meth:`TelemetryCache.wait_until` timeouts run on the cache's ``clock``: the
wall clock on a real vehicle, the simulated clock in a lockstep dry run (where a loaded host
stretches a simulated second over several wall seconds, and a link is lost when *simulated*
seconds pass without a heartbeat, as it would be on the vehicle).

Only the link's reader thread writes it (:meth:`TelemetryCache.handle`); everyone else reads
immutable :class:`Telemetry` snapshots or waits for a condition on them. The cache locks onto the
first HEARTBEAT that comes from an autopilot and ignores every other system (ground stations,
other companions, our own echoes).
"""
from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np

from flight.clock import ClockRate
from flight.connection import mavlink
from flight.modes import is_armed, mode_name

_STATUSTEXT_KEEP = 100
_STATUSTEXT_CHUNK_LEN = 50  # a STATUSTEXT chunk shorter than this ends its text
_UNKNOWN_MV = 0xFFFF
WALL_CAP_FACTOR = 20.0

# Flags ArduPilot's EKF must report before it can fly a position target (GUIDED's own check is
# "has a horizontal position, absolute or relative"), and flags that mean the estimate is not
# usable. Before "EKF3 IMU0 is using GPS" ArduCopter reports 167 (constant-position mode);
# after it, 831.
_EKF_REQUIRED = mavlink.EKF_ATTITUDE | mavlink.EKF_VELOCITY_HORIZ
_EKF_HORIZONTAL = mavlink.EKF_POS_HORIZ_ABS | mavlink.EKF_POS_HORIZ_REL
_EKF_VERTICAL = mavlink.EKF_POS_VERT_ABS | mavlink.EKF_POS_VERT_AGL
_EKF_BAD = mavlink.EKF_CONST_POS_MODE | mavlink.EKF_UNINITIALIZED | mavlink.EKF_GPS_GLITCHING

_NOT_AUTOPILOTS = {mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_TYPE_GIMBAL,
                   mavlink.MAV_TYPE_CAMERA, mavlink.MAV_TYPE_ADSB}


def ekf_position_ok(flags: int) -> bool:
    """True when EKF_STATUS_REPORT ``flags`` say horizontal and vertical position are usable."""
    return (flags & _EKF_REQUIRED == _EKF_REQUIRED and bool(flags & _EKF_HORIZONTAL)
            and bool(flags & _EKF_VERTICAL) and not flags & _EKF_BAD)


def is_autopilot_heartbeat(msg) -> bool:
    """A HEARTBEAT from a flight controller, not from a GCS, companion or peripheral."""
    return (msg.get_type() == "HEARTBEAT" and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID
            and msg.type not in _NOT_AUTOPILOTS)


def _frozen(values) -> np.ndarray:
    array = np.array(values, dtype=float)
    array.flags.writeable = False
    return array


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


@dataclass(frozen=True)
class Telemetry:
    """One consistent snapshot of the cache. NaN (or ``None`` for home) until first reported."""

    position_ned: np.ndarray          # m, LOCAL_POSITION_NED (EKF origin)
    velocity_ned: np.ndarray          # m/s
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    battery_voltage_v: float
    battery_remaining_pct: float      # NaN when the autopilot does not estimate it
    mode: str                         # ArduCopter mode name, '' before the first HEARTBEAT
    custom_mode: int
    armed: bool
    home_ned: np.ndarray | None       # HOME_POSITION x, y, z (local NED, m)
    heartbeat_age_s: float            # seconds since the last vehicle HEARTBEAT (inf: none yet)
    message_age_s: float              # seconds since anything came from the vehicle (inf: nothing yet)
    heartbeat_count: int
    vehicle_time_s: float             # time_boot_ms / 1000 of the latest message that had it
    vehicle_clock_rate: float         # vehicle seconds per wall second (SITL speed-up), >= 1
    ekf_flags: int
    position_ok: bool                 # EKF flags usable and LOCAL_POSITION_NED arriving


class TelemetryCache:
    """Folds vehicle messages into the current state; thread-safe."""

    def __init__(self, clock: Callable[[], float] = time.monotonic, *, vehicle_clock: bool = False) -> None:
        self._clock = clock
        # ``clock`` is the vehicle's own (simulated): a heartbeat is stamped with the vehicle time
        # of the messages around it, not with when this thread got round to reading it.
        self._vehicle_clock = vehicle_clock
        self._changed = threading.Condition()
        self.vehicle_ids: tuple[int, int] | None = None   # (system, component) of the autopilot
        self._position_ned = _frozen([math.nan] * 3)
        self._velocity_ned = _frozen([math.nan] * 3)
        self._attitude_rad = (math.nan, math.nan, math.nan)
        self._battery_voltage_v = math.nan
        self._battery_remaining_pct = math.nan
        self._custom_mode = -1
        self._base_mode = 0
        self._home_ned: np.ndarray | None = None
        self._heartbeat_monotonic_s: float | None = None
        self._message_s: float | None = None            # the last message from the vehicle
        self._heartbeat_count = 0
        self._vehicle_time_s = math.nan
        self._clock_rate = ClockRate()
        self._ekf_flags = 0
        self._local_position_seen = False
        self._statustexts: deque[tuple[int, float, int, str]] = deque(maxlen=_STATUSTEXT_KEEP)
        self._statustext_seq = 0
        self._statustext_chunks: dict[int, list[str]] = {}

    # --- writer side (reader thread only) -------------------------------------------------------

    def handle(self, msg, now_monotonic_s: float | None = None) -> bool:
        """Fold one received message in; returns whether it came from the vehicle.

        ``now_monotonic_s`` stands for both clocks (the wall's and the cache's) when given."""
        wall_s = time.monotonic() if now_monotonic_s is None else now_monotonic_s
        now = self._clock() if now_monotonic_s is None else now_monotonic_s
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        with self._changed:
            if self.vehicle_ids is None:
                if not is_autopilot_heartbeat(msg):
                    return False
                self.vehicle_ids = source
            if msg.get_type() == "STATUSTEXT" and source[0] == self.vehicle_ids[0]:
                self._add_statustext(msg)  # any component of the vehicle may explain itself
            elif source != self.vehicle_ids:
                return False
            time_boot_ms = getattr(msg, "time_boot_ms", None)
            if time_boot_ms:
                self._vehicle_time_s = time_boot_ms / 1000.0
                self._clock_rate.add(wall_s, self._vehicle_time_s)
            self._message_s = self._stamp(now)
            handler = self._HANDLERS.get(msg.get_type())
            if handler is not None:
                handler(self, msg, now)
            self._changed.notify_all()
        return True

    def _on_heartbeat(self, msg, now: float) -> None:
        self._custom_mode = msg.custom_mode
        self._base_mode = msg.base_mode
        self._heartbeat_monotonic_s = self._stamp(now)
        self._heartbeat_count += 1

    def _stamp(self, now: float) -> float:
        """When a message came, on the cache's clock."""
        if self._vehicle_clock and math.isfinite(self._vehicle_time_s):
            return self._vehicle_time_s
        return now

    def _on_local_position(self, msg, now: float) -> None:
        if not _finite(msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz):
            return  # a corrupt estimate must not replace the last good one
        self._position_ned = _frozen([msg.x, msg.y, msg.z])
        self._velocity_ned = _frozen([msg.vx, msg.vy, msg.vz])
        self._local_position_seen = True

    def _on_attitude(self, msg, now: float) -> None:
        if not _finite(msg.roll, msg.pitch, msg.yaw):
            return
        self._attitude_rad = (msg.roll, msg.pitch, msg.yaw)

    def _on_sys_status(self, msg, now: float) -> None:
        self._set_battery(msg.voltage_battery, msg.battery_remaining)

    def _on_battery_status(self, msg, now: float) -> None:
        if msg.id == 0:
            self._set_battery(msg.voltages[0], msg.battery_remaining)

    def _set_battery(self, voltage_mv: int, remaining_pct: int) -> None:
        if voltage_mv != _UNKNOWN_MV:
            self._battery_voltage_v = voltage_mv / 1000.0
        self._battery_remaining_pct = math.nan if remaining_pct < 0 else float(remaining_pct)

    def _on_home_position(self, msg, now: float) -> None:
        if not _finite(msg.x, msg.y, msg.z):
            return
        self._home_ned = _frozen([msg.x, msg.y, msg.z])

    def _on_ekf_status(self, msg, now: float) -> None:
        self._ekf_flags = msg.flags

    def _add_statustext(self, msg) -> None:
        text = msg.text
        chunk_id = getattr(msg, "id", 0)
        if chunk_id:  # MAVLink 2 splits long texts into 50-character chunks sharing an id
            chunks = self._statustext_chunks.setdefault(chunk_id, [])
            chunks.append(text)
            if len(text) >= _STATUSTEXT_CHUNK_LEN:
                return
            text = "".join(self._statustext_chunks.pop(chunk_id))
        self._statustext_seq += 1
        self._statustexts.append((self._statustext_seq, self._vehicle_time_s, msg.severity, text))

    _HANDLERS: dict[str, Callable] = {
        "HEARTBEAT": _on_heartbeat,
        "LOCAL_POSITION_NED": _on_local_position,
        "ATTITUDE": _on_attitude,
        "SYS_STATUS": _on_sys_status,
        "BATTERY_STATUS": _on_battery_status,
        "HOME_POSITION": _on_home_position,
        "EKF_STATUS_REPORT": _on_ekf_status,
    }

    # --- reader side ----------------------------------------------------------------------------

    def snapshot(self) -> Telemetry:
        with self._changed:
            return self._snapshot_locked()

    def _snapshot_locked(self) -> Telemetry:
        last_hb = self._heartbeat_monotonic_s
        now = self._clock()
        return Telemetry(
            position_ned=self._position_ned,
            velocity_ned=self._velocity_ned,
            roll_rad=self._attitude_rad[0], pitch_rad=self._attitude_rad[1], yaw_rad=self._attitude_rad[2],
            battery_voltage_v=self._battery_voltage_v,
            battery_remaining_pct=self._battery_remaining_pct,
            mode=mode_name(self._custom_mode) if self._heartbeat_count else "",
            custom_mode=self._custom_mode,
            armed=is_armed(self._base_mode),
            home_ned=self._home_ned,
            heartbeat_age_s=math.inf if last_hb is None else now - last_hb,
            message_age_s=math.inf if self._message_s is None else now - self._message_s,
            heartbeat_count=self._heartbeat_count,
            vehicle_time_s=self._vehicle_time_s,
            vehicle_clock_rate=self._clock_rate.rate(time.monotonic()),
            ekf_flags=self._ekf_flags,
            position_ok=self._local_position_seen and ekf_position_ok(self._ekf_flags),
        )

    def wait_until(self, predicate: Callable[[Telemetry], bool], timeout_s: float, *,
                   on_clock: bool = False) -> Telemetry | None:
        """Block until ``predicate(snapshot)`` holds (returns that snapshot) or ``timeout_s`` passes.

        ``timeout_s`` is wall seconds, or (``on_clock``) seconds of the cache's clock, for waits
        on what the vehicle does in its own time (a mode shown by the next heartbeat, a climb);
        those still give up after ``WALL_CAP_FACTOR`` times as many wall seconds, should that
        clock stop."""
        wall_deadline = time.monotonic() + (timeout_s * WALL_CAP_FACTOR if on_clock else timeout_s)
        clock_deadline = self._clock() + timeout_s if on_clock else math.inf
        with self._changed:
            while True:
                snapshot = self._snapshot_locked()
                if predicate(snapshot):
                    return snapshot
                remaining = wall_deadline - time.monotonic()
                if remaining <= 0 or self._clock() >= clock_deadline:
                    return None
                # Wake at least every 0.1 s: predicates on heartbeat_age_s change without messages.
                self._changed.wait(min(remaining, 0.1 if not on_clock else 0.01))

    @property
    def statustext_seq(self) -> int:
        """Sequence number of the latest STATUSTEXT line (0: none yet)."""
        with self._changed:
            return self._statustext_seq

    def wait_statustext(self, after_seq: int, timeout_s: float) -> bool:
        """Block until a STATUSTEXT line newer than ``after_seq`` arrives; ``False`` on timeout."""
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while self._statustext_seq <= after_seq:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self._changed.wait(remaining)
            return True

    def statustexts(self, after_seq: int = 0) -> list[tuple[float, int, str]]:
        """Recent STATUSTEXT lines as (vehicle_time_s, severity, text), those after ``after_seq``."""
        with self._changed:
            return [(t, sev, text) for seq, t, sev, text in self._statustexts if seq > after_seq]
