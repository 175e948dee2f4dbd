"""Live camera sources (V4L2, RealSense) and --weights: what a user sees when one cannot be opened.

No camera is attached here, so OpenCV's VideoCapture and pyrealsense2 are mocked for the error
paths a real device can take; everything else runs for real.
"""
import sys
import types

import cv2
import numpy as np
import pytest

from common.errors import InputError
from mission.cli import main
from perception.sources import DeviceSource, ImageFolderSource, open_camera
from perception.sources import device as device_module
from perception.sources.realsense import RealSenseSource


def test_a_device_that_is_not_there_is_one_line():
    with pytest.raises(InputError) as error:
        open_camera("/dev/video63")
    assert str(error.value) == "/dev/video63: cannot open the camera device (is it connected, and free?)"


class _SilentCapture:
    """A device that opens but never delivers a frame (a camera busy elsewhere, a bad driver)."""

    def __init__(self, *args):
        pass

    def isOpened(self):
        return True

    def set(self, *args):
        return True

    def read(self):
        return False, None

    def release(self):
        pass


def test_a_device_that_gives_no_frames_is_one_line(monkeypatch):
    monkeypatch.setattr(device_module.cv2, "VideoCapture", _SilentCapture)
    with pytest.raises(InputError) as error:
        DeviceSource(2)
    assert str(error.value) == "/dev/video2: the camera device gives no frames"


def test_realsense_without_pyrealsense2_is_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # import fails as if not installed
    with pytest.raises(InputError) as error:
        open_camera("realsense")
    assert str(error.value) == ("--camera: pyrealsense2 is not installed; install the RealSense extra: "
                                "pip install -e '.[realsense]'")


def test_realsense_that_cannot_start_is_one_line(monkeypatch):
    fake = types.SimpleNamespace(
        config=lambda: types.SimpleNamespace(enable_device=lambda serial: None, enable_stream=lambda *a: None),
        stream=types.SimpleNamespace(color="color", depth="depth"),
        format=types.SimpleNamespace(rgb8="rgb8", z16="z16"))

    class Pipeline:
        def start(self, config):
            raise RuntimeError("No device connected\n")

    fake.pipeline = Pipeline
    monkeypatch.setitem(sys.modules, "pyrealsense2", fake)
    with pytest.raises(InputError) as error:
        RealSenseSource(serial="123456")
    assert str(error.value) == "--camera: cannot start RealSense 123456 at 640×480 30 fps (No device connected)"


def test_camera_spec_opens_folders_and_refuses_nothing(tmp_path):
    cv2.imwrite(str(tmp_path / "000.png"), np.zeros((48, 64, 3), np.uint8))
    source = open_camera(str(tmp_path))
    assert isinstance(source, ImageFolderSource) and source.intrinsics.width == 64
    with pytest.raises(InputError, match="no camera source at 'nothing.mp4'"):
        open_camera("nothing.mp4")


def test_dry_run_weights_that_do_not_exist_are_one_line(tmp_path, capsys):
    missing = tmp_path / "yolo11n.onnx"
    assert main(["dry-run", "missions/search_and_locate.yaml", "--weights", str(missing), "--quiet"]) == 2
    assert capsys.readouterr().err.strip() == f"humandiffusion dry-run: {missing}: model file not found"


def test_dry_run_weights_that_are_not_a_model_are_one_line(tmp_path, capsys):
    garbage = tmp_path / "yolo11n.onnx"
    garbage.write_bytes(b"\x00not a model\xff" * 20)
    assert main(["dry-run", "missions/search_and_locate.yaml", "--weights", str(garbage), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"humandiffusion dry-run: {garbage}: not a readable ONNX model") and "\n" not in err
