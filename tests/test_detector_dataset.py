"""The detector's training data: rendered frames of random worlds written in the YOLO layout."""
import importlib.util
import json

import numpy as np
import pytest
import yaml

from mission.cli import main
from sim.detector_frames import MIN_LABEL_VISIBLE_FRACTION, labelled, split_frames
from sim.ground_truth import PersonBox
from sim.yolo_dataset import write_yolo_dataset, yolo_label_lines


def _person(visible_fraction, visible_box):
    box = np.array([10.0, 20.0, 60.0, 140.0])
    return PersonBox("p", "victim", box, visible_fraction, 3.0, np.zeros(3),
                     None if visible_box is None else np.asarray(visible_box, float))


def test_labels_are_the_visible_boxes_of_people_seen_enough():
    people = [_person(0.9, (10, 20, 60, 140)),
              _person(0.5, (10, 20, 60, 80)),              # legs hidden: the label is the seen part
              _person(MIN_LABEL_VISIBLE_FRACTION / 2, (10, 20, 30, 40)),  # too hidden
              _person(0.9, (10, 20, 12, 140)),             # a sliver 2 px wide
              _person(0.0, None)]                          # in the image, wholly hidden
    assert [labelled(p) for p in people] == [True, True, False, False, False]
    lines = yolo_label_lines(people, 640, 480)
    assert lines == ["0 0.054688 0.166667 0.078125 0.250000",
                     "0 0.054688 0.104167 0.078125 0.125000"]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("yolo")
    data_yaml = write_yolo_dataset(root, {"train": 3, "val": 2}, seed=4, frames_per_world=2, width=160, height=120)
    return root, data_yaml


def test_dataset_writer_labels_match_the_renderers_boxes(dataset):
    root, data_yaml = dataset
    # The same split, rendered again, gives the same frames: the labels are its people's boxes.
    for item in split_frames("train", 3, seed=4, frames_per_world=2, width=160, height=120):
        label_file = root / "labels" / "train" / f"{item.name}.txt"
        rows = [list(map(float, line.split())) for line in label_file.read_text().splitlines()]
        expected = [p.visible_box_xyxy_px for p in item.frame.people if labelled(p)]
        assert len(rows) == len(expected)
        for row, box in zip(rows, expected):
            cls, cx, cy, w, h = row
            back = np.array([(cx - w / 2) * 160, (cy - h / 2) * 120, (cx + w / 2) * 160, (cy + h / 2) * 120])
            assert cls == 0
            np.testing.assert_allclose(back, box, atol=1e-3)
        image = root / "images" / "train" / f"{item.name}.jpg"
        assert image.stat().st_size > 1000


def test_dataset_files_describe_themselves(dataset):
    root, data_yaml = dataset
    data = yaml.safe_load(data_yaml.read_text())
    assert data["names"] == {0: "person"} and data["train"] == "images/train" and data["val"] == "images/val"
    assert (root / data["train"]).is_dir()
    info = json.loads((root / "dataset.json").read_text())
    assert info["frames"] == {"train": 3, "val": 2} and info["width"] == 160
    assert len(list((root / "labels" / "val").glob("*.txt"))) == 2


def test_splits_are_different_worlds():
    train = next(split_frames("train", 1, width=64, height=48))
    test = next(split_frames("test", 1, width=64, height=48))
    assert train.family == test.family  # both start the family cycle
    assert not np.array_equal(train.frame.rgb, test.frame.rgb)
    with pytest.raises(ValueError, match="unknown split"):
        next(split_frames("holdout", 1))


def test_render_only_writes_the_dataset_without_ultralytics(tmp_path):
    data = tmp_path / "data"
    assert main(["train-detector", "--data", str(data), "--run-dir", str(tmp_path / "run"), "--render-only",
                 "--train-frames", "1", "--val-frames", "1"]) == 0
    assert (data / "data.yaml").is_file() and len(list((data / "images" / "train").iterdir())) == 1


@pytest.mark.skipif(importlib.util.find_spec("ultralytics") is not None, reason="ultralytics is installed here")
def test_train_detector_without_the_extra_is_one_line(tmp_path, capsys):
    data = tmp_path / "data"
    assert main(["train-detector", "--data", str(data), "--run-dir", str(tmp_path / "run"),
                 "--train-frames", "1", "--val-frames", "1"]) == 2
    err = capsys.readouterr().err  # the rendering's progress bar, then the error
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1] == ("humandiffusion train-detector: ultralytics is not installed; "
                   "install the training extra: pip install -e '.[detector-train]'")


@pytest.mark.parametrize("argv,field", [(["--imgsz", "300"], "--imgsz"), (["--epochs", "0"], "--epochs"),
                                        (["--fraction", "1.5"], "--fraction")])
def test_train_detector_rejects_bad_arguments(tmp_path, capsys, argv, field):
    assert main(["train-detector", "--data", str(tmp_path), "--run-dir", str(tmp_path), *argv]) == 2
    assert field in capsys.readouterr().err
