"""How fast the built-in SITL runs against the wall clock, printed as a Markdown table.

``python bench/sitl_speed.py [--sim-seconds S]`` boots the SITL at each speedup, lets a plain
pymavlink GCS (all streams at 4 Hz, heartbeats on the vehicle clock) take off and fly velocity
targets for ``S`` simulated seconds, and reports the achieved speed ratio (simulated s per wall
s) and the CPU time the SITL thread and the client spent per simulated second. The loop slows the
simulated clock down rather than skip when the host cannot keep up, so the ratio is what a
caller really gets.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from sitl_client import hover, start_sitl  # noqa: E402

SPEEDUPS = (1.0, 5.0, 20.0, 50.0, 100.0)


def measure(speedup: float, sim_seconds: float) -> tuple[float, float]:
    # DISARM_DELAY 0: at 100x the 10 s auto-disarm is 0.1 wall s, shorter than arm-to-takeoff here.
    sitl, client = start_sitl(speedup=speedup, ekf_ready_s=1.0, params={"DISARM_DELAY": 0})
    try:
        hover(sitl, client, 1.5)
        wall0, cpu0, sim0 = time.monotonic(), time.process_time(), sitl.sim_time_s
        while sitl.sim_time_s - sim0 < sim_seconds:
            t = sitl.sim_time_s - sim0
            client.velocity_target(0.5 * math.cos(t / 3.0), 0.5 * math.sin(t / 3.0), 0.0)
            time.sleep(0.1 / speedup)
        sim_s = sitl.sim_time_s - sim0
        return sim_s / (time.monotonic() - wall0), (time.process_time() - cpu0) / sim_s
    finally:
        client.close()
        sitl.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-seconds", type=float, default=30.0)
    args = parser.parse_args()
    print("| speedup asked | achieved (sim s / wall s) | CPU ms per simulated s (SITL + client) |")
    print("|---|---|---|")
    for speedup in SPEEDUPS:
        seconds = min(args.sim_seconds, 10.0) if speedup == 1.0 else args.sim_seconds
        ratio, cpu_s = measure(speedup, seconds)
        print(f"| {speedup:g} | {ratio:.1f} | {cpu_s * 1000:.1f} |", flush=True)


if __name__ == "__main__":
    main()
