"""How far the position estimate has drifted, read off what the camera sees.

A drifting estimate carries everything the camera sees with it: a shed seen at (7.5, -5.0) early
in the flight is seen at (8.3, -4.6) when the estimate has walked 0.9 m. So the drift shows as
the shift that lays a frame's standing points back onto the ones seen before, and a correlative
scan match finds it (Olson, *Real-time correlative scan matching*, ICRA 2009): every shift in a
window round the expected one is scored by how well the frame's points fall on a likelihood field
of the reference points, and the best is the measurement. Its uncertainty comes from the spread
of the shifts that score nearly as well: a frame that sees one long wall pins the shift across
the wall and leaves it loose along it.

:class:`ReferenceMap` holds the reference: the cells seen standing (anything above the floor) in
frames taken while the world frame was known well, so it is a survey the drift has not smeared.
Matching and inserting are pure numpy and run on the perception worker, off the tick.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt

FIELD_SIGMA_M = 0.1          # the likelihood field's width: the map's resolution
MIN_MATCHED_POINTS = 40      # fewer points on the reference than this say nothing
MIN_SCORE = 0.5              # the best shift puts at least this mean likelihood on the points
NEAR_BEST = 0.05             # shifts scoring within about this fraction of the best spread the estimate
RIDGE_SHARE = 0.25           # a spread this share of the window along a direction: unmeasured there
UNMEASURED_VARIANCE_M2 = 100.0
MAX_POINTS = 600             # a frame's points are thinned to this many (evenly)
SURVEYED_M = 0.2             # a cell this near a surveyed one is surveyed already
SURVEYED_FIELD = math.exp(-0.5 * (SURVEYED_M / FIELD_SIGMA_M) ** 2)
SEEN_TWICE = 2               # a cell is reference once this many frames saw it standing


@dataclass(frozen=True)
class ShiftFix:
    """One frame's measurement: its points lie ``shift_ne`` off the reference (m, world frame)."""

    shift_ne: np.ndarray          # add nothing, subtract this from the frame's points to align them
    covariance_ne: np.ndarray     # 2×2, m²
    score: float                  # mean likelihood of the points at the best shift (0..1)
    matched_points: int           # points within a cell of a reference cell at the best shift


class ReferenceMap:
    """Cells seen standing in frames whose pose the world frame vouched for."""

    def __init__(self, origin_ne: np.ndarray, resolution_m: float, shape: tuple[int, int]) -> None:
        self.origin_ne = np.asarray(origin_ne, dtype=float)
        self.resolution_m = float(resolution_m)
        self.shape = shape
        self._counts = np.zeros(shape, dtype=np.uint16)
        self._field: np.ndarray | None = None     # the likelihood field, rebuilt after an insert

    @property
    def cells(self) -> int:
        """How many cells the reference holds."""
        return int(np.count_nonzero(self._counts >= SEEN_TWICE))

    def insert(self, cells_rc: np.ndarray) -> None:
        """Add a frame's standing cells (unique row, column pairs inside the grid) where the
        survey has nothing yet within ``SURVEYED_M``: what is surveyed stays where it was first
        laid, so a frame laid a little wrong extends the survey, never drags it along (else
        the survey would follow the frame, and the frame the survey, wherever an error led)."""
        if len(cells_rc) and self.cells:
            cells_rc = cells_rc[self.field()[cells_rc[:, 0], cells_rc[:, 1]] < SURVEYED_FIELD]
        if len(cells_rc):
            counts = self._counts
            np.add.at(counts, (cells_rc[:, 0], cells_rc[:, 1]), 1)
            np.minimum(counts, 1000, out=counts)
            self._field = None

    def field(self) -> np.ndarray:
        """exp(-d² / 2σ²), d the distance to the nearest reference cell: 1 on one, 0 far off."""
        if self._field is None:
            reference = self._counts >= SEEN_TWICE
            if not reference.any():
                self._field = np.zeros(self.shape, dtype=np.float32)
            else:
                distance_m = distance_transform_edt(~reference) * self.resolution_m
                self._field = np.exp(-0.5 * (distance_m / FIELD_SIGMA_M) ** 2).astype(np.float32)
        return self._field

    def cells_of(self, points_ne: np.ndarray) -> np.ndarray:
        """The unique grid cells (row, column) of ``points_ne`` that fall inside the grid."""
        cells = np.floor((np.asarray(points_ne, dtype=float).reshape(-1, 2) - self.origin_ne)
                         / self.resolution_m).astype(np.int64)
        inside = (cells[:, 0] >= 0) & (cells[:, 0] < self.shape[0]) & (cells[:, 1] >= 0) & (cells[:, 1] < self.shape[1])
        return np.unique(cells[inside], axis=0)

    def match(self, cells_rc: np.ndarray, window_m: float) -> ShiftFix | None:
        """The shift within ±``window_m`` that best lays ``cells_rc`` on the reference; None when
        too few cells fall on it, the fit is poor, or the best shift sits on the window's edge
        (the true one may lie beyond it)."""
        if len(cells_rc) < MIN_MATCHED_POINTS or self.cells < MIN_MATCHED_POINTS:
            return None
        if len(cells_rc) > MAX_POINTS:   # evenly thinned, so the result does not depend on chance
            cells_rc = cells_rc[np.linspace(0, len(cells_rc) - 1, MAX_POINTS).astype(int)]
        field = self.field()
        reach = max(1, int(math.ceil(window_m / self.resolution_m)))
        offsets = np.arange(-reach, reach + 1)
        # scores[i, j]: the mean field under the points moved by -(offsets[i], offsets[j]) cells
        rows = cells_rc[:, 0][None, :] - offsets[:, None]          # (S, M)
        cols = cells_rc[:, 1][None, :] - offsets[:, None]
        rows_ok = (rows >= 0) & (rows < self.shape[0])
        cols_ok = (cols >= 0) & (cols < self.shape[1])
        values = field[np.clip(rows, 0, self.shape[0] - 1)[:, None, :], np.clip(cols, 0, self.shape[1] - 1)[None, :, :]]
        values = np.where(rows_ok[:, None, :] & cols_ok[None, :, :], values, 0.0)
        scores = values.mean(axis=2)
        best = np.unravel_index(int(np.argmax(scores)), scores.shape)
        best_score = float(scores[best])
        matched = int(np.count_nonzero(values[best[0], best[1]] > math.exp(-0.5)))
        if best_score < MIN_SCORE or matched < MIN_MATCHED_POINTS or reach in (abs(offsets[best[0]]), abs(offsets[best[1]])):
            return None
        # the spread of the shifts that score nearly as well, weighted softly
        weights = np.exp((scores - best_score) / (NEAR_BEST * best_score))
        grid_n, grid_e = np.meshgrid(offsets * self.resolution_m, offsets * self.resolution_m, indexing="ij")
        total = float(weights.sum())
        mean_n, mean_e = float((weights * grid_n).sum() / total), float((weights * grid_e).sum() / total)
        dn, de = grid_n - mean_n, grid_e - mean_e
        covariance = np.array([[(weights * dn * dn).sum(), (weights * dn * de).sum()],
                               [(weights * dn * de).sum(), (weights * de * de).sum()]]) / total
        covariance += np.eye(2) * (self.resolution_m ** 2 / 4.0)   # the grid's own quantisation
        # A direction the shifts spread along across much of the window (a wall seen alone) is
        # not measured at all: the window cuts the spread short, and the same wall in the next
        # frame would repeat the same error as if it were news.
        values, vectors = np.linalg.eigh(covariance)
        window_cells_m = reach * self.resolution_m
        values = np.where(np.sqrt(values) > RIDGE_SHARE * window_cells_m, UNMEASURED_VARIANCE_M2, values)
        covariance = (vectors * values) @ vectors.T
        # the measurement is the distribution's mean, not its peak: along a wall every shift
        # scores the same and the peak is wherever ties fall, the mean where the evidence is
        shift = np.array([mean_n, mean_e])
        return ShiftFix(shift_ne=shift, covariance_ne=covariance, score=best_score, matched_points=matched)
