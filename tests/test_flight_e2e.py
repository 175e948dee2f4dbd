"""The vehicle link (flight/) against the built-in SITL over real loopback TCP, end to end.

The SITL runs 20x faster than real time; speeds and the failsafe are judged on the SITL's
ground truth and simulated clock.
"""
from __future__ import annotations

import time

import numpy as np
import pytest

from flight.errors import CommandRejected
from flight.link import VehicleLink
from flight.setpoints import PathStreamer
from sim.sitl import SitlAutopilot, SitlConfig
from sitl_client import wait_sim

pytestmark = [pytest.mark.e2e, pytest.mark.slow]   # whole flights through the built-in SITL

SPEEDUP = 20.0


@pytest.fixture
def sitl():
    autopilot = SitlAutopilot("tcpin:127.0.0.1:0", speedup=SPEEDUP, config=SitlConfig(ekf_ready_s=2.0)).start()
    yield autopilot
    autopilot.stop()


def _connected(sitl: SitlAutopilot) -> VehicleLink:
    link = VehicleLink(sitl.connect_url)
    link.connect(timeout_s=10.0)
    link.wait_position_estimate(timeout_s=10.0)
    return link


def test_takeoff_fly_grip_and_land_through_the_vehicle_link(sitl):
    link = _connected(sitl)
    try:
        link.set_mode("GUIDED")
        link.arm()
        link.takeoff(1.5)
        hover = wait_sim(sitl, lambda s: abs(s.altitude_m - 1.5) < 0.05 and abs(s.velocity_ned[2]) < 0.02,
                         20.0, "takeoff altitude")
        assert abs(link.wait_telemetry(lambda t: abs(t.position_ned[2] + 1.5) < 0.1, 2.0).position_ned[2] + 1.5) < 0.1
        goal_ned = np.array([5.0, 3.0, -1.5])
        streamer = PathStreamer(link, rate_hz=10.0)
        streamer.fly_path(np.array([hover.position_ned, goal_ned]), 0.3)
        speeds_mps: list[float] = []

        def flown(state) -> bool:
            speeds_mps.append(state.ground_speed_mps)   # ground truth, every poll
            return streamer.progress[0]
        wait_sim(sitl, flown, 60.0, "path flown")
        streamer.stop()
        settled = wait_sim(sitl, lambda s: s.ground_speed_mps < 0.02, 10.0, "settled at the goal")
        assert 0.25 < max(speeds_mps) <= 0.35
        assert np.linalg.norm(settled.position_ned[:2] - goal_ned[:2]) < 0.35
        link.gripper(True)
        wait_sim(sitl, lambda s: s.gripper == "grabbed" and s.servo8_pwm == 1900, 3.0, "grabbed")
        link.gripper(False)
        wait_sim(sitl, lambda s: s.gripper == "released" and s.servo8_pwm == 1100, 3.0, "released")
        link.land()
        landed = wait_sim(sitl, lambda s: not s.armed, 30.0, "landed and disarmed")
        assert landed.altitude_m == 0.0
        assert link.wait_telemetry(lambda t: not t.armed, 2.0) is not None
    finally:
        link.close()


def test_arming_before_the_estimate_fails_with_the_autopilots_reason():
    sitl = SitlAutopilot("tcpin:127.0.0.1:0", speedup=SPEEDUP, config=SitlConfig(ekf_ready_s=42.0)).start()
    link = VehicleLink(sitl.connect_url)
    try:
        link.connect(timeout_s=10.0)
        link.set_mode("GUIDED")
        with pytest.raises(CommandRejected) as refused:
            link.arm()
        assert refused.value.result == 4
        assert "Arm: " in refused.value.reason
        assert not sitl.state.armed
    finally:
        link.close()
        sitl.stop()


def test_stopping_the_companion_heartbeat_triggers_the_gcs_failsafe(sitl):
    link = _connected(sitl)
    try:
        # ArduCopter only counts heartbeats from MAV_GCS_SYSID; the companion is system 1.
        assert link.set_param("MAV_GCS_SYSID", link.source_system) == link.source_system
        link.set_param("FS_GCS_ENABLE", 1)
        timeout_s = link.get_param("FS_GCS_TIMEOUT")
        # Until "its" GCS has been heard, ArduCopter does not run the check at all.
        wait_sim(sitl, lambda s: s.gcs_heartbeat_age_s < 1.5, 20.0, "the companion seen as the GCS")
        link.set_mode("GUIDED")
        link.arm()
        link.takeoff(1.5)
        wait_sim(sitl, lambda s: abs(s.altitude_m - 1.5) < 0.05, 20.0, "takeoff altitude")
        # The link beats at 1 Hz of vehicle time, so the failsafe stays quiet while it runs.
        assert sitl.state.mode == "GUIDED" and not sitl.state.gcs_failsafe
    finally:
        link.close()
    closed_s = sitl.sim_time_s
    state = wait_sim(sitl, lambda s: s.gcs_failsafe, timeout_s + 2.0, "GCS failsafe")
    assert state.mode == "RTL"
    failsafe_s = next(t_s for t_s, _, text in sitl.statustexts if text == "GCS Failsafe")
    assert failsafe_s - closed_s <= timeout_s + 0.1   # one physics step of slack


def test_a_silent_vehicle_raises_link_loss_within_2_5_s(sitl):
    link = _connected(sitl)
    try:
        assert not link.link_lost
        now_s = sitl.sim_time_s
        sitl.faults.blackouts_s.append((now_s, float("inf")))
        silent_wall = time.monotonic()
        while not link.link_lost and time.monotonic() - silent_wall < 3.0:
            time.sleep(0.02)
        assert link.link_lost and time.monotonic() - silent_wall < 2.5
    finally:
        link.close()


def test_a_refused_takeoff_retry_while_climbing_counts_as_the_first_attempt(sitl):
    # A lost ack makes the link resend NAV_TAKEOFF; the vehicle, already leaving the ground,
    # refuses the resend. The link must report the take-off flown, not failed.
    link = _connected(sitl)
    try:
        link.set_mode("GUIDED")
        with pytest.raises(CommandRejected):
            link.takeoff(1.5)                  # disarmed: refused, and nothing climbs
        link.arm()
        link.takeoff(1.5)
        wait_sim(sitl, lambda s: s.altitude_m > 0.3, 20.0, "leaving the ground")
        link.takeoff(1.5)                      # the resend: refused by the vehicle, flown all the same
        wait_sim(sitl, lambda s: abs(s.altitude_m - 1.5) < 0.1, 20.0, "takeoff altitude")
    finally:
        link.close()
