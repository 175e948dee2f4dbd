"""PerceptionLoop: frames on the vehicle clock, detections → goal → tracker, and the rule that
a target is only reported once CONFIRM_FRAMES frames agree on where it stands."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from mission.perception_loop import CONFIRM_FRAMES, CONFIRM_GATE_M, TAKEOVER_FRAMES, Capture, PerceptionLoop
from perception.camera import CameraIntrinsics, CameraMount, camera_pose_from_vehicle
from perception.detectors.base import Detection
from perception.target import estimate_goal

INTRINSICS = CameraIntrinsics.d455()
TELEMETRY = SimpleNamespace(position_ned=np.array([0.0, 0.0, -1.5]), roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.0)
# a wall 2.5 m ahead (z-depth): the boxes show it standing off the floor, as a person would
DEPTH_M = np.full((INTRINSICS.height, INTRINSICS.width), 2.5, dtype=np.float32)
LEFT_BOX = np.array([150.0, 180.0, 210.0, 330.0])
RIGHT_BOX = np.array([430.0, 180.0, 490.0, 330.0])


class ScriptedDetector:
    """Reports the next box of ``boxes`` on each frame (None: nobody)."""

    def __init__(self, boxes: list[np.ndarray | None]) -> None:
        self.boxes = list(boxes)

    def detect(self, rgb: np.ndarray) -> list[Detection]:
        box = self.boxes.pop(0)
        return [] if box is None else [Detection(box, 0.45)]


def _goal_ne(box: np.ndarray) -> np.ndarray:
    pose = camera_pose_from_vehicle(TELEMETRY.position_ned, 0.0, 0.0, 0.0, CameraMount())
    return estimate_goal(Detection(box, 0.45), DEPTH_M, INTRINSICS, pose).goal_ne


def _targets(boxes: list[np.ndarray | None], site_ne: np.ndarray | None = None,
             radius_m: float | None = None, prefer_from: int | None = None,
             prefer_ne: np.ndarray | None = None) -> list[dict]:
    """The target after each frame, one frame showing each box in turn."""
    def capture(pose, t_s) -> Capture:
        return Capture(np.full((INTRINSICS.height, INTRINSICS.width, 3), 90, np.uint8), DEPTH_M)

    loop = PerceptionLoop(capture, ScriptedDetector(boxes), INTRINSICS, confidence_min=0.3)
    if site_ne is None:
        site_ne = (_goal_ne(LEFT_BOX) + _goal_ne(RIGHT_BOX)) / 2.0
    look_for = {"role": "victim", "near_ne": site_ne.tolist(), "radius_m": radius_m}
    targets = []
    try:
        for frame in range(len(boxes) + 1):
            if prefer_from is not None and frame >= prefer_from and prefer_ne is not None:
                look_for = {**look_for, "prefer_ne": prefer_ne.tolist()}
            result = loop.offer(TELEMETRY, frame * loop.frame_period_s, look_for)
            if result is not None:
                targets.append(result.targets["victim"])
            loop.finish()
    finally:
        loop.close()
    return targets


def _states(boxes: list[np.ndarray | None]) -> list[str]:
    return [target["state"] for target in _targets(boxes)]


def test_the_boxes_place_two_people_apart_and_near_the_site():
    apart_m = np.linalg.norm(_goal_ne(LEFT_BOX) - _goal_ne(RIGHT_BOX))
    assert 1.5 < apart_m < 8.0  # beyond the track gate, both within the site radius of the midpoint


def test_a_person_seen_in_the_same_place_is_confirmed():
    states = _states([LEFT_BOX] * (CONFIRM_FRAMES + 1))
    assert states[:CONFIRM_FRAMES - 1] == ["tentative"] * (CONFIRM_FRAMES - 1)
    assert states[CONFIRM_FRAMES - 1] == "tracking"


def test_boxes_that_never_agree_are_never_confirmed():
    # False positives scattered near the site: each is a new tentative track, none confirms another.
    states = _states([LEFT_BOX, RIGHT_BOX] * CONFIRM_FRAMES)
    assert states and set(states) == {"tentative"}


def test_a_lost_track_keeps_its_last_estimate():
    # A person walking right to left, then gone for longer than the coast.
    walk = [np.array([430.0 - 20 * k, 180.0, 490.0 - 20 * k, 330.0]) for k in range(6)]
    targets = _targets(walk + [None] * 30)
    lost = [t for t in targets if t["state"] == "lost"]
    assert len(lost) >= 2
    assert all(t["goal_ned"] == lost[0]["goal_ned"] for t in lost)


def test_boxes_that_follow_one_another_loosely_never_confirm_a_target():
    # Each box lands within the tracker's follow gate of the last but farther than the
    # confirmation gate: scattered false boxes, not one person.
    hop = [np.array([100.0 + 100 * k, 180.0, 160.0 + 100 * k, 330.0]) for k in range(5)]
    assert all(np.linalg.norm(_goal_ne(a) - _goal_ne(b)) > CONFIRM_GATE_M for a, b in zip(hop, hop[1:]))
    assert "tracking" not in _states(hop)


def test_a_person_beyond_the_match_radius_is_found_once_the_drift_widens_it():
    # The person stands 6 m from the site, beyond the default 4 m: a stranger, until the
    # estimate's drift (LookFor's radius_m) says the site may be that far off.
    person_ne = _goal_ne(LEFT_BOX)
    site_ne = person_ne + np.array([0.0, 6.0])
    boxes = [LEFT_BOX] * (CONFIRM_FRAMES + 1)
    assert "tracking" not in [t["state"] for t in _targets(boxes, site_ne)]
    assert [t["state"] for t in _targets(boxes, site_ne, radius_m=7.0)][CONFIRM_FRAMES - 1] == "tracking"


def test_one_box_elsewhere_does_not_drag_a_confirmed_track():
    # A confirmed person on the left; one frame shows only a box on the right (a false box, or
    # someone else near the site): the goal stays on the left, and only frames in a row showing
    # the other and nobody near the track hand the track over.
    left_ne, right_ne = _goal_ne(LEFT_BOX), _goal_ne(RIGHT_BOX)
    targets = _targets([LEFT_BOX] * CONFIRM_FRAMES + [RIGHT_BOX, LEFT_BOX, RIGHT_BOX])
    for target in targets[CONFIRM_FRAMES - 1:]:
        assert np.linalg.norm(np.asarray(target["goal_ned"][:2]) - left_ne) < 0.5
    taken = _targets([LEFT_BOX] * CONFIRM_FRAMES + [RIGHT_BOX] * (TAKEOVER_FRAMES + CONFIRM_FRAMES))
    assert taken[-1]["state"] == "tracking"
    assert np.linalg.norm(np.asarray(taken[-1]["goal_ned"][:2]) - right_ne) < 0.5


def test_the_person_asked_for_by_place_takes_the_track_over_at_once():
    # the find step asks for the one on the right (nearer the site, seen earlier): the first
    # frame that shows them starts their track, with no takeover count, and it is confirmed as usual
    right_ne = _goal_ne(RIGHT_BOX)
    both = [LEFT_BOX] * CONFIRM_FRAMES + [RIGHT_BOX] * CONFIRM_FRAMES
    targets = _targets(both, prefer_from=CONFIRM_FRAMES, prefer_ne=right_ne + 0.3)
    assert targets[CONFIRM_FRAMES - 1]["state"] == "tracking"
    assert targets[CONFIRM_FRAMES]["state"] == "tentative"
    assert targets[-1]["state"] == "tracking"
    assert np.linalg.norm(np.asarray(targets[-1]["goal_ned"][:2]) - right_ne) < 0.1
