"""ArduCopter flight-mode numbers and the HEARTBEAT ``base_mode`` bits ArduCopter reports with them."""
from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

STABILIZE, ACRO, ALT_HOLD, AUTO, GUIDED, LOITER, RTL, LAND, POSHOLD, BRAKE, SMART_RTL = 0, 1, 2, 3, 4, 5, 6, 9, 16, 17, 21

MODE_NAMES: dict[int, str] = {
    STABILIZE: "STABILIZE", ACRO: "ACRO", ALT_HOLD: "ALT_HOLD", AUTO: "AUTO", GUIDED: "GUIDED",
    LOITER: "LOITER", RTL: "RTL", LAND: "LAND", POSHOLD: "POSHOLD", BRAKE: "BRAKE", SMART_RTL: "SMART_RTL",
}

# ArduCopter sets MAV_MODE_FLAG_GUIDED_ENABLED in the modes that fly to positions by themselves;
# the reference session shows base_mode 89/217 in GUIDED, RTL and LAND, 81 in STABILIZE.
_GUIDED_FLAG_MODES = frozenset({AUTO, GUIDED, LOITER, RTL, LAND, POSHOLD, BRAKE, SMART_RTL})
# Modes that need a position estimate to be entered while armed (Mode::requires_GPS()).
POSITION_MODES = frozenset({AUTO, GUIDED, LOITER, RTL, POSHOLD, BRAKE, SMART_RTL})
# Modes ArduCopter refuses to arm in (Mode::allows_arming(); AUTO needs AUTO_OPTIONS).
NOT_ARMABLE_MODES = frozenset({AUTO, RTL, LAND, SMART_RTL})


def base_mode(custom_mode: int, armed: bool) -> int:
    """``base_mode`` as ArduCopter computes it: custom-mode, stabilize and manual-input always set."""
    flags = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
             | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
    if custom_mode in _GUIDED_FLAG_MODES:
        flags |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return flags


def mode_name(custom_mode: int) -> str:
    return MODE_NAMES.get(custom_mode, f"MODE({custom_mode})")
