"""The mission commands' edges: show's formats, launch's refusals, dry-run's bad input, and a
dry run stopped by SIGINT leaving the vehicle in RTL with its logs closed."""
from __future__ import annotations

import pytest

import gzip
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from common.errors import InputError
from mission.cli import main
from mission.statuslog import TREE_LOG, read_tree_log

MISSION = "missions/accident_response.yaml"


def test_show_writes_unicode_dot_and_png(tmp_path, capsys):
    assert main(["show", MISSION]) == 0
    assert "Safe state" in capsys.readouterr().out
    assert main(["show", MISSION, "--format", "dot", "--out", str(tmp_path / "tree.dot")]) == 0
    dot = (tmp_path / "tree.dot").read_text()
    assert dot.startswith("digraph") and '"Inside geofence"' in dot
    assert main(["show", MISSION, "--format", "png", "--out", str(tmp_path / "tree.png")]) == 0
    assert (tmp_path / "tree.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_show_svg_or_png_without_out_is_bad_input(capsys):
    assert main(["show", MISSION, "--format", "svg"]) == 2
    assert "--out" in capsys.readouterr().err


def test_launch_refuses_without_connection_or_camera(tmp_path, capsys):
    assert main(["launch", MISSION, "--camera", str(tmp_path)]) == 2
    assert "explicit vehicle connection" in capsys.readouterr().err
    assert main(["launch", MISSION, "--connect", "udpin:127.0.0.1:14550"]) == 2
    assert "explicit camera" in capsys.readouterr().err


def test_launch_refuses_the_oracle_detector(tmp_path, capsys):
    mission = tmp_path / "oracle.yaml"
    text = Path(MISSION).read_text().replace("detector: yolo", "detector: oracle")
    mission.write_text(text.replace("world: worlds/", f"world: {Path(MISSION).parent.resolve()}/worlds/"))
    assert main(["launch", str(mission), "--connect", "udpin:127.0.0.1:14550", "--camera", str(tmp_path)]) == 2
    error = capsys.readouterr().err
    assert "perception.detector" in error and "oracle.yaml" in error and len(error.strip().splitlines()) == 1


def test_dry_run_rejects_a_bad_speedup(capsys):
    assert main(["dry-run", MISSION, "--speedup", "0"]) == 2
    assert "--speedup" in capsys.readouterr().err


@pytest.mark.slow
def test_sigint_brings_the_vehicle_to_rtl_and_closes_the_logs(tmp_path):
    process = subprocess.Popen(
        [sys.executable, "-m", "mission.cli", "dry-run", MISSION, "--speedup", "20", "--quiet",
         "--camera-size", "160x120", "--detector", "oracle", "--log-dir", str(tmp_path)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, env={**os.environ, "PYTHONPATH": str(Path.cwd())})
    tree_log = tmp_path / TREE_LOG
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not _running(tree_log, "Fly to hospital"):
        time.sleep(0.1)  # wait until the vehicle is flying the mission
    process.send_signal(signal.SIGINT)
    assert process.wait(timeout=60) == 1
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["outcome"] == "interrupted" and summary["reason"] == "interrupted by a signal"
    assert summary["vehicle_at_end"]["mode"] == "RTL"
    # the log was closed, not cut: the gzip stream is whole, and so is its last line
    lines = gzip.decompress(tree_log.read_bytes()).decode().splitlines()
    json.loads(lines[-1])


def _running(tree_log: Path, name: str) -> bool:
    """Whether the status log written so far has ``name`` RUNNING at its last tick."""
    if not tree_log.exists():
        return False
    try:
        ticks = read_tree_log(tree_log)
    except InputError:
        return False    # nothing whole written yet
    return any(n["name"] == name and n["status"] == "RUNNING" for n in ticks[-1]["nodes"])


def test_dry_run_against_an_external_autopilot_with_stock_parameters_is_refused_preflight(tmp_path, capsys):
    from sim.sitl import SitlAutopilot, SitlConfig

    sitl = SitlAutopilot(listen="tcpin:127.0.0.1:0", speedup=10.0, config=SitlConfig(ekf_ready_s=2.0)).start()
    try:
        code = main(["dry-run", MISSION, "--connect", sitl.connect_url, "--quiet", "--camera-size", "160x120",
                     "--log-dir", str(tmp_path)])
    finally:
        sitl.stop()
    assert code == 1
    reason = json.loads((tmp_path / "summary.json").read_text())["reason"]
    assert "FS_GCS_ENABLE" in reason and "RTL_ALT 15 m" in reason
    assert not sitl.state.armed
    assert "preflight refused" in capsys.readouterr().out
