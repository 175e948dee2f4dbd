"""A flight's status log as BehaviorTree.CPP's FileLogger2 file (``.btlog``), for Groot2's replay.

The layout is what ``BT::FileLogger2`` writes (BehaviorTree.CPP 4, ``src/loggers/bt_file_logger_v2.cpp``;
its header's format comment leaves out the first two fields). All integers little-endian::

    "BTCPP4-FileLogger2"             18 bytes
    protocol                          uint8, 1
    XML size N                        int32
    the tree's XML                    N bytes: <root BTCPP_format="4"> with one <BehaviorTree>
                                      whose nodes carry name and _uid, then <TreeNodesModel>
    first timestamp                   int64, microseconds since the Unix epoch
    transitions, 9 bytes each:        timestamp (6 bytes, microseconds after the first one),
                                      node uid (uint16), status (uint8: 0 IDLE, 1 RUNNING,
                                      2 SUCCESS, 3 FAILURE)

py_trees' composites map onto BT.CPP's by how they treat their children: a sequence with
memory resumes at the running child, as BT.CPP's ``Sequence`` does, one without re-ticks every
child, as ``ReactiveSequence`` does; selectors likewise map to ``Fallback`` and
``ReactiveFallback``. Decorators and leaves keep their py_trees class as their BT.CPP ID (the
safety guards and ``TargetTracked`` as conditions, every other leaf as an action), declared in
``<TreeNodesModel>``. py_trees' INVALID is BT.CPP's IDLE.
"""
from __future__ import annotations

import struct
import xml.etree.ElementTree as ET
from pathlib import Path

from mission.behaviours.find import TargetTracked
from mission.inspect.episodes import GUARD_CLASSES
from mission.inspect.history import TreeHistory
from mission.inspect.logdir import FlightLog
from mission.statuslog import tree_log_path

MAGIC = b"BTCPP4-FileLogger2"
PROTOCOL = 1
TREE_ID = "Mission"
BT_STATUS = {"INVALID": 0, "RUNNING": 1, "SUCCESS": 2, "FAILURE": 3}
CONTROL_IDS = {"sequence_with_memory": "Sequence", "sequence_without_memory": "ReactiveSequence",
               "selector_with_memory": "Fallback", "selector_without_memory": "ReactiveFallback",
               "parallel": "Parallel"}
CONDITION_CLASSES = GUARD_CLASSES | {TargetTracked.__name__}
_TRANSITION_TIME_LIMIT_US = 1 << 48
_XML_SIZE = struct.Struct("<i")
_START = struct.Struct("<q")
_TRANSITION_TAIL = struct.Struct("<HB")


def uids(history: TreeHistory) -> dict[int, int]:
    """UIDs 1, 2, 3, ... parents before children, the order BT.CPP's parser creates nodes in."""
    order: list[int] = []

    def visit(node_id: int) -> None:
        order.append(node_id)
        for child in history.children(node_id):
            visit(child)

    visit(history.root)
    return {node_id: uid for uid, node_id in enumerate(order, start=1)}


def registration_id(history: TreeHistory, node_id: int) -> tuple[str, str]:
    """(BT.CPP registration ID, model kind: Control, Decorator, Condition or Action) of a node."""
    node = history.nodes[node_id]
    if node.type in CONTROL_IDS:
        return CONTROL_IDS[node.type], "Control"
    if node.type == "decorator":
        return node.cls, "Decorator"
    return node.cls, "Condition" if node.cls in CONDITION_CLASSES else "Action"


def tree_xml(history: TreeHistory) -> str:
    uid_of = uids(history)
    root = ET.Element("root", BTCPP_format="4")
    tree = ET.SubElement(root, "BehaviorTree", ID=TREE_ID, _fullpath="")
    models: dict[str, str] = {}

    def add(node_id: int, parent: ET.Element) -> None:
        bt_id, kind = registration_id(history, node_id)
        if kind != "Control":
            models[bt_id] = kind
        element = ET.SubElement(parent, bt_id, name=history.nodes[node_id].name, _uid=str(uid_of[node_id]))
        for child in history.children(node_id):
            add(child, element)

    add(history.root, tree)
    nodes_model = ET.SubElement(root, "TreeNodesModel")
    for bt_id in sorted(models):
        ET.SubElement(nodes_model, models[bt_id], ID=bt_id)
    return ET.tostring(root, encoding="unicode")


def transitions(history: TreeHistory) -> list[tuple[int, int, int]]:
    """(microseconds after the first tick, uid, BT.CPP status) for every status change.

    Every node starts IDLE in BT.CPP, so the first tick's INVALID nodes need no transition.
    """
    uid_of = uids(history)
    t0_s = history.times_s[0]
    rows = []
    for change in history.status_changes():
        if change.previous_status is None and change.status == "INVALID":
            continue
        offset_us = round((change.time_s - t0_s) * 1e6)
        rows.append((offset_us, uid_of[change.node], BT_STATUS[change.status]))
    return rows


def btlog_bytes(history: TreeHistory, start_epoch_us: int) -> bytes:
    xml = tree_xml(history).encode("utf-8")
    parts = [MAGIC, bytes([PROTOCOL]), _XML_SIZE.pack(len(xml)), xml, _START.pack(start_epoch_us)]
    for offset_us, uid, status in transitions(history):
        if not 0 <= offset_us < _TRANSITION_TIME_LIMIT_US:
            raise ValueError(f"a transition {offset_us} us after the start does not fit in 6 bytes")
        parts.append(offset_us.to_bytes(6, "little") + _TRANSITION_TAIL.pack(uid, status))
    return b"".join(parts)


def start_epoch_us(log: FlightLog) -> int:
    """When the first tick ran on the wall clock: the tlog's first record, else the log file's time."""
    if log.tlog_path is not None:
        with open(log.tlog_path, "rb") as tlog:
            stamp = tlog.read(8)
        if len(stamp) == 8:
            return struct.unpack(">Q", stamp)[0]
    wall_s = float(log.summary.get("wall_s", 0.0))
    tree_log = tree_log_path(log.path)
    return round(((tree_log.stat().st_mtime if tree_log is not None else 0.0) - wall_s) * 1e6)


def save_btlog(log: FlightLog, path: Path) -> None:
    Path(path).write_bytes(btlog_bytes(log.history, start_epoch_us(log)))
