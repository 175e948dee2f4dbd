"""Read a mission YAML file into :class:`mission.schema.Mission`, checking every field.

Every problem is an :class:`~common.errors.InputError` naming the file, the line and the field
(``steps[3].approach.standoff_m``), raised at the first one found. The format is documented in
``missions/README.md``.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable

from common.errors import InputError
from common.yamlsource import LineDict, LineList, load_yaml
from mission.schema import (ApproachStep, FindStep, Geofence, GotoStep, GripStep, HoldStep,
                            LandStep, Mission, PerceptionConfig, PlannerConfig, RtlStep,
                            SafetyConfig, Step, TakeoffStep, VehicleConfig)

PLANNERS = ("diffusion", "astar")
TRANSITS = ("map", "straight")
DETECTORS = ("oracle", "yolo")
FAULT_ACTIONS = ("rtl", "land")
STEP_KINDS = ("takeoff", "goto", "find", "approach", "grip", "hold", "land", "rtl")
# Steps that need the vehicle in the air.
_AIRBORNE_KINDS = ("goto", "find", "approach", "grip", "hold")


class _Section:
    """Reads the fields of one YAML mapping, each checked, and rejects keys nobody read."""

    def __init__(self, data: Any, file: str, field: str, line: int | None) -> None:
        self.file, self.field = file, field
        if not isinstance(data, dict):
            raise InputError(f"must be a mapping, not {_type_name(data)}", file=file, line=line,
                             field=field or None)
        self.data: dict = data
        self.line = getattr(data, "line", line)
        self._read: set = set()

    def path(self, key: str) -> str:
        return f"{self.field}.{key}" if self.field else key

    def line_of(self, key: str) -> int | None:
        return self.data.line_of(key) if isinstance(self.data, LineDict) else self.line

    def error(self, key: str, message: str) -> InputError:
        return InputError(message, file=self.file, line=self.line_of(key), field=self.path(key))

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = None) -> Any:
        self._read.add(key)
        return self.data.get(key, default)

    def require(self, key: str) -> Any:
        if key not in self.data:
            raise InputError("is required", file=self.file, line=self.line, field=self.path(key))
        return self.raw(key)

    def number(self, key: str, default: float | None = None, *, minimum: float | None = None,
               maximum: float | None = None, positive: bool = False, required: bool = False) -> float:
        value = self.require(key) if required else self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.error(key, f"must be a number, not {_describe(value)}")
        value = float(value)
        if positive and value <= 0:
            raise self.error(key, f"must be greater than 0, not {value:g}")
        if minimum is not None and value < minimum:
            raise self.error(key, f"must be at least {minimum:g}, not {value:g}")
        if maximum is not None and value > maximum:
            raise self.error(key, f"must be at most {maximum:g}, not {value:g}")
        return value

    def text(self, key: str, default: str | None = None, *, required: bool = False,
             choices: tuple[str, ...] | None = None) -> str | None:
        value = self.require(key) if required else self.raw(key, default)
        if value is None and not required:
            return None
        if not isinstance(value, str) or not value.strip():
            raise self.error(key, f"must be a non-empty string, not {_describe(value)}")
        if choices is not None and value not in choices:
            raise self.error(key, f"must be one of {', '.join(choices)}, not {value!r}")
        return value

    def word(self, key: str, default: str | None = None, *, choices: tuple[str, ...] | None = None) -> str:
        """:meth:`text` for a field that always has a value: required when ``default`` is None."""
        value = self.text(key, default, required=default is None, choices=choices)
        if value is None:       # written as null: left out, it would have had its default
            wanted = f"one of {', '.join(choices)}" if choices else "a non-empty string"
            raise self.error(key, f"must be {wanted}, not null")
        return value

    def path_text(self, key: str) -> Path | None:
        """A file path given relative to the mission file, resolved; None where the key is absent."""
        text = self.text(key)
        if text is None:
            return None
        if "\x00" in text:  # the OS cannot name such a file; say so rather than fail in pathlib
            raise self.error(key, "a file path may not contain a NUL character")
        return (Path(self.file).parent / text).resolve()

    def section(self, key: str) -> "_Section":
        value = self.raw(key, None)
        if value is None:
            value = LineDict()
            value.line = self.line_of(key)
        return _Section(value, self.file, self.path(key), self.line_of(key))

    def finish(self) -> None:
        """Reject any key that no reader asked for (a typo must not pass silently)."""
        for key in self.data:
            if key not in self._read:
                raise self.error(key, "unknown field")


def load_mission(path: str | Path, *, load_world: Callable[[Path], Any] | None = None) -> Mission:
    """Load and check a mission file.

    ``load_world`` (default :func:`sim.world.load_world`, imported only when the mission names a
    world) reads the dry-run world, whose sites and arena the mission may use.
    """
    path = Path(path)
    file = str(path)
    data = load_yaml(path)
    top = _Section(data, file, "", 1)
    name = top.word("name")
    world_path, world = _world(top, load_world)
    sites_ne = _sites(top, world)
    vehicle_section = top.section("vehicle")
    vehicle = _vehicle(vehicle_section)
    safety = _safety(top.section("safety"), world, vehicle)
    if vehicle.speed_mps > safety.max_speed_mps:
        raise vehicle_section.error("speed_mps", f"{vehicle.speed_mps:g} is above safety.max_speed_mps "
                                                 f"{safety.max_speed_mps:g}")
    planner = _planner(top.section("planner"))
    perception = _perception(top.section("perception"))
    steps = _steps(top, vehicle, safety, sites_ne)
    faults = _faults(top)
    top.finish()
    return Mission(name=name, path=path, text=path.read_text(encoding="utf-8"), vehicle=vehicle,
                   safety=safety, planner=planner, perception=perception, steps=steps,
                   world_path=world_path, sites_ne=sites_ne, faults=faults)


def _faults(top: _Section) -> Any:
    """The dry runs' ``faults:`` section, checked by :mod:`sim.faults_config` and kept as read."""
    faults = top.raw("faults")
    if faults is not None:
        from sim.faults_config import parse_faults
        parse_faults(faults, file=top.file, line=top.line_of("faults"))
    return faults


def _world(top: _Section, load_world: Callable[[Path], Any] | None) -> tuple[Path | None, Any]:
    world_path = top.path_text("world")
    if world_path is None:
        return None, None
    if not world_path.is_file():
        raise top.error("world", f"no world file at {world_path}")
    if load_world is None:
        from sim.world import load_world as load_world_file  # only dry runs and site checks need the simulator
        return world_path, load_world_file(world_path)
    return world_path, load_world(world_path)


def _sites(top: _Section, world: Any) -> dict[str, tuple[float, float]]:
    """Named sites: ``home`` and the world's, then the mission's own ``sites`` (which win)."""
    sites_ne: dict[str, tuple[float, float]] = {}
    if world is not None:
        sites_ne["home"] = (float(world.home_ned[0]), float(world.home_ned[1]))
        for site_name, site in world.sites.items():
            sites_ne[site_name] = (float(site.position_ned[0]), float(site.position_ned[1]))
    section = top.section("sites")
    for site_name in list(section.data):
        value = section.raw(site_name)
        if (not isinstance(value, list) or len(value) != 2
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
            raise section.error(site_name, "must be [north_m, east_m]")
        sites_ne[str(site_name)] = (float(value[0]), float(value[1]))
    return sites_ne


def _vehicle(section: _Section) -> VehicleConfig:
    config = VehicleConfig(  # the defaults are VehicleConfig's own
        connection=section.text("connection"),
        altitude_m=section.number("altitude_m", VehicleConfig.altitude_m, positive=True, maximum=100.0),
        speed_mps=section.number("speed_mps", VehicleConfig.speed_mps, positive=True, maximum=20.0),
        radius_m=section.number("radius_m", VehicleConfig.radius_m, positive=True, maximum=5.0),
        estimate_drift_mps=section.number("estimate_drift_mps", VehicleConfig.estimate_drift_mps, minimum=0.0,
                                          maximum=1.0),
        signing_key_file=_signing_key_file(section),
    )
    section.finish()
    return config


def _signing_key_file(section: _Section) -> Path | None:
    """``vehicle.signing_key_file``, relative to the mission file; checked now, read at connect time."""
    from common.signing import load_signing_key

    path = section.path_text("signing_key_file")
    if path is None:
        return None
    try:
        load_signing_key(path)
    except InputError as error:
        raise section.error("signing_key_file", f"{path}: {error.message}") from None
    return path


def _safety(section: _Section, world: Any, vehicle: VehicleConfig) -> SafetyConfig:
    has_geofence = section.has("geofence") or world is not None
    geofence = _geofence(section.section("geofence"), world) if has_geofence else None
    config = SafetyConfig(  # the defaults are SafetyConfig's own
        standoff_m=section.number("standoff_m", SafetyConfig.standoff_m, positive=True, maximum=20.0),
        max_speed_mps=section.number("max_speed_mps", SafetyConfig.max_speed_mps, positive=True, maximum=20.0),
        geofence=geofence,
        min_battery_pct=section.number("min_battery_pct", SafetyConfig.min_battery_pct, minimum=0.0, maximum=100.0),
        link_timeout_s=section.number("link_timeout_s", SafetyConfig.link_timeout_s, positive=True, maximum=60.0),
        link_ride_out_s=(section.number("link_ride_out_s", positive=True, maximum=60.0)
                         if section.has("link_ride_out_s") else None),
        hold_s=section.number("hold_s", SafetyConfig.hold_s, minimum=0.0, maximum=60.0),
        on_fault=section.word("on_fault", SafetyConfig.on_fault, choices=FAULT_ACTIONS),
    )
    if geofence is not None and vehicle.altitude_m >= geofence.ceiling_m:
        raise section.error("geofence", f"vehicle.altitude_m {vehicle.altitude_m:g} is not below the "
                                        f"geofence ceiling {geofence.ceiling_m:g}")
    section.finish()
    return config


def _geofence(section: _Section, world: Any) -> Geofence:
    """The mission's geofence; fields it leaves out default to the world's arena."""
    arena = world.arena if world is not None else None
    defaults = {}
    if arena is not None:
        defaults = {"north_min_m": arena.north_min, "north_max_m": arena.north_max,
                    "east_min_m": arena.east_min, "east_max_m": arena.east_max,
                    "ceiling_m": arena.ceiling_m}
    values = {key: section.number(key, defaults.get(key), required=key not in defaults)
              for key in ("north_min_m", "north_max_m", "east_min_m", "east_max_m", "ceiling_m")}
    for low, high in (("north_min_m", "north_max_m"), ("east_min_m", "east_max_m")):
        if values[low] >= values[high]:
            raise section.error(high, f"must be greater than {low} ({values[low]:g})")
    if values["ceiling_m"] <= 0:
        raise section.error("ceiling_m", "must be greater than 0")
    section.finish()
    return Geofence(**values)


def _planner(section: _Section) -> PlannerConfig:
    steps_value = section.raw("sampling_steps")
    if steps_value is not None and (isinstance(steps_value, bool) or not isinstance(steps_value, int)
                                    or not 1 <= steps_value <= 1000):
        raise section.error("sampling_steps", f"must be a whole number from 1 to 1000, not {_describe(steps_value)}")
    config = PlannerConfig(  # the defaults are PlannerConfig's own
        kind=section.word("kind", PlannerConfig.kind, choices=PLANNERS),
        transit=section.word("transit", PlannerConfig.transit, choices=TRANSITS),
        replan_period_s=section.number("replan_period_s", PlannerConfig.replan_period_s, positive=True,
                                       maximum=60.0),
        replan_goal_moved_m=section.number("replan_goal_moved_m", PlannerConfig.replan_goal_moved_m,
                                           positive=True, maximum=10.0),
        sampling_steps=steps_value,
    )
    section.finish()
    return config


def _perception(section: _Section) -> PerceptionConfig:
    # The defaults are PerceptionConfig's own.
    detector = section.word("detector", PerceptionConfig.detector, choices=DETECTORS)
    weights = section.path_text("weights")
    if weights is not None and not weights.is_file():
        raise section.error("weights", f"no weights file at {weights}")
    config = PerceptionConfig(
        detector=detector,
        confidence_min=section.number("confidence_min", PerceptionConfig.confidence_min, minimum=0.0,
                                      maximum=1.0),
        weights=weights,
        coast_s=section.number("coast_s", PerceptionConfig.coast_s, minimum=0.0, maximum=120.0),
        match_radius_m=section.number("match_radius_m", PerceptionConfig.match_radius_m, positive=True,
                                      maximum=100.0),
    )
    section.finish()
    return config


def _steps(top: _Section, vehicle: VehicleConfig, safety: SafetyConfig,
           sites_ne: dict[str, tuple[float, float]]) -> tuple[Step, ...]:
    raw = top.require("steps")
    if not isinstance(raw, list) or not raw:
        raise top.error("steps", "must be a non-empty list of steps")
    steps: list[Step] = []
    airborne = False
    found_near: dict[str, str] = {}      # role -> the site its latest find step searched
    for index, item in enumerate(raw):
        line = raw.line_of(index) if isinstance(raw, LineList) else top.line_of("steps")
        field = f"steps[{index}]"
        kind, value, value_line = _step_kind(item, top.file, field, line)
        reader = _STEP_READERS[kind]
        step = reader(index, value_line, value, top.file, f"{field}.{kind}", vehicle, safety, sites_ne, found_near)
        if kind in _AIRBORNE_KINDS and not airborne:
            raise InputError(f"'{kind}' needs the vehicle in the air: add a takeoff step before it",
                             file=top.file, line=line, field=field)
        if kind == "takeoff":
            if airborne:
                raise InputError("the vehicle is already in the air", file=top.file, line=line, field=field)
            airborne = True
        elif kind in ("land", "rtl"):
            airborne = False
        steps.append(step)
    return tuple(steps)


def _step_kind(item: Any, file: str, field: str, line: int | None) -> tuple[str, Any, int | None]:
    """A step is a bare word (``takeoff``) or a one-key mapping (``goto: hospital``)."""
    if isinstance(item, str):
        kind, value = item, None
    elif isinstance(item, dict) and len(item) == 1:
        kind, value = next(iter(item.items()))
    else:
        raise InputError(f"must be a step name or a one-key mapping like 'goto: SITE', not {_describe(item)}",
                         file=file, line=line, field=field)
    if kind not in STEP_KINDS:
        raise InputError(f"unknown step {kind!r} (steps: {', '.join(STEP_KINDS)})", file=file, line=line,
                         field=field)
    return str(kind), value, line


def _step_section(value: Any, file: str, field: str, line: int | None, shorthand: str) -> _Section:
    """A step's parameters: a mapping, or one scalar that stands for its ``shorthand`` key."""
    data: Any
    if value is None:
        data = LineDict()
    elif isinstance(value, dict):
        data = value
    else:
        data = LineDict({shorthand: value})
        if line is not None:
            data.key_lines[shorthand] = line
    data.line = getattr(data, "line", None) or line
    return _Section(data, file, field, line)


def _site(section: _Section, key: str, sites_ne: dict[str, tuple[float, float]]) -> str:
    site = section.text(key, required=True)
    if site not in sites_ne:
        known = ", ".join(sorted(sites_ne)) or "none: give the mission a world or a sites mapping"
        raise section.error(key, f"unknown site {site!r} (known sites: {known})")
    return site


def _takeoff(index, line, value, file, field, vehicle, safety, sites_ne, found_near) -> Step:
    section = _step_section(value, file, field, line, "altitude_m")
    altitude_m = section.number("altitude_m", vehicle.altitude_m, positive=True, maximum=100.0)
    if safety.geofence is not None and altitude_m >= safety.geofence.ceiling_m:
        raise section.error("altitude_m", f"must be below the geofence ceiling {safety.geofence.ceiling_m:g}")
    section.finish()
    return TakeoffStep(index, line, altitude_m=altitude_m)


def _goto(index, line, value, file, field, vehicle, safety, sites_ne, found_near) -> Step:
    section = _step_section(value, file, field, line, "site")
    site = _site(section, "site", sites_ne)
    via = section.raw("via", [])
    if not isinstance(via, list) or not all(
            isinstance(p, list) and len(p) == 2
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in p) for p in via):
        raise section.error("via", "must be a list of [north_m, east_m] points")
    section.finish()
    return GotoStep(index, line, site=site, via_ne=tuple((float(n), float(e)) for n, e in via))


def _find(index, line, value, file, field, vehicle, safety, sites_ne, found_near) -> Step:
    section = _step_section(value, file, field, line, "role")
    role = section.word("role")
    near = _site(section, "near", sites_ne)
    timeout_s = section.number("timeout_s", 60.0, positive=True, maximum=3600.0)
    section.finish()
    found_near[role] = near
    return FindStep(index, line, role=role, near=near, timeout_s=timeout_s)


def _approach(index, line, value, file, field, vehicle, safety, sites_ne, found_near) -> Step:
    section = _step_section(value, file, field, line, "target")
    target = section.word("target")
    if target not in found_near:
        raise section.error("target", f"no earlier find step looks for {target!r}")
    standoff_m = section.number("standoff_m", safety.standoff_m, positive=True, maximum=20.0)
    if standoff_m < safety.standoff_m:
        raise section.error("standoff_m", f"{standoff_m:g} is closer than the safety stand-off {safety.standoff_m:g}")
    timeout_s = section.number("timeout_s", 120.0, positive=True, maximum=3600.0)
    section.finish()
    return ApproachStep(index, line, target=target, near=found_near[target], standoff_m=standoff_m,
                        timeout_s=timeout_s)


def _grip(index, line, value, file, field, vehicle, safety, sites_ne, found_near) -> Step:
    section = _step_section(value, file, field, line, "action")
    action = section.text("action", required=True, choices=("grab", "release"))
    section.finish()
    return GripStep(index, line, grab=action == "grab")


def _hold(index, line, value, file, field, vehicle, safety, sites_ne, found_near) -> Step:
    section = _step_section(value, file, field, line, "seconds")
    seconds = section.number("seconds", required=True, positive=True, maximum=3600.0)
    section.finish()
    return HoldStep(index, line, seconds=seconds)


def _no_parameters(step_type: type[Step]) -> Callable[..., Step]:
    def read(index, line, value, file, field, vehicle, safety, sites_ne, found_near) -> Step:
        if value is not None:
            raise InputError("takes no parameters", file=file, line=line, field=field)
        return step_type(index, line)
    return read


_STEP_READERS = {"takeoff": _takeoff, "goto": _goto, "find": _find, "approach": _approach,
                 "grip": _grip, "hold": _hold, "land": _no_parameters(LandStep), "rtl": _no_parameters(RtlStep)}


def _type_name(value: Any) -> str:
    return {dict: "a mapping", LineDict: "a mapping", list: "a list", LineList: "a list",
            str: "a string", bool: "a boolean", int: "a number", float: "a number",
            type(None): "nothing"}.get(type(value), type(value).__name__)


def _describe(value: Any) -> str:
    if isinstance(value, (str, bool, int, float)) and not isinstance(value, type(None)):
        return repr(value)
    return _type_name(value)
