"""The text ``inspect`` prints: outcome, steps, fallbacks, closest approaches, a timeline.

Times are seconds since the mission's first tick (``+12.3 s``); the status log's own
``time_s`` is the vehicle clock, which starts when the autopilot boots.
"""
from __future__ import annotations

import yaml

from mission.inspect import episodes
from mission.inspect.logdir import FlightLog
from mission.inspect.treetext import blackboard_text, tree_at


def report(log: FlightLog) -> str:
    history, summary = log.history, log.summary
    t0_s = history.times_s[0]
    end_s = history.times_s[-1]
    lines = [_outcome_line(summary), ""]

    lines.append("Steps")
    for run in episodes.steps(history, summary):
        stop_s = run.end_s if run.end_s is not None else end_s
        lines.append(f"  {_t(run.start_s, t0_s)} {run.name:<36} {stop_s - run.start_s:6.1f} s  {run.result}"
                     + (f"  ({run.message})" if run.message else ""))

    lines += ["", "Fallbacks taken"]
    taken = episodes.fallbacks(history, summary)
    for fallback in taken:
        where = f"  [{fallback.step}]" if fallback.step else ""
        lines.append(f"  {_t(fallback.start_s, t0_s)} {fallback.kind:<10} {fallback.text}{where}")
    if not taken:
        lines.append("  none: every step went as planned")

    closest = summary.get("closest_horizontal_approach_m") or {}
    lines += ["", "Closest horizontal approach"]
    if summary.get("ground_truth") not in (None, "simulator"):
        lines.append(f"  scored at the {summary['ground_truth']}")
    standoff_m = standoff_from_mission(log.mission_text)
    for name, distance_m in closest.items():
        verdict = ""
        if standoff_m is not None:
            verdict = "  ok" if distance_m >= standoff_m - 0.05 else f"  INSIDE the {standoff_m:g} m stand-off"
        lines.append(f"  {name:<12} {distance_m:5.2f} m{verdict}")
    if not closest:
        lines.append("  not recorded (no ground truth: a real flight or an external SITL)"
                     if "ground_truth" not in summary else "  no people in the world")
    lines += obstacle_lines(summary)

    lines += ["", "Timeline (status changes)"]
    lines += timeline_lines(log)
    return "\n".join(lines)


def obstacle_lines(summary: dict) -> list[str]:
    """The closest true approach to an obstacle and any contact, where the ground truth was scored."""
    if "ground_truth" not in summary:
        return []
    lines = ["", "Closest approach to obstacles (centre of the body)"]
    closest = summary.get("closest_obstacle")
    lines.append(f"  {closest['distance_m']:5.2f} m  {closest['what']} at {_t(closest['time_s'], 0.0).strip()} vehicle time"
                 if closest else "  not airborne")
    contact = summary.get("contact")
    if contact:
        north, east, down = contact["position_ned"]
        lines.append(f"  CRASH: hit {contact['what']} at north {north:.2f} m, east {east:.2f} m, "
                     f"altitude {-down:.2f} m, {contact['time_s']:.1f} s vehicle time")
    return lines


def timeline_lines(log: FlightLog) -> list[str]:
    history = log.history
    t0_s = history.times_s[0]
    rows = []
    for change in history.status_changes():
        if change.previous_status is None and change.status == "INVALID":
            continue  # not yet ticked: the first line says so of most of the tree
        name = history.nodes[change.node].name
        before = change.previous_status or "-"
        rows.append(f"  {_t(change.time_s, t0_s)} {name:<40} {before:>7} -> {change.status:<7}"
                    + (f"  {change.message}" if change.message else ""))
    return rows


def at_time(log: FlightLog, seconds: float) -> str:
    """The tree with statuses and the blackboard at ``seconds`` after the first tick."""
    history = log.history
    index = history.index_at(history.times_s[0] + seconds)
    header = (f"{log.name} at {_t(history.times_s[index], history.times_s[0]).strip()} "
              f"(tick {history.ticks[index]}, vehicle time {history.times_s[index]:.2f} s)")
    return "\n".join([header, "", tree_at(history, index), "", blackboard_text(history.blackboard_at(index))])


def _outcome_line(summary: dict) -> str:
    line = f"{summary.get('mission', '?')}: {summary['outcome']}"
    if "duration_s" in summary:
        line += f" after {summary['duration_s']:.1f} s"
    if summary.get("reason"):
        line += f": {summary['reason']}"
    tick_ms = summary.get("tick_ms")
    if tick_ms:
        line += f"  ({summary.get('ticks', '?')} ticks, median {tick_ms['median']:.2f} ms, p99 {tick_ms['p99']:.2f} ms)"
    return line


def standoff_from_mission(mission_text: str) -> float | None:
    try:
        safety = (yaml.safe_load(mission_text) or {}).get("safety") or {}
        return float(safety["standoff_m"])
    except (yaml.YAMLError, AttributeError, KeyError, TypeError, ValueError):
        return None


def _t(time_s: float, t0_s: float) -> str:
    return f"{time_s - t0_s:+8.1f} s"
