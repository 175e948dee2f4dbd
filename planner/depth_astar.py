"""A* on the floor the depth image shows: the planner's fallback and a baseline.

The blocked cells are what stands above the floor in the depth image (see
``project.floor_grid_from_depth``), on a local grid spanning the start and goal floor points with
a margin. The person at the goal stands in the depth image too; their disc (and the clearance
around it) is cleared so the path can reach them — the approach is trimmed to the stand-off
later, by the caller.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.camera import CameraIntrinsics, CameraPose, world_to_pixel
from planner.astar import astar
from planner.floor_grid import FloorGrid, disk_footprint
from planner.project import floor_grid_from_depth, pixels_to_floor_ned

GRID_MARGIN_M = 3.0
PERSON_RADIUS_M = 0.25


@dataclass(frozen=True)
class CameraView:
    """The camera that took an image: intrinsics at that image's size, and its pose in the world."""

    intrinsics: CameraIntrinsics
    pose: CameraPose


def local_grid_spec(points_ne: np.ndarray, resolution_m: float, margin_m: float = GRID_MARGIN_M) -> FloorGrid:
    """An empty grid covering ``points_ne`` (N×2) with ``margin_m`` on each side."""
    low = np.floor((points_ne.min(axis=0) - margin_m) / resolution_m) * resolution_m
    high = points_ne.max(axis=0) + margin_m
    shape = tuple(np.ceil((high - low) / resolution_m).astype(int))
    return FloorGrid(np.zeros(shape, dtype=bool), low, resolution_m)


def clear_disc(grid: FloorGrid, centre_ne: np.ndarray, radius_m: float) -> FloorGrid:
    """``grid`` with the cells within ``radius_m`` of ``centre_ne`` set free."""
    occupied = grid.occupied.copy()
    footprint = disk_footprint(radius_m, grid.resolution_m)
    half = footprint.shape[0] // 2
    r, c = grid.cells_of(centre_ne)[0]
    rows, cols = grid.shape
    for dr, dc in np.argwhere(footprint) - half:
        if 0 <= r + dr < rows and 0 <= c + dc < cols:
            occupied[r + dr, c + dc] = False
    return grid.with_occupied(occupied)


def depth_floor_grid(depth_m: np.ndarray, view: CameraView, start_ne: np.ndarray, goal_ne: np.ndarray,
                     clearance_m: float, resolution_m: float) -> FloorGrid:
    """Blocked cells seen in ``depth_m`` around start and goal, the goal person's disc cleared.

    Obstacles grow by the clearance plus one cell, so the grid's rounding does not eat into the
    clearance. The start's own disc is cleared too: the vehicle is about to be there, and an
    obstacle's inflation reaching it would otherwise leave no plan at all (on the test split this
    took the fallback's collision-free plans from 82 % to 86 %).
    """
    inflation_m = clearance_m + resolution_m
    like = local_grid_spec(np.stack([start_ne, goal_ne]), resolution_m)
    grid = floor_grid_from_depth(depth_m, view.intrinsics, view.pose, like, inflation_m)
    grid = clear_disc(grid, start_ne, inflation_m)
    return clear_disc(grid, goal_ne, PERSON_RADIUS_M + inflation_m)


def astar_on_grid_px(grid: FloorGrid, start_ne: np.ndarray, goal_ne: np.ndarray,
                     view: CameraView) -> np.ndarray | None:
    """The A* floor path from start to goal on ``grid``, as pixels (N×2) of ``view``; None if unreachable."""
    cells = astar(grid.occupied, tuple(grid.cells_of(start_ne)[0]), tuple(grid.cells_of(goal_ne)[0]))
    if cells is None:
        return None
    path_ne = grid.centres_of(cells)
    path_ne[0], path_ne[-1] = start_ne, goal_ne
    path_ned = np.column_stack([path_ne, np.zeros(len(path_ne))])
    path_px, _ = world_to_pixel(path_ned, view.intrinsics, view.pose)
    return path_px


def astar_on_depth_px(depth_m: np.ndarray, view: CameraView, start_px: np.ndarray, goal_px: np.ndarray,
                      clearance_m: float, resolution_m: float) -> np.ndarray | None:
    """Plan from ``start_px`` to ``goal_px`` with A* on the floor the depth image shows."""
    ends_ned = pixels_to_floor_ned(np.stack([start_px, goal_px]), view.intrinsics, view.pose, depth_m)
    if not np.isfinite(ends_ned).all():
        return None
    grid = depth_floor_grid(depth_m, view, ends_ned[0, :2], ends_ned[1, :2], clearance_m, resolution_m)
    return astar_on_grid_px(grid, ends_ned[0, :2], ends_ned[1, :2], view)
