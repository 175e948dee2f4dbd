"""A dry run against an external autopilot (the built-in SITL started as its own process, as
ArduPilot's would be) is scored like one against the built-in SITL: the closest approaches from
the world's truth at the position the autopilot reports, and the invariants."""
from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from mission.cli import main
from mission.dryrun import REPORTED_SOURCE
from mission.invariants import check_flight
from mission.loader import load_mission

MISSION = "tests/data/missions/wall.yaml"
WORLD = "tests/data/worlds/wall.yaml"


@pytest.fixture
def external_sitl(tmp_path, capsys):
    assert main(["sitl-params", MISSION, "--for", "builtin"]) == 0
    parm = tmp_path / "wall.parm"
    parm.write_text(capsys.readouterr().out)
    process = subprocess.Popen(
        [sys.executable, "-c", "import sys; from mission.cli import main; sys.exit(main(sys.argv[1:]))",
         "sitl", "--world", WORLD, "--param-file", str(parm), "--listen", "tcpin:127.0.0.1:0",
         "--speedup", "5", "--ekf-ready", "1"], stdout=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30.0
        line = ""
        while "connect to" not in line and time.monotonic() < deadline:
            line = process.stdout.readline()
        assert "connect to" in line, "the SITL did not start"
        yield line.split("connect to ")[1].split()[0]
    finally:
        process.terminate()
        process.wait(timeout=10)


@pytest.mark.e2e
def test_a_dry_run_on_an_external_sitl_is_scored_at_the_reported_position(external_sitl, tmp_path):
    log_dir = tmp_path / "log"
    assert main(["dry-run", MISSION, "--connect", external_sitl, "--log-dir", str(log_dir)]) == 0
    summary = json.loads((log_dir / "summary.json").read_text())
    assert summary["ground_truth"] == REPORTED_SOURCE
    closest = summary["closest_obstacle"]
    assert closest is not None and closest["what"] and closest["distance_m"] > 0.3
    assert summary["contact"] is None
    assert check_flight(log_dir, load_mission(MISSION)) == []
