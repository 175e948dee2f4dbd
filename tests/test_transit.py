"""Every leg sees: obstacles on a leg are flown round, end to end through the built-in SITL, and
the same mission flown blind crashes into them; the map and the planner beneath, piece by piece."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from mission.cli import main
from mission.navigation.grid import KeepOut, planning_grid
from perception.camera import CameraIntrinsics, camera_pose_from_vehicle
from perception.obstacle_map import ObstacleMap
from planner.route import plan_route
from sim.render import Renderer
from sim.world import load_world

DATA = Path(__file__).parent / "data"
SPEEDUP = 50.0
INTRINSICS = CameraIntrinsics.d455(320, 240)


def fly(mission: Path, log_dir: Path, *extra: str) -> tuple[int, dict]:
    code = main(["dry-run", str(mission), "--speedup", str(SPEEDUP), "--log-dir", str(log_dir), "--quiet",
                 "--detector", "oracle", *extra])
    return code, json.loads((log_dir / "summary.json").read_text())


@pytest.mark.e2e
@pytest.mark.slow
@pytest.mark.parametrize("name", ["wall", "pillars", "crate"])
def test_a_leg_with_obstacles_on_it_is_flown_round_them(name, tmp_path):
    code, summary = fly(DATA / "missions" / f"{name}.yaml", tmp_path)
    assert code == 0 and summary["outcome"] == "succeeded", summary["reason"]
    assert summary["contact"] is None
    # the body kept its radius and the invariants' 0.05 m from everything, all the way
    assert summary["closest_obstacle"]["distance_m"] >= 0.30
    for person, distance_m in summary["closest_horizontal_approach_m"].items():
        assert distance_m >= 0.95, person


@pytest.mark.e2e
@pytest.mark.slow
def test_the_same_leg_flown_blind_crashes_into_the_wall_and_says_so(tmp_path, capsys):
    mission = tmp_path / "blind.yaml"
    text = (DATA / "missions" / "wall.yaml").read_text().replace("../worlds/wall.yaml",
                                                                  str(DATA / "worlds" / "wall.yaml"))
    mission.write_text(text + "planner: {transit: straight}\n")
    code, summary = fly(mission, tmp_path / "log")
    assert code == 1 and summary["outcome"] == "crashed"
    assert summary["contact"]["what"].startswith("box 1") and "hit box 1" in summary["reason"]
    assert "crashed: hit box 1" in capsys.readouterr().out


def test_validate_warns_of_straight_legs_through_obstacles_and_still_passes(capsys):
    assert main(["validate", str(DATA / "missions" / "wall.yaml")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and all("runs into box 1 (5.0, 0.0)" in line for line in err)
    assert err[0].startswith(f"{DATA / 'missions' / 'wall.yaml'}:8: steps[1].goto: warning:")


def _mapped(world_file: str, poses: list[tuple[float, float, float]]) -> ObstacleMap:
    world = load_world(DATA / "worlds" / world_file)
    renderer = Renderer(world, intrinsics=INTRINSICS, seed=0)
    arena = world.arena
    obstacle_map = ObstacleMap((arena.north_min, arena.north_max, arena.east_min, arena.east_max), 1.5)
    for t_s, (north, east, yaw_rad) in enumerate(poses):
        pose = camera_pose_from_vehicle(np.array([north, east, -1.5]), 0.0, 0.0, yaw_rad)
        frame = renderer.render(pose, float(t_s))
        obstacle_map.apply(obstacle_map.observe(frame.depth_m, INTRINSICS, pose, float(t_s)))
    return obstacle_map


def test_the_map_holds_the_wall_it_saw_and_the_floor_it_saw_through():
    snapshot = _mapped("wall.yaml", [(0.0, 0.0, 0.0)]).snapshot()
    face = snapshot.cells_of(np.array([[4.85, x] for x in np.arange(-2.0, 2.01, 0.5)]))   # its face, 4.85 m north
    assert snapshot.occupied[face[:, 0], face[:, 1]].all()
    seen_through = snapshot.cells_of(np.array([[2.5, 0.0], [3.5, 1.0]]))
    assert (snapshot.log_odds[seen_through[:, 0], seen_through[:, 1]] < 0).all()
    behind = snapshot.cells_of(np.array([[8.0, 0.0]]))[0]        # hidden by the wall: unknown
    assert not snapshot.known[behind[0], behind[1]]


def test_evidence_fades_when_nobody_looks():
    obstacle_map = _mapped("wall.yaml", [(0.0, 0.0, 0.0)])
    cell = obstacle_map.snapshot().cells_of(np.array([[4.85, 0.0]]))[0]
    before = obstacle_map.snapshot().log_odds[cell[0], cell[1]]
    # a frame looking the other way, a minute later
    obstacle_map.apply(obstacle_map.observe(np.zeros((240, 320)), INTRINSICS,
                                            camera_pose_from_vehicle(np.zeros(3), 0, 0, math.pi), 60.0))
    after = obstacle_map.snapshot().log_odds[cell[0], cell[1]]
    assert 0 < after < before / 4


def test_a_route_on_the_map_goes_round_the_end_of_the_wall_with_the_clearance():
    snapshot = _mapped("wall.yaml", [(0.0, 0.0, 0.0)]).snapshot()
    start, goal = np.array([0.0, 0.0]), np.array([10.0, 0.5])
    keep = KeepOut(clearance_m=0.4, person_m=1.35)
    grid = planning_grid(snapshot, start, goal, keep)
    route = plan_route(grid.grid, start, goal, goal_tolerance_m=0.3, extra_cost=grid.extra_cost)
    assert route is not None and route.reached_goal
    crossing = [p for p in np.linspace(route.points_ne[:-1], route.points_ne[1:], 50).reshape(-1, 2)
                if 4.6 < p[0] < 5.2]
    assert crossing and all(abs(p[1]) > 2.5 + 0.35 for p in crossing)   # round an end, not through


def test_people_the_detector_saw_are_passed_at_the_standoff_and_a_margin():
    snapshot = _mapped("wall.yaml", [(0.0, 0.0, 0.0)]).snapshot()
    start, goal = np.array([0.0, -4.0]), np.array([3.0, -4.0])
    keep = KeepOut(clearance_m=0.4, person_m=1.35, people_ne=((1.5, -4.0),))
    grid = planning_grid(snapshot, start, goal, keep)
    route = plan_route(grid.grid, start, goal, goal_tolerance_m=0.3, extra_cost=grid.extra_cost)
    dense = np.linspace(route.points_ne[:-1], route.points_ne[1:], 50).reshape(-1, 2)
    assert np.min(np.linalg.norm(dense - [1.5, -4.0], axis=1)) >= 1.3


def test_a_vehicle_inside_a_margin_plans_its_way_out_never_further_in():
    snapshot = _mapped("wall.yaml", [(0.0, 0.0, 0.0)]).snapshot()
    start, goal = np.array([1.0, 3.0]), np.array([1.0, -3.0])      # 1.1 m from someone at (1, 1.9)
    keep = KeepOut(clearance_m=0.4, person_m=1.35, people_ne=((1.0, 1.9),), person_hard_m=1.0)
    grid = planning_grid(snapshot, start, goal, keep)
    route = plan_route(grid.grid, start, goal, goal_tolerance_m=0.3, extra_cost=grid.extra_cost)
    assert route is not None
    dense = np.linspace(route.points_ne[:-1], route.points_ne[1:], 50).reshape(-1, 2)
    assert np.min(np.linalg.norm(dense - [1.0, 1.9], axis=1)) >= 1.0


def test_the_guard_stops_on_a_route_into_the_wall_and_not_on_the_way_out_of_its_margin():
    from mission.navigation.navigator import _route_clearance_ahead

    snapshot = _mapped("wall.yaml", [(0.0, 0.0, 0.0)]).snapshot()      # its face 4.85 m north
    into_ned = np.array([[3.5, 0.0, -1.5], [6.0, 0.0, -1.5]])
    hit_m = _route_clearance_ahead(snapshot, into_ned, into_ned[0], 3.0, 0.3)
    assert hit_m is not None and 0.9 < hit_m < 1.2          # 0.3 m short of the face
    # 0.2 m from the face, backing away: the way out starts inside the clearance, and goes on
    out_ned = np.array([[4.65, 0.0, -1.5], [3.0, 0.0, -1.5]])
    assert _route_clearance_ahead(snapshot, out_ned, out_ned[0], 3.0, 0.3) is None
    # along the face at 0.2 m: no deeper than it starts, so no stop either
    along_ned = np.array([[4.65, -1.0, -1.5], [4.65, 1.0, -1.5]])
    assert _route_clearance_ahead(snapshot, along_ned, along_ned[0], 3.0, 0.3) is None
    # parallel to the wall, well clear
    clear_ned = np.array([[2.0, -2.0, -1.5], [2.0, 2.0, -1.5]])
    assert _route_clearance_ahead(snapshot, clear_ned, clear_ned[0], 5.0, 0.3) is None
