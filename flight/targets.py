"""SET_POSITION_TARGET_LOCAL_NED type masks for ArduCopter GUIDED.

ArduCopter reads the mask to decide what the target is: position only, velocity only, or
position with a velocity feed-forward; yaw is followed only when it is not masked out. Accelerations
are always masked (we never command them).
"""
from __future__ import annotations

from flight.connection import mavlink

_POSITION = (mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
             | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE)
_VELOCITY = (mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
             | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE)
_ACCELERATION = (mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
                 | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE)
_YAW = mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
_YAW_RATE = mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE


def type_mask(*, position: bool, velocity: bool, yaw: bool) -> int:
    """The mask that keeps the named fields and ignores the rest (3576: position only, no yaw)."""
    mask = _ACCELERATION | _YAW_RATE
    if not position:
        mask |= _POSITION
    if not velocity:
        mask |= _VELOCITY
    if not yaw:
        mask |= _YAW
    return mask
