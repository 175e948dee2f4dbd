"""Frame time of the simulated camera (sim.render.Renderer), printed as a Markdown table.

``python bench/render_speed.py [--frames N] [--cpu K]`` renders the two shipped worlds along
their missions' routes (forward camera pitched 30° down at 1.5 m, as the dry run flies) at
640×480, 512×512 and 64×64, and reports the median and 95th percentile per frame, both as
CPU time of this process (what one core spends on a frame, whatever else shares the machine)
and as wall-clock time. ``--cpu`` pins the process (and OpenCV's threads) to one core.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from perception.camera import CameraIntrinsics, CameraMount, camera_pose_from_vehicle  # noqa: E402
from sim.render import Renderer  # noqa: E402
from sim.world import World, load_world  # noqa: E402

WORLDS = Path(__file__).resolve().parents[1] / "missions" / "worlds"
SIZES = ((640, 480), (512, 512), (64, 64))


def route_poses(world: World, count: int) -> list:
    """Camera poses along home → each site in turn, facing the way of travel.

    Points of the straight legs that fall in an obstacle (with 0.5 m clearance) are skipped:
    a vehicle flies round, it does not sit inside a wall.
    """
    stops = [world.home_ned[:2]] + [site.position_ned[:2] for site in world.sites.values()]
    legs = list(zip(stops[:-1], stops[1:]))
    grid = world.occupancy_grid(0.1, 0.5)
    poses = []
    k = 0
    while len(poses) < count:
        a, b = legs[k % len(legs)]
        frac = ((k // len(legs)) % count) / count
        k += 1
        position = a + (b - a) * frac
        if not grid.is_free_ne(position[None])[0]:
            continue
        yaw = math.atan2(b[1] - a[1], b[0] - a[0])
        poses.append(camera_pose_from_vehicle(np.array([*position, -1.5]), 0.0, 0.0, yaw,
                                              CameraMount()))
    return poses


def time_frames(world: World, size: tuple[int, int], frames: int) -> tuple[np.ndarray, np.ndarray]:
    """CPU and wall-clock milliseconds per frame."""
    renderer = Renderer(world, CameraIntrinsics.d455().scaled(*size), seed=0)
    poses = route_poses(world, frames)
    renderer.render(poses[0], 0.0)  # warm-up: first-touch allocations
    cpu, wall = [], []
    for k, pose in enumerate(poses):
        start_cpu, start_wall = time.process_time(), time.perf_counter()
        renderer.render(pose, 0.5 * k)
        cpu.append(time.process_time() - start_cpu)
        wall.append(time.perf_counter() - start_wall)
    return np.array(cpu) * 1000.0, np.array(wall) * 1000.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60, help="frames per world and size")
    parser.add_argument("--cpu", type=int, default=None, help="pin to this CPU core")
    args = parser.parse_args()
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})
        cv2.setNumThreads(1)   # the floor warp and post-processing, on that core alone
    worlds = [load_world(WORLDS / f"{name}.yaml")
              for name in ("accident_response", "search_and_locate")]
    print("| world | size | CPU median ms | CPU p95 ms | wall median ms | wall p95 ms |")
    print("|---|---|---|---|---|---|")
    for size in SIZES:
        for world in worlds:
            cpu, wall = time_frames(world, size, args.frames)
            print(f"| {world.name} | {size[0]}×{size[1]} | {np.median(cpu):.1f} | "
                  f"{np.percentile(cpu, 95):.1f} | {np.median(wall):.1f} | "
                  f"{np.percentile(wall, 95):.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
