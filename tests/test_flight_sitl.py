"""End to end: VehicleLink and PathStreamer fly the built-in SITL over loopback TCP, faster than
real time, and the SITL's ground truth says the vehicle did what was asked."""
from __future__ import annotations

import time

import numpy as np
import pytest
from pymavlink import mavutil

from flight.errors import CommandRejected
from flight.link import VehicleLink
from flight.setpoints import PathStreamer
from sim.sitl import SitlAutopilot, SitlConfig

SPEEDUP = 10.0


@pytest.fixture
def sitl():
    sitl = SitlAutopilot(listen="tcpin:127.0.0.1:0", speedup=SPEEDUP, config=SitlConfig(ekf_ready_s=10.0))
    sitl.start()
    yield sitl
    sitl.stop()


def _poll(condition, timeout_s: float, record=None) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if record is not None:
            record()
        if condition():
            return True
        time.sleep(0.005)
    return False


@pytest.mark.slow
def test_guided_mission_legs_end_to_end(sitl, tmp_path):
    link = VehicleLink(sitl.connect_url, tlog_path=tmp_path / "telemetry.tlog")
    try:
        link.connect(timeout_s=10.0)
        link.set_mode("GUIDED")
        with pytest.raises(CommandRejected) as too_early:   # the EKF is still warming up
            link.arm()
        assert too_early.value.reason.startswith("Arm: ")
        assert link.wait_position_estimate(timeout_s=10.0).position_ok
        link.arm()
        link.takeoff(1.5)
        assert link.wait_telemetry(lambda t: t.position_ned[2] < -1.4, 10.0) is not None
        assert link.telemetry.home_ned is not None

        # An L-shaped leg at 0.5 m/s: WPNAV_SPEED would fly it at up to 2 m/s.
        streamer = PathStreamer(link)
        path_ned = np.array([[0.0, 0.0, -1.5], [3.0, 0.0, -1.5], [3.0, 2.0, -1.5]])
        speeds_mps: list[float] = []
        started_sim_s = sitl.sim_time_s
        streamer.fly_path(path_ned, speed_mps=0.5)
        assert _poll(lambda: streamer.progress[0], 10.0, lambda: speeds_mps.append(sitl.state.ground_speed_mps))
        assert max(speeds_mps) <= 0.5 * 1.10   # about 1.02 on an idle machine (docs/BENCHMARKS.md)
        assert sitl.sim_time_s - started_sim_s >= 5.0 / 0.5 * 0.95       # 5 m at no more than 0.5 m/s
        assert np.linalg.norm(sitl.state.position_ned - path_ned[-1]) < 0.35

        streamer.stop()                                                   # hold where it is
        held_ned = sitl.state.position_ned.copy()
        until_sim_s = sitl.sim_time_s + 3.0
        assert _poll(lambda: sitl.sim_time_s >= until_sim_s, 5.0)
        assert np.linalg.norm(sitl.state.position_ned - held_ned) < 0.25

        link.gripper(grab=True)
        assert _poll(lambda: sitl.state.gripper == "grabbed", 3.0)
        link.gripper(grab=False)
        assert _poll(lambda: sitl.state.gripper == "released", 3.0)
        assert link.set_param("RTL_ALT", 300) == 300.0
        assert link.get_param("RTL_ALT") == 300.0

        link.land()
        assert link.wait_telemetry(lambda t: not t.armed, 10.0) is not None
        assert sitl.state.landed and not sitl.state.armed
    finally:
        link.close()

    log = mavutil.mavlink_connection(str(tmp_path / "telemetry.tlog"))
    sources = set()
    while (msg := log.recv_match()) is not None:
        sources.add((msg.get_srcSystem(), msg.get_srcComponent(), msg.get_type()))
    assert (1, 1, "LOCAL_POSITION_NED") in sources
    assert (1, 191, "SET_POSITION_TARGET_LOCAL_NED") in sources

