"""How start, goal and trajectory are drawn as 64×64 masks, and the model's input tensors.

The mask x0 has three channels in [0, 1]: a Gaussian blob at the start pixel, one at the goal
pixel, and the trajectory line (the paper's representation). Ours: the blob width
(σ = 1.5 px), and the line: 3 px wide with a Gaussian edge (σ = 0.7 px), drawn 4× supersampled
and area-averaged so that sub-pixel positions survive. A 3 px line leaves the thresholded
trajectory a region IoU can be measured on; a 1 px line would make IoU mostly a measure of
sub-pixel jitter.

Pixels are (u, v) with the centre of the top-left pixel at (0.5, 0.5), as in perception.camera.
"""
from __future__ import annotations

import cv2
import numpy as np

MASK_SIZE_PX = 64
BLOB_SIGMA_PX = 1.5
LINE_WIDTH_PX = 3.0
LINE_EDGE_SIGMA_PX = 0.7
_SUPERSAMPLE = 4


def gaussian_blob(uv_px: np.ndarray, size_px: int = MASK_SIZE_PX, sigma_px: float = BLOB_SIGMA_PX) -> np.ndarray:
    """A size×size float32 map with peak 1 at ``uv_px``."""
    centres = np.arange(size_px, dtype=np.float32) + 0.5
    du = (centres[None, :] - float(uv_px[0])) ** 2
    dv = (centres[:, None] - float(uv_px[1])) ** 2
    return np.exp(-(du + dv) / (2.0 * sigma_px ** 2)).astype(np.float32)


def trajectory_mask(path_px: np.ndarray, size_px: int = MASK_SIZE_PX) -> np.ndarray:
    """A size×size float32 map in [0, 1] of the polyline ``path_px`` (N×2 u, v)."""
    scale = _SUPERSAMPLE
    canvas = np.zeros((size_px * scale, size_px * scale), dtype=np.float32)
    # cv2 draws with integer coordinates at pixel centres; shift=4 keeps 1/16 px of precision.
    points = np.round((np.asarray(path_px, dtype=np.float64) * scale - 0.5) * 16).astype(np.int32)
    cv2.polylines(canvas, [points.reshape(-1, 1, 2)], False, 1.0,
                  thickness=int(round(LINE_WIDTH_PX * scale)), lineType=cv2.LINE_AA, shift=4)
    small = cv2.resize(canvas, (size_px, size_px), interpolation=cv2.INTER_AREA)
    blurred = cv2.GaussianBlur(small, (0, 0), LINE_EDGE_SIGMA_PX)
    peak = float(blurred.max())
    return np.clip(blurred / peak, 0.0, 1.0) if peak > 0 else blurred


def mask_x0(start_px: np.ndarray, goal_px: np.ndarray, path_px: np.ndarray) -> np.ndarray:
    """The 3×64×64 target mask [start, goal, trajectory] in [0, 1]."""
    return np.stack([gaussian_blob(start_px), gaussian_blob(goal_px), trajectory_mask(path_px)])


def resize_rgb(rgb: np.ndarray, size_px: int = MASK_SIZE_PX) -> np.ndarray:
    """The image at the planner's resolution (area-averaged, so thin things fade, not alias)."""
    if rgb.shape[:2] == (size_px, size_px):
        return rgb
    return cv2.resize(rgb, (size_px, size_px), interpolation=cv2.INTER_AREA)


def condition_tensor(rgb_64: np.ndarray, start_px: np.ndarray, goal_px: np.ndarray) -> np.ndarray:
    """The 5×64×64 conditioning input: RGB in [-1, 1], start and goal heat maps in [0, 1]."""
    rgb = rgb_64.astype(np.float32).transpose(2, 0, 1) / 127.5 - 1.0
    return np.concatenate([rgb, gaussian_blob(start_px)[None], gaussian_blob(goal_px)[None]])


def to_diffusion(mask01: np.ndarray) -> np.ndarray:
    """[0, 1] masks → [-1, 1] diffusion space (float32)."""
    return np.asarray(mask01, dtype=np.float32) * 2.0 - 1.0


def from_diffusion(x: np.ndarray) -> np.ndarray:
    """[-1, 1] diffusion space → [0, 1] masks."""
    return (np.clip(x, -1.0, 1.0) + 1.0) / 2.0
