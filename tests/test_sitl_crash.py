"""Contact is a crash: the built-in SITL's body against the world, and the distances it uses."""
from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.clearance import WorldClearance, ellipsoid_distance_m
from sim.world import parse_world
from sitl_client import hover, start_sitl, wait_sim

WORLD = {
    "name": "contact", "environment": "indoor",
    "arena": {"north_min": -2.0, "north_max": 10.0, "east_min": -5.0, "east_max": 5.0, "ceiling_m": 3.0},
    "home_ned": [0.0, 0.0], "sites": {},
    "obstacles": [{"type": "box", "centre_ne": [4.0, 0.0], "size_m": [0.2, 4.0, 2.5]},
                  {"type": "cylinder", "centre_ne": [0.0, 3.0], "radius_m": 0.3, "height_m": 1.0}],
    "occluders": [{"type": "vegetation", "centre_ne": [7.0, -3.0], "size_m": [2.0, 2.0, 2.0]}],
    "people": [{"name": "medic", "role": "doctor", "position_ned": [7.0, 3.0], "height_m": 1.8}],
}


@pytest.fixture(scope="module")
def world():
    return parse_world(WORLD, file="<test>")


def test_distances_are_true_3d_distances_to_each_kind_of_thing(world):
    clearance = WorldClearance(world)
    # in front of the wall's face (north 3.9), at flight height
    assert clearance.obstacle([3.4, 0.0, -1.5]).distance_m == pytest.approx(0.5)
    assert clearance.obstacle([3.4, 0.0, -1.5]).what.startswith("box 1")
    # above the low cylinder: 0.5 m over its 1 m top
    assert clearance.obstacle([0.0, 3.0, -1.5]).distance_m == pytest.approx(0.5)
    # diagonally off its top edge: the distance to the rim
    assert clearance.obstacle([0.0, 3.6, -1.4]).distance_m == pytest.approx(np.hypot(0.3, 0.4))
    # near the ceiling and the east wall
    assert clearance.obstacle([0.0, 0.0, -2.8]).what == "ceiling"
    assert clearance.obstacle([1.0, 4.6, -1.5]).distance_m == pytest.approx(0.4)
    # inside the wall: a negative distance
    assert clearance.obstacle([4.0, 0.0, -1.0]).distance_m < 0
    # the person: a cylinder of 0.25 m to their height
    nearest = clearance.person([7.0, 4.0, -1.5], t_s=0.0)
    assert (nearest.what, nearest.distance_m) == ("person medic", pytest.approx(0.75))
    assert clearance.person([7.0, 3.0, -2.3], t_s=0.0).distance_m == pytest.approx(0.5)


def test_ellipsoid_distance_is_exact_on_and_off_the_axes():
    semi = np.array([2.5, 0.3, 0.8])                       # a long hedge
    assert ellipsoid_distance_m([3.5, 0.0, 0.0], semi) == pytest.approx(1.0, abs=1e-6)
    assert ellipsoid_distance_m([0.0, 1.3, 0.0], semi) == pytest.approx(1.0, abs=1e-6)
    sphere = np.array([1.0, 1.0, 1.0])
    assert ellipsoid_distance_m([1.0, 1.0, 1.0], sphere) == pytest.approx(np.sqrt(3) - 1, abs=1e-6)
    assert ellipsoid_distance_m([0.1, 0.0, 0.0], sphere) < 0


def test_the_body_touching_a_wall_crashes_names_it_and_falls(world):
    sitl, client = start_sitl(speedup=20.0, ekf_ready_s=1.0, world=world, body_radius_m=0.25)
    try:
        hover(sitl, client, 1.5)
        since = client.count()
        client.position_target(6.0, 0.0, -1.5)        # straight through the wall at north 4
        state = wait_sim(sitl, lambda s: s.contact is not None, 30.0, "contact")
        assert state.contact.what.startswith("box 1")
        # the body's surface met the wall's face: its centre 0.25 m short of north 3.9
        assert state.contact.position_ned[0] == pytest.approx(3.65, abs=0.05)
        client.wait_for(lambda: any("Crash: hit box 1" in text for _, text in client.statustexts(since)), 5.0,
                        "the crash STATUSTEXT")
        landed = wait_sim(sitl, lambda s: not s.armed and s.altitude_m < 0.05, 10.0, "disarmed on the floor")
        assert landed.position_ned[0] < 3.9                # it fell where it hit, not through
        hb = client.wait_message("HEARTBEAT", since=client.count())
        assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    finally:
        client.close()
        sitl.stop()


def test_flying_over_a_low_obstacle_with_room_to_spare_is_no_contact(world):
    sitl, client = start_sitl(speedup=20.0, ekf_ready_s=1.0, world=world, body_radius_m=0.25)
    try:
        hover(sitl, client, 1.5)
        client.position_target(0.0, 4.0, -1.5)        # over the 1 m cylinder at east 3: 0.5 m clear
        wait_sim(sitl, lambda s: abs(s.position_ned[1] - 4.0) < 0.05, 30.0, "past the cylinder")
        assert sitl.state.contact is None and sitl.state.armed
    finally:
        client.close()
        sitl.stop()
