"""Built-in SITL clock and links: speedup, stream rates on the simulated clock, reconnects, UDP."""
from __future__ import annotations

import socket
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from common.errors import InputError
from sim.sitl import SitlAutopilot, SitlConfig
from sitl_client import SitlClient, start_sitl, wait_sim


def _rate_hz(messages) -> float:
    times_s = [m.time_boot_ms / 1000.0 for m in messages]
    return (len(times_s) - 1) / (times_s[-1] - times_s[0])


@pytest.mark.slow
def test_speedup_20_runs_faster_than_the_wall_clock():
    sitl, client = start_sitl(speedup=20.0, ekf_ready_s=1.0)
    try:
        wall0, sim0 = time.monotonic(), sitl.sim_time_s
        wait_sim(sitl, lambda s: s.sim_time_s >= sim0 + 30.0, 60.0, "30 simulated seconds")
        wall_s = time.monotonic() - wall0
        # a feature check, not a benchmark (bench/sitl_speed.py measures it): a loaded host may
        # slow it, but a speed-up that is not applied at all runs 30 s in 30 s
        assert (sitl.sim_time_s - sim0) / wall_s > 2.0
        # time_boot_ms is the simulated clock.
        att = client.wait_message("ATTITUDE", since=client.count())
        assert abs(att.time_boot_ms / 1000.0 - sitl.sim_time_s) < 1.0
    finally:
        client.close()
        sitl.stop()


def test_streams_run_at_4_hz_of_simulated_time_and_follow_requests():
    sitl, client = start_sitl(speedup=20.0, ekf_ready_s=1.0)
    try:
        wait_sim(sitl, lambda s: s.sim_time_s > 5.0, 10.0, "boot")
        since = client.count()
        wait_sim(sitl, lambda s: s.sim_time_s > 10.0, 10.0, "5 s of telemetry")
        attitudes = client.received("ATTITUDE", since)
        assert 3.5 < _rate_hz(attitudes) < 4.5
        heartbeats = client.received("HEARTBEAT", since)
        assert 0.15 < len(heartbeats) / len(attitudes) < 0.4   # 1 Hz against 4 Hz
        # MAV_CMD_SET_MESSAGE_INTERVAL: ATTITUDE at 20 Hz; REQUEST_DATA_STREAM: POSITION stopped.
        assert client.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 50000) == mavlink.MAV_RESULT_ACCEPTED
        client.send(client.conn.mav.request_data_stream_encode(1, 1, mavlink.MAV_DATA_STREAM_POSITION, 0, 0))
        wait_sim(sitl, lambda s: s.sim_time_s > 12.0, 5.0, "settle")
        since = client.count()
        wait_sim(sitl, lambda s: s.sim_time_s > 17.0, 10.0, "5 s more")
        assert 18.0 < _rate_hz(client.received("ATTITUDE", since)) < 22.0
        assert not client.received("GLOBAL_POSITION_INT", since)
        assert client.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 99999, 1000) == mavlink.MAV_RESULT_FAILED
        since = client.count()
        assert client.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 242) == mavlink.MAV_RESULT_ACCEPTED
        home = client.wait_message("HOME_POSITION", since=since)
        assert (home.x, home.y, home.z) == (0.0, 0.0, 0.0) and abs(home.latitude / 1e7 + 35.363261) < 1e-6
    finally:
        client.close()
        sitl.stop()


def test_a_client_can_reconnect_and_the_vehicle_state_survives():
    sitl, client = start_sitl(speedup=20.0, ekf_ready_s=1.0)
    try:
        wait_sim(sitl, lambda s: s.position_ok, 10.0, "estimate")
        assert client.set_mode(mavlink.COPTER_MODE_GUIDED) == mavlink.MAV_RESULT_ACCEPTED
        client.close()
        client = SitlClient(sitl.connect_url, 20.0)
        hb = client.wait_message("HEARTBEAT", timeout_s=3.0)
        assert hb.custom_mode == mavlink.COPTER_MODE_GUIDED
        assert client.arm() == mavlink.MAV_RESULT_ACCEPTED
    finally:
        client.close()
        sitl.stop()


def test_udpin_listener_answers_the_client_that_speaks_first():
    sitl = SitlAutopilot("udpin:127.0.0.1:0", speedup=20.0, config=SitlConfig(ekf_ready_s=1.0)).start()
    assert sitl.connect_url.startswith("udpout:127.0.0.1:")
    client = SitlClient(sitl.connect_url, 20.0)
    try:
        hb = client.wait_message("HEARTBEAT", timeout_s=3.0)
        assert hb.type == mavlink.MAV_TYPE_QUADROTOR
        assert client.set_mode(mavlink.COPTER_MODE_LAND) == mavlink.MAV_RESULT_ACCEPTED
    finally:
        client.close()
        sitl.stop()


def test_udpout_sends_to_a_listening_client():
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    sitl = SitlAutopilot(f"udpout:127.0.0.1:{port}", speedup=20.0, config=SitlConfig(ekf_ready_s=1.0))
    client = SitlClient(f"udpin:127.0.0.1:{port}", 20.0)
    sitl.start()
    try:
        assert sitl.connect_url == f"udpin:127.0.0.1:{port}"
        assert client.wait_message("HEARTBEAT", timeout_s=3.0).type == mavlink.MAV_TYPE_QUADROTOR
        assert client.set_mode(mavlink.COPTER_MODE_BRAKE) == mavlink.MAV_RESULT_ACCEPTED
    finally:
        client.close()
        sitl.stop()


def test_dropped_packets_and_blackouts_are_simulated():
    sitl, client = start_sitl(speedup=20.0, ekf_ready_s=1.0)
    try:
        wait_sim(sitl, lambda s: s.sim_time_s > 2.0, 5.0, "boot")
        start_s = sitl.sim_time_s + 1.0
        sitl.faults.blackouts_s.append((start_s, start_s + 3.0))
        wait_sim(sitl, lambda s: s.sim_time_s > start_s + 4.0, 10.0, "after the blackout")
        stamped_s = [m.time_boot_ms / 1000.0 for m in client.received("ATTITUDE")]
        assert not [t for t in stamped_s if start_s + 0.01 < t < start_s + 2.99]
        assert [t for t in stamped_s if t > start_s + 3.0], "telemetry resumes"
        sitl.faults.drop_outgoing = 0.5
        lossy_s = sitl.sim_time_s + 0.5
        wait_sim(sitl, lambda s: s.sim_time_s > lossy_s + 6.0, 10.0, "6 s at 50 % loss")
        attitudes = [m for m in client.received("ATTITUDE") if lossy_s <= m.time_boot_ms / 1000.0 < lossy_s + 5.0]
        assert 4 <= len(attitudes) <= 16    # 20 sent, about half lost
    finally:
        client.close()
        sitl.stop()


def test_bad_listen_urls_and_speedups_are_input_errors():
    with pytest.raises(InputError, match="listen"):
        SitlAutopilot("serial:/dev/ttyS0").start()
    with pytest.raises(InputError, match="speedup"):
        SitlAutopilot("tcpin:127.0.0.1:0", speedup=0)
    with pytest.raises(InputError, match="params"):
        SitlAutopilot("tcpin:127.0.0.1:0", config=SitlConfig(params={"NO_SUCH_PARAM": 1}))
