"""The track the vehicle reported, read out of a flight's ``telemetry.tlog``.

The tlog holds both directions of the link; ``LOCAL_POSITION_NED`` only ever comes from the
vehicle, and its ``time_boot_ms`` is the vehicle clock that the status log's ``time_s`` runs on.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

import flight.connection  # noqa: F401  (selects MAVLink 2 before pymavlink loads its dialect)
from common.errors import InputError
from pymavlink import mavutil


@dataclass(frozen=True)
class Track:
    time_s: np.ndarray          # vehicle time of each sample, seconds
    position_ned: np.ndarray    # N×3, metres

    @classmethod
    def empty(cls) -> "Track":
        return cls(np.zeros(0), np.zeros((0, 3)))

    def __len__(self) -> int:
        return len(self.time_s)

    def position_at(self, time_s: float) -> np.ndarray | None:
        """The position at ``time_s`` (linear between samples), None with an empty track."""
        if not len(self):
            return None
        return np.array([np.interp(time_s, self.time_s, self.position_ned[:, axis]) for axis in range(3)])


def read_track(path: Path) -> Track:
    """Every ``LOCAL_POSITION_NED`` in the tlog, in time order."""
    try:
        log = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    except OSError as error:
        raise InputError(f"cannot read: {error.strerror}", file=path) from None
    times_s, positions = [], []
    try:
        while (message := log.recv_match(type="LOCAL_POSITION_NED")) is not None:
            times_s.append(message.time_boot_ms / 1000.0)
            positions.append((message.x, message.y, message.z))
    finally:
        log.close()
    order = np.argsort(times_s, kind="stable")
    return Track(np.asarray(times_s, dtype=float)[order],
                 np.asarray(positions, dtype=float).reshape(-1, 3)[order])
