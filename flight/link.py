"""The vehicle link: one MAVLink 2 connection to an ArduCopter autopilot flown in GUIDED.

It follows ArduPilot's companion-computer conventions, so the same code flies ArduPilot's SITL,
the built-in SITL and a real vehicle: we introduce ourselves with a 1 Hz HEARTBEAT as an
onboard controller (``MAV_TYPE_ONBOARD_CONTROLLER``, ``MAV_AUTOPILOT_INVALID``), lock onto the
first autopilot HEARTBEAT, ask for the messages the telemetry cache needs with
``MAV_CMD_SET_MESSAGE_INTERVAL``, and check every command against its ``COMMAND_ACK``.

Threads: a reader folds every received message into the telemetry cache, hands replies to
whoever waits for them and watches the vehicle heartbeat; a heartbeat thread keeps us visible
(on a simulated clock the link's owner sends the heartbeat instead, on that clock).
Callers never touch the socket.
"""
from __future__ import annotations

import logging
import math
import threading
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from flight import acks
from flight.connection import mavlink, open_connection
from flight.errors import CommandRejected, CommandTimeout, LinkError, LinkLost, VehicleError
from flight.modes import mode_number
from flight.retry import with_retries
from flight.targets import type_mask
from flight.telemetry import Telemetry, TelemetryCache
from flight.tlog import TlogWriter
from flight.world_frame import WorldFrame

__all__ = ["VehicleLink", "Telemetry"]

Vector = Sequence[float] | np.ndarray     # a NED triple, as a list or a numpy array

log = logging.getLogger(__name__)

_FORCE_DISARM_MAGIC = 21196          # ArduPilot's param2 for "disarm even when flying"
_PARAM_ID_MAX_LEN = 16
_READER_IDLE_S = 0.05
# Twice the MAVLink nominal 1 Hz: the autopilot's GCS failsafe (FS_GCS_TIMEOUT, 5 s on
# ArduCopter) counts heartbeats only, and on a lossy radio a 3 s blackout with a lost heartbeat
# or two either side of it would reach it at 1 Hz.
HEARTBEAT_PERIOD_S = 0.5
# How long a refused take-off retry waits for the climb of an earlier attempt (ArduCopter
# spools up for about 3.5 s before it leaves the ground).
TAKEOFF_CLIMB_CONFIRM_S = 5.0
# Messages the cache reads, and how often (Hz) to ask for each; HOME_POSITION changes rarely.
_STREAMED_MESSAGES = {
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: None,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: None,
    mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT: None,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: None,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 1.0,
}


class VehicleLink:
    """A MAVLink connection to one autopilot, with its telemetry and checked commands."""

    def __init__(self, url: str, *, source_system: int = 1,
                 source_component: int = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER,
                 tlog_path: Path | None = None, link_timeout_s: float = 2.0,
                 ack_timeout_s: float = 1.0, ack_retries: int = 3,
                 stream_rate_hz: float = 10.0, mode_confirm_timeout_s: float = 3.0,
                 on_link_lost: Callable[[], None] | None = None, signing_key: bytes | None = None,
                 clock: Callable[[], float] | None = None) -> None:
        self.url = url
        self.signing_key = signing_key
        self.source_system = source_system
        self.source_component = source_component
        self.link_timeout_s = link_timeout_s
        self.ack_timeout_s = ack_timeout_s
        self.ack_retries = ack_retries
        self.stream_rate_hz = stream_rate_hz
        self.mode_confirm_timeout_s = mode_confirm_timeout_s
        self.on_link_lost = on_link_lost
        self._tlog_path = Path(tlog_path) if tlog_path is not None else None
        self._tlog: TlogWriter | None = None
        self._conn: Any = None        # pymavlink's mavfile, untyped
        # The link's clock: heartbeat ages, waits on the vehicle, tlog stamps. A real vehicle's
        # is the wall clock; a lockstep dry run passes the simulated one (flight.telemetry).
        self._clock = clock or time.monotonic
        self._cache = TelemetryCache(self._clock, vehicle_clock=clock is not None)
        self._unix_minus_clock_s = time.time() - self._clock()
        self.packets_sent = 0
        self._received = threading.Condition()
        self.packets_received = 0
        self._router = acks.ReplyRouter()
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._link_lost_reported = False
        self._started_monotonic_s = time.monotonic()
        # Positions above the link are in the mission's world frame; the autopilot's estimate
        # may have drifted off it (flight.world_frame). Zero offset until something measures one.
        self.world = WorldFrame()

    # --- lifecycle ------------------------------------------------------------------------------

    def connect(self, timeout_s: float = 30.0, *, request_streams: bool = True) -> None:
        """Open the link, start the reader and heartbeat threads, wait for the autopilot's
        HEARTBEAT and ask for the telemetry streams. Raises :class:`LinkError` on failure."""
        if self._conn is not None:
            raise LinkError(f"{self.url}: already connected")
        self._conn = open_connection(self.url, source_system=self.source_system,
                                     source_component=self.source_component, timeout_s=timeout_s)
        if self.signing_key is not None:
            # MAVLink 2 signing: everything sent is signed; what the vehicle sends must be too
            self._conn.setup_signing(self.signing_key, sign_outgoing=True)
        if self._tlog_path is not None:
            self._tlog = TlogWriter(self._tlog_path)
        threads = [(self._read_loop, "mavlink-reader")]
        if self._clock is time.monotonic:
            threads.append((self._heartbeat_loop, "mavlink-heartbeat"))
        else:   # the vehicle's clock: its owner calls send_heartbeat once a second of it
            self.send_heartbeat()
        for target, name in threads:
            thread = threading.Thread(target=target, name=name, daemon=True)
            thread.start()
            self._threads.append(thread)
        if self._cache.wait_until(lambda t: t.heartbeat_count > 0, timeout_s) is None:
            self.close()
            raise LinkError(f"{self.url}: no autopilot HEARTBEAT within {timeout_s:.0f} s")
        system, component = self.vehicle_ids
        log.info("vehicle %d/%d on %s", system, component, self.url)
        if request_streams:
            self.request_streams()

    def wait_position_estimate(self, timeout_s: float = 60.0) -> Telemetry:
        """Wait until the EKF reports a usable position and LOCAL_POSITION_NED is arriving."""
        self._require_link()
        telemetry = self._cache.wait_until(lambda t: t.position_ok, timeout_s)
        if telemetry is not None:
            telemetry = self.world.to_world(telemetry)
        if telemetry is None:
            lines = "; ".join(text for _, _, text in self._cache.statustexts()[-3:])
            raise LinkError(f"{self.url}: no position estimate within {timeout_s:.0f} s"
                            + (f" ({lines})" if lines else ""))
        return telemetry

    def close(self) -> None:
        """Stop the threads and close the socket and the tlog; safe to call twice."""
        self._stop.set()
        for thread in self._threads:
            if thread is not threading.current_thread():
                thread.join(timeout=2.0)
        self._threads.clear()
        if self._conn is not None:
            self._conn.close()
        if self._tlog is not None:
            self._tlog.close()

    def __enter__(self) -> VehicleLink:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    # --- state ----------------------------------------------------------------------------------

    @property
    def telemetry(self) -> Telemetry:
        """The latest telemetry, positions in the world frame."""
        return self.world.to_world(self._cache.snapshot())

    def vehicle_time_s(self) -> float:
        """The vehicle's clock (time_boot_ms of its latest message); SITL speed-up shows here."""
        return self._cache.snapshot().vehicle_time_s

    def retrying(self, call: Callable[[], object], *, what: str, budget_s: float,
                 on_retry: Callable[[int, BaseException, float], None] | None = None) -> object:
        """``call()`` (a command of this link's), tried again on a temporary refusal or no answer
        for up to ``budget_s`` of vehicle time (:mod:`flight.retry`)."""
        def wait_s(seconds: float) -> None:
            self._cache.wait_until(lambda t: False, seconds, on_clock=True)

        return with_retries(call, what=what, budget_s=budget_s, clock_s=self._clock, wait_s=wait_s,
                            on_retry=on_retry)

    def wait_telemetry(self, predicate: Callable[[Telemetry], bool], timeout_s: float) -> Telemetry | None:
        """Block until ``predicate(telemetry)`` holds (positions in the world frame); ``None`` after ``timeout_s``."""
        telemetry = self._cache.wait_until(lambda t: predicate(self.world.to_world(t)), timeout_s)
        return None if telemetry is None else self.world.to_world(telemetry)

    @property
    def link_lost(self) -> bool:
        """Nothing from the vehicle for longer than ``link_timeout_s`` (after its first HEARTBEAT):
        its telemetry streams at 10 Hz, so a lost packet or two is not a lost link."""
        telemetry = self._cache.snapshot()
        return telemetry.heartbeat_count > 0 and telemetry.message_age_s > self.link_timeout_s

    @property
    def statustexts(self) -> list[tuple[float, int, str]]:
        """Recent STATUSTEXT lines as (vehicle_time_s, severity, text), oldest first."""
        return self._cache.statustexts()

    @property
    def vehicle_ids(self) -> tuple[int, int]:
        """(system, component) of the autopilot; :class:`LinkError` before it was heard."""
        if self._cache.vehicle_ids is None:
            raise LinkError(f"{self.url}: not connected")
        return self._cache.vehicle_ids

    # --- commands -------------------------------------------------------------------------------

    def command_long(self, command: int, params: Vector = ()) -> object:
        """Send one COMMAND_LONG (up to 7 params) and return its accepted COMMAND_ACK."""
        self._require_link()
        padded = (list(params) + [0.0] * 7)[:7]
        return acks.command_long(self._router, self._send_command_long, self._cache, command, padded,
                                 timeout_s=self.ack_timeout_s, retries=self.ack_retries)

    def set_mode(self, name: str) -> None:
        """Switch to an ArduCopter mode and wait until a HEARTBEAT reports it."""
        number = mode_number(name)
        before = self._cache.snapshot().heartbeat_count
        self.command_long(mavlink.MAV_CMD_DO_SET_MODE,
                          [mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number])
        self._confirm_by_heartbeat(f"MAV_CMD_DO_SET_MODE {name.upper()}", before,
                                   lambda t: t.custom_mode == number)

    def arm(self) -> None:
        """Arm the motors; the vehicle's refusal (``Arm: ...``) comes back in CommandRejected."""
        before = self._cache.snapshot().heartbeat_count
        self.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1])
        self._confirm_by_heartbeat("MAV_CMD_COMPONENT_ARM_DISARM arm", before, lambda t: t.armed)

    def disarm(self, force: bool = False) -> None:
        """Disarm; ``force`` disarms even in flight (the motors stop: the vehicle falls)."""
        before = self._cache.snapshot().heartbeat_count
        self.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
                          [0, _FORCE_DISARM_MAGIC if force else 0])
        self._confirm_by_heartbeat("MAV_CMD_COMPONENT_ARM_DISARM disarm", before, lambda t: not t.armed)

    def takeoff(self, altitude_m: float) -> None:
        """Climb to ``altitude_m`` above home (GUIDED, armed); returns once accepted."""
        try:
            self.command_long(mavlink.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, altitude_m])
        except CommandRejected:
            # When the first attempt's ack is lost, the retry reaches a vehicle that is already
            # taking off, and ArduCopter refuses a take-off once it has left the ground: that
            # refusal means the first attempt is being flown. Any other refusal leaves it landed.
            if self._cache.wait_until(_climbing, TAKEOFF_CLIMB_CONFIRM_S, on_clock=True) is None:
                raise

    def land(self) -> None:
        """LAND: descend at LAND_SPEED where the vehicle is; ArduCopter disarms after touch-down."""
        self.set_mode("LAND")

    def rtl(self) -> None:
        """RTL: ArduCopter first climbs to RTL_ALT (15 m by default: check it against the ceiling)."""
        self.set_mode("RTL")

    def gripper(self, grab: bool) -> None:
        """MAV_CMD_DO_GRIPPER on gripper 1: param 2 is 1 to grab, 0 to release."""
        self.command_long(mavlink.MAV_CMD_DO_GRIPPER, [1, 1 if grab else 0])

    def hold(self) -> None:
        """Hold where the vehicle is now (a GUIDED position target at its current position)."""
        position_ned = self.telemetry.position_ned
        if not np.all(np.isfinite(position_ned)):
            raise VehicleError("cannot hold: no position estimate yet")
        self.send_position_target_ned(position_ned)

    def send_position_target_ned(self, position_ned: Vector, yaw_rad: float | None = None,
                                 velocity_ned: Vector | None = None) -> None:
        """One SET_POSITION_TARGET_LOCAL_NED: a world-frame position (sent in the autopilot's
        frame), with an optional velocity feed-forward."""
        self._send_local_target(self.world.to_autopilot(position_ned), velocity_ned, yaw_rad)

    def send_vision_position(self, position_ned: Vector, covariance_ne: np.ndarray, at_vehicle_time_s: float) -> None:
        """One VISION_POSITION_ESTIMATE: where the companion puts the vehicle at
        ``at_vehicle_time_s`` (the autopilot's boot clock, so that its EKF fuses the fix
        against its state of that moment), in the autopilot's frame, for an EKF that takes
        external navigation (``VISO_TYPE`` 1, ``EK3_SRC1_POSXY`` 6). Roll, pitch and yaw are the
        autopilot's own (the fix is a position only); the covariance's upper triangle carries
        the horizontal variances."""
        if self._cache.vehicle_ids is None:
            raise LinkError(f"{self.url}: not connected")
        x, y, z = (float(v) for v in self.world.to_autopilot(position_ned))
        telemetry = self._cache.snapshot()
        covariance = [math.nan] * 21       # the rest unknown (NaN)
        covariance[0], covariance[1], covariance[6] = (float(covariance_ne[0, 0]), float(covariance_ne[0, 1]),
                                                       float(covariance_ne[1, 1]))
        self._send(self._conn.mav.vision_position_estimate_encode(
            int(at_vehicle_time_s * 1e6), x, y, z, telemetry.roll_rad, telemetry.pitch_rad, telemetry.yaw_rad,
            covariance, 0))

    def get_param(self, name: str) -> float:
        """Read a parameter (PARAM_REQUEST_READ, answered by PARAM_VALUE)."""
        param_id = self._param_id(name)
        reply = self._param_request(f"PARAM_REQUEST_READ {name}", param_id,
                                    lambda mav: mav.param_request_read_encode(*self.vehicle_ids, param_id.encode(), -1))
        return float(reply.param_value)

    def set_param(self, name: str, value: float) -> float:
        """Write a parameter and return the value the vehicle confirms in PARAM_VALUE."""
        param_id = self._param_id(name)
        first_seq = self._cache.statustext_seq
        reply = self._param_request(f"PARAM_SET {name}", param_id, lambda mav: mav.param_set_encode(
            *self.vehicle_ids, param_id.encode(), float(value), mavlink.MAV_PARAM_TYPE_REAL32))
        confirmed = float(reply.param_value)
        if np.float32(confirmed) != np.float32(value):
            # ArduPilot answers a refused write with the unchanged value (and says why in text).
            reason = "; ".join(text for _, _, text in self._cache.statustexts(first_seq))
            raise CommandRejected(f"PARAM_SET {name}", mavlink.MAV_RESULT_DENIED,
                                  acks.result_name(mavlink.MAV_RESULT_DENIED),
                                  reason or f"vehicle kept {name}={confirmed:g}")
        return confirmed

    def request_streams(self, rate_hz: float | None = None) -> None:
        """Ask for each message the cache reads (MAV_CMD_SET_MESSAGE_INTERVAL).

        The requests go out together and share one ack timeout; those left unanswered are sent
        again, up to ``ack_retries`` times (a vehicle still booting, or a loaded machine, answers
        the last of them late). Any that is refused or never answered is logged and covered by
        REQUEST_DATA_STREAM (all streams), which older firmware needs.
        """
        self._require_link()
        rate_hz = self.stream_rate_hz if rate_hz is None else rate_hz
        key = ("COMMAND_ACK", mavlink.MAV_CMD_SET_MESSAGE_INTERVAL)
        unanswered = {message_id: 1e6 / (message_rate_hz or rate_hz)
                      for message_id, message_rate_hz in _STREAMED_MESSAGES.items()}
        all_accepted = True
        for _ in range(1 + max(0, self.ack_retries)):
            waiting = []
            for message_id, interval_us in unanswered.items():
                pending = self._router.expect(key)
                self._send_command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, [message_id, interval_us, 0, 0, 0, 0, 0], 0)
                waiting.append((message_id, pending))
            deadline = time.monotonic() + self.ack_timeout_s
            late = {}
            for message_id, pending in waiting:
                ack = pending.wait(max(0.0, deadline - time.monotonic()))
                if ack is None:
                    self._router.cancel(key, pending)
                    late[message_id] = unanswered[message_id]
                elif ack.result != mavlink.MAV_RESULT_ACCEPTED:
                    all_accepted = False
                    log.warning("SET_MESSAGE_INTERVAL for message %d: %s", message_id, acks.result_name(ack.result))
            unanswered = late
            if not unanswered:
                break
        for message_id in unanswered:
            all_accepted = False
            log.warning("SET_MESSAGE_INTERVAL for message %d: no ack after %d tries", message_id,
                        1 + max(0, self.ack_retries))
        if not all_accepted:
            self._send(self._conn.mav.request_data_stream_encode(
                *self.vehicle_ids, mavlink.MAV_DATA_STREAM_ALL, max(1, round(rate_hz)), 1))

    # --- internals ------------------------------------------------------------------------------

    def _require_link(self) -> None:
        if self._conn is None or self._stop.is_set() or self._cache.vehicle_ids is None:
            raise LinkError(f"{self.url}: not connected")
        if self.link_lost:
            raise LinkLost(f"{self.url}: nothing from the vehicle for "
                           f"{self._cache.snapshot().message_age_s:.1f} s")

    def _confirm_by_heartbeat(self, what: str, heartbeats_before: int,
                              condition: Callable[[Telemetry], bool]) -> None:
        confirmed = self._cache.wait_until(
            lambda t: t.heartbeat_count > heartbeats_before and condition(t), self.mode_confirm_timeout_s,
            on_clock=True)
        if confirmed is None:
            raise CommandTimeout(f"{what} (accepted, not shown by HEARTBEAT)", 1, self.mode_confirm_timeout_s)

    def _param_id(self, name: str) -> str:
        if not name or len(name) > _PARAM_ID_MAX_LEN:
            raise ValueError(f"parameter name {name!r} must be 1 to {_PARAM_ID_MAX_LEN} characters")
        return name.upper()

    def _param_request(self, what: str, param_id: str, encode: Callable[[Any], Any]) -> Any:
        """Send ``encode(mav)`` until a PARAM_VALUE for ``param_id`` answers it."""
        self._require_link()
        return acks.request_reply(self._router, ("PARAM_VALUE", param_id),
                                  lambda attempt: self._send(encode(self._conn.mav)),
                                  what=what, timeout_s=self.ack_timeout_s, retries=self.ack_retries)

    def _send_command_long(self, command: int, params: Vector, confirmation: int) -> None:
        self._send(self._conn.mav.command_long_encode(*self.vehicle_ids, command, confirmation, *params))

    def _send_local_target(self, position_ned: Vector, velocity_ned: Vector | None,
                           yaw_rad: float | None) -> None:
        if self._cache.vehicle_ids is None:
            raise LinkError(f"{self.url}: not connected")
        x, y, z = (float(v) for v in position_ned)
        vx, vy, vz = (float(v) for v in velocity_ned) if velocity_ned is not None else (0.0, 0.0, 0.0)
        mask = type_mask(position=True, velocity=velocity_ned is not None, yaw=yaw_rad is not None)
        self._send(self._conn.mav.set_position_target_local_ned_encode(
            self._time_boot_ms(), *self.vehicle_ids, mavlink.MAV_FRAME_LOCAL_NED, mask,
            x, y, z, vx, vy, vz, 0.0, 0.0, 0.0, float(yaw_rad or 0.0), 0.0))

    def wait_received(self, count: int, timeout_s: float) -> bool:
        """Block until ``count`` packets have come in and been folded into the telemetry (a
        lockstep dry run's executive waits so for all the SITL sent); ``False`` on timeout."""
        deadline = time.monotonic() + timeout_s
        with self._received:
            while self.packets_received < count:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self._received.wait(remaining)
            return True

    def _unix_time_s(self) -> float:
        """The tlog's stamp: Unix time on the link's clock (wall time unless it is simulated)."""
        return self._unix_minus_clock_s + self._clock()

    def _time_boot_ms(self) -> int:
        return int((time.monotonic() - self._started_monotonic_s) * 1000) & 0xFFFFFFFF

    def _send(self, msg) -> None:
        with self._send_lock:  # pymavlink's sequence numbers and the socket are not thread-safe
            self._conn.mav.send(msg)
            self.packets_sent += 1
            if self._tlog is not None:
                self._tlog.write(msg.get_msgbuf(), self._unix_time_s())

    def send_heartbeat(self) -> None:
        """One HEARTBEAT, as an onboard controller: what the autopilot's GCS failsafe listens for."""
        try:
            self._send(self._conn.mav.heartbeat_encode(
                mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE))
        except OSError as error:
            log.warning("heartbeat not sent: %s", error)

    def _heartbeat_loop(self) -> None:
        while not self._stop.is_set():
            self.send_heartbeat()
            # 1 Hz of vehicle time: a SITL at 10x must see the heartbeats its GCS failsafe expects.
            self._stop.wait(HEARTBEAT_PERIOD_S / self._cache.snapshot().vehicle_clock_rate)

    def _read_loop(self) -> None:
        failing = False
        while not self._stop.is_set():
            try:
                msg = self._conn.recv_msg()
                failing = False
            except Exception as error:  # noqa: BLE001 - a dead reader would freeze every wait
                # Closed sockets and refused TCP reconnects land here; keep trying until close(),
                # saying so once per outage rather than five times a second.
                if not failing and not self._stop.is_set():
                    log.warning("%s: receive failed: %s", self.url, error)
                failing = True
                self._watch_heartbeat()
                self._stop.wait(0.2)
                continue
            if msg is None:
                self._conn.select(_READER_IDLE_S)
            else:
                if msg.get_type() != "BAD_DATA":
                    self._on_message(msg)
                with self._received:   # after the message is in the cache: see wait_received
                    self.packets_received += 1
                    self._received.notify_all()
            self._watch_heartbeat()

    def _on_message(self, msg) -> None:
        if self._tlog is not None:
            self._tlog.write(msg.get_msgbuf(), self._unix_time_s())
        if not self._cache.handle(msg):
            return
        kind = msg.get_type()
        if kind == "COMMAND_ACK" and self._addressed_to_us(msg):
            self._router.deliver(("COMMAND_ACK", msg.command), msg)
        elif kind == "PARAM_VALUE":
            self._router.deliver(("PARAM_VALUE", msg.param_id), msg)

    def _addressed_to_us(self, ack) -> bool:
        # Zero targets come from MAVLink 1 acks, which have no target fields.
        return (getattr(ack, "target_system", 0) in (0, self.source_system)
                and getattr(ack, "target_component", 0) in (0, self.source_component))

    def _watch_heartbeat(self) -> None:
        lost = self.link_lost
        if lost and not self._link_lost_reported:
            self._link_lost_reported = True
            log.warning("%s: link lost (nothing from the vehicle for %.1f s)", self.url, self.link_timeout_s)
            if self.on_link_lost is not None:
                try:
                    self.on_link_lost()
                except Exception:  # noqa: BLE001 - the caller's bug must not stop the reader
                    log.exception("on_link_lost callback failed")
        elif not lost and self._link_lost_reported:
            self._link_lost_reported = False
            log.info("%s: link restored", self.url)


def _climbing(telemetry: Telemetry) -> bool:
    """Armed and off the ground: above home by 0.2 m, or rising faster than 0.1 m/s."""
    if not telemetry.armed or telemetry.home_ned is None:
        return False
    height_m = float(telemetry.home_ned[2] - telemetry.position_ned[2])
    return height_m > 0.2 or float(telemetry.velocity_ned[2]) < -0.1
