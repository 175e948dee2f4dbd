"""The blackboard keys the executive and the behaviours share, and JSON-safe snapshots of them.

The executive writes the vehicle's state and the perception results each tick; behaviours
read them and post what they decide. Only plain data (numbers, strings, lists, dicts) goes on
the blackboard, so every change can be written to the status log; big things (camera frames,
the vehicle link) live on :class:`mission.context.MissionContext`.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import py_trees

# Written by the executive every tick.
TIME_S = "/vehicle/time_s"                 # the mission clock (vehicle time), seconds
POSITION_NED = "/vehicle/position_ned"     # [north, east, down] m, as the autopilot reports it
VELOCITY_NED = "/vehicle/velocity_ned"     # m/s
YAW_RAD = "/vehicle/yaw_rad"
BATTERY_PCT = "/vehicle/battery_pct"
MODE = "/vehicle/mode"
ARMED = "/vehicle/armed"
LINK_OK = "/vehicle/link_ok"              # false once the link has been quiet past the ride-out window
LINK_QUIET = "/vehicle/link_quiet"        # quiet, and being ridden out: the tree is not ticked
POSITION_OK = "/vehicle/position_ok"

VEHICLE_KEYS = (TIME_S, POSITION_NED, VELOCITY_NED, YAW_RAD, BATTERY_PCT, MODE, ARMED, LINK_OK, POSITION_OK)

DETECTIONS = "/perception/detections"      # people detected in the latest frame (above the confidence)

# Written by behaviours.
LOOK_FOR = "/perception/look_for"          # {"role": str, "near_ne": [n, e], "radius_m": r} or None
SAFETY_TRIPPED = "/safety/tripped"         # None, or why a guard preempted the mission
GRIPPER_HOLDING = "/gripper/holding"       # bool
STEP = "/mission/step"                     # the step now running, "3 find doctor near hospital"
PLAN = "/planner/plan"                     # the latest approach path: role, source, time_s, goal_ned, waypoints_ned
ROUTE = "/planner/route"                   # the latest transit route: leg, time_s, waypoints_ned


def target_key(role: str) -> str:
    """Per-role target state written by the executive: state, goal_ned, last_seen_s."""
    return f"/targets/{role}"


def plain(value: Any) -> Any:
    """``value`` as JSON-safe plain data (numpy arrays and scalars become lists and floats)."""
    if isinstance(value, np.ndarray):
        return [plain(v) for v in value.tolist()]
    if isinstance(value, (np.floating, float)):
        return round(float(value), 4)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def snapshot() -> dict[str, Any]:
    """Every blackboard key and its (plain) value."""
    return {key: plain(value) for key, value in py_trees.blackboard.Blackboard.storage.items()}


def changed_keys(before: dict[str, Any], after: dict[str, Any]) -> dict[str, Any]:
    """The keys of ``after`` that are new or differ from ``before``."""
    return {key: value for key, value in after.items() if before.get(key, _MISSING) != value}


_MISSING = object()
