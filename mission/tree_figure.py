"""Draw a behaviour tree with matplotlib: for ``show --format svg|png`` where Graphviz is absent.

Leaves are spread evenly left to right; each parent sits above the middle of its children.
Shapes follow py_trees' dot style: selectors, sequences, parallels and decorators are boxes
in their own colours, leaves are ellipses.
"""
from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from py_trees.behaviour import Behaviour  # noqa: E402
from py_trees.composites import Parallel, Selector, Sequence  # noqa: E402
from py_trees.decorators import Decorator  # noqa: E402

_COLOURS = {Selector: "#00ffff", Sequence: "#ff9900", Parallel: "#ffd700", Decorator: "#dddddd"}
_LEAF_COLOUR = "#cccccc"
LABEL_WIDTH_CHARS = 16


def _colour(node: Behaviour) -> str:
    for kind, colour in _COLOURS.items():
        if isinstance(node, kind):
            return colour
    return _LEAF_COLOUR


def _layout(root: Behaviour) -> dict:
    """(x, depth) of every node: leaves at consecutive x, parents centred over their children."""
    positions: dict = {}
    next_leaf = [0]

    def place(node: Behaviour, depth: int) -> float:
        if not node.children:
            x = float(next_leaf[0])
            next_leaf[0] += 1
        else:
            xs = [place(child, depth + 1) for child in node.children]
            x = (xs[0] + xs[-1]) / 2.0
        positions[node.id] = (x, depth, node)
        return x

    place(root, 0)
    return positions


def draw_tree(root: Behaviour, out: Path, fmt: str) -> None:
    positions = _layout(root)
    leaves = max(x for x, _, _ in positions.values()) + 1
    depth = max(d for _, d, _ in positions.values()) + 1
    fig, ax = plt.subplots(figsize=(max(6.0, leaves * 1.6), max(3.0, depth * 1.1)))
    for x, d, node in positions.values():
        for child in node.children:
            cx, cd, _ = positions[child.id]
            ax.plot([x, cx], [-d, -cd], color="#555555", linewidth=0.8, zorder=1)
    for x, d, node in positions.values():
        shape = "round,pad=0.3" if not node.children else "square,pad=0.3"
        ax.text(x, -d, textwrap.fill(node.name, LABEL_WIDTH_CHARS),
                ha="center", va="center", fontsize=7, zorder=2,
                bbox={"boxstyle": shape, "facecolor": _colour(node), "edgecolor": "#333333"})
    ax.set_xlim(-1, leaves)
    ax.set_ylim(-depth, 0.7)
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(out, format=fmt, dpi=110)
    plt.close(fig)
