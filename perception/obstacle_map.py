"""What stands in the way at the flight altitude, remembered in the world frame from depth frames.

The camera sees ahead; the vehicle must also remember what it saw a moment ago, beside it now,
and what it saw on the way out when it flies back. :class:`ObstacleMap` is a floor grid in local
NED (north, east) holding, per cell, the log-odds that something stands there at the height the
vehicle flies (``altitude_m ± band_m``): every depth point inside that band counts for its cell,
and every cell a ray crossed inside the band before its hit counts against it (the ray saw
through it). Evidence fades with ``half_life_s``: the estimate drifts, people walk, and what
has not been looked at for a while is not known any more, only suspected.

Three layers more: the highest point seen in each cell (a person-sized thing is told from a
pillar or a shelf by its top), what stands on the floor below the band (low boxes, a mound: the
vehicle flies over them but must not land on them), and where the floor itself was seen (where it
may land).

Work is split so that a lockstep dry run stays reproducible and the executive's tick stays
short: :meth:`ObstacleMap.observe` turns a frame into a :class:`MapUpdate` (the heavy part, on
the perception worker, touching no state), :meth:`ObstacleMap.apply` folds one in (cheap, on
the tick), and :meth:`ObstacleMap.snapshot` copies the grid for a planner on another thread.
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

from perception.camera import CameraIntrinsics, CameraPose

FLOOR_TOLERANCE_M = 0.15      # depth points this close to the floor are the floor


@dataclass(frozen=True)
class MapConfig:
    """How the map reads depth and weighs evidence (ours; see the module docstring).

    band_m: the half-height of the band round the flight altitude whose points block: the
        body's radius, the vertical clearance the invariants ask (0.05 m) and room for the
        altitude controller's error.
    hit / miss: log-odds one depth point adds to its cell, one ray through a cell takes off.
    occupied: log-odds above which a cell is taken as standing (a single hit is enough).
    """

    resolution_m: float = 0.1
    band_m: float = 0.45
    hit: float = 1.2
    miss: float = 0.35
    occupied: float = 0.5
    max_log_odds: float = 4.0
    min_log_odds: float = -2.0
    half_life_s: float = 20.0
    hit_stride_px: int = 2        # every this many pixels for hits (a thin pole is a few pixels wide)
    ray_stride_px: int = 4        # and for the rays that clear cells
    max_range_m: float = 12.0     # depth beyond this is too sparse to say much


@dataclass(frozen=True)
class MapUpdate:
    """What one frame says, as flat cell indices into the map (computed off the tick)."""

    time_s: float
    hit_cells: np.ndarray          # flat indices, one per depth point in the band
    free_cells: np.ndarray         # flat indices, one per ray sample in the band short of its hit
    top_cells: np.ndarray          # flat indices of standing points below the ceiling limit ...
    top_m: np.ndarray              # ... and their heights
    low_cells: np.ndarray          # flat indices of standing points under the band
    floor_cells: np.ndarray        # flat indices of points on the floor
    band_ne: np.ndarray            # M×2: the frame's points in the band (the forward guard reads them)
    camera_ne: np.ndarray          # where the frame was taken from


@dataclass(frozen=True)
class MapSnapshot:
    """A copy of the map at one time: what a planner on another thread reads."""

    time_s: float
    origin_ne: np.ndarray
    resolution_m: float
    log_odds: np.ndarray
    top_m: np.ndarray
    low: np.ndarray
    floor: np.ndarray
    seen_s: np.ndarray           # when each cell was last seen standing (-inf: never)
    occupied_log_odds: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.log_odds.shape

    @property
    def occupied(self) -> np.ndarray:
        return self.log_odds > self.occupied_log_odds

    def age_s(self) -> np.ndarray:
        """How long ago each cell was last seen standing (inf where never)."""
        return self.time_s - self.seen_s

    @property
    def known(self) -> np.ndarray:
        """Cells with evidence either way (seen standing, or seen through)."""
        return np.abs(self.log_odds) > 0.2

    def landing_spot(self, position_ne: np.ndarray, radius_m: float, search_m: float = 2.0) -> np.ndarray | None:
        """The nearest place within ``search_m`` to set down a body of ``radius_m``: floor seen
        there, nothing standing (low or not) within the radius; None when no such place is known."""
        reach = int(np.ceil(search_m / self.resolution_m))
        centre = self.cells_of(position_ne)[0]
        rows, cols = self.shape
        r0, r1 = max(centre[0] - reach, 0), min(centre[0] + reach + 1, rows)
        c0, c1 = max(centre[1] - reach, 0), min(centre[1] + reach + 1, cols)
        if r0 >= r1 or c0 >= c1:
            return None
        standing = (self.low | self.occupied)[r0:r1, c0:c1]
        from scipy.ndimage import distance_transform_edt
        clear_m = distance_transform_edt(~standing) * self.resolution_m if standing.any() else \
            np.full(standing.shape, np.inf)
        ok = self.floor[r0:r1, c0:c1] & (clear_m > radius_m)
        if not ok.any():
            return None
        cells = np.argwhere(ok) + [r0, c0]
        places = self.centres_of(cells)
        return places[int(np.argmin(np.linalg.norm(places - np.asarray(position_ne, dtype=float)[:2], axis=1)))]

    def cells_of(self, points_ne: np.ndarray) -> np.ndarray:
        points_ne = np.asarray(points_ne, dtype=float).reshape(-1, 2)
        return np.floor((points_ne - self.origin_ne) / self.resolution_m).astype(np.int64)

    def centres_of(self, cells_rc: np.ndarray) -> np.ndarray:
        return self.origin_ne + (np.asarray(cells_rc, dtype=float).reshape(-1, 2) + 0.5) * self.resolution_m


class ObstacleMap:
    """The remembered obstacles round the flight altitude over a north/east rectangle."""

    def __init__(self, bounds_ne: tuple[float, float, float, float], altitude_m: float,
                 config: MapConfig = MapConfig()) -> None:
        north_min, north_max, east_min, east_max = bounds_ne
        self.config = config
        self.altitude_m = float(altitude_m)
        self.origin_ne = np.array([north_min, east_min], dtype=float)
        rows = max(1, int(math.ceil((north_max - north_min) / config.resolution_m)))
        cols = max(1, int(math.ceil((east_max - east_min) / config.resolution_m)))
        self.shape = (rows, cols)
        self._lock = threading.Lock()
        self._log_odds = np.zeros(self.shape, dtype=np.float32)
        self._top_m = np.zeros(self.shape, dtype=np.float32)
        self._low = np.zeros(self.shape, dtype=bool)
        self._floor = np.zeros(self.shape, dtype=bool)
        self._seen_s = np.full(self.shape, -np.inf)
        self._time_s: float | None = None
        self._snapshot: MapSnapshot | None = None   # the copy handed out since the last apply()
        self.latest: MapUpdate | None = None

    # --- off the tick: a frame into an update -----------------------------------------------------

    def observe(self, depth_m: np.ndarray, intrinsics: CameraIntrinsics, pose: CameraPose,
                time_s: float) -> MapUpdate:
        """What the depth image ``depth_m`` (``intrinsics`` at any size) says; pure, thread-safe."""
        config = self.config
        rows, cols = depth_m.shape
        intrinsics = intrinsics.scaled(cols, rows)
        low_m, high_m = self.altitude_m - config.band_m, self.altitude_m + config.band_m
        points_ned = _points(depth_m, intrinsics, pose, config.hit_stride_px, config.max_range_m)
        height_m = -points_ned[:, 2]
        in_band = (height_m >= low_m) & (height_m <= high_m)
        standing = height_m > FLOOR_TOLERANCE_M
        # tops of what stands, up to well over a person's height (the ceiling above says nothing)
        topped = standing & (height_m < self.altitude_m + 1.5)
        low = standing & (height_m < low_m)
        hit_cells = self._flat(points_ned[in_band, :2])
        top_cells, top_ok = self._flat_with_mask(points_ned[topped, :2])
        # the rays: where each crosses the band short of its hit (by a cell), sampled a cell apart
        camera_ned = np.asarray(pose.position_ned, dtype=float)
        ray_points = _points(depth_m, intrinsics, pose, config.ray_stride_px, config.max_range_m)
        free_cells = self._flat(_band_crossings(camera_ned, ray_points, low_m, high_m, config.resolution_m))
        # each cell once, and never one this frame also saw standing
        seen_through = np.zeros(self.shape[0] * self.shape[1], dtype=bool)
        seen_through[free_cells] = True
        seen_through[hit_cells] = False
        return MapUpdate(time_s=float(time_s), hit_cells=hit_cells, free_cells=np.flatnonzero(seen_through),
                         top_cells=top_cells, top_m=height_m[topped][top_ok].astype(np.float32),
                         low_cells=self._flat(points_ned[low, :2]),
                         floor_cells=self._flat(points_ned[~standing, :2]), band_ne=points_ned[in_band, :2].copy(),
                         camera_ne=camera_ned[:2].copy())

    # --- on the tick: fold it in ------------------------------------------------------------------

    def apply(self, update: MapUpdate) -> None:
        """Fold ``update`` in (after fading what is there for the time since the last one)."""
        config = self.config
        with self._lock:
            if self._time_s is not None and update.time_s > self._time_s:
                self._log_odds *= np.float32(0.5 ** ((update.time_s - self._time_s) / config.half_life_s))
            self._time_s = update.time_s if self._time_s is None else max(self._time_s, update.time_s)
            flat = self._log_odds.reshape(-1)
            flat[update.free_cells] -= np.float32(config.miss)
            hits, counts = np.unique(update.hit_cells, return_counts=True)
            # several points in a cell are one object seen, not several: a cap on the count
            flat[hits] += np.float32(config.hit) * np.minimum(counts, 3).astype(np.float32)
            self._seen_s.reshape(-1)[hits] = update.time_s
            np.clip(flat, config.min_log_odds, config.max_log_odds, out=flat)
            np.maximum.at(self._top_m.reshape(-1), update.top_cells, update.top_m)
            self._low.reshape(-1)[update.low_cells] = True
            self._floor.reshape(-1)[update.floor_cells] = True
            self._snapshot = None
            self.latest = update

    def snapshot(self) -> MapSnapshot:
        """The map as of the last update: one read-only copy, shared until the next apply()
        (the tick asks for it several times, and the planners on other threads hold it)."""
        with self._lock:
            if self._snapshot is None:
                arrays = [array.copy() for array in (self.origin_ne, self._log_odds, self._top_m, self._low,
                                                     self._floor, self._seen_s)]
                for array in arrays:
                    array.setflags(write=False)
                origin_ne, log_odds, top_m, low, floor, seen_s = arrays
                self._snapshot = MapSnapshot(time_s=self._time_s if self._time_s is not None else 0.0,
                                             origin_ne=origin_ne, resolution_m=self.config.resolution_m,
                                             log_odds=log_odds, top_m=top_m, low=low, floor=floor, seen_s=seen_s,
                                             occupied_log_odds=self.config.occupied)
            return self._snapshot

    # --- cells ------------------------------------------------------------------------------------

    def centres_of_flat(self, flat_cells: np.ndarray) -> np.ndarray:
        """The centres (K×2 north, east) of the distinct cells among ``flat_cells``."""
        rows, cols = np.divmod(np.unique(np.asarray(flat_cells, dtype=np.int64)), self.shape[1])
        return self.origin_ne + (np.column_stack([rows, cols]).astype(float) + 0.5) * self.config.resolution_m

    def _flat_with_mask(self, points_ne: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cells = np.floor((np.asarray(points_ne, dtype=float).reshape(-1, 2) - self.origin_ne)
                         / self.config.resolution_m).astype(np.int64)
        inside = (cells[:, 0] >= 0) & (cells[:, 0] < self.shape[0]) & (cells[:, 1] >= 0) & (cells[:, 1] < self.shape[1])
        return cells[inside, 0] * self.shape[1] + cells[inside, 1], inside

    def _flat(self, points_ne: np.ndarray) -> np.ndarray:
        return self._flat_with_mask(points_ne)[0]


def _band_crossings(camera_ned: np.ndarray, hits_ned: np.ndarray, low_m: float, high_m: float,
                    resolution_m: float) -> np.ndarray:
    """Points (K×2 north, east) a cell apart along each ray from the camera to its hit,
    where the ray is inside the band of heights [low_m, high_m] and a cell short of the hit."""
    reach = hits_ned - camera_ned
    horizontal_m = np.linalg.norm(reach[:, :2], axis=1)
    # the ray's height is linear in t along it: h(t) = h0 + t (h1 - h0), for t in [0, end]
    h0 = -float(camera_ned[2])
    dh = -reach[:, 2]
    end = np.clip(1.0 - resolution_m / np.maximum(horizontal_m, 1e-9), 0.0, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_low, t_high = (low_m - h0) / dh, (high_m - h0) / dh
    t_in = np.where(dh == 0, 0.0, np.minimum(t_low, t_high))
    t_out = np.where(dh == 0, 1.0, np.maximum(t_low, t_high))
    if not low_m <= h0 <= high_m:   # a camera outside the band: level rays never enter it
        t_out = np.where(dh == 0, -1.0, t_out)
    t0, t1 = np.clip(t_in, 0.0, end), np.clip(t_out, 0.0, end)
    counts = np.where(t1 > t0, np.ceil((t1 - t0) * horizontal_m / resolution_m).astype(int) + 1, 0)
    if not counts.sum():
        return np.zeros((0, 2))
    ray = np.repeat(np.arange(len(reach)), counts)
    # position of each sample within its ray's run: 0 .. count-1
    within = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    t = t0[ray] + (t1 - t0)[ray] * within / np.maximum(counts[ray] - 1, 1)
    return camera_ned[:2] + reach[ray, :2] * t[:, None]


def _points(depth_m: np.ndarray, intrinsics: CameraIntrinsics, pose: CameraPose, stride_px: int,
            max_range_m: float) -> np.ndarray:
    """The world points (N×3 NED) of every ``stride_px``-th pixel with a valid depth."""
    depth = depth_m[stride_px // 2::stride_px, stride_px // 2::stride_px].astype(float)
    v_px, u_px = np.mgrid[stride_px // 2:depth_m.shape[0]:stride_px, stride_px // 2:depth_m.shape[1]:stride_px]
    valid = np.isfinite(depth) & (depth > 0) & (depth < max_range_m)
    uv_px = np.column_stack([u_px[valid] + 0.5, v_px[valid] + 0.5])
    return pose.camera_to_world(intrinsics.unproject(uv_px, depth[valid]))
