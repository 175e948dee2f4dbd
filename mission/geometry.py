"""Small geometry on the floor plane (north, east) that the approach and search share."""
from __future__ import annotations

import math

import numpy as np


def horizontal_distance_m(a_ned: np.ndarray, b_ned: np.ndarray) -> float:
    return float(np.linalg.norm(np.asarray(a_ned, dtype=float)[:2] - np.asarray(b_ned, dtype=float)[:2]))


def yaw_towards_rad(from_ned: np.ndarray, to_ned: np.ndarray) -> float:
    """The heading (radians, 0 = north, clockwise) that faces ``to_ned`` from ``from_ned``."""
    d_north, d_east = (np.asarray(to_ned, dtype=float) - np.asarray(from_ned, dtype=float))[:2]
    return math.atan2(d_east, d_north)


def standoff_point_ned(goal_ned: np.ndarray, from_ned: np.ndarray, standoff_m: float) -> np.ndarray:
    """The point ``standoff_m`` from the goal (horizontally) on the line towards ``from_ned``,
    at ``from_ned``'s height."""
    goal_ned = np.asarray(goal_ned, dtype=float)
    from_ned = np.asarray(from_ned, dtype=float)
    away_ne = from_ned[:2] - goal_ned[:2]
    norm = float(np.linalg.norm(away_ne))
    direction_ne = away_ne / norm if norm > 1e-6 else np.array([-1.0, 0.0])
    point_ne = goal_ned[:2] + direction_ne * standoff_m
    return np.array([point_ne[0], point_ne[1], from_ned[2]])


def trim_to_standoff(path_ned: np.ndarray, goal_ned: np.ndarray, standoff_m: float) -> np.ndarray:
    """The path up to where it first comes within ``standoff_m`` of the goal (horizontally),
    ending exactly on that circle; a path that never gets so close gets the stand-off point
    appended, on the line from its last point to the goal."""
    path_ned = np.asarray(path_ned, dtype=float)
    goal_ne = np.asarray(goal_ned, dtype=float)[:2]
    kept = [path_ned[0]]
    if np.linalg.norm(path_ned[0, :2] - goal_ne) <= standoff_m:
        return np.array([path_ned[0], standoff_point_ned(goal_ned, path_ned[0], standoff_m)])
    for a, b in zip(path_ned[:-1], path_ned[1:]):
        if np.linalg.norm(b[:2] - goal_ne) > standoff_m:
            kept.append(b)
            continue
        # where segment a→b enters the circle: solve |a + s (b - a) - goal| = standoff for s in [0, 1]
        d = b[:2] - a[:2]
        f = a[:2] - goal_ne
        qa, qb, qc = float(d @ d), 2.0 * float(f @ d), float(f @ f) - standoff_m ** 2
        s = (-qb - math.sqrt(max(qb * qb - 4 * qa * qc, 0.0))) / (2 * qa) if qa > 0 else 0.0
        kept.append(a + np.clip(s, 0.0, 1.0) * (b - a))
        return np.array(kept)
    kept.append(standoff_point_ned(goal_ned, path_ned[-1], standoff_m))
    return np.array(kept)


def continue_from(position_ned: np.ndarray, path_ned: np.ndarray) -> np.ndarray:
    """``position_ned`` followed by the part of ``path_ned`` still ahead of it.

    Paths are planned from a frame and a position a moment old: by the time one is flown the
    vehicle has moved on, and going back to the path's old start would undo that. The path is
    joined at its point nearest the vehicle, dropping that point if it lies behind.
    """
    position_ned = np.asarray(position_ned, dtype=float)
    path_ned = np.asarray(path_ned, dtype=float)
    nearest = int(np.argmin(np.linalg.norm(path_ned[:, :2] - position_ned[:2], axis=1)))
    rest = path_ned[nearest:]
    if len(rest) > 1 and float((rest[0, :2] - position_ned[:2]) @ (rest[1, :2] - rest[0, :2])) < 0:
        rest = rest[1:]
    return np.vstack([position_ned, rest])


# --- keeping inside the geofence ------------------------------------------------------------------
# How far inside the fence every goal is kept: the streamer's overshoot (~0.3 m) and a breeze's
# push on the position controller stay inside it.
FENCE_MARGIN_M = 0.5
_CIRCLE_SAMPLES = 72


def clip_to_fence(points_ned: np.ndarray, fence, margin_m: float = FENCE_MARGIN_M) -> np.ndarray:
    """The points with north and east clamped to the fence less ``margin_m`` (``fence`` None:
    unchanged). The fence is a box, so a path between clamped points stays inside it too."""
    points_ned = np.array(points_ned, dtype=float)
    if fence is None:
        return points_ned
    flat = points_ned.reshape(-1, points_ned.shape[-1])
    flat[:, 0] = np.clip(flat[:, 0], *_inset(fence.north_min_m, fence.north_max_m, margin_m))
    flat[:, 1] = np.clip(flat[:, 1], *_inset(fence.east_min_m, fence.east_max_m, margin_m))
    return flat.reshape(points_ned.shape)


def _inset(low: float, high: float, margin_m: float) -> tuple[float, float]:
    if high - low <= 2 * margin_m:   # a fence narrower than twice the margin: its middle
        middle = 0.5 * (low + high)
        return middle, middle
    return low + margin_m, high - margin_m


def standoff_point_inside(goal_ned: np.ndarray, from_ned: np.ndarray, standoff_m: float, fence,
                          margin_m: float = FENCE_MARGIN_M) -> np.ndarray:
    """:func:`standoff_point_ned`, moved round the stand-off circle to the nearest point inside
    the fence (less ``margin_m``) when it falls outside. A person the circle cannot be reached
    round inside the fence gets the inside point nearest the circle (farther than the stand-off:
    never nearer)."""
    point_ned = standoff_point_ned(goal_ned, from_ned, standoff_m)
    if fence is None or np.allclose(clip_to_fence(point_ned, fence, margin_m), point_ned):
        return point_ned
    goal_ned = np.asarray(goal_ned, dtype=float)
    angles = np.linspace(0.0, 2 * math.pi, _CIRCLE_SAMPLES, endpoint=False)
    circle_ne = goal_ned[:2] + standoff_m * np.column_stack([np.cos(angles), np.sin(angles)])
    inside = np.all(np.isclose(clip_to_fence(circle_ne, fence, margin_m), circle_ne), axis=1)
    if inside.any():
        candidates_ne = circle_ne[inside]
        best_ne = candidates_ne[np.argmin(np.linalg.norm(candidates_ne - point_ned[:2], axis=1))]
    else:
        clipped_ne = clip_to_fence(circle_ne, fence, margin_m)
        best_ne = clipped_ne[np.argmin(np.abs(np.linalg.norm(clipped_ne - goal_ned[:2], axis=1) - standoff_m))]
    return np.array([best_ne[0], best_ne[1], point_ned[2]])


def path_inside_fence(path_ned: np.ndarray, goal_ned: np.ndarray, standoff_m: float, fence,
                      margin_m: float = FENCE_MARGIN_M) -> np.ndarray:
    """An approach path clamped inside the fence and still ending on the stand-off circle
    (never inside it): the clamped path is cut where it enters the circle, or gets the inside
    stand-off point appended when it never does."""
    if fence is None:
        return np.asarray(path_ned, dtype=float)
    clipped_ned = clip_to_fence(path_ned, fence, margin_m)
    trimmed_ned = trim_to_standoff(clipped_ned, goal_ned, standoff_m)
    end_ned = trimmed_ned[-1]
    if np.allclose(clip_to_fence(end_ned, fence, margin_m), end_ned):
        return trimmed_ned
    # the appended stand-off point fell outside: go round the circle to one inside
    return np.vstack([trimmed_ned[:-1], standoff_point_inside(goal_ned, trimmed_ned[-2], standoff_m, fence, margin_m)])


# --- keeping clear of people on a leg -------------------------------------------------------------

def detour_around(path_ned: np.ndarray, person_ne: np.ndarray, radius_m: float) -> np.ndarray | None:
    """``path_ned`` (the vehicle's position first) bent round a person it passes within
    ``radius_m`` of: two waypoints ``radius_m`` out from the person, on the side the path already
    passes, before and after them along the leg, replace that stretch (waypoints inside the
    circle are dropped). A path that *ends* within ``radius_m`` is cut where it reaches that
    circle instead. ``None`` when the path keeps clear, or leaves the circle it starts in.
    """
    path_ned = np.asarray(path_ned, dtype=float)
    person_ne = np.asarray(person_ne, dtype=float)[:2]
    if np.linalg.norm(path_ned[-1, :2] - person_ne) < radius_m:
        return trim_to_standoff(path_ned, np.array([*person_ne, 0.0]), radius_m)
    for i, (a, b) in enumerate(zip(path_ned[:-1], path_ned[1:])):
        along_ne = b[:2] - a[:2]
        length_m = float(np.linalg.norm(along_ne))
        if length_m < 1e-6:
            continue
        unit_ne = along_ne / length_m
        person_s_m = float((person_ne - a[:2]) @ unit_ne)     # where the person is, along the leg
        if person_s_m <= 0.0:
            continue   # behind this leg's start: it only leaves them
        nearest_ne = a[:2] + min(person_s_m, length_m) * unit_ne
        if np.linalg.norm(person_ne - nearest_ne) >= radius_m:
            continue
        normal_ne = np.array([-unit_ne[1], unit_ne[0]])
        if (nearest_ne - person_ne) @ normal_ne < 0:   # round the side the path already passes
            normal_ne = -normal_ne
        abreast_ne = person_ne + normal_ne * radius_m
        before_ne = abreast_ne - unit_ne * min(radius_m, person_s_m)
        # never past the leg's end: a detour beyond a corner would fly back to it afterwards
        after_ne = abreast_ne + unit_ne * max(0.0, min(radius_m, length_m - person_s_m))
        around_ned = np.array([[*before_ne, b[2]], [*after_ne, b[2]]])
        rest_ned = [p for p in path_ned[i + 1:] if np.linalg.norm(p[:2] - person_ne) >= radius_m]
        return np.vstack([path_ned[:i + 1], around_ned, *([np.array(rest_ned)] if rest_ned else [])])
    return None
