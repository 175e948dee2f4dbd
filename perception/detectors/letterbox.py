"""Ultralytics-style letterboxing: fit a frame into a square network input and map boxes back.

The frame is scaled by ``min(S / H, S / W)`` (keeping its aspect), centred and padded with grey
114, exactly as ``ultralytics.data.augment.LetterBox(auto=False, center=True)`` does, so a model
exported from ultralytics sees the same pixels here as in its own predictor.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

PAD_VALUE = 114


@dataclass(frozen=True)
class LetterboxGeometry:
    """How a ``frame_width`` × ``frame_height`` frame sits in the square ``input_size`` input."""

    input_size: int
    frame_width: int
    frame_height: int

    @property
    def scale(self) -> float:
        return min(self.input_size / self.frame_height, self.input_size / self.frame_width)

    @property
    def resized_wh(self) -> tuple[int, int]:
        return (int(round(self.frame_width * self.scale)), int(round(self.frame_height * self.scale)))

    @property
    def pad_left_top(self) -> tuple[int, int]:
        # ultralytics rounds (pad / 2 ∓ 0.1) so an odd padding puts the extra pixel right/bottom.
        width, height = self.resized_wh
        return (int(round((self.input_size - width) / 2 - 0.1)),
                int(round((self.input_size - height) / 2 - 0.1)))

    def to_frame(self, boxes_xyxy_input: np.ndarray) -> np.ndarray:
        """Boxes (N×4) in network-input pixels → the same boxes in frame pixels (unclipped)."""
        boxes = np.array(boxes_xyxy_input, dtype=float).reshape(-1, 4)
        left, top = self.pad_left_top
        boxes[:, [0, 2]] -= left
        boxes[:, [1, 3]] -= top
        return boxes / self.scale


def letterbox(rgb: np.ndarray, input_size: int) -> tuple[np.ndarray, LetterboxGeometry]:
    """The square ``input_size`` image the network sees, and the geometry to undo it."""
    height, width = rgb.shape[:2]
    geometry = LetterboxGeometry(input_size, width, height)
    resized_wh = geometry.resized_wh
    image = rgb
    if (width, height) != resized_wh:
        image = cv2.resize(rgb, resized_wh, interpolation=cv2.INTER_LINEAR)
    left, top = geometry.pad_left_top
    right = input_size - resized_wh[0] - left
    bottom = input_size - resized_wh[1] - top
    image = cv2.copyMakeBorder(image, top, bottom, left, right, cv2.BORDER_CONSTANT,
                               value=(PAD_VALUE, PAD_VALUE, PAD_VALUE))
    return image, geometry
