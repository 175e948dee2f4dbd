"""How a flight's summary reads on the terminal and which exit code it gives."""
from __future__ import annotations

from pathlib import Path

from mission.cli import EXIT_LINK_FAILED, EXIT_MISSION_FAILED, EXIT_OK
from mission.executive import OUTCOME_LINK_LOST, OUTCOME_SUCCEEDED


def exit_code(summary: dict) -> int:
    if summary["outcome"] == OUTCOME_SUCCEEDED:
        return EXIT_OK
    if summary["outcome"] == OUTCOME_LINK_LOST:
        return EXIT_LINK_FAILED
    return EXIT_MISSION_FAILED


def print_summary(summary: dict, log_dir: Path) -> None:
    line = f"{summary['mission']}: {summary['outcome']} in {summary['duration_s']:.1f} s"
    line += f" ({summary['wall_s']:.1f} s wall)"
    if summary.get("reason"):
        line += f": {summary['reason']}"
    print(line)
    for step in summary["steps"]:
        print(f"  {step['name']:<40} {step['result']}" + (f"  ({step['message']})" if step["message"] else ""))
    for name, distance_m in summary.get("closest_horizontal_approach_m", {}).items():
        print(f"  closest horizontal approach to {name}: {distance_m:.2f} m")
    if summary.get("closest_obstacle"):
        closest = summary["closest_obstacle"]
        print(f"  closest approach to an obstacle: {closest['distance_m']:.2f} m ({closest['what']})")
    if summary.get("ground_truth") not in (None, "simulator"):
        print(f"  scored at the {summary['ground_truth']}")
    print(f"  log: {log_dir}")
