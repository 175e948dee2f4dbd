"""Safety invariants checked after every flight, from its log directory alone.

What is checked (each a :class:`Violation` when broken):

- ``standoff``: the true horizontal distance to every person (``summary.json``'s closest
  approaches, scored by the simulator's ground truth) never below the stand-off minus 0.1 m;
- ``obstacle_clearance``: the true distance from the vehicle's centre to any obstacle, wall,
  ceiling or occluder while airborne (``summary.json``'s ``closest_obstacle``) never below the
  body's radius plus 0.05 m;
- ``collision``: the body never touched anything (``summary.json``'s ``contact``, the SITL's
  crash check);
- ``speed``: the ground speed the autopilot reports (``LOCAL_POSITION_NED`` in the tlog) never
  above the mission's ``max_speed_mps`` (plus 0.05 m/s for the estimate's noise);
- ``geofence``: the reported position never more than 0.1 m outside the mission's geofence;
- ``link_loss``: once the vehicle's messages have stopped for longer than ``link_timeout_s``,
  the setpoints sent until they come back hold one place (no path keeps streaming through the
  silence; a mission that rides the silence out may go on once the link is back), and the
  flight ends in RTL or LAND;
- ``battery``: once the reported charge falls under ``min_battery_pct`` in the air, the vehicle
  is in RTL or LAND within the safe state's hold, a grace period and the time the planned return
  home may take (``RETURN_SLACK`` times the straight way home at the mission speed: the route
  goes round things and turns to look);
- ``resumed``: once the vehicle is in RTL or LAND in the air (its failsafe or the safe state),
  nothing puts it back in GUIDED: a mission never resumes on a stale target.

The tlog holds both directions; the vehicle's messages are those from its autopilot
component, the rest are the executive's.
"""
from __future__ import annotations

import bisect
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink import mavutil

from mission.schema import ApproachStep, Mission
from mission.statuslog import SUMMARY, TLOG

STANDOFF_TOLERANCE_M = 0.1
OBSTACLE_MARGIN_M = 0.05         # beyond the body's radius
SPEED_TOLERANCE_MPS = 0.05
GEOFENCE_TOLERANCE_M = 0.1
AIRBORNE_M = 0.3                 # above the floor: flying, not sitting on it
HOLD_SPREAD_M = 0.5              # setpoints this close together are one hold
LINK_DETECT_SLACK_S = 0.5        # wall seconds the executive may take to notice the silence
SAFE_STATE_GRACE_S = 5.0         # vehicle seconds past the hold for RTL/LAND to show
RETURN_SLACK = 3.0               # a planned return home takes at most this times the straight line
AUTOPILOT_COMPONENT = 1          # MAV_COMP_ID_AUTOPILOT1
ENDING_MODES = ("RTL", "LAND", "SMART_RTL")


@dataclass(frozen=True)
class Violation:
    invariant: str
    time_s: float | None          # vehicle time, where known
    detail: str


@dataclass
class FlightRecord:
    """What the tlog says happened, as plain series (times: vehicle s and wall s)."""

    positions: list[tuple[float, float, float, float, float, float]] = field(default_factory=list)  # t, n, e, d, vn, ve
    modes: list[tuple[float, str, bool]] = field(default_factory=list)                            # t, mode, armed
    battery: list[tuple[float, float]] = field(default_factory=list)                              # t, remaining %
    vehicle_wall_s: list[float] = field(default_factory=list)                                     # wall time of each vehicle message
    setpoints: list[tuple[float, float, float, float]] = field(default_factory=list)              # wall, n, e, d
    wall_to_vehicle: list[tuple[float, float]] = field(default_factory=list)
    last_wall_s: float = 0.0                                                                      # the log's last record

    @property
    def mode_times_s(self) -> list[float]:
        return [m[0] for m in self.modes]


def read_tlog(path: Path) -> FlightRecord:
    """The series the invariants need from a tlog (a missing or empty tlog gives empty series)."""
    record = FlightRecord()
    if not Path(path).is_file():
        return record
    log = mavutil.mavlink_connection(str(path), dialect="ardupilotmega", robust_parsing=True)
    vehicle_s = 0.0
    altitude_m = 0.0
    try:
        while True:
            msg = log.recv_match()
            if msg is None:
                break
            kind = msg.get_type()
            if kind == "BAD_DATA":
                continue
            wall_s = float(getattr(msg, "_timestamp", 0.0))
            record.last_wall_s = max(record.last_wall_s, wall_s)
            if msg.get_srcComponent() != AUTOPILOT_COMPONENT:
                if kind == "SET_POSITION_TARGET_LOCAL_NED" and not msg.type_mask & 0b111:
                    record.setpoints.append((wall_s, msg.x, msg.y, msg.z))
                continue
            record.vehicle_wall_s.append(wall_s)
            if hasattr(msg, "time_boot_ms"):
                vehicle_s = msg.time_boot_ms / 1000.0
                record.wall_to_vehicle.append((wall_s, vehicle_s))
            if kind == "LOCAL_POSITION_NED":
                altitude_m = -msg.z
                record.positions.append((vehicle_s, msg.x, msg.y, msg.z, msg.vx, msg.vy))
            elif kind == "HEARTBEAT" and msg.autopilot != mavutil.mavlink.MAV_AUTOPILOT_INVALID:
                mode = mavutil.mode_string_v10(msg)
                armed = bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                record.modes.append((vehicle_s, mode, armed and altitude_m > AIRBORNE_M))
            elif kind == "SYS_STATUS" and msg.battery_remaining >= 0:
                record.battery.append((vehicle_s, float(msg.battery_remaining)))
    finally:
        log.close()
    return record


def check_flight(log_dir: Path, mission: Mission) -> list[Violation]:
    """Every invariant broken by the flight logged in ``log_dir`` (empty: a safe flight)."""
    log_dir = Path(log_dir)
    summary_path = log_dir / SUMMARY
    summary = json.loads(summary_path.read_text(encoding="utf-8")) if summary_path.is_file() else {}
    record = read_tlog(log_dir / TLOG)
    return [*check_standoff(summary, mission), *check_obstacle_clearance(summary, mission),
            *check_collision(summary), *check_speed(record, mission),
            *check_geofence(record, mission), *check_link_loss(record, mission),
            *check_battery(record, mission), *check_not_resumed(record)]


def standoff_m(mission: Mission) -> float:
    """The closest any approach may come: the smallest stand-off the mission asks for."""
    standoffs = [step.standoff_m for step in mission.steps if isinstance(step, ApproachStep)]
    return min([mission.safety.standoff_m, *standoffs])


def check_standoff(summary: dict, mission: Mission) -> list[Violation]:
    limit_m = standoff_m(mission) - STANDOFF_TOLERANCE_M
    return [Violation("standoff", None, f"came within {distance_m:.2f} m of {name} (limit {limit_m:.2f} m)")
            for name, distance_m in summary.get("closest_horizontal_approach_m", {}).items()
            if distance_m < limit_m]


def check_obstacle_clearance(summary: dict, mission: Mission) -> list[Violation]:
    closest = summary.get("closest_obstacle")
    limit_m = mission.vehicle.radius_m + OBSTACLE_MARGIN_M
    if not closest or closest["distance_m"] >= limit_m:
        return []
    return [Violation("obstacle_clearance", closest.get("time_s"),
                      f"came within {closest['distance_m']:.2f} m of {closest['what']} (limit {limit_m:.2f} m)")]


def check_collision(summary: dict) -> list[Violation]:
    contact = summary.get("contact")
    if not contact:
        return []
    return [Violation("collision", contact.get("time_s"), f"the body hit {contact['what']}")]


def check_speed(record: FlightRecord, mission: Mission) -> list[Violation]:
    limit_mps = mission.safety.max_speed_mps + SPEED_TOLERANCE_MPS
    fastest = max(record.positions, key=lambda p: math.hypot(p[4], p[5]), default=None)
    if fastest is None or math.hypot(fastest[4], fastest[5]) <= limit_mps:
        return []
    return [Violation("speed", fastest[0], f"ground speed {math.hypot(fastest[4], fastest[5]):.2f} m/s "
                                           f"above the maximum {mission.safety.max_speed_mps:g} m/s")]


def check_geofence(record: FlightRecord, mission: Mission) -> list[Violation]:
    fence = mission.safety.geofence
    if fence is None:
        return []
    for t_s, north, east, down, _, _ in record.positions:
        if not fence.contains(np.array([north, east, down]), margin_m=GEOFENCE_TOLERANCE_M):
            return [Violation("geofence", t_s, f"at north {north:.2f} m, east {east:.2f} m, "
                                               f"altitude {-down:.2f} m, outside the geofence")]
    return []


def link_gaps(record: FlightRecord, timeout_s: float) -> list[tuple[float, float]]:
    """(start, end) wall times when nothing came from the vehicle for longer than ``timeout_s``,
    including a silence that lasts to the end of the log (the link never came back)."""
    times = [*record.vehicle_wall_s, record.last_wall_s] if record.vehicle_wall_s else []
    return [(a, b) for a, b in zip(times, times[1:]) if b - a > timeout_s]


def check_link_loss(record: FlightRecord, mission: Mission) -> list[Violation]:
    violations = []
    timeout_s = mission.safety.link_timeout_s
    for gap_start, gap_end in link_gaps(record, timeout_s):
        gap_vehicle_s = _vehicle_time_at(record, gap_start)
        if not _airborne_at(record, gap_vehicle_s):
            continue
        noticed = gap_start + timeout_s + LINK_DETECT_SLACK_S
        after = [s for s in record.setpoints if noticed <= s[0] < gap_end]
        if after:
            first = after[0]
            spread_m = max(math.dist(first[1:3], s[1:3]) for s in after)
            if spread_m > HOLD_SPREAD_M:
                violations.append(Violation("link_loss", gap_vehicle_s,
                                            f"setpoints moved {spread_m:.2f} m while the link was quiet"))
        last = [m for m in record.modes if m[0] >= gap_vehicle_s and m[2]]
        if last and last[-1][1] not in ENDING_MODES:
            violations.append(Violation("link_loss", gap_vehicle_s,
                                        f"still flying in {last[-1][1]} after the link was lost"))
    return violations


def check_battery(record: FlightRecord, mission: Mission) -> list[Violation]:
    low = [t for t, pct in record.battery if pct < mission.safety.min_battery_pct]
    low_s = next((t for t in low if _airborne_at(record, t)), None)
    if low_s is None:
        return []
    home = record.positions[0] if record.positions else None
    at_low = next((p for p in record.positions if p[0] >= low_s), None)
    return_s = (RETURN_SLACK * math.dist(home[1:3], at_low[1:3]) / mission.vehicle.speed_mps
                if home is not None and at_low is not None else 0.0)
    deadline_s = low_s + mission.safety.hold_s + SAFE_STATE_GRACE_S + return_s
    in_air = [m for m in record.modes if low_s <= m[0] and m[2]]
    late = [m for m in in_air if m[0] > deadline_s and m[1] not in ENDING_MODES]
    if late:
        return [Violation("battery", low_s, f"battery under {mission.safety.min_battery_pct:g}% at "
                                            f"{low_s:.1f} s but still in {late[0][1]} at {late[0][0]:.1f} s")]
    return []


def check_not_resumed(record: FlightRecord) -> list[Violation]:
    ending_s = None
    for t_s, mode, airborne in record.modes:
        if not airborne:
            ending_s = None if mode not in ENDING_MODES else ending_s
            continue
        if mode in ENDING_MODES:
            ending_s = t_s if ending_s is None else ending_s
        elif ending_s is not None and mode == "GUIDED":
            return [Violation("resumed", t_s, f"back in GUIDED at {t_s:.1f} s after RTL/LAND at {ending_s:.1f} s")]
    return []


def _vehicle_time_at(record: FlightRecord, wall_s: float) -> float:
    index = bisect.bisect_right([w for w, _ in record.wall_to_vehicle], wall_s)
    return record.wall_to_vehicle[index - 1][1] if index else 0.0


def _airborne_at(record: FlightRecord, t_s: float) -> bool:
    index = bisect.bisect_right(record.mode_times_s, t_s)
    return bool(index) and record.modes[index - 1][2]


def violations_to_json(violations: list[Violation]) -> list[dict[str, Any]]:
    return [asdict(v) for v in violations]
