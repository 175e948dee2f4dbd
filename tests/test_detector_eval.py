"""Detector scoring (matching, precision, recall, AP50, centre error) and evaluate-detector's report."""
import json
from dataclasses import dataclass

import numpy as np
import pytest

from mission.cli import main
from perception.detector_eval import DetectionTally, average_precision, iou_matrix
from perception.detectors import Detection
from yolo_test_graph import save_red_box_yolo_graph


@dataclass
class Truth:
    visible_box_xyxy_px: np.ndarray | None
    visible_fraction: float = 1.0
    distance_m: float = 3.0

    @property
    def box_xyxy_px(self):
        return self.visible_box_xyxy_px


def _det(box, confidence=0.9):
    return Detection(np.asarray(box, float), confidence)


BOX_A = (100, 100, 140, 200)
BOX_B = (300, 120, 330, 180)


def test_iou_of_identical_disjoint_and_half_overlapping_boxes():
    iou = iou_matrix(np.array([BOX_A, BOX_A]), np.array([BOX_A, BOX_B, (120, 100, 160, 200)]))
    np.testing.assert_allclose(iou[0], [1.0, 0.0, 1.0 / 3.0])


def test_perfect_detections_score_one_and_no_centre_error():
    tally = DetectionTally()
    tally.add_frame([_det(BOX_A), _det(BOX_B)], [Truth(np.array(BOX_A, float)), Truth(np.array(BOX_B, float))],
                    [True, True])
    report = tally.report()
    assert report["precision"] == 1.0 and report["recall"] == 1.0 and report["map50"] == pytest.approx(1.0)
    assert report["goal_centre_error_px"]["all_found"]["max"] == 0.0


def test_centre_error_false_positive_duplicate_and_low_confidence():
    tally = DetectionTally(conf_threshold=0.4)
    shifted = (103, 104, 143, 204)  # centre off by (3, 4): 5 px
    tally.add_frame([_det(shifted, 0.9), _det(BOX_A, 0.8),          # the second box on A is a duplicate
                     _det((500, 10, 520, 60), 0.7),                 # nobody there
                     _det(BOX_B, 0.3)],                             # B found, but below the threshold
                    [Truth(np.array(BOX_A, float)), Truth(np.array(BOX_B, float))], [True, True])
    report = tally.report()
    assert report["detections"] == 3 and report["precision"] == pytest.approx(1 / 3)
    assert report["recall"] == 0.5
    assert report["goal_centre_error_px"]["all_found"]["median"] == pytest.approx(5.0)
    # Ranked: TP 0.9, FP 0.8, FP 0.7, TP 0.3 -> AP = 0.5 * 1 + 0.5 * 0.5
    assert report["map50"] == pytest.approx(0.75)


def test_a_person_too_hidden_to_be_a_label_is_neither_found_nor_false():
    tally = DetectionTally()
    tally.add_frame([_det(BOX_B)], [Truth(np.array(BOX_A, float)), Truth(np.array(BOX_B, float), 0.1)],
                    [True, False])
    report = tally.report()
    assert report["people_labelled"] == 1 and report["detections"] == 0 and report["recall"] == 0.0
    assert report["precision"] is None


def test_recall_splits_by_visibility_and_distance():
    tally = DetectionTally()
    people = [Truth(np.array(BOX_A, float), 0.6, 2.0), Truth(np.array(BOX_B, float), 1.0, 9.0),
              Truth(np.array((10, 10, 40, 90), float), 0.3, 5.0)]
    tally.add_frame([_det(BOX_A), _det(BOX_B)], people, [True, True, True])
    report = tally.report()
    assert [b["recall"] for b in report["recall_by_visible_fraction"]] == [0.0, 1.0, 1.0]
    assert [b["people"] for b in report["recall_by_distance_m"]] == [1, 1, 1]
    assert report["recall_by_distance_m"][2]["range"] == [8.0, None]
    target = report["recall_half_visible_within_8m"]
    assert target == {"people": 1, "recall": 1.0}


def test_average_precision_without_people_is_undefined():
    assert average_precision(np.zeros((0, 2)), 0) is None
    assert average_precision(np.array([[0.9, 0.0]]), 2) == 0.0


def test_evaluate_detector_json_report_on_a_tiny_set(tmp_path, capsys):
    model = save_red_box_yolo_graph(tmp_path / "red.onnx", 320)
    out = tmp_path / "report.json"
    assert main(["evaluate-detector", "--weights", str(model), "--frames", "3", "--frame-size", "160x120",
                 "--latency-sizes", "320", "--latency-frames", "2", "--json", "--out", str(out)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report == json.loads(out.read_text())
    assert report["frames"] == 3 and report["frame_size"] == [160, 120] and report["input_size"] == 320
    for key in ("precision", "recall", "map50", "recall_half_visible_within_8m", "recall_by_visible_fraction",
                "recall_by_distance_m", "goal_centre_error_px", "latency_ms"):
        assert key in report
    assert sum(b["people"] for b in report["recall_by_distance_m"]) == report["people_labelled"]
    timing = report["latency_ms"]["320"]
    assert timing["frames"] == 2 and timing["median_wall_ms"] > 0
    assert report["split"] == "test" and report["conf_threshold"] == 0.3  # the missions' default


def test_evaluate_detector_scores_validation_worlds_when_asked(tmp_path, capsys):
    model = save_red_box_yolo_graph(tmp_path / "red.onnx", 320)
    common = ["evaluate-detector", "--weights", str(model), "--frames", "2", "--frame-size", "160x120",
              "--latency-sizes", "320", "--latency-frames", "1", "--json"]
    assert main([*common, "--split", "val"]) == 0
    val = json.loads(capsys.readouterr().out)
    assert main(common) == 0
    test = json.loads(capsys.readouterr().out)
    assert val["split"] == "val" and test["split"] == "test"
    assert val["people_labelled"] != test["people_labelled"] or val["detections"] != test["detections"]


def test_evaluate_detector_missing_model_is_one_line(tmp_path, capsys):
    assert main(["evaluate-detector", "--weights", str(tmp_path / "none.onnx"), "--frames", "1"]) == 2
    assert capsys.readouterr().err.strip() == (
        f"humandiffusion evaluate-detector: {tmp_path / 'none.onnx'}: model file not found")
