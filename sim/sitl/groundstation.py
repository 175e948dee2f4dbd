"""The ground-station protocols ArduCopter answers beyond commands and setpoints: the mission
protocol (missions, fences and rallies held, uploaded, listed and cleared), guided "go to"
requests (MAV_CMD_DO_REPOSITION, MISSION_ITEM_INT with ``current`` 2), and MAVFTP.

What a client such as MAVProxy, MAVSDK or QGroundControl sends on connecting must get an answer,
or it waits for its own timeout (MAVProxy loses about 11 s on an unanswered MAVFTP open):

- **Missions.** MISSION_COUNT starts an upload: the vehicle asks for each item in turn
  (MISSION_REQUEST_INT) and ends with MISSION_ACK. MISSION_REQUEST_LIST and MISSION_REQUEST_INT
  download what it holds, MISSION_CLEAR_ALL clears it; each of the three mission types is kept
  apart. MISSION_SET_CURRENT is answered with MISSION_CURRENT. The items are held, not flown:
  the executive flies GUIDED, and AUTO is refused (see ``sim.sitl.modes``).
- **Guided go-to.** In GUIDED, DO_REPOSITION (or GUIDED switched to when its flag asks for it)
  and MISSION_ITEM_INT with ``current`` 2 set a position target, as ArduCopter does.
- **MAVFTP.** No file system is served: every request is answered with a NAK (file not found),
  so a client falls back to the parameter protocol at once; session resets are acknowledged.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.sitl import modes
from sim.sitl.geo import latlon_to_ned

if TYPE_CHECKING:
    from sim.sitl.autopilot import SitlAutopilot

# MAVFTP (the FILE_TRANSFER_PROTOCOL payload): opcodes and error codes of the MAVLink FTP spec.
FTP_TERMINATE_SESSION, FTP_RESET_SESSIONS = 1, 2
FTP_ACK, FTP_NAK = 128, 129
FTP_ERROR_FILE_NOT_FOUND = 10
FTP_PAYLOAD_BYTES = 251

GUIDED_GOTO = 2            # MISSION_ITEM_INT.current: a guided-mode destination, not a mission item
_RELATIVE_FRAMES = (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
_ABSOLUTE_FRAMES = (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT)


class GroundStationProtocols:
    def __init__(self, autopilot: "SitlAutopilot") -> None:
        self._ap = autopilot
        self.items: dict[int, list[Any]] = {}        # mission type -> the items held
        self._upload: dict[int, tuple[int, list[Any]]] = {}   # mission type -> (count, received so far)

    # -- the mission protocol ------------------------------------------------------------------
    def mission_count(self, msg: Any) -> None:
        mission_type = getattr(msg, "mission_type", 0)
        if msg.count == 0:
            self.items[mission_type] = []
            self._mission_ack(msg, mavlink.MAV_MISSION_ACCEPTED, mission_type)
            return
        self._upload[mission_type] = (msg.count, [])
        self._request_item(msg, 0, mission_type)

    def mission_item_int(self, msg: Any) -> None:
        mission_type = getattr(msg, "mission_type", 0)
        if msg.current == GUIDED_GOTO and mission_type == mavlink.MAV_MISSION_TYPE_MISSION:
            accepted = self._guided_goto(msg.frame, msg.x / 1e7, msg.y / 1e7, msg.z, change_mode=False)
            self._mission_ack(msg, mavlink.MAV_MISSION_ACCEPTED if accepted else mavlink.MAV_MISSION_ERROR,
                              mission_type)
            return
        upload = self._upload.get(mission_type)
        if upload is None:
            return                        # not uploading: ArduPilot ignores a stray item
        count, received = upload
        if msg.seq != len(received):      # out of order (a lost request): ask again for the next one
            self._request_item(msg, len(received), mission_type)
            return
        received.append(msg)
        if len(received) < count:
            self._request_item(msg, len(received), mission_type)
            return
        del self._upload[mission_type]
        self.items[mission_type] = received
        self._mission_ack(msg, mavlink.MAV_MISSION_ACCEPTED, mission_type)

    def mission_request_list(self, msg: Any) -> None:
        mission_type = getattr(msg, "mission_type", 0)
        self._ap.send(self._ap.mav.mission_count_encode(msg.get_srcSystem(), msg.get_srcComponent(),
                                                        len(self.items.get(mission_type, [])), mission_type))

    def mission_request_int(self, msg: Any) -> None:
        mission_type = getattr(msg, "mission_type", 0)
        items = self.items.get(mission_type, [])
        if not 0 <= msg.seq < len(items):
            self._mission_ack(msg, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)
            return
        item = items[msg.seq]
        self._ap.send(self._ap.mav.mission_item_int_encode(
            msg.get_srcSystem(), msg.get_srcComponent(), item.seq, item.frame, item.command,
            0, item.autocontinue, item.param1, item.param2, item.param3, item.param4,
            item.x, item.y, item.z, mission_type))

    def mission_clear_all(self, msg: Any) -> None:
        mission_type = getattr(msg, "mission_type", 0)
        if mission_type == mavlink.MAV_MISSION_TYPE_ALL:
            self.items.clear()
        else:
            self.items.pop(mission_type, None)
        self._upload.pop(mission_type, None)
        self._mission_ack(msg, mavlink.MAV_MISSION_ACCEPTED, mission_type)

    def mission_set_current(self, msg: Any) -> None:
        count = len(self.items.get(mavlink.MAV_MISSION_TYPE_MISSION, []))
        if 0 <= msg.seq < max(count, 1):
            self._ap.send(self._ap.mav.mission_current_encode(msg.seq))

    def _request_item(self, msg: Any, seq: int, mission_type: int) -> None:
        self._ap.send(self._ap.mav.mission_request_int_encode(msg.get_srcSystem(), msg.get_srcComponent(), seq,
                                                              mission_type))

    def _mission_ack(self, msg: Any, result: int, mission_type: int) -> None:
        self._ap.send(self._ap.mav.mission_ack_encode(msg.get_srcSystem(), msg.get_srcComponent(), result,
                                                      mission_type))

    # -- guided go-to ----------------------------------------------------------------------------
    def do_reposition(self, params: list[float], frame: int) -> int:
        """MAV_CMD_DO_REPOSITION: param2 bit 0 switches to GUIDED; params 5-7 the place."""
        change_mode = bool(int(params[1]) & mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE)
        if not all(math.isfinite(v) for v in params[4:7]):
            return mavlink.MAV_RESULT_DENIED
        vehicle = self._ap.vehicle
        if vehicle.mode != modes.GUIDED and not change_mode:
            return mavlink.MAV_RESULT_DENIED
        return (mavlink.MAV_RESULT_ACCEPTED if self._guided_goto(frame, params[4], params[5], params[6], change_mode)
                else mavlink.MAV_RESULT_FAILED)

    def _guided_goto(self, frame: int, lat_deg: float, lon_deg: float, alt_m: float, change_mode: bool) -> bool:
        vehicle, cfg = self._ap.vehicle, self._ap.config
        if frame in _RELATIVE_FRAMES:
            down_m = vehicle.home_ned[2] - alt_m
        elif frame in _ABSOLUTE_FRAMES:
            down_m = cfg.origin_alt_m - alt_m
        else:
            return False
        if vehicle.mode != modes.GUIDED and not (change_mode and vehicle.set_mode(modes.GUIDED)):
            return False
        if not vehicle.armed or vehicle.land_complete:
            return False
        north_m, east_m = latlon_to_ned(lat_deg, lon_deg, cfg.origin_lat_deg, cfg.origin_lon_deg)
        vehicle.guided.set_target(vehicle, (north_m, east_m, down_m), None, None, None)
        return True

    # -- MAVFTP ----------------------------------------------------------------------------------
    def file_transfer(self, msg: Any) -> None:
        request = bytes(msg.payload)
        seq = int.from_bytes(request[0:2], "little")
        session, opcode = request[2], request[3]
        reply = bytearray(FTP_PAYLOAD_BYTES)
        reply[0:2] = ((seq + 1) & 0xFFFF).to_bytes(2, "little")
        reply[2] = session
        reply[5] = opcode                  # the request this answers
        if opcode in (FTP_TERMINATE_SESSION, FTP_RESET_SESSIONS):
            reply[3] = FTP_ACK
        else:
            reply[3], reply[4], reply[12] = FTP_NAK, 1, FTP_ERROR_FILE_NOT_FOUND
        self._ap.send(self._ap.mav.file_transfer_protocol_encode(0, msg.get_srcSystem(), msg.get_srcComponent(),
                                                                 list(reply)))
