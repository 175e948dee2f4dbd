"""Goals kept inside the geofence: the approach's path, the coast's aim, the search pattern and
the fly-to legs are clamped to the fence less a margin, and still never end inside a stand-off."""
from __future__ import annotations

import numpy as np
import pytest

from mission.geometry import (FENCE_MARGIN_M, clip_to_fence, detour_around, horizontal_distance_m, path_inside_fence,
                              standoff_point_inside)
from mission.schema import Geofence

FENCE = Geofence(north_min_m=0.0, north_max_m=20.0, east_min_m=-10.0, east_max_m=10.0, ceiling_m=3.0)


def inside(point_ned, margin_m=FENCE_MARGIN_M) -> bool:
    return FENCE.contains(point_ned, margin_m=-margin_m + 1e-9)


def test_clip_keeps_points_the_margin_inside():
    points = np.array([[25.0, 12.0, -1.5], [5.0, 0.0, -1.5], [-3.0, -11.0, -1.5]])
    clipped = clip_to_fence(points, FENCE)
    assert clipped.tolist() == [[19.5, 9.5, -1.5], [5.0, 0.0, -1.5], [0.5, -9.5, -1.5]]
    assert clip_to_fence(points, None).tolist() == points.tolist()


def test_standoff_point_goes_round_the_circle_when_it_would_be_outside():
    victim_ned = np.array([18.6, 10.0, 0.0])          # on the east edge
    from_ned = np.array([18.6, 12.0, -1.5])           # approaching from beyond it (drifted out)
    point = standoff_point_inside(victim_ned, from_ned, 1.15, FENCE)
    assert inside(point)
    assert horizontal_distance_m(point, victim_ned) == pytest.approx(1.15, abs=1e-6)


def test_fenced_path_ends_on_the_standoff_circle_inside_the_fence():
    victim_ned = np.array([18.6, 10.0, 0.0])
    path = np.array([[15.0, 6.0, -1.5], [17.0, 9.0, -1.5], [18.6, 10.8, -1.5]])  # the planner's: over the line
    fenced = path_inside_fence(path, victim_ned, 1.15, FENCE)
    assert all(inside(p) for p in fenced)
    assert horizontal_distance_m(fenced[-1], victim_ned) == pytest.approx(1.15, abs=1e-3)
    assert min(horizontal_distance_m(p, victim_ned) for p in fenced) >= 1.15 - 1e-3


def test_person_beyond_reach_inside_the_fence_is_approached_no_nearer_than_the_standoff():
    outside_ned = np.array([10.0, 13.0, 0.0])         # 3 m past the east edge
    point = standoff_point_inside(outside_ned, np.array([10.0, 0.0, -1.5]), 1.0, FENCE)
    assert inside(point) and horizontal_distance_m(point, outside_ned) > 1.0


def test_a_leg_is_bent_round_someone_standing_on_it():
    path = np.array([[11.0, -5.0, -1.5], [0.0, 0.0, -1.5]])
    doctor_ne = np.array([6.5, -3.2])                    # on the line, 0.1 m off it
    bent = detour_around(path, doctor_ne, 1.5)
    assert bent is not None and len(bent) == 4
    dense = np.vstack([np.linspace(a, b, 50) for a, b in zip(bent[:-1], bent[1:])])
    assert min(horizontal_distance_m(p, [*doctor_ne, 0]) for p in dense) >= 1.5 - 1e-6
    assert bent[0].tolist() == path[0].tolist() and bent[-1].tolist() == path[-1].tolist()
    assert detour_around(path, np.array([6.5, 1.0]), 1.5) is None      # 3.4 m off the leg: clear


def test_a_leg_ending_beside_someone_stops_at_the_circle_and_one_leaving_is_not_turned_back():
    path = np.array([[0.0, 0.0, -1.5], [6.0, -6.0, -1.5]])
    short = detour_around(path, np.array([6.5, -6.5]), 1.5)
    assert horizontal_distance_m(short[-1], [6.5, -6.5, 0]) == pytest.approx(1.5, abs=1e-6)
    leaving = np.array([[7.4, -6.3, -1.5], [7.0, -3.5, -1.5]])   # just handed over, flying away
    assert detour_around(leaving, np.array([8.5, -6.5]), 1.5) is None


class _Link:
    def __init__(self) -> None:
        self.targets: list[list[float]] = []

    def send_position_target_ned(self, position_ned, yaw_rad=None, velocity_ned=None) -> None:
        self.targets.append([float(v) for v in position_ned])


@pytest.fixture
def board():
    import py_trees
    from py_trees.common import Access

    from mission import blackboard as bb
    py_trees.blackboard.Blackboard.clear()
    client = py_trees.blackboard.Client(name="test")
    for key in (*bb.VEHICLE_KEYS, bb.SAFETY_TRIPPED):
        client.register_key(key=key, access=Access.WRITE)
    client.set(bb.SAFETY_TRIPPED, None)
    client.set(bb.ARMED, True)
    client.set(bb.TIME_S, 10.0)
    return client


def test_the_safe_state_holds_inside_the_fence_and_skips_the_hold_on_a_low_battery(board):
    from py_trees.common import Status

    from mission import blackboard as bb
    from mission.behaviours.vehicle import Hold
    from mission.context import MissionContext
    from mission.loader import load_mission

    ctx = MissionContext(load_mission("missions/search_and_locate.yaml"))
    ctx.link = _Link()
    board.set(bb.POSITION_NED, [18.6, FENCE.east_max_m + 0.06, -1.5])   # just over the east line
    hold = Hold(ctx, 2.0, only_if_armed=True, fence=FENCE)
    hold.tick_once()
    assert hold.status == Status.RUNNING
    assert ctx.link.targets == [[18.6, FENCE.east_max_m - FENCE_MARGIN_M, -1.5]]   # brought back in
    board.set(bb.SAFETY_TRIPPED, "battery 29% is below the minimum 30%")
    hold = Hold(ctx, 2.0, only_if_armed=True, fence=FENCE)
    hold.tick_once()
    assert hold.status == Status.SUCCESS and hold.feedback_message == "battery low: no hold"


def test_an_approach_cut_short_by_the_fence_arrives_where_its_path_ends(board):
    from mission import blackboard as bb
    from mission.behaviours.approach import ApproachTarget
    from mission.context import MissionContext
    from mission.loader import load_mission

    mission = load_mission("missions/search_and_locate.yaml")
    approach = ApproachTarget(MissionContext(mission), "victim", 1.0, mission.planner)
    approach.settling, approach.fence_limited = True, True
    approach.final_ned = np.array([19.0, 9.5, -1.5])           # the fenced end, 1.3 m from the victim
    board.set(bb.VELOCITY_NED, [0.0, 0.0, 0.0])
    board.set(bb.POSITION_NED, [19.05, 9.48, -1.5])
    assert approach._arrived(1.3)
    assert not approach._arrived(0.95)                          # never inside the stand-off
    board.set(bb.POSITION_NED, [18.5, 9.0, -1.5])               # still on its way there
    assert not approach._arrived(1.6)
    approach.fence_limited = False                               # an ordinary approach: the band
    board.set(bb.POSITION_NED, [19.05, 9.48, -1.5])
    assert not approach._arrived(1.4) and approach._arrived(1.1)     # the band: 0.35 m beyond the stand-off


def test_a_detour_round_someone_by_a_corner_does_not_fly_past_the_corner_and_back():
    path = np.array([[7.2, -5.4, -1.5], [7.0, -3.5, -1.5], [11.0, -4.5, -1.5]])
    bent = detour_around(path, np.array([6.3, -3.9]), 1.5)     # beside the corner (7.0, -3.5)
    along = [float((p[:2] - path[0, :2]) @ (path[1, :2] - path[0, :2])) for p in bent[:3]]
    assert along == sorted(along)                               # always onwards along the first leg
    assert all(horizontal_distance_m(p, [6.3, -3.9, 0]) >= 1.5 - 1e-6 for p in bent[1:])
