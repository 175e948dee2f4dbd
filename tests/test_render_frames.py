"""The renderer: depth geometry, ground-truth person boxes, occlusion, seeds, camera poses."""
import math

import numpy as np
import pytest

from perception.camera import (CameraIntrinsics, CameraMount, CameraPose, camera_pose_from_vehicle,
                               world_to_pixel)
from sim.render import Renderer
from sim.world import parse_world

SMALL = CameraIntrinsics.d455().scaled(160, 120)


def world(obstacles=(), occluders=(), people=(), environment="indoor"):
    return parse_world({
        "environment": environment,
        "arena": {"north_min": -2, "north_max": 20, "east_min": -6, "east_max": 6,
                  "ceiling_m": 5},
        "home_ned": [0, 0], "sites": {},
        "obstacles": list(obstacles), "occluders": list(occluders), "people": list(people),
    })


def level_pose(north=0.0, east=0.0, altitude=1.5, yaw=0.0, pitch_down_deg=0.0):
    return camera_pose_from_vehicle(np.array([north, east, -altitude]), 0.0, 0.0, yaw,
                                    CameraMount(0.0, 0.0, 0.0, math.radians(pitch_down_deg)))


PERSON = {"name": "vic", "role": "victim", "position_ned": [6, 0], "heading_deg": 180}


def test_depth_of_box_face_matches_geometry():
    box = {"type": "box", "centre_ne": [5.5, 0.3], "size_m": [1, 2, 3]}   # face at north 5.0
    frame = Renderer(world([box]), CameraIntrinsics.d455(), seed=0).render(level_pose(), 0.0)
    assert frame.depth_m.dtype == np.float32 and frame.depth_m.shape == (480, 640)
    # The face spans east -0.7..1.3 and heights 0..3; the camera looks north from 1.5 m.
    face = world_to_pixel(np.array([[5.0, -0.6, -0.2], [5.0, 1.2, -2.8]]),
                          CameraIntrinsics.d455(), level_pose())[0]
    u0, v1 = np.ceil(face[0]).astype(int)
    u1, v0 = np.floor(face[1]).astype(int)
    patch = frame.depth_m[v0:v1, u0:u1]
    assert patch.size > 1000
    assert np.max(np.abs(patch - 5.0)) < 0.01
    # The floor just below the face is farther: 1.5 m down at the bottom row.
    floor_pixel = frame.depth_m[479, 320]
    expected = 1.5 / ((479.5 - 240) / CameraIntrinsics.d455().fy)
    assert abs(floor_pixel - expected) < 0.01 * expected


def test_frame_types_and_shapes():
    frame = Renderer(world(people=[PERSON]), SMALL, seed=3).render(level_pose(), 0.0)
    assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == (120, 160, 3)
    assert frame.depth_m.shape == (120, 160)
    assert [p.name for p in frame.people] == ["vic"]
    assert frame.people[0].role == "victim" and frame.people[0].box_xyxy_px.shape == (4,)
    # Not a flat mask: the image has texture and shading.
    assert frame.rgb.std() > 10 and len(np.unique(frame.rgb.reshape(-1, 3), axis=0)) > 500


def test_person_box_contains_head_and_feet():
    intr = CameraIntrinsics.d455()
    pose = camera_pose_from_vehicle(np.array([1.0, 0.5, -1.5]), 0.0, 0.0, 0.1, CameraMount())
    person = dict(PERSON, height_m=1.8)
    frame = Renderer(world(people=[person]), intr, seed=1).render(pose, 0.0)
    (box,) = frame.people
    head_feet = world_to_pixel(np.array([[6, 0, -1.8], [6, 0, 0.0]]), intr, pose)[0]
    x0, y0, x1, y1 = box.box_xyxy_px
    for u, v in head_feet:
        assert x0 <= u <= x1 and y0 <= v <= y1
    # Tight: the box is about as tall as head-to-feet and no more than half as wide.
    height_px = head_feet[1, 1] - head_feet[0, 1]
    assert height_px * 0.97 <= y1 - y0 <= height_px * 1.1
    assert (x1 - x0) < 0.5 * (y1 - y0)
    assert box.visible_fraction > 0.98
    assert abs(box.distance_m - math.hypot(6 - 1.1, 0.5 + 0.01)) < 0.1
    # The depth at the body's middle is that of the body's axis, less the body's half depth.
    u, v = int((x0 + x1) / 2), int((y0 + y1) / 2)
    axis_depth = world_to_pixel(np.array([[6, 0, -0.9]]), intr, pose)[1][0]
    assert 0.0 < axis_depth - frame.depth_m[v, u] < 0.3


def test_occluder_lowers_visible_fraction():
    hedge = {"type": "vegetation", "centre_ne": [4, 0], "size_m": [0.8, 3, 1.3]}
    renderer_open = Renderer(world(people=[PERSON]), SMALL, seed=0)
    renderer_hidden = Renderer(world(occluders=[hedge], people=[PERSON]), SMALL, seed=0)
    pose = level_pose(altitude=1.0)
    seen = renderer_open.render(pose, 0.0).people[0].visible_fraction
    hidden = renderer_hidden.render(pose, 0.0).people[0]
    assert seen > 0.95
    assert 0.05 < hidden.visible_fraction < 0.6       # the head shows above the hedge
    assert hidden.visible_box_xyxy_px[3] < hidden.box_xyxy_px[3]
    wall = {"type": "box", "centre_ne": [4, 0], "size_m": [0.3, 3, 2.5]}
    blocked = Renderer(world(obstacles=[wall], people=[PERSON]), SMALL, seed=0).render(pose, 0)
    assert blocked.people[0].visible_fraction == 0.0


def test_leaving_the_image_lowers_visible_fraction():
    renderer = Renderer(world(people=[PERSON]), SMALL, seed=0)
    # The half field of view is 43.5°: turning that far puts the body's axis on the edge.
    people = [renderer.render(level_pose(yaw=math.radians(y)), 0.0).people
              for y in (0, 43.5, 70)]
    assert people[0][0].visible_fraction > 0.95
    assert 0.2 < people[1][0].visible_fraction < 0.8
    assert people[1][0].box_xyxy_px[0] == 0.0        # the box is clipped at the image edge
    assert people[2] == []                           # entirely out of view: not reported


def test_deterministic_by_seed():
    w = world(obstacles=[{"type": "cylinder", "centre_ne": [5, 1], "radius_m": 0.4,
                          "height_m": 2}],
              occluders=[{"type": "vegetation", "centre_ne": [4, -1.5], "size_m": [1, 1.5, 1]}],
              people=[dict(PERSON, hair="long", build=1.2)], environment="outdoor")
    pose = level_pose(pitch_down_deg=20)
    a = Renderer(w, SMALL, seed=7).render(pose, 1.0)
    b = Renderer(w, SMALL, seed=7).render(pose, 1.0)
    c = Renderer(w, SMALL, seed=8).render(pose, 1.0)
    assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth_m, b.depth_m)
    assert not np.array_equal(a.rgb, c.rgb)
    assert np.array_equal(a.depth_m, c.depth_m)      # the seed changes looks, not geometry


def test_straight_down_camera():
    down = CameraMount(0.0, 0.0, 0.0, math.radians(90))
    pose = camera_pose_from_vehicle(np.array([6.0, 0.0, -3.0]), 0.0, 0.0, 0.0, down)
    frame = Renderer(world(people=[PERSON]), SMALL, seed=2).render(pose, 0.0)
    assert abs(frame.depth_m[5, 5] - 3.0) < 0.01               # the floor, 3 m below
    (box,) = frame.people
    # Seen from above the person is in the middle, nearer than the floor.
    u, v = (box.box_xyxy_px[:2] + box.box_xyxy_px[2:]) / 2
    assert abs(u - 80) < 12 and abs(v - 60) < 12
    assert frame.depth_m[int(v), int(u)] < 2.9
    assert box.visible_fraction > 0.9


def test_walking_person_moves_between_frames():
    walker = dict(PERSON, path_ned=[[6, 3]], speed_mps=1.0)
    renderer = Renderer(world(people=[walker]), SMALL, seed=0)
    first = renderer.render(level_pose(), 0.0).people[0].box_xyxy_px
    later = renderer.render(level_pose(), 2.0).people[0].box_xyxy_px
    assert later[0] > first[0] + 10        # walked east: to the right in the image


@pytest.mark.parametrize("size", [(64, 64), (512, 512)])
def test_other_resolutions(size):
    intr = CameraIntrinsics.d455().scaled(*size)
    frame = Renderer(world(people=[PERSON]), intr, seed=0).render(level_pose(), 0.0)
    assert frame.rgb.shape == (size[1], size[0], 3)
    assert frame.people and frame.people[0].visible_fraction > 0.9


def test_pose_with_arbitrary_rotation_matrix():
    rot = camera_pose_from_vehicle(np.zeros(3), 0.2, -0.1, 2.0, CameraMount()).world_from_camera
    pose = CameraPose(np.array([5.0, 0.0, -2.0]), rot)
    frame = Renderer(world(), SMALL, seed=0).render(pose, 0.0)
    assert np.all(frame.depth_m > 0)       # indoors every ray meets floor, wall or ceiling


def test_camera_of_a_landed_vehicle_below_the_floor_plane():
    # The mount hangs 5 cm under the body: on the ground the camera is at down = +0.05.
    pose = camera_pose_from_vehicle(np.zeros(3), 0.0, 0.0, 0.0, CameraMount())
    frame = Renderer(world(people=[PERSON]), SMALL, seed=0).render(pose, 0.0)
    assert np.all(frame.depth_m >= 0.0) and np.isfinite(frame.depth_m).all()
    # Pitched 30° down from the floor, it sees the person's legs; the rest is above the image.
    (box,) = frame.people
    assert 0.1 < box.visible_fraction < 0.6 and box.box_xyxy_px[1] == 0.0
    assert frame.pose is pose


def test_camera_outside_the_arena_still_renders():
    # A vehicle that left the geofence: the frame is odd but well formed.
    frame = Renderer(world(people=[PERSON]), SMALL, seed=0).render(level_pose(north=-4.0), 0.0)
    assert frame.rgb.shape == (120, 160, 3)
    assert np.all(np.isfinite(frame.depth_m)) and np.all(frame.depth_m >= 0.0)


def test_lying_person_is_long_and_low():
    lying = dict(PERSON, heading_deg=90, posture="lying")        # head to the east
    renderer = Renderer(world(people=[lying]), CameraIntrinsics.d455(), seed=0)
    side = renderer.render(level_pose(), 0.0)
    (box,) = side.people
    x0, y0, x1, y1 = box.box_xyxy_px
    assert (x1 - x0) > 3 * (y1 - y0)                    # lying across the view
    head = world_to_pixel(np.array([[6, 0.8, -0.1]]), CameraIntrinsics.d455(), level_pose())[0][0]
    feet = world_to_pixel(np.array([[6, -0.8, -0.1]]), CameraIntrinsics.d455(), level_pose())[0][0]
    assert x0 <= feet[0] < head[0] <= x1
    # Nothing of the body is higher than about 0.3 m above the floor.
    top = world_to_pixel(np.array([[6, 0, -0.32]]), CameraIntrinsics.d455(), level_pose())[0][0]
    assert y0 >= top[1] - 2
