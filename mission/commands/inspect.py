"""``humandiffusion inspect LOG_DIR``: read a flight's log back.

Prints the outcome, each step with its duration and result, the fallbacks taken, the closest
approach to each person and a timeline of status changes; ``--at SECONDS`` prints the tree and
the blackboard at that time instead. ``--plot``, ``--html`` and ``--btlog`` also write the map,
a self-contained page with a timeline slider, and a BehaviorTree.CPP log for Groot2.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from common.errors import InputError

NAME = "inspect"
HELP = "read a flight's log directory: steps, fallbacks, timeline, tree at a time, map, page, .btlog"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log_dir", type=Path, help="the flight's log directory")
    parser.add_argument("--at", type=float, metavar="SECONDS",
                        help="print the tree and blackboard this many seconds after the first tick")
    parser.add_argument("--plot", type=Path, metavar="FILE.png", help="write a top-down map of the flight")
    parser.add_argument("--html", type=Path, metavar="FILE", help="write one self-contained page with a timeline")
    parser.add_argument("--btlog", type=Path, metavar="FILE.btlog",
                        help="write the run as BehaviorTree.CPP's FileLogger2 log (Groot2 replays it)")
    parser.add_argument("--world", type=Path, help="the world to draw (default: the one in the log)")


def run(args: argparse.Namespace) -> int:
    from mission.inspect.logdir import open_log_dir
    from mission.inspect.report import at_time, report

    if args.at is not None and not (math.isfinite(args.at) and args.at >= 0):
        raise InputError(f"must be a time of 0 s or more, not {args.at:g}", field="--at")
    if args.btlog is not None and args.btlog.suffix != ".btlog":
        raise InputError("Groot2 opens only files named *.btlog", file=args.btlog, field="--btlog")
    for option, path in (("--plot", args.plot), ("--html", args.html), ("--btlog", args.btlog)):
        if path is not None and not path.resolve().parent.is_dir():
            raise InputError("no such directory to write into", file=path, field=option)
    log = open_log_dir(args.log_dir, world=args.world)
    _print(at_time(log, args.at) if args.at is not None else report(log))
    if args.plot is not None:
        from mission.inspect.plot import save_plot
        save_plot(log, args.plot)
        _print(f"wrote {args.plot}")
    if args.html is not None:
        from mission.inspect.html import save_html
        save_html(log, args.html)
        _print(f"wrote {args.html}")
    if args.btlog is not None:
        from mission.inspect.btlog import save_btlog
        save_btlog(log, args.btlog)
        _print(f"wrote {args.btlog}")
    return 0


def _print(text: str) -> None:
    """Print; a reader that stopped reading (``inspect LOG | head``) is not an error."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (lives until exit)
