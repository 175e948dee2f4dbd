"""A proximity guard fed by the depth image: how close is anything standing in the way.

The approach aims at a goal that perception estimated, and an estimate can be wrong (a false
positive, a lagging track, a drifted pose). The depth image is not an estimate of where the
person is: the person's body shows in it whether or not the detector found them. So the
behaviours that close in on a person also measure the nearest point standing above the floor
within a cone around the direction of travel, and stop when it is inside the stand-off.
Only points within ``NEAR_GOAL_M`` of the tracked goal count: walls, desks and pillars the
planner routes around must not stop the vehicle, and a goal estimate that is wrong by up to
that much still has the person's body inside the region that is watched. And only points in
the flight band count (from ``BAND_BELOW_M`` under the flight altitude up to ``BELOW_CEILING_M``):
a standing body's trunk and head are there, while a waist-high crate in front of the person is
flown over and must not stop the vehicle short of them. Of what is in the band, only columns
that reach up to within ``BODY_TOP_BELOW_M`` of the flight altitude count as a body: an adult
standing (1.55-1.9 m) does, while the top of a hedge or a car's bonnet just inside the band does
not. Those are obstacles, kept off by the obstacle map's clearance, and the person behind a
hedge must not read as standing on its near side. A child or a seated person shorter than that
is left to the detector and the goal estimate, like a person lying on the floor.

The points are kept in the world frame from the last frame that had depth, so a camera
dropout (a frame without depth) does not blind the guard: for up to ``MEMORY_S`` the last
points seen are measured from where the vehicle is now.
"""
from __future__ import annotations

import math

import numpy as np

from mission.context import Frame
from perception.camera import CameraIntrinsics, pixel_to_world

# Points lower than this under the flight altitude are flown over (the obstacle map's band,
# perception.obstacle_map.MapConfig.band_m); higher than BELOW_CEILING_M, the ceiling.
BAND_BELOW_M = 0.45
BELOW_CEILING_M = 2.2
# A body reaches up to at least this far under the flight altitude; columns of points whose top
# stays lower are obstacles (the hedge a victim stands behind), not a person. Columns are
# COLUMN_M square, and a point counts when its column or a neighbouring one is that tall (the
# depth sees the front of the head a little nearer than the chest below it).
BODY_TOP_BELOW_M = 0.2
COLUMN_M = 0.25
# What counts as "in the way": within this angle of the direction of travel.
AHEAD_HALF_ANGLE_RAD = math.radians(35.0)
# Every this many pixels along each image axis: a body spans dozens of pixels at the stand-off.
STRIDE_PX = 3
# Points this old (vehicle seconds) no longer say what is ahead.
MEMORY_S = 3.0
# Where the person may really be, around the goal estimate.
NEAR_GOAL_M = 1.5
# The depth image sees the body's near surface, about this much in front of the person's centre
# (where the stand-off is measured).
BODY_FRONT_M = 0.1


def standing_points_ne(frame: Frame, intrinsics: CameraIntrinsics, altitude_m: float = 1.5) -> np.ndarray | None:
    """The (north, east) of the frame's depth points in the band of a vehicle flying at
    ``altitude_m`` that stand in a column as tall as a body (M×2), or None when the frame has no usable depth (no depth image, or a
    dropout's empty one)."""
    if frame.depth_m is None:
        return None
    depth_m = frame.depth_m[::STRIDE_PX, ::STRIDE_PX]
    v_px, u_px = np.mgrid[0:frame.depth_m.shape[0]:STRIDE_PX, 0:frame.depth_m.shape[1]:STRIDE_PX]
    valid = np.isfinite(depth_m) & (depth_m > 0)
    if not valid.any():
        return None
    uv_px = np.column_stack([u_px[valid], v_px[valid]]).astype(float)
    points_ned = pixel_to_world(uv_px, depth_m[valid], intrinsics, frame.pose)
    height_m = -points_ned[:, 2]
    in_band = (height_m > altitude_m - BAND_BELOW_M) & (height_m < BELOW_CEILING_M)
    points_ne, height_m = points_ned[in_band, :2], height_m[in_band]
    return points_ne[_in_tall_column(points_ne, height_m, altitude_m - BODY_TOP_BELOW_M)]


def _in_tall_column(points_ne: np.ndarray, height_m: np.ndarray, top_m: float) -> np.ndarray:
    """Which points stand in a ``COLUMN_M`` column (or beside one) whose highest point reaches ``top_m``."""
    if len(points_ne) == 0:
        return np.zeros(0, dtype=bool)
    cells = np.floor(points_ne / COLUMN_M).astype(np.int64)
    stride = 1 << 20      # cell indices stay far below this inside any arena
    keys = cells[:, 0] * stride + cells[:, 1]
    tall_keys = np.unique(keys[height_m >= top_m])
    near_tall = np.zeros(len(keys), dtype=bool)
    for d_north in (-1, 0, 1):
        for d_east in (-1, 0, 1):
            near_tall |= np.isin(keys + d_north * stride + d_east, tall_keys)
    return near_tall


def nearest_ahead_m(points_ne: np.ndarray, from_ned: np.ndarray, heading_rad: float,
                    half_angle_rad: float = AHEAD_HALF_ANGLE_RAD) -> float:
    """The horizontal distance from ``from_ned`` to the nearest of ``points_ne`` within
    ``half_angle_rad`` of ``heading_rad`` (0 = north); ``inf`` when there is none."""
    offset_ne = np.asarray(points_ne, dtype=float).reshape(-1, 2) - np.asarray(from_ned, dtype=float)[:2]
    bearing_rad = np.arctan2(offset_ne[:, 1], offset_ne[:, 0])
    off_heading_rad = np.abs((bearing_rad - heading_rad + math.pi) % (2 * math.pi) - math.pi)
    ahead = offset_ne[off_heading_rad <= half_angle_rad]
    return float(np.min(np.linalg.norm(ahead, axis=1))) if len(ahead) else math.inf


class DepthProximity:
    """The standing points of the latest frame with depth, measured from the vehicle."""

    def __init__(self, intrinsics: CameraIntrinsics, altitude_m: float = 1.5) -> None:
        self.intrinsics = intrinsics
        self.altitude_m = altitude_m
        self._frame: Frame | None = None
        self._points_ne: np.ndarray | None = None
        self._seen_s = -math.inf

    def nearest_ahead_m(self, frame: Frame | None, position_ned: np.ndarray, heading_rad: float,
                        now_s: float, goal_ned: np.ndarray) -> float:
        """What :func:`nearest_ahead_m` says of the newest depth points within ``NEAR_GOAL_M``
        of ``goal_ned`` (``inf`` if they are too old)."""
        if frame is not None and frame is not self._frame:
            self._frame = frame
            points_ne = standing_points_ne(frame, self.intrinsics, self.altitude_m)
            if points_ne is not None:
                self._points_ne, self._seen_s = points_ne, frame.time_s
        if self._points_ne is None or now_s - self._seen_s > MEMORY_S:
            return math.inf
        near_goal = np.linalg.norm(self._points_ne - np.asarray(goal_ned, dtype=float)[:2], axis=1) <= NEAR_GOAL_M
        return nearest_ahead_m(self._points_ne[near_goal], position_ned, heading_rad)


    def inside_standoff_m(self, frame: Frame | None, position_ned: np.ndarray, velocity_ned: np.ndarray,
                          yaw_rad: float, now_s: float, goal_ned: np.ndarray, standoff_m: float) -> float | None:
        """How near a body stands in the direction of travel when it is inside the stand-off
        (less ``BODY_FRONT_M``: depth sees the front of the body, the stand-off is to its axis);
        ``None`` when nothing is."""
        heading_rad = travel_heading_rad(velocity_ned, yaw_rad)
        ahead_m = self.nearest_ahead_m(frame, position_ned, heading_rad, now_s, goal_ned)
        return ahead_m if ahead_m < standoff_m - BODY_FRONT_M else None


def travel_heading_rad(velocity_ned: np.ndarray, yaw_rad: float, moving_mps: float = 0.05) -> float:
    """The direction the vehicle moves in, or the camera's heading while it hovers."""
    velocity_ned = np.asarray(velocity_ned, dtype=float)
    if float(np.linalg.norm(velocity_ned[:2])) > moving_mps:
        return float(np.arctan2(velocity_ned[1], velocity_ned[0]))
    return float(yaw_rad)
