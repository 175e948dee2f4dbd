"""GroundTruth scores a flight from what only the simulator knows: the closest approaches, and
whether each approach that succeeded by its own measure ended at the person it was after."""
import numpy as np

from mission.campaign import WRONG_TARGET, classify
from mission.ground_truth import MISSED_BEYOND_M, GroundTruth

PEOPLE_NED = {"victim": np.array([10.0, 0.0, 0.0]), "doctor": np.array([0.0, 5.0, 0.0])}


def _truth(vehicle_ned: list[float]) -> GroundTruth:
    return GroundTruth(vehicle_ned=lambda: np.array(vehicle_ned), people_ned=lambda t_s: PEOPLE_NED)


def test_an_approach_that_ended_at_the_stand_off_from_the_true_person_is_not_missed() -> None:
    truth = _truth([8.8, 0.0, -1.5])
    truth.approach_ended("8 approach victim to 1 m", "victim", 1.0, 200.0)
    assert truth.missed() is None
    assert truth.summary()["approach_ends"][0]["true_distance_m"] == 1.2


def test_an_approach_that_ended_far_from_the_true_person_missed_them() -> None:
    truth = _truth([4.0, 0.0, -1.5])      # closed in on something 6 m short of the victim
    truth.approach_ended("8 approach victim to 1 m", "victim", 1.0, 200.0)
    missed = truth.missed()
    assert missed is not None and missed["true_distance_m"] > 1.0 + MISSED_BEYOND_M
    assert classify({"outcome": "missed", "reason": "missed: ..."}) == WRONG_TARGET


def test_a_role_the_world_does_not_name_is_not_scored() -> None:
    truth = _truth([4.0, 0.0, -1.5])
    truth.approach_ended("4 approach medic to 1 m", "medic", 1.0, 50.0)
    assert truth.approach_ends == [] and truth.missed() is None
