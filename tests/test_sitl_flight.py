"""Built-in SITL in flight: takeoff, guided targets and their limits, GUID_TIMEOUT, LAND, RTL."""
from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_client import hover, start_sitl, wait_sim

SPEEDUP = 20.0


@pytest.fixture
def flying():
    sitl, client = start_sitl(speedup=SPEEDUP, ekf_ready_s=1.0)
    hover(sitl, client, 1.5)
    yield sitl, client
    client.close()
    sitl.stop()


def track(sitl, until, timeout_sim_s: float, what: str) -> list:
    """Ground-truth states sampled until ``until(state)``."""
    samples = []

    def record(state):
        samples.append(state)
        return until(state)
    wait_sim(sitl, record, timeout_sim_s, what)
    return samples


def test_takeoff_reaches_the_commanded_altitude_and_reports_it(flying):
    sitl, client = flying
    assert abs(sitl.state.altitude_m - 1.5) < 0.1
    lpn = client.wait_message("LOCAL_POSITION_NED", since=client.count())
    assert abs(lpn.z + 1.5) < 0.1
    hb = client.wait_message("HEARTBEAT", since=client.count())
    assert hb.system_status == mavlink.MAV_STATE_ACTIVE
    assert client.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0) == mavlink.MAV_RESULT_FAILED


def test_position_target_is_flown_at_wpnav_speed_not_the_change_speed(flying):
    sitl, client = flying
    # Like ArduCopter (reference session): DO_CHANGE_SPEED is acked but does not limit the flight.
    assert client.command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 0.3, -1) == mavlink.MAV_RESULT_ACCEPTED
    client.position_target(3.0, 2.0, -1.5)
    samples = track(sitl, lambda s: np.linalg.norm(s.position_ned - [3, 2, -1.5]) < 0.05
                    and s.ground_speed_mps < 0.05, 20.0, "target reached")
    peak_mps = max(s.ground_speed_mps for s in samples)
    assert 1.2 < peak_mps < 3.0
    # WPNAV_SPEED does limit it.
    assert client.set_param("WPNAV_SPEED", 50) == 50
    client.position_target(-1.0, 2.0, -1.5)
    samples = track(sitl, lambda s: np.linalg.norm(s.position_ned - [-1, 2, -1.5]) < 0.05, 30.0, "back")
    assert max(s.ground_speed_mps for s in samples) <= 0.52
    # ... and the vehicle faced the destination it was sent to (WP_YAW_BEHAVIOR 2).
    assert abs(abs(sitl.state.yaw_rad) - np.pi) < 0.05


def test_velocity_target_lapses_after_guid_timeout(flying):
    sitl, client = flying
    for _ in range(5):
        client.velocity_target(0.5, 0.0, 0.0)
    last_sent_s = sitl.sim_time_s
    samples = track(sitl, lambda s: s.sim_time_s > last_sent_s + 1.0 and s.ground_speed_mps < 0.02,
                    8.0, "stopped")
    cruising = [s for s in samples if last_sent_s + 1.5 < s.sim_time_s < last_sent_s + 2.8]
    assert cruising and all(s.velocity_ned[0] > 0.42 for s in cruising), "flies on within GUID_TIMEOUT (3 s)"
    stopped = samples[-1]
    assert last_sent_s + 3.0 < stopped.sim_time_s < last_sent_s + 5.5
    held_ned = stopped.position_ned.copy()
    wait_sim(sitl, lambda s: s.sim_time_s > stopped.sim_time_s + 3.0, 5.0, "holding")
    assert np.linalg.norm(sitl.state.position_ned - held_ned) < 0.05


def test_land_descends_at_land_speed_and_disarms_after_touchdown(flying):
    sitl, client = flying
    assert client.set_mode(mavlink.COPTER_MODE_LAND) == mavlink.MAV_RESULT_ACCEPTED
    samples = track(sitl, lambda s: not s.armed, 20.0, "disarmed")
    descending = [s for s in samples if 0.2 < s.altitude_m < 1.0]
    assert descending and all(abs(s.velocity_ned[2] - 0.5) < 0.05 for s in descending)
    # The SITL's own STATUSTEXT log carries exact simulated times.
    texts = {text.split(" at ")[0]: (t_s, text) for t_s, _, text in sitl.statustexts}
    touchdown_s, hit_text = texts["SIM Hit ground"]
    assert abs(float(hit_text.split()[4]) - 0.5) < 0.03
    assert 1.9 < texts["Disarming motors"][0] - touchdown_s < 2.1
    client.wait_for(lambda: "Disarming motors" in [t for _, t in client.statustexts()], 2.0, "disarm text")


def test_rtl_climbs_to_rtl_alt_first_then_returns_home_and_lands(flying):
    sitl, client = flying
    assert client.set_param("RTL_ALT", 500) == 500
    assert client.set_param("RTL_LOIT_TIME", 1000) == 1000
    client.position_target(4.0, 0.0, -1.5)
    wait_sim(sitl, lambda s: abs(s.position_ned[0] - 4.0) < 0.05 and s.ground_speed_mps < 0.05, 20.0, "at (4, 0)")
    assert client.set_mode(mavlink.COPTER_MODE_RTL) == mavlink.MAV_RESULT_ACCEPTED
    samples = track(sitl, lambda s: not s.armed, 60.0, "landed and disarmed")
    climbing = [s for s in samples if s.altitude_m < 4.8 and s.sim_time_s < samples[0].sim_time_s + 5.0]
    assert all(abs(s.position_ned[0] - 4.0) < 0.1 for s in climbing), "climbs before it moves"
    assert 4.9 < max(s.altitude_m for s in samples) < 5.2
    at_home = samples[-1]
    assert np.linalg.norm(at_home.position_ned[:2]) < 0.15 and at_home.altitude_m == 0.0


def test_force_disarm_in_flight_drops_the_vehicle(flying):
    sitl, client = flying
    assert client.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0) == mavlink.MAV_RESULT_FAILED
    assert sitl.state.armed
    assert client.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196) == mavlink.MAV_RESULT_ACCEPTED
    fallen = wait_sim(sitl, lambda s: s.altitude_m == 0.0, 3.0, "on the floor")
    assert not fallen.armed


def test_global_int_and_body_frame_targets_and_command_int(flying):
    sitl, client = flying
    mav = client.conn.mav
    home = client.wait_message("HOME_POSITION")
    # 2 m north of home at 2 m relative altitude, as SET_POSITION_TARGET_GLOBAL_INT.
    lat_e7 = home.latitude + int(round(2.0 / 6378137.0 * 180.0 / np.pi * 1e7))
    client.send(mav.set_position_target_global_int_encode(
        0, 1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0b110111111000, lat_e7, home.longitude, 2.0,
        0, 0, 0, 0, 0, 0, 0, 0))
    wait_sim(sitl, lambda s: np.linalg.norm(s.position_ned - [2.0, 0.0, -2.0]) < 0.05
             and s.ground_speed_mps < 0.02, 20.0, "global target")
    # 1 m forward in the body frame, facing north: 1 m further north.
    client.send(mav.set_position_target_local_ned_encode(
        0, 1, 1, mavlink.MAV_FRAME_BODY_OFFSET_NED, 0b110111111000, 1.0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    wait_sim(sitl, lambda s: abs(s.position_ned[0] - 3.0) < 0.05 and s.ground_speed_mps < 0.02, 20.0,
             "body-frame target")
    # COMMAND_INT carries the same commands; SET_MODE is acked with its message id.
    since = client.count()
    client.send(mav.command_int_encode(1, 1, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_CONDITION_YAW,
                                       0, 0, 90, 0, 0, 0, 0, 0, 0))
    ack = client.wait_message("COMMAND_ACK", since=since, where=lambda m: m.command == mavlink.MAV_CMD_CONDITION_YAW)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    wait_sim(sitl, lambda s: abs(s.yaw_rad - np.pi / 2) < 0.02, 5.0, "facing east")
    since = client.count()
    client.send(mav.set_mode_encode(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mavlink.COPTER_MODE_BRAKE))
    ack = client.wait_message("COMMAND_ACK", since=since, where=lambda m: m.command == mavlink.MAVLINK_MSG_ID_SET_MODE)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED and sitl.state.mode == "BRAKE"
