"""MAVLink 2 signing on the built-in SITL, as ArduPilot does it once a key is set.

Every message sent is signed; incoming messages without a valid signature are dropped by the
parser (silently, like ArduPilot), except RADIO_STATUS, which radios cannot sign.
"""
from __future__ import annotations

import time
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

SIGNING_EPOCH_S = 1420070400          # MAVLink signing timestamps count from 2015-01-01
UNSIGNED_ALLOWED = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS})


def enable_signing(mav: Any, secret_key: bytes, link_id: int = 0) -> None:
    """Sign what ``mav`` (a pymavlink ``MAVLink``) sends and refuse what is not signed with the key."""
    signing = mav.signing
    signing.secret_key = bytes(secret_key)
    signing.sign_outgoing = True
    signing.link_id = link_id
    # 10 microsecond units since the signing epoch; receivers reject timestamps far behind theirs
    signing.timestamp = int(max(time.time() - SIGNING_EPOCH_S, 0) * 100_000)
    signing.allow_unsigned_callback = lambda _mav, message_id: message_id in UNSIGNED_ALLOWED
