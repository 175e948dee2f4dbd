"""COMMAND_LONG / COMMAND_INT handling: what ArduCopter does with each MAV_CMD and what it acks.

Every handler returns a MAV_RESULT; unknown commands get MAV_RESULT_UNSUPPORTED (3) as on
ArduCopter. ``SitlFaults.reject_commands`` is consulted first: a listed command is answered with
the forced result and not executed.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.sitl import modes
from sim.sitl.geo import latlon_to_ned

if TYPE_CHECKING:
    from sim.sitl.autopilot import SitlAutopilot
    from sim.sitl.vehicle import Vehicle

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
FAILED = mavlink.MAV_RESULT_FAILED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
FORCE_MAGIC = 21196          # param2 of ARM_DISARM that skips the checks (ArduPilot)


class CommandHandler:
    def __init__(self, autopilot: "SitlAutopilot") -> None:
        self._ap = autopilot
        self._handlers: dict[int, Callable[[list[float]], int]] = {
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            mavlink.MAV_CMD_DO_SET_MODE: self._set_mode,
            mavlink.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            mavlink.MAV_CMD_NAV_LAND: lambda p: self._mode(modes.LAND),
            mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda p: self._mode(modes.RTL),
            mavlink.MAV_CMD_DO_CHANGE_SPEED: self._change_speed,
            mavlink.MAV_CMD_DO_GRIPPER: self._gripper,
            mavlink.MAV_CMD_CONDITION_YAW: self._condition_yaw,
            mavlink.MAV_CMD_DO_SET_HOME: self._set_home,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_message_interval,
            mavlink.MAV_CMD_GET_MESSAGE_INTERVAL: self._get_message_interval,
            mavlink.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            # the older requests, answered as MAV_CMD_REQUEST_MESSAGE for the message they stand for
            mavlink.MAV_CMD_GET_HOME_POSITION:
                lambda p: self._request_message([float(mavlink.MAVLINK_MSG_ID_HOME_POSITION)]),
            mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
                lambda p: self._request_message([float(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)]),
            mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: self._reboot,
            mavlink.MAV_CMD_DO_REPOSITION: lambda p: self._ap.groundstation.do_reposition(p, self._frame),
        }
        self._frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT   # of the command being handled

    def handle(self, command: int, params: list[float],
               frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT) -> int:
        """The MAV_RESULT of ``command``; ``frame`` is COMMAND_INT's (a COMMAND_LONG's place is
        taken as relative to home, as ArduPilot converts it)."""
        self._frame = frame
        forced = self._ap.faults.reject_commands.get(command)
        if forced is not None:
            return forced
        handler = self._handlers.get(command)
        if handler is None:
            return UNSUPPORTED
        return handler(params)

    @property
    def _vehicle(self) -> "Vehicle":
        return self._ap.vehicle

    def _arm_disarm(self, p: list[float]) -> int:
        force = int(p[1]) == FORCE_MAGIC
        if p[0] == 1:
            return ACCEPTED if self._vehicle.arm(force=force) else FAILED
        if p[0] == 0:
            return ACCEPTED if self._vehicle.disarm(force=force) else FAILED
        return FAILED

    def _set_mode(self, p: list[float]) -> int:
        if not int(p[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return UNSUPPORTED
        return self._mode(int(p[1]))

    def _mode(self, custom_mode: int) -> int:
        return ACCEPTED if self._vehicle.set_mode(custom_mode) else FAILED

    def _takeoff(self, p: list[float]) -> int:
        return ACCEPTED if self._vehicle.takeoff(p[6]) else FAILED

    def _change_speed(self, p: list[float]) -> int:
        # Acked like ArduCopter, but GUIDED position targets keep flying at WPNAV_SPEED
        # (reference session: 1.95 m/s after a 0.3 m/s change-speed).
        return ACCEPTED if p[1] > 0 else FAILED

    def _gripper(self, p: list[float]) -> int:
        grab = int(p[1]) == mavlink.GRIPPER_ACTION_GRAB
        return ACCEPTED if self._vehicle.gripper.command(grab, self._vehicle.now_s) else FAILED

    def _condition_yaw(self, p: list[float]) -> int:
        v = self._vehicle
        if v.mode != modes.GUIDED:
            return FAILED
        angle = math.radians(p[0])
        if p[3] == 1:   # relative to the current heading, in the direction of param3
            angle = v.yaw() + (angle if p[2] >= 0 else -angle)
        v.guided.set_yaw(angle)
        return ACCEPTED

    def _set_home(self, p: list[float]) -> int:
        v = self._vehicle
        if p[0] == 1:
            v.set_home(v.est_position())
            return ACCEPTED
        cfg = self._ap.config
        north, east = latlon_to_ned(p[4], p[5], cfg.origin_lat_deg, cfg.origin_lon_deg)
        v.set_home((north, east, cfg.origin_alt_m - p[6]))
        return ACCEPTED

    def _set_message_interval(self, p: list[float]) -> int:
        return ACCEPTED if self._ap.set_message_interval(int(p[0]), p[1]) else FAILED

    def _get_message_interval(self, p: list[float]) -> int:
        interval_us = self._ap.message_interval_us(int(p[0]))
        if interval_us is None:
            return FAILED
        self._ap.send(self._ap.mav.message_interval_encode(int(p[0]), interval_us))
        return ACCEPTED

    def _request_message(self, p: list[float]) -> int:
        return ACCEPTED if self._ap.send_message_by_id(int(p[0])) else FAILED

    def _reboot(self, p: list[float]) -> int:
        if int(p[0]) != 1 or self._vehicle.armed:
            return FAILED
        self._ap.request_reboot()
        return ACCEPTED
