"""The simulated world as data: arena, home, named sites, obstacles, occluders and people.

World frame: local NED metres (north, east, down) with the floor at ``down = 0``; heights are
metres above the floor. Every obstacle and occluder stands on the floor. People stand on the
floor too; a person's ``position_ned`` is the point between their feet.

Obstacles block flight at every altitude. Occluders (vegetation, low hills) hide people from
the camera but only block flight where they reach the flight altitude (see
:mod:`sim.occupancy`). Loading and validation live in :mod:`sim.world_yaml`; most code
imports everything from :mod:`sim.world`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Union

import numpy as np

from common.bodies import PERSON_RADIUS_M
from sim.occupancy import OccupancyGrid, build_occupancy_grid


Rgb = tuple[int, int, int]


@dataclass(frozen=True)
class Arena:
    """The flyable volume: a north/east rectangle on the floor up to ``ceiling_m``."""

    north_min: float
    north_max: float
    east_min: float
    east_max: float
    ceiling_m: float

    def contains_ne(self, points_ne: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """Whether each (north, east) point (N×2, or one point) lies at least ``margin_m`` inside."""
        points_ne = np.asarray(points_ne, dtype=float)
        n, e = points_ne[..., 0], points_ne[..., 1]
        return ((n >= self.north_min + margin_m) & (n <= self.north_max - margin_m)
                & (e >= self.east_min + margin_m) & (e <= self.east_max - margin_m))

    @property
    def size_ne_m(self) -> tuple[float, float]:
        return self.north_max - self.north_min, self.east_max - self.east_min


@dataclass(frozen=True)
class Site:
    """A named place the mission flies to (``hospital``, ``accident``, ...)."""

    name: str
    position_ned: np.ndarray


def _to_local_ne(points_ne: np.ndarray, centre_ne: np.ndarray, yaw_rad: float) -> np.ndarray:
    """Points in a footprint's own axes: x along its yawed 'north' side, y along its 'east' side."""
    d = np.asarray(points_ne, dtype=float) - centre_ne
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


def _box_signed_distance(local_ne: np.ndarray, half_ne: np.ndarray) -> np.ndarray:
    q = np.abs(local_ne) - half_ne
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(np.max(q, axis=-1), 0.0)
    return outside + inside


@dataclass(frozen=True)
class BoxObstacle:
    """A box on the floor: ``size_m`` = (length along its north side, width, height), yawed about down."""

    centre_ne: np.ndarray
    size_m: np.ndarray
    yaw_rad: float = 0.0
    colour_rgb: Rgb | None = None

    @property
    def height_m(self) -> float:
        return float(self.size_m[2])

    def footprint_distance_m(self, points_ne: np.ndarray) -> np.ndarray:
        """Signed horizontal distance from each point to the footprint (negative inside)."""
        local = _to_local_ne(points_ne, self.centre_ne, self.yaw_rad)
        return _box_signed_distance(local, self.size_m[:2] / 2.0)


@dataclass(frozen=True)
class CylinderObstacle:
    """A vertical cylinder standing on the floor."""

    centre_ne: np.ndarray
    radius_m: float
    height_m: float
    colour_rgb: Rgb | None = None

    def footprint_distance_m(self, points_ne: np.ndarray) -> np.ndarray:
        d = np.asarray(points_ne, dtype=float) - self.centre_ne
        return np.linalg.norm(d, axis=-1) - self.radius_m


Obstacle = Union[BoxObstacle, CylinderObstacle]

OCCLUDER_KINDS = ("vegetation", "hill")


@dataclass(frozen=True)
class Occluder:
    """Something that hides people from the camera but can be flown over or around.

    ``vegetation`` is a bush or hedge: an ellipsoid resting on the floor, ``size_m`` =
    (length, width, height). A ``hill`` is a low half-ellipsoid mound of that footprint rising
    to ``size_m[2]`` at its centre.
    """

    kind: str
    centre_ne: np.ndarray
    size_m: np.ndarray
    yaw_rad: float = 0.0
    colour_rgb: Rgb | None = None

    @property
    def height_m(self) -> float:
        return float(self.size_m[2])

    def footprint_distance_m(self, points_ne: np.ndarray) -> np.ndarray:
        """Horizontal distance to the elliptical footprint, never more than the true distance.

        Scaling the ellipse to a unit circle and back by its shorter semi-axis under-estimates
        distances outside it, which errs on the side of keeping clear.
        """
        local = _to_local_ne(points_ne, self.centre_ne, self.yaw_rad)
        semi = self.size_m[:2] / 2.0
        scaled = np.linalg.norm(local / semi, axis=-1)
        return (scaled - 1.0) * float(np.min(semi))


@dataclass(frozen=True)
class PersonState:
    """Where a person is at one instant: feet position, facing, and how far they have walked."""

    position_ned: np.ndarray
    heading_rad: float
    walked_m: float
    walking: bool


@dataclass(frozen=True)
class Person:
    """A person standing on the floor, optionally walking a path at ``speed_mps``.

    The walk starts at ``position_ned`` at time ``start_s`` and visits ``path_ned`` in order;
    at the end the person stops, or with ``loop`` walks back to the start and goes round again.
    ``heading_rad`` is the facing (yaw, 0 = north) while standing before the walk or with no path.
    ``build`` scales the body's width (1 = average), ``hair`` is ``short`` or ``long``.
    A ``lying`` person (on their back, never walking) has ``position_ned`` at the hips and the
    head towards ``heading_rad``; a standing one has it between the feet.
    """

    name: str
    role: str
    position_ned: np.ndarray
    path_ned: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    speed_mps: float = 0.0
    loop: bool = False
    start_s: float = 0.0
    heading_rad: float = 0.0
    height_m: float = 1.75
    build: float = 1.0
    hair: str = "short"
    posture: str = "standing"
    shirt_rgb: Rgb | None = None
    trousers_rgb: Rgb | None = None
    skin_rgb: Rgb | None = None
    _route_ned: np.ndarray = field(init=False, repr=False, compare=False)
    _cumulative_m: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        route = np.vstack([self.position_ned[None, :], self.path_ned])
        if self.loop and len(self.path_ned):
            route = np.vstack([route, self.position_ned[None, :]])
        lengths = np.linalg.norm(np.diff(route, axis=0), axis=1)
        object.__setattr__(self, "_route_ned", route)
        object.__setattr__(self, "_cumulative_m", np.concatenate([[0.0], np.cumsum(lengths)]))

    @property
    def moves(self) -> bool:
        return self.speed_mps > 0.0 and self._cumulative_m[-1] > 0.0

    @property
    def route_ned(self) -> np.ndarray:
        """The polyline the person walks: start, path, and the start again when looping."""
        return self._route_ned

    def state_at(self, t_s: float) -> PersonState:
        """The person's position, facing and walked distance at simulated time ``t_s``."""
        if not self.moves:
            return PersonState(self.position_ned.copy(), self.heading_rad, 0.0, False)
        total_m = float(self._cumulative_m[-1])
        walked_m = max(0.0, t_s - self.start_s) * self.speed_mps
        walking = walked_m > 0.0 and (self.loop or walked_m < total_m)
        along_m = walked_m % total_m if self.loop else min(walked_m, total_m)
        segment = int(np.searchsorted(self._cumulative_m, along_m, side="right") - 1)
        segment = min(max(segment, 0), len(self._cumulative_m) - 2)
        # Skip zero-length segments (repeated waypoints) when choosing the facing.
        while segment > 0 and self._cumulative_m[segment + 1] == self._cumulative_m[segment]:
            segment -= 1
        a, b = self._route_ned[segment], self._route_ned[segment + 1]
        seg_len = float(self._cumulative_m[segment + 1] - self._cumulative_m[segment])
        frac = 0.0 if seg_len == 0.0 else (along_m - self._cumulative_m[segment]) / seg_len
        position = a + (b - a) * min(max(frac, 0.0), 1.0)
        heading = self.heading_rad if walked_m <= 0.0 else math.atan2(b[1] - a[1], b[0] - a[0])
        return PersonState(position, heading, walked_m, walking)

    def position_at(self, t_s: float) -> np.ndarray:
        return self.state_at(t_s).position_ned

    def body_axis_ne(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The floor segment (two north, east points) the body covers: one point when
        standing, feet to head when lying."""
        state = self.state_at(t_s)
        centre = state.position_ned[:2]
        if self.posture != "lying":
            return centre, centre
        half = 0.47 * self.height_m * np.array([math.cos(state.heading_rad),
                                                math.sin(state.heading_rad)])
        return centre - half, centre + half

    def footprint_distance_m(self, points_ne: np.ndarray, t_s: float) -> np.ndarray:
        """Horizontal distance from each point to the body's footprint (negative inside): a
        disc of ``PERSON_RADIUS_M`` when standing, that disc swept feet to head when lying."""
        a, b = self.body_axis_ne(t_s)
        q = np.asarray(points_ne, dtype=float) - a
        axis = b - a
        length_sq = float(axis @ axis)
        along = np.zeros(q.shape[:-1]) if length_sq == 0.0 else np.clip(q @ axis / length_sq,
                                                                          0.0, 1.0)
        return np.linalg.norm(q - along[..., None] * axis, axis=-1) - PERSON_RADIUS_M


HAIR_STYLES = ("short", "long")
POSTURES = ("standing", "lying")
ENVIRONMENTS = ("indoor", "outdoor")
FLOORS = ("tiles", "concrete", "wood", "grass")


@dataclass(frozen=True)
class World:
    """Everything the simulation knows about one scene. Build it with :func:`sim.world.load_world`."""

    name: str
    arena: Arena
    home_ned: np.ndarray
    sites: dict[str, Site]
    obstacles: tuple[Obstacle, ...] = ()
    occluders: tuple[Occluder, ...] = ()
    people: tuple[Person, ...] = ()
    environment: str = "indoor"
    floor: str = "tiles"
    source: str | None = None

    def person(self, name: str) -> Person:
        for person in self.people:
            if person.name == name:
                return person
        raise KeyError(f"no person named {name!r} in world {self.name!r}")

    def person_position_ned(self, person: Person | str, t_s: float) -> np.ndarray:
        """Where ``person`` (or the person of that name) stands at simulated time ``t_s``."""
        if isinstance(person, str):
            person = self.person(person)
        return person.position_at(t_s)

    def occupancy_grid(self, resolution_m: float, inflate_obstacles_m: float,
                       inflate_people_m: float = 0.0, t_s: float = 0.0,
                       flight_altitude_m: float = 1.5) -> OccupancyGrid:
        """The metric floor grid for planning at ``flight_altitude_m`` (see :mod:`sim.occupancy`)."""
        return build_occupancy_grid(self, resolution_m, inflate_obstacles_m, inflate_people_m,
                                    t_s, flight_altitude_m)
