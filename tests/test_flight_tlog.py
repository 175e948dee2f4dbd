"""The tlog VehicleLink writes holds both directions and reads back with pymavlink."""
from __future__ import annotations

import time

from pymavlink import mavutil

from mavlink_peer import MavlinkPeer, mavlink
from flight.link import VehicleLink
from flight.tlog import TlogWriter


def test_tlog_has_both_directions_and_reads_back(tmp_path):
    peer = MavlinkPeer("udp")
    peer.start_heartbeat()
    peer.on("COMMAND_LONG", lambda msg: peer.ack(msg.command, mavlink.MAV_RESULT_ACCEPTED, msg))
    path = tmp_path / "flight" / "telemetry.tlog"
    started_s = time.time()
    link = VehicleLink(peer.url, tlog_path=path)
    try:
        link.connect(timeout_s=5.0, request_streams=False)
        peer.statustext(mavlink.MAV_SEVERITY_INFO, "Gripper load grabbing")
        link.gripper(grab=True)
        link.send_position_target_ned([1.0, 2.0, -1.5])
        assert peer.wait_for(lambda: any(t == "Gripper load grabbing" for _, _, t in link.statustexts), 2.0)
    finally:
        link.close()
        peer.close()

    log = mavutil.mavlink_connection(str(path))
    records = []
    while (msg := log.recv_match()) is not None:
        records.append(msg)
    by_source = {(m.get_srcSystem(), m.get_srcComponent(), m.get_type()) for m in records}
    ours = (1, mavlink.MAV_COMP_ID_ONBOARD_COMPUTER)
    assert (1, 1, "HEARTBEAT") in by_source and (1, 1, "COMMAND_ACK") in by_source
    assert (1, 1, "STATUSTEXT") in by_source
    assert {ours + ("HEARTBEAT",), ours + ("COMMAND_LONG",), ours + ("SET_POSITION_TARGET_LOCAL_NED",)} <= by_source
    target = next(m for m in records if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED")
    assert (target.x, target.y, target.z, target.type_mask) == (1.0, 2.0, -1.5, 3576)
    stamps = [m._timestamp for m in records]
    assert started_s - 1 <= stamps[0] and stamps[-1] <= time.time() + 1   # epoch microseconds
    assert stamps == sorted(stamps)


def test_tlog_record_layout(tmp_path):
    writer = TlogWriter(tmp_path / "x.tlog")
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    packet = mavlink.MAVLink_heartbeat_message(2, 3, 81, 4, 3, 3).pack(mav)
    writer.write(packet, time_s=1797186849.5)
    writer.close()
    data = (tmp_path / "x.tlog").read_bytes()
    assert int.from_bytes(data[:8], "big") == 1797186849500000
    assert data[8:] == packet
