"""Detector quality against ground truth: precision, recall, AP at IoU 0.5, goal-centre error, latency.

Ground truth is any object with ``box_xyxy_px`` (the whole body), ``visible_box_xyxy_px`` (the
seen part, the box a detector should draw; None when nothing shows), ``visible_fraction`` and
``distance_m`` (the renderer's ``PersonBox``), plus a flag from the caller saying whether the
person is *labelled* (should be found). A detection matches the labelled person whose visible box
it overlaps most (IoU ≥ ``iou_match``), greedily from the most confident detection, one match per
person. A detection that matches no labelled person but overlaps a person who is present yet too
hidden to be labelled counts neither way (finding a half-hidden leg is no false positive).

The goal the executive flies to is read at a box's centre, so the goal-centre error is the
pixel distance between a matched detection's centre and its person's visible-box centre.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from perception.detectors.base import Detection

VISIBLE_FRACTION_BINS = ((0.2, 0.5), (0.5, 0.8), (0.8, 1.0))  # the last bin includes 1.0
DISTANCE_BINS_M = ((0.0, 4.0), (4.0, 8.0), (8.0, float("inf")))


class PersonTruth(Protocol):
    @property
    def box_xyxy_px(self) -> np.ndarray: ...
    @property
    def visible_box_xyxy_px(self) -> np.ndarray | None: ...
    @property
    def visible_fraction(self) -> float: ...
    @property
    def distance_m(self) -> float: ...


def iou_matrix(boxes_a: np.ndarray, boxes_b: np.ndarray) -> np.ndarray:
    """IoU of every xyxy box in ``boxes_a`` (N×4) with every one in ``boxes_b`` (M×4)."""
    a = np.asarray(boxes_a, dtype=float).reshape(-1, 4)[:, None, :]
    b = np.asarray(boxes_b, dtype=float).reshape(-1, 4)[None, :, :]
    inter_w = (np.minimum(a[..., 2], b[..., 2]) - np.maximum(a[..., 0], b[..., 0])).clip(0.0)
    inter_h = (np.minimum(a[..., 3], b[..., 3]) - np.maximum(a[..., 1], b[..., 1])).clip(0.0)
    inter = inter_w * inter_h
    area_a = (a[..., 2] - a[..., 0]) * (a[..., 3] - a[..., 1])
    area_b = (b[..., 2] - b[..., 0]) * (b[..., 3] - b[..., 1])
    return inter / np.maximum(area_a + area_b - inter, 1e-9)


def _centre(box: np.ndarray) -> np.ndarray:
    return np.array([(box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0])


@dataclass
class DetectionTally:
    """Accumulates matches over frames; :meth:`report` gives the figures at ``conf_threshold``.

    Feed it detections down to a low confidence so the precision–recall curve (AP50) covers the
    whole range; precision, recall and the centre error are taken at ``conf_threshold``.
    """

    conf_threshold: float = 0.4
    iou_match: float = 0.5
    # One row per detection kept for scoring: confidence, matched (1) or false positive (0).
    _scored: list[tuple[float, int]] = field(default_factory=list)
    # One row per labelled person: visible fraction, distance, best matching confidence (-1: none),
    # centre error of that match in px.
    _people: list[tuple[float, float, float, float]] = field(default_factory=list)
    frames: int = 0

    def add_frame(self, detections: Sequence[Detection], people: Sequence[PersonTruth],
                  labelled: Sequence[bool]) -> None:
        self.frames += 1
        label_idx = [i for i, keep in enumerate(labelled) if keep]
        hidden_idx = [i for i, keep in enumerate(labelled)
                      if not keep and people[i].visible_box_xyxy_px is not None]
        order = sorted(range(len(detections)), key=lambda i: -detections[i].confidence)
        det_boxes = np.array([detections[i].box_xyxy_px for i in order]).reshape(-1, 4)
        label_boxes = np.array([people[i].visible_box_xyxy_px for i in label_idx]).reshape(-1, 4)
        hidden_boxes = np.array([people[i].visible_box_xyxy_px for i in hidden_idx]).reshape(-1, 4)
        iou_label = iou_matrix(det_boxes, label_boxes)
        iou_hidden = iou_matrix(det_boxes, hidden_boxes)
        match_conf = np.full(len(label_idx), -1.0)
        match_error = np.full(len(label_idx), np.nan)
        taken = np.zeros(len(label_idx), bool)
        for row, det_index in enumerate(order):
            detection = detections[det_index]
            candidates = np.where(taken, -1.0, iou_label[row]) if len(label_idx) else np.zeros(0)
            if len(candidates) and candidates.max() >= self.iou_match:
                person = int(candidates.argmax())
                taken[person] = True
                match_conf[person] = detection.confidence
                truth_box = np.asarray(people[label_idx[person]].visible_box_xyxy_px, dtype=float)
                match_error[person] = float(np.linalg.norm(detection.centre_px - _centre(truth_box)))
                self._scored.append((detection.confidence, 1))
            elif len(hidden_idx) and iou_hidden[row].max() >= self.iou_match:
                continue  # a person too hidden to be a label: neither found nor false
            else:
                self._scored.append((detection.confidence, 0))
        for k, person_index in enumerate(label_idx):
            person = people[person_index]
            self._people.append((float(person.visible_fraction), float(person.distance_m),
                                 float(match_conf[k]), float(match_error[k])))

    def report(self) -> dict:
        scored = np.array(self._scored, dtype=float).reshape(-1, 2)
        people = np.array(self._people, dtype=float).reshape(-1, 4)
        visible, distance, match_conf, error = people.T
        found = match_conf >= self.conf_threshold
        kept = scored[scored[:, 0] >= self.conf_threshold]
        true_positives = int(kept[:, 1].sum())
        target = (visible >= 0.5) & (distance <= 8.0)
        return {
            "frames": self.frames,
            "people_labelled": int(len(people)),
            "detections": int(len(kept)),
            "conf_threshold": self.conf_threshold,
            "iou_match": self.iou_match,
            "precision": _ratio(true_positives, len(kept)),
            "recall": _ratio(int(found.sum()), len(people)),
            "map50": average_precision(scored, len(people)),
            "recall_half_visible_within_8m": {"people": int(target.sum()),
                                              "recall": _ratio(int(found[target].sum()), int(target.sum()))},
            "recall_by_visible_fraction": [_bin(lo, hi, visible, found) for lo, hi in VISIBLE_FRACTION_BINS],
            "recall_by_distance_m": [_bin(lo, hi, distance, found) for lo, hi in DISTANCE_BINS_M],
            "goal_centre_error_px": {"all_found": _spread(error[found]),
                                     "half_visible_within_8m": _spread(error[found & target])},
        }


def average_precision(scored: np.ndarray, positives: int) -> float | None:
    """Area under the interpolated precision–recall curve (all points, as COCO's and
    ultralytics' AP), from (confidence, is-true-positive) rows."""
    if positives == 0:
        return None
    order = np.argsort(-scored[:, 0], kind="stable")
    hits = scored[order, 1]
    tp = np.cumsum(hits)
    fp = np.cumsum(1.0 - hits)
    recall = np.concatenate([[0.0], tp / positives, [1.0]])
    precision = np.concatenate([[1.0], tp / np.maximum(tp + fp, 1e-9), [0.0]])
    precision = np.maximum.accumulate(precision[::-1])[::-1]  # the envelope: best precision at ≥ recall
    return float(np.sum(np.diff(recall) * precision[1:]))


def time_detector(detect: Callable[[np.ndarray], object], frames: Sequence[np.ndarray],
                  warmup: int = 3) -> dict:
    """Wall and process-CPU milliseconds per ``detect(frame)`` call (median, p90) over ``frames``."""
    for frame in frames[:warmup]:
        detect(frame)
    wall_ms, cpu_ms = [], []
    for frame in frames:
        wall0, cpu0 = time.perf_counter(), time.process_time()
        detect(frame)
        wall_ms.append(1e3 * (time.perf_counter() - wall0))
        cpu_ms.append(1e3 * (time.process_time() - cpu0))
    return {"frames": len(frames),
            "median_wall_ms": round(float(np.median(wall_ms)), 2),
            "p90_wall_ms": round(float(np.percentile(wall_ms, 90)), 2),
            "median_cpu_ms": round(float(np.median(cpu_ms)), 2)}


def _ratio(numerator: int, denominator: int) -> float | None:
    return None if denominator == 0 else numerator / denominator


def _bin(low: float, high: float, values: np.ndarray, found: np.ndarray) -> dict:
    inside = (values >= low) & ((values <= high) if high == 1.0 else (values < high))
    return {"range": [low, None if np.isinf(high) else high],
            "people": int(inside.sum()), "recall": _ratio(int(found[inside].sum()), int(inside.sum()))}


def _spread(errors_px: np.ndarray) -> dict:
    if not len(errors_px):
        return {"matches": 0, "median": None, "mean": None, "p90": None, "max": None}
    return {"matches": int(len(errors_px)), "median": round(float(np.median(errors_px)), 2),
            "mean": round(float(errors_px.mean()), 2), "p90": round(float(np.percentile(errors_px, 90)), 2),
            "max": round(float(errors_px.max()), 2)}
