"""Campaigns: seeded dry runs in parallel processes (each with its own built-in SITL on its own
loopback port), failure causes, safety invariants and the CSV / Markdown / PNG results."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from mission.campaign import (COMMUNICATION_DROPOUT, CONTROLLER_TRACKING, LOW_BATTERY, PERCEPTION_LOSS,
                              CampaignConfig, RunResult, aggregate, classify, run_campaign, run_one,
                              write_results)
from mission.cli import main
from mission.dryrun import REPORTED_SOURCE
from mission.invariants import read_tlog
from mission.statuslog import TREE_LOG, read_tree_log

pytestmark = [pytest.mark.e2e, pytest.mark.slow]   # whole flights through the built-in SITL

REPO = Path(__file__).resolve().parents[1]
SPEEDUP = 40.0
HOP = f"""\
name: hop
world: {REPO}/missions/worlds/search_and_locate.yaml
vehicle: {{altitude_m: 1.5, speed_mps: 0.9}}
safety: {{standoff_m: 1.0, min_battery_pct: 30}}
steps:
  - takeoff
  - goto: {{site: search_area, via: [[5.0, -0.5]]}}
  - rtl
"""

FIND = f"""\
name: find
world: {REPO}/missions/worlds/accident_response.yaml
vehicle: {{altitude_m: 1.5, speed_mps: 0.9}}
steps:
  - takeoff
  - goto: hospital
  - find: {{role: doctor, near: hospital, timeout_s: 40}}
  - rtl
"""


@pytest.fixture
def hop(tmp_path) -> Path:
    path = tmp_path / "hop.yaml"
    path.write_text(HOP, encoding="utf-8")
    return path


def test_two_runs_in_parallel_processes_write_every_result(hop, tmp_path):
    out = tmp_path / "out"
    config = CampaignConfig(hop, runs=2, faults="none", jobs=2, out_dir=out, speedup=SPEEDUP)
    results = run_campaign(config, progress=False)
    assert [r.seed for r in results] == [0, 1]
    assert all(r.outcome == "succeeded" and r.violations == [] for r in results), results
    totals = write_results(config, results, wall_s=1.0)
    assert totals["success_rate"] == 1.0 and totals["runs_with_violations"] == 0
    rows = list(csv.DictReader(open(out / "results.csv", encoding="utf-8")))
    assert [row["outcome"] for row in rows] == ["succeeded", "succeeded"]
    assert "| success rate | 100.0% (2/2) |" in (out / "campaign.md").read_text(encoding="utf-8")
    assert (out / "campaign.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for row in rows:   # clean runs keep their summary, not their bulky logs
        assert (Path(row["log_dir"]) / "summary.json").is_file()
        assert not (Path(row["log_dir"]) / "telemetry.tlog").exists()


def test_out_of_wall_time_the_runs_flown_are_the_result(hop, tmp_path):
    config = CampaignConfig(hop, runs=6, faults="none", jobs=1, out_dir=tmp_path, speedup=SPEEDUP, max_wall_s=1.0)
    results = run_campaign(config, progress=False)
    assert 1 <= len(results) < 6 and [r.seed for r in results] == list(range(len(results)))
    totals = write_results(config, results, wall_s=1.0)
    assert f"| runs (seeds) | {len(results)} of 6 asked (0..{len(results) - 1}) |" in (
        tmp_path / "campaign.md").read_text(encoding="utf-8")
    assert totals["runs"] == len(results)


def test_low_battery_run_returns_home_without_breaking_an_invariant(hop, tmp_path):
    hop.write_text(HOP + "faults:\n  battery: {capacity_mah: 250}\n", encoding="utf-8")
    config = CampaignConfig(hop, runs=1, faults="mission", out_dir=tmp_path, speedup=SPEEDUP)
    result = run_one(config, seed=3)
    assert (result.outcome, result.cause) == ("aborted", LOW_BATTERY)
    assert result.violations == []
    record = read_tlog(Path(result.log_dir) / "telemetry.tlog")
    modes = [mode for _, mode, airborne in record.modes if airborne]
    # home on a planned route (GUIDED), then down at home
    assert "LAND" in modes and modes.index("LAND") > modes.index("GUIDED")
    home, landed = record.positions[0], record.positions[-1]
    assert np.hypot(landed[1] - home[1], landed[2] - home[2]) < 0.6


def test_a_camera_dropout_over_the_search_is_a_perception_loss(tmp_path):
    mission = tmp_path / "find.yaml"
    mission.write_text(FIND, encoding="utf-8")
    (tmp_path / "blind.yaml").write_text("perception: {dropouts_s: [[0, 100000]]}\n", encoding="utf-8")
    blind = run_one(CampaignConfig(mission, runs=1, faults=str(tmp_path / "blind.yaml"), out_dir=tmp_path,
                                   speedup=SPEEDUP), 0)
    assert (blind.outcome, blind.cause) == ("aborted", PERCEPTION_LOSS)
    assert blind.violations == []
    log_dir = Path(blind.log_dir)
    assert json.loads((log_dir / "summary.json").read_text())["frames_perceived"] > 5    # frames came, all dark
    states = {tick["blackboard"].get("/targets/doctor", {}).get("state") for tick in read_tree_log(log_dir / TREE_LOG)}
    assert states <= {None, "unseen"}


@pytest.mark.parametrize("summary, cause", [
    ({"outcome": "succeeded"}, None),
    ({"outcome": "link lost", "reason": "vehicle link lost"}, COMMUNICATION_DROPOUT),
    ({"outcome": "aborted", "reason": "battery 29% is below the minimum 30%"}, LOW_BATTERY),
    ({"outcome": "aborted", "reason": "timed out after 60 s",
      "steps": [{"kind": "find", "result": "failed", "message": "timed out after 60 s"}]}, PERCEPTION_LOSS),
    ({"outcome": "aborted", "reason": "no goal for victim",
      "steps": [{"kind": "approach", "result": "failed", "message": "no goal for victim"}]}, PERCEPTION_LOSS),
    ({"outcome": "aborted", "reason": "timed out after 120 s",
      "steps": [{"kind": "approach", "result": "failed", "message": "timed out after 120 s"}]}, CONTROLLER_TRACKING),
    ({"outcome": "aborted", "reason": "takeoff failed: CommandTimeout: no COMMAND_ACK",
      "steps": [{"kind": "takeoff", "result": "failed", "message": "no ack"}]}, COMMUNICATION_DROPOUT),
])
def test_failures_are_put_down_to_a_cause(summary, cause):
    assert classify(summary) == cause


def test_aggregate_counts_causes_and_violations():
    results = [RunResult(0, "succeeded", None, None, 100.0, 5.0),
               RunResult(1, "aborted", PERCEPTION_LOSS, "x", 80.0, 4.0),
               RunResult(2, "succeeded", None, None, 120.0, 5.0,
                         [{"invariant": "standoff", "time_s": None, "detail": "0.8 m"}])]
    totals = aggregate(results)
    assert totals["success_rate"] == pytest.approx(2 / 3)
    assert totals["failures_by_cause"] == {PERCEPTION_LOSS: 1}
    assert totals["violations_by_invariant"] == {"standoff": 1} and totals["runs_with_violations"] == 1
    assert totals["mission_time_s"]["median"] == 110.0


@pytest.mark.parametrize("argv, says", [
    (["--runs", "0"], "--runs"),
    (["--jobs", "100"], "--jobs"),
    (["--speedup", "nan"], "--speedup"),
    (["--faults", "no-such-profile.yaml"], "--faults"),
    (["--runs", "many"], "invalid int value"),
    (["--keep-logs", "some"], "invalid choice"),
    (["--max-wall", "0"], "--max-wall"),
    (["--sitl-cmd", "arducopter -I{instanse}"], "--sitl-cmd: unknown field {instanse}"),
    (["--sitl-cmd", "arducopter '{port}"], "--sitl-cmd"),
])
def test_bad_arguments_exit_2_with_one_line(hop, capsys, argv, says):
    try:
        code = main(["campaign", str(hop), *argv])
    except SystemExit as stop:
        code = stop.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert says in err and len(err.splitlines()) == 1 and "Traceback" not in err


EXTERNAL_SITL = ("{python} -m mission.cli sitl --world {world} --listen tcpin:127.0.0.1:{port} "
                 "--speedup {speedup} --param-file {params} --ekf-ready 2")


def test_runs_through_sitl_cmd_fly_each_on_an_autopilot_of_their_own(hop, tmp_path):
    """The built-in SITL started as a process per run, as ArduPilot's would be: two runs at once
    on instances 0 and 1 (ports 5760 and 5770), scored at the reported position, the same
    outcome as in the run's own process."""
    out = tmp_path / "out"
    config = CampaignConfig(hop, runs=2, faults="none", jobs=2, out_dir=out, speedup=3.0, sitl_cmd=EXTERNAL_SITL,
                            keep_logs="all")
    results = run_campaign(config, progress=False)
    assert all(r.outcome == "succeeded" and r.violations == [] for r in results), results
    ports = set()
    for result in results:
        log_dir = Path(result.log_dir)
        summary = json.loads((log_dir / "summary.json").read_text())
        assert summary["ground_truth"] == REPORTED_SOURCE
        assert summary["closest_horizontal_approach_m"] and summary["closest_obstacle"] is not None
        assert "FS_GCS_ENABLE" in (log_dir / "autopilot.parm").read_text()
        ports |= {line.split(":")[-1].split()[0] for line in (log_dir / "autopilot.log").read_text().splitlines()
                  if "connect to" in line}
    assert ports <= {"5760", "5770"} and ports
    in_process = run_campaign(CampaignConfig(hop, runs=2, faults="none", jobs=2, out_dir=tmp_path / "inproc",
                                             speedup=SPEEDUP), progress=False)
    assert [r.outcome for r in in_process] == [r.outcome for r in results]
