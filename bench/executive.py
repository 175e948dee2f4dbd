"""Dry-run each shipped mission over many seeds: how often it succeeds, the closest approach
to a person, and the executive's tick time (median, p99).

    python bench/executive.py --seeds 20 --speedup 20

Prints a Markdown table for docs/BENCHMARKS.md ("Executive"). The flights' logs go to a
temporary directory that is removed afterwards.
"""
from __future__ import annotations

import argparse
import logging
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mission.dryrun import dry_run  # noqa: E402
from mission.inspect.history import read_history  # noqa: E402
from mission.loader import load_mission  # noqa: E402
from mission.statuslog import TREE_LOG  # noqa: E402
from perception.camera import CameraIntrinsics  # noqa: E402

MISSIONS = ("missions/accident_response.yaml", "missions/search_and_locate.yaml")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--speedup", type=float, default=20.0)
    parser.add_argument("--camera-size", default="160x120")
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    width, height = (int(v) for v in args.camera_size.split("x"))
    intrinsics = CameraIntrinsics.d455(width, height)
    rows = []
    for mission_path in MISSIONS:
        mission = load_mission(mission_path)
        successes, closest, walls, tick_ms, failures = 0, [], [], [], []
        for seed in tqdm(range(args.seeds), desc=mission.name):
            with tempfile.TemporaryDirectory() as log_dir:
                began = time.monotonic()
                summary = dry_run(mission, Path(log_dir), speedup=args.speedup, seed=seed, intrinsics=intrinsics)
                walls.append(time.monotonic() - began)
                tick_ms.extend(_tick_durations_ms(Path(log_dir) / TREE_LOG))
            ok = (summary["outcome"] == "succeeded"
                  and min(summary["closest_horizontal_approach_m"].values()) >= 0.95)
            successes += ok
            closest.append(min(summary["closest_horizontal_approach_m"].values()))
            if not ok:
                failures.append(f"seed {seed}: {summary['outcome']} ({summary['reason']})")
        rows.append((mission.name, successes, args.seeds, min(closest), np.median(walls),
                     np.median(tick_ms), np.percentile(tick_ms, 99), failures))
    print(f"\n`python bench/executive.py --seeds {args.seeds} --speedup {args.speedup:g} "
          f"--camera-size {args.camera_size}` — 2-core CPU, no GPU, {time.strftime('%Y-%m-%d')}\n")
    print("| mission | succeeded (all steps, ≥ 0.95 m from everyone) | closest approach, worst seed | "
          "wall per flight (median) | tick median | tick p99 |")
    print("|---|---|---|---|---|---|")
    for name, ok, n, worst, wall, median, p99, _ in rows:
        print(f"| {name} | {ok}/{n} | {worst:.2f} m | {wall:.1f} s | {median:.2f} ms | {p99:.2f} ms |")
    for name, *_, failures in rows:
        for failure in failures:
            print(f"- {name}, {failure}")


def _tick_durations_ms(path: Path) -> list[float]:
    return read_history(path).durations_ms


if __name__ == "__main__":
    main()
