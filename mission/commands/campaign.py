"""``humandiffusion campaign MISSION.yaml --runs N --faults PROFILE --jobs J``: many seeded dry runs.

Prints the table (also in ``OUT/campaign.md``) and writes ``results.csv``, ``campaign.png`` and
``campaign.json`` beside it. Exit 0 when every run succeeded without a safety violation, 1
otherwise.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from common.errors import InputError

NAME = "campaign"
HELP = "dry-run a mission many times with seeded faults and tabulate success, causes and safety"

MAX_RUNS = 10_000
MAX_JOBS = 64


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mission", nargs="?", help="mission YAML file (with a world); or give --worlds")
    parser.add_argument("--worlds", metavar="FAMILY:N,...",
                        help="fly generated handover missions instead: N scenarios of each world family "
                             "(open_room, cluttered_room, corridor, yard), e.g. open_room:25,yard:25")
    parser.add_argument("--runs", type=int, default=10, help="number of runs (default 10)")
    parser.add_argument("--faults", default="default",
                        help="fault profile: none, default, harsh, radio, mission (the mission's faults: section) "
                             "or a YAML file (default: default)")
    parser.add_argument("--jobs", type=int, default=1, help="runs in parallel, one process each (default 1)")
    parser.add_argument("--out", type=Path, help="output directory (default runs/campaign-NAME-TIME)")
    parser.add_argument("--speedup", type=float, default=20.0, help="built-in SITL speed-up (default 20)")
    parser.add_argument("--first-seed", type=int, default=0, help="seed of the first run (default 0)")
    parser.add_argument("--keep-logs", default="failed", choices=("all", "failed", "none"),
                        help="keep tree.jsonl.gz and telemetry.tlog of all runs, failed ones only (default) or none")
    parser.add_argument("--max-duration", type=float, default=1800.0,
                        help="simulated seconds a run may take before it is stopped (default 1800)")
    parser.add_argument("--max-wall", type=float, metavar="S",
                        help="wall seconds after which no new run starts (the table counts the runs flown)")
    parser.add_argument("--detector", choices=("oracle", "yolo"),
                        help="fly with this detector instead of the mission's (oracle: the simulator's ground "
                             "truth with the fault profile's misses and false positives, for hosts too slow "
                             "for the network at the camera's rate)")
    parser.add_argument("--sitl-cmd", metavar="TEMPLATE",
                        help="start an autopilot of its own for each run with this command instead of the "
                             "built-in SITL, e.g. 'arducopter --model + --speedup {speedup} -I{instance} "
                             "--defaults copter.parm,{params} --home {home}'; fields: {instance} {port} "
                             "{speedup} {params} {home} {world} {python} (docs/SITL.md)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def check_arguments(args: argparse.Namespace) -> None:
    if not 1 <= args.runs <= MAX_RUNS:
        raise InputError(f"must be from 1 to {MAX_RUNS}, not {args.runs}", field="--runs")
    if not 1 <= args.jobs <= MAX_JOBS:
        raise InputError(f"must be from 1 to {MAX_JOBS}, not {args.jobs}", field="--jobs")
    if not 0.1 <= args.speedup <= 100:
        raise InputError(f"must be from 0.1 to 100, not {args.speedup:g}", field="--speedup")
    if not 0 <= args.first_seed <= 2**31 - MAX_RUNS:
        raise InputError(f"must be from 0 to {2**31 - MAX_RUNS}, not {args.first_seed}", field="--first-seed")
    if not 10 <= args.max_duration <= 86_400:
        raise InputError(f"must be from 10 to 86400 s, not {args.max_duration:g}", field="--max-duration")
    if args.sitl_cmd is not None:
        from mission.external_sitl import check_template
        try:
            check_template(args.sitl_cmd)
        except ValueError as error:
            raise InputError(str(error), field="--sitl-cmd") from None
    if args.max_wall is not None and not 1 <= args.max_wall <= 7 * 86_400:
        raise InputError(f"must be from 1 to 604800 s, not {args.max_wall:g}", field="--max-wall")


def run(args: argparse.Namespace) -> int:
    from mission.campaign import CampaignConfig, run_campaign, write_results
    from mission.loader import load_mission
    from mission.scenarios import parse_worlds
    from sim.faults_config import load_fault_profile

    check_arguments(args)
    if (args.mission is None) == (args.worlds is None):
        raise InputError("give a mission file or --worlds FAMILY:N,..., not both", field="mission")
    worlds: tuple[tuple[str, int], ...] = ()
    if args.worlds is not None:
        try:
            worlds = parse_worlds(args.worlds)
        except ValueError as error:
            raise InputError(str(error), field="--worlds") from None
        load_fault_profile(args.faults, args.first_seed)   # a bad profile fails now, not in every run
        name = "generated"
    else:
        mission = load_mission(args.mission)
        if mission.world_path is None:
            raise InputError("a campaign needs a world: add 'world: worlds/NAME.yaml'", file=mission.path,
                             field="world")
        load_fault_profile(args.faults, args.first_seed, mission.faults, str(mission.path))  # bad profile: fail now
        name = mission.name
    out = args.out or Path("runs") / f"campaign-{name}-{time.strftime('%Y%m%d-%H%M%S')}"
    config = CampaignConfig(mission_path=Path(args.mission) if args.mission else None,
                            runs=sum(count for _, count in worlds) or args.runs, faults=args.faults, jobs=args.jobs,
                            out_dir=out, speedup=args.speedup, first_seed=args.first_seed,
                            keep_logs=args.keep_logs, max_duration_s=args.max_duration, max_wall_s=args.max_wall,
                            detector=args.detector, worlds=worlds, sitl_cmd=args.sitl_cmd)
    began = time.monotonic()
    results = run_campaign(config, progress=not args.quiet)
    totals = write_results(config, results, time.monotonic() - began)
    print((out / "campaign.md").read_text(encoding="utf-8"), end="")
    print(f"results: {out}")
    clean = totals["successes"] == totals["runs"] and totals["runs_with_violations"] == 0
    return 0 if clean else 1
