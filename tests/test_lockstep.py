"""The built-in SITL in lockstep with the executive: a dry run does the same thing in simulated
time however loaded the host is. Real MAVLink on loopback, the real camera and tree."""
from __future__ import annotations

import json
import textwrap
import threading
from pathlib import Path

import pytest

from mission.dryrun import LOCKSTEP_START_S, dry_run
from mission.loader import load_mission
from mission.perception_loop import FRAME_RATE_HZ
from mission.statuslog import TREE_LOG, read_tree_log
from perception.camera import CameraIntrinsics
from sim.sitl.lockstep import Lockstep

pytestmark = [pytest.mark.e2e, pytest.mark.slow]   # whole flights through the built-in SITL

CAMERA = CameraIntrinsics.d455(160, 120)
WORLD = Path("missions/worlds/accident_response.yaml").resolve()


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    path = tmp_path_factory.mktemp("mission") / "mission.yaml"
    path.write_text(textwrap.dedent(f"""\
        name: lockstep_test
        world: {WORLD}
        vehicle: {{altitude_m: 1.5, speed_mps: 0.5}}
        steps:
          - takeoff
          - goto: {{site: hospital}}
          - find: {{role: doctor, near: hospital, timeout_s: 30}}
          - land
        """), encoding="utf-8")
    return load_mission(path)


def busy(stop: threading.Event) -> None:
    """Load the host from inside the process: a pure-Python loop contends for the GIL and a core."""
    n = 0
    while not stop.is_set():
        n += 1


def fly(mission, log_dir: Path, *, loaded: bool) -> tuple[dict, list[dict]]:
    stop = threading.Event()
    hogs = [threading.Thread(target=busy, args=(stop,), daemon=True) for _ in range(1 if loaded else 0)]
    for hog in hogs:
        hog.start()
    try:
        summary = dry_run(mission, log_dir, speedup=50.0, seed=3, intrinsics=CAMERA)
    finally:
        stop.set()
    return summary, read_tree_log(log_dir / TREE_LOG)


@pytest.fixture(scope="module")
def idle_flight(mission, tmp_path_factory):
    log_dir = tmp_path_factory.mktemp("idle")
    summary, ticks = fly(mission, log_dir, loaded=False)
    return summary, ticks, log_dir


def test_same_seed_same_flight_idle_or_loaded(mission, idle_flight, tmp_path):
    idle, _, _ = idle_flight
    loaded, _ = fly(mission, tmp_path / "loaded", loaded=True)
    assert idle["outcome"] == loaded["outcome"] == "succeeded", (idle["reason"], loaded["reason"])
    # the camera runs at its rate on the simulated clock, loaded or not
    for summary in (idle, loaded):
        frames_per_s = summary["frames_perceived"] / summary["duration_s"]
        assert frames_per_s == pytest.approx(FRAME_RATE_HZ, abs=0.1)
    # and the flight is the same, step by step. Commands the workers send (arming, the take-off,
    # the landing) may be read a tick apart when the host is busy, and a mode they wait to see
    # confirmed by the next 1 Hz heartbeat then shows a second later: that much may differ
    assert [(s["name"], s["result"]) for s in idle["steps"]] == [(s["name"], s["result"]) for s in loaded["steps"]]
    for a, b in zip(idle["steps"], loaded["steps"]):
        assert a["start_s"] == pytest.approx(b["start_s"], abs=1.05), (a, b)
    assert idle["duration_s"] == pytest.approx(loaded["duration_s"], abs=1.05)
    # the frames come at the same simulated times: one every 1 / FRAME_RATE_HZ seconds
    assert abs(idle["frames_perceived"] - loaded["frames_perceived"]) <= 1.05 * FRAME_RATE_HZ + 1
    assert loaded["wall_s"] > idle["wall_s"]      # the load was real: it only cost wall time


def test_ticks_on_the_simulated_clock_from_a_fixed_start(idle_flight):
    summary, ticks, log_dir = idle_flight
    times_s = [t["time_s"] for t in ticks]
    assert times_s[0] == pytest.approx(LOCKSTEP_START_S, abs=1e-3)
    # exactly one tick every 0.1 s of simulated time: none late, none skipped
    assert all(b - a == pytest.approx(0.1, abs=1e-3) for a, b in zip(times_s, times_s[1:]))
    saved = json.loads((log_dir / "summary.json").read_text())
    assert saved["frames_perceived"] == summary["frames_perceived"]


def test_grant_holds_the_clock_until_given():
    lockstep = Lockstep(hold_at_s=1.0, speedup=1000.0)
    assert lockstep.limit_s == 1.0
    lockstep.publish(1.0, 5)
    assert lockstep.wait_reached(1.0) == (1.0, 5)
    lockstep.grant(1.1, client_packets=7)
    assert lockstep.limit_s == pytest.approx(1.1) and lockstep.client_packets == 7
    lockstep.grant(1.05, client_packets=8)       # a grant never takes time back
    assert lockstep.limit_s == pytest.approx(1.1)
    lockstep.release()
    assert lockstep.limit_s is None and not lockstep.engaged
    lockstep.close()
