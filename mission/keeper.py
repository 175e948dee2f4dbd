"""The stand-off reflex: whatever the steps are doing, a person the camera has just seen inside
the stand-off is backed away from.

The steps keep people at the stand-off by planning: routes round them, approaches that end
beyond it. Plans rest on estimates, and estimates err: the position estimate drifts, a walker
steps closer, the wind pushes a hovering vehicle. :class:`StandoffKeeper` runs after every tick
of the tree and watches the vehicle's own measurements, the people detected in the last
``FRESH_S``: when one stands nearer than the stand-off less ``TRIGGER_TOLERANCE_M``, it stops
the path and sends the vehicle straight away from them to the stand-off plus ``BACK_OFF_M``
(facing them: it backs off the way it came), and asks the navigator to plan afresh from there.
Its setpoint is the tick's last, so it overrides the tree's.
"""
from __future__ import annotations

import math

import numpy as np

from mission import blackboard as bb
from mission.context import MissionContext
from mission.navigation.grid import clear_line
from mission.geometry import clip_to_fence, yaw_towards_rad

FRESH_S = 0.6              # a detection at most this old (a frame or so) is a measurement
TRIGGER_TOLERANCE_M = 0.05
BACK_OFF_M = 0.3


class StandoffKeeper:
    def __init__(self, ctx: MissionContext) -> None:
        self.ctx = ctx
        self.standoff_m = ctx.mission.safety.standoff_m
        self.backed_off = 0

    def after_tick(self, board: dict) -> bool:
        """Back away from anyone measured inside the stand-off; True when it did this tick."""
        ctx = self.ctx
        if not board.get(bb.ARMED) or board.get(bb.MODE) != "GUIDED" or not ctx.expected_modes:
            return False
        now_s = ctx.now_s()
        position_ned = np.asarray(board.get(bb.POSITION_NED), dtype=float)
        near = [ne for ne in ctx.people.recent_ne(now_s, FRESH_S)
                if math.dist(ne, position_ned[:2]) < self.standoff_m - TRIGGER_TOLERANCE_M]
        if not near:
            return False
        person_ne = min(near, key=lambda ne: math.dist(ne, position_ned[:2]))
        norm = math.dist(person_ne, position_ned[:2])
        target_ne = self._way_out(position_ned[:2], person_ne)
        target_ned = np.array([target_ne[0], target_ne[1], position_ned[2]])
        ctx.stop_flying()
        ctx.link.send_position_target_ned(target_ned, yaw_rad=yaw_towards_rad(position_ned, np.array([*person_ne, 0.0])))
        if ctx.navigator is not None:
            ctx.navigator.resume()
        self.backed_off += 1
        ctx.record(event="backed off", distance_m=round(norm, 3),
                   person_ne=[round(float(v), 2) for v in person_ne])
        return True

    def _way_out(self, position_ne: np.ndarray, person_ne: np.ndarray) -> np.ndarray:
        """Where to back off to: the stand-off plus ``BACK_OFF_M`` from the person, straight away
        from them, or (the fence or something the map holds in that way) the nearest direction
        to it that gets as far: a vehicle cornered against a fence by a walker slides along it."""
        away_ne = position_ne - person_ne
        straight_rad = math.atan2(away_ne[1], away_ne[0]) if np.linalg.norm(away_ne) > 1e-6 else math.pi
        reach_m = self.standoff_m + BACK_OFF_M
        snapshot = self.ctx.obstacle_map.snapshot() if self.ctx.obstacle_map is not None else None
        clearance_m = self.ctx.mission.vehicle.radius_m + 0.1
        best, best_score = None, -math.inf
        for turn_deg in (0, 30, -30, 60, -60, 90, -90, 120, -120):
            angle = straight_rad + math.radians(turn_deg)
            candidate = clip_to_fence(person_ne + reach_m * np.array([math.cos(angle), math.sin(angle)]),
                                      self.ctx.mission.safety.geofence)
            if snapshot is not None and not clear_line(snapshot, position_ne, candidate, clearance_m):
                continue
            # as far from the person as the stand-off asks, then as little of a turn as will do
            score = min(float(np.linalg.norm(candidate - person_ne)), reach_m) - 0.001 * abs(turn_deg)
            if score > best_score:
                best, best_score = candidate, score
        return best if best is not None else position_ne
