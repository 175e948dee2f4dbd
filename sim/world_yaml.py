"""Reading, validating and writing world YAML files (format: ``missions/worlds/README.md``).

Every problem raises :class:`common.errors.InputError` naming the file, the line and the field
(``people[1].position_ned``). The same validation runs on plain Python data
(:func:`parse_world`), which is how the generator's random worlds get checked.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from common.yamlsource import LineDict, load_yaml
from sim.world_model import (ENVIRONMENTS, FLOORS, HAIR_STYLES, OCCLUDER_KINDS, POSTURES,
                             PERSON_RADIUS_M, Arena, BoxObstacle, CylinderObstacle, Obstacle,
                             Occluder, Person, Site, World)
from sim.yaml_fields import NAME, FieldReader

_TOP_KEYS = {"name", "environment", "floor", "arena", "home_ned", "sites", "obstacles",
             "occluders", "people"}
_ARENA_KEYS = {"north_min", "north_max", "east_min", "east_max", "ceiling_m"}
_BOX_KEYS = {"type", "centre_ne", "size_m", "yaw_deg", "colour_rgb"}
_CYLINDER_KEYS = {"type", "centre_ne", "radius_m", "height_m", "colour_rgb"}
_OCCLUDER_KEYS = {"type", "centre_ne", "size_m", "yaw_deg", "colour_rgb"}
_PERSON_KEYS = {"name", "role", "position_ned", "heading_deg", "height_m", "build", "hair",
                "posture", "path_ned", "speed_mps", "loop", "start_s", "shirt_rgb", "trousers_rgb",
                "skin_rgb"}
PERSON_HEIGHT_RANGE_M = (1.0, 2.2)
PERSON_BUILD_RANGE = (0.8, 1.3)
# Walking paths are checked against obstacles at this spacing.
_PATH_CHECK_STEP_M = 0.05


def load_world(path: str | Path) -> World:
    """Read and validate a world YAML file."""
    return parse_world(load_yaml(path), file=str(path))


def parse_world(data: Any, file: str = "<world>", default_name: str | None = None) -> World:
    """Validate world data (line-aware from :func:`common.yamlsource.load_yaml`, or plain)."""
    reader = FieldReader(file)
    holder = LineDict({"": data})  # lets the top level be checked like any nested mapping
    holder.line = getattr(data, "line", 1)
    top = reader.mapping(holder, "", "", _TOP_KEYS, {"arena", "home_ned", "sites"})
    name = (reader.text(top, "name", "name") if "name" in top
            else default_name or Path(file).stem)
    environment = (reader.text(top, "environment", "environment", choices=ENVIRONMENTS)
                   if "environment" in top else "indoor")
    default_floor = "grass" if environment == "outdoor" else "tiles"
    floor = reader.text(top, "floor", "floor", choices=FLOORS) if "floor" in top else default_floor
    arena = _arena(reader, top)

    obstacles = tuple(_obstacle(reader, items, i, arena)
                      for items in [_optional_list(reader, top, "obstacles")]
                      for i in range(len(items)))
    occluders = tuple(_occluder(reader, items, i, arena)
                      for items in [_optional_list(reader, top, "occluders")]
                      for i in range(len(items)))

    home_ned = _point(reader, top, "home_ned", "home_ned", arena)
    _check_clear(reader, top, "home_ned", "home_ned", home_ned[None, :2], obstacles, 0.0)

    sites_data = reader.mapping(top, "sites", "sites", None)
    sites: dict[str, Site] = {}
    for site_name in sites_data:
        field = f"sites.{site_name}"
        if not isinstance(site_name, str) or not NAME.match(site_name):
            reader.fail(f"{site_name!r} is not a plain name", sites_data, site_name, field)
        position = _point(reader, sites_data, site_name, field, arena)
        _check_clear(reader, sites_data, site_name, field, position[None, :2], obstacles, 0.0)
        sites[site_name] = Site(site_name, position)

    people_data = _optional_list(reader, top, "people")
    people: list[Person] = []
    for i in range(len(people_data)):
        person = _person(reader, people_data, i, arena, obstacles, occluders)
        if any(other.name == person.name for other in people):
            reader.fail(f"another person is already named {person.name!r}", people_data[i],
                        "name", f"people[{i}].name")
        people.append(person)
    return World(name=name, arena=arena, home_ned=home_ned, sites=sites, obstacles=obstacles,
                 occluders=occluders, people=tuple(people), environment=environment,
                 floor=floor, source=file)


def _optional_list(reader: FieldReader, top: dict, key: str) -> list:
    return reader.sequence(top, key, key) if key in top else []


def _arena(reader: FieldReader, top: dict) -> Arena:
    data = reader.mapping(top, "arena", "arena", _ARENA_KEYS, _ARENA_KEYS)
    values = {key: reader.number(data, key, f"arena.{key}") for key in _ARENA_KEYS}
    for low, high in (("north_min", "north_max"), ("east_min", "east_max")):
        if values[high] - values[low] < 1.0:
            reader.fail(f"must be at least 1 m more than arena.{low}", data, high,
                        f"arena.{high}")
    if values["ceiling_m"] < 1.0:
        reader.fail(f"must be at least 1 m, got {values['ceiling_m']:g}", data, "ceiling_m",
                    "arena.ceiling_m")
    return Arena(**values)


def _point(reader: FieldReader, container: Any, key: Any, field: str, arena: Arena) -> np.ndarray:
    """A NED point given as [north, east] (on the floor) or [north, east, down], inside the arena."""
    value = reader.vector(container, key, field, (2, 3))
    point = np.append(value, 0.0) if len(value) == 2 else value
    if not arena.contains_ne(point[:2]):
        reader.fail(f"({point[0]:g}, {point[1]:g}) is outside the arena", container, key, field)
    if not -arena.ceiling_m <= point[2] <= 0.0:
        reader.fail(f"down {point[2]:g} is not between the floor (0) and the ceiling "
                    f"(-{arena.ceiling_m:g})", container, key, field)
    return point


def _centre(reader: FieldReader, data: dict, field: str, arena: Arena) -> np.ndarray:
    centre = reader.vector(data, "centre_ne", f"{field}.centre_ne", (2,))
    if not arena.contains_ne(centre):
        reader.fail(f"({centre[0]:g}, {centre[1]:g}) is outside the arena", data, "centre_ne",
                    f"{field}.centre_ne")
    return centre


def _height_below_ceiling(reader: FieldReader, data: dict, key: Any, field: str, height_m: float,
                          arena: Arena) -> None:
    if height_m > arena.ceiling_m:
        reader.fail(f"height {height_m:g} m is above the ceiling ({arena.ceiling_m:g} m)", data,
                    key, field)


def _obstacle(reader: FieldReader, items: list, index: int, arena: Arena) -> Obstacle:
    field = f"obstacles[{index}]"
    raw = items[index]
    kind = None
    if isinstance(raw, dict) and "type" not in raw:
        reader.fail("missing required key 'type' (box or cylinder)", items, index, field)
    if isinstance(raw, dict):
        kind = reader.text(raw, "type", f"{field}.type", choices=("box", "cylinder"))
    if kind == "cylinder":
        data = reader.mapping(items, index, field, _CYLINDER_KEYS,
                              {"centre_ne", "radius_m", "height_m"})
        height = reader.number(data, "height_m", f"{field}.height_m", positive=True)
        _height_below_ceiling(reader, data, "height_m", f"{field}.height_m", height, arena)
        return CylinderObstacle(
            centre_ne=_centre(reader, data, field, arena),
            radius_m=reader.number(data, "radius_m", f"{field}.radius_m", positive=True),
            height_m=height,
            colour_rgb=_optional_colour(reader, data, "colour_rgb", field))
    data = reader.mapping(items, index, field, _BOX_KEYS, {"centre_ne", "size_m"})
    size = reader.vector(data, "size_m", f"{field}.size_m", (3,), positive=True)
    _height_below_ceiling(reader, data, "size_m", f"{field}.size_m", size[2], arena)
    return BoxObstacle(
        centre_ne=_centre(reader, data, field, arena), size_m=size,
        yaw_rad=_yaw(reader, data, field),
        colour_rgb=_optional_colour(reader, data, "colour_rgb", field))


def _occluder(reader: FieldReader, items: list, index: int, arena: Arena) -> Occluder:
    field = f"occluders[{index}]"
    data = reader.mapping(items, index, field, _OCCLUDER_KEYS, {"type", "centre_ne", "size_m"})
    kind = reader.text(data, "type", f"{field}.type", choices=OCCLUDER_KINDS)
    size = reader.vector(data, "size_m", f"{field}.size_m", (3,), positive=True)
    _height_below_ceiling(reader, data, "size_m", f"{field}.size_m", size[2], arena)
    return Occluder(kind=kind, centre_ne=_centre(reader, data, field, arena), size_m=size,
                    yaw_rad=_yaw(reader, data, field),
                    colour_rgb=_optional_colour(reader, data, "colour_rgb", field))


def _yaw(reader: FieldReader, data: dict, field: str) -> float:
    if "yaw_deg" not in data:
        return 0.0
    return math.radians(reader.number(data, "yaw_deg", f"{field}.yaw_deg"))


def _optional_colour(reader: FieldReader, data: dict, key: str, field: str):
    return reader.colour(data, key, f"{field}.{key}") if key in data else None


def _check_clear(reader: FieldReader, container: Any, key: Any, field: str, points_ne: np.ndarray,
                 shapes: tuple, clearance_m: float, what: str = "obstacles") -> None:
    """Fail when any point is within ``clearance_m`` of (or inside) one of ``shapes``."""
    for k, shape in enumerate(shapes):
        distance = shape.footprint_distance_m(points_ne)
        if np.any(distance < clearance_m):
            worst = points_ne[int(np.argmin(distance))]
            reader.fail(f"({worst[0]:.2f}, {worst[1]:.2f}) is inside {what}[{k}]", container,
                        key, field)


def _person(reader: FieldReader, items: list, index: int, arena: Arena, obstacles: tuple,
            occluders: tuple) -> Person:
    field = f"people[{index}]"
    data = reader.mapping(items, index, field, _PERSON_KEYS, {"name", "role", "position_ned"})
    name = reader.text(data, "name", f"{field}.name", name_like=True)
    role = reader.text(data, "role", f"{field}.role", name_like=True)
    position = _feet(reader, data, "position_ned", f"{field}.position_ned", arena)
    height = _ranged(reader, data, "height_m", field, 1.75, PERSON_HEIGHT_RANGE_M, " m")
    build = _ranged(reader, data, "build", field, 1.0, PERSON_BUILD_RANGE, "")
    hair = (reader.text(data, "hair", f"{field}.hair", choices=HAIR_STYLES) if "hair" in data
            else "short")
    posture = (reader.text(data, "posture", f"{field}.posture", choices=POSTURES)
               if "posture" in data else "standing")
    heading = _heading(reader, data, field)
    hills = tuple(occ for occ in occluders if occ.kind == "hill")
    body = Person(name=name, role=role, position_ned=position, heading_rad=heading,
                  height_m=height, posture=posture)
    lying_axis = body.body_axis_ne(0.0)
    samples = _segment_samples(*lying_axis)
    if not np.all(arena.contains_ne(samples)):
        reader.fail("the lying body reaches outside the arena", data, "position_ned",
                    f"{field}.position_ned")
    _check_clear(reader, data, "position_ned", f"{field}.position_ned", samples, obstacles,
                 PERSON_RADIUS_M)
    _check_clear(reader, data, "position_ned", f"{field}.position_ned", samples, hills, 0.0,
                 what="occluders (hill)")
    path, speed, loop = _walk(reader, data, field, position, arena, obstacles, hills)
    if posture == "lying" and len(path):
        reader.fail("a lying person cannot walk a path", data, "path_ned", f"{field}.path_ned")
    return Person(
        name=name, role=role, position_ned=position, path_ned=path, speed_mps=speed, loop=loop,
        start_s=(reader.number(data, "start_s", f"{field}.start_s", minimum=0.0)
                 if "start_s" in data else 0.0),
        heading_rad=heading, height_m=height, build=build, hair=hair, posture=posture,
        shirt_rgb=_optional_colour(reader, data, "shirt_rgb", field),
        trousers_rgb=_optional_colour(reader, data, "trousers_rgb", field),
        skin_rgb=_optional_colour(reader, data, "skin_rgb", field))


def _ranged(reader: FieldReader, data: dict, key: str, field: str, default: float,
            bounds: tuple[float, float], unit: str) -> float:
    if key not in data:
        return default
    value = reader.number(data, key, f"{field}.{key}", positive=True)
    if not bounds[0] <= value <= bounds[1]:
        reader.fail(f"must be between {bounds[0]:g} and {bounds[1]:g}{unit}, got {value:g}",
                    data, key, f"{field}.{key}")
    return value


def _walk(reader: FieldReader, data: dict, field: str, position: np.ndarray, arena: Arena,
          obstacles: tuple, hills: tuple) -> tuple[np.ndarray, float, bool]:
    """A person's path, speed and loop flag, with every leg kept clear of obstacles."""
    loop = reader.boolean(data, "loop", f"{field}.loop") if "loop" in data else False
    path = np.zeros((0, 3))
    if "path_ned" in data:
        items_path = reader.sequence(data, "path_ned", f"{field}.path_ned")
        if not items_path:
            reader.fail("must list at least one waypoint", data, "path_ned", f"{field}.path_ned")
        path = np.array([_feet(reader, items_path, k, f"{field}.path_ned[{k}]", arena)
                         for k in range(len(items_path))])
        route = np.vstack([position[None, :], path] + ([position[None, :]] if loop else []))
        for k in range(len(route) - 1):
            # Leg k ends at waypoint k; a loop's last leg, back to the start, is blamed on `loop`.
            where, key, leg_field = ((items_path, k, f"{field}.path_ned[{k}]") if k < len(path)
                                     else (data, "loop", f"{field}.loop"))
            samples = _segment_samples(route[k, :2], route[k + 1, :2])
            _check_clear(reader, where, key, leg_field, samples, obstacles, PERSON_RADIUS_M)
            _check_clear(reader, where, key, leg_field, samples, hills, 0.0,
                         what="occluders (hill)")
    speed = 0.0
    if "speed_mps" in data:
        speed = reader.number(data, "speed_mps", f"{field}.speed_mps", positive=True)
        if not len(path):
            reader.fail("a speed needs a path_ned to walk", data, "speed_mps",
                        f"{field}.speed_mps")
    elif len(path):
        reader.fail("a path_ned needs a speed_mps", data, "path_ned", f"{field}.path_ned")
    return path, speed, loop


def _feet(reader: FieldReader, container: Any, key: Any, field: str, arena: Arena) -> np.ndarray:
    point = _point(reader, container, key, field, arena)
    if point[2] != 0.0:
        reader.fail("people stand on the floor: down must be 0", container, key, field)
    return point


def _heading(reader: FieldReader, data: dict, field: str) -> float:
    if "heading_deg" not in data:
        return 0.0
    return math.radians(reader.number(data, "heading_deg", f"{field}.heading_deg"))


def _segment_samples(a_ne: np.ndarray, b_ne: np.ndarray) -> np.ndarray:
    count = max(2, int(math.ceil(np.linalg.norm(b_ne - a_ne) / _PATH_CHECK_STEP_M)) + 1)
    return a_ne + np.linspace(0.0, 1.0, count)[:, None] * (b_ne - a_ne)


def world_to_data(world: World) -> dict:
    """Plain data for ``world`` in the YAML format; :func:`parse_world` reads it back."""
    def ne(v: np.ndarray) -> list[float]:
        return [round(float(x), 3) for x in v[:2]]

    def ned(v: np.ndarray) -> list[float]:
        return [round(float(x), 3) for x in v]

    def with_colour(item: dict, key: str, colour) -> dict:
        if colour is not None:
            item[key] = list(colour)
        return item

    obstacles = []
    for obs in world.obstacles:
        if isinstance(obs, BoxObstacle):
            item = {"type": "box", "centre_ne": ne(obs.centre_ne), "size_m": ned(obs.size_m),
                    "yaw_deg": round(math.degrees(obs.yaw_rad), 2)}
        else:
            item = {"type": "cylinder", "centre_ne": ne(obs.centre_ne),
                    "radius_m": round(obs.radius_m, 3), "height_m": round(obs.height_m, 3)}
        obstacles.append(with_colour(item, "colour_rgb", obs.colour_rgb))
    occluders = [with_colour({"type": occ.kind, "centre_ne": ne(occ.centre_ne),
                              "size_m": ned(occ.size_m),
                              "yaw_deg": round(math.degrees(occ.yaw_rad), 2)},
                             "colour_rgb", occ.colour_rgb) for occ in world.occluders]
    people = []
    for person in world.people:
        item: dict = {"name": person.name, "role": person.role,
                      "position_ned": ne(person.position_ned),
                      "heading_deg": round(math.degrees(person.heading_rad), 2),
                      "height_m": round(person.height_m, 3),
                      "build": round(person.build, 3), "hair": person.hair,
                      "posture": person.posture}
        if person.moves:
            item.update(path_ned=[ne(p) for p in person.path_ned],
                        speed_mps=round(person.speed_mps, 3), loop=person.loop,
                        start_s=round(person.start_s, 3))
        for key in ("shirt_rgb", "trousers_rgb", "skin_rgb"):
            with_colour(item, key, getattr(person, key))
        people.append(item)
    arena = world.arena
    return {
        "name": world.name, "environment": world.environment, "floor": world.floor,
        "arena": {"north_min": arena.north_min, "north_max": arena.north_max,
                  "east_min": arena.east_min, "east_max": arena.east_max,
                  "ceiling_m": arena.ceiling_m},
        "home_ned": ned(world.home_ned),
        "sites": {name: ned(site.position_ned) for name, site in world.sites.items()},
        "obstacles": obstacles, "occluders": occluders, "people": people,
    }


def save_world(world: World, path: str | Path) -> None:
    """Write ``world`` as a YAML file that :func:`load_world` reads back."""
    Path(path).write_text(yaml.safe_dump(world_to_data(world), sort_keys=False), encoding="utf-8")
