"""``humandiffusion train-detector``: render a person dataset from random worlds, train YOLO11n, export ONNX.

Three separate steps: :mod:`sim.yolo_dataset` renders the YOLO-format dataset (skipped when
``--data`` already holds one), :mod:`perception.training.ultralytics_yolo` trains from the
architecture file (resumable) and exports ONNX, :mod:`perception.training.provenance` writes
the JSON beside it. Only the training step needs the ``detector-train`` extra.
"""
from __future__ import annotations

import argparse
import logging
import shlex
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from perception.training.ultralytics_yolo import TrainSettings

NAME = "train-detector"
HELP = ("render person frames from random worlds and train YOLO11n on them (offline, from the "
        "architecture file; needs the detector-train extra); exports ONNX")

_LOG = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", type=Path, required=True,
                        help="YOLO dataset folder; rendered there first when it holds no dataset.json")
    parser.add_argument("--run-dir", type=Path, required=True, help="ultralytics run: checkpoints, results.csv")
    parser.add_argument("--train-frames", type=int, default=3000, help="frames to render for training")
    parser.add_argument("--val-frames", type=int, default=200, help="frames to render for validation")
    parser.add_argument("--frames-per-world", type=int, default=8, help="viewpoints rendered in each random world")
    parser.add_argument("--seed", type=int, default=0, help="seed of the worlds and of training")
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--imgsz", type=int, default=320, help="square training input (320 is the flight input)")
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    parser.add_argument("--close-mosaic", type=int, default=3, help="last epochs trained without mosaic")
    parser.add_argument("--warmup-epochs", type=float, default=1.0, help="epochs of learning-rate warm-up")
    parser.add_argument("--fraction", type=float, default=1.0, help="share of the training frames used")
    parser.add_argument("--time-hours", type=float, help="stop after this many hours (ultralytics 'time')")
    parser.add_argument("--resume", action="store_true", help="continue the run in RUN_DIR from last.pt")
    parser.add_argument("--init-weights", type=Path,
                        help="start a new run (fresh learning-rate schedule) from a checkpoint an earlier "
                             "train-detector run wrote, e.g. its best.pt")
    parser.add_argument("--render-only", action="store_true", help="write the dataset and stop")
    parser.add_argument("--export", type=Path,
                        help="write the best checkpoint as ONNX here, with a provenance .json beside it")
    parser.add_argument("--export-only", action="store_true",
                        help="export RUN_DIR's best checkpoint (needs --export) without rendering or training")


def run(args: argparse.Namespace) -> int:
    from common.errors import InputError

    for name in ("train_frames", "val_frames", "frames_per_world", "epochs", "imgsz", "batch", "threads"):
        if getattr(args, name) < 1:
            raise InputError("must be at least 1", field="--" + name.replace("_", "-"))
    if args.imgsz % 32:
        raise InputError("must be a multiple of 32 (the network's largest stride)", field="--imgsz")
    if not 0.0 < args.fraction <= 1.0:
        raise InputError("must be in (0, 1]", field="--fraction")
    if args.export_only:
        return _export_only(args)
    if args.resume and args.init_weights is not None:
        raise InputError("--resume continues a run, --init-weights starts one: give one of them",
                         field="--init-weights")
    data_yaml = _dataset(args)
    if args.render_only:
        return 0

    from perception.training.ultralytics_yolo import TrainSettings, require_ultralytics, train

    require_ultralytics()
    settings = TrainSettings(data_yaml=data_yaml, run_dir=args.run_dir, epochs=args.epochs, imgsz=args.imgsz,
                             batch=args.batch, threads=args.threads, seed=args.seed,
                             close_mosaic=args.close_mosaic, warmup_epochs=args.warmup_epochs,
                             time_hours=args.time_hours, fraction=args.fraction, init_weights=args.init_weights)
    best = train(settings, resume=args.resume)
    if args.export is not None:
        _export(best, args.export, settings)
    return 0


def _export_only(args: argparse.Namespace) -> int:
    """Export a finished run, with the settings it was trained with."""
    from common.errors import InputError
    from perception.training.ultralytics_yolo import best_checkpoint, require_ultralytics, settings_of_run

    if args.export is None:
        raise InputError("--export-only needs --export PATH", field="--export-only")
    require_ultralytics()
    settings = settings_of_run(args.run_dir)
    _export(best_checkpoint(args.run_dir), args.export, settings)
    return 0


def _export(best: Path, onnx_out: Path, settings: "TrainSettings") -> None:
    from perception.training.provenance import write_provenance
    from perception.training.ultralytics_yolo import export_onnx

    onnx_path = export_onnx(best, onnx_out, settings.imgsz)
    command = "humandiffusion " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    provenance = write_provenance(onnx_path, settings, command)
    print(f"exported {onnx_path} ({onnx_path.stat().st_size / 1e6:.1f} MB), provenance {provenance}")


def _dataset(args: argparse.Namespace) -> Path:
    """The dataset's ``data.yaml``, rendering the dataset first where there is none."""
    from sim.yolo_dataset import write_yolo_dataset

    data_yaml = args.data / "data.yaml"
    if (args.data / "dataset.json").is_file() and data_yaml.is_file():
        _LOG.info("using the dataset already in %s", args.data)
        return data_yaml
    return write_yolo_dataset(args.data, {"val": args.val_frames, "train": args.train_frames}, seed=args.seed,
                              frames_per_world=args.frames_per_world)
