"""The built-in SITL: a MAVLink 2 ArduCopter on a loopback socket, on its own simulated clock.

One thread runs everything: it reads what the client sent, steps the vehicle at
``physics_rate_hz`` of simulated time, sends the telemetry that falls due and publishes a
ground-truth :class:`VehicleState`. The simulated clock runs ``speedup`` times faster than the
wall clock (it slows down rather than skip if the host cannot keep up); ``time_boot_ms`` in
every message is that clock.
"""
from __future__ import annotations

import copy
import logging
import math
import threading
import time
from typing import Any, Sequence

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from common.errors import InputError
from sim.sitl import modes
from sim.sitl.commands import CommandHandler
from sim.sitl.config import SitlConfig
from sim.sitl.faults import SitlFaults
from sim.sitl.geo import latlon_to_ned
from sim.sitl.params import ParamStore
from sim.sitl.state import VehicleState
from sim.sitl.streams import MESSAGE_IDS, StreamScheduler
from sim.sitl.telemetry import TelemetryBuilder
from sim.sitl.transport import Transport, open_transport
from sim.sitl.vehicle import Vehicle

log = logging.getLogger(__name__)

SYSTEM_ID, COMPONENT_ID = 1, 1
# Wall time the loop sleeps on the socket between batches (it wakes at once when data arrives).
# Messages carry the simulated time, so batching a few milliseconds costs nothing in accuracy.
LOOP_WAIT_S = 0.005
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


class SitlAutopilot:
    """ArduCopter-like autopilot on ``listen`` (``tcpin:``/``udpin:``/``udpout:`` URL; port 0 = free port).

    ``world_home`` (local NED, metres) is where the vehicle boots; it overrides ``config.home_ned``.
    """

    def __init__(self, listen: str = "tcpin:127.0.0.1:5760", speedup: float = 1.0,
                 config: SitlConfig | None = None,
                 world_home: Sequence[float] | np.ndarray | None = None,
                 faults: SitlFaults | None = None) -> None:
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
        self._transport: Transport | None = None
        self._mav = mavlink.MAVLink(_PacketWriter(self), srcSystem=SYSTEM_ID, srcComponent=COMPONENT_ID)
        self._mav.robust_parsing = True
        self._commands = CommandHandler(self)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._reboot_requested = False
        self._deferred_texts: list[Any] | None = None
        self._boot()

    def _boot(self) -> None:
        self.vehicle = Vehicle(self.config, self.params, self._statustext, self.faults)
        self._telemetry = TelemetryBuilder(self._mav, self.vehicle, self.config)
        self._streams = StreamScheduler(self.config.stream_rate_hz)
        self._home_version_sent = -1
        self._publish_state()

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
        self._streams.set_message_interval(name, interval_us)
        return True

    def send_message_by_id(self, message_id: int) -> bool:
        if message_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self._send(self._telemetry.autopilot_version())
            return True
        name = MESSAGE_IDS.get(message_id)
        msg = self._telemetry.build(name) if name else None
        if msg is None:
            return False
        self._send(msg)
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
            vehicle = self.vehicle
            while vehicle.now_s + dt <= target_s:
                vehicle.step(dt)
                if vehicle.now_s >= next_check_s:
                    # Telemetry is interleaved with the physics so time_boot_ms stays exact
                    # even when one batch covers many steps.
                    self._send_due()
                    next_check_s = vehicle.now_s + SCHEDULE_TICK_S
            self._publish_state()
            if self._transport is not None:
                self._transport.wait(LOOP_WAIT_S)

    def _send_due(self) -> None:
        now = self.vehicle.now_s
        for name in self._streams.due(now):
            msg = self._telemetry.build(name)
            if msg is not None:
                self._send(msg)
        if self.vehicle.home_version != self._home_version_sent and self.vehicle.boot.status.origin_set:
            # ArduPilot sends HOME_POSITION and GPS_GLOBAL_ORIGIN when they are (re)set, not streamed.
            self._home_version_sent = self.vehicle.home_version
            for name in ("GPS_GLOBAL_ORIGIN", "HOME_POSITION"):
                self._send(self._telemetry.build(name))

    def _send(self, msg: Any) -> None:
        try:
            self._mav.send(msg)
        except Exception:   # a packing error must not kill the autopilot thread
            log.exception("cannot send %s", msg.get_type())

    def _statustext(self, severity: int, text: str) -> None:
        self.statustexts.append((self.vehicle.now_s, severity, text))
        del self.statustexts[:-STATUSTEXT_KEEP]
        msg = self._mav.statustext_encode(severity, text.encode()[:50], 0, 0)
        if self._deferred_texts is not None:
            self._deferred_texts.append(msg)
        else:
            self._send(msg)

    def _publish_state(self) -> None:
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
            client_connected=self._transport is not None and self._transport.connected)

    # -- incoming ----------------------------------------------------------------------------------
    def _read_incoming(self) -> None:
        if self._transport is None:
            return
        data = self._transport.recv()
        if not data:
            return
        messages = self._mav.parse_buffer(data) or []
        for msg in messages:
            if self.faults.drops_incoming(self.vehicle.now_s):
                continue
            handler = getattr(self, "_on_" + msg.get_type().lower(), None)
            if handler is not None:
                handler(msg)

    def _for_us(self, msg: Any) -> bool:
        return (getattr(msg, "target_system", 0) in (0, SYSTEM_ID)
                and getattr(msg, "target_component", 0) in (0, COMPONENT_ID))

    def _ack(self, msg: Any, command: int, result: int) -> None:
        self._send(self._mav.command_ack_encode(command, result, 0, 0, msg.get_srcSystem(),
                                                msg.get_srcComponent()))

    def _run_command(self, msg: Any, command: int, params: list[float]) -> None:
        # ArduPilot answers at once and queues the explanations: the ACK goes out before the
        # STATUSTEXT lines the command produced (reference: ACK result 4, then "Arm: ...").
        self._deferred_texts = []
        try:
            result = self._commands.handle(command, params)
        finally:
            texts, self._deferred_texts = self._deferred_texts, None
        self._ack(msg, command, result)
        for text in texts:
            self._send(text)

    def _on_heartbeat(self, msg: Any) -> None:
        # ArduCopter's GCS failsafe only counts heartbeats from MAV_GCS_SYSID (255 by default).
        if msg.get_srcSystem() == int(self.params["MAV_GCS_SYSID"]):
            self.vehicle.gcs_heartbeat()

    def _on_command_long(self, msg: Any) -> None:
        if not self._for_us(msg):
            return
        params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]
        self._run_command(msg, msg.command, params)

    def _on_command_int(self, msg: Any) -> None:
        if not self._for_us(msg):
            return
        params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.x / 1e7, msg.y / 1e7, msg.z]
        self._run_command(msg, msg.command, params)

    def _on_set_mode(self, msg: Any) -> None:
        if msg.target_system != SYSTEM_ID:
            return
        ok = (msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) and self.vehicle.set_mode(msg.custom_mode)
        # ArduPilot acks SET_MODE with the message id in the command field.
        self._ack(msg, mavlink.MAVLINK_MSG_ID_SET_MODE,
                  mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_FAILED)

    def _on_set_position_target_local_ned(self, msg: Any) -> None:
        if not self._for_us(msg):
            return
        frame = msg.coordinate_frame
        position = (msg.x, msg.y, msg.z)
        velocity = (msg.vx, msg.vy, msg.vz)
        v = self.vehicle
        if frame in (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED):
            c, s = math.cos(v.yaw()), math.sin(v.yaw())
            position = (msg.x * c - msg.y * s, msg.x * s + msg.y * c, msg.z)
            velocity = (msg.vx * c - msg.vy * s, msg.vx * s + msg.vy * c, msg.vz)
        if frame in (mavlink.MAV_FRAME_LOCAL_OFFSET_NED, mavlink.MAV_FRAME_BODY_NED,
                     mavlink.MAV_FRAME_BODY_OFFSET_NED):
            here = v.est_position()
            position = (here[0] + position[0], here[1] + position[1], here[2] + position[2])
        elif frame != mavlink.MAV_FRAME_LOCAL_NED:
            return
        self._apply_target(msg.type_mask, position, velocity, msg.yaw, msg.yaw_rate)

    def _on_set_position_target_global_int(self, msg: Any) -> None:
        if not self._for_us(msg):
            return
        cfg, v = self.config, self.vehicle
        north, east = latlon_to_ned(msg.lat_int / 1e7, msg.lon_int / 1e7, cfg.origin_lat_deg, cfg.origin_lon_deg)
        if msg.coordinate_frame in (mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL):
            down = cfg.origin_alt_m - msg.alt
        elif msg.coordinate_frame in (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                      mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT):
            down = v.home_ned[2] - msg.alt
        else:
            return
        self._apply_target(msg.type_mask, (north, east, down), (msg.vx, msg.vy, msg.vz), msg.yaw, msg.yaw_rate)

    def _apply_target(self, type_mask: int, position: tuple[float, float, float],
                      velocity: tuple[float, float, float], yaw: float, yaw_rate: float) -> None:
        """GUIDED targets by type_mask (bits: 0-2 position, 3-5 velocity, 10 yaw, 11 yaw rate)."""
        v = self.vehicle
        if v.mode != modes.GUIDED:
            return   # ArduCopter ignores setpoints outside GUIDED
        use_position = not type_mask & 0b111
        use_velocity = not type_mask & 0b111000
        if not use_position and not use_velocity:
            return   # acceleration-only targets are not simulated
        v.guided.set_target(v, position if use_position else None, velocity if use_velocity else None,
                            None if type_mask & 1024 else yaw, None if type_mask & 2048 else yaw_rate)

    def _on_param_request_list(self, msg: Any) -> None:
        if self._for_us(msg):
            for entry in self.params:
                self._send_param(entry)

    def _on_param_request_read(self, msg: Any) -> None:
        if not self._for_us(msg):
            return
        if msg.param_index >= 0:
            entry = self.params.entry_at(msg.param_index)
        else:
            name = msg.param_id
            entry = self.params.entry(name) if name in self.params else None
        if entry is not None:
            self._send_param(entry)

    def _on_param_set(self, msg: Any) -> None:
        name = msg.param_id
        if not self._for_us(msg) or name not in self.params or not math.isfinite(msg.param_value):
            return   # ArduPilot ignores unknown names
        self.params.set(name, msg.param_value)
        if name == "BATT_CAPACITY":
            self.vehicle.battery.capacity_mah = self.params[name]
        self._send_param(self.params.entry(name))

    def _send_param(self, entry: Any) -> None:
        self._send(self._mav.param_value_encode(entry.name.encode(), entry.value, entry.param_type,
                                                len(self.params), entry.index))

    def _on_request_data_stream(self, msg: Any) -> None:
        if self._for_us(msg):
            self._streams.set_stream_rate(msg.req_stream_id, msg.req_message_rate if msg.start_stop else 0)

    def _on_timesync(self, msg: Any) -> None:
        if msg.tc1 == 0:
            self._send(self._mav.timesync_encode(int(self.vehicle.now_s * 1e9), msg.ts1))

    def _on_mission_request_list(self, msg: Any) -> None:
        if self._for_us(msg):   # no mission is held; answering keeps ground stations happy
            self._send(self._mav.mission_count_encode(msg.get_srcSystem(), msg.get_srcComponent(), 0,
                                                      getattr(msg, "mission_type", 0)))
