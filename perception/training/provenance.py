"""Where an exported detector came from: the JSON written beside the ONNX file.

It records the command line, the dataset it was trained on (the dataset's own ``dataset.json``),
the training settings, the last epoch's validation figures from ultralytics' ``results.csv``,
the library versions and the ONNX file's SHA-256, so a shipped model can be traced and redone.
"""
from __future__ import annotations

import csv
import datetime
import hashlib
import json
from dataclasses import asdict
from importlib import metadata
from pathlib import Path

from perception.training.ultralytics_yolo import ARCHITECTURE, TrainSettings


def last_epoch_metrics(results_csv: Path) -> dict[str, float]:
    """The last row of ultralytics' ``results.csv`` (epoch, losses, precision, recall, mAP)."""
    if not results_csv.is_file():
        return {}
    with results_csv.open() as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        return {}
    return {key.strip(): float(value) for key, value in rows[-1].items() if value.strip()}


def write_provenance(onnx_path: Path, settings: TrainSettings, command: str) -> Path:
    """Write ``onnx_path`` with the suffix ``.json``; returns its path."""
    dataset_json = settings.data_yaml.parent / "dataset.json"
    versions = {}
    for package in ("ultralytics", "torch", "torchvision", "onnx"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    record = {
        "model": onnx_path.name,
        "architecture": ARCHITECTURE,
        "pretrained": False,
        "classes": {"0": "person"},
        "output_layout": "1x5xN (cx, cy, w, h in input pixels; person score), no NMS; input 1x3xSxS RGB 0..1",
        "command": command,
        "exported_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "sha256": hashlib.sha256(onnx_path.read_bytes()).hexdigest(),
        "dataset": json.loads(dataset_json.read_text()) if dataset_json.is_file() else None,
        "settings": {key: str(value) if isinstance(value, Path) else value
                     for key, value in asdict(settings).items()},
        "last_epoch": last_epoch_metrics(settings.run_dir / "train" / "results.csv"),
        "versions": versions,
    }
    out_path = onnx_path.with_suffix(".json")
    out_path.write_text(json.dumps(record, indent=2) + "\n")
    return out_path
