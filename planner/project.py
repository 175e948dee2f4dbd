"""Between the image and the floor: pixel paths → world NED, and floor-collision checks.

A plan is a path on the floor seen in the image. Each pixel's ray meets the floor plane (or, with
a depth image, the surface the depth shows where that surface is the floor); the vehicle flies
the (north, east) of those points. A plan is collision-free when its floor projection, sampled
densely, stays out of the blocked cells of a :class:`FloorGrid`.
"""
from __future__ import annotations

import numpy as np

from perception.camera import CameraIntrinsics, CameraPose, pixel_to_world, ray_floor_intersection, world_to_pixel
from planner.floor_grid import FloorGrid

FLOOR_TOLERANCE_M = 0.15  # a depth point this close to the floor plane is floor
COLLISION_STEP_M = 0.05


def sample_depth(depth_m: np.ndarray, uv_px: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    """Depth (N,) at pixels ``uv_px`` of an image of ``intrinsics``' size, from a depth map of any size."""
    uv_px = np.asarray(uv_px, dtype=float).reshape(-1, 2)
    rows, cols = depth_m.shape
    u = np.clip((uv_px[:, 0] * cols / intrinsics.width).astype(int), 0, cols - 1)
    v = np.clip((uv_px[:, 1] * rows / intrinsics.height).astype(int), 0, rows - 1)
    return depth_m[v, u].astype(float)


def pixels_to_floor_ned(uv_px: np.ndarray, intrinsics: CameraIntrinsics, pose: CameraPose,
                        depth_m: np.ndarray | None = None, floor_down_m: float = 0.0) -> np.ndarray:
    """Floor points (N×3 NED) under pixels ``uv_px``; NaN rows where the ray misses the floor.

    With ``depth_m``, pixels whose depth shows the floor use it (it absorbs small errors in the
    camera's pitch); pixels on obstacles or without depth use the floor plane.
    """
    points_ned = ray_floor_intersection(uv_px, intrinsics, pose, floor_down_m)
    if depth_m is None:
        return points_ned
    depth = sample_depth(depth_m, uv_px, intrinsics)
    valid = np.isfinite(depth) & (depth > 0)
    seen_ned = pixel_to_world(uv_px, np.where(valid, depth, 1.0), intrinsics, pose)
    on_floor = valid & (np.abs(seen_ned[:, 2] - floor_down_m) < FLOOR_TOLERANCE_M)
    points_ned[on_floor] = seen_ned[on_floor]
    points_ned[on_floor, 2] = floor_down_m
    return points_ned


def densify(points: np.ndarray, step: float) -> np.ndarray:
    """The polyline ``points`` (N×D) resampled so consecutive points are at most ``step`` apart."""
    points = np.asarray(points, dtype=float)
    dense = [points[:1]]
    for a, b in zip(points[:-1], points[1:]):
        count = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        dense.append(a + (b - a) * (np.arange(1, count + 1) / count)[:, None])
    return np.concatenate(dense)


def collides(path_ne: np.ndarray, grid: FloorGrid, step_m: float = COLLISION_STEP_M) -> bool:
    """True when the floor path (N×2 north, east) enters a blocked cell, leaves the grid, or is undefined."""
    path_ne = np.asarray(path_ne, dtype=float)
    if len(path_ne) == 0 or not np.isfinite(path_ne).all():
        return True
    return bool(grid.blocked_at(densify(path_ne, step_m)).any())


def depth_points_ned(depth_m: np.ndarray, intrinsics: CameraIntrinsics, pose: CameraPose) -> np.ndarray:
    """Every point (N×3 NED) the depth image measures; ``intrinsics`` at any image size."""
    rows, cols = depth_m.shape
    v, u = np.mgrid[0:rows, 0:cols]
    uv_px = np.stack([u.ravel() + 0.5, v.ravel() + 0.5], axis=1)
    depth = depth_m.ravel().astype(float)
    valid = np.isfinite(depth) & (depth > 0)
    return pixel_to_world(uv_px[valid], depth[valid], intrinsics.scaled(cols, rows), pose)


def seen_cells(points_ned: np.ndarray, like: FloorGrid) -> np.ndarray:
    """A boolean map of ``like``'s shape: the cells holding at least one of ``points_ned``."""
    cells = like.cells_of(points_ned[:, :2])
    cells = cells[like.inside(cells)]
    seen = np.zeros(like.shape, dtype=bool)
    seen[cells[:, 0], cells[:, 1]] = True
    return seen


def floor_cells_in_view(grid: FloorGrid, intrinsics: CameraIntrinsics, pose: CameraPose) -> np.ndarray:
    """A boolean map of ``grid``'s shape: the cells whose centre on the floor falls inside the
    image, in front of the camera (seen or hidden behind something: this is the view, not the depth)."""
    rows, cols = grid.shape
    cells = np.stack(np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij"), axis=-1).reshape(-1, 2)
    centres = grid.centres_of(cells)
    uv, depth = world_to_pixel(np.column_stack([centres, np.zeros(len(centres))]), intrinsics, pose)
    inside = (depth > 0.1) & (uv[:, 0] >= 0.5) & (uv[:, 0] <= intrinsics.width - 0.5) \
        & (uv[:, 1] >= 0.5) & (uv[:, 1] <= intrinsics.height)
    return inside.reshape(rows, cols)
