"""``humandiffusion scenario FAMILY SEED --out DIR``: write one generated handover mission.

The same scenario a ``campaign --worlds FAMILY:N`` run with that seed flies: ``DIR/world.yaml``
and ``DIR/mission.yaml``, to look at (``validate``), edit and fly (``dry-run DIR/mission.yaml``).
"""
from __future__ import annotations

import argparse
from pathlib import Path

from common.errors import InputError

NAME = "scenario"
HELP = "write a generated handover mission and its world (a random world of one family, no route drawn)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("family", help="open_room, cluttered_room, corridor or yard")
    parser.add_argument("seed", type=int, help="the scenario's seed (campaign --worlds runs seeds 0, 1, ...)")
    parser.add_argument("--out", type=Path, required=True, help="directory for world.yaml and mission.yaml")


def run(args: argparse.Namespace) -> int:
    from mission.scenarios import handover_scenario
    from sim.generate import FAMILIES

    if args.family not in FAMILIES:
        raise InputError(f"unknown world family {args.family!r} (families: {', '.join(FAMILIES)})", field="family")
    if not 0 <= args.seed < 2**31:
        raise InputError(f"must be from 0 to {2**31 - 1}, not {args.seed}", field="seed")
    path = handover_scenario(args.family, args.seed).write(args.out)
    print(f"{path}: {args.family} handover, seed {args.seed} (fly it: humandiffusion dry-run {path})")
    return 0
