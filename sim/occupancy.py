"""A metric occupancy grid of the floor, for planning at one flight altitude.

Cell ``[i, j]`` covers north ``origin_ne[0] + i*res .. + (i+1)*res`` and east
``origin_ne[1] + j*res .. + (j+1)*res``; the grid spans the arena exactly (rows = north,
columns = east). A cell is occupied when its centre lies within the inflation distance of:

- an obstacle's footprint (every obstacle, whatever its height: a vehicle never crosses one);
- the arena's walls;
- an occluder whose top reaches above ``flight_altitude_m - inflate_obstacles_m``. Lower
  occluders (a hedge or a mound below the flight altitude, with the clearance to spare) are
  free: they hide people from the camera but the vehicle flies over them;
- a person's body footprint (a disc of ``PERSON_RADIUS_M``, swept feet to head for someone
  lying) grown by ``inflate_people_m``, with each person where they are at ``t_s``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from sim.world_model import World


@dataclass(frozen=True)
class OccupancyGrid:
    """Boolean floor grid ``occupied`` (rows north, columns east) with its origin and cell size."""

    occupied: np.ndarray
    origin_ne: np.ndarray
    resolution_m: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape

    def world_to_cell(self, points_ne: np.ndarray) -> np.ndarray:
        """Integer cells (N×2: row, column) holding each (north, east) point (N×2); may be outside."""
        points_ne = np.asarray(points_ne, dtype=float).reshape(-1, 2)
        return np.floor((points_ne - self.origin_ne) / self.resolution_m).astype(int)

    def cell_to_world(self, cells: np.ndarray) -> np.ndarray:
        """(north, east) of the centres of cells (N×2: row, column)."""
        cells = np.asarray(cells, dtype=float).reshape(-1, 2)
        return self.origin_ne + (cells + 0.5) * self.resolution_m

    def contains_cell(self, cells: np.ndarray) -> np.ndarray:
        cells = np.asarray(cells).reshape(-1, 2)
        rows, cols = self.occupied.shape
        return (cells[:, 0] >= 0) & (cells[:, 0] < rows) & (cells[:, 1] >= 0) & (cells[:, 1] < cols)

    def is_free_ne(self, points_ne: np.ndarray) -> np.ndarray:
        """Whether each (north, east) point is inside the grid and in a free cell."""
        cells = self.world_to_cell(points_ne)
        inside = self.contains_cell(cells)
        free = np.zeros(len(cells), dtype=bool)
        free[inside] = ~self.occupied[cells[inside, 0], cells[inside, 1]]
        return free


def build_occupancy_grid(world: "World", resolution_m: float, inflate_obstacles_m: float,
                         inflate_people_m: float = 0.0, t_s: float = 0.0,
                         flight_altitude_m: float = 1.5) -> OccupancyGrid:
    """Rasterise ``world`` onto a floor grid (see the module docstring for what blocks a cell)."""
    if resolution_m <= 0.0:
        raise ValueError("resolution_m must be positive")
    if inflate_obstacles_m < 0.0 or inflate_people_m < 0.0:
        raise ValueError("inflation distances must not be negative")
    arena = world.arena
    size_n, size_e = arena.size_ne_m
    rows = max(1, int(np.ceil(size_n / resolution_m - 1e-9)))
    cols = max(1, int(np.ceil(size_e / resolution_m - 1e-9)))
    origin_ne = np.array([arena.north_min, arena.east_min])
    north = origin_ne[0] + (np.arange(rows) + 0.5) * resolution_m
    east = origin_ne[1] + (np.arange(cols) + 0.5) * resolution_m
    centres_ne = np.stack(np.meshgrid(north, east, indexing="ij"), axis=-1)

    wall_distance = np.minimum.reduce([
        centres_ne[..., 0] - arena.north_min, arena.north_max - centres_ne[..., 0],
        centres_ne[..., 1] - arena.east_min, arena.east_max - centres_ne[..., 1]])
    occupied = wall_distance <= inflate_obstacles_m

    blocking = list(world.obstacles)
    blocking += [occ for occ in world.occluders
                 if occ.height_m > flight_altitude_m - inflate_obstacles_m]
    for shape in blocking:
        occupied |= shape.footprint_distance_m(centres_ne) <= inflate_obstacles_m
    for person in world.people:
        occupied |= person.footprint_distance_m(centres_ne, t_s) <= inflate_people_m
    return OccupancyGrid(occupied, origin_ne, float(resolution_m))
