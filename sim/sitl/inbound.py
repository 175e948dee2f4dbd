"""What the SITL does with each MAVLink message a client sends (all but COMMAND_* details).

``InboundHandler.dispatch(msg)`` looks the message's type up in ``InboundHandler.HANDLERS``;
messages without a handler are ignored, as ArduPilot ignores what it does not use. Commands go to :mod:`sim.sitl.commands`.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.sitl import modes
from sim.sitl.geo import latlon_to_ned
from sim.sitl.groundstation import GroundStationProtocols
from sim.sitl.params import ParamEntry

if TYPE_CHECKING:
    from sim.sitl.autopilot import SitlAutopilot

SYSTEM_ID, COMPONENT_ID = 1, 1
_BODY_FRAMES = (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED)
_OFFSET_FRAMES = (mavlink.MAV_FRAME_LOCAL_OFFSET_NED,) + _BODY_FRAMES
_IGNORE_POSITION, _IGNORE_VELOCITY = 0b111, 0b111000
_IGNORE_YAW, _IGNORE_YAW_RATE = 1024, 2048


class InboundHandler:
    def __init__(self, autopilot: "SitlAutopilot") -> None:
        self._ap = autopilot

    def dispatch(self, msg: Any) -> None:
        handler = self.HANDLERS.get(msg.get_type())
        if handler is not None:
            handler(self, msg)

    @staticmethod
    def _for_us(msg: Any) -> bool:
        return (getattr(msg, "target_system", 0) in (0, SYSTEM_ID)
                and getattr(msg, "target_component", 0) in (0, COMPONENT_ID))

    def _ack(self, msg: Any, command: int, result: int) -> None:
        self._ap.send(self._ap.mav.command_ack_encode(command, result, 0, 0, msg.get_srcSystem(),
                                                      msg.get_srcComponent()))

    def _run_command(self, msg: Any, command: int, params: list[float],
                     frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT) -> None:
        with self._ap.statustexts_held() as explanations:
            result = self._ap.commands.handle(command, params, frame)
        self._ap.publish_state()
        self._ack(msg, command, result)
        for text in explanations:
            self._ap.send(text)

    # -- heartbeats and commands ---------------------------------------------------------------
    def _on_heartbeat(self, msg: Any) -> None:
        # ArduCopter's GCS failsafe only counts heartbeats from MAV_GCS_SYSID (255 by default).
        if msg.get_srcSystem() == int(self._ap.params["MAV_GCS_SYSID"]):
            self._ap.vehicle.gcs_heartbeat()

    def _on_command_long(self, msg: Any) -> None:
        if self._for_us(msg):
            self._run_command(msg, msg.command, [msg.param1, msg.param2, msg.param3, msg.param4,
                                                 msg.param5, msg.param6, msg.param7])

    def _on_command_int(self, msg: Any) -> None:
        if self._for_us(msg):
            self._run_command(msg, msg.command, [msg.param1, msg.param2, msg.param3, msg.param4,
                                                 msg.x / 1e7, msg.y / 1e7, msg.z], msg.frame)

    def _on_set_mode(self, msg: Any) -> None:
        if msg.target_system != SYSTEM_ID:
            return
        with self._ap.statustexts_held() as explanations:
            ok = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) and \
                self._ap.vehicle.set_mode(msg.custom_mode)
        self._ap.publish_state()
        # ArduPilot acks SET_MODE with the message id in the command field.
        self._ack(msg, mavlink.MAVLINK_MSG_ID_SET_MODE,
                  mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_FAILED)
        for text in explanations:
            self._ap.send(text)

    # -- GUIDED targets ------------------------------------------------------------------------
    def _on_set_position_target_local_ned(self, msg: Any) -> None:
        frame = msg.coordinate_frame
        if not self._for_us(msg) or frame not in (mavlink.MAV_FRAME_LOCAL_NED,) + _OFFSET_FRAMES:
            return
        vehicle = self._ap.vehicle
        position = (msg.x, msg.y, msg.z)
        velocity = (msg.vx, msg.vy, msg.vz)
        if frame in _BODY_FRAMES:   # forward/right/down: rotate by the heading
            c, s = math.cos(vehicle.yaw()), math.sin(vehicle.yaw())
            position = (msg.x * c - msg.y * s, msg.x * s + msg.y * c, msg.z)
            velocity = (msg.vx * c - msg.vy * s, msg.vx * s + msg.vy * c, msg.vz)
        if frame in _OFFSET_FRAMES:
            here = vehicle.est_position()
            position = (here[0] + position[0], here[1] + position[1], here[2] + position[2])
        self._apply_target(msg.type_mask, position, velocity, msg.yaw, msg.yaw_rate)

    def _on_vision_position_estimate(self, msg: Any) -> None:
        # ArduPilot takes x, y as a position in its local frame (VISO_TYPE 1, MAVLink), measured
        # at usec: here the autopilot's boot time, which the fix was stamped with
        self._ap.vehicle.fuse_external_position(float(msg.x), float(msg.y), at_s=msg.usec / 1e6)

    def _on_set_position_target_global_int(self, msg: Any) -> None:
        if not self._for_us(msg):
            return
        cfg, vehicle = self._ap.config, self._ap.vehicle
        north, east = latlon_to_ned(msg.lat_int / 1e7, msg.lon_int / 1e7, cfg.origin_lat_deg, cfg.origin_lon_deg)
        if msg.coordinate_frame in (mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL):
            down = cfg.origin_alt_m - msg.alt
        elif msg.coordinate_frame in (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                      mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT):
            down = vehicle.home_ned[2] - msg.alt
        else:
            return
        self._apply_target(msg.type_mask, (north, east, down), (msg.vx, msg.vy, msg.vz), msg.yaw, msg.yaw_rate)

    def _apply_target(self, type_mask: int, position: tuple[float, float, float],
                      velocity: tuple[float, float, float], yaw: float, yaw_rate: float) -> None:
        vehicle = self._ap.vehicle
        if vehicle.mode != modes.GUIDED:
            return   # ArduCopter ignores setpoints outside GUIDED
        use_position = not type_mask & _IGNORE_POSITION
        use_velocity = not type_mask & _IGNORE_VELOCITY
        if not use_position and not use_velocity:
            return   # acceleration-only targets are not simulated
        vehicle.guided.set_target(vehicle, position if use_position else None,
                                  velocity if use_velocity else None,
                                  None if type_mask & _IGNORE_YAW else yaw,
                                  None if type_mask & _IGNORE_YAW_RATE else yaw_rate)

    # -- parameters ------------------------------------------------------------------------------
    def _on_param_request_list(self, msg: Any) -> None:
        if self._for_us(msg):
            for entry in self._ap.params:
                self._send_param(entry)

    def _on_param_request_read(self, msg: Any) -> None:
        if not self._for_us(msg):
            return
        params = self._ap.params
        if msg.param_index >= 0:
            entry = params.entry_at(msg.param_index)
        else:
            entry = params.entry(msg.param_id) if msg.param_id in params else None
        if entry is not None:
            self._send_param(entry)

    def _on_param_set(self, msg: Any) -> None:
        params, name = self._ap.params, msg.param_id
        if not self._for_us(msg) or name not in params or not math.isfinite(msg.param_value):
            return   # ArduPilot ignores unknown names
        params.set(name, msg.param_value)
        if name == "BATT_CAPACITY":
            self._ap.vehicle.battery.capacity_mah = params[name]
        self._send_param(params.entry(name))

    def _send_param(self, entry: ParamEntry) -> None:
        self._ap.send(self._ap.mav.param_value_encode(entry.name.encode(), entry.value, entry.param_type,
                                                      len(self._ap.params), entry.index))

    # -- link housekeeping -------------------------------------------------------------------------
    def _on_request_data_stream(self, msg: Any) -> None:
        if self._for_us(msg):
            self._ap.streams.set_stream_rate(msg.req_stream_id, msg.req_message_rate if msg.start_stop else 0)

    def _on_timesync(self, msg: Any) -> None:
        if msg.tc1 == 0:
            self._ap.send(self._ap.mav.timesync_encode(int(self._ap.vehicle.now_s * 1e9), msg.ts1))

    # -- missions, guided go-to and MAVFTP (sim.sitl.groundstation) --------------------------------
    def _on_mission(self, msg: Any) -> None:
        if self._for_us(msg):
            self._MISSION_MESSAGES[msg.get_type()](self._ap.groundstation, msg)

    def _on_file_transfer(self, msg: Any) -> None:
        if msg.target_system in (0, SYSTEM_ID):
            self._ap.groundstation.file_transfer(msg)

    _MISSION_MESSAGES: dict[str, Callable[[GroundStationProtocols, Any], None]] = {
        "MISSION_COUNT": GroundStationProtocols.mission_count,
        "MISSION_ITEM_INT": GroundStationProtocols.mission_item_int,
        "MISSION_REQUEST_LIST": GroundStationProtocols.mission_request_list,
        "MISSION_REQUEST_INT": GroundStationProtocols.mission_request_int,
        "MISSION_CLEAR_ALL": GroundStationProtocols.mission_clear_all,
        "MISSION_SET_CURRENT": GroundStationProtocols.mission_set_current,
    }

    # what each message type a client sends is handled by (the rest are ignored)
    HANDLERS: dict[str, Callable[["InboundHandler", Any], None]] = {
        "HEARTBEAT": _on_heartbeat,
        "COMMAND_LONG": _on_command_long,
        "COMMAND_INT": _on_command_int,
        "SET_MODE": _on_set_mode,
        "SET_POSITION_TARGET_LOCAL_NED": _on_set_position_target_local_ned,
        "SET_POSITION_TARGET_GLOBAL_INT": _on_set_position_target_global_int,
        "VISION_POSITION_ESTIMATE": _on_vision_position_estimate,
        "PARAM_REQUEST_LIST": _on_param_request_list,
        "PARAM_REQUEST_READ": _on_param_request_read,
        "PARAM_SET": _on_param_set,
        "REQUEST_DATA_STREAM": _on_request_data_stream,
        "TIMESYNC": _on_timesync,
        **dict.fromkeys(_MISSION_MESSAGES, _on_mission),
        "FILE_TRANSFER_PROTOCOL": _on_file_transfer,
    }
