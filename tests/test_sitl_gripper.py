"""Built-in SITL gripper: DO_GRIPPER acks, STATUSTEXT and servo 8, and GRIP_ENABLE read at boot only."""
from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_client import start_sitl, wait_sim

GRAB, RELEASE = mavlink.GRIPPER_ACTION_GRAB, mavlink.GRIPPER_ACTION_RELEASE


def servo8(client) -> int:
    return client.wait_message("SERVO_OUTPUT_RAW", since=client.count()).servo8_raw


def test_grab_and_release_move_servo8_and_report_like_arducopter():
    sitl, client = start_sitl(speedup=20.0)
    try:
        assert servo8(client) == 1500
        since = client.count()
        assert client.command(mavlink.MAV_CMD_DO_GRIPPER, 1, GRAB) == mavlink.MAV_RESULT_ACCEPTED
        client.wait_for(lambda: "Gripper load grabbed" in [t for _, t in client.statustexts(since)], 2.0, "grabbed")
        gripper_texts = [t for _, t in client.statustexts(since) if t.startswith("Gripper")]
        assert gripper_texts == ["Gripper load grabbing", "Gripper load grabbed"]
        assert servo8(client) == 1900 and sitl.state.gripper == "grabbed"
        since = client.count()
        assert client.command(mavlink.MAV_CMD_DO_GRIPPER, 1, RELEASE) == mavlink.MAV_RESULT_ACCEPTED
        client.wait_for(lambda: "Gripper load released" in [t for _, t in client.statustexts(since)], 2.0, "released")
        assert servo8(client) == 1100 and sitl.state.servo8_pwm == 1100
    finally:
        client.close()
        sitl.stop()


def test_gripper_disabled_at_boot_fails_until_a_reboot():
    sitl, client = start_sitl(speedup=20.0, params={"GRIP_ENABLE": 0})
    try:
        client.wait_message("HEARTBEAT")
        assert client.command(mavlink.MAV_CMD_DO_GRIPPER, 1, GRAB) == mavlink.MAV_RESULT_FAILED
        assert client.set_param("GRIP_ENABLE", 1) == 1          # accepted ...
        assert client.command(mavlink.MAV_CMD_DO_GRIPPER, 1, GRAB) == mavlink.MAV_RESULT_FAILED   # ... inert
        assert servo8(client) == 1500
        assert client.command(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1) == mavlink.MAV_RESULT_ACCEPTED
        wait_sim(sitl, lambda s: s.sim_time_s < 1.0, 60.0, "rebooted")
        assert client.command(mavlink.MAV_CMD_DO_GRIPPER, 1, GRAB) == mavlink.MAV_RESULT_ACCEPTED
    finally:
        client.close()
        sitl.stop()
