"""Replaying what a real ArduCopter sent into VehicleLink over loopback TCP: the telemetry cache
must read it the way ArduPilot meant it (modes, armed bit, position, home, battery, EKF)."""
from __future__ import annotations

import threading

import numpy as np
import pytest

from conftest import shared_reference
from mavlink_peer import MavlinkPeer, mavlink
from flight.link import VehicleLink


def _reference_messages() -> list:
    from pymavlink import mavutil
    log = mavutil.mavlink_connection(str(shared_reference("guided-session.tlog")))
    messages = []
    while (msg := log.recv_match()) is not None:
        messages.append(msg)
    return messages


@pytest.fixture(scope="module")
def reference():
    return _reference_messages()


class Replay:
    """Sends the vehicle's side of the session in chunks and waits until the link has read them."""

    def __init__(self, peer: MavlinkPeer, link: VehicleLink, messages: list) -> None:
        self.peer, self.link = peer, link
        self.vehicle = [m for m in messages if m.get_srcSystem() == 1]
        self.position = 0
        self.marks = 0

    def index_after(self, predicate) -> int:
        """Index just past the first not-yet-sent vehicle message matching ``predicate``."""
        for i in range(self.position, len(self.vehicle)):
            if predicate(self.vehicle[i]):
                return i + 1
        raise AssertionError("the reference session has no such message")

    def send_until(self, end: int) -> None:
        for msg in self.vehicle[self.position:end]:
            self.peer.send_raw(msg.get_msgbuf())
        self.position = end
        # A marker line from the vehicle: once the link has it, it has read everything before it.
        self.marks += 1
        mark = f"replay mark {self.marks}"
        self.peer.statustext(mavlink.MAV_SEVERITY_DEBUG, mark)
        assert self.peer.wait_for(lambda: any(text == mark for _, _, text in self.link.statustexts), 10.0)


def test_cache_reads_what_arducopter_sent(reference, tmp_path):
    peer = MavlinkPeer("tcp")
    link = VehicleLink(peer.url, tlog_path=tmp_path / "replay.tlog")
    try:
        connecting = threading.Thread(target=link.connect, kwargs={"timeout_s": 10.0, "request_streams": False})
        connecting.start()
        assert peer.wait_connected(10.0)
        # The client's own GCS heartbeat (system 255) comes first: the link must not lock onto it.
        gcs_heartbeat = next(m for m in reference if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 255)
        peer.send_raw(gcs_heartbeat.get_msgbuf())
        replay = Replay(peer, link, reference)
        replay.send_until(replay.index_after(lambda m: m.get_type() == "HEARTBEAT"))
        connecting.join(timeout=10.0)
        assert link.vehicle_ids == (1, 1)

        # Up to the refused arm: GUIDED, disarmed, and the refusal's reasons as CRITICAL lines.
        replay.send_until(replay.index_after(
            lambda m: m.get_type() == "STATUSTEXT" and m.text == "Arm: AHRS: waiting for home"))
        telemetry = link.telemetry
        assert telemetry.mode == "GUIDED" and not telemetry.armed
        assert (mavlink.MAV_SEVERITY_CRITICAL, "Arm: Need Alt Estimate") in [
            (severity, text) for _, severity, text in link.statustexts]
        assert telemetry.battery_voltage_v == pytest.approx(12.6)
        assert telemetry.battery_remaining_pct == pytest.approx(100.0)
        assert telemetry.roll_rad == pytest.approx(0.0, abs=0.01)

        # Origin and home set, still no GPS in the EKF: home known, position not usable.
        replay.send_until(replay.index_after(
            lambda m: m.get_type() == "STATUSTEXT" and m.text == "PreArm: Need Position Estimate"))
        telemetry = link.telemetry
        assert telemetry.home_ned is not None and np.allclose(telemetry.home_ned, [0.0, 0.0, 0.0])
        assert not telemetry.position_ok

        replay.send_until(replay.index_after(
            lambda m: m.get_type() == "STATUSTEXT" and m.text == "EKF3 IMU0 is using GPS"))
        assert not link.telemetry.position_ok   # the EKF's flags say so only a moment later

        first_fix = replay.index_after(lambda m: m.get_type() == "LOCAL_POSITION_NED")
        replay.send_until(replay.index_after(lambda m: m.get_type() == "EKF_STATUS_REPORT"))
        if replay.position < first_fix:
            replay.send_until(first_fix)
        telemetry = link.telemetry
        assert telemetry.position_ok
        assert telemetry.ekf_flags == 831
        assert np.all(np.abs(telemetry.position_ned) < 0.05)
        assert telemetry.vehicle_time_s > 40.0

        # Armed: base_mode gains 128 (89 -> 217).
        replay.send_until(replay.index_after(lambda m: m.get_type() == "HEARTBEAT" and m.base_mode & 128))
        assert link.telemetry.armed and link.telemetry.mode == "GUIDED"

        # The 3.6 m flight to (3, 2, -1.5) shows in the position.
        replay.send_until(replay.index_after(
            lambda m: m.get_type() == "LOCAL_POSITION_NED" and m.x > 2.9 and m.y > 1.9))
        assert link.telemetry.position_ned[2] == pytest.approx(-1.5, abs=0.2)
        assert link.telemetry.velocity_ned[0] < 1.0

        replay.send_until(replay.index_after(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == 6))
        assert link.telemetry.mode == "RTL"
        replay.send_until(replay.index_after(lambda m: m.get_type() == "STATUSTEXT" and m.text == "GCS Failsafe"))
        assert (mavlink.MAV_SEVERITY_WARNING, "GCS Failsafe") in [(sev, text) for _, sev, text in link.statustexts]
        replay.send_until(replay.index_after(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == 9))
        assert link.telemetry.mode == "LAND" and link.telemetry.armed

        # Touch-down and disarm: the armed bit goes again.
        replay.send_until(len(replay.vehicle))
        telemetry = link.telemetry
        assert telemetry.mode == "LAND" and not telemetry.armed
        assert telemetry.position_ned[2] == pytest.approx(0.0, abs=0.1)
        assert "Disarming motors" in [text for _, _, text in link.statustexts]
        assert not link.link_lost
    finally:
        link.close()
        peer.close()
