"""EndFlight's move over clear floor before a LAND ends once over the spot, or after the time the
move takes: a vehicle the wind holds off the spot lands rather than hover until the battery goes."""
from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from mission import blackboard as bb
from mission.behaviours.vehicle import LAND_MOVE_SPARE_S, EndFlight
from mission.context import MissionContext
from mission.loader import load_mission

from conftest import vehicle_board

SPOT_NED = np.array([1.0, 0.0, -1.5])
HELD_OFF_NED = np.array([0.7, 0.0, -1.5])      # where the wind holds it: 0.3 m short of the spot


class _Link:
    def __init__(self) -> None:
        self.targets: list[np.ndarray] = []
        self.lands = 0

    def send_position_target_ned(self, position_ned, yaw_rad=None, velocity_ned=None) -> None:
        self.targets.append(np.asarray(position_ned, dtype=float))

    def retrying(self, call, **kwargs):
        return call()

    def land(self) -> None:
        self.lands += 1


class _Streamer:
    def stop(self, hold: bool = True) -> None:
        pass


@pytest.fixture
def board():
    return vehicle_board(ARMED=True, MODE="GUIDED", LINK_OK=True, POSITION_NED=[0.0, 0.0, -1.5],
                         VELOCITY_NED=[0.0, 0.0, 0.0], TIME_S=100.0)


def test_a_landing_move_the_wind_holds_short_of_its_spot_lands_after_its_time(board, monkeypatch) -> None:
    mission = load_mission("missions/accident_response.yaml")
    link = _Link()
    ctx = MissionContext(mission, link=link, streamer=_Streamer(), planner=None)
    monkeypatch.setattr(EndFlight, "_landing_spot", lambda self: SPOT_NED.copy())
    land = EndFlight(ctx, "LAND")
    land.setup()
    land.tick_once()
    assert land.status == Status.RUNNING and land.feedback_message == "moving over clear floor to land"
    board.set(bb.POSITION_NED, HELD_OFF_NED.tolist())
    move_s = 1.0 / mission.vehicle.speed_mps + LAND_MOVE_SPARE_S
    for t_s in np.arange(100.1, 100.0 + move_s - 0.1, 1.0):     # still moving while the move may take
        board.set(bb.TIME_S, float(t_s))
        land.tick_once()
        assert land.feedback_message == "moving over clear floor to land"
    board.set(bb.TIME_S, 100.0 + move_s + 0.1)
    deadline_s = 100.0 + move_s + 5.0
    while link.lands == 0 and board.get(bb.TIME_S) < deadline_s:
        board.set(bb.TIME_S, board.get(bb.TIME_S) + 0.1)
        land.tick_once()
    ctx.workers.shutdown(wait=True)
    assert link.lands == 1
    assert all(np.allclose(target, SPOT_NED) for target in link.targets)
