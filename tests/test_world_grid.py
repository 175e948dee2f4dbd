"""People's motion along their paths and the planner's floor occupancy grid."""
import math

import numpy as np
import pytest

from sim.world import PERSON_RADIUS_M, parse_world


def world_data(**extra):
    data = {
        "arena": {"north_min": 0, "north_max": 10, "east_min": 0, "east_max": 6,
                  "ceiling_m": 4},
        "home_ned": [1, 1],
        "sites": {"a": [2, 2]},
        "obstacles": [{"type": "box", "centre_ne": [5, 3], "size_m": [1, 1, 2]},
                      {"type": "cylinder", "centre_ne": [8, 1.5], "radius_m": 0.5,
                       "height_m": 3}],
        "people": [],
    }
    data.update(extra)
    return data


def walker(**fields):
    person = {"name": "p", "role": "victim", "position_ned": [1, 5],
              "path_ned": [[4, 5], [4, 1]], "speed_mps": 1.0}
    person.update(fields)
    return parse_world(world_data(people=[person])).people[0]


def test_walker_follows_path_then_stops():
    p = walker(start_s=2.0)
    assert np.allclose(p.position_at(0.0), [1, 5, 0])
    assert np.allclose(p.position_at(2.0), [1, 5, 0])
    assert np.allclose(p.position_at(4.0), [3, 5, 0])          # 2 m along the first leg
    assert np.allclose(p.position_at(7.0), [4, 3, 0])          # 5 m: 2 m into the second leg
    assert np.allclose(p.position_at(100.0), [4, 1, 0])        # stopped at the end
    state = p.state_at(4.0)
    assert state.walking and math.isclose(state.heading_rad, 0.0, abs_tol=1e-9)
    assert math.isclose(p.state_at(7.0).heading_rad, -math.pi / 2)
    assert not p.state_at(100.0).walking


def test_looping_walker_returns_to_start():
    p = walker(loop=True)
    # Route: 3 m north, 4 m west... then 5 m back: 12 m per lap.
    assert np.allclose(p.position_at(12.0), [1, 5, 0])
    assert np.allclose(p.position_at(15.0), p.position_at(3.0))
    assert p.state_at(30.0).walking


def test_static_person_keeps_heading():
    world = parse_world(world_data(people=[{"name": "s", "role": "doctor",
                                            "position_ned": [2, 5], "heading_deg": 90}]))
    assert np.allclose(world.person_position_ned("s", 50.0), [2, 5, 0])
    assert math.isclose(world.people[0].state_at(9.0).heading_rad, math.pi / 2)


def test_grid_marks_obstacles_walls_and_inflation():
    world = parse_world(world_data())
    grid = world.occupancy_grid(0.1, inflate_obstacles_m=0.3)
    assert grid.shape == (100, 60)
    assert np.allclose(grid.origin_ne, [0, 0]) and grid.resolution_m == 0.1
    occupied = lambda ne: not grid.is_free_ne(np.array([ne]))[0]  # noqa: E731
    assert occupied([5.0, 3.0])          # inside the box
    assert occupied([5.0, 3.75])         # 0.25 m from its side: inside the inflation
    assert not occupied([5.0, 3.9])      # 0.4 m away
    assert occupied([8.0, 2.2])          # 0.2 m outside the cylinder
    assert occupied([0.15, 3.0])         # next to the wall
    assert not occupied([2.0, 2.0])
    assert occupied([20.0, 2.0])         # outside the grid counts as not free
    bare = world.occupancy_grid(0.1, inflate_obstacles_m=0.0)
    assert bare.occupied.sum() < grid.occupied.sum()


def test_grid_cell_conversion_round_trip():
    grid = parse_world(world_data()).occupancy_grid(0.25, 0.0)
    points = np.array([[0.1, 0.1], [3.3, 4.9], [9.99, 5.99]])
    cells = grid.world_to_cell(points)
    assert cells.dtype.kind == "i" and grid.contains_cell(cells).all()
    centres = grid.cell_to_world(cells)
    assert np.all(np.abs(centres - points) <= 0.125 + 1e-9)
    assert np.array_equal(grid.world_to_cell(centres), cells)


@pytest.mark.parametrize("height,blocks", [(1.0, False), (1.3, True), (2.0, True)])
def test_occluders_block_only_near_flight_altitude(height, blocks):
    occluder = {"type": "vegetation", "centre_ne": [3, 4], "size_m": [1, 1, height]}
    world = parse_world(world_data(occluders=[occluder]))
    # At 1.5 m with 0.3 m clearance an occluder blocks when its top is above 1.2 m.
    grid = world.occupancy_grid(0.1, inflate_obstacles_m=0.3, flight_altitude_m=1.5)
    assert grid.is_free_ne(np.array([[3.0, 4.0]]))[0] == (not blocks)


def test_people_inflated_where_they_are_at_that_time():
    p = {"name": "w", "role": "victim", "position_ned": [2, 5], "path_ned": [[2, 1]],
         "speed_mps": 1.0}
    world = parse_world(world_data(people=[p]))
    at_start = world.occupancy_grid(0.1, 0.0, inflate_people_m=1.0, t_s=0.0)
    later = world.occupancy_grid(0.1, 0.0, inflate_people_m=1.0, t_s=4.0)
    assert not at_start.is_free_ne(np.array([[2.0, 5.0 - PERSON_RADIUS_M - 0.9]]))[0]
    assert at_start.is_free_ne(np.array([[2.0, 1.0]]))[0]
    assert not later.is_free_ne(np.array([[2.0, 1.0]]))[0]
    assert later.is_free_ne(np.array([[2.0, 5.0]]))[0]


def test_lying_person_footprint_runs_feet_to_head():
    lying = {"name": "v", "role": "victim", "position_ned": [5, 1.5], "heading_deg": 0,
             "posture": "lying", "height_m": 1.8}
    world = parse_world(world_data(people=[lying], obstacles=[]))
    grid = world.occupancy_grid(0.05, 0.0, inflate_people_m=0.0)
    free = lambda ne: grid.is_free_ne(np.array([ne]))[0]  # noqa: E731
    assert not free([5.8, 1.5]) and not free([4.2, 1.5])   # head and feet ends
    assert free([5.0, 2.0]) and free([6.3, 1.5])
