"""The flight's log directory: the mission as flown, ``tree.jsonl`` and ``summary.json``.

``tree.jsonl`` holds one JSON object per tick::

    {"time_s": 12.3, "tick": 123, "duration_ms": 0.8,
     "nodes": [..., {"id": 76, "name": "Mission", "class": "Selector", "type": "selector_with_memory",
                     "parent": null, "status": "RUNNING", "message": "", "ticked": true}],
     "blackboard": {"/vehicle/position_ned": [1.0, 2.0, -1.5], ...}}

``id`` is the node's place in py_trees' ``iterate()`` walk (children before their parent, so the
root comes last; stable for a flight), ``parent`` its parent's id, ``type`` its kind as
py_trees.display names it (``sequence_with_memory``, ``selector_without_memory``, ``parallel``,
``decorator``, ``behaviour``, ...), ``ticked`` whether this tick visited it, and ``blackboard``
only the keys that changed since the previous line (all of them on the first). The format is
documented, with a JSON Schema, in ``docs/LOGS.md``.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from py_trees import composites, decorators
from py_trees.behaviour import Behaviour

from mission.blackboard import plain

MISSION_FILE = "mission.yaml"
TREE_LOG = "tree.jsonl"
TLOG = "telemetry.tlog"
SUMMARY = "summary.json"
WORLD_FILE = "world.yaml"          # a copy of the mission's world, when it names one


class TreeLog:
    """Writes ``tree.jsonl`` for one tree."""

    def __init__(self, path: Path, root: Behaviour) -> None:
        self.nodes = list(root.iterate())
        self.ids = {node.id: index for index, node in enumerate(self.nodes)}
        self.parents = [self.ids.get(node.parent.id) if node.parent is not None else None for node in self.nodes]
        self.types = [node_type(node) for node in self.nodes]
        self._file = open(path, "w", encoding="utf-8")

    def write(self, time_s: float, tick: int, duration_s: float, ticked: set, changed: dict[str, Any]) -> None:
        nodes = [{"id": index, "name": node.name, "class": type(node).__name__, "type": self.types[index],
                  "parent": self.parents[index], "status": node.status.name, "message": node.feedback_message,
                  "ticked": node.id in ticked}
                 for index, node in enumerate(self.nodes)]
        line = {"time_s": round(time_s, 3), "tick": tick, "duration_ms": round(duration_s * 1000.0, 3),
                "nodes": nodes, "blackboard": plain(changed)}
        self._file.write(json.dumps(line, separators=(",", ":")) + "\n")

    def close(self) -> None:
        self._file.close()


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


def read_tree_log(path: Path) -> list[dict]:
    """Every tick's line of a ``tree.jsonl``."""
    with open(path, encoding="utf-8") as file:
        return [json.loads(line) for line in file if line.strip()]


def write_summary(path: Path, summary: dict) -> None:
    path.write_text(json.dumps(plain(summary), indent=2) + "\n", encoding="utf-8")

