"""A fault plan applied by the built-in SITL, seen through the real vehicle link over loopback
TCP: packet loss, a blackout window, a rejected command, battery sag and a drift window."""
from __future__ import annotations

import time

import numpy as np
import pytest
from pymavlink import mavutil

from common.yamlsource import load_yaml_text
from flight.errors import CommandRejected
from flight.link import VehicleLink
from sim.faults_config import parse_faults
from sim.sitl import SitlAutopilot, SitlConfig

pytestmark = [pytest.mark.e2e, pytest.mark.slow]   # whole flights through the built-in SITL

SPEEDUP = 20.0
PLAN = """\
link: {packet_loss_pct: 10, blackouts_s: [[2.0, 3.0]]}
rejected_commands: [{command: MAV_CMD_DO_GRIPPER, result: MAV_RESULT_TEMPORARILY_REJECTED}]
battery: {sag_v: 0.5, windows_s: [[6.0, 1000.0]]}
position_drift: {rate_ned_mps: [0.5, 0.0, 0.0], windows_s: [[7.0, 9.0]]}
"""


def _wait_sim(sitl: SitlAutopilot, t_s: float) -> None:
    deadline = time.monotonic() + t_s / SPEEDUP + 10.0
    while sitl.sim_time_s < t_s:
        assert time.monotonic() < deadline, f"simulated time did not reach {t_s} s"
        time.sleep(0.005)


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    tlog = tmp_path_factory.mktemp("faults") / "telemetry.tlog"
    plan = parse_faults(load_yaml_text(PLAN, "plan.yaml"), file="plan.yaml", seed=5)
    sitl = SitlAutopilot("tcpin:127.0.0.1:0", speedup=SPEEDUP,
                         config=SitlConfig(ekf_ready_s=1.0, params={"GRIP_ENABLE": 1}),
                         faults=plan.sitl_faults()).start()
    link = VehicleLink(sitl.connect_url, tlog_path=tlog, link_timeout_s=5.0)
    # read before the sag window opens (connecting may take many simulated seconds: lost acks
    # are retried after a wall-clock timeout)
    voltages_v = {"before sag": sitl.state.battery_voltage_v}
    try:
        link.connect(timeout_s=10.0)
        try:
            link.gripper(True)
            rejected = None
        except CommandRejected as error:
            rejected = error
        _wait_sim(sitl, 11.0)
        state = sitl.state
        reported = link.wait_telemetry(lambda t: t.battery_voltage_v < voltages_v["before sag"] - 0.4, timeout_s=5.0)
    finally:
        link.close()      # flushes the tlog
        sitl.stop()
    yield {"tlog": tlog, "rejected": rejected, "voltages_v": voltages_v, "state": state, "reported": reported}


def _vehicle_messages(tlog):
    log = mavutil.mavlink_connection(str(tlog))
    messages = []
    while (msg := log.recv_match()) is not None:
        if msg.get_type() != "BAD_DATA" and msg.get_srcComponent() == 1:
            messages.append(msg)
    log.close()
    return messages


def test_nothing_comes_through_in_the_blackout(flight):
    boot_times_s = [m.time_boot_ms / 1000.0 for m in _vehicle_messages(flight["tlog"]) if hasattr(m, "time_boot_ms")]
    assert any(t < 2.0 for t in boot_times_s) and any(t > 3.0 for t in boot_times_s)
    assert not [t for t in boot_times_s if 2.02 < t < 2.98]


def test_packets_are_lost_at_about_the_rate_asked(flight):
    messages = _vehicle_messages(flight["tlog"])
    pairs = list(zip(messages, messages[1:]))
    # The one pair that spans the blackout is the longest silence: leave it out.
    pairs.remove(max(pairs, key=lambda pair: pair[1]._timestamp - pair[0]._timestamp))
    sent = sum((b.get_seq() - a.get_seq()) % 256 for a, b in pairs)
    loss = 1.0 - len(pairs) / sent
    assert len(pairs) > 300
    assert 0.06 < loss < 0.14


def test_the_rejected_command_reaches_the_link_as_a_rejection(flight):
    rejected = flight["rejected"]
    assert rejected is not None
    assert rejected.command == "MAV_CMD_DO_GRIPPER"
    assert rejected.result_name == "MAV_RESULT_TEMPORARILY_REJECTED"
    assert flight["state"].gripper != "grabbed"


def test_battery_sags_in_its_window(flight):
    before_v = flight["voltages_v"]["before sag"]
    assert before_v > 12.5
    assert flight["state"].battery_voltage_v == pytest.approx(before_v - 0.5, abs=0.05)
    assert flight["reported"] is not None, "the link never saw the sagging voltage"


def test_the_estimate_drifts_only_in_its_window(flight):
    state = flight["state"]
    error_ned = state.estimated_position_ned - state.position_ned
    assert abs(np.linalg.norm(error_ned) - 1.0) < 0.05          # 0.5 m/s for 2 s, then no more
    assert abs(error_ned[0]) == pytest.approx(1.0, abs=0.05)
