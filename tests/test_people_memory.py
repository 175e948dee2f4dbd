"""PeopleMemory keeps a person through a detector's scattered misses and lets go once they left."""
import numpy as np

from mission.people import GONE_S, PeopleMemory
from perception.camera import CameraIntrinsics, camera_pose_from_vehicle

INTRINSICS = CameraIntrinsics.d455(64, 48)
# Hovering 1.5 m up at the origin, looking north: a person 4 m ahead is in view.
POSE = camera_pose_from_vehicle(np.array([0.0, 0.0, -1.5]), 0.0, 0.0, 0.0)
PERSON_NE = np.array([4.0, 0.0])
FAR_DEPTH_M = np.full((48, 64), 20.0)   # nothing nearer than the person: they would be seen


def test_a_person_missed_in_many_frames_in_a_row_is_kept_while_the_misses_are_brief() -> None:
    memory = PeopleMemory()
    memory.update(0.0, [PERSON_NE], FAR_DEPTH_M, INTRINSICS, POSE)
    memory.update(0.1, [PERSON_NE], FAR_DEPTH_M, INTRINSICS, POSE)
    # Eight frames in a row without a detection, within a second: a bad patch, not a departure.
    for frame in range(8):
        memory.update(0.2 + 0.1 * frame, [], FAR_DEPTH_M, INTRINSICS, POSE)
    assert len(memory.people_ne(1.0)) == 1


def test_a_person_missed_in_view_for_longer_than_gone_s_is_forgotten() -> None:
    memory = PeopleMemory()
    memory.update(0.0, [PERSON_NE], FAR_DEPTH_M, INTRINSICS, POSE)
    memory.update(0.1, [PERSON_NE], FAR_DEPTH_M, INTRINSICS, POSE)
    time_s = 0.1
    while time_s < 0.1 + GONE_S + 0.5:
        time_s += 0.1
        memory.update(time_s, [], FAR_DEPTH_M, INTRINSICS, POSE)
    assert memory.people_ne(time_s) == []


def test_a_person_out_of_view_is_not_missed() -> None:
    memory = PeopleMemory()
    behind_ne = np.array([-4.0, 0.0])
    memory.update(0.0, [behind_ne], FAR_DEPTH_M, INTRINSICS, POSE)
    memory.update(0.1, [behind_ne], FAR_DEPTH_M, INTRINSICS, POSE)
    for frame in range(50):
        memory.update(0.2 + 0.1 * frame, [], FAR_DEPTH_M, INTRINSICS, POSE)
    assert len(memory.people_ne(5.0)) == 1
