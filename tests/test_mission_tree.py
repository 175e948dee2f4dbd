"""The tree every mission gets, ticked without a vehicle: the guards latch, a tripped guard
preempts the steps into the safe state, and find falls back in the documented order."""
from __future__ import annotations

import py_trees
import pytest
from py_trees.common import Access, Status

from mission import blackboard as bb
from mission.behaviours.guards import BatteryAbove, LinkAlive
from mission.context import MissionContext
from mission.loader import load_mission
from mission.tree import FLY_NAME, SAFE_NAME, build_tree


@pytest.fixture
def board():
    py_trees.blackboard.Blackboard.clear()
    client = py_trees.blackboard.Client(name="test")
    for key in (*bb.VEHICLE_KEYS, bb.SAFETY_TRIPPED):
        client.register_key(key=key, access=Access.WRITE)
    client.set(bb.SAFETY_TRIPPED, None)
    client.set(bb.LINK_OK, True)
    client.set(bb.BATTERY_PCT, 80.0)
    return client


@pytest.fixture
def mission():
    return load_mission("missions/accident_response.yaml")


def test_a_guard_latches_once_tripped(board, mission):
    guard = LinkAlive(MissionContext(mission))
    guard.tick_once()
    assert guard.status == Status.SUCCESS
    board.set(bb.LINK_OK, False)
    guard.tick_once()
    board.set(bb.LINK_OK, True)  # the link flickers back: the mission must not resume
    guard.tick_once()
    assert guard.status == Status.FAILURE and board.get(bb.SAFETY_TRIPPED) == "vehicle link lost"


def test_battery_guard_names_the_level(board, mission):
    guard = BatteryAbove(MissionContext(mission), 30)
    board.set(bb.BATTERY_PCT, 29.0)
    guard.tick_once()
    assert guard.status == Status.FAILURE and "29%" in guard.feedback_message


def test_guards_sit_above_the_steps_and_the_safe_state_follows(mission):
    root = build_tree(mission, MissionContext(mission))
    fly, safe = root.children
    assert (fly.name, safe.name) == (FLY_NAME, SAFE_NAME)
    guards, steps = fly.children
    assert [g.name for g in guards.children] == ["Link alive", "Autopilot flying", "Battery above 30%", "Inside geofence"]
    assert steps.children[0].name == "Preflight check"
    hold, leave = safe.children
    assert (hold.name, leave.name) == ("Hold 2 s", "Leave safely")
    home, land_here = leave.children     # home on a planned route and down, or else down where it is
    assert [c.name for c in home.children] == ["Fly home (safe state)", "Land at home (safe state)"]
    assert land_here.name == "Land (safe state)"


def test_find_falls_back_tracked_coast_search_fail(mission):
    root = build_tree(mission, MissionContext(mission))
    in_sight = next(n for n in root.iterate() if n.name == "Doctor in sight")
    assert [c.name for c in in_sight.children] == [
        "Doctor tracked?", "Coast to last known doctor goal", "Search until seen", "Doctor not found"]
    search = in_sight.children[2].decorated
    assert [c.name for c in search.children] == ["Yaw scan", "Expanding square around hospital"]
