"""PathStreamer against a kinematic vehicle on loopback UDP whose clock runs 4x real time."""
from __future__ import annotations

import numpy as np
import pytest

from mavlink_peer import MavlinkPeer
from flight.link import VehicleLink
from flight.path import Polyline
from flight.setpoints import PathStreamer

SPEEDUP = 4.0


@pytest.fixture
def vehicle():
    peer = MavlinkPeer("udp", speedup=SPEEDUP)
    peer.start_heartbeat()
    peer.position_ned = np.array([0.0, 0.0, -1.5])
    link = VehicleLink(peer.url)
    link.connect(timeout_s=5.0, request_streams=False)
    yield peer, link
    link.close()
    peer.close()


def _targets(peer: MavlinkPeer) -> list:
    return peer.received("SET_POSITION_TARGET_LOCAL_NED")


def test_streams_at_rate_flies_at_speed_and_stops(vehicle):
    peer, link = vehicle
    peer.max_speed_mps = 10.0                        # like WPNAV_SPEED: far faster than asked
    assert peer.wait_for(lambda: np.all(np.isfinite(link.telemetry.position_ned)), 2.0)
    streamer = PathStreamer(link, rate_hz=10.0)
    path_ned = np.array([[0.0, 0.0, -1.5], [2.0, 0.0, -1.5], [2.0, 1.0, -1.5]])
    streamer.fly_path(path_ned, speed_mps=1.0)
    assert peer.wait_for(lambda: streamer.progress[0], 5.0)
    assert peer.wait_for(lambda: np.allclose([_targets(peer)[-1].x, _targets(peer)[-1].y], [2.0, 1.0]), 1.0)
    flown = _targets(peer)
    times_s = np.array([m.peer_time_boot_ms for m in flown]) / 1000      # vehicle clock at receipt
    # Rate: 10 per second of vehicle time asked (so 40 Hz of wall time at 4x), never under 4 Hz of wall.
    vehicle_s = times_s[-1] - times_s[0]
    assert (len(flown) - 1) / vehicle_s >= 6.0
    assert (len(flown) - 1) / (vehicle_s / SPEEDUP) >= 4.0
    # Speed on the vehicle clock: 3 m at 1 m/s takes at least 3 s (plus the ramps), never faster.
    assert vehicle_s >= 3.0
    points = np.array([[m.x, m.y, m.z] for m in flown])
    later = np.searchsorted(times_s, times_s + 1.5)                      # 1.5 s of vehicle time on
    inside = later < len(flown)
    speeds = (np.linalg.norm(points[later[inside]] - points[inside], axis=1)
              / (times_s[later[inside]] - times_s[inside]))
    # Receipt times jitter against the vehicle clock the carrot used (more so on a loaded
    # machine); the point is that it is nowhere near the 10 m/s the vehicle could fly.
    assert speeds.max() <= 1.15
    assert np.allclose(points[-1], path_ned[-1], atol=1e-6)
    # Each setpoint carries the carrot's velocity as feed-forward, never above the speed.
    feedforward = np.array([[m.vx, m.vy, m.vz] for m in flown])
    assert np.linalg.norm(feedforward, axis=1).max() <= 1.0 + 1e-6
    assert flown[len(flown) // 3].type_mask == 3520   # position + velocity, no yaw

    streamer.stop()
    assert peer.wait_for(lambda: _targets(peer)[-1].type_mask == 3576, 1.0)   # position-only hold
    count = len(_targets(peer))
    hold = _targets(peer)[-1]
    assert np.allclose([hold.x, hold.y, hold.z], peer.position_ned, atol=0.05)
    assert not peer.wait_for(lambda: len(_targets(peer)) > count, 0.4)   # silence after stop()
    assert not streamer.streaming and streamer.progress == (True, 0.0)


def test_carrot_waits_for_a_vehicle_that_does_not_move(vehicle):
    peer, link = vehicle
    peer.max_speed_mps = 1e-9                        # reports its position but never moves
    assert peer.wait_for(lambda: np.all(np.isfinite(link.telemetry.position_ned)), 2.0)
    streamer = PathStreamer(link, rate_hz=20.0, lead_m=0.5)
    streamer.goto([5.0, 0.0, -1.5], speed_mps=2.0)
    assert peer.wait_for(lambda: len(_targets(peer)) >= 15, 3.0)
    points = np.array([[m.x, m.y, m.z] for m in _targets(peer)])
    assert np.linalg.norm(points - peer.position_ned, axis=1).max() <= 0.5 + 1e-6
    done, remaining_m = streamer.progress
    assert not done and remaining_m == pytest.approx(5.0, abs=0.01)
    streamer.stop()


def test_companion_heartbeat_is_2_hz_of_vehicle_time(vehicle):
    peer, link = vehicle
    peer.max_speed_mps = 1e-9                        # streams LOCAL_POSITION_NED on its 4x clock
    assert peer.wait_for(lambda: link.telemetry.vehicle_clock_rate > 3.5, 3.0)
    assert link.telemetry.vehicle_clock_rate < 4.5
    first = len(peer.received("HEARTBEAT"))
    assert peer.wait_for(lambda: len(peer.received("HEARTBEAT")) >= first + 5, 2.5)
    beats = peer.received("HEARTBEAT")[first:first + 5]
    gaps_s = np.diff([m.peer_time_boot_ms for m in beats]) / 1000       # vehicle seconds
    assert np.all((gaps_s > 0.35) & (gaps_s < 0.7))


def test_rate_below_four_hz_is_refused(vehicle):
    _, link = vehicle
    with pytest.raises(ValueError, match="at least 4"):
        PathStreamer(link, rate_hz=2.0)


def test_path_starting_away_from_vehicle_gets_a_first_leg(vehicle):
    peer, link = vehicle
    peer.max_speed_mps = 1e-9
    assert peer.wait_for(lambda: np.all(np.isfinite(link.telemetry.position_ned)), 2.0)
    streamer = PathStreamer(link)
    streamer.fly_path(np.array([[3.0, 3.0, -1.5], [4.0, 3.0, -1.5]]), speed_mps=1.0)
    assert peer.wait_for(lambda: len(_targets(peer)) >= 3, 2.0)
    first = _targets(peer)[0]
    assert np.linalg.norm(np.array([first.x, first.y, first.z]) - peer.position_ned) <= 0.5 + 1e-6
    streamer.stop()


def test_polyline_projection_and_interpolation():
    line = Polyline(np.array([[0, 0, 0], [2, 0, 0], [2, 2, 0], [2, 2, 0]], dtype=float))
    assert line.length_m == pytest.approx(4.0)
    assert np.allclose(line.point_at(3.0), [2, 1, 0])
    assert np.allclose(line.direction_at(2.5), [0, 1, 0])
    assert line.project(np.array([1.0, 0.3, 0.0])) == pytest.approx(1.0)
    assert line.project(np.array([2.5, 1.5, 0.0]), 0.0, 2.5) == pytest.approx(2.5)   # window clamps
    with pytest.raises(ValueError):
        Polyline(np.array([[0.0, np.nan, 0.0]]))
