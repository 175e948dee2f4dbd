"""``inspect`` on real dry runs of the two missions (shortened: up to their first find or
approach, faster), flown against the built-in SITL over loopback MAVLink at 20x real time.

Every figure the commands print is checked against the log's own lines, read here without
``mission.inspect``; the HTML page's slider is checked in headless Chromium when it is installed.
"""
from __future__ import annotations

import base64
import html
import json
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import matplotlib.image
import numpy as np
import py_trees.console
import py_trees.display
import pytest
import yaml
from py_trees.common import Status

from btlog_reader import read_btlog
from log_schema import raw_log_lines, schema_validator, snapshot_lines
from mission.cli import main
from mission.dryrun import dry_run
from mission.inspect.html import map_png, page_data, render_page
from mission.inspect.logdir import open_log_dir
from mission.inspect.plot import goal_estimates, planned_paths
from mission.inspect.treetext import tree_at
from mission.loader import load_mission
from mission.statuslog import SUMMARY, TREE_LOG
from perception.camera import CameraIntrinsics

pytestmark = [pytest.mark.e2e, pytest.mark.slow]   # whole flights through the built-in SITL

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
SCENARIOS = {"accident_response": 4, "search_and_locate": 3}   # steps flown: to the first approach / find
STEP_TIMEOUT_S = 30.0
SPEEDUP = 20.0
CHROMIUM = "/usr/bin/chromium"
BT_CONTROLS = {"Sequence", "ReactiveSequence", "Fallback", "ReactiveFallback", "Parallel"}
BT_STATUS = {"INVALID": 0, "RUNNING": 1, "SUCCESS": 2, "FAILURE": 3}


def short_mission(directory: Path, name: str) -> Path:
    data = yaml.safe_load((MISSIONS / f"{name}.yaml").read_text(encoding="utf-8"))
    data["world"] = str((MISSIONS / data["world"]).resolve())
    steps = data["steps"][:SCENARIOS[name]]
    for step in steps:
        for kind in ("find", "approach"):
            if isinstance(step, dict) and kind in step:
                step[kind]["timeout_s"] = min(float(step[kind].get("timeout_s", 60)), STEP_TIMEOUT_S)
    data["steps"] = steps + ["land"]
    data["vehicle"]["speed_mps"] = 0.6
    data["perception"]["detector"] = "oracle"  # fast, and the same frames on any machine
    path = directory / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


@pytest.fixture(scope="module", params=sorted(SCENARIOS))
def flown(request, tmp_path_factory) -> Path:
    directory = tmp_path_factory.mktemp(request.param)
    log_dir = directory / "log"
    dry_run(load_mission(short_mission(directory, request.param)), log_dir, speedup=SPEEDUP,
            intrinsics=CameraIntrinsics.d455(160, 120), max_duration_s=300.0)
    return log_dir


def raw_lines(log_dir: Path) -> list[dict]:
    """Every tick as a whole snapshot, decoded from the status log by the tests' own reader."""
    return snapshot_lines(log_dir / TREE_LOG)


def raw_status_changes(lines: list[dict]) -> list[tuple[float, int, str, str | None]]:
    """(time, node id, status, previous status) straight from the lines."""
    changes, previous = [], {}
    for line in lines:
        for node in line["nodes"]:
            before = previous.get(node["id"])
            if node["status"] != before:
                changes.append((line["time_s"], node["id"], node["status"], before))
            previous[node["id"]] = node["status"]
    return changes


def test_every_line_of_the_status_log_fits_the_schema(flown):
    validator = schema_validator()
    written = raw_log_lines(flown / TREE_LOG)
    assert len(written) > 100
    for line in written:
        validator.validate(line)
    assert raw_lines(flown)[0]["blackboard"]["/vehicle/position_ok"] is True
    # a keyframe every 10 s carries the whole state; between them only what changed
    keyframes = [line for line in written[1:] if line.get("keyframe")]
    assert len(keyframes) >= (written[-1]["time_s"] - written[1]["time_s"]) // 10
    assert all(len(line["changes"]) == len(written[0]["nodes"]) for line in keyframes)
    assert sum(len(line["changes"]) for line in written[1:]) < len(written) * len(written[0]["nodes"]) / 10


def test_inspect_reports_steps_fallbacks_closest_approach_and_timeline(flown, capsys):
    assert main(["inspect", str(flown)]) == 0
    out = capsys.readouterr().out
    summary = json.loads((flown / SUMMARY).read_text())
    assert out.startswith(f"{summary['mission']}: {summary['outcome']} after {summary['duration_s']:.1f} s")
    steps_text = out.split("\nSteps\n")[1].split("\n\n")[0].splitlines()
    assert len(steps_text) == len(summary["steps"]) >= 3
    for line, step in zip(steps_text, summary["steps"]):
        assert step["name"] in line and step["result"] in line
        assert f"{step['time_s'] - step['start_s']:6.1f} s" in line, line
    for name, distance_m in summary["closest_horizontal_approach_m"].items():
        assert re.search(rf"^  {name} +{distance_m:5.2f} m", out, re.M), name
    lines = raw_lines(flown)
    changes = raw_status_changes(lines)
    scans = [c for c in changes if c[2] == "RUNNING" and lines[0]["nodes"][c[1]]["class"] == "YawScan"]
    fallbacks = out.split("\nFallbacks taken\n")[1].split("\n\n")[0]
    assert fallbacks.count("Yaw scan for") == len(scans)
    assert ("timeout" in fallbacks) == any("timed out" in step["message"] for step in summary["steps"])
    shown = [c for c in changes if not (c[3] is None and c[2] == "INVALID")]
    timeline = out.split("\nTimeline (status changes)\n")[1].strip("\n").splitlines()
    assert len(timeline) == len(shown)


def test_at_shows_the_tree_and_blackboard_of_the_log_line_at_that_time(flown, capsys):
    lines = raw_lines(flown)
    seconds = lines[len(lines) // 2]["time_s"] - lines[0]["time_s"] + 0.0001
    # the last line at or before that time (two ticks can share a vehicle time)
    at = max(i for i, line in enumerate(lines) if line["time_s"] <= lines[0]["time_s"] + seconds)
    line = lines[at]
    assert main(["inspect", str(flown), "--at", f"{seconds:.4f}"]) == 0
    out = capsys.readouterr().out
    assert f"(tick {line['tick']}," in out.splitlines()[0]
    symbols = py_trees.display.unicode_symbols if py_trees.console.has_unicode() else py_trees.display.ascii_symbols
    for node in line["nodes"]:
        if node["ticked"]:
            shown = f"{node['name']} [{symbols[Status[node['status']]]}]"
            assert shown + (f" -- {node['message']}" if node["message"] else "") in out, shown
    position = next(line["blackboard"]["/vehicle/position_ned"] for line in reversed(lines[:at + 1])
                    if "/vehicle/position_ned" in line["blackboard"])
    assert re.search(r"^    /vehicle/position_ned +: " + re.escape(json.dumps(position, separators=(", ", ": "))) + "$",
                     out, re.M), out


def test_plot_is_a_map_of_the_flight(flown, tmp_path, capsys):
    png = tmp_path / "map.png"
    assert main(["inspect", str(flown), "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size < 300_000
    pixels = matplotlib.image.imread(png)[..., :3]
    assert pixels.shape[0] >= 600 and pixels.std() > 0.05
    # the flown track is black: plenty of near-black pixels inside the map
    assert (pixels.max(axis=2) < 0.15).sum() > 500
    log = open_log_dir(flown)
    assert len(planned_paths(log)) == len(json.loads((flown / SUMMARY).read_text())["plans"])
    estimates = goal_estimates(log)
    if any(estimate.state == "tracking" for estimate in estimates):
        assert any(estimate.detected_ne is not None for estimate in estimates)


def test_html_page_is_self_contained_small_and_rebuilds_every_tick(flown, tmp_path, capsys):
    page_path = tmp_path / "flight.html"
    assert main(["inspect", str(flown), "--html", str(page_path)]) == 0
    page = page_path.read_text(encoding="utf-8")
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", page)
    assert "<link" not in page and "data:image/png;base64," in page
    png = base64.b64decode(re.search(r"data:image/png;base64,([A-Za-z0-9+/=]+)", page).group(1))
    assert png[:4] == b"\x89PNG"
    assert len(page) < sum(len(json.dumps(line)) for line in raw_lines(flown)) / 5
    # the changes the page carries rebuild the last line exactly
    data = json.loads(html.unescape(re.search(
        r'<script id="flight-data" type="application/json">(.*?)</script>', page, re.S).group(1)).replace("<\\/", "</"))
    status = [0] * len(data["nodes"])
    message = [0] * len(data["nodes"])
    changes = data["changes"]
    for at in range(0, len(changes), 4):
        status[changes[at + 1]], message[changes[at + 1]] = changes[at + 2], changes[at + 3]
    last = raw_lines(flown)[-1]
    assert [(data["statuses"][s], data["messages"][m]) for s, m in zip(status, message)] == \
        [(node["status"], node["message"]) for node in last["nodes"]]


@pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="needs headless Chromium at /usr/bin/chromium")
def test_html_slider_shows_each_ticks_tree_in_chromium(flown, tmp_path):
    log = open_log_dir(flown)
    page_path = tmp_path / "flight.html"
    page_path.write_text(render_page(log), encoding="utf-8")
    transform = map_png(log)[1]
    history = log.history
    symbols = dict(py_trees.display.unicode_symbols)
    symbols.update({Status[name]: symbol for name, symbol in page_data(log)["status_symbols"].items()})
    for pick in (len(history.times_s) // 3, len(history.times_s) - 1):   # past a checkpoint, and the end
        # a hundredth of a second past the tick: the page keeps times to 0.01 s, ticks are 0.1 s apart
        seconds = history.times_s[pick] - history.times_s[0] + 0.01
        index = history.index_at(history.times_s[0] + seconds)
        dom = _chromium_dom(f"{page_path.as_uri()}#t={seconds:.3f}", tmp_path / f"profile{pick}")
        assert f'data-tick="{index}"' in dom, re.search(r'data-tick="[0-9]*"', dom)
        tree_html = re.search(r'<pre id="tree">(.*?)</pre>', dom, re.S).group(1)
        assert html.unescape(re.sub(r"<[^>]+>", "", tree_html)) == tree_at(history, index, symbols)
        board = html.unescape(re.search(r'<pre id="board">(.*?)</pre>', dom, re.S).group(1))
        assert '/vehicle/mode' in board and json.dumps(history.blackboard_at(index)["/vehicle/mode"]) in board
        # the vehicle's marker sits on the map where the blackboard says the vehicle was
        north, east, _ = history.blackboard_at(index)["/vehicle/position_ned"]
        x, y = (float(v) for v in re.search(r'<circle id="vehicle" cx="([-0-9.e]+)" cy="([-0-9.e]+)"', dom).groups())
        assert x == pytest.approx(transform["x0"] + transform["x_per_m"] * east, abs=0.01)
        assert y == pytest.approx(transform["y0"] + transform["y_per_m"] * north, abs=0.01)


def _chromium_dom(url: str, profile: Path) -> str:
    profile.mkdir()
    result = subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--no-first-run", f"--user-data-dir={profile}", "--dump-dom", url],
        capture_output=True, text=True, timeout=90)
    shutil.rmtree(profile, ignore_errors=True)
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout


def test_btlog_reads_back_with_a_reader_of_the_published_format(flown, tmp_path, capsys):
    path = tmp_path / "flight.btlog"
    assert main(["inspect", str(flown), "--btlog", str(path)]) == 0
    btlog = read_btlog(path.read_bytes())
    assert btlog.protocol == 1 and btlog.start_us > 1_600_000_000 * 10**6
    root = ET.fromstring(btlog.xml)
    assert root.tag == "root" and root.get("BTCPP_format") == "4"
    (tree,) = root.findall("BehaviorTree")
    assert len(tree) == 1
    models = {model.get("ID"): model.tag for model in root.find("TreeNodesModel")}
    elements = [element for element in tree.iter() if element is not tree]
    lines = raw_lines(flown)
    assert sorted(int(e.get("_uid")) for e in elements) == list(range(1, len(lines[0]["nodes"]) + 1))
    for element in elements:
        kind = "Control" if element.tag in BT_CONTROLS else models[element.tag]
        assert element.get("name")
        assert len(element) == 1 if kind == "Decorator" else len(element) >= 1 if kind == "Control" else True
        assert kind in ("Control", "Decorator") or len(element) == 0
    # replaying the transitions from all-IDLE ends in the last line's statuses
    name_of_uid = {int(element.get("_uid")): element.get("name") for element in elements}
    final = {uid: 0 for uid in name_of_uid}
    times_us = [t for t, _, _ in btlog.transitions]
    assert times_us == sorted(times_us)
    assert times_us[-1] <= (lines[-1]["time_s"] - lines[0]["time_s"]) * 1e6 + 1
    for _, uid, status in btlog.transitions:
        final[uid] = status
    by_name_final = sorted((name_of_uid[uid], status) for uid, status in final.items())
    expected = sorted((node["name"], BT_STATUS[node["status"]]) for node in lines[-1]["nodes"])
    assert by_name_final == expected
    assert np.count_nonzero([status == 1 for _, _, status in btlog.transitions]) > 3
