"""The parameters the built-in SITL honours, with ArduCopter's names, defaults and wire types.

Names, values and ``MAV_PARAM_TYPE`` come from the reference ArduCopter session's parameter
dump (4.7.0-dev, ``copter.parm``), except where noted: ``FS_GCS_ENABLE`` boots at 0 as in
ArduCopter (the reference session set it to 1 itself), ``GRIP_ENABLE``/``GRIP_TYPE`` boot at 1 as
the reference set them at boot. Units are ArduPilot's (cm, cm/s, cdeg, mAh, ...): clients that
read or write them see exactly what a real ArduCopter shows.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator, Mapping

# MAV_PARAM_TYPE values ArduPilot uses on the wire.
INT8, INT16, INT32, REAL32 = 2, 4, 6, 9

# (name, default, MAV_PARAM_TYPE), in the order PARAM_REQUEST_LIST sends them.
PARAM_TABLE: tuple[tuple[str, float, int], ...] = (
    ("ANGLE_MAX", 3000, INT16),
    ("ARMING_CHECK", 1, INT32),
    ("BATT_ARM_VOLT", 0, REAL32),
    ("BATT_CAPACITY", 3300, INT32),
    ("BATT_CRT_MAH", 0, REAL32),
    ("BATT_CRT_VOLT", 0, REAL32),
    ("BATT_FS_CRT_ACT", 0, INT8),
    ("BATT_FS_LOW_ACT", 0, INT8),
    ("BATT_LOW_MAH", 0, REAL32),
    ("BATT_LOW_TIMER", 10, INT8),
    ("BATT_LOW_VOLT", 10.5, REAL32),
    ("BATT_MONITOR", 4, INT8),
    ("DISARM_DELAY", 10, INT8),
    ("EK3_SRC1_POSXY", 3, INT8),
    ("FENCE_ACTION", 1, INT8),
    ("FENCE_ALT_MAX", 100, REAL32),
    ("FENCE_ALT_MIN", -10, REAL32),
    ("FENCE_ENABLE", 0, INT8),
    ("FENCE_MARGIN", 2, REAL32),
    ("FENCE_RADIUS", 150, REAL32),
    ("FENCE_TYPE", 7, INT8),
    ("FRAME_CLASS", 1, INT8),
    ("FRAME_TYPE", 0, INT8),
    ("FS_GCS_ENABLE", 0, INT8),
    ("FS_GCS_TIMEOUT", 5, REAL32),
    ("FS_OPTIONS", 16, INT32),
    ("GRIP_AUTOCLOSE", 0, REAL32),
    ("GRIP_ENABLE", 1, INT8),
    ("GRIP_GRAB", 1900, INT16),
    ("GRIP_NEUTRAL", 1500, INT16),
    ("GRIP_REGRAB", 0, INT8),
    ("GRIP_RELEASE", 1100, INT16),
    ("GRIP_TYPE", 1, INT8),
    ("GUID_OPTIONS", 0, INT32),
    ("GUID_TIMEOUT", 3, REAL32),
    ("LAND_ALT_LOW", 1000, INT16),
    ("LAND_SPEED", 50, INT16),
    ("LAND_SPEED_HIGH", 0, INT16),
    ("MAV_GCS_SYSID", 255, INT16),
    ("PILOT_SPEED_UP", 250, INT16),
    ("PSC_JERK_XY", 5, REAL32),
    ("PSC_POSXY_P", 1, REAL32),
    ("PSC_POSZ_P", 1, REAL32),
    ("PSC_VELXY_I", 1, REAL32),
    ("PSC_VELXY_IMAX", 1000, REAL32),
    ("PSC_VELXY_P", 2, REAL32),
    ("PSC_VELZ_P", 5, REAL32),
    ("RTL_ALT", 1500, INT32),
    ("RTL_ALT_FINAL", 0, INT16),
    ("RTL_CLIMB_MIN", 0, INT16),
    ("RTL_CONE_SLOPE", 3, REAL32),
    ("RTL_LOIT_TIME", 5000, INT32),
    ("RTL_SPEED", 0, INT16),
    ("SERVO8_FUNCTION", 28, INT16),
    ("SERVO8_MAX", 1900, INT16),
    ("SERVO8_MIN", 1100, INT16),
    ("SERVO8_TRIM", 1500, INT16),
    ("SIM_BATT_VOLTAGE", 12.6, REAL32),
    ("SRTL_ACCURACY", 2, REAL32),
    ("SRTL_OPTIONS", 0, INT32),
    ("SRTL_POINTS", 300, INT16),
    ("SYSID_THISMAV", 1, INT16),
    ("VISO_TYPE", 0, INT8),
    ("WPNAV_ACCEL", 250, REAL32),
    ("WPNAV_ACCEL_Z", 100, REAL32),
    ("WPNAV_RADIUS", 200, REAL32),
    ("WPNAV_SPEED", 1000, REAL32),
    ("WPNAV_SPEED_DN", 150, REAL32),
    ("WPNAV_SPEED_UP", 250, REAL32),
    ("WP_YAW_BEHAVIOR", 2, INT8),
)

# Integer types wrap and truncate on the vehicle; keep the same ranges so a client sees the
# value the autopilot really stored.
_INT_RANGE = {INT8: (-128, 127), INT16: (-32768, 32767), INT32: (-2**31, 2**31 - 1)}


@dataclass(frozen=True)
class ParamEntry:
    name: str
    value: float
    param_type: int
    index: int


class ParamStore:
    """Named values with ArduPilot's wire types; unknown names are refused like ArduPilot does."""

    def __init__(self, overrides: Mapping[str, float] | None = None) -> None:
        self._names = [name for name, _, _ in PARAM_TABLE]
        self._types = {name: kind for name, _, kind in PARAM_TABLE}
        self._values = {name: float(value) for name, value, _ in PARAM_TABLE}
        for name, value in (overrides or {}).items():
            if name not in self._values:
                raise KeyError(f"unknown SITL parameter {name!r}")
            self.set(name, value)

    def __contains__(self, name: object) -> bool:
        return name in self._values

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def __len__(self) -> int:
        return len(self._names)

    def set(self, name: str, value: float) -> float:
        """Store ``value`` (truncated to the parameter's integer type) and return what was stored."""
        kind = self._types[name]
        stored = float(value)
        if kind in _INT_RANGE:
            low, high = _INT_RANGE[kind]
            stored = float(min(max(int(stored), low), high))
        self._values[name] = stored
        return stored

    def entry(self, name: str) -> ParamEntry:
        return ParamEntry(name, self._values[name], self._types[name], self._names.index(name))

    def entry_at(self, index: int) -> ParamEntry | None:
        if 0 <= index < len(self._names):
            return self.entry(self._names[index])
        return None

    def __iter__(self) -> Iterator[ParamEntry]:
        for index, name in enumerate(self._names):
            yield ParamEntry(name, self._values[name], self._types[name], index)


def read_param_file(path: str) -> tuple[dict[str, float], list[str]]:
    """A ``.parm`` file (``NAME VALUE`` a line, ``#`` comments, commas allowed as in ArduPilot's
    files): the values this SITL holds, and the names it does not (ArduPilot warns of those and
    carries on, and so does the caller). A malformed line is an :class:`InputError`."""
    from pathlib import Path

    from common.errors import InputError

    known = {name for name, _, _ in PARAM_TABLE}
    values: dict[str, float] = {}
    unknown: list[str] = []
    try:
        lines = Path(path).read_text().splitlines()
    except OSError as error:
        raise InputError(f"cannot read: {error.strerror}", file=path) from None
    for number, line in enumerate(lines, start=1):
        text = line.split("#", 1)[0].replace(",", " ").split()
        if not text:
            continue
        try:
            name, value = text[0].upper(), float(text[1])
        except (IndexError, ValueError):
            raise InputError(f"expected NAME VALUE, got {line.strip()!r}", file=path, line=number) from None
        if name in known:
            values[name] = value
        else:
            unknown.append(name)
    return values, unknown
