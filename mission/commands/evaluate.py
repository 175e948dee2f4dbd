"""``humandiffusion evaluate``: planner metrics on the test split (diffusion samplers and baselines)."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

NAME = "evaluate"
HELP = "mask MSE, trajectory IoU, success, path length and latency of the planner on the test split"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", type=Path, required=True, help="folder written by 'humandiffusion dataset'")
    parser.add_argument("--weights", type=Path, help="planner weights .pt (default: the shipped ones)")
    parser.add_argument("--steps", default="2", help="DDIM steps of the fast sampler; a comma list compares several")
    parser.add_argument("--ddpm-subset", type=int, default=50, help="test samples to run full DDPM on")
    parser.add_argument("--limit", type=int, help="use only the first N test samples")
    parser.add_argument("--split", choices=("test", "val"), default="test",
                        help="the views to score: the test split, or the validation views")
    parser.add_argument("--threads", type=int, default=2, help="threads of OpenCV's dnn for the network")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument("--markdown", action="store_true", help="print the report as a Markdown table")


def run(args: argparse.Namespace) -> int:
    from common.errors import InputError
    from planner.evaluate import evaluate, markdown_table
    from planner.weights import DEFAULT_WEIGHTS_PT

    try:
        steps = tuple(int(part) for part in args.steps.split(","))
    except ValueError:
        raise InputError(f"expected step counts like 4 or 2,4,8, got {args.steps!r}", field="--steps") from None
    if min(steps) < 1:
        raise InputError("step counts must be at least 1", field="--steps")
    report = evaluate(args.data, args.weights or DEFAULT_WEIGHTS_PT, ddim_steps=steps,
                      ddpm_subset=args.ddpm_subset, limit=args.limit, threads=args.threads, split=args.split,
                      progress=lambda line: print(line, file=sys.stderr))
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(markdown_table(report))
    if args.markdown and args.json:
        print(markdown_table(report), file=sys.stderr)
    return 0
