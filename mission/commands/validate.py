"""``humandiffusion validate MISSION.yaml``: check a mission and print the tree it builds.

With a world, it also warns (on stderr; the mission is still valid) of each straight leg that
would run into something: the planner goes round it, and the user sees where
(:mod:`mission.legs`)."""
from __future__ import annotations

import argparse
import sys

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
    warnings = []
    if mission.world_path is not None:
        from mission.legs import straight_leg_warnings
        from sim.world import load_world
        warnings = straight_leg_warnings(mission, load_world(mission.world_path))
    for warning in warnings:
        print(warning, file=sys.stderr)
    print(f"{args.mission}: ok ({len(mission.steps)} steps" + (f", {len(warnings)} warnings)" if warnings else ")"))
    return 0
