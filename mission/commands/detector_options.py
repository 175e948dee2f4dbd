"""``--detector`` and ``--weights`` for the commands that fly: the mission's detector, overridden.

``--weights`` takes a YOLO-11 ONNX export (COCO with person = class 0, or a person-only model)
and implies the YOLO detector; the model is opened here, so a missing or unreadable file is one
error line before anything connects.
"""
from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from mission.schema import Mission


def add_detector_arguments(parser: argparse.ArgumentParser, *, choose_detector: bool) -> None:
    if choose_detector:
        parser.add_argument("--detector", choices=("yolo", "oracle"),
                            help="override perception.detector (oracle: the simulator's ground truth, for fast tests)")
    parser.add_argument("--weights", type=Path,
                        help="YOLO ONNX model to detect people with (overrides perception.weights)")


def apply_detector_arguments(mission: Mission, args: argparse.Namespace) -> Mission:
    """``mission`` with its perception section changed as the arguments say; checks the model."""
    from perception.detectors.yolo_onnx import YoloOnnxDetector

    perception = mission.perception
    detector = getattr(args, "detector", None)
    if args.weights is not None:
        perception = dataclasses.replace(perception, detector="yolo", weights=args.weights.resolve())
    if detector is not None:
        perception = dataclasses.replace(perception, detector=detector)
    if perception.detector == "yolo":
        # Opening it checks the file, the graph and the output layout; the flight opens it again.
        YoloOnnxDetector(*(() if perception.weights is None else (perception.weights,)))
    return dataclasses.replace(mission, perception=perception)
