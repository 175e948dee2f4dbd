"""Faults in flight end with the vehicle safe: real MAVLink on loopback to the built-in SITL,
run many times faster than real time."""
from __future__ import annotations

import pytest

import json
import textwrap

import numpy as np

from mission.dryrun import dry_run
from mission.loader import load_mission
from mission.outcome import exit_code
from mission.statuslog import TREE_LOG, read_tree_log
from perception.camera import CameraIntrinsics

pytestmark = [pytest.mark.e2e, pytest.mark.slow]   # whole flights through the built-in SITL

SPEEDUP = 20.0
CAMERA = CameraIntrinsics.d455(160, 120)


def mission_file(tmp_path, *, min_battery_pct: float = 30, site: str = "hospital", find_timeout_s: float = 30,
                 estimate_drift_mps: float = 0.02):
    path = tmp_path / "mission.yaml"
    world = (__import__("pathlib").Path("missions/worlds/accident_response.yaml")).resolve()
    path.write_text(textwrap.dedent(f"""\
        name: fault_test
        world: {world}
        vehicle: {{estimate_drift_mps: {estimate_drift_mps}}}
        safety: {{min_battery_pct: {min_battery_pct}, hold_s: 1}}
        sites: {{storeroom: [3.0, 8.0]}}    # nobody is there
        steps:
          - takeoff
          - goto: {site}
          - find: {{role: doctor, near: {site}, timeout_s: {find_timeout_s}}}
          - rtl
        """), encoding="utf-8")
    return load_mission(path)


def fly(mission, log_dir, faults=None):
    sitls = []

    def keep(sitl):
        sitls.append(sitl)
        if faults is not None:
            faults(sitl)

    summary = dry_run(mission, log_dir, speedup=SPEEDUP, intrinsics=CAMERA, sitl_faults=keep)
    return summary, sitls[0].state


def near_home(state) -> bool:
    return float(np.linalg.norm(np.asarray(state.position_ned)[:2])) < 0.5


def _blackout(sitl):  # nothing in or out from 20 s of simulated time on, for long enough
    sitl.faults.blackouts_s = [(20.0, 400.0)]


def test_lost_link_on_a_true_position_ends_in_the_autopilots_smart_rtl(tmp_path):
    summary, state = fly(mission_file(tmp_path, estimate_drift_mps=0.0), tmp_path / "log", _blackout)
    assert summary["outcome"] == "link lost" and exit_code(summary) == 3
    assert summary["reason"] == "vehicle link lost"
    # the GCS failsafe flew back along the way the vehicle came, and landed at home
    assert state.mode == "SMART_RTL" and not state.armed and near_home(state), state.mode
    saved = json.loads((tmp_path / "log" / "summary.json").read_text())
    assert saved["safety_events"][0]["guard"] == "Link alive"


def test_lost_link_on_the_executives_fixes_lands_where_the_vehicle_is(tmp_path):
    # the autopilot navigates on the executive's position fixes (a drifting estimate declared):
    # they stop with the link, so it lands where it hovers instead of flying a way back on them
    summary, state = fly(mission_file(tmp_path), tmp_path / "log", _blackout)
    assert summary["outcome"] == "link lost" and exit_code(summary) == 3
    last_heard_ned = np.asarray(summary["vehicle_at_end"]["position_ned"], dtype=float)
    assert state.mode == "LAND" and not state.armed, state.mode
    assert np.linalg.norm(np.asarray(state.position_ned)[:2] - last_heard_ned[:2]) < 0.5
    assert not near_home(state)


def test_battery_below_minimum_flies_home_and_lands(tmp_path):
    # the pack drains about 1 % per 13 s of hover: 98 % is crossed on the way to the hospital
    summary, state = fly(mission_file(tmp_path, min_battery_pct=98), tmp_path / "log")
    assert summary["outcome"] == "aborted" and exit_code(summary) == 1
    assert "battery" in summary["reason"]
    # home on a planned route, then down there (the autopilot's RTL would fly a blind straight line)
    assert state.mode == "LAND" and not state.armed and near_home(state)
    steps = {s["name"]: s["result"] for s in summary["steps"]}
    assert "preempted" in steps.values() and "4 return to launch" not in steps
    # no hold on a low battery: the return is under way in the tick the guard tripped
    ticks = read_tree_log(tmp_path / "log" / TREE_LOG)
    tripped = next(t for t in ticks if any(n["name"].startswith("Battery above") and n["status"] == "FAILURE"
                                           for n in t["nodes"]))
    returning = next(t for t in ticks if any(n["name"] == "Fly home (safe state)" and n["status"] == "RUNNING"
                                             for n in t["nodes"]))
    assert returning["tick"] - tripped["tick"] <= 1


def test_person_never_found_fails_the_step_and_lands_safe(tmp_path):
    summary, state = fly(mission_file(tmp_path, site="storeroom", find_timeout_s=20), tmp_path / "log")
    assert summary["outcome"] == "aborted" and exit_code(summary) == 1
    find = next(s for s in summary["steps"] if s["kind"] == "find")
    assert find["result"] == "failed" and "timed out" in find["message"]
    assert state.mode == "LAND" and not state.armed and near_home(state)


def test_preflight_refuses_with_one_message_and_never_arms(tmp_path):
    mission = load_mission("missions/accident_response.yaml")
    summary = dry_run(mission, tmp_path / "log", speedup=SPEEDUP, intrinsics=CAMERA,
                      sitl_params_override={"GRIP_ENABLE": 0, "RTL_ALT": 1500})
    assert summary["outcome"] == "aborted" and exit_code(summary) == 1
    assert summary["reason"].startswith("preflight refused: ")
    assert "GRIP_ENABLE" in summary["reason"] and "RTL_ALT 15 m" in summary["reason"]
    assert summary["steps"] == [] and not summary["vehicle_at_end"]["armed"]
