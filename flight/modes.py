"""ArduCopter flight modes and the HEARTBEAT fields that carry them.

ArduCopter reports its mode as ``HEARTBEAT.custom_mode`` (with ``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED``
in ``base_mode``) and takes it back the same way in ``MAV_CMD_DO_SET_MODE`` param 2. The numbers
are pymavlink's ArduCopter table, the same one MAVProxy and MAVExplorer print.
"""
from __future__ import annotations

from pymavlink import mavutil

from flight.connection import mavlink

#: ArduCopter custom mode number by name: GUIDED 4, LOITER 5, RTL 6, LAND 9, BRAKE 17, ...
COPTER_MODES: dict[str, int] = {name: number for number, name in mavutil.mode_mapping_acm.items()}


def mode_number(name: str) -> int:
    """The custom mode number of an ArduCopter mode name (case-insensitive)."""
    try:
        return COPTER_MODES[name.upper()]
    except KeyError:
        known = ", ".join(sorted(COPTER_MODES, key=lambda mode: COPTER_MODES[mode]))
        raise ValueError(f"unknown ArduCopter mode {name!r}; known modes: {known}") from None


def mode_name(custom_mode: int) -> str:
    """The name of an ArduCopter custom mode number, ``MODE(n)`` when it has none."""
    return mavutil.mode_mapping_acm.get(custom_mode, f"MODE({custom_mode})")


def is_armed(base_mode: int) -> bool:
    """Armed is bit 7 (128, ``MAV_MODE_FLAG_SAFETY_ARMED``) of ``HEARTBEAT.base_mode``."""
    return bool(base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
