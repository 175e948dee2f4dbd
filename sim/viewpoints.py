"""Seeded camera poses inside a world, for training frames and renderer checks.

A viewpoint is where a vehicle could be: in a free cell of the world's occupancy grid, at a
flight altitude, with the forward camera pitched down. Most viewpoints look roughly at someone
(between ``distance_range_m`` from them), the rest look anywhere, so a detector sees people at
all ranges and image positions, and empty views too.
"""
from __future__ import annotations

import math

import numpy as np

from perception.camera import CameraMount, CameraPose, camera_pose_from_vehicle
from sim.world_model import World

_SIGHT_TRIES = 12


def random_viewpoint(rng: np.random.Generator, world: World, t_s: float = 0.0, *,
                     altitude_range_m: tuple[float, float] = (1.0, 2.2),
                     pitch_down_range_deg: tuple[float, float] = (10.0, 45.0),
                     distance_range_m: tuple[float, float] = (1.2, 9.0),
                     aim_probability: float = 0.8, clearance_m: float = 0.4) -> CameraPose:
    """A camera pose at a free spot of ``world`` at time ``t_s``."""
    grid = world.occupancy_grid(0.1, clearance_m, inflate_people_m=0.3, t_s=t_s)
    free_cells = np.argwhere(~grid.occupied)
    if not len(free_cells):
        raise ValueError(f"world {world.name!r} has no free cell for a camera")
    altitude = rng.uniform(*altitude_range_m)
    altitude = min(altitude, world.arena.ceiling_m - 0.3)
    mount = CameraMount(pitch_down_rad=math.radians(rng.uniform(*pitch_down_range_deg)))
    people = world.people
    if people and rng.random() < aim_probability:
        target = world.person_position_ned(people[int(rng.integers(len(people)))], t_s)
        centres = grid.cell_to_world(free_cells)
        distance = np.linalg.norm(centres - target[:2], axis=1)
        near = np.flatnonzero((distance >= distance_range_m[0]) & (distance <= distance_range_m[1]))
        # Prefer a spot with a clear line of sight; after a few tries take what there is.
        walls = world.occupancy_grid(0.1, 0.0, t_s=t_s) if len(near) else None
        for attempt in range(_SIGHT_TRIES if len(near) else 0):
            position = centres[int(rng.choice(near))]
            if attempt < _SIGHT_TRIES - 1 and not _clear_line(walls, position, target[:2]):
                continue
            toward = target[:2] - position
            yaw = math.atan2(toward[1], toward[0]) + rng.normal(0.0, math.radians(15.0))
            return _pose(position, altitude, yaw, mount, rng)
    position = grid.cell_to_world(free_cells[int(rng.integers(len(free_cells)))][None])[0]
    return _pose(position, altitude, rng.uniform(-math.pi, math.pi), mount, rng)


def _clear_line(grid, from_ne: np.ndarray, to_ne: np.ndarray) -> bool:
    """Whether the floor line between two points crosses no obstacle (the target's own
    body, the last 0.4 m, does not count)."""
    length = float(np.linalg.norm(to_ne - from_ne))
    if length <= 0.4:
        return True
    steps = np.linspace(0.0, (length - 0.4) / length, max(2, int(length / 0.05)))
    return bool(grid.is_free_ne(from_ne + steps[:, None] * (to_ne - from_ne)).all())


def _pose(position_ne: np.ndarray, altitude_m: float, yaw_rad: float, mount: CameraMount,
          rng: np.random.Generator) -> CameraPose:
    # A little roll and pitch, as a vehicle holding position has.
    roll, pitch = rng.normal(0.0, math.radians(2.0), 2)
    vehicle_ned = np.array([position_ne[0], position_ne[1], -altitude_m])
    return camera_pose_from_vehicle(vehicle_ned, roll, pitch, yaw_rad, mount)
