"""``humandiffusion validate MISSION.yaml``: check a mission and print the tree it builds."""
from __future__ import annotations

import argparse

NAME = "validate"
HELP = "check a mission file and print its behaviour tree"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mission", help="mission YAML file")


def run(args: argparse.Namespace) -> int:
    import py_trees

    from mission.context import MissionContext
    from mission.loader import load_mission
    from mission.tree import build_tree

    mission = load_mission(args.mission)
    root = build_tree(mission, MissionContext(mission))
    print(py_trees.display.unicode_tree(root))
    print(f"{args.mission}: ok ({len(mission.steps)} steps)")
    return 0
