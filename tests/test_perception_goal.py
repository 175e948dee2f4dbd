"""Oracle detection plus target selection on rendered frames puts the goal on the person.

"True position": the goal is measured at the box centre pixel, so it is compared with the point
of the person's vertical axis (through ``position_ned``, the point between the feet) at the
height where the box-centre ray passes that axis. Horizontally that is exactly the person's
``position_ned``; the height only removes the part of the error that is merely "which height
on the body" the box centre happens to look at.
"""
import math

import numpy as np
import pytest

from perception.camera import CameraIntrinsics, CameraMount, camera_pose_from_vehicle
from perception.detectors import OracleDetector, OracleNoise
from perception.target import select_target
from sim.render import Renderer
from sim.world import Arena, Occluder, Person, Site, World

INTRINSICS = CameraIntrinsics.d455()
MAX_RANGE_M = 8.0

PEOPLE = (
    Person("doctor", "doctor", np.array([4.0, -1.0, 0.0]), heading_rad=math.pi),
    # Legs hidden by a low hedge: only the upper body is seen.
    Person("victim", "victim", np.array([7.0, 2.0, 0.0]), heading_rad=2.0, height_m=1.65),
    Person("bystander", "bystander", np.array([2.5, 2.5, 0.0]), heading_rad=-2.0),
    # Walks west across the view during the frames.
    Person("walker", "walker", np.array([6.0, 3.0, 0.0]), path_ned=np.array([[6.0, -4.0, 0.0]]),
           speed_mps=1.0),
)
# Where each role is expected: where they stand, and the middle of the walker's walk.
SITES = {p.role: Site(p.role, p.position_ned) for p in PEOPLE}
SITES["walker"] = Site("walker", np.array([6.0, -0.5, 0.0]))
WORLD = World("goal_test", Arena(-5.0, 15.0, -8.0, 8.0, 4.0), np.zeros(3), SITES,
              occluders=(Occluder("vegetation", np.array([6.0, 1.8]), np.array([0.8, 2.2, 0.9])),),
              people=PEOPLE)

# (north, east, yaw in degrees, time in seconds): the vehicle at 1.5 m looking around.
VEHICLE_POSES = [(0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 20.0, 2.0), (-1.0, 1.0, -10.0, 4.0),
                 (1.5, -0.5, 15.0, 6.0), (-2.0, 2.5, 5.0, 8.0)]


def _true_goal_ned(position_ned, pose, goal_px):
    """The point of the person's vertical axis closest to the ray through ``goal_px``."""
    ray_ned = INTRINSICS.rays_cam(goal_px[None, :])[0] @ pose.world_from_camera.T
    camera_ned = np.asarray(pose.position_ned, dtype=float)
    offset_ne = position_ned[:2] - camera_ned[:2]
    # Along the ray, the horizontal distance to the axis is least where the ray's horizontal
    # projection passes the axis' foot.
    scale = float(offset_ne @ ray_ned[:2] / (ray_ned[:2] @ ray_ned[:2]))
    return np.array([position_ned[0], position_ned[1], camera_ned[2] + scale * ray_ned[2]])


@pytest.fixture(scope="module")
def goals():
    renderer = Renderer(WORLD, INTRINSICS, seed=3)
    oracle = OracleDetector(OracleNoise(), seed=5)
    rows = []
    for north, east, yaw_deg, t_s in VEHICLE_POSES:
        pose = camera_pose_from_vehicle(np.array([north, east, -1.5]), 0.0, 0.0, math.radians(yaw_deg),
                                        CameraMount())
        frame = renderer.render(pose, t_s)
        detections = oracle.detect(frame.rgb, ground_truth=frame.people)
        for person in frame.people:
            if person.distance_m > MAX_RANGE_M or person.visible_fraction < oracle.noise.min_visible_fraction:
                continue
            goal = select_target(detections, frame.depth_m, INTRINSICS, pose,
                                 expected_ned=WORLD.sites[person.role].position_ned)
            rows.append((person, goal, pose))
    return rows


def test_goal_is_within_0_15m_of_the_person_median(goals):
    errors = []
    for person, goal, pose in goals:
        if goal is None or goal.detection.label != person.name:
            continue
        truth = _true_goal_ned(np.asarray(person.position_ned, dtype=float), pose, goal.goal_px)
        errors.append(float(np.linalg.norm(goal.goal_ned - truth)))
    assert len(errors) >= 12
    assert np.median(errors) <= 0.15
    assert np.percentile(errors, 90) <= 0.4


def test_the_person_at_the_expected_place_is_chosen(goals):
    chosen = [goal is not None and goal.detection.label == person.name for person, goal, _ in goals]
    # Only the oracle's seeded misses (5 %) may leave a person unchosen.
    assert sum(chosen) >= 0.85 * len(chosen)
    assert all(goal.method == "depth" for _, goal, _ in goals if goal is not None)
