"""``inspect`` on a log made here by ticking a real py_trees tree through the status log writer:
the schema, the tree and blackboard at a time, and one clear line for every kind of bad log."""
from __future__ import annotations

import gzip
import json
import zlib
import xml.etree.ElementTree as ET

import py_trees
import pytest
from py_trees.common import Access, Status

from mission.cli import main
from mission.inspect.history import read_history
from mission.inspect.logdir import open_log_dir
from mission.inspect.report import at_time
from mission.statuslog import SNAPSHOT_TREE_LOG, SUMMARY, TREE_LOG, TreeLog, node_type, write_summary
from btlog_reader import read_btlog
from log_schema import raw_log_lines, schema_validator

TICK_S = 0.1


class Counter(py_trees.behaviour.Behaviour):
    """RUNNING for ``ticks`` ticks, then SUCCESS; posts its count on the blackboard."""

    def __init__(self, name: str, ticks: int) -> None:
        super().__init__(name)
        self.ticks = ticks
        self.count = 0
        self.board = self.attach_blackboard_client(name=name)
        self.board.register_key(key="/test/count", access=Access.WRITE)

    def update(self) -> Status:
        self.count += 1
        self.board.set("/test/count", self.count)
        if self.count > self.ticks:
            self.feedback_message = "done"
            return Status.SUCCESS
        self.feedback_message = f"{self.count} of {self.ticks}"
        return Status.RUNNING


def write_log(log_dir, ticks: int = 6) -> py_trees.behaviour.Behaviour:
    """A small tree ticked ``ticks`` times into ``log_dir`` (status log and summary)."""
    py_trees.blackboard.Blackboard.clear()
    root = py_trees.composites.Selector("Root", memory=False, children=[
        py_trees.composites.Sequence("Work", memory=True, children=[
            py_trees.behaviours.Success("Check"), Counter("Count", 3)]),
        py_trees.behaviours.Failure("Give up"),
    ])
    log_dir.mkdir(parents=True, exist_ok=True)
    tree_log = TreeLog(log_dir / TREE_LOG, root)
    previous: dict = {}
    for tick in range(ticks):
        ticked = {node.id for node in root.tick()}
        board = {key: value for key, value in py_trees.blackboard.Blackboard.storage.items()}
        changed = {key: value for key, value in board.items() if previous.get(key) != value}
        tree_log.write(1.0 + tick * TICK_S, tick, 0.0002, ticked, changed)
        previous = board
    tree_log.close()
    write_summary(log_dir / SUMMARY, {"mission": "counter", "outcome": "succeeded", "duration_s": ticks * TICK_S,
                                      "steps": [], "plans": []})
    return root


def test_the_status_log_validates_against_the_schema_and_names_node_types(tmp_path):
    root = write_log(tmp_path)
    validator = schema_validator()
    header, *ticks = raw_log_lines(tmp_path / TREE_LOG)
    for line in (header, *ticks):
        validator.validate(line)
    by_name = {node["name"]: node for node in header["nodes"]}
    assert by_name["Root"]["type"] == "selector_without_memory" == node_type(root)
    assert by_name["Work"]["type"] == "sequence_with_memory"
    assert by_name["Root"]["parent"] is None and by_name["Count"]["parent"] == by_name["Work"]["id"]
    assert ticks[0]["blackboard"] == {"/test/count": 1} and ticks[2]["blackboard"] == {"/test/count": 3}
    # the first tick is a keyframe (every node); the next ones carry only the counter's change
    assert ticks[0]["keyframe"] and len(ticks[0]["changes"]) == len(header["nodes"])
    assert [change[0] for change in ticks[1]["changes"]] == [by_name["Count"]["id"]]
    assert "ticked" in ticks[0] and "ticked" not in ticks[2]


def test_history_keeps_changes_only_and_rebuilds_any_tick(tmp_path):
    write_log(tmp_path)
    history = read_history(tmp_path / TREE_LOG)
    count = history.by_name("Count")[0].id
    assert history.state_at(1)[count] == ("RUNNING", "2 of 3")
    assert history.state_at(5)[count] == ("SUCCESS", "done")
    # one change per tick for the counter (its message), not one per node per tick
    assert len(history.changes) < 6 * len(history.nodes)
    assert history.blackboard_at(2) == {"/test/count": 3}
    assert history.index_at(1.0 + 2.5 * TICK_S) == 2


def test_at_shows_the_tree_with_statuses_and_the_accumulated_blackboard(tmp_path):
    write_log(tmp_path)
    text = at_time(open_log_dir(tmp_path), 0.15)   # the second tick
    lines = text.splitlines()
    assert any(line.startswith("[o] Root [") for line in lines), text
    count_line = next(line for line in lines if "Count" in line)
    assert count_line.startswith(" " * 8 + "--> Count [") and count_line.endswith("-- 2 of 3"), count_line
    assert "/test/count : 2" in text


def test_inspect_prints_the_outcome_and_a_timeline(tmp_path, capsys):
    write_log(tmp_path)
    assert main(["inspect", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("counter: succeeded")
    assert "Count" in out and "RUNNING -> SUCCESS" in out


def _fails_with(argv: list[str], capsys, *expected: str) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for text in expected:
        assert text in err, err
    return err


def test_missing_or_unreadable_log_dirs_are_one_line_errors(tmp_path, capsys):
    _fails_with(["inspect", str(tmp_path / "nowhere")], capsys, "nowhere", "no such log directory")
    _fails_with(["inspect", str(tmp_path)], capsys, "not a flight log: no tree.jsonl.gz")
    write_log(tmp_path)
    (tmp_path / SUMMARY).write_text("{not json", encoding="utf-8")
    _fails_with(["inspect", str(tmp_path)], capsys, "summary.json:1", "not JSON")


@pytest.mark.parametrize("corrupt, where", [
    (lambda lines: lines[:2] + ["{\"time_s\": 1.2, \"tick\""] + lines[3:], "tree.jsonl.gz:3: not JSON"),
    (lambda lines: lines[:2] + [lines[2].replace('"RUNNING"', '"BUSY"')] + lines[3:], "tree.jsonl.gz:3: status"),
    (lambda lines: lines[:1] + [lines[1].replace('"blackboard"', '"board"')] + lines[2:],
     "tree.jsonl.gz:2: blackboard: missing"),
    (lambda lines: [lines[0].replace('"nodes"', '"tree"')] + lines[1:], "tree.jsonl.gz:1: nodes"),
    (lambda lines: lines[:1], "the status log is empty"),
    (lambda lines: [], "the status log is empty"),
])
def test_a_corrupt_status_log_names_its_line(tmp_path, capsys, corrupt, where):
    write_log(tmp_path)
    path = tmp_path / TREE_LOG
    lines = gzip.decompress(path.read_bytes()).decode().splitlines()
    path.write_bytes(gzip.compress(("\n".join(corrupt(lines)) + "\n").encode()))
    _fails_with(["inspect", str(tmp_path)], capsys, where)


def test_a_status_log_that_is_not_gzip_is_one_line(tmp_path, capsys):
    write_log(tmp_path)
    (tmp_path / TREE_LOG).write_text("{}\n", encoding="utf-8")
    _fails_with(["inspect", str(tmp_path)], capsys, "tree.jsonl.gz", "not a gzip stream")


def test_bad_options_are_one_line_errors(tmp_path, capsys):
    write_log(tmp_path)
    _fails_with(["inspect", str(tmp_path), "--btlog", str(tmp_path / "run.log")], capsys, "--btlog", ".btlog")
    _fails_with(["inspect", str(tmp_path), "--at", "-3"], capsys, "--at")
    _fails_with(["inspect", str(tmp_path), "--plot", str(tmp_path / "no" / "map.png")], capsys, "--plot",
                "no such directory")
    _fails_with(["inspect", str(tmp_path), "--world", str(tmp_path / "none.yaml")], capsys, "--world")


def test_a_flight_cut_short_still_reads(tmp_path, capsys):
    """Killed mid-flight: no summary, and the last line only half written."""
    write_log(tmp_path)
    (tmp_path / SUMMARY).unlink()
    path = tmp_path / TREE_LOG
    # killed mid-flight: the gzip stream never finished, its last line half written and flushed
    text = gzip.decompress(path.read_bytes())
    unfinished = zlib.compressobj(6, zlib.DEFLATED, 31)
    path.write_bytes(unfinished.compress(text[:-40]) + unfinished.flush(zlib.Z_SYNC_FLUSH))
    assert main(["inspect", str(tmp_path), "--at", "10"]) == 0
    out = capsys.readouterr().out
    assert " at +0.4 s (tick 4," in out.splitlines()[0], out   # tick 5 was cut short
    assert main(["inspect", str(tmp_path)]) == 0
    assert ": cut short (no summary.json)" in capsys.readouterr().out.splitlines()[0]


def synthetic_coast_log(log_dir) -> None:
    """Status-log lines of a step whose target hides: tracked 1 s, coasts 3 s, gives up."""
    nodes = [("Victim tracked?", "TargetTracked", "behaviour", 2), ("Coast to last known victim goal",
             "CoastToLastKnownGoal", "behaviour", 2), ("Victim in sight", "Selector", "selector_without_memory", 3),
             ("3 find victim", "StepResult", "decorator", None)]
    lines = []
    for tick in range(41):
        tracked = tick < 10
        coast = ("INVALID", "") if tracked else ("RUNNING", f"coasting, unseen for {(tick - 9) * 0.1:.1f} s")
        if tick == 40:
            coast = ("FAILURE", "unseen for 8.1 s: stop coasting")
        statuses = [("SUCCESS" if tracked else "FAILURE", "tracking" if tracked else "coasting"), coast,
                    ("SUCCESS" if tracked else coast[0], ""), ("RUNNING" if tick < 40 else "FAILURE", coast[1])]
        lines.append({"time_s": 10.0 + tick * TICK_S, "tick": tick, "duration_ms": 0.1, "blackboard": {},
                      "nodes": [{"id": i, "name": name, "class": cls, "type": kind, "parent": parent,
                                 "status": status, "message": message, "ticked": True}
                                for i, ((name, cls, kind, parent), (status, message))
                                in enumerate(zip(nodes, statuses))]})
    log_dir.mkdir(exist_ok=True)    # in the older format (a whole snapshot a line): it still reads
    (log_dir / SNAPSHOT_TREE_LOG).write_text("".join(json.dumps(line) + "\n" for line in lines), encoding="utf-8")
    write_summary(log_dir / SUMMARY, {"mission": "coast", "outcome": "aborted", "plans": [], "steps": [
        {"name": "3 find victim", "start_s": 10.0, "time_s": 14.0, "result": "failed", "message": "gave up"}]})


def test_coasting_is_reported_with_its_duration_and_why_it_stopped(tmp_path, capsys):
    synthetic_coast_log(tmp_path)
    validator = schema_validator()
    for line in (tmp_path / SNAPSHOT_TREE_LOG).read_text().splitlines():
        validator.validate(json.loads(line))
    assert main(["inspect", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert ("+1.0 s coast      Coast to last known victim goal for 3.0 s: unseen for 8.1 s: stop coasting"
            "  [3 find victim]") in out, out


def test_without_tlog_or_world_the_map_page_and_btlog_still_come_out(tmp_path, capsys):
    write_log(tmp_path / "log")
    out = tmp_path / "out"
    out.mkdir()
    argv = ["inspect", str(tmp_path / "log"), "--plot", str(out / "map.png"), "--html", str(out / "page.html"),
            "--btlog", str(out / "run.btlog")]
    assert main(argv) == 0
    assert (out / "map.png").read_bytes()[:4] == b"\x89PNG"
    assert "data:image/png;base64," in (out / "page.html").read_text()
    btlog = read_btlog((out / "run.btlog").read_bytes())
    tree = ET.fromstring(btlog.xml).find("BehaviorTree")
    # py_trees' kinds as BT.CPP's: a selector without memory is reactive, a sequence with memory is not
    assert [(e.tag, e.get("name"), e.get("_uid")) for e in tree.iter() if e is not tree] == [
        ("ReactiveFallback", "Root", "1"), ("Sequence", "Work", "2"), ("Success", "Check", "3"),
        ("Counter", "Count", "4"), ("Failure", "Give up", "5")]
    models = {model.get("ID"): model.tag for model in ET.fromstring(btlog.xml).find("TreeNodesModel")}
    assert models == {"Counter": "Action", "Success": "Action", "Failure": "Action"}
    # Count: RUNNING on the first tick, SUCCESS on the fourth (0.3 s later)
    assert [(t_us, status) for t_us, uid, status in btlog.transitions if uid == 4] == [(0, 1), (300_000, 2)]
