"""Time per plan of the shipped planner at batch 1, printed as a Markdown table.

``python bench/planner_latency.py --data DATA [--plans N] [--threads 1,2]`` plans the first N
test views of DATA (``humandiffusion dataset``'s shards) through ``Planner.plan``, the call the
executive makes: with DDIM at 2 steps (the default) without depth, and with depth and the
camera (the runtime configuration: the collision check and the A* fallback), and with DDPM over
all steps on a few views. It reports wall time and CPU time per plan (CPU time of the whole
process, all threads: on a machine other jobs load, it is what a plan costs; the wall time is what
it took there) and the load average before and after.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.api import Planner  # noqa: E402
from planner.dataset import camera_pose_of, load_split, planner_intrinsics  # noqa: E402
from planner.depth_astar import CameraView  # noqa: E402

WARM_UP_PLANS = 3


def time_plans(planner: Planner, samples: dict, indices: list[int], with_depth: bool) -> tuple[np.ndarray, np.ndarray]:
    """Wall and CPU milliseconds of each plan after a few untimed ones."""
    def plan(i: int):
        extra = ((samples["depth_m"][i], CameraView(planner_intrinsics(), camera_pose_of(samples, i)))
                 if with_depth else (None, None))
        return planner.plan(samples["rgb"][i], samples["start_px"][i], samples["goal_px"][i], *extra)

    for _ in range(WARM_UP_PLANS):
        plan(indices[0])
    wall, cpu = [], []
    for i in indices:
        wall_0, cpu_0 = time.perf_counter(), time.process_time()
        plan(i)
        wall.append(time.perf_counter() - wall_0)
        cpu.append(time.process_time() - cpu_0)
    return 1e3 * np.array(wall), 1e3 * np.array(cpu)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--plans", type=int, default=100)
    parser.add_argument("--ddpm-plans", type=int, default=5)
    parser.add_argument("--threads", default="2,1", help="OpenCV dnn threads, a comma list")
    args = parser.parse_args()
    samples = load_split(args.data, "test", args.plans)
    indices = list(range(len(samples["start_px"])))
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print("| sampler | depth check + fallback | threads | plans | wall ms (mean, median, p95) | CPU ms (mean, median) |")
    print("|---|---|---|---|---|---|")
    for threads in (int(t) for t in args.threads.split(",")):
        cv2.setNumThreads(threads)
        for steps, with_depth, chosen in ((2, False, indices), (2, True, indices),
                                          (None, False, indices[:args.ddpm_plans])):
            wall, cpu = time_plans(Planner.from_weights(steps=steps), samples, chosen, with_depth)
            print(f"| {'DDIM-2' if steps else 'DDPM-100'} | {'yes' if with_depth else 'no'} | {threads} "
                  f"| {len(chosen)} | {wall.mean():.1f}, {np.median(wall):.1f}, {np.percentile(wall, 95):.1f} "
                  f"| {cpu.mean():.1f}, {np.median(cpu):.1f} |", flush=True)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
