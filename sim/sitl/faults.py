"""Fault-injection hooks of the built-in SITL.

A :class:`SitlFaults` instance lives at ``SitlAutopilot.faults`` (or is passed in as
``SitlAutopilot(faults=...)``); change its attributes at any time from any thread (the autopilot
reads them on every loop), or subclass it and change them in :meth:`SitlFaults.update`, which
the vehicle calls on every physics step. Times are simulated seconds.

- ``drop_outgoing`` / ``drop_incoming``: probability of losing each MAVLink packet in that
  direction (the sequence number still advances, so a client sees the gap as loss).
- ``blackouts_s``: ``(start_s, end_s)`` windows in which nothing is sent or received.
- ``reject_commands``: ``{MAV_CMD id: MAV_RESULT}`` answered instead of executing the command.
- ``position_drift_ned_mps``: the estimate (what LOCAL_POSITION_NED reports and the controller
  flies on) walks away from the truth at this rate, so the real vehicle drifts off the target.
- ``battery_sag_v``: volts taken off the pack voltage (reported and used by the failsafes).
- ``wind_ned_mps``: air velocity that drags the vehicle (first-order drag), pushing it off its
  targets as real wind does.
"""
from __future__ import annotations

import random
from dataclasses import dataclass, field


@dataclass
class SitlFaults:
    drop_outgoing: float = 0.0
    drop_incoming: float = 0.0
    blackouts_s: list[tuple[float, float]] = field(default_factory=list)
    reject_commands: dict[int, int] = field(default_factory=dict)
    position_drift_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    battery_sag_v: float = 0.0
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    seed: int = 0

    def __post_init__(self) -> None:
        self._rng = random.Random(self.seed)

    def update(self, t_s: float) -> None:
        """Called on every physics step: time-varying faults change their attributes here."""

    def in_blackout(self, t_s: float) -> bool:
        return any(start <= t_s < end for start, end in self.blackouts_s)

    def drops_outgoing(self, t_s: float) -> bool:
        return self.in_blackout(t_s) or (self.drop_outgoing > 0 and self._rng.random() < self.drop_outgoing)

    def drops_incoming(self, t_s: float) -> bool:
        return self.in_blackout(t_s) or (self.drop_incoming > 0 and self._rng.random() < self.drop_incoming)
