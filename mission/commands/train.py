"""``humandiffusion train``: train the diffusion planner's denoiser (resumable; EMA weights exported)."""
from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

NAME = "train"
HELP = "train the diffusion planner on dataset shards; checkpoints every epoch, --resume continues"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", type=Path, required=True, help="folder written by 'humandiffusion dataset'")
    parser.add_argument("--run-dir", type=Path, required=True, help="checkpoints and exported weights go here")
    parser.add_argument("--epochs", type=int, default=20)
    parser.add_argument("--batch-size", type=int, default=32)
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    parser.add_argument("--base-channels", type=int, default=16)
    parser.add_argument("--train-limit", type=int, help="use only the first N training samples")
    parser.add_argument("--val-limit", type=int, help="use only the first N validation samples")
    parser.add_argument("--time-budget-min", type=float,
                        help="stop after this many minutes of training; the learning rate decays to match")
    parser.add_argument("--detour-repeats", type=int, default=1,
                        help="show each sample whose ground truth bends this many times per epoch")
    parser.add_argument("--straight-line-weight", type=float, default=0.0,
                        help="extra loss weight on the straight line's pixels off the true trajectory (detours)")
    parser.add_argument("--resume", action="store_true", help="continue from RUN_DIR/last.pt")
    parser.add_argument("--export", type=Path, help="also write the EMA weights here each epoch (e.g. planner/weights/unet_ema.pt)")


def run(args: argparse.Namespace) -> int:
    # Before torch loads OpenMP: on a shared CPU, threads spinning at barriers burn the share the
    # other thread needs (measured on a loaded 2-core host: 3.8 s per step spinning, 0.6 s passive).
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    from common.errors import InputError
    from planner.model import UNetConfig
    from planner.train import TrainConfig, train

    for name in ("epochs", "batch_size", "threads", "base_channels", "detour_repeats"):
        if getattr(args, name) < 1:
            raise InputError("must be at least 1", field="--" + name.replace("_", "-"))
    if args.straight_line_weight < 0:
        raise InputError("must not be negative", field="--straight-line-weight")
    config = TrainConfig(data_dir=str(args.data), run_dir=str(args.run_dir), epochs=args.epochs,
                         batch_size=args.batch_size, learning_rate=args.lr, seed=args.seed, threads=args.threads,
                         train_limit=args.train_limit, val_limit=args.val_limit,
                         detour_repeats=args.detour_repeats, straight_line_weight=args.straight_line_weight,
                         time_budget_s=None if args.time_budget_min is None else 60.0 * args.time_budget_min,
                         model=UNetConfig(base_channels=args.base_channels))
    command = "humandiffusion " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    metrics = train(config, resume=args.resume, export_to=args.export, info={"command": command})
    print({k: round(v, 5) if isinstance(v, float) else v for k, v in metrics.items()})
    return 0
