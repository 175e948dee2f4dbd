"""``humandiffusion dataset``: generate the planner's training, validation and test samples."""
from __future__ import annotations

import argparse
import time
from pathlib import Path

NAME = "dataset"
HELP = "generate planner samples (first-person views of random worlds, A* ground truth) as .npz shards"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, required=True, help="output folder for the shards")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--train", type=int, default=8000, help="training samples (paper: 8000)")
    parser.add_argument("--val", type=int, default=1500, help="validation samples (paper: 1500)")
    parser.add_argument("--test", type=int, default=300, help="test samples (paper: 300)")
    parser.add_argument("--workers", type=int, default=1, help="parallel worker processes")
    parser.add_argument("--render-size", default="256x192", help="render resolution WxH before resizing to 64x64")


def run(args: argparse.Namespace) -> int:
    from common.errors import InputError
    from planner.dataset import DatasetConfig, generate_split

    try:
        width, height = (int(part) for part in args.render_size.lower().split("x"))
    except ValueError:
        raise InputError("expected WIDTHxHEIGHT, e.g. 256x192", field="--render-size") from None
    for name in ("train", "val", "test", "workers"):
        if getattr(args, name) < (1 if name == "workers" else 0):
            raise InputError("must not be negative" if name != "workers" else "must be at least 1",
                             field=f"--{name}")
    config = DatasetConfig(seed=args.seed, render_width=width, render_height=height)
    for split in ("train", "val", "test"):
        count = getattr(args, split)
        if count == 0:
            continue
        began = time.perf_counter()
        generate_split(args.out, split, count, config, workers=args.workers)
        elapsed = time.perf_counter() - began
        print(f"{split}: {count} samples in {elapsed:.1f} s ({count / elapsed:.1f} samples/s)")
    return 0
