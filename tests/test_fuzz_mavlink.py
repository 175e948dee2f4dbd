"""Hostile MAVLink over a real loopback socket: random bytes, truncated and oversized frames,
wrong checksums and well-formed frames with absurd values must not kill the vehicle link's
reader thread nor leave nonsense (NaN, infinities) in its telemetry cache."""
from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from mavlink_peer import MavlinkPeer
from flight.link import VehicleLink

FUZZ = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def pair():
    peer = MavlinkPeer("udp")
    peer.start_heartbeat()
    link = VehicleLink(peer.url, link_timeout_s=5.0)
    link.connect(timeout_s=5.0, request_streams=False)
    yield peer, link
    link.close()
    peer.close()


def _position_frame(peer: MavlinkPeer, north_m: float, east_m: float = 0.0, down_m: float = -1.0) -> bytes:
    msg = peer.mav.local_position_ned_encode(peer.time_boot_ms(), north_m, east_m, down_m, 0.0, 0.0, 0.0)
    return msg.pack(peer.mav)


def _send_until(peer: MavlinkPeer, link: VehicleLink, frame, predicate):
    """Send ``frame()`` until the link's telemetry satisfies ``predicate``; None if it never does.

    A stream parser may swallow a frame or two while it resynchronises after a stray start
    byte, so good frames keep coming until one is seen.
    """
    for _ in range(60):
        peer.send_raw(frame())
        telemetry = link.wait_telemetry(predicate, timeout_s=0.05)
        if telemetry is not None:
            return telemetry
    return None


def _still_alive(peer: MavlinkPeer, link: VehicleLink, north_m: float) -> None:
    """Good frames after the garbage are read again and land in the cache."""
    telemetry = _send_until(peer, link, lambda: _position_frame(peer, north_m),
                            lambda t: abs(t.position_ned[0] - north_m) < 1e-3)
    assert telemetry is not None, "the reader stopped taking messages"
    assert all(thread.is_alive() for thread in link._threads)
    assert np.all(np.isfinite(telemetry.position_ned)) and np.all(np.isfinite(telemetry.velocity_ned))


@FUZZ
@given(junk=st.binary(min_size=1, max_size=600))
def test_random_bytes(pair, junk):
    peer, link = pair
    peer.send_raw(junk)
    _still_alive(peer, link, north_m=len(junk) / 100.0)


@FUZZ
@given(cut=st.integers(min_value=1, max_value=40), extra=st.binary(min_size=0, max_size=300),
       flip=st.integers(min_value=0, max_value=255))
def test_truncated_oversized_and_bad_crc_frames(pair, cut, extra, flip):
    peer, link = pair
    frame = bytearray(_position_frame(peer, 99.0))
    peer.send_raw(bytes(frame[:max(1, len(frame) - cut)]))           # truncated
    peer.send_raw(bytes(frame[:3]) + bytes([255]) + bytes(frame[4:]) + extra)   # length says 255
    bad_crc = bytearray(frame)
    bad_crc[-1] ^= flip or 1
    peer.send_raw(bytes(bad_crc))                                     # wrong checksum
    peer.send_raw(bytes(frame) + extra)                               # trailing junk
    _still_alive(peer, link, north_m=cut + 0.5)


ABSURD = st.sampled_from([math.nan, math.inf, -math.inf, 1e38, -1e38, 0.0])


@FUZZ
@given(x=ABSURD, y=ABSURD, z=ABSURD, roll=ABSURD)
def test_valid_frames_with_absurd_values(pair, x, y, z, roll):
    peer, link = pair
    def sane_attitude() -> bytes:
        return peer.mav.attitude_encode(peer.time_boot_ms(), 0.1, 0.0, 0.0, 0.0, 0.0, 0.0).pack(peer.mav)

    assert _send_until(peer, link, sane_attitude, lambda t: math.isfinite(t.roll_rad)) is not None
    peer.send(peer.mav.local_position_ned_encode(peer.time_boot_ms(), x, y, z, x, y, z))
    peer.send(peer.mav.attitude_encode(peer.time_boot_ms(), roll, roll, roll, 0.0, 0.0, 0.0))
    peer.send(peer.mav.home_position_encode(0, 0, 0, x, y, z, [1, 0, 0, 0], 0, 0, 0))
    peer.send(peer.mav.sys_status_encode(0, 0, 0, 0, 65535, -1, 127, 0, 0, 0, 0, 0, 0))
    peer.send(peer.mav.statustext_encode(0, b"\xff\xfe" * 25))
    _still_alive(peer, link, north_m=7.25)
    telemetry = link.telemetry
    assert math.isfinite(telemetry.roll_rad) and math.isfinite(telemetry.pitch_rad) and math.isfinite(telemetry.yaw_rad)
    home = telemetry.home_ned
    assert home is None or np.all(np.isfinite(home))


def test_unknown_message_ids_and_wrong_lengths(pair):
    peer, link = pair
    for msg_id in (0, 30, 32, 253, 9999, 2**24 - 1):
        payload = bytes(range(40))
        # MAVLink 2 header: magic, len, incompat, compat, seq, sys, comp, msgid (3 bytes LE)
        header = struct.pack("<BBBBBBB", 0xFD, len(payload), 0, 0, 0, 1, 1) + msg_id.to_bytes(3, "little")
        peer.send_raw(header + payload + b"\x00\x00")
    _still_alive(peer, link, north_m=3.5)
