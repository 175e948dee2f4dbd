"""The tree and the blackboard at one tick, drawn as py_trees draws a live tree.

The symbols are py_trees.display's own (``{-}`` a sequence with memory, ``[o]`` a selector
without, ``-^-`` a decorator, ``-->`` a behaviour; a tick, a cross, ``*`` or ``-`` for the
status), so a log reads like ``py_trees-render`` or ``py-trees-tree-watcher`` output.
Behaviours the tick visited show their status and feedback message; the rest only their name,
with the status they kept when they were left RUNNING.
"""
from __future__ import annotations

import json
from typing import Any

import py_trees.display
from py_trees.common import Status

from mission.inspect.history import TreeHistory


def tree_at(history: TreeHistory, index: int, symbols: dict | None = None) -> str:
    symbols = symbols or (py_trees.display.unicode_symbols if py_trees.console.has_unicode()
                          else py_trees.display.ascii_symbols)
    state = history.state_at(index)
    visited = history.ticked_at(index)
    lines: list[str] = []

    def line(node_id: int, depth: int) -> None:
        node = history.nodes[node_id]
        status, message = state.get(node_id, ("INVALID", ""))
        text = symbols["space"] * 4 * depth + symbols.get(node.type, symbols["behaviour"]) + " " + node.name
        if node_id in visited:
            text += f" [{symbols[Status[status]]}]" + (f" -- {message}" if message else "")
        elif status == "RUNNING":  # left running by a tick that went elsewhere
            text += f" [{symbols[Status[status]]}]"
        lines.append(text)
        for child in history.children(node_id):
            line(child, depth + 1)

    line(history.root, 0)
    return "\n".join(lines)


def blackboard_text(board: dict[str, Any]) -> str:
    """The keys and values, as py_trees' ``unicode_blackboard`` lays them out."""
    if not board:
        return "Blackboard Data\n    (empty)"
    width = max(len(key) for key in board)
    rows = [f"    {key:<{width}} : {json.dumps(value, separators=(', ', ': '))}"
            for key, value in sorted(board.items())]
    return "Blackboard Data\n" + "\n".join(rows)
