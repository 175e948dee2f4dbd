"""True distances from a point in the air to everything in a world it could touch.

The built-in SITL uses this to crash a vehicle whose body touches something, and the dry run
to score the closest approach to obstacles beside the closest approach to people. Distances
are three-dimensional and exact for the solids the world is made of:

- boxes and cylinders stand on the floor up to their height;
- indoors the arena's walls rise to the ceiling and the ceiling closes it; outdoors the
  boundary is a fence ``FENCE_HEIGHT_M`` high (what the renderer draws) with the sky above;
- occluders are the renderer's shapes: a bush is an ellipsoid sunk a quarter into the floor, a
  hill the upper half of one; a vehicle flies over a low hedge and clear of a tall one;
- a standing person is a cylinder of ``PERSON_RADIUS_M`` up to their height, a lying one the
  disc swept feet to head, ``LYING_BODY_HEIGHT_M`` thick.

A negative distance is a depth of penetration.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.world_model import BoxObstacle, CylinderObstacle, World

FENCE_HEIGHT_M = 1.8            # an outdoor arena's boundary (sim.render draws it this high)
LYING_BODY_HEIGHT_M = 0.3       # a body lying on its back, chest up
_ELLIPSOID_ITERATIONS = 60      # bisection steps: far below a millimetre on metre-sized shapes


@dataclass(frozen=True)
class Nearest:
    """The nearest thing of a kind: how far (m, negative inside) and what it is."""

    distance_m: float
    what: str


def extruded_distance_m(horizontal_m: np.ndarray, altitude_m: float, height_m: np.ndarray) -> np.ndarray:
    """Distance from a point ``altitude_m`` above the floor to solids standing on the floor up
    to ``height_m``, whose footprints lie ``horizontal_m`` away horizontally (negative inside)."""
    horizontal_m = np.asarray(horizontal_m, dtype=float)
    above_m = altitude_m - np.asarray(height_m, dtype=float)
    outside = np.hypot(np.maximum(horizontal_m, 0.0), np.maximum(above_m, 0.0))
    inside = np.maximum(horizontal_m, above_m)      # both negative: the shallower way out
    return np.where((horizontal_m > 0) | (above_m > 0), outside, inside)


def ellipsoid_distance_m(point_local: np.ndarray, semi_m: np.ndarray) -> float:
    """Distance from a point (in the ellipsoid's own axes, centred) to the ellipsoid's surface,
    negative inside; the closest point by bisection on its Lagrange multiplier (Eberly)."""
    q = np.abs(np.asarray(point_local, dtype=float))
    s = np.asarray(semi_m, dtype=float)
    level = float(np.sum((q / s) ** 2))
    if level == 1.0:
        return 0.0
    if level < 1.0:
        # inside: the depth to the surface along the shortest axis is an upper bound that is
        # exact on the axes; enough to say "inside" with a sensible depth
        return -float(np.min(s * (1.0 - math.sqrt(level))))
    # outside: the closest point is s² q / (t + s²) with t > 0 solving sum((s q / (t + s²))²) = 1
    low, high = 0.0, float(np.max(s * q))
    for _ in range(_ELLIPSOID_ITERATIONS):
        t = 0.5 * (low + high)
        if np.sum((s * q / (t + s * s)) ** 2) > 1.0:
            low = t
        else:
            high = t
    closest = s * s * q / (0.5 * (low + high) + s * s)
    return float(np.linalg.norm(q - closest))


class WorldClearance:
    """The distances from a point to a world's obstacles, walls, ceiling, occluders and people."""

    def __init__(self, world: World) -> None:
        self.world = world
        self._names = [_obstacle_name(index, obstacle) for index, obstacle in enumerate(world.obstacles)]
        boxes = [(i, o) for i, o in enumerate(world.obstacles) if isinstance(o, BoxObstacle)]
        cylinders = [(i, o) for i, o in enumerate(world.obstacles) if isinstance(o, CylinderObstacle)]
        # the solids as arrays: one call measures them all (the SITL asks 50 times a second)
        self._box_index = np.array([i for i, _ in boxes], dtype=int)
        self._box_centre_ne = np.array([o.centre_ne for _, o in boxes], dtype=float).reshape(-1, 2)
        self._box_half_ne = np.array([o.size_m[:2] / 2.0 for _, o in boxes], dtype=float).reshape(-1, 2)
        self._box_cos_sin = np.array([(math.cos(o.yaw_rad), math.sin(o.yaw_rad)) for _, o in boxes]).reshape(-1, 2)
        self._box_height_m = np.array([o.height_m for _, o in boxes], dtype=float)
        self._cylinder_index = np.array([i for i, _ in cylinders], dtype=int)
        self._cylinder_centre_ne = np.array([o.centre_ne for _, o in cylinders], dtype=float).reshape(-1, 2)
        self._cylinder_radius_m = np.array([o.radius_m for _, o in cylinders], dtype=float)
        self._cylinder_height_m = np.array([o.height_m for _, o in cylinders], dtype=float)
        self._occluders = [_occluder_solid(occluder) for occluder in world.occluders]

    def obstacle(self, position_ned: np.ndarray) -> Nearest:
        """The nearest obstacle, wall, ceiling or occluder: what a vehicle must never touch."""
        position_ned = np.asarray(position_ned, dtype=float)
        altitude_m = -float(position_ned[2])
        nearest = self._walls(position_ned[:2], altitude_m)
        for index, distance_m in self._solid_distances(position_ned[:2], altitude_m):
            if distance_m < nearest.distance_m:
                nearest = Nearest(distance_m, self._names[index])
        for index, (centre_ned, rotation, semi_m, kind) in enumerate(self._occluders):
            offset_ned = position_ned - centre_ned
            if float(np.linalg.norm(offset_ned)) - float(semi_m.max()) >= nearest.distance_m:
                continue   # its bounding sphere is farther than what is nearest already
            local = rotation.T @ offset_ned
            if kind == "hill" and local[2] > 0:   # below a hill's base: the floor, not the hill
                local = np.array([local[0], local[1], 0.0])
            distance_m = ellipsoid_distance_m(local, semi_m)
            if distance_m < nearest.distance_m:
                nearest = Nearest(distance_m, f"{kind} {index + 1} {_at(centre_ned)}")
        return nearest

    def _solid_distances(self, point_ne: np.ndarray, altitude_m: float) -> list[tuple[int, float]]:
        """(obstacle index, distance) for every box and cylinder."""
        offset_ne = point_ne - self._box_centre_ne
        cos, sin = self._box_cos_sin[:, 0], self._box_cos_sin[:, 1]
        local_ne = np.stack([cos * offset_ne[:, 0] + sin * offset_ne[:, 1],
                             -sin * offset_ne[:, 0] + cos * offset_ne[:, 1]], axis=1)
        q = np.abs(local_ne) - self._box_half_ne
        box_m = np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1, initial=-np.inf), 0.0)
        cylinder_m = np.linalg.norm(point_ne - self._cylinder_centre_ne, axis=1) - self._cylinder_radius_m
        distances = np.concatenate([extruded_distance_m(box_m, altitude_m, self._box_height_m),
                                    extruded_distance_m(cylinder_m, altitude_m, self._cylinder_height_m)])
        return list(zip(np.concatenate([self._box_index, self._cylinder_index]).tolist(), distances.tolist()))

    def person(self, position_ned: np.ndarray, t_s: float) -> Nearest | None:
        """The nearest person's body at simulated time ``t_s`` (None in a world without people)."""
        position_ned = np.asarray(position_ned, dtype=float)
        altitude_m = -float(position_ned[2])
        nearest = None
        for person in self.world.people:
            if nearest is not None and (float(np.linalg.norm(person.position_at(t_s)[:2] - position_ned[:2]))
                                        - person.height_m >= nearest.distance_m):
                continue   # farther than the nearest already, however the body lies
            horizontal_m = float(person.footprint_distance_m(position_ned[:2], t_s))
            height_m = LYING_BODY_HEIGHT_M if person.posture == "lying" else person.height_m
            distance_m = float(extruded_distance_m(horizontal_m, altitude_m, height_m))
            if nearest is None or distance_m < nearest.distance_m:
                nearest = Nearest(distance_m, f"person {person.name}")
        return nearest

    def contact(self, position_ned: np.ndarray, t_s: float, radius_m: float) -> str | None:
        """What a body of ``radius_m`` at ``position_ned`` touches (None: nothing)."""
        touching = [nearest for nearest in (self.obstacle(position_ned), self.person(position_ned, t_s))
                    if nearest is not None and nearest.distance_m < radius_m]
        return min(touching, key=lambda nearest: nearest.distance_m).what if touching else None

    def _walls(self, point_ne: np.ndarray, altitude_m: float) -> Nearest:
        arena = self.world.arena
        north, east = float(point_ne[0]), float(point_ne[1])
        walls = [(north - arena.north_min, "south wall"), (arena.north_max - north, "north wall"),
                 (east - arena.east_min, "west wall"), (arena.east_max - east, "east wall")]
        inside_m, name = min(walls)
        if self.world.environment == "indoor":
            ceiling_m = arena.ceiling_m - altitude_m
            return Nearest(ceiling_m, "ceiling") if ceiling_m < inside_m else Nearest(inside_m, name)
        # the fence: a wall FENCE_HEIGHT_M high, seen from inside the arena
        return Nearest(float(extruded_distance_m(inside_m, altitude_m, FENCE_HEIGHT_M)), name.replace("wall", "fence"))


def _obstacle_name(index: int, obstacle: BoxObstacle | CylinderObstacle) -> str:
    kind = "box" if isinstance(obstacle, BoxObstacle) else "cylinder"
    return f"{kind} {index + 1} {_at(obstacle.centre_ne)}"


def _at(point_ne: np.ndarray) -> str:
    """A place as a STATUSTEXT can carry it (50 characters in all): ``(13.0, 0.5)``."""
    return f"({float(point_ne[0]):.1f}, {float(point_ne[1]):.1f})"


def _occluder_solid(occluder) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """(centre NED, rotation world←local, semi-axes, kind) of the ellipsoid ``sim.scene`` draws."""
    c, s = math.cos(occluder.yaw_rad), math.sin(occluder.yaw_rad)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    half = np.asarray(occluder.size_m, dtype=float) / 2.0
    if occluder.kind == "hill":   # the upper half of an ellipsoid centred on the floor
        return (np.array([*occluder.centre_ne, 0.0]), rotation,
                np.array([half[0], half[1], occluder.height_m]), occluder.kind)
    # a bush: widest a quarter of the way up, sunk into the floor
    return (np.array([*occluder.centre_ne, -0.25 * occluder.height_m]), rotation,
            np.array([half[0], half[1], 0.75 * occluder.height_m]), occluder.kind)
