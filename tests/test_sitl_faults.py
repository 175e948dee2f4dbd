"""Built-in SITL fault hooks that act on the vehicle: wind, position drift; and booting at a world's home."""
from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.sitl import SitlAutopilot, SitlConfig
from sitl_client import SitlClient, hover, start_sitl, wait_sim


def test_wind_pushes_the_vehicle_off_a_held_position():
    sitl, client = start_sitl(speedup=20.0, ekf_ready_s=1.0)
    try:
        hover(sitl, client, 1.5)
        held_ned = sitl.state.position_ned.copy()
        sitl.faults.wind_ned_mps = (0.0, 3.0, 0.0)
        pushed = wait_sim(sitl, lambda s: s.position_ned[1] - held_ned[1] > 0.2, 10.0, "pushed east")
        assert pushed.mode == "GUIDED"
        sitl.faults.wind_ned_mps = (0.0, 0.0, 0.0)
        wait_sim(sitl, lambda s: np.linalg.norm(s.position_ned - held_ned) < 0.05, 15.0, "back on target")
    finally:
        client.close()
        sitl.stop()


def test_position_drift_moves_the_truth_while_the_estimate_stays_on_target():
    sitl, client = start_sitl(speedup=20.0, ekf_ready_s=1.0)
    try:
        hover(sitl, client, 1.5)
        start_ned = sitl.state.position_ned.copy()
        sitl.faults.position_drift_ned_mps = (0.1, 0.0, 0.0)
        t0_s = sitl.sim_time_s
        state = wait_sim(sitl, lambda s: s.sim_time_s > t0_s + 10.0, 15.0, "10 s of drift")
        drift_m = (state.estimated_position_ned - state.position_ned)[0]
        assert abs(drift_m - 0.1 * (state.sim_time_s - t0_s)) < 0.05   # 0.1 m/s since it was set
        assert start_ned[0] - state.position_ned[0] > 0.8          # the real vehicle went south
        lpn = client.wait_message("LOCAL_POSITION_NED", since=client.count())
        assert abs(lpn.x - start_ned[0]) < 0.1                    # the autopilot thinks it is still there
        gps = client.wait_message("GPS_RAW_INT", since=client.count())
        home = client.wait_message("HOME_POSITION")
        assert gps.lat < home.latitude                            # GPS sees the truth
    finally:
        client.close()
        sitl.stop()


def test_the_vehicle_boots_at_the_world_home_in_the_world_frame():
    sitl = SitlAutopilot("tcpin:127.0.0.1:0", speedup=20.0, config=SitlConfig(ekf_ready_s=1.0),
                         world_home=(2.0, -3.0, 0.0)).start()
    client = SitlClient(sitl.connect_url, 20.0)
    try:
        assert np.allclose(sitl.state.position_ned, [2.0, -3.0, 0.0])
        wait_sim(sitl, lambda s: s.position_ok, 5.0, "estimate")
        assert client.command(mavlink.MAV_CMD_GET_HOME_POSITION) == mavlink.MAV_RESULT_ACCEPTED
        home = client.wait_message("HOME_POSITION")
        assert (home.x, home.y, home.z) == (2.0, -3.0, 0.0)
        lpn = client.wait_message("LOCAL_POSITION_NED", since=client.count())
        assert abs(lpn.x - 2.0) < 0.01 and abs(lpn.y + 3.0) < 0.01
    finally:
        client.close()
        sitl.stop()
