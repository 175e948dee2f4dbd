"""The mission's world frame beside the autopilot's local NED frame.

The autopilot reports and flies positions in its own local NED frame, the frame of its position
estimate. That estimate drifts (a flow sensor's bias, a GNSS solution walking off): after a few
minutes the autopilot's (0, 0) may lie a metre or more from where the mission's sites, fence and
home were surveyed. Whatever measures the drift (the executive matches what its camera sees
against what it saw earlier) sets :attr:`WorldFrame.offset_ne`, and the link then reports every
position in the world frame and turns every position target back into the autopilot's frame, so
nothing above the link needs to know the two differ.

Home is a point the autopilot recorded in its frame as it was then (at arming, or when a ground
station set it): it is carried into the world frame with the offset of the moment it was first
reported, not today's, since the world point it names has not moved.

The offset is horizontal only: height comes from the barometer and the rangefinder, which do
not walk off the way a horizontal estimate does.
"""
from __future__ import annotations

import dataclasses
import threading
from typing import Sequence

import numpy as np

from flight.telemetry import Telemetry


class WorldFrame:
    """``offset_ne``: where the autopilot's estimate puts a point minus where it is in the world (m)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._offset_ne = np.zeros(2)
        self._home: tuple[tuple[float, ...], np.ndarray] | None = None   # (as reported, in the world)

    @property
    def offset_ne(self) -> np.ndarray:
        with self._lock:
            return self._offset_ne.copy()

    @offset_ne.setter
    def offset_ne(self, value: Sequence[float] | np.ndarray) -> None:
        offset = np.asarray(value, dtype=float).reshape(2)
        if not np.all(np.isfinite(offset)):
            raise ValueError(f"the world frame's offset must be finite, got {offset}")
        with self._lock:
            self._offset_ne = offset

    def to_world(self, telemetry: Telemetry) -> Telemetry:
        """``telemetry`` with its positions (the vehicle's, home's) in the world frame."""
        offset = self.offset_ne
        home_ned = self._home_in_world(telemetry.home_ned, offset)
        if not offset.any() and home_ned is telemetry.home_ned:
            return telemetry
        return dataclasses.replace(telemetry, position_ned=_frozen(_shifted(telemetry.position_ned, -offset)),
                                   home_ned=home_ned)

    def _home_in_world(self, home_ned: np.ndarray | None, offset_ne: np.ndarray) -> np.ndarray | None:
        if home_ned is None:
            return None
        reported = tuple(float(v) for v in home_ned)
        with self._lock:
            if self._home is None or self._home[0] != reported:
                self._home = (reported, home_ned if not offset_ne.any() else _frozen(_shifted(home_ned, -offset_ne)))
            return self._home[1]

    def to_autopilot(self, position_ned: Sequence[float] | np.ndarray) -> np.ndarray:
        """A world-frame position as the autopilot's frame has it (what a position target carries)."""
        return _shifted(np.asarray(position_ned, dtype=float), self.offset_ne)


def _shifted(position_ned: np.ndarray, offset_ne: np.ndarray) -> np.ndarray:
    shifted = np.array(position_ned, dtype=float)
    shifted[:2] += offset_ne
    return shifted


def _frozen(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array
