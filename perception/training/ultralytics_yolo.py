"""Train YOLO11n from its architecture file on a YOLO-format dataset, offline, and export ONNX.

The only module in the project that imports ultralytics (AGPL-3.0, the ``detector-train``
extra). It never downloads anything: :func:`offline_environment` runs before ultralytics is
imported and sets ``YOLO_OFFLINE`` (no online checks, no analytics), ``YOLO_AUTOINSTALL=False``
(no pip calls) and a config directory inside the run directory; plots are off (they would fetch
a font) and the model is built from ``yolo11n.yaml``, the architecture alone, so no pretrained
weights are fetched. Checkpoints go to ``RUN_DIR/train/weights/{last,best}.pt`` every epoch;
``resume`` continues an interrupted run from ``last.pt``; ``init_weights`` starts a new run (a
fresh learning-rate schedule) from a checkpoint an earlier run of this module wrote.
"""
from __future__ import annotations

import importlib.util
import os
from dataclasses import dataclass
from pathlib import Path

import yaml

from common.errors import InputError

ARCHITECTURE = "yolo11n.yaml"
_EXTRA_HINT = "install the training extra: pip install -e '.[detector-train]'"


@dataclass(frozen=True)
class TrainSettings:
    """One training run. ``imgsz`` is the square network input (320 is the flight input);
    ``threads`` the torch CPU threads (ultralytics would pick one less than the cores)."""

    data_yaml: Path
    run_dir: Path
    epochs: int = 10
    imgsz: int = 320
    batch: int = 16
    threads: int = 2
    seed: int = 0
    close_mosaic: int = 3
    warmup_epochs: float = 1.0
    cache_images: bool = True
    time_hours: float | None = None
    fraction: float = 1.0
    init_weights: Path | None = None


def settings_of_run(run_dir: Path) -> TrainSettings:
    """The settings a run in ``run_dir`` was trained with, read back from ultralytics' own
    ``train/args.yaml`` (the torch thread count is not recorded there: the default stands)."""
    args_yaml = run_dir / "train" / "args.yaml"
    if not args_yaml.is_file():
        raise InputError("no training run here", file=args_yaml)
    args = yaml.safe_load(args_yaml.read_text())
    pretrained = args.get("pretrained")
    return TrainSettings(
        data_yaml=Path(args["data"]), run_dir=run_dir, epochs=int(args["epochs"]), imgsz=int(args["imgsz"]),
        batch=int(args["batch"]), seed=int(args["seed"]), close_mosaic=int(args["close_mosaic"]),
        warmup_epochs=float(args["warmup_epochs"]), cache_images=bool(args.get("cache")),
        time_hours=args.get("time"), fraction=float(args["fraction"]),
        init_weights=Path(pretrained) if isinstance(pretrained, str) else None)


def require_ultralytics() -> None:
    """Fail with one line, not an ImportError, where the training extra is not installed."""
    if importlib.util.find_spec("ultralytics") is None:
        raise InputError(f"ultralytics is not installed; {_EXTRA_HINT}")


def offline_environment(config_dir: Path) -> None:
    """Environment ultralytics reads at import time: nothing downloaded or installed."""
    config_dir.mkdir(parents=True, exist_ok=True)
    os.environ["YOLO_OFFLINE"] = "1"
    os.environ["YOLO_AUTOINSTALL"] = "False"
    os.environ["YOLO_CONFIG_DIR"] = str(config_dir)
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # threads spinning at barriers starve a shared CPU


def last_checkpoint(run_dir: Path) -> Path:
    return run_dir / "train" / "weights" / "last.pt"


def best_checkpoint(run_dir: Path) -> Path:
    return run_dir / "train" / "weights" / "best.pt"


def train(settings: TrainSettings, resume: bool = False) -> Path:
    """Train (or resume) and return the best checkpoint (by validation fitness)."""
    require_ultralytics()
    offline_environment(settings.run_dir / "ultralytics-config")
    import torch
    from ultralytics import YOLO

    def keep_threads(_trainer) -> None:
        # ultralytics resets the thread count when it picks the device; the run's setting wins.
        torch.set_num_threads(settings.threads)

    if resume:
        checkpoint = last_checkpoint(settings.run_dir)
        if not checkpoint.is_file():
            raise InputError("no checkpoint to resume from", file=checkpoint)
        model = YOLO(str(checkpoint))
    else:
        model = YOLO(ARCHITECTURE)  # the architecture only: weights start random ...
        if settings.init_weights is not None:  # ... unless a finished run of ours is continued
            if not settings.init_weights.is_file():
                raise InputError("checkpoint not found", file=settings.init_weights, field="--init-weights")
            model.load(str(settings.init_weights))
    for event in ("on_pretrain_routine_start", "on_train_epoch_start", "on_val_start"):
        model.add_callback(event, keep_threads)
    if resume:
        model.train(resume=True, plots=False)
    else:
        model.train(
            data=str(settings.data_yaml), epochs=settings.epochs, imgsz=settings.imgsz,
            batch=settings.batch, workers=0, device="cpu", seed=settings.seed, deterministic=False,
            project=str(settings.run_dir.resolve()), name="train", exist_ok=True,
            # The trainer loads the checkpoint again into the one-class model it builds; the load
            # above (into yolo11n.yaml's 80-class head) only marks the model as seeded.
            pretrained=str(settings.init_weights) if settings.init_weights is not None else False,
            plots=False, amp=False, close_mosaic=settings.close_mosaic,
            cache="ram" if settings.cache_images else False, time=settings.time_hours,
            fraction=settings.fraction,
            # One class, a small dataset: step the optimiser every batch rather than every 64 images.
            nbs=settings.batch, patience=settings.epochs, warmup_epochs=settings.warmup_epochs,
        )
    return best_checkpoint(settings.run_dir)


def export_onnx(checkpoint: Path, out_path: Path, imgsz: int) -> Path:
    """The checkpoint as ONNX in the layout :class:`perception.detectors.YoloOnnxDetector` reads
    (``1×3×S×S`` in, ``1×5×N`` out, no NMS in the graph), written to ``out_path``."""
    require_ultralytics()
    offline_environment(checkpoint.parent / "ultralytics-config")
    from ultralytics import YOLO

    if not checkpoint.is_file():
        raise InputError("checkpoint not found", file=checkpoint)
    exported = Path(YOLO(str(checkpoint)).export(format="onnx", imgsz=imgsz, simplify=False, dynamic=True,
                                                 nms=False, device="cpu"))
    out_path.parent.mkdir(parents=True, exist_ok=True)
    exported.replace(out_path)
    return out_path
