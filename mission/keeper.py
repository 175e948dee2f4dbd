"""The reflexes: whatever the steps are doing, a person the camera has just seen inside the
stand-off is backed away from, and so is anything the obstacle map holds inside the body's
clearance.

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
CONFIRMED_HITS = 3         # detections of one place before it is someone to back off from
BODY_NEAR_M = 0.5          # ... and the depth must show something standing this near it
TRIGGER_TOLERANCE_M = 0.05
BACK_OFF_M = 0.3
OBSTACLE_MARGIN_M = 0.1    # the invariants' 0.05 m over the radius, and a cell's worth
AIRBORNE_M = 0.5


class StandoffKeeper:
    def __init__(self, ctx: MissionContext) -> None:
        self.ctx = ctx
        self.standoff_m = ctx.mission.safety.standoff_m
        self.backed_off = 0

    def after_tick(self, board: dict) -> bool:
        """Back away from anyone measured inside the stand-off, or from something the map holds
        inside the clearance; True when it did this tick."""
        ctx = self.ctx
        if not board.get(bb.ARMED) or board.get(bb.MODE) != "GUIDED" or not ctx.expected_modes:
            return False
        position_ned = np.asarray(board.get(bb.POSITION_NED), dtype=float)
        return self._keep_from_people(position_ned) or self._keep_from_obstacles(position_ned)

    def _keep_from_obstacles(self, position_ned: np.ndarray) -> bool:
        ctx = self.ctx
        if ctx.obstacle_map is None or -position_ned[2] < AIRBORNE_M:
            return False
        snapshot = ctx.obstacle_map.snapshot()
        push_m = ctx.navigator.disturbance_m if ctx.navigator is not None else 0.0
        limit_m = ctx.mission.vehicle.radius_m + OBSTACLE_MARGIN_M + push_m
        nearest = _nearest_standing(snapshot, position_ned[:2], limit_m, ctx.mission.vehicle.estimate_drift_mps)
        if nearest is None:
            return False
        thing_ne, distance_m = nearest
        target_ne = way_out(ctx, position_ned[:2], thing_ne, limit_m + BACK_OFF_M, must_be_seen=True)
        if target_ne is None:
            return False
        self._move(position_ned, target_ne, face_ne=None)
        ctx.record(event="kept clear", distance_m=round(distance_m, 3), thing_ne=[round(float(v), 2) for v in thing_ne])
        return True

    def _move(self, position_ned: np.ndarray, target_ne: np.ndarray, face_ne: np.ndarray | None) -> None:
        ctx = self.ctx
        ctx.stop_flying()
        yaw_rad = None if face_ne is None else yaw_towards_rad(position_ned, np.array([*face_ne, 0.0]))
        target_ned = np.array([target_ne[0], target_ne[1], position_ned[2]])
        ctx.link.send_position_target_ned(target_ned, yaw_rad=yaw_rad)
        ctx.reflex_ned, ctx.reflex_s = target_ned, ctx.now_s()
        if ctx.navigator is not None:
            ctx.navigator.displaced(target_ned)

    def _keep_from_people(self, position_ned: np.ndarray) -> bool:
        ctx = self.ctx
        now_s = ctx.now_s()
        near = [ne for ne in ctx.people.recent_ne(now_s, FRESH_S, min_hits=CONFIRMED_HITS)
                if math.dist(ne, position_ned[:2]) < self.standoff_m - TRIGGER_TOLERANCE_M]
        snapshot = ctx.obstacle_map.snapshot() if ctx.obstacle_map is not None else None
        near = [ne for ne in near if snapshot is None or _body_at(snapshot, ne)]
        if not near:
            return False
        person_ne = min(near, key=lambda ne: math.dist(ne, position_ned[:2]))
        norm = math.dist(person_ne, position_ned[:2])
        target_ne = way_out(ctx, position_ned[:2], person_ne, self.standoff_m + BACK_OFF_M)
        if target_ne is None:
            return False            # no way out the camera has seen: holding still is the safer
        self._move(position_ned, target_ne, face_ne=person_ne)
        self.backed_off += 1
        ctx.record(event="backed off", distance_m=round(norm, 3),
                   person_ne=[round(float(v), 2) for v in person_ne])
        return True


def way_out(ctx: MissionContext, position_ne: np.ndarray, person_ne: np.ndarray, reach_m: float, *,
            must_be_seen: bool = True) -> np.ndarray | None:
    """Where to back off to: ``reach_m`` from the person, straight away from them, or (the fence,
    something standing, floor nobody has looked at in that way) the nearest direction that gets as
    far; a vehicle cornered against a fence by a walker slides along it. None: no such way."""
    away_ne = np.asarray(position_ne, dtype=float) - person_ne
    straight_rad = math.atan2(away_ne[1], away_ne[0]) if np.linalg.norm(away_ne) > 1e-6 else math.pi
    snapshot = ctx.obstacle_map.snapshot() if ctx.obstacle_map is not None else None
    clearance_m = ctx.mission.vehicle.radius_m + 0.1
    best, best_score = None, -math.inf
    for turn_deg in (0, 30, -30, 60, -60, 90, -90, 120, -120):
        angle = straight_rad + math.radians(turn_deg)
        candidate = clip_to_fence(person_ne + reach_m * np.array([math.cos(angle), math.sin(angle)]),
                                  ctx.geofence)
        if snapshot is not None and not clear_line(snapshot, position_ne, candidate, clearance_m, seen=must_be_seen,
                                                   start_clear_m=float(np.linalg.norm(position_ne - person_ne))):
            continue
        # as far from the person as asked, then as little of a turn as will do
        score = min(float(np.linalg.norm(candidate - person_ne)), reach_m) - 0.001 * abs(turn_deg)
        if score > best_score:
            best, best_score = candidate, score
    return best


def _nearest_standing(snapshot, position_ne: np.ndarray, limit_m: float, drift_mps: float
                      ) -> tuple[np.ndarray, float] | None:
    """The nearest standing cell closer than ``limit_m`` (plus its age's margin), and how near."""
    from mission.navigation.grid import MAX_AGE_MARGIN_M

    reach = int(math.ceil((limit_m + MAX_AGE_MARGIN_M) / snapshot.resolution_m))
    r, c = snapshot.cells_of(position_ne)[0]
    rows, cols = snapshot.shape
    r0, r1, c0, c1 = max(r - reach, 0), min(r + reach + 1, rows), max(c - reach, 0), min(c + reach + 1, cols)
    if r0 >= r1 or c0 >= c1:
        return None
    cells = np.argwhere(snapshot.occupied[r0:r1, c0:c1]) + [r0, c0]
    if not len(cells):
        return None
    centres = snapshot.centres_of(cells)
    distance_m = np.linalg.norm(centres - position_ne, axis=1)
    margin_m = np.clip(drift_mps * snapshot.age_s()[cells[:, 0], cells[:, 1]], 0.0, MAX_AGE_MARGIN_M)
    inside = distance_m < limit_m + margin_m
    if not inside.any():
        return None
    index = int(np.argmin(np.where(inside, distance_m - margin_m, np.inf)))
    return centres[index], float(distance_m[index])


def _body_at(snapshot, person_ne: np.ndarray) -> bool:
    """Whether the map shows something standing (in the band, or low: a lying body) near ``person_ne``."""
    reach = int(math.ceil(BODY_NEAR_M / snapshot.resolution_m))
    r, c = snapshot.cells_of(person_ne)[0]
    rows, cols = snapshot.shape
    window = (slice(max(r - reach, 0), min(r + reach + 1, rows)), slice(max(c - reach, 0), min(c + reach + 1, cols)))
    return bool((snapshot.occupied[window] | snapshot.low[window]).any())
