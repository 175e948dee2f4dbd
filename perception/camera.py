"""The pinhole camera model: intrinsics, the camera's mount on the vehicle, and the transforms
between pixels, the camera frame and the world.

Frames:

- **world**: local NED (north, east, down) in metres, as MAVLink's ``LOCAL_POSITION_NED``; the
  floor is the plane ``down = floor_down_m`` (0 at home).
- **body**: FRD (forward, right, down), rotated from the world by the vehicle's roll, pitch, yaw
  (aerospace Z-Y-X order, radians).
- **camera**: OpenCV optical frame: x right, y down, z forward along the optical axis.
  A camera with zero pitch looks along body forward; ``pitch_down_rad`` tilts it towards the floor.

Pixels are ``(u, v)`` with ``u`` to the right and ``v`` down, the centre of the top-left pixel at
``(0.5, 0.5)`` (so the image spans ``0..width`` and ``0..height``). **Depth** is z-depth along the
optical axis in metres, as a RealSense reports it; 0 or NaN means "no depth".
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# Columns are the camera's x, y, z axes written in the body frame, for a level camera:
# x_cam = body right, y_cam = body down, z_cam = body forward.
_BODY_FROM_LEVEL_CAMERA = np.array([[0.0, 0.0, 1.0],
                                    [1.0, 0.0, 0.0],
                                    [0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels for an image of ``width`` × ``height``."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_rad: float) -> "CameraIntrinsics":
        """Square pixels, principal point at the image centre, the given horizontal field of view."""
        fx = (width / 2.0) / math.tan(hfov_rad / 2.0)
        return cls(width, height, fx, fx, width / 2.0, height / 2.0)

    @classmethod
    def d455(cls, width: int = 640, height: int = 480) -> "CameraIntrinsics":
        """RealSense D455-like: 87° horizontal field of view, square pixels.

        The D455's depth imager is 87°×58° on its native 16:10 sensor; at 4:3 with square pixels
        the same horizontal field gives about 71° vertically.
        """
        return cls.from_fov(width, height, math.radians(87.0))

    @property
    def hfov_rad(self) -> float:
        return 2.0 * math.atan(self.width / (2.0 * self.fx))

    @property
    def matrix(self) -> np.ndarray:
        """The 3×3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, width: int, height: int) -> "CameraIntrinsics":
        """The same camera seen through an image resized to ``width`` × ``height``."""
        sx, sy = width / self.width, height / self.height
        return CameraIntrinsics(width, height, self.fx * sx, self.fy * sy, self.cx * sx, self.cy * sy)

    def rays_cam(self, uv_px: np.ndarray) -> np.ndarray:
        """Directions (N×3, z = 1) in the camera frame through pixels ``uv_px`` (N×2)."""
        uv_px = np.asarray(uv_px, dtype=float).reshape(-1, 2)
        x = (uv_px[:, 0] - self.cx) / self.fx
        y = (uv_px[:, 1] - self.cy) / self.fy
        return np.stack([x, y, np.ones_like(x)], axis=1)

    def unproject(self, uv_px: np.ndarray, depth_m: np.ndarray | float) -> np.ndarray:
        """Camera-frame points (N×3) at z-depth ``depth_m`` behind pixels ``uv_px`` (N×2)."""
        rays = self.rays_cam(uv_px)
        return rays * np.asarray(depth_m, dtype=float).reshape(-1, 1)

    def project(self, points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (N×2) and z-depths (N,) of camera-frame points (N×3); depth ≤ 0 is behind."""
        points_cam = np.asarray(points_cam, dtype=float).reshape(-1, 3)
        z = points_cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.fx * points_cam[:, 0] / z + self.cx
            v = self.fy * points_cam[:, 1] / z + self.cy
        return np.stack([u, v], axis=1), z


@dataclass(frozen=True)
class CameraMount:
    """Where the camera sits on the vehicle (body FRD, metres) and how far it is pitched down."""

    forward_m: float = 0.10
    right_m: float = 0.0
    down_m: float = 0.05
    pitch_down_rad: float = math.radians(30.0)

    @property
    def offset_body_m(self) -> np.ndarray:
        return np.array([self.forward_m, self.right_m, self.down_m])

    @property
    def body_from_camera(self) -> np.ndarray:
        """Rotation taking camera-frame vectors to body-frame vectors."""
        # Tilting the optical axis down is a negative pitch about the body's right (y) axis.
        return rotation_y(-self.pitch_down_rad) @ _BODY_FROM_LEVEL_CAMERA


def rotation_x(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rotation_y(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotation_z(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def world_from_body(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """Rotation taking body FRD vectors to world NED vectors (aerospace Z-Y-X Euler angles)."""
    return rotation_z(yaw_rad) @ rotation_y(pitch_rad) @ rotation_x(roll_rad)


@dataclass(frozen=True)
class CameraPose:
    """The camera's optical centre in the world (NED, m) and its orientation."""

    position_ned: np.ndarray
    world_from_camera: np.ndarray = field(repr=False)

    def camera_to_world(self, points_cam: np.ndarray) -> np.ndarray:
        points_cam = np.asarray(points_cam, dtype=float).reshape(-1, 3)
        return points_cam @ self.world_from_camera.T + np.asarray(self.position_ned, dtype=float)

    def world_to_camera(self, points_ned: np.ndarray) -> np.ndarray:
        points_ned = np.asarray(points_ned, dtype=float).reshape(-1, 3)
        return (points_ned - np.asarray(self.position_ned, dtype=float)) @ self.world_from_camera

    @property
    def optical_axis_ned(self) -> np.ndarray:
        return self.world_from_camera[:, 2].copy()


def camera_pose_from_vehicle(vehicle_position_ned: np.ndarray, roll_rad: float, pitch_rad: float,
                             yaw_rad: float, mount: CameraMount = CameraMount()) -> CameraPose:
    """The camera's pose in the world for a vehicle at ``vehicle_position_ned`` with that attitude."""
    world_from_body_rot = world_from_body(roll_rad, pitch_rad, yaw_rad)
    position_ned = np.asarray(vehicle_position_ned, dtype=float) + world_from_body_rot @ mount.offset_body_m
    return CameraPose(position_ned, world_from_body_rot @ mount.body_from_camera)


def pixel_to_world(uv_px: np.ndarray, depth_m: np.ndarray | float, intrinsics: CameraIntrinsics,
                   pose: CameraPose) -> np.ndarray:
    """World NED points (N×3) seen at pixels ``uv_px`` (N×2) with z-depths ``depth_m``."""
    return pose.camera_to_world(intrinsics.unproject(uv_px, depth_m))


def world_to_pixel(points_ned: np.ndarray, intrinsics: CameraIntrinsics,
                   pose: CameraPose) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (N×2) and z-depths (N,) of world points; a depth ≤ 0 means behind the camera."""
    return intrinsics.project(pose.world_to_camera(points_ned))


def ray_floor_intersection(uv_px: np.ndarray, intrinsics: CameraIntrinsics, pose: CameraPose,
                           floor_down_m: float = 0.0) -> np.ndarray:
    """Where each pixel's ray meets the floor plane ``down = floor_down_m`` (N×3 NED).

    Rays that never reach the floor (level or pointing up) give NaN rows.
    """
    rays_ned = intrinsics.rays_cam(uv_px) @ pose.world_from_camera.T
    height_above_floor_m = floor_down_m - float(pose.position_ned[2])
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = height_above_floor_m / rays_ned[:, 2]
    scale = np.where(scale > 0, scale, np.nan)
    return np.asarray(pose.position_ned, dtype=float) + rays_ned * scale[:, None]
