"""8-connected A* on a boolean occupancy grid: the planner's ground truth and its fallback.

Cells are ``(row, col)``; ``True`` in the grid means occupied. Straight moves cost 1 and diagonal
moves √2, so the octile distance is an admissible, consistent heuristic and the result is a
shortest 8-connected path. A diagonal move may not cut the corner of an occupied cell: the vehicle
would clip it.

An optional cost map (``extra_cost``) makes entering a cell cost ``step × (1 + extra_cost)``:
the costs only add, so the octile heuristic stays admissible and the path is the cheapest one.
"""
from __future__ import annotations

import heapq
import math

import numpy as np

_SQRT2 = math.sqrt(2.0)
_MOVES = [(-1, 0, 1.0), (1, 0, 1.0), (0, -1, 1.0), (0, 1, 1.0),
          (-1, -1, _SQRT2), (-1, 1, _SQRT2), (1, -1, _SQRT2), (1, 1, _SQRT2)]


def octile_distance(a: tuple[int, int], b: tuple[int, int]) -> float:
    """The length of the shortest 8-connected path between two cells on an empty grid."""
    dr, dc = abs(a[0] - b[0]), abs(a[1] - b[1])
    return max(dr, dc) + (_SQRT2 - 1.0) * min(dr, dc)


def astar(occupied: np.ndarray, start_rc: tuple[int, int], goal_rc: tuple[int, int],
          allowed: np.ndarray | None = None, extra_cost: np.ndarray | None = None) -> np.ndarray | None:
    """The shortest 8-connected free path from ``start_rc`` to ``goal_rc`` (N×2 int rows/cols).

    ``allowed`` (same shape, optional) further restricts the search, e.g. to the floor the camera
    sees. ``extra_cost`` (same shape, ≥ 0, optional) makes the path the cheapest rather than the
    shortest (see the module's docstring). Returns ``None`` when the goal cannot be reached or
    either end is blocked.
    """
    blocked = np.asarray(occupied, dtype=bool)
    if allowed is not None:
        blocked = blocked | ~np.asarray(allowed, dtype=bool)
    rows, cols = blocked.shape
    start, goal = (int(start_rc[0]), int(start_rc[1])), (int(goal_rc[0]), int(goal_rc[1]))
    for r, c in (start, goal):
        if not (0 <= r < rows and 0 <= c < cols) or blocked[r, c]:
            return None
    step_factor = np.ones(blocked.shape) if extra_cost is None else 1.0 + np.asarray(extra_cost, dtype=float)
    g_cost = np.full(blocked.shape, np.inf)
    parent = np.full(blocked.shape + (2,), -1, dtype=np.int32)
    closed = np.zeros(blocked.shape, dtype=bool)
    g_cost[start] = 0.0
    frontier = [(octile_distance(start, goal), 0.0, start)]
    while frontier:
        _, g, (r, c) = heapq.heappop(frontier)
        if closed[r, c]:
            continue
        closed[r, c] = True
        if (r, c) == goal:
            return _walk_back(parent, start, goal)
        for dr, dc, step in _MOVES:
            nr, nc = r + dr, c + dc
            if not (0 <= nr < rows and 0 <= nc < cols) or blocked[nr, nc] or closed[nr, nc]:
                continue
            if dr and dc and (blocked[r + dr, c] or blocked[r, c + dc]):
                continue  # no corner cutting
            ng = g + step * step_factor[nr, nc]
            if ng < g_cost[nr, nc]:
                g_cost[nr, nc] = ng
                parent[nr, nc] = (r, c)
                heapq.heappush(frontier, (ng + octile_distance((nr, nc), goal), ng, (nr, nc)))
    return None


def _walk_back(parent: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> np.ndarray:
    cells = [goal]
    while cells[-1] != start:
        r, c = parent[cells[-1]]
        cells.append((int(r), int(c)))
    return np.array(cells[::-1], dtype=np.int64)


def segment_is_free(blocked: np.ndarray, a_rc: np.ndarray, b_rc: np.ndarray) -> bool:
    """True when the straight segment between two cell centres crosses no blocked cell."""
    a, b = np.asarray(a_rc, dtype=float) + 0.5, np.asarray(b_rc, dtype=float) + 0.5
    count = int(np.ceil(np.abs(b - a).max() * 10)) + 1  # a tenth of a cell apart
    cells = np.floor(a + (b - a) * np.linspace(0.0, 1.0, count)[:, None]).astype(int)
    cells = np.clip(cells, 0, np.array(blocked.shape) - 1)
    return not blocked[cells[:, 0], cells[:, 1]].any()


def shortcut(blocked: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """The taut version of an 8-connected path: greedy line-of-sight shortcuts between its cells.

    A* on a grid only moves in eight directions, so a 30° line comes out as a staircase; the
    vehicle would fly (and the image would show) the straight line.
    """
    cells = np.asarray(cells)
    taut = [0]
    while taut[-1] < len(cells) - 1:
        current, far = taut[-1], len(cells) - 1
        while far > current + 1 and not segment_is_free(blocked, cells[current], cells[far]):
            far -= 1
        taut.append(far)
    return cells[taut]


def path_length(points: np.ndarray) -> float:
    """Sum of segment lengths of a polyline (N×D)."""
    points = np.asarray(points, dtype=float)
    if len(points) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
