"""``humandiffusion launch MISSION.yaml --connect URL --camera SOURCE``: a real flight.

It never guesses: without an explicit vehicle connection, a camera and a geofence it refuses to
start. ``SOURCE`` is a video file, a folder of frames (RGB PNGs with optional depth ``.npy``),
a V4L2 device or a RealSense (``perception.sources.open_camera``).
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from common.errors import InputError
from mission.commands.detector_options import add_detector_arguments, apply_detector_arguments
from perception.sources.spec import SPEC_HELP, open_camera

NAME = "launch"
HELP = "fly a mission on a real vehicle (needs --connect and --camera)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mission", help="mission YAML file")
    parser.add_argument("--connect", help="MAVLink URL of the vehicle, e.g. udpin:0.0.0.0:14550 (required)")
    parser.add_argument("--camera", help="camera source (required): " + SPEC_HELP)
    parser.add_argument("--log-dir", type=Path, help="the flight's log directory (default runs/NAME-TIME)")
    add_detector_arguments(parser, choose_detector=False)


def run(args: argparse.Namespace) -> int:
    from mission.flight_setup import fly
    from mission.loader import load_mission
    from mission.outcome import exit_code, print_summary
    from mission.perception_loop import Capture

    if not args.connect:
        raise InputError("a real flight needs an explicit vehicle connection", field="--connect")
    if not args.camera:
        raise InputError("a real flight needs an explicit camera source", field="--camera")
    mission = apply_detector_arguments(load_mission(args.mission), args)
    if mission.perception.detector == "oracle":
        # The oracle reads the simulator's ground truth: on a real camera it would never see anyone.
        raise InputError("a real flight needs a detector that looks at the frames: "
                         "'perception.detector: yolo' (or --weights MODEL.onnx)",
                         file=mission.path, field="perception.detector")
    if mission.safety.geofence is None:
        raise InputError("a real flight needs a geofence (safety.geofence)", file=mission.path, field="safety.geofence")
    camera = open_camera(args.camera)

    def capture(pose, t_s: float) -> Capture:
        reading = camera.read()
        if reading is None:
            raise RuntimeError("the camera source has no more frames")
        return Capture(reading.rgb, reading.depth_m)

    log_dir = args.log_dir or Path("runs") / f"{mission.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    try:
        summary = fly(mission, args.connect, capture, camera.intrinsics, log_dir)
    finally:
        camera.close()
    print_summary(summary, log_dir)
    return exit_code(summary)
