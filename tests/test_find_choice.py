"""Whom a find step takes: the person nearest the site the camera has seen, never another role's."""
from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Access, Status

from mission import blackboard as bb
from mission.behaviours.decorators import StepResult
from mission.behaviours.find import PREFER_S, TargetTracked
from mission.context import MissionContext, SimulatedClock
from mission.loader import load_mission
from mission.people import Place
from mission.schema import GripStep

NOW_S = 100.0
SITE_NE = (5.0, 0.0)


class _Link:
    def __init__(self) -> None:
        self.targets: list[tuple[np.ndarray, float | None]] = []
        self.link_lost = False

    def send_position_target_ned(self, position_ned, yaw_rad=None, velocity_ned=None) -> None:
        self.targets.append((np.asarray(position_ned, dtype=float), yaw_rad))


@pytest.fixture
def board():
    py_trees.blackboard.Blackboard.clear()
    client = py_trees.blackboard.Client(name="test")
    for key in (*bb.VEHICLE_KEYS, bb.target_key("doctor"), bb.target_key("victim"), bb.LOOK_FOR):
        client.register_key(key=key, access=Access.WRITE)
    client.set(bb.TIME_S, NOW_S)
    client.set(bb.POSITION_NED, [0.0, 0.0, -1.5])
    client.set(bb.LOOK_FOR, {"role": "doctor", "near_ne": list(SITE_NE), "radius_m": 6.0})
    client.set(bb.target_key("doctor"), {"state": "tracking", "goal_ned": [5.0, 4.0, 0.0], "last_seen_s": NOW_S})
    return client


def _context(*people_ne) -> tuple[MissionContext, _Link]:
    link = _Link()
    ctx = MissionContext(load_mission("missions/accident_response.yaml"), link=link)
    ctx.clock = SimulatedClock(lambda: NOW_S)
    ctx.people.places = [Place(np.asarray(ne, dtype=float), NOW_S - 1.0, hits=8) for ne in people_ne]
    return ctx, link


def _tick(behaviour) -> Status:
    behaviour.tick_once()
    return behaviour.status


def test_someone_seen_nearer_the_site_is_turned_to_and_taken(board):
    ctx, link = _context([5.0, 4.0], [5.5, 0.5])       # the track's person, and someone nearer the site
    tracked = TargetTracked(ctx, "doctor", SITE_NE)
    assert _tick(tracked) == Status.RUNNING
    assert board.get(bb.LOOK_FOR)["prefer_ne"] == [5.5, 0.5]
    held_ned, yaw_rad = link.targets[-1]
    assert np.allclose(held_ned, [0.0, 0.0, -1.5]) and yaw_rad == pytest.approx(np.arctan2(0.5, 5.5))
    # the perception has them now: the find is done, and asks for nobody by place any more
    board.set(bb.target_key("doctor"), {"state": "tracking", "goal_ned": [5.5, 0.45, 0.0], "last_seen_s": NOW_S})
    assert _tick(tracked) == Status.SUCCESS
    assert board.get(bb.LOOK_FOR)["prefer_ne"] is None


def test_someone_not_seen_again_is_passed_over_after_a_while(board):
    ctx, _ = _context([5.0, 4.0], [5.5, 0.5])
    tracked = TargetTracked(ctx, "doctor", SITE_NE)
    assert _tick(tracked) == Status.RUNNING
    board.set(bb.TIME_S, NOW_S + PREFER_S + 1.0)
    assert _tick(tracked) == Status.SUCCESS
    assert _tick(tracked) == Status.SUCCESS      # passed over for good, not looked for again


def test_another_roles_person_and_someone_hardly_nearer_do_not_count(board):
    board.set(bb.target_key("victim"), {"state": "lost", "goal_ned": [5.5, 0.5, 0.0]})
    ctx, _ = _context([5.0, 4.0], [5.5, 0.5], [5.0, 3.3])
    assert _tick(TargetTracked(ctx, "doctor", SITE_NE)) == Status.SUCCESS
    # without the site (the approach's own check), the track is all there is
    ctx, _ = _context([5.5, 0.5])
    assert _tick(TargetTracked(ctx, "doctor")) == Status.SUCCESS


def test_a_step_that_looks_for_nobody_stops_the_last_track(board):
    ctx, _ = _context()
    mission = ctx.mission
    grip = next(step for step in mission.steps if isinstance(step, GripStep))
    step = StepResult(py_trees.behaviours.Success("grab"), ctx, grip)
    step.tick_once()
    assert board.get(bb.LOOK_FOR) is None
