"""The shipped missions, dry-run end to end: the CLI, the built-in SITL over MAVLink on
loopback (20× real time), the simulated camera, the oracle detector, A* and the tree."""
from __future__ import annotations

import json

import numpy as np
import pytest
from pymavlink import mavutil

from perception.camera import CameraIntrinsics, camera_pose_from_vehicle
from sim.render import Renderer
from sim.world import load_world

from mission.cli import main
from mission.statuslog import TREE_LOG, read_tree_log

pytestmark = [pytest.mark.e2e, pytest.mark.slow]   # whole flights through the built-in SITL

SPEEDUP = 20.0
NODE_FIELDS = {"id", "name", "class", "parent", "status", "message", "ticked"}


def dry_run(mission: str, log_dir, speedup: float = SPEEDUP) -> int:
    return main(["dry-run", mission, "--speedup", str(speedup), "--log-dir", str(log_dir), "--quiet",
                 "--camera-size", "160x120", "--detector", "oracle"])


def assert_flown_safely(summary: dict) -> None:
    assert summary["outcome"] == "succeeded", summary["reason"]
    assert summary["steps"] and all(s["result"] == "succeeded" for s in summary["steps"])
    for person, distance_m in summary["closest_horizontal_approach_m"].items():
        assert distance_m >= 0.95, (person, distance_m)


@pytest.fixture(scope="module")
def accident_log(tmp_path_factory):
    log_dir = tmp_path_factory.mktemp("accident")
    assert dry_run("missions/accident_response.yaml", log_dir) == 0
    return log_dir


def test_accident_response_succeeds_and_keeps_the_standoff(accident_log):
    summary = json.loads((accident_log / "summary.json").read_text())
    assert_flown_safely(summary)
    kinds = [s["kind"] for s in summary["steps"]]
    assert kinds == ["takeoff", "goto", "find", "approach", "grip", "goto", "find", "approach", "grip", "rtl"]
    assert summary["closest_horizontal_approach_m"]["doctor"] <= 1.5  # it did go to the doctor
    # no route drawn in the mission: the legs were planned round the wall, the pillars and the crates
    assert summary["routes"] > 10 and summary["contact"] is None
    assert summary["closest_obstacle"]["distance_m"] >= 0.30


def test_log_directory_has_mission_tree_log_and_tlog(accident_log):
    assert (accident_log / "mission.yaml").read_text().startswith("# Handover")
    ticks = read_tree_log(accident_log / TREE_LOG)
    assert len(ticks) > 100
    first = ticks[0]
    assert {"time_s", "tick", "duration_ms", "nodes", "blackboard"} <= set(first)
    assert all(NODE_FIELDS <= set(node) for node in first["nodes"])
    assert "/vehicle/position_ned" in first["blackboard"]
    assert [t["tick"] for t in ticks[:5]] == [0, 1, 2, 3, 4]
    # ticks at 10 Hz on the vehicle's clock (a loaded host may make the odd one late)
    periods_s = [b["time_s"] - a["time_s"] for a, b in zip(ticks, ticks[1:])]
    assert 0.095 < sorted(periods_s)[len(periods_s) // 2] < 0.11
    tlog = mavutil.mavlink_connection(str(accident_log / "telemetry.tlog"))
    types = set()
    while (msg := tlog.recv_match()) is not None and len(types) < 50:
        types.add(msg.get_type())
    assert {"HEARTBEAT", "LOCAL_POSITION_NED", "SET_POSITION_TARGET_LOCAL_NED"} <= types


def test_search_and_locate_coasts_while_hidden_then_reacquires(tmp_path):
    # timing matters here (the victim walks on the world's clock): half the speed-up keeps the
    # perception's frame rate per simulated second up on a loaded host
    assert dry_run("missions/search_and_locate.yaml", tmp_path, speedup=SPEEDUP / 2) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert_flown_safely(summary)
    ticks = read_tree_log(tmp_path / TREE_LOG)

    def status(tick: dict, name: str) -> set[str]:
        return {n["status"] for n in tick["nodes"] if n["name"] == name}

    coasting = [t["tick"] for t in ticks if "RUNNING" in status(t, "Coast to last known victim goal")]
    assert coasting, "the coast branch never ran"
    reacquired = [t["tick"] for t in ticks if t["tick"] > coasting[-1] and "SUCCESS" in status(t, "Victim tracked?")]
    assert reacquired, "the victim was not tracked again after the coast"
    states = [t["blackboard"]["/targets/victim"]["state"] for t in ticks
              if "/targets/victim" in t["blackboard"] and coasting[0] <= t["tick"] <= coasting[-1]]
    assert "coasting" in states
    # in the middle of the longest coast the camera really did not see the victim
    runs = np.split(np.array(coasting), np.flatnonzero(np.diff(coasting) > 1) + 1)
    middle_tick = int(max(runs, key=len)[len(max(runs, key=len)) // 2])
    assert victim_visible_fraction(ticks, middle_tick) < 0.3


def victim_visible_fraction(ticks: list[dict], tick: int) -> float:
    """How much of the victim the camera saw at ``tick`` (rendered again from the logged pose)."""
    position_ned, yaw_rad = None, 0.0
    for line in ticks[:tick + 1]:
        position_ned = line["blackboard"].get("/vehicle/position_ned", position_ned)
        yaw_rad = line["blackboard"].get("/vehicle/yaw_rad", yaw_rad)
    world = load_world("missions/worlds/search_and_locate.yaml")
    pose = camera_pose_from_vehicle(np.array(position_ned), 0.0, 0.0, yaw_rad)
    frame = Renderer(world, intrinsics=CameraIntrinsics.d455(160, 120)).render(pose, ticks[tick]["time_s"])
    return max((p.visible_fraction for p in frame.people if p.role == "victim"), default=0.0)
