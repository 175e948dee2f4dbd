"""Rendered detector frames written as a YOLO-format dataset (the layout ultralytics trains on).

::

    ROOT/data.yaml                      path, train/val image folders, names {0: person}
    ROOT/dataset.json                   what was written and how (counts, seed, size)
    ROOT/images/{train,val}/NAME.jpg    640×480 RGB frames (JPEG)
    ROOT/labels/{train,val}/NAME.txt    one line per labelled person: ``0 cx cy w h`` (0..1)

Label boxes are the renderer's *visible* person boxes (:func:`sim.detector_frames.labelled`
says which people count), so a detector trained here draws what it sees, like the oracle.
Writing needs only the simulator: the training itself is a separate step.
"""
from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import yaml
from tqdm import tqdm

from sim.detector_frames import SPLITS, labelled, split_frames
from sim.ground_truth import PersonBox

PERSON_LABEL = 0
_JPEG_QUALITY = 95


def yolo_label_lines(people: Sequence[PersonBox], width: int, height: int) -> list[str]:
    """The label file's lines for a ``width`` × ``height`` frame's people (labelled ones only)."""
    lines = []
    for person in people:
        if not labelled(person):
            continue
        x1, y1, x2, y2 = np.asarray(person.visible_box_xyxy_px, dtype=float)
        cx, cy = (x1 + x2) / 2.0 / width, (y1 + y2) / 2.0 / height
        w, h = (x2 - x1) / width, (y2 - y1) / height
        lines.append(f"{PERSON_LABEL} {cx:.6f} {cy:.6f} {w:.6f} {h:.6f}")
    return lines


def write_yolo_dataset(root: str | Path, counts: dict[str, int], seed: int = 0,
                       frames_per_world: int = 8, width: int = 640, height: int = 480) -> Path:
    """Render ``counts[split]`` frames per split into ``root``; returns the ``data.yaml`` path."""
    root = Path(root)
    for split in counts:
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; expected one of {', '.join(SPLITS)}")
    labels_written = {}
    for split, count in counts.items():
        images_dir, labels_dir = root / "images" / split, root / "labels" / split
        images_dir.mkdir(parents=True, exist_ok=True)
        labels_dir.mkdir(parents=True, exist_ok=True)
        labels_written[split] = 0
        frames = split_frames(split, count, seed=seed, frames_per_world=frames_per_world,
                              width=width, height=height)
        for item in tqdm(frames, total=count, desc=f"render {split}", unit="frame"):
            bgr = cv2.cvtColor(item.frame.rgb, cv2.COLOR_RGB2BGR)
            cv2.imwrite(str(images_dir / f"{item.name}.jpg"), bgr, [cv2.IMWRITE_JPEG_QUALITY, _JPEG_QUALITY])
            lines = yolo_label_lines(item.frame.people, width, height)
            # An empty label file marks a frame with no one to find (a background image).
            (labels_dir / f"{item.name}.txt").write_text("".join(line + "\n" for line in lines))
            labels_written[split] += len(lines)
    data_yaml = root / "data.yaml"
    data = {"path": str(root.resolve()), "names": {PERSON_LABEL: "person"}}
    data.update({split: f"images/{split}" for split in counts})
    data_yaml.write_text(yaml.safe_dump(data, sort_keys=False))
    (root / "dataset.json").write_text(json.dumps({
        "frames": dict(counts), "people_labelled": labels_written, "seed": seed,
        "frames_per_world": frames_per_world, "width": width, "height": height}, indent=2) + "\n")
    return data_yaml
