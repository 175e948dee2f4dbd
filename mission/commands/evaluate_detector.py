"""``humandiffusion evaluate-detector``: a YOLO ONNX person detector on held-out rendered frames.

The frames are the ``test`` split of :mod:`sim.detector_frames` (random worlds that training,
which renders ``train`` and ``val``, never saw), 640×480 by default. Quality comes from
:class:`perception.detector_eval.DetectionTally` at the mission's confidence threshold; latency
is ``YoloOnnxDetector.detect`` per frame (batch 1, this CPU) at each ``--latency-sizes`` input.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import cv2

from mission.schema import PerceptionConfig

NAME = "evaluate-detector"
HELP = "precision, recall, mAP50, goal-centre error and latency of a YOLO ONNX detector on held-out rendered frames"

# The confidence a mission keeps detections from (perception.confidence_min's default).
_MISSION_CONFIDENCE_MIN = PerceptionConfig.confidence_min
_AP_CONFIDENCE_FLOOR = 0.001  # detections scored for AP50 go down to here, as ultralytics' val


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--weights", type=Path, help="YOLO ONNX model (default: the shipped person detector)")
    parser.add_argument("--frames", type=int, default=500, help="held-out frames to render and score")
    parser.add_argument("--seed", type=int, default=0, help="seed of the held-out worlds")
    parser.add_argument("--split", choices=("test", "val"), default="test",
                        help="the held-out test worlds, or the validation worlds (to choose --conf on)")
    parser.add_argument("--frame-size", default="640x480", help="rendered WIDTHxHEIGHT (default 640x480)")
    parser.add_argument("--input-size", type=int, help="network input for the quality figures (default: the model's)")
    parser.add_argument("--conf", type=float, default=_MISSION_CONFIDENCE_MIN,
                        help=f"confidence threshold for precision and recall (default {_MISSION_CONFIDENCE_MIN})")
    parser.add_argument("--latency-sizes", default="640,320", help="network inputs to time, comma-separated")
    parser.add_argument("--latency-frames", type=int, default=50, help="frames timed per input size")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument("--out", type=Path, help="also write the JSON report here")


def run(args: argparse.Namespace) -> int:
    from common.errors import InputError
    from mission.commands.dry_run import camera_size
    from perception.detector_eval import DetectionTally, time_detector
    from perception.detectors.yolo_onnx import SHIPPED_WEIGHTS_ONNX, YoloOnnxDetector
    from sim.detector_frames import labelled, split_frames

    if args.frames < 1 or args.latency_frames < 1:
        raise InputError("must be at least 1", field="--frames" if args.frames < 1 else "--latency-frames")
    if not 0.0 < args.conf < 1.0:
        raise InputError("must be between 0 and 1", field="--conf")
    try:
        latency_sizes = [int(v) for v in args.latency_sizes.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"must be integers separated by commas, not {args.latency_sizes!r}",
                         field="--latency-sizes") from None
    width, height = camera_size(args.frame_size)
    weights = args.weights or SHIPPED_WEIGHTS_ONNX
    detector = YoloOnnxDetector(weights, input_size=args.input_size, conf_threshold=_AP_CONFIDENCE_FLOOR)
    timed = {size: YoloOnnxDetector(weights, input_size=size) for size in latency_sizes}

    tally = DetectionTally(conf_threshold=args.conf)
    frames_rgb: list = []
    for item in split_frames(args.split, args.frames, seed=args.seed, width=width, height=height):
        people = item.frame.people
        tally.add_frame(detector.detect(item.frame.rgb), people, [labelled(p) for p in people])
        if len(frames_rgb) < args.latency_frames:
            frames_rgb.append(item.frame.rgb)
    report = {
        "weights": str(weights), "split": args.split, "seed": args.seed, "frame_size": [width, height],
        "input_size": detector.input_size, **tally.report(),
        "latency_ms": {str(size): time_detector(d.detect, frames_rgb) for size, d in timed.items()},
        "machine": {"cpus": _cpu_count(), "cv2": cv2.__version__, "cv2_threads": cv2.getNumThreads(),
                    "python": platform.python_version()},
        "date_utc": time.strftime("%Y-%m-%d", time.gmtime()),
    }
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2) if args.json else _summary(report))
    return 0


def _cpu_count() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _fmt(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def _range(bounds: list) -> str:
    low, high = bounds
    return f"{low:g}+" if high is None else f"{low:g}-{high:g}"


def _summary(report: dict) -> str:
    target = report["recall_half_visible_within_8m"]
    error = report["goal_centre_error_px"]["half_visible_within_8m"]
    lines = [
        f"{report['frames']} held-out frames {report['frame_size'][0]}x{report['frame_size'][1]}, "
        f"input {report['input_size']}, {report['people_labelled']} people labelled",
        f"precision {_fmt(report['precision'])}  recall {_fmt(report['recall'])}  mAP50 {_fmt(report['map50'])}"
        f"  (conf >= {report['conf_threshold']:g}, IoU >= {report['iou_match']:g})",
        f"recall, at least half visible within 8 m: {_fmt(target['recall'])} of {target['people']}",
    ]
    for key, unit in (("recall_by_visible_fraction", ""), ("recall_by_distance_m", " m")):
        cells = [f"{_range(b['range'])}{unit}: {_fmt(b['recall'])} ({b['people']})" for b in report[key]]
        lines.append(f"{key.replace('_', ' ')}: " + ", ".join(cells))
    lines.append(f"goal-centre error px (half visible, within 8 m): median {_fmt(error['median'], 2)}, "
                 f"p90 {_fmt(error['p90'], 2)}, max {_fmt(error['max'], 2)}")
    for size, timing in report["latency_ms"].items():
        lines.append(f"latency at {size}: median {timing['median_wall_ms']} ms wall, "
                     f"{timing['median_cpu_ms']} ms CPU, p90 {timing['p90_wall_ms']} ms")
    return "\n".join(lines)
