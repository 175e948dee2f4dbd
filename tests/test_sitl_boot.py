"""Built-in SITL: boot, EKF warm-up, arming checks, modes, commands and parameters over real TCP."""
from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_client import start_sitl, wait_sim

GUIDED, RTL, LAND = mavlink.COPTER_MODE_GUIDED, mavlink.COPTER_MODE_RTL, mavlink.COPTER_MODE_LAND


@pytest.fixture
def sitl_and_client():
    sitl, client = start_sitl(speedup=20.0, ekf_ready_s=10.0)
    yield sitl, client
    client.close()
    sitl.stop()


def test_heartbeat_identifies_an_arducopter_quadrotor(sitl_and_client):
    sitl, client = sitl_and_client
    hb = client.wait_message("HEARTBEAT")
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR and hb.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.custom_mode == 0 and not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.get_msgbuf()[0] == 0xFD   # MAVLink 2 framing


def test_arming_is_refused_until_the_position_estimate_is_ready(sitl_and_client):
    sitl, client = sitl_and_client
    client.wait_message("HEARTBEAT")
    assert client.set_mode(GUIDED) == mavlink.MAV_RESULT_ACCEPTED   # mode changes are fine disarmed
    since = client.count()
    assert client.arm() == mavlink.MAV_RESULT_FAILED
    client.wait_for(lambda: [t for t in client.statustexts(since) if t[1].startswith("Arm: ")], 1.0,
                    "arming refusal text")
    texts = [(sev, text) for sev, text in client.statustexts(since) if text.startswith("Arm: ")]
    assert all(severity == mavlink.MAV_SEVERITY_CRITICAL for severity, _ in texts)
    assert any(text in ("Arm: Need Position Estimate", "Arm: Need Alt Estimate") for _, text in texts)
    assert not client.received("LOCAL_POSITION_NED"), "LOCAL_POSITION_NED only once the estimate is good"

    wait_sim(sitl, lambda s: s.position_ok, 15.0, "position estimate")
    ekf = client.wait_message("EKF_STATUS_REPORT", since=client.count(), timeout_s=2.0)
    assert ekf.flags == 831
    client.wait_message("LOCAL_POSITION_NED", timeout_s=2.0)
    assert client.arm() == mavlink.MAV_RESULT_ACCEPTED
    hb = client.wait_message("HEARTBEAT", since=client.count(), timeout_s=2.0)
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED and hb.custom_mode == GUIDED
    assert "Arming motors" in [t for _, t in client.statustexts()]


def test_boot_statustexts_follow_the_arducopter_sequence(sitl_and_client):
    sitl, client = sitl_and_client
    client.wait_for(lambda: "EKF3 IMU0 is using GPS" in [t for _, t in client.statustexts()], 2.0, "using GPS")
    timeline = {text: t_s for t_s, _, text in sitl.statustexts}   # the SITL's own log, from boot
    # The reference's order and (scaled to ekf_ready_s = 10 s) its times: 9.7, 19.9, 41.5 of 41.5 s.
    assert timeline["GPS 1: detected u-blox"] < timeline["EKF3 IMU0 origin set"] < timeline["EKF3 IMU0 is using GPS"]
    assert abs(timeline["EKF3 IMU0 origin set"] - 19.93 / 41.53 * 10.0) < 0.05
    assert abs(timeline["EKF3 IMU0 is using GPS"] - 10.0) < 0.05


def test_mode_change_is_acked_and_shown_in_the_next_heartbeat(sitl_and_client):
    sitl, client = sitl_and_client
    wait_sim(sitl, lambda s: s.position_ok, 15.0, "position estimate")
    assert client.set_mode(LAND) == mavlink.MAV_RESULT_ACCEPTED
    hb = client.wait_message("HEARTBEAT", since=client.count(), timeout_s=2.0)
    assert hb.custom_mode == LAND and sitl.state.mode == "LAND"
    assert client.set_mode(99) == mavlink.MAV_RESULT_FAILED   # no such mode
    since = client.count()
    assert client.arm() == mavlink.MAV_RESULT_FAILED          # LAND is not an armable mode
    client.wait_for(lambda: ("Arm: Mode not armable" in [t for _, t in client.statustexts(since)]), 1.0,
                    "mode-not-armable text")


def test_unknown_command_is_unsupported_and_forced_rejections_apply(sitl_and_client):
    sitl, client = sitl_and_client
    client.wait_message("HEARTBEAT")
    assert client.command(mavlink.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 1) == mavlink.MAV_RESULT_UNSUPPORTED
    sitl.faults.reject_commands[mavlink.MAV_CMD_DO_SET_MODE] = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert client.set_mode(GUIDED) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert sitl.state.mode == "STABILIZE"


def test_parameters_read_and_write_with_arducopter_names(sitl_and_client):
    sitl, client = sitl_and_client
    client.wait_message("HEARTBEAT")
    since = client.count()
    client.send(client.conn.mav.param_request_read_encode(1, 1, b"WPNAV_SPEED", -1))
    value = client.wait_message("PARAM_VALUE", since=since, where=lambda m: m.param_id == "WPNAV_SPEED")
    assert value.param_value == 1000 and value.param_type == mavlink.MAV_PARAM_TYPE_REAL32
    assert client.set_param("RTL_ALT", 300) == 300
    assert sitl.params["RTL_ALT"] == 300
    since = client.count()
    client.send(client.conn.mav.param_request_list_encode(1, 1))
    client.wait_for(lambda: len(client.received("PARAM_VALUE", since)) >= len(sitl.params), 2.0, "param list")
    names = {m.param_id for m in client.received("PARAM_VALUE", since)}
    assert {"GUID_TIMEOUT", "FS_GCS_ENABLE", "GRIP_ENABLE", "SERVO8_FUNCTION", "BATT_LOW_VOLT",
            "FENCE_ALT_MAX", "LAND_SPEED"} <= names


def test_armed_on_the_ground_without_takeoff_disarms_after_disarm_delay(sitl_and_client):
    sitl, client = sitl_and_client
    wait_sim(sitl, lambda s: s.position_ok, 15.0, "position estimate")
    assert client.set_mode(GUIDED) == mavlink.MAV_RESULT_ACCEPTED
    assert client.arm() == mavlink.MAV_RESULT_ACCEPTED
    armed_s = next(t_s for t_s, _, text in sitl.statustexts if text == "Arming motors")
    wait_sim(sitl, lambda s: not s.armed, 15.0, "auto-disarm")
    disarmed_s = next(t_s for t_s, _, text in sitl.statustexts if text == "Disarming motors")
    assert abs(disarmed_s - armed_s - 10.0) < 0.1   # DISARM_DELAY 10 s
