"""The depth proximity guard: it measures the person's body in a rendered depth frame, and it
stops an approach whose goal estimate is wrong before the vehicle enters the stand-off."""
from __future__ import annotations

import math
from concurrent.futures import Future

import numpy as np
import py_trees
import pytest
from py_trees.common import Access, Status

from mission import blackboard as bb
from mission.behaviours.approach import ApproachTarget
from mission.context import Frame, MissionContext, SimulatedClock
from mission.loader import load_mission
from mission.planning import ApproachPlan
from mission.proximity import MEMORY_S, DepthProximity, nearest_ahead_m, standing_points_ne
from perception.camera import CameraIntrinsics, CameraMount, camera_pose_from_vehicle
from perception.obstacle_map import ObstacleMap
from sim.render import Renderer
from sim.world import Arena, Person, Site, World
from sim.world_model import Occluder

INTRINSICS = CameraIntrinsics.d455(320, 240)
PERSON_NED = np.array([4.0, 0.0, 0.0])
PERSON = Person("doctor", "doctor", PERSON_NED, heading_rad=math.pi)
NOW_S = 100.0
WORLD = World("proximity", Arena(-5.0, 15.0, -8.0, 8.0, 4.0), np.zeros(3),
              {"doctor": Site("doctor", PERSON_NED)}, people=(PERSON,))


def _frame(vehicle_ned: np.ndarray, time_s: float = 0.0) -> Frame:
    pose = camera_pose_from_vehicle(vehicle_ned, 0.0, 0.0, 0.0, CameraMount())
    shot = Renderer(WORLD, INTRINSICS, seed=0).render(pose, 0.0)
    return Frame(shot.rgb, shot.depth_m, pose, time_s)


def test_the_body_ahead_is_measured_and_what_is_aside_is_not():
    vehicle_ned = np.array([2.0, 0.0, -1.5])
    points_ne = standing_points_ne(_frame(vehicle_ned), INTRINSICS)
    # the body's front is a little nearer than its centre, 2 m away
    assert 1.8 < nearest_ahead_m(points_ne, vehicle_ned, 0.0) < 2.0
    assert nearest_ahead_m(points_ne, vehicle_ned, math.pi / 2) == math.inf


def test_a_hedge_in_front_of_the_person_is_not_a_body_and_the_person_behind_it_is():
    # a hedge 1.2 m high, its near face 1 m in front of the vehicle and its far face 0.6 m in front
    # of the person: it is in the band (a vehicle at 1.5 m flies over it) but reaches nowhere near
    # a standing person's height, so it must not read as a body inside the stand-off
    hedge = Occluder("vegetation", np.array([3.0, 0.0]), np.array([0.8, 3.0, 1.2]))
    world = World("hedge", WORLD.arena, np.zeros(3), WORLD.sites, occluders=(hedge,), people=(PERSON,))
    vehicle_ned = np.array([1.6, 0.0, -1.5])
    pose = camera_pose_from_vehicle(vehicle_ned, 0.0, 0.0, 0.0, CameraMount())
    shot = Renderer(world, INTRINSICS, seed=0).render(pose, 0.0)
    points_ne = standing_points_ne(Frame(shot.rgb, shot.depth_m, pose, 0.0), INTRINSICS)
    assert 2.1 < nearest_ahead_m(points_ne, vehicle_ned, 0.0) < 2.4   # the person's front, 2.4 m off
    # and without the person, nothing stands there (the nearest is the arena's far wall)
    shot = Renderer(World("hedge alone", WORLD.arena, np.zeros(3), WORLD.sites, occluders=(hedge,)),
                    INTRINSICS, seed=0).render(pose, 0.0)
    assert nearest_ahead_m(standing_points_ne(Frame(shot.rgb, shot.depth_m, pose, 0.0), INTRINSICS),
                           vehicle_ned, 0.0) > 10.0


def test_a_dropout_frame_keeps_the_last_depth_for_a_while():
    vehicle_ned = np.array([2.0, 0.0, -1.5])
    frame = _frame(vehicle_ned)
    proximity = DepthProximity(INTRINSICS)
    assert proximity.nearest_ahead_m(frame, vehicle_ned, 0.0, 0.0, PERSON_NED) < 2.0
    dropout = Frame(np.zeros_like(frame.rgb), np.zeros_like(frame.depth_m), frame.pose, 1.0)
    assert standing_points_ne(dropout, INTRINSICS) is None
    closer_ned = vehicle_ned + np.array([0.5, 0.0, 0.0])   # measured from where the vehicle is now
    assert proximity.nearest_ahead_m(dropout, closer_ned, 0.0, 1.0, PERSON_NED) < 1.5
    assert proximity.nearest_ahead_m(dropout, closer_ned, 0.0, MEMORY_S + 0.5, PERSON_NED) == math.inf
    # what stands far from the goal (a wall, a pillar) is not watched
    assert proximity.nearest_ahead_m(frame, vehicle_ned, 0.0, 0.0, PERSON_NED + [0.0, 3.0, 0.0]) == math.inf


class _Streamer:
    def __init__(self) -> None:
        self.paths: list[np.ndarray] = []
        self.stops = 0

    def fly_path(self, waypoints_ned, speed_mps, yaw_rad=None, *, face_along=False) -> None:
        self.paths.append(np.asarray(waypoints_ned))

    def stop(self, hold: bool = True) -> None:
        self.stops += 1

    @property
    def progress(self) -> tuple[bool, float]:
        return False, 1.0


class _Telemetry:
    def __init__(self, position_ned: np.ndarray) -> None:
        self.position_ned = position_ned
        self.velocity_ned = np.zeros(3)
        self.yaw_rad = 0.0
        self.armed = True
        self.home_ned = np.zeros(3)


class _Link:
    """What the behaviours read and send, without a vehicle: a unit test of the rules alone."""

    def __init__(self, position_ned: np.ndarray) -> None:
        self.targets: list[np.ndarray] = []
        self.telemetry = _Telemetry(position_ned)
        self.link_lost = False

    def send_position_target_ned(self, position_ned, yaw_rad=None, velocity_ned=None) -> None:
        self.targets.append(np.asarray(position_ned, dtype=float))


class _Planner:
    """Plans straight to the stand-off of whatever goal it is given (here a wrong one)."""

    intrinsics = INTRINSICS

    def plan_on_map(self, frame, vehicle_ned, goal_ned, standoff_m, altitude_m, snapshot, keep) -> ApproachPlan:
        end_ned = np.array([goal_ned[0] - standoff_m, goal_ned[1], -altitude_m])
        return ApproachPlan(np.array([vehicle_ned, end_ned]), "direct", goal_ned)


@pytest.fixture
def board():
    py_trees.blackboard.Blackboard.clear()
    client = py_trees.blackboard.Client(name="test")
    for key in (*bb.VEHICLE_KEYS, bb.target_key("doctor")):
        client.register_key(key=key, access=Access.WRITE)
    client.set(bb.VELOCITY_NED, [0.3, 0.0, 0.0])
    client.set(bb.YAW_RAD, 0.0)
    client.set(bb.TIME_S, NOW_S)
    return client


def _context(vehicle_ned: np.ndarray) -> tuple[MissionContext, _Streamer, _Link]:
    mission = load_mission("missions/accident_response.yaml")
    streamer, link = _Streamer(), _Link(vehicle_ned)
    ctx = MissionContext(mission, link=link, streamer=streamer, planner=_Planner())
    ctx.clock = SimulatedClock(lambda: NOW_S)
    ctx.obstacle_map = ObstacleMap((-5.0, 15.0, -8.0, 8.0), mission.vehicle.altitude_m)
    # the way it came (behind it) seen on the way in, then the frame ahead
    behind_pose = camera_pose_from_vehicle(vehicle_ned, 0.0, 0.0, math.pi, CameraMount())
    behind = Renderer(WORLD, INTRINSICS, seed=0).render(behind_pose, 0.0)
    ctx.obstacle_map.apply(ctx.obstacle_map.observe(behind.depth_m, INTRINSICS, behind_pose, NOW_S - 1.0))
    frame = _frame(vehicle_ned, NOW_S)
    ctx.latest_frame = frame
    ctx.obstacle_map.apply(ctx.obstacle_map.observe(frame.depth_m, INTRINSICS, frame.pose, NOW_S))
    return ctx, streamer, link


def _approach(board, vehicle_ned: np.ndarray, goal_error_m: float = 0.8) -> tuple[ApproachTarget, _Streamer, _Link]:
    ctx, streamer, link = _context(vehicle_ned)
    # the goal estimate is beyond the person: its stand-off point is inside theirs
    board.set(bb.target_key("doctor"), {"state": "tracking", "last_seen_s": NOW_S,
                                        "goal_ned": [PERSON_NED[0] + goal_error_m, 0.0, 0.0]})
    board.set(bb.POSITION_NED, vehicle_ned.tolist())
    approach = ApproachTarget(ctx, "doctor", 1.0, ctx.mission.planner)
    return approach, streamer, link


def _tick_until_planned(approach: ApproachTarget) -> None:
    approach.tick_once()
    done: Future = approach.job.future
    done.result(timeout=5.0)
    approach.tick_once()


def test_a_wrong_goal_is_flown_while_nothing_is_near(board):
    approach, streamer, _ = _approach(board, np.array([0.0, 0.0, -1.5]))
    _tick_until_planned(approach)
    assert approach.status == Status.RUNNING and len(streamer.paths) == 1 and approach.blocked_m is None


def test_the_person_inside_the_standoff_backs_the_vehicle_off_and_fails_the_approach(board):
    vehicle_ned = np.array([PERSON_NED[0] - 0.9, 0.0, -1.5])  # 0.9 m from the person, moving on
    approach, streamer, link = _approach(board, vehicle_ned)
    approach.tick_once()
    assert approach.status == Status.RUNNING and approach.job is None   # no plan towards the person
    assert streamer.paths == [] and streamer.stops >= 1          # never streams towards the person
    # its own depth puts the body inside the stand-off: it backs off, away from the person ...
    assert approach.backing_off_ned is not None and "backing off" in approach.feedback_message
    assert np.linalg.norm(link.targets[-1][:2] - PERSON_NED[:2]) > 1.0
    # ... and once out there the step fails: it never succeeds inside the stand-off
    board.set(bb.POSITION_NED, approach.backing_off_ned.tolist())
    board.set(bb.VELOCITY_NED, [0.0, 0.0, 0.0])
    approach.tick_once()
    assert approach.status == Status.FAILURE and "inside the 1 m stand-off" in approach.feedback_message


def test_a_detection_inside_the_standoff_fails_the_approach_too(board):
    vehicle_ned = np.array([PERSON_NED[0] - 3.0, 0.0, -1.5])
    approach, _, _ = _approach(board, vehicle_ned)
    # the estimate lags at 3 m, but the detections say 0.8 m: one is jitter, three are a measurement
    for frame in range(3):
        assert approach.backing_off_ned is None
        board.set(bb.target_key("doctor"), {"state": "tracking", "last_seen_s": NOW_S, "goal_ned": [4.0, 0.0, 0.0],
                                            "detected_ne": [vehicle_ned[0] + 0.8 + 0.01 * frame, 0.0]})
        approach.tick_once()
    assert approach.backing_off_ned is not None


def test_stopped_by_something_far_from_the_goal_estimate_it_plans_round_it_not_holds(board):
    vehicle_ned = np.array([PERSON_NED[0] - 0.97, 0.0, -1.5])   # the body just inside the guard's reach
    approach, streamer, link = _approach(board, vehicle_ned)
    # the estimate is off to the side, 2 m from the vehicle: what stands ahead is someone else
    board.set(bb.target_key("doctor"), {"state": "tracking", "last_seen_s": NOW_S, "goal_ned": [4.8, 1.0, 0.0]})
    approach.tick_once()
    assert approach.blocked_m is not None and approach.backing_off_ned is None
    board.set(bb.VELOCITY_NED, [0.0, 0.0, 0.0])
    approach.tick_once()
    # not the person it was after: kept out of the next plan, not held on
    assert approach.status == Status.RUNNING and approach.blocked_m is None
    assert approach.avoid_ne and np.hypot(approach.avoid_ne[0][0] - PERSON_NED[0], approach.avoid_ne[0][1]) < 0.3


def test_the_last_metres_wait_for_a_fresh_sighting(board):
    vehicle_ned = np.array([PERSON_NED[0] - 2.0, 0.0, -1.5])   # within a metre of the stand-off
    approach, streamer, link = _approach(board, vehicle_ned, goal_error_m=0.0)
    board.set(bb.target_key("doctor"), {"state": "tracking", "last_seen_s": NOW_S - 1.4,
                                        "goal_ned": PERSON_NED.tolist()})
    board.set(bb.VELOCITY_NED, [0.0, 0.0, 0.0])
    approach.tick_once()
    assert approach.status == Status.RUNNING and approach.job is None and streamer.paths == []
    assert "fresh sighting" in approach.feedback_message and np.allclose(link.targets[-1], vehicle_ned)


def test_a_coast_keeps_off_the_prediction_by_the_standoff_and_its_spread(board):
    from mission.behaviours.find import CoastToLastKnownGoal
    from mission.navigation.navigator import Navigator

    vehicle_ned = np.array([0.0, 0.0, -1.5])
    ctx, streamer, link = _context(vehicle_ned)
    ctx.navigator = Navigator(ctx)
    board.set(bb.POSITION_NED, vehicle_ned.tolist())
    board.set(bb.target_key("doctor"), {"state": "coasting", "last_seen_s": NOW_S - 1.0,
                                        "goal_ned": PERSON_NED.tolist(),
                                        "covariance_ne": [[0.36, 0.0], [0.0, 0.36]]})   # σ = 0.6 m
    coast = CoastToLastKnownGoal(ctx, "doctor", 8.0, 1.0)
    coast.tick_once()
    ctx.finish_computing()
    coast.tick_once()
    assert coast.status == Status.RUNNING and streamer.paths
    end_ne = streamer.paths[-1][-1][:2]
    assert np.linalg.norm(end_ne - PERSON_NED[:2]) >= 1.0 + 2 * 0.6 - 0.15
