"""``humandiffusion dry-run MISSION.yaml``: fly a mission against a SITL autopilot.

Without ``--connect`` the built-in SITL runs on loopback; with it, an external SITL (ArduPilot,
PX4) is flown and the simulated camera is rendered at the pose it reports.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from common.errors import InputError
from mission.commands.detector_options import add_detector_arguments, apply_detector_arguments

NAME = "dry-run"
HELP = "fly a mission against a SITL autopilot with the simulated camera"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mission", help="mission YAML file")
    parser.add_argument("--connect", help="MAVLink URL of an external SITL (default: start the built-in one)")
    parser.add_argument("--speedup", type=float, default=10.0, help="built-in SITL speed-up (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the camera noise and the detector")
    parser.add_argument("--log-dir", type=Path, help="the flight's log directory (default runs/NAME-TIME)")
    parser.add_argument("--camera-size", default="320x240", help="simulated camera WIDTHxHEIGHT (default 320x240)")
    parser.add_argument("--faults", default="mission",
                        help="faults to inject: mission (its faults: section, if any; default), none, default, "
                             "harsh, radio or a YAML file (docs/FAULTS.md)")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    add_detector_arguments(parser, choose_detector=True)


def camera_size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"must be WIDTHxHEIGHT, not {text!r}", field="--camera-size") from None
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise InputError(f"{width}x{height} is out of range (16 to 4096)", field="--camera-size")
    return width, height


def run(args: argparse.Namespace) -> int:
    from mission.dryrun import dry_run
    from mission.loader import load_mission
    from mission.outcome import exit_code, print_summary
    from mission.progress import progress_printer
    from perception.camera import CameraIntrinsics
    from sim.faults_config import load_fault_profile

    if not 0.1 <= args.speedup <= 100:
        raise InputError(f"must be from 0.1 to 100, not {args.speedup:g}", field="--speedup")
    width, height = camera_size(args.camera_size)
    mission = apply_detector_arguments(load_mission(args.mission), args)
    faults = load_fault_profile(args.faults, args.seed, mission.faults, str(mission.path))
    log_dir = args.log_dir or Path("runs") / f"{mission.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    progress, finish = progress_printer() if not args.quiet else (None, lambda: None)
    summary = dry_run(mission, log_dir, connect=args.connect, speedup=args.speedup, seed=args.seed,
                      intrinsics=CameraIntrinsics.d455(width, height), progress=progress,
                      faults=None if faults.empty else faults)
    finish()
    print_summary(summary, log_dir)
    return exit_code(summary)
