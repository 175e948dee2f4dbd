"""From the latest camera frame and a tracked goal to the waypoints of an approach.

The start pixel is the nearest floor point straight ahead that the camera sees (the bottom
centre of the image); the goal pixel is where the person stands on the floor. The planner's
pixel path is projected to the floor (depth where it shows the floor, else the floor plane),
flown at the mission altitude, preceded by the short leg from the vehicle to the start point
and cut where it reaches the stand-off circle around the person.
"""
from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from mission.context import Frame
from mission.geometry import continue_from, trim_to_standoff
from perception.camera import CameraIntrinsics, world_to_pixel

log = logging.getLogger(__name__)

VEHICLE_CLEARANCE_M = 0.3
GRID_RESOLUTION_M = 0.1
RING_WIDTH_M = 0.3      # a plan replaced on the map ends this far beyond the stand-off at most


@dataclass(frozen=True)
class ApproachPlan:
    waypoints_ned: np.ndarray    # N×3, the vehicle's position first, the stand-off point last
    source: str                  # 'diffusion', 'astar', 'direct' (the goal is out of view) or 'map'
                                 # (the frame's plan ran into something the map remembers)
    goal_ned: np.ndarray         # the goal the plan was made for
    duration_s: float = 0.0


class ApproachPlanner:
    """Plans with the diffusion model or A* on the floor the depth image shows."""

    def __init__(self, kind: str, intrinsics: CameraIntrinsics, *, sampling_steps: int | None = None) -> None:
        self.kind = kind
        self.intrinsics = intrinsics
        self._diffusion: Any = None
        # One plan at a time: an approach that was interrupted may still be planning on one
        # worker when the next asks on another, and the ONNX network is not safe to share.
        self._lock = threading.Lock()
        if kind == "diffusion":
            from planner.api import Planner
            self._diffusion = (Planner.from_weights() if sampling_steps is None
                               else Planner.from_weights(steps=sampling_steps))

    def plan(self, frame: Frame, vehicle_ned: np.ndarray, goal_ned: np.ndarray, standoff_m: float,
             altitude_m: float) -> ApproachPlan:
        with self._lock:
            return self._plan(frame, vehicle_ned, goal_ned, standoff_m, altitude_m)

    def plan_on_map(self, frame: Frame, vehicle_ned: np.ndarray, goal_ned: np.ndarray, standoff_m: float,
                    altitude_m: float, snapshot: Any, keep: Any) -> ApproachPlan | None:
        """:meth:`plan`, checked against the obstacle map (``snapshot``, grown as ``keep`` says):
        a plan that runs into something the map remembers (the frame sees only ahead) is replaced
        by a route on the map to the nearest reachable point of the stand-off ring. None when
        the map leaves no way to the ring."""
        from mission.navigation.grid import planning_grid
        from planner.project import collides
        from planner.route import plan_route

        began = time.perf_counter()
        plan = self.plan(frame, vehicle_ned, goal_ned, standoff_m, altitude_m)
        vehicle_ne, goal_ne = np.asarray(vehicle_ned, dtype=float)[:2], np.asarray(goal_ned, dtype=float)[:2]
        grid = planning_grid(snapshot, vehicle_ne, goal_ne, keep)
        if not collides(plan.waypoints_ned[:, :2], grid.grid):
            return plan
        route = None
        for tight in (False, True):     # the full margins first, then the hard limits alone
            grid = planning_grid(snapshot, vehicle_ne, goal_ne, keep, tight=tight) if tight else grid
            centres = grid.grid.centres_of(np.argwhere(np.ones(grid.grid.shape, dtype=bool)))
            distance_m = np.linalg.norm(centres - goal_ne, axis=1).reshape(grid.grid.shape)
            ring = (distance_m >= standoff_m) & (distance_m <= standoff_m + RING_WIDTH_M)
            route = plan_route(grid.grid, vehicle_ne, goal_ne, goal_cells=ring, extra_cost=grid.extra_cost)
            if route is not None:
                break
        if route is None:
            return None
        waypoints_ned = np.column_stack([route.points_ne, np.full(len(route.points_ne), -altitude_m)])
        return ApproachPlan(waypoints_ned, "map", np.asarray(goal_ned, dtype=float),
                            plan.duration_s + time.perf_counter() - began)

    def _plan(self, frame: Frame, vehicle_ned: np.ndarray, goal_ned: np.ndarray, standoff_m: float,
              altitude_m: float) -> ApproachPlan:
        from planner.depth_astar import CameraView, astar_on_depth_px
        from planner.project import pixels_to_floor_ned

        began = time.perf_counter()
        vehicle_ned = np.asarray(vehicle_ned, dtype=float)
        goal_ned = np.asarray(goal_ned, dtype=float)
        # straight there at the mission altitude (the goal itself is on the floor)
        level_ned = np.array([[vehicle_ned[0], vehicle_ned[1], -altitude_m], [goal_ned[0], goal_ned[1], -altitude_m]])
        direct = ApproachPlan(trim_to_standoff(level_ned, goal_ned, standoff_m), "direct", goal_ned)
        intr = self.intrinsics
        goal_px, goal_depth = world_to_pixel(np.array([[goal_ned[0], goal_ned[1], 0.0]]), intr, frame.pose)
        goal_px = goal_px[0]
        if not (goal_depth[0] > 0 and 0 <= goal_px[0] < intr.width and 0 <= goal_px[1] < intr.height):
            return direct
        start_px = np.array([intr.width / 2.0, intr.height - 1.0])
        view = CameraView(intr, frame.pose)
        if self._diffusion is not None:
            plan = self._diffusion.plan(frame.rgb, start_px, goal_px, depth_m=frame.depth_m, view=view)
            path_px, source, duration_s = plan.path_px, plan.source, plan.duration_s
        else:
            path_px = (astar_on_depth_px(frame.depth_m, view, start_px, goal_px, VEHICLE_CLEARANCE_M,
                                         GRID_RESOLUTION_M) if frame.depth_m is not None else None)
            source, duration_s = "astar", time.perf_counter() - began
        if path_px is None or len(path_px) < 2:
            log.info("no %s path to the goal pixel %s: flying direct", self.kind, np.round(goal_px, 1))
            return direct
        floor_ned = pixels_to_floor_ned(path_px, intr, frame.pose, frame.depth_m)
        floor_ned = floor_ned[np.isfinite(floor_ned).all(axis=1)]
        if len(floor_ned) < 2:
            return direct
        floor_ned[:, 2] = -altitude_m
        path_ned = continue_from(level_ned[0], floor_ned)
        return ApproachPlan(trim_to_standoff(path_ned, goal_ned, standoff_m), source, goal_ned, duration_s)

