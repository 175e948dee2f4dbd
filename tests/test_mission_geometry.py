"""Stand-off geometry and plan joining: the paths the approach flies never aim inside the stand-off."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.geometry import continue_from, standoff_point_ned, trim_to_standoff

coords = st.floats(-20, 20, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(coords, coords), min_size=2, max_size=8), coords, coords,
       st.floats(0.5, 3.0))
def test_trimmed_path_ends_on_the_standoff_circle_and_never_enters_it(points, goal_n, goal_e, standoff_m):
    path_ned = np.array([[n, e, -1.5] for n, e in points])
    goal_ned = np.array([goal_n, goal_e, 0.0])
    trimmed = trim_to_standoff(path_ned, goal_ned, standoff_m)
    distances = np.linalg.norm(trimmed[:, :2] - goal_ned[:2], axis=1)
    assert abs(distances[-1] - standoff_m) < 1e-6
    if distances[0] > standoff_m:
        assert np.all(distances[1:-1] > standoff_m)


def test_standoff_point_is_on_the_line_to_the_vehicle_at_its_height():
    point = standoff_point_ned(np.array([10.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.5]), 1.0)
    assert np.allclose(point, [9.0, 0.0, -1.5])


def test_continue_from_drops_the_part_of_a_stale_path_behind_the_vehicle():
    path_ned = np.array([[0.0, 0.0, -1.5], [1.0, 0.0, -1.5], [2.0, 0.0, -1.5], [3.0, 0.0, -1.5]])
    joined = continue_from(np.array([2.2, 0.1, -1.5]), path_ned)
    assert np.allclose(joined[0], [2.2, 0.1, -1.5])
    assert np.allclose(joined[1:], path_ned[3:])   # no going back to 2.0 (or to the start)
