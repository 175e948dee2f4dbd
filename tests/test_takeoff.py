"""Take-off on a lossy link: a take-off whose acks were lost until ArduCopter disarmed the
waiting vehicle arms again and goes on; a real refusal of an armed vehicle still fails."""
from __future__ import annotations

from types import SimpleNamespace

import pytest

from flight.errors import CommandRejected
from mission.behaviours.vehicle import Takeoff
from mission.context import MissionContext

from conftest import vehicle_board


class _GroundLink:
    """Arms when asked; refuses the first ``refusals`` take-offs, disarming as DISARM_DELAY does."""

    def __init__(self, refusals: int) -> None:
        self.refusals = refusals
        self.armed = False
        self.arms = 0
        self.takeoffs = 0
        self.time_s = 0.0

    @property
    def telemetry(self):
        return SimpleNamespace(armed=self.armed)

    def vehicle_time_s(self) -> float:
        return self.time_s

    def retrying(self, call, *, what, budget_s, on_retry=None):
        return call()

    def set_mode(self, name: str) -> None:
        pass

    def arm(self) -> None:
        self.armed = True
        self.arms += 1

    def takeoff(self, altitude_m: float) -> None:
        self.takeoffs += 1
        self.time_s += 12.0
        if self.takeoffs <= self.refusals:
            self.armed = False          # left on the ground past DISARM_DELAY
            raise CommandRejected("MAV_CMD_NAV_TAKEOFF", 4, "MAV_RESULT_FAILED", "Disarming motors")


def test_a_take_off_refused_after_an_auto_disarm_arms_again():
    vehicle_board()
    link = _GroundLink(refusals=1)
    Takeoff(MissionContext(SimpleNamespace(), link=link), 1.5)._take_off()
    assert (link.arms, link.takeoffs) == (2, 2) and link.armed


def test_a_take_off_that_keeps_being_refused_gives_up_within_the_budget():
    vehicle_board()
    link = _GroundLink(refusals=100)
    with pytest.raises(CommandRejected):
        Takeoff(MissionContext(SimpleNamespace(), link=link), 1.5)._take_off()
    assert link.takeoffs <= 3      # 12 s a try against a 30 s budget
