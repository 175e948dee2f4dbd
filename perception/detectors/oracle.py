"""A detector that reads the simulator's ground truth through a seeded noise model.

It stands in for YOLO in dry runs and tests, where the rendered people are not photographs.
Ground truth is any sequence of objects with ``box_xyxy_px``, ``visible_fraction`` and ``name``
(the renderer's ``PersonBox``); the simulator itself is not imported. Where the ground truth
also has ``visible_box_xyxy_px`` (the part of the body the camera sees), that is the box
reported: a detector draws what it sees, not the legs hidden behind a hedge.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from perception.detectors.base import PERSON_CLASS_ID, Detection, clip_boxes_xyxy


class GroundTruthBox(Protocol):
    box_xyxy_px: np.ndarray
    visible_fraction: float
    name: str


@dataclass(frozen=True)
class OracleNoise:
    """How the oracle errs, per frame and per person.

    box_jitter_px: standard deviation of the Gaussian noise added to each box edge.
    miss_probability: chance that a person the camera sees is not reported.
    false_positives_per_frame: mean of the Poisson-distributed count of spurious boxes.
    min_visible_fraction: people less visible than this are never reported.
    min_box_px: people whose box is narrower or lower than this are never reported (too far).
    """

    box_jitter_px: float = 2.0
    miss_probability: float = 0.05
    false_positives_per_frame: float = 0.02
    min_visible_fraction: float = 0.3
    min_box_px: float = 4.0

    @classmethod
    def perfect(cls) -> "OracleNoise":
        return cls(0.0, 0.0, 0.0, 0.3, 0.0)


# A seen person's confidence grows with how much of them is visible; false positives stay low.
_CONFIDENCE_AT_NONE_VISIBLE = 0.5
_FALSE_POSITIVE_CONFIDENCE = (0.25, 0.55)


class OracleDetector:
    """Ground-truth people as :class:`Detection` s, with jitter, misses and false positives."""

    def __init__(self, noise: OracleNoise = OracleNoise(), seed: int = 0,
                 class_id: int = PERSON_CLASS_ID) -> None:
        self.noise = noise
        self.class_id = class_id
        self._rng = np.random.default_rng(seed)
        self._ground_truth: Sequence[GroundTruthBox] = ()

    def set_ground_truth(self, people: Sequence[GroundTruthBox]) -> None:
        """The people in the frame the next :meth:`detect` call is given."""
        self._ground_truth = tuple(people)

    def detect(self, rgb: np.ndarray,
               ground_truth: Sequence[GroundTruthBox] | None = None) -> list[Detection]:
        """Noisy detections of the people in ``ground_truth`` (or the last ones set), best first.

        ``rgb`` only gives the frame size: boxes are clipped to it and false positives fall in it.
        """
        people = self._ground_truth if ground_truth is None else tuple(ground_truth)
        height, width = np.asarray(rgb).shape[:2]
        detections = [d for d in (self._perceive(p, width, height) for p in people) if d is not None]
        detections += self._false_positives(width, height)
        return sorted(detections, key=lambda d: -d.confidence)

    def _perceive(self, person: GroundTruthBox, width: int, height: int) -> Detection | None:
        noise = self.noise
        visible = float(person.visible_fraction)
        visible_box = getattr(person, "visible_box_xyxy_px", None)
        box = np.asarray(person.box_xyxy_px if visible_box is None else visible_box, dtype=float)
        # Draw every random number whether or not the person is seen, so one person's visibility
        # does not shift the noise another person gets.
        jitter = self._rng.normal(0.0, 1.0, 4) * noise.box_jitter_px
        missed = self._rng.random() < noise.miss_probability
        box_w, box_h = box[2] - box[0], box[3] - box[1]
        if missed or visible < noise.min_visible_fraction or min(box_w, box_h) < noise.min_box_px:
            return None
        noisy = clip_boxes_xyxy(box + jitter, width, height)[0]
        if noisy[2] - noisy[0] < 1.0 or noisy[3] - noisy[1] < 1.0:
            return None
        confidence = _CONFIDENCE_AT_NONE_VISIBLE + (1.0 - _CONFIDENCE_AT_NONE_VISIBLE) * min(visible, 1.0)
        return Detection(noisy, confidence, self.class_id, label=str(person.name))

    def _false_positives(self, width: int, height: int) -> list[Detection]:
        count = self._rng.poisson(self.noise.false_positives_per_frame)
        detections = []
        for _ in range(count):
            # Person-shaped: taller than wide, between a tenth and half the frame high.
            box_h = self._rng.uniform(0.1, 0.5) * height
            box_w = box_h * self._rng.uniform(0.3, 0.5)
            u0 = self._rng.uniform(0.0, max(width - box_w, 1.0))
            v0 = self._rng.uniform(0.0, max(height - box_h, 1.0))
            box = clip_boxes_xyxy([u0, v0, u0 + box_w, v0 + box_h], width, height)[0]
            confidence = float(self._rng.uniform(*_FALSE_POSITIVE_CONFIDENCE))
            detections.append(Detection(box, confidence, self.class_id, label=None))
        return detections
