"""The crash check: a vehicle whose body touches something falls out of the sky.

ArduCopter disarms when its attitude error says it has hit something ("Crash: Disarming");
in the built-in SITL the world is known, so the check is the touch itself: the body (a sphere
of ``body_radius_m`` round the *true* position, not the drifted estimate) against the world's
obstacles, walls, ceiling, occluders and people (:mod:`sim.clearance`).

Measuring every physics step would cost more than the physics: after each measurement the
next one is put off for as long as the vehicle (and anyone walking) cannot close the gap at
``CLOSING_SPEED_MPS``, so a vehicle in the open is measured a few times a second and one
beside a wall at the physics rate.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.clearance import WorldClearance

# A bound on how fast the gap to anything can shrink: the vehicle's top speed (WPNAV_SPEED's
# range reaches 20 m/s, the missions fly under 2) plus a running person. The vehicle's speed
# is measured each step, so only the margin for people and for what it does between
# measurements is a fixed figure.
CLOSING_SPEED_MARGIN_MPS = 2.0
MAX_INTERVAL_S = 0.5


@dataclass(frozen=True)
class Contact:
    """Where and when the body touched something, and what."""

    time_s: float
    what: str
    position_ned: tuple[float, float, float]


class CrashCheck:
    def __init__(self, world, body_radius_m: float) -> None:
        self.clearance = WorldClearance(world)
        self.body_radius_m = float(body_radius_m)
        self._next_s = 0.0

    def touched(self, now_s: float, position_ned: tuple[float, float, float], speed_mps: float) -> str | None:
        """What the body touches now, if the check falls due; None otherwise."""
        if now_s < self._next_s:
            return None
        point = np.asarray(position_ned, dtype=float)
        nearest = [self.clearance.obstacle(point), self.clearance.person(point, now_s)]
        gap_m, what = min((n.distance_m - self.body_radius_m, n.what) for n in nearest if n is not None)
        if gap_m < 0:
            return what
        self._next_s = now_s + min(MAX_INTERVAL_S, gap_m / (speed_mps + CLOSING_SPEED_MARGIN_MPS))
        return None
