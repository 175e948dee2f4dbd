"""A 3-D polyline measured by arc length: where a point at distance ``s`` is, and how far along
the path a nearby point lies."""
from __future__ import annotations

import numpy as np

_SAME_POINT_M = 1e-6


class Polyline:
    """An ordered N×3 path (local NED metres); repeated points are dropped."""

    def __init__(self, points_ned: np.ndarray) -> None:
        points = np.asarray(points_ned, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
            raise ValueError(f"a path needs an N×3 array of NED points, got shape {points.shape}")
        if not np.all(np.isfinite(points)):
            raise ValueError("a path's points must be finite")
        keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > _SAME_POINT_M])
        self.points_ned = points[keep]
        self._segment_m = np.linalg.norm(np.diff(self.points_ned, axis=0), axis=1)
        self._start_s = np.concatenate([[0.0], np.cumsum(self._segment_m)])
        self.length_m = float(self._start_s[-1])

    @property
    def end_ned(self) -> np.ndarray:
        return self.points_ned[-1]

    def _segment_index(self, s: float) -> int:
        return int(np.clip(np.searchsorted(self._start_s, s, side="right") - 1, 0, max(0, len(self._segment_m) - 1)))

    def point_at(self, s: float) -> np.ndarray:
        """The point ``s`` metres along the path (clamped to its ends)."""
        if not len(self._segment_m):
            return self.points_ned[0].copy()
        s = float(np.clip(s, 0.0, self.length_m))
        i = self._segment_index(s)
        fraction = (s - self._start_s[i]) / self._segment_m[i]
        return self.points_ned[i] + fraction * (self.points_ned[i + 1] - self.points_ned[i])

    def direction_at(self, s: float) -> np.ndarray:
        """Unit direction of travel at ``s`` (zero for a single-point path)."""
        if not len(self._segment_m):
            return np.zeros(3)
        i = self._segment_index(min(max(s, 0.0), self.length_m))
        return (self.points_ned[i + 1] - self.points_ned[i]) / self._segment_m[i]

    def project(self, point_ned: np.ndarray, s_min: float = 0.0, s_max: float | None = None) -> float:
        """Arc length of the path point closest to ``point_ned`` among those in [s_min, s_max].

        The window keeps a path that doubles back from snapping the vehicle to the wrong leg.
        """
        if not len(self._segment_m):
            return 0.0
        s_max = self.length_m if s_max is None else min(s_max, self.length_m)
        s_min = max(0.0, min(s_min, s_max))
        best_s, best_d = s_min, np.inf
        for i in range(self._segment_index(s_min), self._segment_index(s_max) + 1):
            a, b = self.points_ned[i], self.points_ned[i + 1]
            t = float(np.dot(point_ned - a, b - a)) / (self._segment_m[i] ** 2)
            s = float(np.clip(self._start_s[i] + t * self._segment_m[i], s_min, s_max))
            distance = float(np.linalg.norm(self.point_at(s) - point_ned))
            if distance < best_d:
                best_s, best_d = s, distance
        return best_s
