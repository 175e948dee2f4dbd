"""The built-in SITL: a MAVLink 2 ArduCopter on a loopback socket, on its own simulated clock.

One thread runs everything: it reads what the client sent, steps the vehicle at
``physics_rate_hz`` of simulated time, sends the telemetry that falls due and publishes a
ground-truth :class:`VehicleState`. The simulated clock runs ``speedup`` times faster than the
wall clock (it slows down rather than skip if the host cannot keep up); ``time_boot_ms`` in
every message is that clock. With a :class:`~sim.sitl.lockstep.Lockstep` the clock only
runs as far as the client granted (a dry run's executive: see that module), and the grants
keep to the speed-up; a loaded host only makes the flight take longer in wall time.
"""
from __future__ import annotations

import contextlib
import copy
import logging
import math
import threading
import time
from typing import Any, Iterator, Sequence

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from common.errors import InputError
from sim.sitl import modes
from sim.sitl.commands import CommandHandler
from sim.sitl.groundstation import GroundStationProtocols
from sim.sitl.config import SitlConfig
from sim.sitl.faults import SitlFaults
from sim.sitl.inbound import COMPONENT_ID, SYSTEM_ID, InboundHandler
from sim.sitl.lockstep import TIME_EPSILON_S, Lockstep
from sim.sitl.params import ParamStore
from sim.sitl.signing import enable_signing
from sim.sitl.state import VehicleState
from sim.sitl.streams import MESSAGE_IDS, StreamScheduler
from sim.sitl.telemetry import TelemetryBuilder
from sim.sitl.transport import Transport, open_transport
from sim.sitl.vehicle import Vehicle

log = logging.getLogger(__name__)

# Wall time the loop sleeps on the socket between batches (it wakes at once when data arrives).
# Messages carry the simulated time, so batching a few milliseconds costs nothing in accuracy.
LOOP_WAIT_S = 0.005
# In lockstep, wall seconds to wait for packets the client says it has sent before stepping
# without them (they are on loopback: only a broken client makes this wait run out).
LOCKSTEP_READ_WAIT_S = 2.0
# Simulated seconds the lockstep's free-running boot steps at most between looks at the client.
LOCKSTEP_BOOT_STEP_S = 0.1
# Catch up at most this much wall time in one batch: a host stalled for longer makes the
# simulated clock slow down (a consistent clock) rather than jump ahead.
MAX_CATCH_UP_WALL_S = 0.2
SCHEDULE_TICK_S = 0.01       # how often (simulated) the telemetry scheduler is consulted
STATUSTEXT_KEEP = 200


class _PacketWriter:
    """File-like sink for pymavlink: applies the outgoing fault hooks, then the transport."""

    def __init__(self, autopilot: "SitlAutopilot") -> None:
        self._ap = autopilot

    def write(self, data: bytes) -> None:
        transport = self._ap._transport
        if transport is None or self._ap.faults.drops_outgoing(self._ap.sim_time_s):
            return
        transport.send(bytes(data))
        self._ap.packets_sent += 1


class SitlAutopilot:
    """ArduCopter-like autopilot on ``listen`` (``tcpin:``/``udpin:``/``udpout:`` URL; port 0 = free port).

    ``world_home`` (local NED, metres) is where the vehicle boots; it overrides ``config.home_ned``.
    """

    def __init__(self, listen: str = "tcpin:127.0.0.1:5760", speedup: float = 1.0,
                 config: SitlConfig | None = None,
                 world_home: Sequence[float] | np.ndarray | None = None,
                 faults: SitlFaults | None = None, signing_key: bytes | None = None,
                 lockstep: Lockstep | None = None) -> None:
        if not (speedup > 0 and math.isfinite(speedup)):
            raise InputError(f"speedup must be a positive number, got {speedup}", field="speedup")
        self.config = copy.deepcopy(config) if config is not None else SitlConfig()
        if world_home is not None:
            self.config.home_ned = tuple(float(x) for x in world_home)   # type: ignore[assignment]
        self.listen = listen
        self.speedup = float(speedup)
        self.faults = faults if faults is not None else SitlFaults(seed=self.config.seed)
        try:
            self.params = ParamStore(self.config.params)
        except KeyError as error:
            raise InputError(str(error.args[0]), field="params") from None
        self.statustexts: list[tuple[float, int, str]] = []
        self.lockstep = lockstep
        self.packets_sent = 0        # handed to the transport (what fault injection let through)
        self.packets_received = 0    # parsed from the client (before fault injection drops any)
        self._transport: Transport | None = None
        self.mav = mavlink.MAVLink(_PacketWriter(self), srcSystem=SYSTEM_ID, srcComponent=COMPONENT_ID)
        self.mav.robust_parsing = True
        if signing_key is not None:
            enable_signing(self.mav, signing_key)
        self.commands = CommandHandler(self)
        self.groundstation = GroundStationProtocols(self)
        self._inbound = InboundHandler(self)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._reboot_requested = False
        self._lockstep_read_since: float | None = None
        self._lockstep_stepping = False
        self._deferred_texts: list[Any] | None = None
        self._boot()

    def _boot(self) -> None:
        self.vehicle = Vehicle(self.config, self.params, self._statustext, self.faults)
        self.telemetry = TelemetryBuilder(self.mav, self.vehicle, self.config)
        self.streams = StreamScheduler(self.config.stream_rate_hz)
        self._home_version_sent = -1
        self.publish_state()

    # -- public API ----------------------------------------------------------------------------
    def start(self) -> "SitlAutopilot":
        """Open the socket (raises InputError on a bad or busy URL) and start the simulation thread."""
        if self._thread is not None:
            return self
        self._transport = open_transport(self.listen)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="sitl-autopilot", daemon=True)
        self._thread.start()
        log.info("built-in SITL listening; connect to %s (speedup %g)", self.connect_url, self.speedup)
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self._transport is not None:
            self._transport.close()
            self._transport = None

    def __enter__(self) -> "SitlAutopilot":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    @property
    def connect_url(self) -> str:
        if self._transport is None:
            raise RuntimeError("SITL not started")
        return self._transport.connect_url

    @property
    def sim_time_s(self) -> float:
        return self.vehicle.now_s

    @property
    def state(self) -> VehicleState:
        return self._state

    # -- hooks used by the command handler ----------------------------------------------------
    def set_message_interval(self, message_id: int, interval_us: float) -> bool:
        name = MESSAGE_IDS.get(message_id)
        if name is None:
            return False
        self.streams.set_message_interval(name, interval_us)
        return True

    def message_interval_us(self, message_id: int) -> int | None:
        """MESSAGE_INTERVAL's answer: the period in µs, -1 when not streamed; None: unknown id."""
        name = MESSAGE_IDS.get(message_id)
        if name is None:
            return None
        period_s = self.streams.period_s(name)
        return -1 if period_s is None else int(round(period_s * 1e6))

    def send_message_by_id(self, message_id: int) -> bool:
        if message_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self.send(self.telemetry.autopilot_version())
            return True
        name = MESSAGE_IDS.get(message_id)
        msg = self.telemetry.build(name) if name else None
        if msg is None:
            return False
        self.send(msg)
        return True

    def request_reboot(self) -> None:
        self._reboot_requested = True

    # -- the loop --------------------------------------------------------------------------------
    def _run(self) -> None:
        dt = 1.0 / self.config.physics_rate_hz
        wall0, sim0 = time.monotonic(), self.vehicle.now_s
        next_check_s = 0.0
        while not self._stop.is_set():
            self._read_incoming()
            if self._reboot_requested:
                self._reboot_requested = False
                self._boot()
                wall0, sim0, next_check_s = time.monotonic(), 0.0, 0.0
            target_s = sim0 + (time.monotonic() - wall0) * self.speedup
            max_batch_s = max(0.5, MAX_CATCH_UP_WALL_S * self.speedup)
            if target_s - self.vehicle.now_s > max_batch_s:
                target_s = self.vehicle.now_s + max_batch_s
                wall0, sim0 = time.monotonic(), target_s
            limit_s = self._lockstep_limit_s()
            if (limit_s is not None and not self._lockstep_stepping
                    and limit_s > self.lockstep.hold_at_s + TIME_EPSILON_S):
                # The first grant: restart the telemetry streams here, so their phase does not
                # depend on when (in the free-running boot) the client's rate requests arrived.
                self._lockstep_stepping = True
                self.streams.restart()
            if limit_s is not None and self._lockstep_stepping:
                # in lockstep the grant paces the clock: step all of it at once, so what the
                # client sends lands between grants, at a simulated time the grant decides
                target_s = limit_s + TIME_EPSILON_S
            elif limit_s is not None:   # the boot, up to the hold: at the speed-up, in small
                # steps the client keeps up with (a stalled host must not make it one big jump)
                target_s = min(target_s, limit_s + TIME_EPSILON_S, self.vehicle.now_s + LOCKSTEP_BOOT_STEP_S)
            vehicle = self.vehicle
            while vehicle.now_s + dt <= target_s:
                vehicle.step(dt)
                if vehicle.now_s >= next_check_s:
                    # Telemetry is interleaved with the physics so time_boot_ms stays exact
                    # even when one batch covers many steps.
                    self._send_due()
                    next_check_s = vehicle.now_s + SCHEDULE_TICK_S
            self.publish_state()
            if self.lockstep is not None:
                if limit_s is not None:   # once released, pace the speed-up from here
                    wall0, sim0 = time.monotonic(), vehicle.now_s
                self.lockstep.publish(vehicle.now_s, self.packets_sent)
                self.lockstep.drain()
            if self._transport is not None:
                self._transport.wait(LOOP_WAIT_S, also=() if self.lockstep is None else (self.lockstep,))

    def _lockstep_limit_s(self) -> float | None:
        """How far the clock may run now: ``None`` without lockstep (or once it is released);
        the current time until a client is connected and has been read up to its last grant."""
        lockstep = self.lockstep
        if lockstep is None:
            return None
        limit_s = lockstep.limit_s
        if limit_s is None:
            return None
        if (self._transport is None or not self._transport.connected
                or lockstep.client_behind(self.packets_sent)):
            return self.vehicle.now_s
        if self.packets_received < lockstep.client_packets:
            if self._lockstep_read_since is None:
                self._lockstep_read_since = time.monotonic()
            if time.monotonic() - self._lockstep_read_since < LOCKSTEP_READ_WAIT_S:
                return self.vehicle.now_s
            log.warning("lockstep: %d packets the client sent never arrived; stepping on",
                        lockstep.client_packets - self.packets_received)
            self.packets_received = lockstep.client_packets
        self._lockstep_read_since = None
        return limit_s

    def _send_due(self) -> None:
        now = self.vehicle.now_s
        due = [msg for msg in map(self.telemetry.build, self.streams.due(now)) if msg is not None]
        home_moved = (self.vehicle.home_version != self._home_version_sent
                      and self.vehicle.boot.status.origin_set)
        if home_moved:
            # ArduPilot sends HOME_POSITION and GPS_GLOBAL_ORIGIN when they are (re)set, not streamed.
            self._home_version_sent = self.vehicle.home_version
            due += [self.telemetry.build("GPS_GLOBAL_ORIGIN"), self.telemetry.build("HOME_POSITION")]
        if due:
            self.publish_state()
        for msg in due:
            self.send(msg)

    def send(self, msg: Any) -> None:
        try:
            self.mav.send(msg)
        except Exception:   # a packing error must not kill the autopilot thread
            log.exception("cannot send %s", msg.get_type())

    def _statustext(self, severity: int, text: str) -> None:
        self.statustexts.append((self.vehicle.now_s, severity, text))
        del self.statustexts[:-STATUSTEXT_KEEP]
        msg = self.mav.statustext_encode(severity, text.encode()[:50], 0, 0)
        if self._deferred_texts is not None:
            self._deferred_texts.append(msg)
        else:
            self.send(msg)

    def publish_state(self) -> None:
        """Refresh ``state``.

        Called before telemetry and acks go out, so ``state`` is never older than what a client
        has been told.
        """
        v, body = self.vehicle, self.vehicle.body
        roll, pitch = body.attitude(math.radians(self.params["ANGLE_MAX"] / 100.0))
        self._state = VehicleState(
            sim_time_s=v.now_s, position_ned=np.array([body.n, body.e, body.d]),
            velocity_ned=np.array([body.vn, body.ve, body.vd]),
            estimated_position_ned=np.array(v.est_position()), roll_rad=roll, pitch_rad=pitch,
            yaw_rad=body.yaw, armed=v.armed, mode=modes.mode_name(v.mode), custom_mode=v.mode,
            landed=v.land_complete, position_ok=v.position_ok, home_ned=np.array(v.home_ned),
            battery_voltage_v=v.battery.voltage_v, battery_current_a=v.battery.current_a,
            battery_remaining_pct=v.battery.remaining_pct,
            battery_consumed_mah=v.battery.consumed_mah, gripper=v.gripper.state,
            servo8_pwm=v.gripper.servo8_pwm(), gcs_failsafe=v.gcs_failsafe,
            gcs_heartbeat_age_s=v.gcs_heartbeat_age_s,
            client_connected=self._transport is not None and self._transport.connected,
            contact=v.contact)

    # -- incoming ----------------------------------------------------------------------------------
    def _read_incoming(self) -> None:
        if self._transport is None:
            return
        data = self._transport.recv()
        if not data:
            return
        messages = self.mav.parse_buffer(data) or []
        self.packets_received += len(messages)
        for msg in messages:
            if self.faults.drops_incoming(self.vehicle.now_s):
                continue
            self._inbound.dispatch(msg)

    @contextlib.contextmanager
    def statustexts_held(self) -> Iterator[list[Any]]:
        """Collect the STATUSTEXT produced inside the block instead of sending it.

        ArduPilot answers a command at once and queues the explanations, so the caller sends
        the ACK first and then the held lines (reference: ACK result 4, then "Arm: ...").
        """
        held: list[Any] = []
        self._deferred_texts = held
        try:
            yield held
        finally:
            self._deferred_texts = None
