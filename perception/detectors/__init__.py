"""Detectors: each finds people in an RGB frame and returns :class:`Detection` s in frame pixels."""
from perception.detectors.base import PERSON_CLASS_ID, Detection, Detector
from perception.detectors.oracle import OracleDetector, OracleNoise
from perception.detectors.yolo_onnx import YoloOnnxDetector

__all__ = ["PERSON_CLASS_ID", "Detection", "Detector", "OracleDetector", "OracleNoise", "YoloOnnxDetector"]
