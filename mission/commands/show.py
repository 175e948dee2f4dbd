"""``humandiffusion show MISSION.yaml``: the mission's tree as text, DOT, SVG or PNG.

DOT comes from py_trees; SVG and PNG are laid out by Graphviz's ``dot`` when it is installed
and otherwise drawn with matplotlib (a top-down tree layout of the same nodes).
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

from common.errors import InputError

NAME = "show"
HELP = "show a mission's behaviour tree (unicode, dot, svg or png)"
FORMATS = ("unicode", "dot", "svg", "png")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mission", help="mission YAML file")
    parser.add_argument("--format", choices=FORMATS, default="unicode")
    parser.add_argument("--out", type=Path, help="write here instead of standard output (needed for svg/png)")


def run(args: argparse.Namespace) -> int:
    import py_trees

    from mission.context import MissionContext
    from mission.loader import load_mission
    from mission.tree import build_tree

    mission = load_mission(args.mission)
    root = build_tree(mission, MissionContext(mission))
    if args.format == "unicode":
        return _emit(py_trees.display.unicode_tree(root) + "\n", args.out)
    dot_text = py_trees.display.dot_tree(root).to_string()
    if args.format == "dot":
        return _emit(dot_text, args.out)
    if args.out is None:
        raise InputError(f"--format {args.format} writes a file: give --out FILE", field="--out")
    if shutil.which("dot"):
        subprocess.run(["dot", f"-T{args.format}", "-o", str(args.out)], input=dot_text.encode(), check=True)
    else:
        from mission.tree_figure import draw_tree
        draw_tree(root, args.out, args.format)
    print(f"wrote {args.out}")
    return 0


def _emit(text: str, out: Path | None) -> int:
    if out is None:
        sys.stdout.write(text)
    else:
        out.write_text(text, encoding="utf-8")
        print(f"wrote {out}")
    return 0
