"""train-detector end to end on a handful of frames: render, train one epoch offline, export, run the ONNX.

Needs the ``detector-train`` extra (ultralytics); skipped where it is not installed, as in the
runtime's own venv and CI. It checks the pipeline, never the quality.
"""
import importlib.util
import json
import os

import numpy as np
import pytest

pytestmark = pytest.mark.skipif(importlib.util.find_spec("ultralytics") is None,
                                reason="needs the detector-train extra (ultralytics)")


def test_renders_trains_offline_and_exports_a_model_the_runtime_reads(tmp_path, monkeypatch):
    from mission.cli import main
    from perception.detectors.yolo_onnx import YoloOnnxDetector

    model = tmp_path / "person.onnx"
    assert main(["train-detector", "--data", str(tmp_path / "data"), "--run-dir", str(tmp_path / "run"),
                 "--train-frames", "4", "--val-frames", "2", "--epochs", "1", "--imgsz", "64", "--batch", "2",
                 "--threads", "1", "--export", str(model)]) == 0
    assert os.environ["YOLO_OFFLINE"] == "1" and os.environ["YOLO_AUTOINSTALL"] == "False"
    assert (tmp_path / "run" / "train" / "weights" / "last.pt").is_file()  # what --resume continues from
    provenance = json.loads(model.with_suffix(".json").read_text())
    assert provenance["dataset"]["frames"] == {"val": 2, "train": 4}
    assert provenance["versions"]["ultralytics"] and provenance["last_epoch"]["epoch"] == 1.0
    detector = YoloOnnxDetector(model)
    assert detector.input_size == 64
    assert isinstance(detector.detect(np.zeros((48, 64, 3), np.uint8)), list)


def test_a_new_run_starts_from_an_earlier_runs_checkpoint(tmp_path):
    from mission.cli import main

    common = ["--data", str(tmp_path / "data"), "--train-frames", "4", "--val-frames", "2", "--epochs", "1",
              "--imgsz", "64", "--batch", "2", "--threads", "1"]
    assert main(["train-detector", *common, "--run-dir", str(tmp_path / "first")]) == 0
    first_best = tmp_path / "first" / "train" / "weights" / "best.pt"
    model = tmp_path / "second.onnx"
    assert main(["train-detector", *common, "--run-dir", str(tmp_path / "second"),
                 "--init-weights", str(first_best), "--export", str(model)]) == 0
    provenance = json.loads(model.with_suffix(".json").read_text())
    assert provenance["settings"]["init_weights"] == str(first_best)
    assert main(["train-detector", *common, "--run-dir", str(tmp_path / "third"),
                 "--init-weights", str(tmp_path / "missing.pt")]) == 2
    # A finished run exported afterwards: the provenance keeps the settings it was trained with.
    later = tmp_path / "first.onnx"
    assert main(["train-detector", "--data", str(tmp_path / "data"), "--run-dir", str(tmp_path / "first"),
                 "--export-only", "--export", str(later)]) == 0
    settings = json.loads(later.with_suffix(".json").read_text())["settings"]
    assert settings["imgsz"] == 64 and settings["epochs"] == 1 and settings["init_weights"] is None
    assert main(["train-detector", "--data", str(tmp_path / "data"), "--run-dir", str(tmp_path / "first"),
                 "--export-only"]) == 2
