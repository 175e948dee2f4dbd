"""Planner training data: first-person views of random worlds with A* ground-truth trajectories.

One sample: a forward camera at a random pose at flight altitude looking roughly towards a
person; the image at 64×64; the start pixel (the nearest floor point straight ahead in view: the
bottom centre of the image), the goal pixel (the person's feet); A* on the metric floor grid
(obstacles inflated by the vehicle's clearance, other people by the stand-off) from the start's
floor point to the person, restricted to the floor the camera sees, projected into the image as
the trajectory mask.

After the paper: 64×64 RGB conditioned masks [start, goal, trajectory], the 9,800-sample split
(8,000 train / 1,500 val / 300 test). Ours: scenes from ``sim.generate.random_world`` rendered
by ``sim.render`` (the paper used its own simulator), half of the views whose straight line is free dropped
(so detours are common, not rare), the goal at the feet (the floor point the
path ends at; the box centre is ~1 m above the floor, and its ray meets the floor metres behind
the person), and the render: ``render_width`` × ``render_height`` with the D455 intrinsics,
area-resized to 64×64 (as the paper resizes its frames; rendering smaller is the same image up to
antialiasing, see ``DatasetConfig``).

Deterministic: sample k of a split depends only on (seed, split, k), whatever the worker count,
and the first n samples of a split are the same whatever the split's size.
Stored as compressed ``.npz`` shards of ``SHARD_SIZE`` samples, keys per sample: ``rgb``
(64×64×3 uint8), ``depth_m`` (64×64, nearest-resized), ``mask`` (3×64×64 float16 in [0, 1]),
``start_px``/``goal_px`` (64×64 pixels), ``path_px``/``path_len`` (the ground truth, padded),
``astar_length_m`` (the floor length of the taut A* path), ``occupancy`` (packed
STORED_GRID_CELLS² inflated floor grid) with ``occupancy_origin_ne``, the camera pose
(``camera_position_ned``, ``camera_world_from_camera``) and the world ``family``.
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import asdict, dataclass
from multiprocessing import Pool
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from perception.camera import (CameraIntrinsics, CameraMount, CameraPose, camera_pose_from_vehicle,
                               ray_floor_intersection, world_to_pixel)
from planner.grid_path import shortest_path, path_length, shortcut
from planner.floor_grid import FloorGrid
from planner.project import collides, floor_cells_in_view
from planner.masks import MASK_SIZE_PX, mask_x0, resize_rgb

SPLITS = {"train": 8000, "val": 1500, "test": 300}
SHARD_SIZE = 500
FAMILIES = ("open_room", "cluttered_room", "corridor", "yard")
SAMPLES_PER_WORLD = 10
MAX_PATH_POINTS = 256
STORED_GRID_CELLS = 256  # the stored floor grid: 256×256 cells centred between start and goal


@dataclass(frozen=True)
class DatasetConfig:
    seed: int = 0
    render_width: int = 256
    render_height: int = 192
    grid_resolution_m: float = 0.1
    clearance_m: float = 0.3  # vehicle clearance: obstacle inflation
    standoff_m: float = 1.0  # people inflation (other than the goal person)
    altitude_range_m: tuple[float, float] = (1.5, 3.0)
    goal_distance_range_m: tuple[float, float] = (2.5, 11.0)
    yaw_jitter_rad: float = math.radians(25.0)
    min_visible_fraction: float = 0.5
    attempts_per_sample: int = 30
    keep_straight_fraction: float = 0.5


def planner_intrinsics() -> CameraIntrinsics:
    """The camera as the 64×64 planner image sees it (D455, resized from 4:3)."""
    return CameraIntrinsics.d455().scaled(MASK_SIZE_PX, MASK_SIZE_PX)


def start_pixel(intrinsics: CameraIntrinsics) -> np.ndarray:
    """The bottom centre of the image: the nearest floor point straight ahead."""
    return np.array([intrinsics.width / 2.0, intrinsics.height - 0.5])


def _floor_grid(world, config: DatasetConfig, altitude_m: float, goal_person,
                cache: dict | None) -> FloorGrid:
    """Obstacles inflated by the clearance, other people by the stand-off (the goal person kept free)."""
    # The grid depends on the altitude only through which occluders reach it.
    reaching = tuple(o.height_m > altitude_m - config.clearance_m for o in world.occluders)
    key = (goal_person.name, reaching)
    if cache is not None and key in cache:
        return cache[key]
    others = tuple(p for p in world.people if p is not goal_person)
    grid = dataclasses.replace(world, people=others).occupancy_grid(
        config.grid_resolution_m, config.clearance_m, config.standoff_m, 0.0, flight_altitude_m=altitude_m)
    floor = FloorGrid(np.asarray(grid.occupied, dtype=bool), np.asarray(grid.origin_ne, dtype=float),
                      float(grid.resolution_m))
    if cache is not None:
        cache[key] = floor
    return floor


def _crop_grid(grid: FloorGrid, centre_ne: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A STORED_GRID_CELLS² crop of ``grid`` centred at ``centre_ne``; outside the arena is blocked."""
    half = STORED_GRID_CELLS // 2
    r0, c0 = grid.cells_of(centre_ne)[0] - half
    crop = np.ones((STORED_GRID_CELLS, STORED_GRID_CELLS), dtype=bool)
    rows, cols = grid.shape
    rs, cs = max(r0, 0), max(c0, 0)
    re, ce = min(r0 + STORED_GRID_CELLS, rows), min(c0 + STORED_GRID_CELLS, cols)
    if rs < re and cs < ce:
        crop[rs - r0:re - r0, cs - c0:ce - c0] = grid.occupied[rs:re, cs:ce]
    origin = grid.origin_ne + np.array([r0, c0]) * grid.resolution_m
    return crop, origin


def try_sample(world, renderer, rng: np.random.Generator, config: DatasetConfig,
               grid_cache: dict | None = None) -> dict | None:
    """One sample of ``world`` at a random pose, or None when this pose gives no usable view.

    ``grid_cache`` (a dict kept per world) saves rebuilding the same floor grid.
    """
    people = list(world.people)
    if not people:
        return None
    person = people[rng.integers(len(people))]
    feet_ned = np.asarray(world.person_position_ned(person, 0.0), dtype=float)
    altitude_m = rng.uniform(*config.altitude_range_m)
    distance_m = rng.uniform(*config.goal_distance_range_m)
    bearing = rng.uniform(-math.pi, math.pi)
    vehicle_ned = np.array([feet_ned[0] - distance_m * math.cos(bearing),
                            feet_ned[1] - distance_m * math.sin(bearing), -altitude_m])
    grid = _floor_grid(world, config, altitude_m, person, grid_cache)
    if grid.blocked_at(vehicle_ned[:2])[0]:
        return None
    yaw = bearing + rng.uniform(-config.yaw_jitter_rad, config.yaw_jitter_rad)
    pose = camera_pose_from_vehicle(vehicle_ned, 0.0, 0.0, yaw, CameraMount())
    intr64 = planner_intrinsics()
    start_64 = start_pixel(intr64)
    start_ned = ray_floor_intersection(start_64[None], intr64, pose)[0]
    goal_64 = world_to_pixel(feet_ned[None], intr64, pose)[0][0]
    if not np.isfinite(start_ned).all() or not (1.0 <= goal_64[0] <= 63.0 and 1.0 <= goal_64[1] <= 63.0):
        return None
    allowed = floor_cells_in_view(grid, intr64, pose)
    start_rc, goal_rc = grid.cells_of(start_ned[:2])[0], grid.cells_of(feet_ned[:2])[0]
    if not (grid.inside(start_rc)[0] and grid.inside(goal_rc)[0]):
        return None
    allowed[tuple(start_rc)] = allowed[tuple(goal_rc)] = True
    cells = shortest_path(grid.occupied, tuple(start_rc), tuple(goal_rc), allowed=allowed)
    if cells is None:
        return None
    path_ne = _taut_path_ne(grid, allowed, cells, start_ned[:2], feet_ned[:2])
    if path_ne is None:
        return None
    if len(path_ne) == 2 and rng.random() > config.keep_straight_fraction:
        return None  # the straight line is free: keep only some of these, they teach little
    frame = renderer.render(pose, 0.0)
    seen = [b for b in frame.people if b.name == person.name]
    if not seen or seen[0].visible_fraction < config.min_visible_fraction:
        return None
    start_depth = frame.depth_m[-1, frame.depth_m.shape[1] // 2]
    floor_depth = pose.world_to_camera(start_ned[None])[0, 2]
    if not (np.isfinite(start_depth) and abs(start_depth - floor_depth) < 0.1 * floor_depth):
        return None  # something stands on the start point
    path_64 = world_to_pixel(np.column_stack([path_ne, np.zeros(len(path_ne))]), intr64, pose)[0]
    path_64[0], path_64[-1] = start_64, goal_64
    path_64 = _thin(path_64, MAX_PATH_POINTS)
    occupancy, origin_ne = _crop_grid(grid, (start_ned[:2] + feet_ned[:2]) / 2.0)
    return {
        "rgb": resize_rgb(frame.rgb),
        "depth_m": cv2.resize(frame.depth_m.astype(np.float32), (MASK_SIZE_PX, MASK_SIZE_PX),
                              interpolation=cv2.INTER_NEAREST),
        "mask": mask_x0(start_64, goal_64, path_64).astype(np.float16),
        "start_px": start_64.astype(np.float32), "goal_px": goal_64.astype(np.float32),
        "path_px": np.pad(path_64, ((0, MAX_PATH_POINTS - len(path_64)), (0, 0))).astype(np.float32),
        "path_len": np.int32(len(path_64)),
        "astar_length_m": np.float32(path_length(path_ne)),
        "occupancy": np.packbits(occupancy), "occupancy_origin_ne": origin_ne.astype(np.float64),
        "camera_position_ned": np.asarray(pose.position_ned, dtype=np.float64),
        "camera_world_from_camera": pose.world_from_camera.astype(np.float64),
    }


def _taut_path_ne(grid: FloorGrid, allowed: np.ndarray, cells: np.ndarray, start_ne: np.ndarray,
                  goal_ne: np.ndarray) -> np.ndarray | None:
    """The A* path shortcut to a taut one, from the exact start to the exact goal, if collision-free.

    The ends move from their cells' centres to the exact points; the check that follows is the
    evaluation's own, so every stored ground truth passes it.
    """
    for candidate in (shortcut(grid.occupied | ~allowed, cells), cells):
        path_ne = grid.centres_of(candidate)
        path_ne[0], path_ne[-1] = start_ne, goal_ne
        if not collides(path_ne, grid):
            return path_ne
    return None


def _thin(path: np.ndarray, max_points: int) -> np.ndarray:
    if len(path) <= max_points:
        return path
    keep = np.unique(np.linspace(0, len(path) - 1, max_points).round().astype(int))
    return path[keep]


def _world_samples(args: tuple[DatasetConfig, str, int]) -> list[dict]:
    """Up to SAMPLES_PER_WORLD samples of the world number ``world_index`` of ``split``."""
    from sim.generate import random_world
    from sim.render import Renderer

    config, split, world_index = args
    split_seed = list(SPLITS).index(split)
    rng = np.random.default_rng([config.seed, split_seed, world_index])
    try:
        world = random_world(rng, FAMILIES[world_index % len(FAMILIES)])
    except RuntimeError:
        return []  # the generator found no room for this layout: the next world will do
    intrinsics = CameraIntrinsics.d455().scaled(config.render_width, config.render_height)
    renderer = Renderer(world, intrinsics=intrinsics, seed=int(rng.integers(2**31)))
    samples, grid_cache = [], {}
    for _ in range(SAMPLES_PER_WORLD * config.attempts_per_sample):
        sample = try_sample(world, renderer, rng, config, grid_cache)
        if sample is not None:
            sample["family"] = np.int8(world_index % len(FAMILIES))
            samples.append(sample)
            if len(samples) == SAMPLES_PER_WORLD:
                break
    return samples


def generate_split(out_dir: Path, split: str, count: int, config: DatasetConfig, workers: int = 1) -> int:
    """Write ``count`` samples of ``split`` as shards ``{split}-NNNN.npz`` under ``out_dir``.

    Worlds are drawn in rounds of a finite number each (so the pool never queues without bound)
    and their samples taken in world order, so the result does not depend on ``workers``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in out_dir.glob(f"{split}-*.npz"):
        stale.unlink()
    pending: list[dict] = []
    written = shard = next_world = 0
    pool = Pool(workers) if workers > 1 else None
    try:
        with tqdm(total=count, desc=f"dataset {split}", unit="sample") as bar:
            while written + len(pending) < count:
                remaining = count - written - len(pending)
                worlds = range(next_world, next_world + remaining // SAMPLES_PER_WORLD + workers)
                next_world = worlds.stop
                jobs = [(config, split, index) for index in worlds]
                for samples in (pool.imap(_world_samples, jobs) if pool else map(_world_samples, jobs)):
                    taken = samples[:count - written - len(pending)]
                    pending.extend(taken)
                    bar.update(len(taken))
                    while len(pending) >= SHARD_SIZE or (pending and written + len(pending) == count):
                        chunk, pending = pending[:SHARD_SIZE], pending[SHARD_SIZE:]
                        _write_shard(out_dir / f"{split}-{shard:04d}.npz", chunk)
                        written += len(chunk)
                        shard += 1
    finally:
        if pool is not None:
            pool.terminate()
    (out_dir / "dataset.json").write_text(json.dumps({"config": asdict(config), "splits": _counts(out_dir)},
                                                     indent=2) + "\n")
    return written


def _write_shard(path: Path, samples: list[dict]) -> None:
    arrays = {key: np.stack([s[key] for s in samples]) for key in samples[0]}
    np.savez_compressed(path, **arrays)


def _counts(out_dir: Path) -> dict[str, int]:
    counts: dict[str, int] = {}
    for path in sorted(out_dir.glob("*-*.npz")):
        split = path.name.split("-")[0]
        with np.load(path) as shard:
            counts[split] = counts.get(split, 0) + len(shard["start_px"])
    return counts


def load_split(data_dir: Path, split: str, limit: int | None = None) -> dict[str, np.ndarray]:
    """All samples of ``split`` (or the first ``limit``) as arrays keyed like the shards."""
    from common.errors import InputError

    paths = sorted(Path(data_dir).glob(f"{split}-*.npz"))
    if not paths:
        raise InputError(f"no {split} shards ({split}-NNNN.npz)", file=data_dir)
    parts: dict[str, list[np.ndarray]] = {}
    total = 0
    for path in paths:
        with np.load(path) as shard:
            for key in shard.files:
                parts.setdefault(key, []).append(shard[key])
            total += len(shard["start_px"])
        if limit is not None and total >= limit:
            break
    return {key: np.concatenate(value)[:limit] for key, value in parts.items()}


def occupancy_grid_of(samples: dict[str, np.ndarray], index: int, resolution_m: float = 0.1) -> FloorGrid:
    """The stored inflated floor grid of sample ``index``."""
    cells = STORED_GRID_CELLS * STORED_GRID_CELLS
    occupied = np.unpackbits(samples["occupancy"][index])[:cells].reshape(STORED_GRID_CELLS, STORED_GRID_CELLS)
    return FloorGrid(occupied.astype(bool), samples["occupancy_origin_ne"][index], resolution_m)


def camera_pose_of(samples: dict[str, np.ndarray], index: int) -> CameraPose:
    return CameraPose(samples["camera_position_ned"][index], samples["camera_world_from_camera"][index])
