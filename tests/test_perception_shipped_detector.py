"""The shipped person detector: the file, its provenance, and real ONNX inference on rendered frames."""
import hashlib
import json
import math

import numpy as np
import pytest

from mission.flight_setup import make_detector
from mission.loader import load_mission
from perception.camera import CameraIntrinsics, camera_pose_from_vehicle
from perception.detector_eval import iou_matrix
from perception.detectors.yolo_onnx import SHIPPED_WEIGHTS_ONNX, YoloOnnxDetector
from sim.render import Renderer
from sim.world import load_world


@pytest.fixture(scope="module")
def detector():
    return YoloOnnxDetector()


def test_shipped_weights_are_small_and_traced(detector):
    assert detector.model_path == SHIPPED_WEIGHTS_ONNX
    assert detector.input_size == 320  # the flight input, from the export's metadata
    assert SHIPPED_WEIGHTS_ONNX.stat().st_size < 12e6
    provenance = json.loads(SHIPPED_WEIGHTS_ONNX.with_suffix(".json").read_text())
    assert provenance["sha256"] == hashlib.sha256(SHIPPED_WEIGHTS_ONNX.read_bytes()).hexdigest()
    assert provenance["architecture"] == "yolo11n.yaml" and provenance["pretrained"] is False
    assert provenance["command"].startswith("humandiffusion train-detector")


def test_shipped_missions_fly_the_shipped_detector():
    for name in ("accident_response", "search_and_locate"):
        detector = make_detector(load_mission(f"missions/{name}.yaml"), seed=0)
        assert isinstance(detector, YoloOnnxDetector) and detector.model_path == SHIPPED_WEIGHTS_ONNX


@pytest.mark.parametrize("size,distance_m", [((640, 480), 4.0), ((320, 240), 6.0)])
def test_finds_the_doctor_in_the_handover_world(detector, size, distance_m):
    world = load_world("missions/worlds/accident_response.yaml")
    doctor = world.person("doctor")
    doctor_ne = world.person_position_ned(doctor, 0.0)[:2]
    # From home's side, level with the doctor, looking at them with the default forward camera.
    vehicle_ne = doctor_ne + np.array([-distance_m, 0.0])
    pose = camera_pose_from_vehicle(np.array([*vehicle_ne, -1.5]), 0.0, 0.0, 0.0)
    frame = Renderer(world, intrinsics=CameraIntrinsics.d455(*size)).render(pose)
    (truth,) = [p for p in frame.people if p.name == "doctor"]
    assert truth.visible_fraction > 0.9
    detections = [d for d in detector.detect(frame.rgb) if d.confidence >= 0.5]
    assert detections, "the doctor, in plain view, was not found"
    best = max(detections, key=lambda d: iou_matrix(d.box_xyxy_px, truth.visible_box_xyxy_px)[0, 0])
    assert iou_matrix(best.box_xyxy_px, truth.visible_box_xyxy_px)[0, 0] >= 0.5
    truth_centre = (truth.visible_box_xyxy_px[:2] + truth.visible_box_xyxy_px[2:]) / 2.0
    assert np.linalg.norm(best.centre_px - truth_centre) < 0.03 * math.hypot(*size)
