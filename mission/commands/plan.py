"""``humandiffusion plan``: one plan from an image, a start and a goal pixel."""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

NAME = "plan"
HELP = "plan one path on an image with the diffusion planner; prints or writes the pixel path and timing"


def _pixel(text: str) -> tuple[float, float]:
    try:
        u, v = (float(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected U,V in pixels, got {text!r}") from None
    return u, v


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--image", type=Path, required=True, help="RGB image (PNG/JPEG)")
    parser.add_argument("--depth", type=Path, help="depth in metres (.npy, any size) to check the plan for collisions")
    parser.add_argument("--start", type=_pixel, required=True, help="start pixel U,V in the image")
    parser.add_argument("--goal", type=_pixel, required=True, help="goal pixel U,V (the person's feet)")
    parser.add_argument("--steps", type=int, default=2, help="DDIM steps (0: DDPM over all training steps)")
    parser.add_argument("--weights", type=Path, help="planner weights .pt (default: the shipped ones)")
    parser.add_argument("--backend", choices=("onnx", "torch"), default="onnx")
    parser.add_argument("--altitude", type=float, default=2.0, help="camera height above the floor, m (with --depth)")
    parser.add_argument("--hfov-deg", type=float, default=87.0, help="horizontal field of view of the image")
    parser.add_argument("--out", type=Path, help="write the plan as JSON here")


def run(args: argparse.Namespace) -> int:
    import cv2
    import numpy as np

    from common.errors import InputError
    from perception.camera import CameraIntrinsics, CameraMount, camera_pose_from_vehicle
    from planner.api import Planner
    from planner.depth_astar import CameraView
    from planner.project import pixels_to_floor_ned
    from planner.weights import DEFAULT_WEIGHTS_PT

    bgr = cv2.imread(str(args.image), cv2.IMREAD_COLOR)
    if bgr is None:
        raise InputError("not a readable image", file=args.image)
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    height, width = rgb.shape[:2]
    for name, (u, v) in (("--start", args.start), ("--goal", args.goal)):
        if not (0 <= u <= width and 0 <= v <= height):
            raise InputError(f"pixel ({u}, {v}) is outside the {width}x{height} image", field=name)
    if args.steps < 0:
        raise InputError("must not be negative", field="--steps")
    depth_m = view = None
    if args.depth is not None:
        try:
            depth_m = np.load(args.depth).astype(np.float32)
        except (OSError, ValueError):
            raise InputError("not a readable .npy array", file=args.depth) from None
        if depth_m.ndim != 2:
            raise InputError(f"expected a 2-D depth array, got shape {depth_m.shape}", file=args.depth)
        # The camera's pose relative to the vehicle, level and facing north at the origin: the
        # plan's floor points come out in that local frame.
        intrinsics = CameraIntrinsics.from_fov(width, height, math.radians(args.hfov_deg))
        view = CameraView(intrinsics, camera_pose_from_vehicle(np.array([0.0, 0.0, -args.altitude]),
                                                                0.0, 0.0, 0.0, CameraMount()))
    planner = Planner.from_weights(args.backend, args.weights or DEFAULT_WEIGHTS_PT,
                                   steps=args.steps or None)
    plan = planner.plan(rgb, np.array(args.start), np.array(args.goal), depth_m, view)
    result = {"path_px": np.round(plan.path_px, 2).tolist(), "duration_s": round(plan.duration_s, 4),
              "source": plan.source, "collision_free": plan.collision_free,
              "sampler": "ddpm" if not args.steps else f"ddim{args.steps}"}
    if view is not None:
        floor = pixels_to_floor_ned(plan.path_px, view.intrinsics, view.pose, depth_m)
        result["path_local_ned"] = np.round(floor, 3).tolist()
    text = json.dumps(result)
    if args.out is not None:
        args.out.write_text(text + "\n")
        print(f"{len(plan.path_px)} points, {plan.source}, {1e3 * plan.duration_s:.1f} ms -> {args.out}")
    else:
        print(text)
    return 0
