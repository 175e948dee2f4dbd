"""What every detector returns, and the one method a detector has."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

# COCO class 0; the YOLO models the project ships are COCO-trained.
PERSON_CLASS_ID = 0


@dataclass(frozen=True)
class Detection:
    """One detected object in a frame.

    ``box_xyxy_px`` is ``(u_min, v_min, u_max, v_max)`` in the full frame's pixels, clipped to the
    frame. ``label`` is a name only a simulator can know (the oracle fills it; None elsewhere) and
    serves logs and tests, never target selection.
    """

    box_xyxy_px: np.ndarray
    confidence: float
    class_id: int = PERSON_CLASS_ID
    label: str | None = None

    @property
    def centre_px(self) -> np.ndarray:
        """The box centre ``(u, v)``."""
        x1, y1, x2, y2 = self.box_xyxy_px
        return np.array([(x1 + x2) / 2.0, (y1 + y2) / 2.0])

    @property
    def bottom_centre_px(self) -> np.ndarray:
        """The middle of the box's bottom edge: a standing person's feet."""
        x1, _, x2, y2 = self.box_xyxy_px
        return np.array([(x1 + x2) / 2.0, float(y2)])

    @property
    def size_px(self) -> np.ndarray:
        """``(width, height)`` of the box."""
        x1, y1, x2, y2 = self.box_xyxy_px
        return np.array([x2 - x1, y2 - y1])


@runtime_checkable
class Detector(Protocol):
    """Finds objects in an RGB frame (H×W×3 uint8)."""

    def detect(self, rgb: np.ndarray) -> list[Detection]:
        ...


def clip_boxes_xyxy(boxes_xyxy_px: np.ndarray, width: int, height: int) -> np.ndarray:
    """Boxes (N×4) clipped to a ``width`` × ``height`` frame."""
    boxes = np.array(boxes_xyxy_px, dtype=float).reshape(-1, 4)
    boxes[:, [0, 2]] = boxes[:, [0, 2]].clip(0.0, float(width))
    boxes[:, [1, 3]] = boxes[:, [1, 3]].clip(0.0, float(height))
    return boxes
