"""Projection to the floor, obstacles from depth, and the A* fallback when a plan would collide."""
import numpy as np

from perception.camera import CameraIntrinsics, CameraMount, camera_pose_from_vehicle, world_to_pixel
from planner.api import Planner
from planner.depth_astar import CameraView, DepthFloor
from planner.masks import mask_x0, to_diffusion
from planner.project import collides, pixels_to_floor_ned

INTRINSICS = CameraIntrinsics.d455(160, 120)
POSE = camera_pose_from_vehicle(np.array([0.0, 0.0, -2.0]), 0.0, 0.0, 0.0, CameraMount())
VIEW = CameraView(INTRINSICS, POSE)
WALL_NORTH_M, WALL_HALF_WIDTH_M, WALL_HEIGHT_M = 4.0, 1.0, 2.5


def _depth(with_wall: bool = False, panels: tuple = (), ceiling_m: float | None = None, pose=POSE) -> np.ndarray:
    """Analytic z-depth of the floor, of upright panels facing the camera and of a ceiling.

    A panel is (north_m, east_min_m, east_max_m, height_m); ``with_wall`` adds the wall across the
    straight line; ``ceiling_m`` a ceiling that high above the floor.
    """
    if with_wall:
        panels = panels + ((WALL_NORTH_M, -WALL_HALF_WIDTH_M, WALL_HALF_WIDTH_M, WALL_HEIGHT_M),)
    v, u = np.mgrid[0:INTRINSICS.height, 0:INTRINSICS.width]
    rays_cam = INTRINSICS.rays_cam(np.stack([u.ravel() + 0.5, v.ravel() + 0.5], axis=1))
    rays = rays_cam @ pose.world_from_camera.T
    origin = pose.position_ned
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(rays[:, 2] > 0, -origin[2] / rays[:, 2], np.inf)
        if ceiling_m is not None:
            depth = np.where(rays[:, 2] < 0, (-ceiling_m - origin[2]) / rays[:, 2], depth)
        for north_m, east_min_m, east_max_m, height_m in panels:
            t_panel = (north_m - origin[0]) / rays[:, 0]
            hit = origin + rays * t_panel[:, None]
            on_panel = (t_panel > 0) & (hit[:, 1] > east_min_m) & (hit[:, 1] < east_max_m) & (-hit[:, 2] < height_m)
            depth = np.where(on_panel & (t_panel < depth), t_panel, depth)
    return np.where(np.isfinite(depth), depth, 0.0).reshape(INTRINSICS.height, INTRINSICS.width).astype(np.float32)


START_PX = np.array([80.0, 119.5])
GOAL_PX = world_to_pixel(np.array([[7.0, 0.0, 0.0]]), INTRINSICS, POSE)[0][0]


def _straight_line_denoiser(x_t, condition, t):
    """A stand-in network that always draws the straight line start → goal (through the wall)."""
    s, g = START_PX * 64 / [160, 120], GOAL_PX * 64 / [160, 120]
    return np.repeat(to_diffusion(mask_x0(s, g, np.stack([s, g]))[None]), x_t.shape[0], axis=0)


def test_floor_points_of_floor_pixels_match_with_and_without_depth():
    uv = np.array([[80.0, 100.0], [40.0, 90.0]])
    plane = pixels_to_floor_ned(uv, INTRINSICS, POSE)
    with_depth = pixels_to_floor_ned(uv, INTRINSICS, POSE, _depth(False))
    assert np.allclose(plane, with_depth, atol=0.1) and np.allclose(plane[:, 2], 0.0)


def test_depth_shows_the_wall_on_the_floor_grid():
    start_ne = pixels_to_floor_ned(START_PX[None], INTRINSICS, POSE)[0, :2]
    goal_ne = np.array([7.0, 0.0])
    person_aware, grid = DepthFloor(_depth(True), VIEW, start_ne, goal_ne, clearance_m=0.3, resolution_m=0.1).grids
    assert grid.blocked_at(np.array([[WALL_NORTH_M, 0.0]]))[0]
    assert not grid.blocked_at(np.array([[2.0, 0.0], [7.0, 0.0]])).any()
    assert collides(np.array([start_ne, goal_ne]), grid)
    assert person_aware.blocked_at(np.array([[WALL_NORTH_M, 0.0]]))[0]  # a wall is no person: clearance only
    assert not person_aware.blocked_at(np.array([[WALL_NORTH_M, WALL_HALF_WIDTH_M + 0.6]]))[0]
    assert not any(g.occupied.any() for g in DepthFloor(_depth(False), VIEW, start_ne, goal_ne, 0.3, 0.1).grids)


def test_planner_falls_back_to_astar_around_an_obstacle_in_depth():
    planner = Planner(_straight_line_denoiser, 100, steps=2)
    rgb = np.zeros((120, 160, 3), np.uint8)
    clear = planner.plan(rgb, START_PX, GOAL_PX, _depth(False), VIEW)
    assert clear.source == "diffusion" and clear.collision_free is True
    blocked = planner.plan(rgb, START_PX, GOAL_PX, _depth(True), VIEW)
    assert blocked.source == "astar" and blocked.collision_free is True
    floor_ne = pixels_to_floor_ned(blocked.path_px, INTRINSICS, POSE)[:, :2]
    assert np.abs(floor_ne[:, 1]).max() > WALL_HALF_WIDTH_M  # it went round the wall
    assert np.allclose(blocked.path_px[0], START_PX, atol=0.5)
    no_check = planner.plan(rgb, START_PX, GOAL_PX)
    assert no_check.collision_free is None and np.allclose(no_check.path_px[-1], GOAL_PX)


# Something person-sized (0.4 m wide, 1.7 m tall) 0.7 m beside the straight line: inside the
# stand-off people keep, outside the vehicle's clearance.
PERSON_PANEL = (4.0, 0.7, 1.1, 1.7)
WIDE_PANEL = (4.0, 0.7, 3.7, 1.7)  # as close, but 3 m wide: an obstacle, not a person
LOW_PANEL = (4.0, 0.7, 1.1, 0.9)  # person-wide but 0.9 m tall: a box or a post


def test_the_ceiling_is_no_obstacle_but_a_wall_under_it_is():
    # Pitched down only 10°, so the upper rows see the ceiling 0.5 m above the camera within the grid.
    pose = camera_pose_from_vehicle(np.array([0.0, 0.0, -2.0]), 0.0, 0.0, 0.0, CameraMount(pitch_down_rad=np.radians(10)))
    view = CameraView(INTRINSICS, pose)
    start_ne = pixels_to_floor_ned(START_PX[None], INTRINSICS, pose)[0, :2]
    goal_ne = np.array([7.0, 0.0])
    ceiling = _depth(ceiling_m=2.5, pose=pose)
    assert (ceiling != _depth(pose=pose)).sum() > 1000  # the view does show the ceiling
    assert not any(g.occupied.any() for g in DepthFloor(ceiling, view, start_ne, goal_ne, 0.3, 0.1).grids)
    walled = DepthFloor(_depth(True, ceiling_m=2.5, pose=pose), view, start_ne, goal_ne, 0.3, 0.1).grids[1]
    assert walled.blocked_at(np.array([[WALL_NORTH_M, 0.0]]))[0]


def test_person_sized_things_keep_the_standoff_and_wide_ones_the_clearance():
    start_ne = pixels_to_floor_ned(START_PX[None], INTRINSICS, POSE)[0, :2]
    goal_ne = np.array([7.0, 0.0])
    beside = np.array([[4.0, 0.0], [4.0, -0.2]])  # 0.7 m and 0.9 m from the panels' near edge
    person = DepthFloor(_depth(panels=(PERSON_PANEL,)), VIEW, start_ne, goal_ne, 0.3, 0.1).grids[0]
    assert person.blocked_at(beside).all()
    wide = DepthFloor(_depth(panels=(WIDE_PANEL,)), VIEW, start_ne, goal_ne, 0.3, 0.1).grids[0]
    assert not wide.blocked_at(beside).any() and wide.blocked_at(np.array([[4.0, 0.5]]))[0]
    low = DepthFloor(_depth(panels=(LOW_PANEL,)), VIEW, start_ne, goal_ne, 0.3, 0.1).grids[0]
    assert not low.blocked_at(beside).any() and low.blocked_at(np.array([[4.0, 0.5]]))[0]


def test_goal_person_is_not_an_obstacle_on_the_person_aware_grid():
    goal_ne = np.array([7.0, 0.0])
    start_ne = pixels_to_floor_ned(START_PX[None], INTRINSICS, POSE)[0, :2]
    at_goal = _depth(panels=((6.8, -0.2, 0.2, 1.7),))  # the person's front, 0.2 m before their feet
    grid = DepthFloor(at_goal, VIEW, start_ne, goal_ne, 0.3, 0.1).grids[0]
    assert not collides(np.array([start_ne, goal_ne]), grid)


def test_planner_replans_round_a_person_but_keeps_a_plan_beside_an_obstacle():
    planner = Planner(_straight_line_denoiser, 100, steps=2)
    rgb = np.zeros((120, 160, 3), np.uint8)
    beside_person = planner.plan(rgb, START_PX, GOAL_PX, _depth(panels=(PERSON_PANEL,)), VIEW)
    assert beside_person.source == "astar" and beside_person.collision_free is True
    floor_ne = pixels_to_floor_ned(beside_person.path_px, INTRINSICS, POSE)[:, :2]
    near_edge = np.array([PERSON_PANEL[0], PERSON_PANEL[1]])
    assert np.linalg.norm(floor_ne - near_edge, axis=1).min() > 1.0
    beside_wall = planner.plan(rgb, START_PX, GOAL_PX, _depth(panels=(WIDE_PANEL,)), VIEW)
    assert beside_wall.source == "diffusion" and beside_wall.collision_free is True


def test_fallback_keeps_off_the_edge_and_prefers_floor_the_depth_shows():
    from planner.grid_path import shortest_path
    from planner.depth_astar import EDGE_MARGIN_M, astar_on_grid_px, path_cost_map

    start_ne = pixels_to_floor_ned(START_PX[None], INTRINSICS, POSE)[0, :2]
    goal_ne = np.array([7.0, 0.0])
    depth = _depth(True)
    floor = DepthFloor(depth, VIEW, start_ne, goal_ne, 0.3, 0.1)
    grid, seen = floor.grids[1], floor.floor_seen
    in_front, behind, beside = grid.cells_of(np.array([[2.0, 0.0], [5.0, 0.0], [4.0, 2.5]]))
    assert seen[tuple(in_front)] and not seen[tuple(behind)] and seen[tuple(beside)]
    cost = path_cost_map(grid, seen)
    assert cost[tuple(in_front)] == 0.0 and cost[tuple(behind)] > 0.0

    def wall_gap_m(floor_ne):  # how far the path passes beside the wall's end
        near = np.abs(floor_ne[:, 0] - WALL_NORTH_M) < 0.2
        return float(np.abs(floor_ne[near, 1]).min() - WALL_HALF_WIDTH_M)

    cheapest_px = astar_on_grid_px(grid, start_ne, goal_ne, VIEW, seen)
    cheapest_ne = pixels_to_floor_ned(cheapest_px, INTRINSICS, POSE)[:, :2]
    shortest_ne = grid.centres_of(shortest_path(grid.occupied, tuple(grid.cells_of(start_ne)[0]),
                                        tuple(grid.cells_of(goal_ne)[0])))
    assert wall_gap_m(cheapest_ne) >= wall_gap_m(shortest_ne) + EDGE_MARGIN_M / 2


def test_fallback_plans_inside_the_view_before_going_round_what_the_frame_cuts_off():
    from planner.depth_astar import astar_on_grids_px

    start_ne = pixels_to_floor_ned(START_PX[None], INTRINSICS, POSE)[0, :2]
    goal_ne = np.array([7.0, -3.0])
    gap_east_m = (1.5, 3.0)  # a door in a wall that runs out of the frame on both sides
    depth = _depth(panels=((WALL_NORTH_M, -30.0, gap_east_m[0], WALL_HEIGHT_M),
                           (WALL_NORTH_M, gap_east_m[1], 30.0, WALL_HEIGHT_M)))
    floor = DepthFloor(depth, VIEW, start_ne, goal_ne, 0.3, 0.1)

    def in_frame(path_px):
        return bool(((path_px >= 0) & (path_px <= [INTRINSICS.width, INTRINSICS.height + 0.5])).all())

    # On the whole grid the cheapest way runs round the wall's end, past the frame's edge ...
    assert not in_frame(astar_on_grids_px(floor.grids, start_ne, goal_ne, VIEW, floor.floor_seen))
    # ... the fallback takes the door it can see.
    path_px = floor.replan_px()
    assert in_frame(path_px)
    path_ne = pixels_to_floor_ned(path_px, INTRINSICS, POSE)[:, :2]
    at_wall = path_ne[np.argmin(np.abs(path_ne[:, 0] - WALL_NORTH_M)), 1]
    assert gap_east_m[0] < at_wall < gap_east_m[1] and not collides(path_ne, floor.grids[1])
