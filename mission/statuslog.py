"""The flight's log directory: the mission as flown, the status log and ``summary.json``.

The status log, ``tree.jsonl.gz``, is JSON lines in a gzip stream. The first line says what the
tree is, once::

    {"format": "humandiffusion.tree/2", "keyframe_s": 10.0,
     "nodes": [..., {"id": 76, "name": "Mission", "class": "Selector", "type": "selector_with_memory",
                     "parent": null}]}

and each tick after it says what changed::

    {"time_s": 12.3, "tick": 123, "duration_ms": 0.8,
     "changes": [[30, "RUNNING", "2.49 m from doctor, plan 2 (astar)"]],
     "ticked": [0, 1, 2, ...],
     "blackboard": {"/vehicle/position_ned": [1.0, 2.0, -1.5], ...}}

``changes`` holds (id, status, feedback message) of the nodes whose status or message differs
from the tick before; ``ticked``, the ids this tick visited, only when they differ from the tick
before's; ``blackboard``, the keys that changed. Every ``keyframe_s`` of mission time a line is
a keyframe (``"keyframe": true``): every node in ``changes``, ``ticked`` in full and every
blackboard key, so a reader may start there. ``id`` is the node's place in py_trees'
``iterate()`` walk (children before their parent, so the root comes last; stable for a
flight), ``parent`` its parent's id, ``type`` its kind as py_trees.display names it.

Each line is flushed to the file as it is written (a gzip sync flush): a flight cut short
leaves a log that reads up to its last tick. The format is documented, with a JSON Schema, in
``docs/LOGS.md``; ``mission.inspect.history`` also reads the older ``tree.jsonl`` (a whole
snapshot of the tree a line, uncompressed).
"""
from __future__ import annotations

import json
import math
import zlib
from pathlib import Path
from typing import Any

from py_trees import composites, decorators
from py_trees.behaviour import Behaviour

from mission.blackboard import plain

MISSION_FILE = "mission.yaml"
TREE_LOG = "tree.jsonl.gz"
SNAPSHOT_TREE_LOG = "tree.jsonl"   # the format before this one: a whole snapshot a line
TLOG = "telemetry.tlog"
SUMMARY = "summary.json"
WORLD_FILE = "world.yaml"          # a copy of the mission's world, when it names one
FORMAT = "humandiffusion.tree/2"
KEYFRAME_S = 10.0
_GZIP_WBITS = 31                   # zlib's gzip container: ``gzip``, ``zcat`` and browsers read it


class TreeLog:
    """Writes the status log of one tree."""

    def __init__(self, path: Path, root: Behaviour, keyframe_s: float = KEYFRAME_S) -> None:
        self.nodes = list(root.iterate())
        self.ids = {node.id: index for index, node in enumerate(self.nodes)}
        self.parents = [self.ids.get(node.parent.id) if node.parent is not None else None for node in self.nodes]
        self.types = [node_type(node) for node in self.nodes]
        self.keyframe_s = keyframe_s
        self._next_keyframe_s = -math.inf
        self._states: list[tuple[str, str]] = []
        self._visited: list[int] | None = None
        self._board: dict[str, Any] = {}
        self._file = open(path, "wb")
        self._zip = zlib.compressobj(6, zlib.DEFLATED, _GZIP_WBITS)
        self._emit({"format": FORMAT, "keyframe_s": keyframe_s,
                    "nodes": [{"id": index, "name": node.name, "class": type(node).__name__,
                               "type": self.types[index], "parent": self.parents[index]}
                              for index, node in enumerate(self.nodes)]})

    def write(self, time_s: float, tick: int, duration_s: float, ticked: set, changed: dict[str, Any]) -> None:
        keyframe = time_s >= self._next_keyframe_s
        if keyframe:
            self._next_keyframe_s = time_s + self.keyframe_s
        states = [(node.status.name, node.feedback_message) for node in self.nodes]
        changes = [[index, status, message] for index, (status, message) in enumerate(states)
                   if keyframe or states[index] != self._states[index]]
        self._states = states
        line: dict[str, Any] = {"time_s": round(time_s, 3), "tick": tick,
                                "duration_ms": round(duration_s * 1000.0, 3), "changes": changes}
        visited = [index for index, node in enumerate(self.nodes) if node.id in ticked]
        if keyframe or visited != self._visited:
            line["ticked"] = visited
        self._visited = visited
        changed_plain = plain(changed)
        self._board.update(changed_plain)
        line["blackboard"] = dict(self._board) if keyframe else changed_plain
        if keyframe:
            line["keyframe"] = True
        self._emit(line)

    def close(self) -> None:
        self._file.write(self._zip.flush())
        self._file.close()

    def _emit(self, line: dict[str, Any]) -> None:
        data = (json.dumps(line, separators=(",", ":")) + "\n").encode("utf-8")
        self._file.write(self._zip.compress(data) + self._zip.flush(zlib.Z_SYNC_FLUSH))
        self._file.flush()


def node_type(node: Behaviour) -> str:
    """The node's kind, named as py_trees.display's symbols name it (memory included)."""
    if isinstance(node, composites.Parallel):
        return "parallel"
    if isinstance(node, decorators.Decorator):
        return "decorator"
    if isinstance(node, composites.Sequence):
        return "sequence_with_memory" if node.memory else "sequence_without_memory"
    if isinstance(node, composites.Selector):
        return "selector_with_memory" if node.memory else "selector_without_memory"
    return "behaviour"


def tree_log_path(log_dir: Path) -> Path | None:
    """The status log in ``log_dir`` (the compact one, else an older snapshot log), or None."""
    for name in (TREE_LOG, SNAPSHOT_TREE_LOG):
        if (log_dir / name).is_file():
            return log_dir / name
    return None


def read_lines(path: Path) -> list[str]:
    """The text lines of a status log, compressed or not. A gzip stream cut short (the flight
    was) gives the lines written before the cut."""
    raw = path.read_bytes()
    if path.suffix == ".gz":
        raw = zlib.decompressobj(_GZIP_WBITS).decompress(raw)
    return raw.decode("utf-8", errors="replace").splitlines(keepends=True)


def read_tree_log(path: Path) -> list[dict]:
    """Every tick of a status log as a whole snapshot (the older format's lines): ``time_s``,
    ``tick``, ``duration_ms``, ``nodes`` (every node with its status, message and whether the
    tick visited it) and the ``blackboard`` keys that changed."""
    from mission.inspect.history import read_history

    history = read_history(path)
    state: dict[int, tuple[str, str]] = {}
    changes = iter(history.changes)
    change = next(changes, None)
    visited_at = dict(history.ticked)
    board_at = dict(history.board)
    visited: frozenset[int] = frozenset()
    snapshots = []
    for index, time_s in enumerate(history.times_s):
        while change is not None and change.index == index:
            state[change.node] = (change.status, change.message)
            change = next(changes, None)
        visited = visited_at.get(index, visited)
        nodes = [{"id": node.id, "name": node.name, "class": node.cls, "type": node.type, "parent": node.parent,
                  "status": state.get(node.id, ("INVALID", ""))[0], "message": state.get(node.id, ("INVALID", ""))[1],
                  "ticked": node.id in visited} for node in history.nodes]
        snapshots.append({"time_s": time_s, "tick": history.ticks[index], "duration_ms": history.durations_ms[index],
                          "nodes": nodes, "blackboard": board_at.get(index, {})})
    return snapshots


def write_summary(path: Path, summary: dict) -> None:
    path.write_text(json.dumps(plain(summary), indent=2) + "\n", encoding="utf-8")
