"""Opening a MAVLink 2 connection from a URL.

The URL forms are pymavlink's (and MAVProxy's ``--master``): ``udpin:HOST:PORT`` (listen),
``udpout:HOST:PORT`` (send first), ``udp:HOST:PORT`` (the legacy listen form), ``tcp:HOST:PORT``
(dial) and a serial device such as ``/dev/ttyACM0`` or ``/dev/ttyACM0,57600``.

MAVLink 2 is chosen before pymavlink loads its dialect (``MAVLINK20``), so every packet we send
is a v2 frame even when this module is imported after someone else imported ``mavutil``.
"""
from __future__ import annotations

import os
import socket
import time

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil  # noqa: E402  (must follow MAVLINK20)
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402, F401  (the dialect, for flight/)

from common.errors import InputError  # noqa: E402
from flight.errors import LinkError  # noqa: E402

_DIALECT = "ardupilotmega"
_NETWORK_PREFIXES = ("udpin:", "udpout:", "udp:", "tcp:")
_DEFAULT_BAUD = 115200
_TCP_RETRY_PERIOD_S = 0.5


def open_connection(url: str, *, source_system: int, source_component: int,
                    timeout_s: float) -> mavutil.mavfile:
    """Open ``url`` as a MAVLink 2 pymavlink connection.

    A malformed URL is bad input (:class:`InputError`); a socket or device that cannot be opened
    within ``timeout_s`` is a :class:`LinkError`.
    """
    mavutil.set_dialect(_DIALECT)  # re-selects v20 if another import loaded v10 first
    device, baud = _parse_url(url)
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            # retries=0: one TCP connect per call; the loop here owns the retry pacing.
            conn = mavutil.mavlink_connection(
                device, baud=baud, source_system=source_system,
                source_component=source_component, input=True, retries=0)
            break
        except (OSError, socket.error) as error:
            if not device.startswith("tcp:") or time.monotonic() > deadline:
                raise LinkError(f"cannot open {url}: {error}") from error
            time.sleep(_TCP_RETRY_PERIOD_S)  # the autopilot may still be starting
    if conn.WIRE_PROTOCOL_VERSION != "2.0":
        raise LinkError(f"{url}: pymavlink did not select MAVLink 2")
    if isinstance(conn, mavutil.mavtcp):
        _reconnect_quietly(conn)
    return conn


def _reconnect_quietly(conn: mavutil.mavtcp) -> None:
    """Make a TCP link redial a restarted autopilot, without pymavlink's prints.

    pymavlink's own ``autoreconnect`` prints to stdout on every try and leaves ``select`` on the
    closed socket's descriptor. Here a lost connection is redialled once per call (the reader
    thread paces the calls), a refused dial raises to the reader, and ``fd`` follows the socket.
    """
    def reconnect() -> None:
        if conn.port is not None:
            conn.port.close()
            conn.port = None
        conn.do_connect()
        conn.fd = conn.port.fileno() if conn.port is not None else None

    def close() -> None:
        if conn.port is not None:
            conn.port.close()

    conn.reconnect = reconnect
    conn.handle_eof = reconnect
    conn.handle_disconnect = reconnect
    conn.close = close


def _parse_url(url: str) -> tuple[str, int]:
    """Split a connection URL into pymavlink's device string and a serial baud rate."""
    if url.startswith(_NETWORK_PREFIXES):
        host_port = url.split(":", 1)[1]
        host, _, port = host_port.rpartition(":")
        if not host or not port.isdigit():
            raise InputError(f"{url!r}: expected HOST:PORT after the scheme", field="connect")
        return url, _DEFAULT_BAUD
    if url.startswith("/dev/") or url.upper().startswith("COM"):
        device, _, baud = url.partition(",")
        if baud and not baud.isdigit():
            raise InputError(f"{url!r}: baud rate after ',' must be a number", field="connect")
        return device, int(baud) if baud else _DEFAULT_BAUD
    raise InputError(f"{url!r}: use udpin:HOST:PORT, udpout:HOST:PORT, udp:HOST:PORT, "
                     "tcp:HOST:PORT or a serial device such as /dev/ttyACM0,57600", field="connect")
