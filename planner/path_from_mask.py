"""From a trajectory probability map to an ordered pixel path start → goal.

The sampled trajectory channel is read as a per-pixel probability p. The path is the cheapest
8-connected chain of pixels from the start pixel to the goal pixel with cost
``step length × (−log p + LENGTH_COST)``: it follows the predicted line where there is one and
takes the shortest way across gaps. The pixel chain is then smoothed (moving average, ends fixed)
and resampled at a fixed spacing. Ours: the paper does not say how its mask becomes waypoints.
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

MIN_PROBABILITY = 1e-4
LENGTH_COST = 0.05  # per pixel; breaks ties between equally likely chains in favour of the shorter
SMOOTHING_WINDOW_PX = 5
SPACING_PX = 1.0

_OFFSETS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


def pixel_of(uv_px: np.ndarray, shape: tuple[int, int]) -> tuple[int, int]:
    """The (row, col) of the pixel containing ``uv_px``, clamped into the image."""
    col = int(np.clip(np.floor(uv_px[0]), 0, shape[1] - 1))
    row = int(np.clip(np.floor(uv_px[1]), 0, shape[0] - 1))
    return row, col


def cheapest_pixel_chain(probability: np.ndarray, start_rc: tuple[int, int],
                         goal_rc: tuple[int, int]) -> np.ndarray:
    """(row, col) pixels (N×2) of the cheapest chain under ``−log p`` from start to goal."""
    rows, cols = probability.shape
    cost = -np.log(np.clip(probability, MIN_PROBABILITY, 1.0)) + LENGTH_COST
    index = np.arange(rows * cols).reshape(rows, cols)
    sources, targets, weights = [], [], []
    for dr, dc in _OFFSETS:
        r0, r1 = max(0, -dr), rows - max(0, dr)
        c0, c1 = max(0, -dc), cols - max(0, dc)
        sources.append(index[r0:r1, c0:c1].ravel())
        targets.append(index[r0 + dr:r1 + dr, c0 + dc:c1 + dc].ravel())
        # Half the cost of each end pixel, so a chain's cost does not depend on its direction.
        edge = 0.5 * (cost[r0:r1, c0:c1] + cost[r0 + dr:r1 + dr, c0 + dc:c1 + dc])
        weights.append((edge * np.hypot(dr, dc)).ravel())
    graph = coo_matrix((np.concatenate(weights), (np.concatenate(sources), np.concatenate(targets))),
                       shape=(rows * cols, rows * cols)).tocsr()
    start, goal = index[start_rc], index[goal_rc]
    _, predecessors = dijkstra(graph, indices=start, return_predecessors=True)
    chain = [goal]
    while chain[-1] != start:
        chain.append(predecessors[chain[-1]])
    chain = np.array(chain[::-1])
    return np.stack([chain // cols, chain % cols], axis=1)


def smooth_and_resample(path_px: np.ndarray, window: int = SMOOTHING_WINDOW_PX,
                        spacing_px: float = SPACING_PX) -> np.ndarray:
    """A moving-average-smoothed copy of ``path_px`` (N×2), ends kept, at ``spacing_px`` spacing."""
    path_px = np.asarray(path_px, dtype=float)
    if len(path_px) < 3:
        return path_px
    smoothed = uniform_filter1d(path_px, size=min(window, len(path_px)), axis=0, mode="nearest")
    smoothed[0], smoothed[-1] = path_px[0], path_px[-1]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(smoothed, axis=0), axis=1))])
    samples = np.linspace(0.0, arc[-1], max(2, int(np.ceil(arc[-1] / spacing_px)) + 1))
    return np.stack([np.interp(samples, arc, smoothed[:, 0]), np.interp(samples, arc, smoothed[:, 1])], axis=1)


def path_from_mask(trajectory_probability: np.ndarray, start_px: np.ndarray, goal_px: np.ndarray) -> np.ndarray:
    """The ordered pixel path (N×2 u, v) from ``start_px`` to ``goal_px`` along the mask."""
    shape = trajectory_probability.shape
    chain_rc = cheapest_pixel_chain(trajectory_probability, pixel_of(start_px, shape), pixel_of(goal_px, shape))
    chain_uv = chain_rc[:, ::-1].astype(float) + 0.5
    chain_uv[0], chain_uv[-1] = start_px, goal_px
    return smooth_and_resample(chain_uv)
