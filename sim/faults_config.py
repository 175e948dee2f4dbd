"""Fault injection as declared in YAML: parsed, checked and turned into the simulator's hooks.

A ``faults:`` mapping (in a mission file, or a profile file of its own; format in
``docs/FAULTS.md``) says what goes wrong in a dry run: camera dropouts, detector misses and
false positives, extra occluders, people who walk, MAVLink packet loss and blackouts, commands
the autopilot rejects, position-estimate drift, battery sag and wind. :func:`parse_faults`
checks it (an :class:`~common.errors.InputError` names file, line and field) and draws every
random choice from one seed, so a (faults, seed) pair always gives the same :class:`FaultPlan`.

The plan then yields the pieces the dry run wires in: :meth:`FaultPlan.sitl_faults` for the
built-in SITL, :meth:`FaultPlan.apply_to_world` for the world, :meth:`FaultPlan.camera` for
the simulated camera, :meth:`FaultPlan.oracle_noise` for the oracle detector's misses and false
positives (with the oracle's own confidences), :meth:`FaultPlan.sitl_params` for the
autopilot's parameters.

Named profiles (:data:`PROFILES`): ``none``; ``default``, a realistic flight with the failure
causes the HumanDiffusion field trials report (perception loss, controller tracking errors
from wind and a drifting estimate, communication dropouts); ``harsh``, several times worse;
``radio``, only the link's blackouts (up to 3 s) and packet loss.
"""
from __future__ import annotations

import dataclasses
import math
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from common.errors import InputError
from common.yamlsource import LineDict, load_yaml
from sim.camera_faults import CameraFaults
from sim.sitl.faults import SitlFaults

Window = tuple[float, float]

# Every key a ``faults:`` mapping may hold, per section.
_TOP_KEYS = ("seed", "perception", "occluders", "walkers", "link", "rejected_commands",
             "position_drift", "battery", "wind")
_PERCEPTION_KEYS = ("dropouts_s", "miss_probability", "false_positives_per_frame")
_LINK_KEYS = ("packet_loss_pct", "blackouts_s")
_REJECT_KEYS = ("command", "result", "windows_s")
_DRIFT_KEYS = ("rate_ned_mps", "rate_mps", "windows_s")
_BATTERY_KEYS = ("sag_v", "windows_s", "capacity_mah")
_WIND_KEYS = ("velocity_ned_mps", "speed_mps", "windows_s")
_WALKER_KEYS = ("person", "path_ned", "speed_mps", "start_s", "loop")
_RANDOM_WINDOW_KEYS = ("count", "duration_s", "within_s")
MAX_WINDOWS = 100

PROFILES: dict[str, dict] = {
    "none": {},
    # Realistic: a few seconds of camera loss, a noisier detector, a short radio blackout and a
    # little packet loss, a light breeze from a random direction and a slowly drifting estimate.
    "default": {
        "perception": {"dropouts_s": {"count": 2, "duration_s": [0.5, 2.0], "within_s": [15, 240]},
                       "miss_probability": 0.1, "false_positives_per_frame": 0.05},
        "link": {"packet_loss_pct": 2.0,
                 "blackouts_s": {"count": 1, "duration_s": [0.3, 1.0], "within_s": [15, 240]}},
        "position_drift": {"rate_mps": 0.005},
        "wind": {"speed_mps": 0.3},
        "battery": {"sag_v": 0.2},
    },
    # Several times the default, a command refused now and then and a longer blackout.
    "harsh": {
        "perception": {"dropouts_s": {"count": 4, "duration_s": [1.0, 4.0], "within_s": [15, 240]},
                       "miss_probability": 0.3, "false_positives_per_frame": 0.3},
        "link": {"packet_loss_pct": 10.0,
                 "blackouts_s": {"count": 2, "duration_s": [0.5, 3.0], "within_s": [15, 240]}},
        "rejected_commands": [{"command": "MAV_CMD_SET_MESSAGE_INTERVAL", "result": "MAV_RESULT_UNSUPPORTED"}],
        "position_drift": {"rate_mps": 0.02},
        "wind": {"speed_mps": 1.0},
        "battery": {"sag_v": 0.6},
    },
    # Only the radio: the blackouts of an ordinary field link (up to 3 s, three in a flight) and
    # 5% packet loss. They are shorter than ArduCopter's FS_GCS_TIMEOUT, so they must cost no mission.
    "radio": {
        "link": {"packet_loss_pct": 5.0,
                 "blackouts_s": {"count": 3, "duration_s": [0.5, 3.0], "within_s": [15, 240]}},
    },
}


@dataclass(frozen=True)
class RejectedCommand:
    command_id: int
    result: int
    windows_s: tuple[Window, ...] | None      # None: for the whole flight


@dataclass(frozen=True)
class Walker:
    """Make a world's person walk: the world-file fields of :class:`sim.world.Person`."""

    person: str
    path_ned: tuple[tuple[float, float, float], ...]
    speed_mps: float
    start_s: float = 0.0
    loop: bool = False


@dataclass(frozen=True)
class FaultPlan:
    """Every fault of one run, all random choices made (times in simulated seconds)."""

    seed: int = 0
    source: str = "<faults>"
    dropouts_s: tuple[Window, ...] = ()
    miss_probability: float | None = None            # None: the oracle detector's own figure
    false_positives_per_frame: float | None = None
    occluders: tuple[dict, ...] = ()
    walkers: tuple[Walker, ...] = ()
    packet_loss: float = 0.0
    blackouts_s: tuple[Window, ...] = ()
    rejected: tuple[RejectedCommand, ...] = ()
    drift_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    drift_windows_s: tuple[Window, ...] | None = None
    battery_sag_v: float = 0.0
    sag_windows_s: tuple[Window, ...] | None = None
    battery_capacity_mah: float | None = None
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wind_windows_s: tuple[Window, ...] | None = None

    @property
    def empty(self) -> bool:
        return self == FaultPlan(seed=self.seed, source=self.source)

    def sitl_faults(self) -> "ScheduledFaults":
        """The built-in SITL's fault hooks (pass as ``SitlAutopilot(faults=...)``)."""
        return ScheduledFaults(self)

    def sitl_params(self) -> dict[str, float]:
        return {} if self.battery_capacity_mah is None else {"BATT_CAPACITY": self.battery_capacity_mah}

    def camera(self) -> CameraFaults:
        return CameraFaults(self.dropouts_s)

    def oracle_noise(self) -> Any:
        """The oracle detector's noise with this plan's misses and false positives (None: unchanged)."""
        from perception.detectors.oracle import OracleNoise
        changes = {name: value for name, value in (("miss_probability", self.miss_probability),
                                                   ("false_positives_per_frame", self.false_positives_per_frame))
                   if value is not None}
        return dataclasses.replace(OracleNoise(), **changes) if changes else None

    def apply_to_world(self, world: Any) -> Any:
        """``world`` with the extra occluders and walking people (checked like a world file)."""
        if not self.occluders and not self.walkers:
            return world
        from sim.world import parse_world, world_to_data
        data = world_to_data(world)
        data["occluders"] = [*data["occluders"], *self.occluders]
        people = {person["name"]: person for person in data["people"]}
        for walker in self.walkers:
            if walker.person not in people:
                raise InputError(f"the world has no person named {walker.person!r}",
                                 file=self.source, field="faults.walkers.person")
            people[walker.person].update(path_ned=[list(p) for p in walker.path_ned],
                                         speed_mps=walker.speed_mps, start_s=walker.start_s,
                                         loop=walker.loop)
        try:
            return parse_world(data, file=str(world.source or "<world>"), default_name=world.name)
        except InputError as error:
            raise InputError(f"with the injected faults, {error.field or 'the world'}: {error.message}",
                             file=self.source, field="faults") from None


class ScheduledFaults(SitlFaults):
    """:class:`SitlFaults` whose drift, sag, wind and rejections follow the plan's time windows."""

    def __init__(self, plan: FaultPlan) -> None:
        super().__init__(drop_outgoing=plan.packet_loss, drop_incoming=plan.packet_loss,
                         blackouts_s=list(plan.blackouts_s), seed=plan.seed)
        self.plan = plan
        self.update(0.0)

    def update(self, t_s: float) -> None:
        plan = self.plan
        zero = (0.0, 0.0, 0.0)
        self.position_drift_ned_mps = plan.drift_ned_mps if _active(plan.drift_windows_s, t_s) else zero
        self.wind_ned_mps = plan.wind_ned_mps if _active(plan.wind_windows_s, t_s) else zero
        self.battery_sag_v = plan.battery_sag_v if _active(plan.sag_windows_s, t_s) else 0.0
        self.reject_commands = {r.command_id: r.result for r in plan.rejected if _active(r.windows_s, t_s)}


def _active(windows_s: tuple[Window, ...] | None, t_s: float) -> bool:
    return windows_s is None or any(start <= t_s < end for start, end in windows_s)


# --- loading ----------------------------------------------------------------------------------

def load_fault_profile(profile: str, seed: int = 0, mission_faults: Any = None,
                       mission_file: str = "<mission>") -> FaultPlan:
    """The plan for ``profile``: a name in :data:`PROFILES`, ``mission`` (the mission's own
    ``faults:`` section, none if it has none) or the path of a YAML file."""
    if profile == "mission":
        return parse_faults(mission_faults or {}, file=mission_file, seed=seed)
    if profile in PROFILES:
        return parse_faults(PROFILES[profile], file=f"<profile {profile}>", seed=seed)
    path = Path(profile)
    if not path.is_file():
        names = ", ".join([*PROFILES, "mission"])
        raise InputError(f"no fault profile {profile!r}: use one of {names} or a YAML file", field="--faults")
    data = load_yaml(path)
    if isinstance(data, dict) and set(data) == {"faults"}:
        data = data["faults"]
    return parse_faults(data, file=str(path), seed=seed)


def parse_faults(data: Any, file: str = "<faults>", seed: int = 0, line: int | None = None) -> FaultPlan:
    """Check a ``faults:`` mapping and draw its random parts from ``seed`` (plus its own ``seed:``)."""
    r = _Reader(file)
    top = r.mapping(data, "faults", _TOP_KEYS, line)
    own_seed = int(r.number(top, "seed", "faults.seed", 0, minimum=0, integer=True))
    rng = random.Random(seed * 1_000_003 + own_seed)
    plan: dict[str, Any] = {"seed": seed * 1_000_003 + own_seed, "source": file}

    perception = r.section(top, "perception", "faults.perception", _PERCEPTION_KEYS)
    plan["dropouts_s"] = r.windows(perception, "dropouts_s", "faults.perception.dropouts_s", rng) or ()
    if "miss_probability" in perception:
        plan["miss_probability"] = r.number(perception, "miss_probability", "faults.perception.miss_probability",
                                            minimum=0.0, maximum=1.0)
    if "false_positives_per_frame" in perception:
        plan["false_positives_per_frame"] = r.number(perception, "false_positives_per_frame",
                                                     "faults.perception.false_positives_per_frame",
                                                     minimum=0.0, maximum=20.0)
    plan["occluders"] = tuple(r.mapping(item, f"faults.occluders[{i}]", None, r.line(top, "occluders"))
                              for i, item in enumerate(r.sequence(top, "occluders", "faults.occluders")))
    plan["walkers"] = tuple(_walker(r, item, i, r.line(top, "walkers"))
                            for i, item in enumerate(r.sequence(top, "walkers", "faults.walkers")))

    link = r.section(top, "link", "faults.link", _LINK_KEYS)
    plan["packet_loss"] = r.number(link, "packet_loss_pct", "faults.link.packet_loss_pct", 0.0,
                                   minimum=0.0, maximum=100.0) / 100.0
    plan["blackouts_s"] = r.windows(link, "blackouts_s", "faults.link.blackouts_s", rng) or ()
    plan["rejected"] = tuple(_rejected(r, item, i, rng, r.line(top, "rejected_commands"))
                             for i, item in enumerate(r.sequence(top, "rejected_commands",
                                                                 "faults.rejected_commands")))

    drift = r.section(top, "position_drift", "faults.position_drift", _DRIFT_KEYS)
    plan["drift_ned_mps"] = r.velocity(drift, "rate_ned_mps", "rate_mps", "faults.position_drift", rng, 1.0)
    plan["drift_windows_s"] = r.windows(drift, "windows_s", "faults.position_drift.windows_s", rng)

    battery = r.section(top, "battery", "faults.battery", _BATTERY_KEYS)
    plan["battery_sag_v"] = r.number(battery, "sag_v", "faults.battery.sag_v", 0.0, minimum=0.0, maximum=5.0)
    plan["sag_windows_s"] = r.windows(battery, "windows_s", "faults.battery.windows_s", rng)
    if "capacity_mah" in battery:
        plan["battery_capacity_mah"] = r.number(battery, "capacity_mah", "faults.battery.capacity_mah",
                                                positive=True, maximum=1e6)

    wind = r.section(top, "wind", "faults.wind", _WIND_KEYS)
    plan["wind_ned_mps"] = r.velocity(wind, "velocity_ned_mps", "speed_mps", "faults.wind", rng, 20.0)
    plan["wind_windows_s"] = r.windows(wind, "windows_s", "faults.wind.windows_s", rng)
    return FaultPlan(**plan)


def _walker(r: "_Reader", data: Any, index: int, line: int | None) -> Walker:
    field_ = f"faults.walkers[{index}]"
    item = r.mapping(data, field_, _WALKER_KEYS, line)
    person = r.require(item, "person", field_)
    if not isinstance(person, str) or not person:
        raise r.error(item, "person", f"{field_}.person", "must be a person's name from the world")
    path = r.require(item, "path_ned", field_)
    if not isinstance(path, list) or not path or len(path) > MAX_WINDOWS:
        raise r.error(item, "path_ned", f"{field_}.path_ned", f"must be a list of 1 to {MAX_WINDOWS} points")
    points = tuple(tuple(r.vector(path, k, f"{field_}.path_ned[{k}]", (2, 3), pad=3)) for k in range(len(path)))
    r.require(item, "speed_mps", field_)
    speed = r.number(item, "speed_mps", f"{field_}.speed_mps", positive=True, maximum=10.0)
    start = r.number(item, "start_s", f"{field_}.start_s", 0.0, minimum=0.0)
    loop = item.get("loop", False)
    if not isinstance(loop, bool):
        raise r.error(item, "loop", f"{field_}.loop", "must be true or false")
    return Walker(person, points, speed, start, loop)  # type: ignore[arg-type]


def _rejected(r: "_Reader", data: Any, index: int, rng: random.Random, line: int | None) -> RejectedCommand:
    field_ = f"faults.rejected_commands[{index}]"
    item = r.mapping(data, field_, _REJECT_KEYS, line)
    command = _enum_value(r, item, "command", f"{field_}.command", "MAV_CMD_", required=True)
    result = _enum_value(r, item, "result", f"{field_}.result", "MAV_RESULT_", default=mavlink.MAV_RESULT_FAILED)
    if result == mavlink.MAV_RESULT_ACCEPTED:
        raise r.error(item, "result", f"{field_}.result", "a rejection cannot be MAV_RESULT_ACCEPTED")
    return RejectedCommand(command, result, r.windows(item, "windows_s", f"{field_}.windows_s", rng))


def _enum_value(r: "_Reader", item: dict, key: str, field_: str, prefix: str, *, required: bool = False,
                default: int | None = None) -> int:
    if key not in item:
        if required:
            raise r.error(item, None, field_, "is required")
        return int(default)  # type: ignore[arg-type]
    value = item[key]
    if isinstance(value, int) and not isinstance(value, bool) and 0 <= value < 65536:
        return value
    if isinstance(value, str):
        name = value if value.startswith(prefix) else prefix + value
        number = getattr(mavlink, name, None)
        if isinstance(number, int):
            return number
    raise r.error(item, key, field_, f"must be a {prefix}* name or number, not {value!r}")


class _Reader:
    """Typed access to line-aware YAML data; every failure names file, line and field."""

    def __init__(self, file: str) -> None:
        self.file = file

    @staticmethod
    def line(container: Any, key: Any) -> int | None:
        line_of = getattr(container, "line_of", None)
        return line_of(key) if line_of is not None else getattr(container, "line", None)

    def error(self, container: Any, key: Any, field_: str, message: str) -> InputError:
        line = self.line(container, key) if key is not None else getattr(container, "line", None)
        return InputError(message, file=self.file, line=line, field=field_)

    def mapping(self, data: Any, field_: str, allowed: tuple[str, ...] | None, line: int | None) -> dict:
        if not isinstance(data, dict):
            raise InputError(f"must be a mapping, not {_kind(data)}", file=self.file,
                             line=getattr(data, "line", line), field=field_)
        for key in data if allowed is not None else ():
            if key not in allowed:
                raise self.error(data, key, f"{field_}.{key}",
                                 f"unknown field (expected one of: {', '.join(allowed)})")
        return data

    def section(self, top: dict, key: str, field_: str, allowed: tuple[str, ...]) -> dict:
        if key not in top or top[key] is None:
            return LineDict()
        return self.mapping(top[key], field_, allowed, self.line(top, key))

    def sequence(self, container: dict, key: str, field_: str) -> list:
        value = container.get(key)
        if value is None:
            return []
        if not isinstance(value, list) or len(value) > MAX_WINDOWS:
            raise self.error(container, key, field_, f"must be a list of at most {MAX_WINDOWS} items")
        return value

    def require(self, container: dict, key: str, field_: str) -> Any:
        if key not in container:
            raise self.error(container, None, f"{field_}.{key}", "is required")
        return container[key]

    def number(self, container: Any, key: Any, field_: str, default: float | None = None, *,
               minimum: float | None = None, maximum: float | None = None, positive: bool = False,
               integer: bool = False) -> float:
        present = key in container if isinstance(container, dict) else True
        value = container[key] if present else default
        if (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
                or (integer and not float(value).is_integer())):
            raise self.error(container, key, field_, f"must be {'an integer' if integer else 'a number'}, "
                                                     f"not {_kind(value)}")
        value = float(value)
        if positive and value <= 0:
            raise self.error(container, key, field_, f"must be greater than 0, not {value:g}")
        if minimum is not None and value < minimum:
            raise self.error(container, key, field_, f"must be at least {minimum:g}, not {value:g}")
        if maximum is not None and value > maximum:
            raise self.error(container, key, field_, f"must be at most {maximum:g}, not {value:g}")
        return value

    def vector(self, container: Any, key: Any, field_: str, lengths: tuple[int, ...], pad: int = 0,
               limit: float = 1e6) -> list[float]:
        value = container[key]
        if not isinstance(value, list) or len(value) not in lengths:
            raise self.error(container, key, field_, f"must be a list of {' or '.join(map(str, lengths))} numbers")
        numbers = [self.number(value, i, f"{field_}[{i}]", minimum=-limit, maximum=limit)
                   for i in range(len(value))]
        return numbers + [0.0] * (pad - len(numbers))

    def velocity(self, section: dict, vector_key: str, speed_key: str, field_: str, rng: random.Random,
                 limit_mps: float) -> tuple[float, float, float]:
        """A fixed NED vector, or a horizontal speed in a direction drawn from the seed."""
        if vector_key in section and speed_key in section:
            raise self.error(section, speed_key, f"{field_}.{speed_key}", f"give {vector_key} or {speed_key}, not both")
        if vector_key in section:
            n, e, d = self.vector(section, vector_key, f"{field_}.{vector_key}", (3,), limit=limit_mps)
            return n, e, d
        speed = self.number(section, speed_key, f"{field_}.{speed_key}", 0.0, minimum=0.0, maximum=limit_mps)
        bearing = rng.uniform(0.0, 2.0 * math.pi)
        return speed * math.cos(bearing), speed * math.sin(bearing), 0.0

    def windows(self, container: dict, key: str, field_: str, rng: random.Random) -> tuple[Window, ...] | None:
        """``[[start_s, end_s], ...]`` or ``{count, duration_s: [min, max], within_s: [from, to]}``
        (that many windows placed at random); absent means None (always on)."""
        if key not in container:
            return None
        value = container[key]
        if isinstance(value, dict):
            spec = self.mapping(value, field_, _RANDOM_WINDOW_KEYS, self.line(container, key))
            count = int(self.number(spec, "count", f"{field_}.count", 1, minimum=0, maximum=MAX_WINDOWS,
                                    integer=True))
            shortest, longest = self._range(spec, "duration_s", f"{field_}.duration_s", (1.0, 1.0))
            earliest, latest = self._range(spec, "within_s", f"{field_}.within_s", (0.0, 300.0))
            windows = []
            for _ in range(count):
                start = rng.uniform(earliest, latest)
                windows.append((start, start + rng.uniform(shortest, longest)))
            return tuple(sorted(windows))
        if not isinstance(value, list) or len(value) > MAX_WINDOWS:
            raise self.error(container, key, field_, f"must be a list of at most {MAX_WINDOWS} "
                                                     "[start_s, end_s] pairs, or {count, duration_s, within_s}")
        windows = []
        for i in range(len(value)):
            start, end = self.vector(value, i, f"{field_}[{i}]", (2,))
            if not 0.0 <= start < end:
                raise self.error(value, i, f"{field_}[{i}]", f"must have 0 <= start < end, not [{start:g}, {end:g}]")
            windows.append((start, end))
        return tuple(windows)

    def _range(self, spec: dict, key: str, field_: str, default: tuple[float, float]) -> tuple[float, float]:
        if key not in spec:
            return default
        low, high = self.vector(spec, key, field_, (2,))
        if not 0.0 <= low <= high:
            raise self.error(spec, key, field_, f"must be [min, max] with 0 <= min <= max, not [{low:g}, {high:g}]")
        return low, high


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return repr(value)
    return {dict: "a mapping", list: "a list", str: f"the text {value!r}"}.get(type(value), type(value).__name__)


def estimate_error_ned(sitl: Any) -> np.ndarray:
    """Where the vehicle really is minus where its autopilot believes it is (the drift)."""
    state = sitl.state
    return np.asarray(state.position_ned, dtype=float) - np.asarray(state.estimated_position_ned, dtype=float)
