"""Seeded random worlds for training and testing: rooms, clutter, corridors and yards.

``random_world(rng, family)`` draws a world of one family and returns it validated by the same
code that checks world files (:func:`sim.world.parse_world`), so every generated world is one a
user could have written. The same seed always gives the same world.

Families:

- ``open_room``: an indoor room with a few pieces of furniture and pillars;
- ``cluttered_room``: the same with many boxes and cylinders of all sizes;
- ``corridor``: a long corridor with rooms on both sides behind walls with doorways;
- ``yard``: outdoors on grass, with bushes and hedges that hide people, low mounds, trees and
  sheds.

People stand or walk (a path of a few waypoints, looping or not); sites ``hospital`` and
``accident`` and the vehicle's home are placed clear of obstacles.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from sim.world_model import (PERSON_RADIUS_M, BoxObstacle, CylinderObstacle, Occluder, World)
from sim.world_yaml import parse_world

FAMILIES = ("open_room", "cluttered_room", "corridor", "yard")
ROLES = ("doctor", "victim", "bystander")
# Sites and home keep this far from obstacles so a vehicle can hover there.
_SITE_CLEARANCE_M = 0.8
_PERSON_CLEARANCE_M = PERSON_RADIUS_M + 0.1
# People start at least this far apart (a lying body reaches 0.9 m from its hips).
_PERSON_SPACING_M = 2.0
_ATTEMPTS = 200
# Share of the standing-still victims drawn lying on the floor instead.
_LYING_VICTIM_PROBABILITY = 0.3


class _Layout:
    """The world being drawn, as YAML-shaped data plus shapes for clearance checks."""

    def __init__(self, rng: np.random.Generator, size_n: float, size_e: float,
                 ceiling_m: float) -> None:
        self.rng = rng
        self.arena = {"north_min": 0.0, "north_max": round(size_n, 2),
                      "east_min": round(-size_e / 2, 2), "east_max": round(size_e / 2, 2),
                      "ceiling_m": round(ceiling_m, 2)}
        self.obstacles: list[dict] = []
        self.occluders: list[dict] = []
        self.shapes: list = []          # obstacles, for clearance checks
        self.hills: list[Occluder] = []

    def random_point(self, margin_m: float) -> np.ndarray:
        a = self.arena
        return np.array([self.rng.uniform(a["north_min"] + margin_m, a["north_max"] - margin_m),
                         self.rng.uniform(a["east_min"] + margin_m, a["east_max"] - margin_m)])

    def arena_contains(self, points_ne: np.ndarray, margin_m: float) -> np.ndarray:
        a = self.arena
        return ((points_ne[:, 0] >= a["north_min"] + margin_m)
                & (points_ne[:, 0] <= a["north_max"] - margin_m)
                & (points_ne[:, 1] >= a["east_min"] + margin_m)
                & (points_ne[:, 1] <= a["east_max"] - margin_m))

    def clearance_m(self, points_ne: np.ndarray, include_hills: bool = False) -> float:
        shapes = self.shapes + (self.hills if include_hills else [])
        if not shapes:
            return math.inf
        return float(min(np.min(s.footprint_distance_m(points_ne)) for s in shapes))

    def colour(self, probability: float = 0.5) -> list[int] | None:
        if self.rng.random() > probability:
            return None
        return [int(c) for c in self.rng.integers(30, 240, 3)]

    def add_box(self, centre_ne: np.ndarray, size_m: np.ndarray, yaw_deg: float,
                colour: bool = True) -> None:
        item = {"type": "box", "centre_ne": _r(centre_ne), "size_m": _r(size_m),
                "yaw_deg": round(float(yaw_deg), 1)}
        rgb = self.colour() if colour else None
        if rgb:
            item["colour_rgb"] = rgb
        self.obstacles.append(item)
        self.shapes.append(BoxObstacle(np.asarray(centre_ne, float), np.asarray(size_m, float),
                                       math.radians(yaw_deg)))

    def add_cylinder(self, centre_ne: np.ndarray, radius_m: float, height_m: float) -> None:
        item = {"type": "cylinder", "centre_ne": _r(centre_ne), "radius_m": round(radius_m, 3),
                "height_m": round(height_m, 3)}
        rgb = self.colour()
        if rgb:
            item["colour_rgb"] = rgb
        self.obstacles.append(item)
        self.shapes.append(CylinderObstacle(np.asarray(centre_ne, float), radius_m, height_m))

    def add_occluder(self, kind: str, centre_ne: np.ndarray, size_m: np.ndarray,
                     yaw_deg: float) -> None:
        item = {"type": kind, "centre_ne": _r(centre_ne), "size_m": _r(size_m),
                "yaw_deg": round(float(yaw_deg), 1)}
        self.occluders.append(item)
        if kind == "hill":
            self.hills.append(Occluder(kind, np.asarray(centre_ne, float),
                                       np.asarray(size_m, float), math.radians(yaw_deg)))

    def scatter(self, count: int, place: Callable[[np.ndarray], None], margin_m: float,
                keep_clear: list[np.ndarray], clear_radius_m: float) -> None:
        """Call ``place(point)`` at up to ``count`` random points away from ``keep_clear``."""
        for _ in range(count):
            point = self.random_point(margin_m)
            if all(np.linalg.norm(point - p) > clear_radius_m for p in keep_clear):
                place(point)


def _r(values: np.ndarray) -> list[float]:
    return [round(float(v), 3) for v in values]


def random_world(rng: np.random.Generator | int, family: str, name: str | None = None) -> World:
    """A random world of ``family`` (see :data:`FAMILIES`), validated; same seed, same world."""
    if family not in FAMILIES:
        raise ValueError(f"unknown world family {family!r}; expected one of {', '.join(FAMILIES)}")
    rng = np.random.default_rng(rng) if not isinstance(rng, np.random.Generator) else rng
    builders = {"open_room": _open_room, "cluttered_room": _cluttered_room,
                "corridor": _corridor, "yard": _yard}
    layout, environment, floor = builders[family](rng)
    home = _free_point(layout, 1.0, _SITE_CLEARANCE_M, south_fraction=0.25)
    sites = {site: _free_point(layout, 0.8, _SITE_CLEARANCE_M)
             for site in ("hospital", "accident")}
    people = _people(layout, int(rng.integers(1, 5)))
    data = {
        "name": name or family,
        "environment": environment, "floor": floor, "arena": layout.arena,
        "home_ned": _r(home), "sites": {k: _r(v) for k, v in sites.items()},
        "obstacles": layout.obstacles, "occluders": layout.occluders, "people": people,
    }
    return parse_world(data, file=f"<generated {family}>")


# --- handover scenes: a doctor near the hospital, a victim near the accident -------------------------

# Where the mission's sites are put: this far from the person they are for (far enough to find
# them from, near enough for the camera to see them at once or after a short search).
_SITE_DISTANCE_M = (1.8, 3.5)
# Home, the sites and the people sought are this far apart at least: legs worth flying.
_LEG_MIN_M = 4.0
# Walkers keep this far from where the vehicle hovers (home and the sites), and walk at most
# this fast: a pedestrian who walks into a hovering vehicle is not a planning problem.
_HOVER_KEEP_M = 2.5
_WALK_SPEED_MPS = (0.2, 0.45)
_BYSTANDERS = 2
# A mission's site names the person sought there: the one nearest it. Everyone else keeps this
# much farther from a site than its person stands (a bystander 0.3 m farther than the doctor is
# a coin toss for any executive, and for the person who wrote the mission).
_NEAREST_BY_M = 1.5


def handover_world(rng: np.random.Generator | int, family: str, name: str | None = None) -> World:
    """A random world of ``family`` set up for a handover mission: one ``doctor`` and one
    ``victim`` (standing, lying, walking or partly hidden, as the family's layout falls), a
    ``hospital`` site a few metres from the doctor and an ``accident`` site near the victim,
    and up to two bystanders who stand about or walk. Same seed, same world."""
    if family not in FAMILIES:
        raise ValueError(f"unknown world family {family!r}; expected one of {', '.join(FAMILIES)}")
    rng = np.random.default_rng(rng) if not isinstance(rng, np.random.Generator) else rng
    builders = {"open_room": _open_room, "cluttered_room": _cluttered_room,
                "corridor": _corridor, "yard": _yard}
    layout, environment, floor = builders[family](rng)
    home = _free_point(layout, 1.0, _SITE_CLEARANCE_M, south_fraction=0.25)
    doctor = _free_point(layout, 0.8, _PERSON_CLEARANCE_M + 0.3, away_from=(home,), spacing_m=_LEG_MIN_M)
    victim = _free_point(layout, 0.8, _PERSON_CLEARANCE_M + 0.3, away_from=(home, doctor), spacing_m=_LEG_MIN_M)
    sites = {"hospital": _site_near(layout, doctor, (home,), (victim,)),
             "accident": _site_near(layout, victim, (home,), (doctor,))}
    sought = {"hospital": doctor, "accident": victim}

    def keep_for(own_site: str | None) -> list[tuple[np.ndarray, float]]:
        return _keep_from(home, sites, sought, own_site)

    people = [_handover_person(layout, "doctor", doctor, keep_for("hospital"), lying=False),
              _handover_person(layout, "victim", victim, keep_for("accident"),
                               lying=rng.random() < _LYING_VICTIM_PROBABILITY)]
    for index in range(int(rng.integers(0, _BYSTANDERS + 1))):
        try:
            spot = _free_point(layout, 0.6, _PERSON_CLEARANCE_M + 0.3, away_from=(doctor, victim),
                               spacing_m=_HOVER_KEEP_M, keep_from=keep_for(None))
        except RuntimeError:
            break
        people.append(_handover_person(layout, "bystander", spot, keep_for(None), lying=False,
                                       name=f"bystander{index}"))
    data = {
        "name": name or family,
        "environment": environment, "floor": floor, "arena": layout.arena,
        "home_ned": _r(home), "sites": {k: _r(v) for k, v in sites.items()},
        "obstacles": layout.obstacles, "occluders": layout.occluders, "people": people,
    }
    return parse_world(data, file=f"<generated {family} handover>")


def _site_near(layout: _Layout, person_ne: np.ndarray, away: tuple, others: tuple) -> np.ndarray:
    """A free point a few metres from ``person_ne``, far from ``away`` and nearer the person than
    any of the ``others`` by ``_NEAREST_BY_M``."""
    rng = layout.rng
    for _ in range(_ATTEMPTS):
        bearing = rng.uniform(-math.pi, math.pi)
        point = person_ne + rng.uniform(*_SITE_DISTANCE_M) * np.array([math.cos(bearing), math.sin(bearing)])
        if (layout.arena_contains(point[None], 1.0)[0]
                and layout.clearance_m(point[None], include_hills=True) > _SITE_CLEARANCE_M
                and all(np.linalg.norm(point - other) > _SITE_DISTANCE_M[1] for other in (*away, *others))
                and all(np.linalg.norm(point - other) > _nearest_by(point, person_ne) for other in others)):
            return point
    raise RuntimeError("no free place near the person for a site")


def _keep_from(home: np.ndarray, sites: dict, sought: dict, own_site: str | None) -> list[tuple[np.ndarray, float]]:
    """(point, how far to keep from it) for someone sought at ``own_site`` (None: a bystander):
    where the vehicle hovers, and each other site by more than its own person stands from it."""
    return [(home, _HOVER_KEEP_M), *((site, _HOVER_KEEP_M if name == own_site else
                                      max(_HOVER_KEEP_M, _nearest_by(site, sought[name])))
                                     for name, site in sites.items())]


def _nearest_by(site_ne: np.ndarray, person_ne: np.ndarray) -> float:
    """How far from ``site_ne`` anyone but its person keeps."""
    return float(np.linalg.norm(site_ne - person_ne)) + _NEAREST_BY_M


def _handover_person(layout: _Layout, role: str, start: np.ndarray, keep_from: list, *, lying: bool,
                     name: str | None = None) -> dict:
    """A person of ``role`` at ``start``; if they walk, their path keeps from each (point,
    distance) of ``keep_from``."""
    rng = layout.rng
    person: dict = {"name": name or role, "role": role, "position_ned": _r(start),
                    "heading_deg": round(float(rng.uniform(-180, 180)), 1),
                    "height_m": round(float(rng.uniform(1.55, 1.9)), 3),
                    "build": round(float(rng.uniform(0.85, 1.2)), 2),
                    "hair": "long" if rng.random() < 0.35 else "short"}
    heading = math.radians(person["heading_deg"])
    half = 0.5 * person["height_m"] * np.array([math.cos(heading), math.sin(heading)])
    if lying and _segment_clear(layout, start - half, start + half) and np.all(
            layout.arena_contains(np.stack([start - half, start + half]), 0.3)):
        person["posture"] = "lying"
    elif rng.random() < (0.4 if role == "bystander" else 0.2):
        path, here = [], start
        for _ in range(int(rng.integers(1, 3))):
            step = here + rng.uniform(-3.0, 3.0, 2)
            if (layout.arena_contains(step[None], 0.6)[0] and _segment_clear(layout, here, step)
                    and _keeps_from(here, step, keep_from)):
                path.append(_r(step))
                here = step
        if path:
            person.update(path_ned=path, speed_mps=round(float(rng.uniform(*_WALK_SPEED_MPS)), 2),
                          loop=bool(_segment_clear(layout, here, start) and _keeps_from(here, start, keep_from)),
                          start_s=round(float(rng.uniform(0.0, 30.0)), 1))
    for key in ("shirt_rgb", "trousers_rgb"):
        rgb = layout.colour(0.3)
        if rgb:
            person[key] = rgb
    return person


def _keeps_from(a_ne: np.ndarray, b_ne: np.ndarray, keep_from: list) -> bool:
    """Whether the segment a→b stays as far as asked from each (point, distance) of ``keep_from``."""
    samples = a_ne + np.linspace(0.0, 1.0, 20)[:, None] * (b_ne - a_ne)
    return all(np.min(np.linalg.norm(samples - p, axis=1)) >= distance_m for p, distance_m in keep_from)


def _free_point(layout: _Layout, margin_m: float, clearance_m: float,
                south_fraction: float = 1.0, away_from: tuple = (), spacing_m: float = _PERSON_SPACING_M,
                keep_from: list = ()) -> np.ndarray:
    """A random point clear of obstacles and hills (``spacing_m`` from the points ``away_from``,
    and as far as asked from each (point, distance) of ``keep_from``), in the southern
    ``south_fraction`` of the arena."""
    a = layout.arena
    for _ in range(_ATTEMPTS):
        point = layout.random_point(margin_m)
        point[0] = (a["north_min"] + margin_m
                    + (point[0] - a["north_min"] - margin_m) * south_fraction)
        spaced = (all(np.linalg.norm(point - other) > spacing_m for other in away_from)
                  and all(np.linalg.norm(point - other) > distance_m for other, distance_m in keep_from))
        if spaced and layout.clearance_m(point[None, :], include_hills=True) > clearance_m:
            return point
    raise RuntimeError("no free place found: the layout is too crowded")


def _segment_clear(layout: _Layout, a_ne: np.ndarray, b_ne: np.ndarray) -> bool:
    count = max(2, int(np.linalg.norm(b_ne - a_ne) / 0.05) + 1)
    samples = a_ne + np.linspace(0.0, 1.0, count)[:, None] * (b_ne - a_ne)
    return layout.clearance_m(samples, include_hills=True) > _PERSON_CLEARANCE_M


def _people(layout: _Layout, count: int) -> list[dict]:
    rng = layout.rng
    people = []
    roles = list(rng.permutation(ROLES))
    for index in range(count):
        role = str(roles[index]) if index < len(roles) else str(rng.choice(ROLES))
        start = _free_point(layout, 0.6, _PERSON_CLEARANCE_M,
                            away_from=tuple(np.array(p["position_ned"]) for p in people))
        person: dict = {"name": f"{role}{index}", "role": role, "position_ned": _r(start),
                        "heading_deg": round(float(rng.uniform(-180, 180)), 1),
                        "height_m": round(float(rng.uniform(1.55, 1.9)), 3),
                        "build": round(float(rng.uniform(0.85, 1.2)), 2),
                        "hair": "long" if rng.random() < 0.35 else "short"}
        if rng.random() < 0.4:
            path, here = [], start
            for _ in range(int(rng.integers(1, 4))):
                for _ in range(_ATTEMPTS // 10):
                    step = here + rng.uniform(-4.0, 4.0, 2)
                    inside = np.all((step > [layout.arena["north_min"] + 0.6,
                                             layout.arena["east_min"] + 0.6])
                                    & (step < [layout.arena["north_max"] - 0.6,
                                               layout.arena["east_max"] - 0.6]))
                    if inside and _segment_clear(layout, here, step):
                        path.append(_r(step))
                        here = step
                        break
            closes = _segment_clear(layout, here, start)
            if path:
                person.update(path_ned=path, speed_mps=round(float(rng.uniform(0.2, 0.9)), 2),
                              loop=bool(closes and rng.random() < 0.5),
                              start_s=round(float(rng.uniform(0.0, 20.0)), 1))
        elif role == "victim" and rng.random() < _LYING_VICTIM_PROBABILITY:
            heading = math.radians(person["heading_deg"])
            half = 0.5 * person["height_m"] * np.array([math.cos(heading), math.sin(heading)])
            if _segment_clear(layout, start - half, start + half) and np.all(
                    layout.arena_contains(np.stack([start - half, start + half]), 0.3)):
                person["posture"] = "lying"
        for key in ("shirt_rgb", "trousers_rgb"):
            rgb = layout.colour(0.3)
            if rgb:
                person[key] = rgb
        people.append(person)
    return people


def _room(rng: np.random.Generator, clutter: int) -> tuple[_Layout, str, str]:
    layout = _Layout(rng, rng.uniform(8.0, 30.0), rng.uniform(6.0, 20.0), rng.uniform(2.8, 6.0))
    ceiling = layout.arena["ceiling_m"]
    # Nothing within 2 m of the middle of the south wall, where a vehicle most often starts.
    keep = [np.array([0.0, 0.0])]

    def furniture(point: np.ndarray) -> None:
        if rng.random() < 0.7:
            size = np.array([rng.uniform(0.3, 2.5), rng.uniform(0.3, 1.5),
                             rng.uniform(0.3, min(2.2, ceiling))])
            layout.add_box(point, size, rng.uniform(-90, 90))
        elif rng.random() < 0.5:
            layout.add_cylinder(point, rng.uniform(0.15, 0.5), ceiling)    # a pillar
        else:
            layout.add_cylinder(point, rng.uniform(0.15, 0.6), rng.uniform(0.4, 1.5))

    layout.scatter(clutter, furniture, 1.0, keep, 2.0)
    floor = str(rng.choice(["tiles", "concrete", "wood"]))
    return layout, "indoor", floor


def _open_room(rng: np.random.Generator) -> tuple[_Layout, str, str]:
    return _room(rng, int(rng.integers(0, 6)))


def _cluttered_room(rng: np.random.Generator) -> tuple[_Layout, str, str]:
    return _room(rng, int(rng.integers(8, 22)))


def _corridor(rng: np.random.Generator) -> tuple[_Layout, str, str]:
    length, width = rng.uniform(18.0, 36.0), rng.uniform(9.0, 16.0)
    layout = _Layout(rng, length, width, rng.uniform(2.8, 4.5))
    ceiling = layout.arena["ceiling_m"]
    half_corridor = rng.uniform(1.0, 1.8)
    wall_height = min(ceiling, rng.uniform(2.4, 3.2))
    thickness = 0.15
    for side in (-1.0, 1.0):
        east = side * (half_corridor + thickness / 2)
        north = 0.0
        # Walls run north in segments; the gaps between them are doorways into the rooms.
        while north < length:
            segment = rng.uniform(3.0, 7.0)
            end = min(north + segment, length)
            if end - north > 0.5:
                layout.add_box(np.array([(north + end) / 2, east]),
                               np.array([end - north, thickness, wall_height]), 0.0, colour=False)
            room_wall_north = end + rng.uniform(0.0, 0.4)
            # A cross wall splits the side into rooms, with a doorway left by the corridor.
            outer = side * width / 2
            depth = abs(outer - east) - 1.1
            if depth > 1.0 and room_wall_north < length - 1.0:
                centre_e = east + side * (1.1 + depth / 2)
                layout.add_box(np.array([room_wall_north, centre_e]),
                               np.array([thickness, depth, wall_height]), 0.0, colour=False)
            north = end + rng.uniform(1.0, 1.5)
    # Furniture in the rooms, not in the corridor.
    def furniture(point: np.ndarray) -> None:
        if abs(point[1]) > half_corridor + 0.8 and layout.clearance_m(point[None]) > 0.8:
            size = np.array([rng.uniform(0.4, 1.6), rng.uniform(0.4, 1.2), rng.uniform(0.4, 1.2)])
            layout.add_box(point, size, rng.uniform(-90, 90))
    layout.scatter(int(rng.integers(2, 10)), furniture, 0.8, [], 0.0)
    return layout, "indoor", str(rng.choice(["tiles", "concrete", "wood"]))


def _yard(rng: np.random.Generator) -> tuple[_Layout, str, str]:
    layout = _Layout(rng, rng.uniform(15.0, 40.0), rng.uniform(12.0, 30.0), rng.uniform(4.0, 8.0))
    keep = [np.array([0.0, 0.0])]

    def bush(point: np.ndarray) -> None:
        if rng.random() < 0.4:   # a hedge
            size = [rng.uniform(0.6, 1.2), rng.uniform(2.0, 5.0), rng.uniform(0.8, 1.6)]
        else:
            d = rng.uniform(0.8, 2.6)
            size = [d * rng.uniform(0.8, 1.2), d * rng.uniform(0.8, 1.2), rng.uniform(0.7, 2.4)]
        layout.add_occluder("vegetation", point, np.array(size), rng.uniform(-90, 90))

    def hill(point: np.ndarray) -> None:
        size = [rng.uniform(2.0, 6.0), rng.uniform(2.0, 6.0), rng.uniform(0.3, 1.0)]
        layout.add_occluder("hill", point, np.array(size), rng.uniform(-90, 90))

    def structure(point: np.ndarray) -> None:
        if rng.random() < 0.5:   # a tree trunk
            layout.add_cylinder(point, rng.uniform(0.15, 0.4), rng.uniform(3.0, 4.0))
        else:                    # a shed, a trailer, a container
            size = np.array([rng.uniform(1.0, 4.0), rng.uniform(1.0, 3.0), rng.uniform(1.0, 2.8)])
            layout.add_box(point, size, rng.uniform(-90, 90))

    layout.scatter(int(rng.integers(0, 4)), hill, 3.0, keep, 4.0)
    layout.scatter(int(rng.integers(2, 7)), structure, 1.5, keep, 3.0)
    layout.scatter(int(rng.integers(3, 11)), bush, 1.2, keep, 2.5)
    return layout, "outdoor", "grass"
