"""Goal measurement and target choice on synthetic depth images of cylinder people."""
import math

import numpy as np
import pytest

from perception.camera import CameraIntrinsics, CameraMount, camera_pose_from_vehicle, world_to_pixel
from perception.detectors import Detection
from perception.target import GoalConfig, box_depth_m, estimate_goal, select_target

INTRINSICS = CameraIntrinsics.d455()
POSE = camera_pose_from_vehicle(np.array([0.0, 0.0, -1.5]), 0.0, 0.0, math.radians(10.0), CameraMount())
RADIUS_M, HEIGHT_M = 0.2, 1.75
CONFIG = GoalConfig(body_depth_m=RADIUS_M)


def _render(people_ne):
    """Z-depth of the floor and of vertical cylinder people; a mask per person."""
    u, v = np.meshgrid(np.arange(INTRINSICS.width) + 0.5, np.arange(INTRINSICS.height) + 0.5)
    rays_ned = INTRINSICS.rays_cam(np.column_stack([u.ravel(), v.ravel()])) @ POSE.world_from_camera.T
    origin = POSE.position_ned
    # Rays have camera z = 1, so the ray parameter is the z-depth.
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(rays_ned[:, 2] > 0, -origin[2] / rays_ned[:, 2], np.inf)
    owner = np.full(depth.shape, -1)
    for index, centre_ne in enumerate(people_ne):
        d_ne, o_ne = rays_ned[:, :2], origin[:2] - np.asarray(centre_ne)
        a, b, c = (d_ne ** 2).sum(1), 2 * (d_ne * o_ne).sum(1), (o_ne ** 2).sum() - RADIUS_M ** 2
        disc = b * b - 4 * a * c
        with np.errstate(invalid="ignore"):
            t = (-b - np.sqrt(disc)) / (2 * a)
        down = origin[2] + t * rays_ned[:, 2]
        hit = (disc > 0) & (t > 0) & (down <= 0) & (down >= -HEIGHT_M) & (t < depth)
        depth[hit], owner[hit] = t[hit], index
    shape = (INTRINSICS.height, INTRINSICS.width)
    masks = [(owner == i).reshape(shape) for i in range(len(people_ne))]
    return depth.reshape(shape).astype(np.float32), masks


def _box(mask):
    rows, cols = np.nonzero(mask)
    return np.array([cols.min(), rows.min(), cols.max() + 1, rows.max() + 1], dtype=float)


# Apart in the image as well (no one hides another): 13° left, 19° and 8° right of the axis.
PEOPLE_NE = [(4.0, -0.2), (5.5, 3.0), (3.0, 1.0)]
DEPTH, MASKS = _render(PEOPLE_NE)
DETECTIONS = [Detection(_box(m), c) for m, c in zip(MASKS, (0.9, 0.6, 0.8))]


@pytest.mark.parametrize("index", range(3))
def test_goal_from_depth_is_on_the_persons_axis(index):
    goal = estimate_goal(DETECTIONS[index], DEPTH, INTRINSICS, POSE, CONFIG)
    assert goal.method == "depth" and goal.depth_m > 0
    np.testing.assert_allclose(goal.goal_px, DETECTIONS[index].centre_px)
    # The median depth over the box centre is the cylinder's front at the centre ray, radius
    # in front of the axis; the goal is moved back by body_depth_m = radius.
    assert np.linalg.norm(goal.goal_ne - PEOPLE_NE[index]) < 0.04
    # Its height is the box centre's: halfway up the person's visible height.
    assert goal.goal_ned[2] == pytest.approx(-HEIGHT_M / 2, abs=0.12)


def test_depth_holes_and_background_do_not_move_the_goal():
    rng = np.random.default_rng(0)
    damaged = DEPTH.copy()
    holes = rng.random(damaged.shape) < 0.5
    damaged[holes] = np.where(rng.random(holes.sum()) < 0.5, 0.0, np.nan)
    spikes = rng.random(damaged.shape) < 0.1
    damaged[spikes] = 30.0 * rng.random(spikes.sum())
    clean = estimate_goal(DETECTIONS[0], DEPTH, INTRINSICS, POSE, CONFIG)
    noisy = estimate_goal(DETECTIONS[0], damaged, INTRINSICS, POSE, CONFIG)
    assert noisy.method == "depth"
    assert np.linalg.norm(noisy.goal_ned - clean.goal_ned) < 0.1


def test_missing_depth_falls_back_to_the_floor_under_the_feet():
    no_depth = DEPTH.copy()
    no_depth[MASKS[0]] = 0.0
    assert box_depth_m(DETECTIONS[0], no_depth, CONFIG) is None
    for depth in (no_depth, None):
        goal = estimate_goal(DETECTIONS[0], depth, INTRINSICS, POSE, CONFIG)
        assert goal.method == "floor" and goal.depth_m is None
        # The box's bottom row is the front of the cylinder's base, within a pixel.
        assert np.linalg.norm(goal.goal_ne - PEOPLE_NE[0]) < 0.1
        assert goal.goal_ned[2] == pytest.approx(-HEIGHT_M / 2, abs=0.15)


def test_no_goal_without_depth_when_the_feet_are_out_of_view():
    cut = Detection(np.array([300.0, 200.0, 340.0, 480.0]), 0.9)
    assert estimate_goal(cut, None, INTRINSICS, POSE, CONFIG) is None


def test_goal_lies_on_the_box_centre_ray():
    goal = estimate_goal(DETECTIONS[1], DEPTH, INTRINSICS, POSE, GoalConfig(body_depth_m=0.0))
    uv, _ = world_to_pixel(goal.goal_ned[None, :], INTRINSICS, POSE)
    np.testing.assert_allclose(uv[0], DETECTIONS[1].centre_px, atol=1e-6)


def test_most_confident_without_a_reference():
    goal = select_target(DETECTIONS, DEPTH, INTRINSICS, POSE, config=CONFIG)
    assert goal.detection is DETECTIONS[0] and goal.selected_by == "confidence"


def test_role_site_beats_confidence():
    goal = select_target(DETECTIONS, DEPTH, INTRINSICS, POSE, expected_ned=np.array([5.8, 3.2, 0.0]), config=CONFIG)
    assert goal.detection is DETECTIONS[1] and goal.selected_by == "site"


def test_track_continuity_beats_the_site():
    goal = select_target(DETECTIONS, DEPTH, INTRINSICS, POSE, expected_ned=np.array([5.8, 3.2, 0.0]),
                         track_ne=np.array([3.3, 1.2]), config=CONFIG)
    assert goal.detection is DETECTIONS[2] and goal.selected_by == "track"


def test_the_person_asked_for_by_place_beats_the_track():
    goal = select_target(DETECTIONS, DEPTH, INTRINSICS, POSE, expected_ned=np.array([5.8, 3.2, 0.0]),
                         track_ne=np.array([3.3, 1.2]), prefer_ne=np.array([4.2, -0.4]), config=CONFIG)
    assert goal.detection is DETECTIONS[0] and goal.selected_by == "preferred"
    # nobody where they were asked for: the track goes on
    goal = select_target(DETECTIONS, DEPTH, INTRINSICS, POSE, track_ne=np.array([3.3, 1.2]),
                         prefer_ne=np.array([9.0, -5.0]), config=CONFIG)
    assert goal.detection is DETECTIONS[2] and goal.selected_by == "track"


def test_someone_known_as_another_role_is_never_the_target():
    # the person at the site is the doctor already: the victim is not them, even at their site
    goal = select_target(DETECTIONS, DEPTH, INTRINSICS, POSE, expected_ned=np.array([5.8, 3.2, 0.0]),
                         exclude_ne=[np.array([5.5, 3.1])], config=CONFIG)
    assert goal is not None and goal.detection is not DETECTIONS[1]
    assert select_target(DETECTIONS[1:2], DEPTH, INTRINSICS, POSE, exclude_ne=[np.array([5.5, 3.1])],
                         config=CONFIG) is None
    # someone standing beside them (a metre off) is still a candidate: the victim the doctor kneels by
    goal = select_target(DETECTIONS[1:2], DEPTH, INTRINSICS, POSE, exclude_ne=[np.array([5.5, 2.0])], config=CONFIG)
    assert goal is not None and goal.detection is DETECTIONS[1]


def test_confidence_breaks_a_near_tie_at_the_site():
    # Roughly equidistant from (3.5, 0.38): the 0.9 person at 0.77 m, the 0.8 person at 0.80 m.
    site = np.array([3.5, 0.38, 0.0])
    goal = select_target(DETECTIONS, DEPTH, INTRINSICS, POSE, expected_ned=site, config=CONFIG)
    assert goal.detection is DETECTIONS[0]
    swapped = [Detection(d.box_xyxy_px, c) for d, c in zip(DETECTIONS, (0.5, 0.6, 0.95))]
    goal = select_target(swapped, DEPTH, INTRINSICS, POSE, expected_ned=site, config=CONFIG)
    assert goal.detection is swapped[2]


def test_nobody_near_the_track_or_site_is_no_target():
    assert select_target(DETECTIONS, DEPTH, INTRINSICS, POSE, track_ne=np.array([-5.0, 0.0]), config=CONFIG) is None
    assert select_target(DETECTIONS, DEPTH, INTRINSICS, POSE, expected_ned=np.array([20.0, 0.0, 0.0]),
                         config=CONFIG) is None
    assert select_target([], DEPTH, INTRINSICS, POSE, config=CONFIG) is None


def test_depth_image_of_another_size_is_refused():
    with pytest.raises(ValueError, match="depth image is 320×240"):
        estimate_goal(DETECTIONS[0], np.ones((240, 320), np.float32), INTRINSICS, POSE, CONFIG)


def test_a_box_on_bare_floor_is_no_one():
    # A detector's false box low in the frame, where the depth shows only floor: no goal. The
    # same box over a person gives one.
    floor_only, _ = _render([])
    box = Detection(np.array([280.0, 330.0, 330.0, 440.0]), 0.5)
    assert estimate_goal(box, floor_only, INTRINSICS, POSE, CONFIG) is None
    # without depth there is no telling: the floor under the box's bottom edge places it
    assert estimate_goal(box, None, INTRINSICS, POSE, CONFIG) is not None
    assert estimate_goal(DETECTIONS[0], DEPTH, INTRINSICS, POSE, CONFIG).method == "depth"
