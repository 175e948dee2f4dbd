"""A metric floor grid for the planner: which (north, east) cells are blocked.

Row i, column j covers north ``origin_ne[0] + i·res .. + (i+1)·res`` and east
``origin_ne[1] + j·res ..``. The planner keeps its own small type (rather than the simulator's)
because datasets store the grid as plain arrays and the fallback builds one from a depth image.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt


@dataclass(frozen=True)
class FloorGrid:
    occupied: np.ndarray  # rows × cols bool, True = blocked
    origin_ne: np.ndarray  # (north, east) of the corner of cell (0, 0), metres
    resolution_m: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape

    def cells_of(self, points_ne: np.ndarray) -> np.ndarray:
        """(row, col) of the cells containing ``points_ne`` (N×2); may be outside the grid."""
        points_ne = np.asarray(points_ne, dtype=float).reshape(-1, 2)
        return np.floor((points_ne - self.origin_ne) / self.resolution_m).astype(np.int64)

    def centres_of(self, cells_rc: np.ndarray) -> np.ndarray:
        """(north, east) of the centres of cells (N×2)."""
        return self.origin_ne + (np.asarray(cells_rc, dtype=float).reshape(-1, 2) + 0.5) * self.resolution_m

    def inside(self, cells_rc: np.ndarray) -> np.ndarray:
        cells_rc = np.asarray(cells_rc).reshape(-1, 2)
        return ((cells_rc >= 0) & (cells_rc < np.array(self.shape))).all(axis=1)

    def blocked_at(self, points_ne: np.ndarray) -> np.ndarray:
        """True for points on a blocked cell or off the grid (N,)."""
        cells = self.cells_of(points_ne)
        inside = self.inside(cells)
        blocked = np.ones(len(cells), dtype=bool)
        blocked[inside] = self.occupied[cells[inside, 0], cells[inside, 1]]
        return blocked

    def with_occupied(self, occupied: np.ndarray) -> "FloorGrid":
        return FloorGrid(np.asarray(occupied, dtype=bool), self.origin_ne, self.resolution_m)


def disk_footprint(radius_m: float, resolution_m: float) -> np.ndarray:
    """A boolean disk of cells for inflating by ``radius_m``."""
    radius_cells = int(np.ceil(radius_m / resolution_m))
    offsets = np.arange(-radius_cells, radius_cells + 1) * resolution_m
    return offsets[:, None] ** 2 + offsets[None, :] ** 2 <= radius_m ** 2 + 1e-9


def inflate(occupied: np.ndarray, radius_m: float, resolution_m: float) -> np.ndarray:
    """``occupied`` grown by ``radius_m`` in every direction: the cells whose centre lies within
    ``radius_m`` of an occupied cell's centre (the same cells as a dilation by ``disk_footprint``;
    a distance transform costs the same whatever the radius)."""
    occupied = np.asarray(occupied, dtype=bool)
    if radius_m <= 0 or not occupied.any():
        return occupied.copy()
    return distance_transform_edt(~occupied) * resolution_m <= radius_m + 1e-9
