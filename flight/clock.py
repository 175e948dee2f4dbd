"""How fast the vehicle's clock runs against the wall clock.

A real vehicle's ``time_boot_ms`` advances one second per second; a SITL at speed-up K advances
K. Whatever must happen "per second" for the autopilot (the companion heartbeat that feeds
ArduPilot's GCS failsafe, setpoint streams) is paced by this rate, so a dry run at 10x sees the
same traffic per simulated second as a real flight.
"""
from __future__ import annotations

from collections import deque

WINDOW_S = 1.0          # wall seconds of samples the rate is measured over
_MIN_SPAN_S = 0.1       # fewer wall seconds than this give no estimate yet
_SAMPLE_EVERY_S = 0.02  # keep at most one sample per this many wall seconds


class ClockRate:
    """Vehicle seconds per wall second, from (wall, vehicle) time pairs; never below 1."""

    def __init__(self) -> None:
        self._samples: deque[tuple[float, float]] = deque()

    def add(self, wall_s: float, vehicle_s: float) -> None:
        if self._samples and wall_s - self._samples[-1][0] < _SAMPLE_EVERY_S:
            return
        self._samples.append((wall_s, vehicle_s))
        while self._samples and wall_s - self._samples[0][0] > WINDOW_S:
            self._samples.popleft()

    def rate(self, now_wall_s: float) -> float:
        """1.0 until there is a recent second of samples, or when the vehicle went quiet or rebooted."""
        if len(self._samples) < 2 or now_wall_s - self._samples[-1][0] > WINDOW_S:
            return 1.0
        (w0, v0), (w1, v1) = self._samples[0], self._samples[-1]
        if w1 - w0 < _MIN_SPAN_S:
            return 1.0
        return max(1.0, (v1 - v0) / (w1 - w0))
