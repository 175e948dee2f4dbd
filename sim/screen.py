"""Image-plane helpers for the ray-caster: ray directions and screen rectangles.

Ray directions are those of :mod:`sim.render`: through pixel centres, scaled so their
camera-frame z is 1 (distance along them is z-depth), as three world-frame arrays.
"""
from __future__ import annotations

import numpy as np

from perception.camera import CameraIntrinsics, CameraPose

NEAR_M = 0.02
# The 12 edges of a bounding box whose 8 corners are numbered by bits (x, y, z) = (4, 2, 1).
_BOX_EDGES = np.array([(i, i | bit) for i in range(8) for bit in (1, 2, 4) if not i & bit])

Rect = tuple[int, int, int, int]   # rows r0..r1, columns c0..c1 (end exclusive)


def ray_directions(pose: CameraPose, x_cam: np.ndarray, y_cam: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World directions (north, east, down arrays) of camera rays (x_cam, y_cam, 1)."""
    rot = pose.world_from_camera.astype(np.float32)
    return tuple(rot[axis, 0] * x_cam + rot[axis, 1] * y_cam + rot[axis, 2]
                 for axis in range(3))


def screen_rects(intrinsics: CameraIntrinsics, corners_ned: np.ndarray,
                 pose: CameraPose) -> np.ndarray:
    """Pixel rectangles (N×4: r0, r1, c0, c1) that bounding boxes (N×8×3) project to.

    The rectangles are not clipped to the image (but reach at most one image size past each
    side), so a body's share outside the image can be measured; an empty rectangle (r1 <= r0)
    means out of view. A box reaching behind the camera is cut at the near plane first (where
    its edges cross it), so a tall pillar beside the camera still gets a tight rectangle.
    """
    k = intrinsics
    cam = (corners_ned - pose.position_ned) @ pose.world_from_camera
    z = cam[..., 2]
    front = z > NEAR_M
    rects = np.zeros((len(cam), 4), dtype=np.int64)
    whole = front.all(axis=1)
    if whole.any():
        u = k.fx * cam[whole, :, 0] / z[whole] + k.cx
        v = k.fy * cam[whole, :, 1] / z[whole] + k.cy
        rects[whole] = np.stack([np.floor(v.min(axis=1)), np.ceil(v.max(axis=1)),
                                 np.floor(u.min(axis=1)), np.ceil(u.max(axis=1))], axis=1)
    for index in np.flatnonzero(front.any(axis=1) & ~whole):
        box, ahead = cam[index], front[index]
        a, b = _BOX_EDGES[:, 0], _BOX_EDGES[:, 1]
        crossing = ahead[a] != ahead[b]
        a, b = a[crossing], b[crossing]
        frac = (NEAR_M - box[a, 2]) / (box[b, 2] - box[a, 2])
        points = np.vstack([box[ahead], box[a] + frac[:, None] * (box[b] - box[a])])
        u = k.fx * points[:, 0] / points[:, 2] + k.cx
        v = k.fy * points[:, 1] / points[:, 2] + k.cy
        rects[index] = (np.floor(v.min()), np.ceil(v.max()), np.floor(u.min()), np.ceil(u.max()))
    rects[~front.any(axis=1)] = 0
    low = np.array([-k.height, -k.height, -k.width, -k.width])
    high = np.array([2 * k.height, 2 * k.height, 2 * k.width, 2 * k.width])
    return np.clip(rects, low, high)


def clipped(intrinsics: CameraIntrinsics, rect: np.ndarray) -> Rect | None:
    """A rectangle cut to the image, or None when nothing of it is inside."""
    r0, r1 = max(int(rect[0]), 0), min(int(rect[1]), intrinsics.height)
    c0, c1 = max(int(rect[2]), 0), min(int(rect[3]), intrinsics.width)
    return (r0, r1, c0, c1) if r1 > r0 and c1 > c0 else None


def floor_box_corners(lo_ne: np.ndarray, hi_ne: np.ndarray) -> np.ndarray:
    """The 8 corners (flat, on the floor) of a north/east box, for :func:`screen_rects`."""
    return np.array([[n, e, 0.0] for n in (lo_ne[0], hi_ne[0]) for e in (lo_ne[1], hi_ne[1])
                     for _ in range(2)])
