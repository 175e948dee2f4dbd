"""A ``.tlog`` recorder: every MAVLink packet, both directions, as MAVProxy writes them.

Each record is the wall-clock time as 8 bytes of big-endian microseconds since the Unix epoch,
followed by the packet's raw bytes. That is what ``mavutil.mavlink_connection(path)``,
``mavlogdump.py`` and MAVExplorer read; received and sent packets are told apart by their
source system/component ids.
"""
from __future__ import annotations

import struct
import threading
import time
from pathlib import Path

_TIMESTAMP = struct.Struct(">Q")


class TlogWriter:
    """Appends packets to a tlog file; safe to call from the reader and sender threads at once."""

    def __init__(self, path: Path) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._file = open(path, "wb")
        self._lock = threading.Lock()

    def write(self, packet: bytes, time_s: float | None = None) -> None:
        """Record one raw packet stamped with ``time_s`` (default: now)."""
        usec = int((time.time() if time_s is None else time_s) * 1e6)
        with self._lock:
            if self._file.closed:
                return  # a packet racing close() is dropped rather than raising in a thread
            self._file.write(_TIMESTAMP.pack(usec) + bytes(packet))

    def flush(self) -> None:
        with self._lock:
            if not self._file.closed:
                self._file.flush()

    def close(self) -> None:
        with self._lock:
            self._file.close()
