"""The oracle detector's noise model, measured over many seeded frames."""
from dataclasses import dataclass

import numpy as np
import pytest

from perception.detectors import Detector, OracleDetector, OracleNoise


@dataclass
class Person:
    name: str
    box_xyxy_px: np.ndarray
    visible_fraction: float
    role: str = "doctor"


RGB = np.zeros((480, 640, 3), np.uint8)
BOX = np.array([200.0, 100.0, 260.0, 300.0])
FRAMES = 4000


def test_statistics_match_the_noise_model():
    noise = OracleNoise(box_jitter_px=3.0, miss_probability=0.1, false_positives_per_frame=0.3)
    oracle = OracleDetector(noise, seed=7)
    assert isinstance(oracle, Detector)
    seen_boxes, false_positives = [], 0
    for _ in range(FRAMES):
        oracle.set_ground_truth([Person("ann", BOX, 1.0)])
        for detection in oracle.detect(RGB):
            if detection.label == "ann":
                seen_boxes.append(detection.box_xyxy_px)
            else:
                false_positives += 1
    errors = np.array(seen_boxes) - BOX
    miss_rate = 1.0 - len(seen_boxes) / FRAMES
    # Binomial standard error of the miss rate over 4000 frames is ~0.005.
    assert miss_rate == pytest.approx(0.1, abs=0.02)
    assert np.abs(errors.mean(axis=0)).max() < 0.2
    assert errors.std(axis=0) == pytest.approx(np.full(4, 3.0), rel=0.08)
    assert false_positives / FRAMES == pytest.approx(0.3, abs=0.03)


def test_false_positives_lie_in_the_frame_with_low_confidence():
    oracle = OracleDetector(OracleNoise(false_positives_per_frame=2.0), seed=1)
    boxes = [d for _ in range(300) for d in oracle.detect(RGB, ground_truth=[])]
    assert len(boxes) > 400
    corners = np.array([d.box_xyxy_px for d in boxes])
    assert corners[:, [0, 2]].min() >= 0 and corners[:, [0, 2]].max() <= 640
    assert corners[:, [1, 3]].min() >= 0 and corners[:, [1, 3]].max() <= 480
    assert max(d.confidence for d in boxes) < 0.6


def test_people_below_min_visible_fraction_are_never_seen():
    oracle = OracleDetector(OracleNoise(miss_probability=0.0, false_positives_per_frame=0.0,
                                        min_visible_fraction=0.4), seed=3)
    people = [Person("hidden", BOX, 0.39), Person("seen", BOX + 300, 0.41)]
    labels = {d.label for _ in range(200) for d in oracle.detect(RGB, ground_truth=people)}
    assert labels == {"seen"}


def test_more_visible_people_are_more_confident_and_come_first():
    oracle = OracleDetector(OracleNoise.perfect(), seed=0)
    people = [Person("half", BOX, 0.5), Person("full", BOX + 300, 1.0)]
    detections = oracle.detect(RGB, ground_truth=people)
    assert [d.label for d in detections] == ["full", "half"]
    assert detections[0].confidence > detections[1].confidence
    np.testing.assert_array_equal(detections[1].box_xyxy_px, BOX)


def test_same_seed_same_detections():
    people = [Person("ann", BOX, 0.8)]
    runs = []
    for _ in range(2):
        oracle = OracleDetector(OracleNoise(false_positives_per_frame=0.5), seed=11)
        runs.append([d.box_xyxy_px.tolist() for _ in range(50) for d in oracle.detect(RGB, ground_truth=people)])
    assert runs[0] == runs[1]


def test_boxes_are_clipped_to_the_frame():
    oracle = OracleDetector(OracleNoise.perfect(), seed=0)
    (detection,) = oracle.detect(RGB, ground_truth=[Person("edge", np.array([600.0, -20.0, 700.0, 200.0]), 1.0)])
    np.testing.assert_array_equal(detection.box_xyxy_px, [600.0, 0.0, 640.0, 200.0])


@dataclass
class PartlyHiddenPerson(Person):
    visible_box_xyxy_px: np.ndarray | None = None


def test_the_visible_part_of_a_hidden_body_is_the_box():
    oracle = OracleDetector(OracleNoise.perfect(), seed=0)
    upper_body = np.array([200.0, 100.0, 260.0, 180.0])
    people = [PartlyHiddenPerson("behind_hedge", BOX, 0.5, visible_box_xyxy_px=upper_body),
              PartlyHiddenPerson("in_the_open", BOX + 100, 1.0, visible_box_xyxy_px=None)]
    boxes = {d.label: d.box_xyxy_px for d in oracle.detect(RGB, ground_truth=people)}
    np.testing.assert_array_equal(boxes["behind_hedge"], upper_body)
    np.testing.assert_array_equal(boxes["in_the_open"], BOX + 100)

