"""VehicleLink against a scripted autopilot on loopback UDP: acks, refusals with their reasons,
timeouts with retries, mode and arm confirmation by HEARTBEAT, parameters, link loss."""
from __future__ import annotations

import threading
import time

import pytest

from mavlink_peer import ARMED, COPTER_GUIDED, MavlinkPeer, mavlink
from flight.errors import CommandRejected, CommandTimeout, LinkError, LinkLost
from flight.link import VehicleLink


@pytest.fixture
def peer():
    peer = MavlinkPeer("udp")
    peer.start_heartbeat()
    yield peer
    peer.close()


def _connect(peer: MavlinkPeer, **options) -> VehicleLink:
    link = VehicleLink(peer.url, **options)
    link.connect(timeout_s=5.0, request_streams=False)
    return link


def _accept_all(peer: MavlinkPeer):
    """A vehicle that accepts every command and shows mode and arming in its HEARTBEAT."""
    def on_command(msg):
        if msg.command == mavlink.MAV_CMD_DO_SET_MODE:
            peer.custom_mode = int(msg.param2)
        elif msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            peer.base_mode = peer.base_mode | ARMED if msg.param1 == 1 else peer.base_mode & ~ARMED
        peer.ack(msg.command, mavlink.MAV_RESULT_ACCEPTED, msg)
    peer.on("COMMAND_LONG", on_command)


def test_connect_introduces_us_as_onboard_controller(peer):
    link = _connect(peer)
    try:
        assert link.vehicle_ids == (1, 1)
        assert peer.wait_for(lambda: peer.received("HEARTBEAT"), 3.0)
        heartbeat = peer.received("HEARTBEAT")[0]
        assert heartbeat.type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER
        assert heartbeat.autopilot == mavlink.MAV_AUTOPILOT_INVALID
        assert (heartbeat.get_srcSystem(), heartbeat.get_srcComponent()) == (1, mavlink.MAV_COMP_ID_ONBOARD_COMPUTER)
        assert heartbeat.get_msgbuf()[0] == mavlink.PROTOCOL_MARKER_V2  # MAVLink 2 on the wire
    finally:
        link.close()


def test_connect_without_autopilot_heartbeat_raises_link_error():
    silent = MavlinkPeer("udp")  # never heartbeats
    try:
        link = VehicleLink(silent.url)
        started = time.monotonic()
        with pytest.raises(LinkError, match="no autopilot HEARTBEAT"):
            link.connect(timeout_s=0.5)
        assert time.monotonic() - started < 2.0
    finally:
        silent.close()


def test_request_streams_asks_for_what_the_cache_reads(peer):
    _accept_all(peer)
    link = VehicleLink(peer.url)
    try:
        link.connect(timeout_s=5.0)
        requested = {int(m.param1): m.param2 for m in peer.received("COMMAND_LONG")
                     if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL}
        assert requested[mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED] == pytest.approx(1e5)  # 10 Hz
        assert {mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT, mavlink.MAVLINK_MSG_ID_HOME_POSITION,
                mavlink.MAVLINK_MSG_ID_ATTITUDE} <= requested.keys()
        assert not peer.received("REQUEST_DATA_STREAM")  # all accepted: no fallback needed
    finally:
        link.close()


def test_request_streams_asks_again_for_a_message_left_unanswered(peer):
    home_requests = []

    def on_command(msg):  # the first request for HOME_POSITION goes unanswered, as on a busy vehicle
        if msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL and int(msg.param1) == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
            home_requests.append(msg)
            if len(home_requests) == 1:
                return
        peer.ack(msg.command, mavlink.MAV_RESULT_ACCEPTED, msg)
    peer.on("COMMAND_LONG", on_command)
    link = VehicleLink(peer.url, ack_timeout_s=0.3)
    try:
        link.connect(timeout_s=5.0)
        assert len(home_requests) == 2
        intervals = [m for m in peer.received("COMMAND_LONG") if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL]
        assert len(intervals) == len({int(m.param1) for m in intervals}) + 1  # only the unanswered one again
        assert not peer.received("REQUEST_DATA_STREAM")
    finally:
        link.close()


def test_refused_arm_carries_result_and_statustext_reason(peer):
    def refuse(msg):
        # ArduPilot's order: the ack, then the reasons as CRITICAL lines a moment later.
        peer.ack(msg.command, mavlink.MAV_RESULT_FAILED, msg)
        threading.Timer(0.05, peer.statustext, (mavlink.MAV_SEVERITY_CRITICAL, "Arm: Need Alt Estimate")).start()
        threading.Timer(0.06, peer.statustext, (mavlink.MAV_SEVERITY_CRITICAL, "Arm: EKF attitude is bad")).start()
    peer.on("COMMAND_LONG", refuse)
    link = _connect(peer)
    try:
        with pytest.raises(CommandRejected) as refused:
            link.arm()
        assert refused.value.result == mavlink.MAV_RESULT_FAILED
        assert refused.value.result_name == "MAV_RESULT_FAILED"
        assert refused.value.command == "MAV_CMD_COMPONENT_ARM_DISARM"
        assert refused.value.reason == "Arm: Need Alt Estimate; Arm: EKF attitude is bad"
    finally:
        link.close()


def test_unanswered_command_times_out_after_its_retries(peer):
    link = _connect(peer, ack_timeout_s=0.2, ack_retries=2)
    try:
        started = time.monotonic()
        with pytest.raises(CommandTimeout) as timed_out:
            link.gripper(grab=True)
        elapsed_s = time.monotonic() - started
        assert timed_out.value.attempts == 3
        assert 0.55 <= elapsed_s <= 1.5
        sent = [m for m in peer.received("COMMAND_LONG") if m.command == mavlink.MAV_CMD_DO_GRIPPER]
        assert [m.confirmation for m in sent] == [0, 1, 2]
        assert all(m.param2 == 1 for m in sent)
    finally:
        link.close()


def test_late_ack_on_a_retry_is_accepted(peer):
    def ack_second_try(msg):
        if msg.confirmation == 1:
            peer.ack(msg.command, mavlink.MAV_RESULT_ACCEPTED, msg)
    peer.on("COMMAND_LONG", ack_second_try)
    link = _connect(peer, ack_timeout_s=0.4, ack_retries=3)
    try:
        link.gripper(grab=False)
        gripper = [m for m in peer.received("COMMAND_LONG") if m.command == mavlink.MAV_CMD_DO_GRIPPER]
        assert len(gripper) == 2 and gripper[-1].param2 == 0
    finally:
        link.close()


def test_set_mode_and_arm_are_confirmed_by_heartbeat(peer):
    _accept_all(peer)
    link = _connect(peer)
    try:
        link.set_mode("GUIDED")
        assert link.telemetry.mode == "GUIDED" and peer.custom_mode == COPTER_GUIDED
        mode_command = [m for m in peer.received("COMMAND_LONG") if m.command == mavlink.MAV_CMD_DO_SET_MODE][0]
        assert (mode_command.param1, mode_command.param2) == (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)
        link.arm()
        assert link.telemetry.armed
        link.takeoff(1.5)
        takeoff = [m for m in peer.received("COMMAND_LONG") if m.command == mavlink.MAV_CMD_NAV_TAKEOFF][0]
        assert takeoff.param7 == pytest.approx(1.5)
        for name, number in (("BRAKE", 17), ("LOITER", 5)):
            link.set_mode(name)
            assert link.telemetry.custom_mode == number
        link.rtl()
        assert link.telemetry.mode == "RTL"
        link.land()
        assert link.telemetry.mode == "LAND"
        link.disarm()
        assert not link.telemetry.armed
    finally:
        link.close()


def test_mode_change_not_shown_by_heartbeat_times_out(peer):
    peer.on("COMMAND_LONG", lambda msg: peer.ack(msg.command, mavlink.MAV_RESULT_ACCEPTED, msg))
    link = _connect(peer, mode_confirm_timeout_s=0.5)
    try:
        with pytest.raises(CommandTimeout, match="HEARTBEAT"):
            link.set_mode("GUIDED")
        with pytest.raises(ValueError, match="unknown ArduCopter mode"):
            link.set_mode("HOVER")
    finally:
        link.close()


def test_params_are_confirmed_by_param_value(peer):
    params = {"RTL_ALT": 1500.0, "FS_GCS_ENABLE": 0.0}
    def reply(name: str):
        peer.send(peer.mav.param_value_encode(name.encode(), params[name], mavlink.MAV_PARAM_TYPE_REAL32,
                                              len(params), 0))
    def on_set(msg):
        if msg.param_id != "FS_GCS_ENABLE" or msg.param_value in (0.0, 1.0):
            params[msg.param_id] = msg.param_value
        reply(msg.param_id)  # a refused value comes back unchanged, as ArduPilot does
    peer.on("PARAM_REQUEST_READ", lambda msg: msg.param_id in params and reply(msg.param_id))
    peer.on("PARAM_SET", on_set)
    link = _connect(peer, ack_timeout_s=0.3, ack_retries=1)
    try:
        assert link.get_param("RTL_ALT") == 1500.0
        assert link.set_param("RTL_ALT", 300) == 300.0
        assert link.get_param("rtl_alt") == 300.0
        with pytest.raises(CommandRejected, match="FS_GCS_ENABLE"):
            link.set_param("FS_GCS_ENABLE", 7)
        with pytest.raises(CommandTimeout) as unknown:
            link.get_param("NO_SUCH_PARAM")
        assert unknown.value.attempts == 2
    finally:
        link.close()


def test_silent_vehicle_is_link_lost_within_timeout(peer):
    lost = threading.Event()
    link = _connect(peer, link_timeout_s=2.0, on_link_lost=lost.set)
    try:
        assert not link.link_lost
        peer.stop_heartbeat()
        stopped = time.monotonic()
        assert lost.wait(3.0)
        elapsed_s = time.monotonic() - stopped
        assert link.link_lost
        assert 1.7 <= elapsed_s <= 2.5
        with pytest.raises(LinkLost):
            link.arm()
        peer.start_heartbeat()
        assert peer.wait_for(lambda: not link.link_lost, 2.0)
    finally:
        link.close()


def test_in_progress_ack_extends_the_wait_without_resending(peer):
    def slow(msg):
        peer.ack(msg.command, mavlink.MAV_RESULT_IN_PROGRESS, msg)
        threading.Timer(1.2, peer.ack, (msg.command, mavlink.MAV_RESULT_ACCEPTED, msg)).start()
    peer.on("COMMAND_LONG", slow)
    link = _connect(peer, ack_timeout_s=1.0, ack_retries=0)
    try:
        link.gripper(grab=True)   # 1.2 s to the final ack, more than the ack timeout
        assert len([m for m in peer.received("COMMAND_LONG") if m.command == mavlink.MAV_CMD_DO_GRIPPER]) == 1
    finally:
        link.close()


def test_long_statustext_chunks_are_joined(peer):
    link = _connect(peer)
    try:
        head, tail = "PreArm: " + "x" * 42, "and the rest"
        for seq, chunk in enumerate((head, tail)):
            peer.send(peer.mav.statustext_encode(mavlink.MAV_SEVERITY_CRITICAL, chunk.encode(), 7, seq))
        assert peer.wait_for(lambda: any(text == head + tail for _, _, text in link.statustexts), 2.0)
    finally:
        link.close()


@pytest.mark.parametrize("url", ["udpin:14550", "tcp:localhost", "serial0", "/dev/ttyACM0,fast"])
def test_malformed_url_is_bad_input(url):
    from common.errors import InputError
    with pytest.raises(InputError, match="connect"):
        VehicleLink(url).connect(timeout_s=0.1)


def test_tcp_link_redials_a_restarted_autopilot():
    first = MavlinkPeer("tcp")
    first.start_heartbeat()
    link = VehicleLink(first.url, link_timeout_s=0.5)
    second = None
    try:
        link.connect(timeout_s=5.0, request_streams=False)
        first.close()                                     # the autopilot goes away ...
        assert first.wait_for(lambda: link.link_lost, 2.0)
        second = MavlinkPeer("tcp", port=first.port)      # ... and comes back on the same port
        second.start_heartbeat()
        assert second.wait_for(lambda: not link.link_lost, 3.0)
        assert second.wait_for(lambda: second.received("HEARTBEAT"), 2.0)   # and hears us again
    finally:
        link.close()
        if second is not None:
            second.close()
