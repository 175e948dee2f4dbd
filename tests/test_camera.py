import math

import numpy as np

from perception.camera import (CameraIntrinsics, CameraMount, camera_pose_from_vehicle,
                               pixel_to_world, ray_floor_intersection, world_to_pixel)


def test_d455_field_of_view():
    intr = CameraIntrinsics.d455()
    assert math.isclose(math.degrees(intr.hfov_rad), 87.0, abs_tol=1e-6)
    assert (intr.width, intr.height) == (640, 480)


def test_world_pixel_world_round_trip_within_1cm():
    rng = np.random.default_rng(0)
    intr = CameraIntrinsics.d455()
    pose = camera_pose_from_vehicle(np.array([2.0, -1.0, -1.5]), 0.05, -0.03, 0.8, CameraMount())
    points_cam = np.column_stack([rng.uniform(-2, 2, 200), rng.uniform(-1, 1.5, 200), rng.uniform(0.5, 9, 200)])
    points_ned = pose.camera_to_world(points_cam)
    uv, depth = world_to_pixel(points_ned, intr, pose)
    back = pixel_to_world(uv, depth, intr, pose)
    assert np.max(np.linalg.norm(back - points_ned, axis=1)) < 0.01


def test_level_camera_looks_along_heading():
    pose = camera_pose_from_vehicle(np.zeros(3), 0.0, 0.0, math.pi / 2, CameraMount(0, 0, 0, 0.0))
    assert np.allclose(pose.optical_axis_ned, [0.0, 1.0, 0.0], atol=1e-9)  # yaw 90° faces east


def test_pitched_camera_sees_floor_ahead_at_bottom_centre():
    intr = CameraIntrinsics.d455()
    mount = CameraMount(0.0, 0.0, 0.0, math.radians(30))
    pose = camera_pose_from_vehicle(np.array([0.0, 0.0, -1.5]), 0.0, 0.0, 0.0, mount)
    centre = ray_floor_intersection(np.array([[320.0, 240.0]]), intr, pose)[0]
    # The optical axis pitched 30° down from 1.5 m meets the floor 1.5/tan(30°) ahead.
    assert np.allclose(centre, [1.5 / math.tan(math.radians(30)), 0.0, 0.0], atol=1e-9)
    top = ray_floor_intersection(np.array([[320.0, 0.5]]), intr, pose)[0]
    assert np.isnan(top).all()  # the top row looks above the horizon
