"""A flight's status log read into changes: what each behaviour did, tick by tick, kept small.

The log (``mission.statuslog``) already holds only what changed each tick; an older log holds a
whole snapshot of the tree a line, with almost nothing changing from one to the next. Either
way :func:`read_history` reads the file once and keeps only the changes (a node's status or
feedback message, which nodes a tick visited, the blackboard keys that changed), from which any
tick's full state is rebuilt.
"""
from __future__ import annotations

import bisect
import json
import logging
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from common.errors import InputError
from mission.statuslog import FORMAT, read_lines

STATUSES = ("INVALID", "RUNNING", "SUCCESS", "FAILURE")
log = logging.getLogger(__name__)

_LINE_KEYS = ("time_s", "tick", "duration_ms", "nodes", "blackboard")
_UNSET = object()
_COMPACT_KEYS = ("time_s", "tick", "duration_ms", "changes", "blackboard")
_NODE_KEYS = ("id", "name", "class", "parent", "status", "message", "ticked")


@dataclass(frozen=True)
class NodeInfo:
    """What does not change about a behaviour during a flight."""

    id: int
    name: str
    cls: str            # the py_trees class, e.g. "Sequence", "CoastToLastKnownGoal"
    type: str           # py_trees.display's kind: "sequence_with_memory", "decorator", "behaviour", ...
    parent: int | None


@dataclass(frozen=True)
class Change:
    """A behaviour's status or feedback message differs from the tick before (or it is the first)."""

    index: int          # the tick's place in the log (0 = first line)
    time_s: float
    node: int
    status: str
    message: str
    previous_status: str | None


@dataclass
class TreeHistory:
    nodes: list[NodeInfo]
    times_s: list[float] = field(default_factory=list)
    ticks: list[int] = field(default_factory=list)
    durations_ms: list[float] = field(default_factory=list)
    changes: list[Change] = field(default_factory=list)
    ticked: list[tuple[int, frozenset[int]]] = field(default_factory=list)    # (index, ids) when it differs
    board: list[tuple[int, dict[str, Any]]] = field(default_factory=list)     # (index, keys that changed)

    @property
    def root(self) -> int:
        return next(node.id for node in self.nodes if node.parent is None)

    def children(self, node_id: int) -> list[int]:
        """The node's children in their order in the tree (ids keep the order of siblings)."""
        return [node.id for node in self.nodes if node.parent == node_id]

    def by_name(self, name: str) -> list[NodeInfo]:
        return [node for node in self.nodes if node.name == name]

    def index_at(self, time_s: float) -> int:
        """The last tick at or before ``time_s`` (the first tick for earlier times)."""
        return max(0, bisect.bisect_right(self.times_s, time_s) - 1)

    def state_at(self, index: int) -> dict[int, tuple[str, str]]:
        """Each node's (status, message) after tick ``index``."""
        state: dict[int, tuple[str, str]] = {}
        for change in self.changes:
            if change.index > index:
                break
            state[change.node] = (change.status, change.message)
        return state

    def ticked_at(self, index: int) -> frozenset[int]:
        visited: frozenset[int] = frozenset()
        for at, ids in self.ticked:
            if at > index:
                break
            visited = ids
        return visited

    def blackboard_at(self, index: int) -> dict[str, Any]:
        """Every key's value after tick ``index``: the changes up to it, accumulated."""
        board: dict[str, Any] = {}
        for at, changed in self.board:
            if at > index:
                break
            board.update(changed)
        return board

    def key_changes(self, key: str) -> list[tuple[float, Any]]:
        """(time, value) each time the blackboard ``key`` changed."""
        return [(self.times_s[at], changed[key]) for at, changed in self.board if key in changed]

    def status_changes(self) -> list[Change]:
        return [change for change in self.changes if change.status != change.previous_status]


def read_history(path: Path) -> TreeHistory:
    """Read a status log (``tree.jsonl.gz``, or an older ``tree.jsonl`` of whole snapshots); a
    line that is not what its format says raises InputError naming it.

    A last line without its newline is a write the end of the flight cut short: it is left out.
    """
    try:
        lines = read_lines(path)
    except (OSError, zlib.error) as error:
        reason = error.strerror if isinstance(error, OSError) else f"not a gzip stream ({error})"
        raise InputError(f"cannot read: {reason}", file=path) from None
    reader: _CompactReader | _SnapshotReader | None = None
    for line_number, text in enumerate(lines, start=1):
        if not text.strip():
            continue
        if not text.endswith("\n") and not _is_json(text):
            log.warning("%s:%d: the last line was cut short; left out", path, line_number)
            break
        line = _parse_object(text, path, line_number)
        if reader is None:
            reader = _CompactReader(line, path, line_number) if line.get("format") == FORMAT else _SnapshotReader()
            if isinstance(reader, _CompactReader):
                continue
        reader.add(line, path, line_number)
    if reader is None or reader.history is None or not reader.history.times_s:
        raise InputError("the status log is empty", file=path)
    return reader.history


class _Reader:
    """What both formats fold into the history: a tick, a node's state, the visited ids, the keys."""

    history: TreeHistory | None

    def __init__(self) -> None:
        self.previous: dict[int, tuple[str, str]] = {}
        self.previous_ticked: frozenset[int] | None = None

    def _tick(self, history: TreeHistory, line: dict) -> tuple[int, float]:
        """Append the tick's time, number and duration; its index and time."""
        time_s = float(line["time_s"])
        history.times_s.append(time_s)
        history.ticks.append(int(line["tick"]))
        history.durations_ms.append(float(line["duration_ms"]))
        return len(history.times_s) - 1, time_s

    def _state(self, history: TreeHistory, index: int, time_s: float, node_id: int, status: Any, message: str,
               path: Path, line_number: int) -> None:
        if status not in STATUSES:
            raise InputError(f"unknown status {status!r}", file=path, line=line_number, field="status")
        before = self.previous.get(node_id)
        if before != (status, message):
            history.changes.append(Change(index, time_s, node_id, status, message, before[0] if before else None))
            self.previous[node_id] = (status, message)

    def _visited(self, history: TreeHistory, index: int, ticked: frozenset[int]) -> None:
        if ticked != self.previous_ticked:
            history.ticked.append((index, ticked))
            self.previous_ticked = ticked


class _CompactReader(_Reader):
    """The compact format: the tree once, then per tick what changed (``mission.statuslog``)."""

    def __init__(self, header: dict, path: Path, line_number: int) -> None:
        super().__init__()
        nodes = header.get("nodes")
        if not isinstance(nodes, list) or not nodes:
            raise InputError("must be a non-empty list", file=path, line=line_number, field="nodes")
        for node in nodes:
            missing = [key for key in ("id", "name", "class", "parent") if not isinstance(node, dict) or key not in node]
            if missing:
                raise InputError("a node lacks " + ", ".join(missing), file=path, line=line_number, field="nodes")
        self.history = TreeHistory(_node_infos(nodes, path, line_number))
        self.board: dict[str, Any] = {}

    def add(self, line: dict, path: Path, line_number: int) -> None:
        history = self.history
        assert history is not None
        for key in _COMPACT_KEYS:
            if key not in line:
                raise InputError("missing", file=path, line=line_number, field=key)
        if not isinstance(line["changes"], list):
            raise InputError("must be a list", file=path, line=line_number, field="changes")
        if not isinstance(line["blackboard"], dict):
            raise InputError("must be an object", file=path, line=line_number, field="blackboard")
        index, time_s = self._tick(history, line)
        for change in line["changes"]:
            if not isinstance(change, list) or len(change) != 3 or not 0 <= _int(change[0]) < len(history.nodes):
                raise InputError("each change must be [node id, status, message]", file=path, line=line_number,
                                 field="changes")
            self._state(history, index, time_s, int(change[0]), change[1], change[2] or "", path, line_number)
        if "ticked" in line:
            self._visited(history, index, frozenset(int(node_id) for node_id in line["ticked"]))
        # a keyframe repeats every key: only those that differ are changes
        changed = {key: value for key, value in line["blackboard"].items()
                   if not line.get("keyframe") or self.board.get(key, _UNSET) != value}
        self.board.update(changed)
        if changed:
            history.board.append((index, changed))


class _SnapshotReader(_Reader):
    """The older format: every line a whole snapshot of the tree."""

    def __init__(self) -> None:
        super().__init__()
        self.history = None

    def add(self, line: dict, path: Path, line_number: int) -> None:
        _check_snapshot(line, path, line_number)
        if self.history is None:
            self.history = TreeHistory(_node_infos(line["nodes"], path, line_number))
        elif len(line["nodes"]) != len(self.history.nodes):
            raise InputError(f"{len(line['nodes'])} nodes where the first line has {len(self.history.nodes)}",
                             file=path, line=line_number, field="nodes")
        history = self.history
        index, time_s = self._tick(history, line)
        for node in line["nodes"]:
            self._state(history, index, time_s, node["id"], node["status"], node["message"] or "", path, line_number)
        self._visited(history, index, frozenset(node["id"] for node in line["nodes"] if node["ticked"]))
        if line["blackboard"]:
            history.board.append((index, line["blackboard"]))


def _int(value: Any) -> int:
    return value if isinstance(value, int) and not isinstance(value, bool) else -1


def _is_json(text: str) -> bool:
    try:
        json.loads(text)
    except json.JSONDecodeError:
        return False
    return True


def _parse_object(text: str, path: Path, line_number: int) -> dict:
    try:
        line = json.loads(text)
    except json.JSONDecodeError as error:
        raise InputError(f"not JSON ({error.msg} at column {error.colno})", file=path, line=line_number) from None
    if not isinstance(line, dict):
        raise InputError("a tick must be a JSON object", file=path, line=line_number)
    return line


def _check_snapshot(line: dict, path: Path, line_number: int) -> None:
    for key in _LINE_KEYS:
        if key not in line:
            raise InputError("missing", file=path, line=line_number, field=key)
    if not isinstance(line["nodes"], list) or not line["nodes"]:
        raise InputError("must be a non-empty list", file=path, line=line_number, field="nodes")
    if not isinstance(line["blackboard"], dict):
        raise InputError("must be an object", file=path, line=line_number, field="blackboard")
    for node in line["nodes"]:
        missing = [key for key in _NODE_KEYS if not isinstance(node, dict) or key not in node]
        if missing:
            raise InputError("a node lacks " + ", ".join(missing), file=path, line=line_number, field="nodes")


def _node_infos(nodes: list[dict], path: Path, line_number: int) -> list[NodeInfo]:
    infos = [NodeInfo(int(node["id"]), str(node["name"]), str(node["class"]),
                      str(node.get("type", "behaviour")), node["parent"]) for node in nodes]
    ids = {info.id for info in infos}
    if [info.id for info in infos] != list(range(len(infos))):
        raise InputError("node ids must be 0, 1, 2, ... in order", file=path, line=line_number, field="id")
    if any(info.parent is not None and info.parent not in ids for info in infos):
        raise InputError("a parent id that is no node's id", file=path, line=line_number, field="parent")
    if sum(info.parent is None for info in infos) != 1:
        raise InputError("exactly one node (the root) must have no parent", file=path, line=line_number,
                         field="parent")
    return infos
