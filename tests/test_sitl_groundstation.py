"""The built-in SITL answers what ground stations send on connecting and when they plan: the
mission protocol, guided go-to requests and MAVFTP, over a real loopback socket."""
from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.sitl.geo import ned_to_latlon
from sim.sitl.groundstation import FTP_ERROR_FILE_NOT_FOUND, FTP_NAK
from sitl_client import hover, start_sitl, wait_sim

SPEEDUP = 20.0


@pytest.fixture
def sitl_and_client():
    sitl, client = start_sitl(speedup=SPEEDUP, ekf_ready_s=1.0)
    yield sitl, client
    client.close()
    sitl.stop()


def _latlon_e7(sitl, north_m: float, east_m: float) -> tuple[int, int]:
    lat, lon = ned_to_latlon(north_m, east_m, sitl.config.origin_lat_deg, sitl.config.origin_lon_deg)
    return int(round(lat * 1e7)), int(round(lon * 1e7))


def _item(client, seq: int, lat_e7: int, lon_e7: int, mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION):
    return client.conn.mav.mission_item_int_encode(1, 1, seq, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                   mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
                                                   lat_e7, lon_e7, 2.0, mission_type)


def test_a_mission_is_uploaded_item_by_item_downloaded_and_cleared(sitl_and_client):
    sitl, client = sitl_and_client
    points = [_latlon_e7(sitl, n, e) for n, e in ((2.0, 0.0), (2.0, 3.0), (0.0, 3.0))]
    since = client.count()
    client.send(client.conn.mav.mission_count_encode(1, 1, len(points), mavlink.MAV_MISSION_TYPE_MISSION))
    for seq, (lat, lon) in enumerate(points):
        request = client.wait_message("MISSION_REQUEST_INT", 2.0, since, lambda m, s=seq: m.seq == s)
        assert request.mission_type == mavlink.MAV_MISSION_TYPE_MISSION
        client.send(_item(client, seq, lat, lon))
    ack = client.wait_message("MISSION_ACK", 2.0, since)
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED

    since = client.count()
    client.send(client.conn.mav.mission_request_list_encode(1, 1, mavlink.MAV_MISSION_TYPE_MISSION))
    assert client.wait_message("MISSION_COUNT", 2.0, since).count == 3
    client.send(client.conn.mav.mission_request_int_encode(1, 1, 1, mavlink.MAV_MISSION_TYPE_MISSION))
    item = client.wait_message("MISSION_ITEM_INT", 2.0, since)
    assert (item.seq, item.x, item.y) == (1, *points[1])
    # a fence is held apart from the mission
    client.send(client.conn.mav.mission_request_list_encode(1, 1, mavlink.MAV_MISSION_TYPE_FENCE))
    assert client.wait_message("MISSION_COUNT", 2.0, since, lambda m: m.mission_type == 1).count == 0

    since = client.count()
    client.send(client.conn.mav.mission_clear_all_encode(1, 1, mavlink.MAV_MISSION_TYPE_MISSION))
    assert client.wait_message("MISSION_ACK", 2.0, since).type == mavlink.MAV_MISSION_ACCEPTED
    client.send(client.conn.mav.mission_request_list_encode(1, 1, mavlink.MAV_MISSION_TYPE_MISSION))
    assert client.wait_message("MISSION_COUNT", 2.0, since).count == 0


def test_do_reposition_and_a_guided_mission_item_fly_the_vehicle_there(sitl_and_client):
    sitl, client = sitl_and_client
    hover(sitl, client, 1.5)
    lat, lon = _latlon_e7(sitl, 3.0, 1.0)
    since = client.count()
    client.send(client.conn.mav.command_int_encode(1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                   mavlink.MAV_CMD_DO_REPOSITION, 0, 0, -1, 0, 0, float("nan"),
                                                   lat, lon, 2.0))
    ack = client.wait_message("COMMAND_ACK", 2.0, since, lambda m: m.command == mavlink.MAV_CMD_DO_REPOSITION)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    wait_sim(sitl, lambda s: np.linalg.norm(s.position_ned - [3.0, 1.0, -2.0]) < 0.1, 30.0, "repositioned")

    lat, lon = _latlon_e7(sitl, 0.0, -1.0)
    since = client.count()
    goto = client.conn.mav.mission_item_int_encode(1, 1, 0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                   mavlink.MAV_CMD_NAV_WAYPOINT, 2, 1, 0, 0, 0, 0, lat, lon, 1.5,
                                                   mavlink.MAV_MISSION_TYPE_MISSION)
    client.send(goto)
    assert client.wait_message("MISSION_ACK", 2.0, since).type == mavlink.MAV_MISSION_ACCEPTED
    wait_sim(sitl, lambda s: np.linalg.norm(s.position_ned - [0.0, -1.0, -1.5]) < 0.1, 30.0, "guided goto")


def test_do_reposition_outside_guided_without_the_mode_flag_is_denied(sitl_and_client):
    sitl, client = sitl_and_client
    wait_sim(sitl, lambda s: s.position_ok, 60.0, "position estimate")
    lat, lon = _latlon_e7(sitl, 3.0, 1.0)
    assert client.command(mavlink.MAV_CMD_DO_REPOSITION, -1, 0, 0, float("nan"), lat / 1e7, lon / 1e7,
                          2.0) == mavlink.MAV_RESULT_DENIED


def test_mavftp_is_answered_with_a_nak_at_once(sitl_and_client):
    sitl, client = sitl_and_client
    request = bytearray(251)
    request[0:2] = (7).to_bytes(2, "little")
    request[3] = 4                                     # OpenFileRO, as MAVProxy opens @PARAM/param.pck
    path = b"@PARAM/param.pck"
    request[4], request[12:12 + len(path)] = len(path), path
    since = client.count()
    client.send(client.conn.mav.file_transfer_protocol_encode(0, 1, 1, list(request)))
    reply = bytes(client.wait_message("FILE_TRANSFER_PROTOCOL", 2.0, since).payload)
    assert int.from_bytes(reply[0:2], "little") == 8
    assert (reply[3], reply[5], reply[12]) == (FTP_NAK, 4, FTP_ERROR_FILE_NOT_FOUND)


def test_extended_sys_state_reports_the_landed_state(sitl_and_client):
    sitl, client = sitl_and_client
    state = client.wait_message("EXTENDED_SYS_STATE", 5.0, client.count())
    assert state.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    hover(sitl, client, 1.5)
    state = client.wait_message("EXTENDED_SYS_STATE", 5.0, client.count())
    assert state.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    assert client.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 245) == mavlink.MAV_RESULT_ACCEPTED


def test_message_intervals_can_be_read_back(sitl_and_client):
    sitl, client = sitl_and_client
    since = client.count()
    assert client.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, 0) == mavlink.MAV_RESULT_ACCEPTED
    assert client.wait_message("MESSAGE_INTERVAL", 2.0, since).interval_us == 1_000_000
    assert client.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 242, 200_000) == mavlink.MAV_RESULT_ACCEPTED
    since = client.count()
    assert client.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, 242) == mavlink.MAV_RESULT_ACCEPTED
    assert client.wait_message("MESSAGE_INTERVAL", 2.0, since).interval_us == 200_000


def test_autopilot_version_names_the_vehicle_and_what_it_holds(sitl_and_client):
    sitl, client = sitl_and_client
    since = client.count()
    assert client.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 148) == mavlink.MAV_RESULT_ACCEPTED
    version = client.wait_message("AUTOPILOT_VERSION", 2.0, since)
    assert version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    assert version.uid != 0 and version.vendor_id != 0


def test_poshold_and_acro_are_modes_a_client_can_switch_to(sitl_and_client):
    sitl, client = sitl_and_client
    for mode in (mavlink.COPTER_MODE_POSHOLD, mavlink.COPTER_MODE_ACRO):
        assert client.set_mode(mode) == mavlink.MAV_RESULT_ACCEPTED
        client.wait_message("HEARTBEAT", 5.0, client.count(), lambda m, mode=mode: m.custom_mode == mode)
