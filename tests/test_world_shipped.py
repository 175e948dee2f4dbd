"""The shipped worlds make sense for their missions (1.5 m altitude, ~1 m stand-off)."""
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from perception.camera import (CameraIntrinsics, CameraMount, camera_pose_from_vehicle,
                               ray_floor_intersection)
from sim.floor_texture import FloorTexture
from sim.render import Renderer
from sim.world import load_world

WORLDS = Path(__file__).resolve().parents[1] / "missions" / "worlds"
SMALL = CameraIntrinsics.d455().scaled(160, 120)


def reachable(world, points_ne, clearance_m=0.4):
    """Whether all points lie in one free region of the grid at that clearance."""
    grid = world.occupancy_grid(0.1, clearance_m, flight_altitude_m=1.5)
    labels, _ = ndimage.label(~grid.occupied)
    cells = grid.world_to_cell(np.asarray(points_ne))
    found = labels[cells[:, 0], cells[:, 1]]
    return bool(np.all(found == found[0]) and found[0] > 0)


def look_at(world_from_ne, target_ne, altitude=1.5):
    yaw = math.atan2(target_ne[1] - world_from_ne[1], target_ne[0] - world_from_ne[0])
    return camera_pose_from_vehicle(np.array([*world_from_ne, -altitude]), 0.0, 0.0, yaw,
                                    CameraMount())


@pytest.mark.parametrize("name", ["accident_response", "search_and_locate"])
def test_home_sites_and_people_are_reachable(name):
    world = load_world(WORLDS / f"{name}.yaml")
    points = [world.home_ned[:2]] + [s.position_ned[:2] for s in world.sites.values()]
    assert reachable(world, points)
    # Each person can be approached to the 1 m stand-off from somewhere reachable.
    for person in world.people:
        feet = person.position_at(0.0)[:2]
        ring = feet + 1.0 * np.stack([np.cos(np.linspace(0, 6.28, 24)),
                                      np.sin(np.linspace(0, 6.28, 24))], axis=1)
        grid = world.occupancy_grid(0.1, 0.4)
        free = ring[grid.is_free_ne(ring)]
        assert len(free) and any(reachable(world, [world.home_ned[:2], p]) for p in free)


def test_accident_response_people_are_seen_from_their_sites():
    world = load_world(WORLDS / "accident_response.yaml")
    renderer = Renderer(world, SMALL, seed=0)
    for site, role in (("hospital", "doctor"), ("accident", "victim")):
        person = next(p for p in world.people if p.role == role)
        site_ne = world.sites[site].position_ned[:2]
        assert 2.0 < np.linalg.norm(person.position_ned[:2] - site_ne) < 6.0
        frame = renderer.render(look_at(site_ne, person.position_ned[:2]), 0.0)
        seen = {p.name: p.visible_fraction for p in frame.people}
        assert seen[person.name] > 0.9


def test_search_victim_half_hidden_then_out_of_view():
    world = load_world(WORLDS / "search_and_locate.yaml")
    renderer = Renderer(world, SMALL, seed=0)
    victim = world.person("victim")
    site_ne = world.sites["search_area"].position_ned[:2]
    first = renderer.render(look_at(site_ne, victim.position_ned[:2]), 0.0)
    fraction = {p.name: p.visible_fraction for p in first.people}["victim"]
    assert 0.05 < fraction < 0.6            # the hedge hides most of the body
    # Walking behind the bush, the victim drops out of view from near the site for a while.
    hidden = []
    for t in np.arange(45.0, 80.0, 2.5):
        frame = renderer.render(look_at(site_ne, victim.position_at(t)[:2]), t)
        hidden.append(all(p.visible_fraction < 0.05 for p in frame.people if p.name == "victim"))
    assert any(hidden) and not all(hidden)


def test_floor_texture_homography_matches_the_camera_model():
    world = load_world(WORLDS / "accident_response.yaml")
    renderer = Renderer(world, SMALL, seed=0)
    floor: FloorTexture = renderer._floor
    pose = camera_pose_from_vehicle(np.array([3.0, -2.0, -1.5]), 0.05, -0.02, 0.7,
                                    CameraMount())
    pixels = np.array([[10.0, 100.0], [80.0, 60.0], [150.0, 118.0]])   # integer pixel indices
    on_floor = ray_floor_intersection(pixels + 0.5, SMALL, pose)
    warp = floor._pixel_to_texel(0, SMALL, pose, first_row=0)
    texel = np.column_stack([pixels, np.ones(3)]) @ warp.T
    texel = texel[:, :2] / texel[:, 2:]
    rows, cols = floor._levels[0].shape[:2]
    size_n, size_e = world.arena.size_ne_m
    expected = np.column_stack([(on_floor[:, 1] - world.arena.east_min) * cols / size_e - 0.5,
                                (on_floor[:, 0] - world.arena.north_min) * rows / size_n - 0.5])
    assert np.allclose(texel, expected, atol=1e-6)
