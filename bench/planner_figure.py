"""A figure of eight test views with the ground truth and the shipped planner's paths.

``python bench/planner_figure.py --data DATA --out docs/images/planner_test_scenes.png`` draws
the first four straight and the first four detour views of DATA's test split (64×64, as the
network sees them): the A* ground truth (dashed), the DDIM-2 path alone, and the runtime plan
(with the depth check and the A* fallback; marked when the fallback replaced the diffusion path),
each titled with whether its floor projection stays out of the inflated obstacles.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.api import Planner  # noqa: E402
from planner.dataset import camera_pose_of, load_split, occupancy_grid_of, planner_intrinsics  # noqa: E402
from planner.depth_astar import CameraView  # noqa: E402
from planner.project import collides, pixels_to_floor_ned  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--out", type=Path, default=Path("docs/images/planner_test_scenes.png"))
    args = parser.parse_args()
    samples = load_split(args.data, "test")
    straight = samples["path_len"] == 2
    chosen = list(np.flatnonzero(straight)[:4]) + list(np.flatnonzero(~straight)[:4])
    planner = Planner.from_weights()
    intrinsics = planner_intrinsics()
    figure, axes = plt.subplots(2, 4, figsize=(13, 7))
    for ax, i in zip(axes.ravel(), chosen):
        pose = camera_pose_of(samples, i)
        alone = planner.plan(samples["rgb"][i], samples["start_px"][i], samples["goal_px"][i])
        runtime = planner.plan(samples["rgb"][i], samples["start_px"][i], samples["goal_px"][i],
                               samples["depth_m"][i], CameraView(intrinsics, pose))

        def free(path_px: np.ndarray, pose=pose, i=i) -> str:
            floor_ne = pixels_to_floor_ned(path_px, intrinsics, pose)[:, :2]
            return "free" if not collides(floor_ne, occupancy_grid_of(samples, i)) else "collides"

        truth = samples["path_px"][i, :samples["path_len"][i]]
        ax.imshow(samples["rgb"][i], extent=(0, 64, 64, 0))
        ax.plot(truth[:, 0], truth[:, 1], "--", color="yellow", lw=2, label="A* ground truth")
        ax.plot(alone.path_px[:, 0], alone.path_px[:, 1], color="white", lw=1.5, label="DDIM-2")
        ax.plot(runtime.path_px[:, 0], runtime.path_px[:, 1], color="red", lw=1.2, ls=":",
                label="runtime (depth check, A* fallback)")
        ax.plot(*samples["start_px"][i], "o", color="cyan")
        ax.plot(*samples["goal_px"][i], "*", color="magenta", ms=10)
        ax.set_title(f"test {i} ({'straight' if straight[i] else 'detour'})\nDDIM-2 {free(alone.path_px)}, "
                     f"runtime {runtime.source} {free(runtime.path_px)}", fontsize=9)
        ax.set_xlim(0, 64)
        ax.set_ylim(64, 0)  # a fallback path may leave the view; the figure keeps to the image
        ax.set_xticks([])
        ax.set_yticks([])
    axes[0, 0].legend(loc="lower left", fontsize=7)
    figure.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(args.out, dpi=80)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
