"""Shortest paths on a boolean occupancy grid: the planner's ground truth and its fallback.

Cells are ``(row, col)``; ``True`` in the grid means occupied. Moves go to the 8 neighbours,
straight moves cost 1 and diagonal ones √2, and a diagonal move may not cut the corner of an
occupied cell: the vehicle would clip it. An optional cost map (``extra_cost``) makes entering a
cell cost ``step × (1 + extra_cost)``, so the path is the cheapest rather than the shortest.

:func:`shortest_path` returns the path A* would, an optimal one (the fallback planner is named
``astar`` for it), but it runs scipy's Dijkstra on the grid's graph, built with array
operations: in compiled code the whole search costs less than A*'s heuristic saves in a Python
loop (a 120×150 grid with a cost map: 8 ms against 62 ms).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

_SQRT2 = math.sqrt(2.0)
_MOVES = [(-1, 0, 1.0), (1, 0, 1.0), (0, -1, 1.0), (0, 1, 1.0),
          (-1, -1, _SQRT2), (-1, 1, _SQRT2), (1, -1, _SQRT2), (1, 1, _SQRT2)]


def grid_graph(blocked: np.ndarray, step_factor: np.ndarray) -> csr_matrix:
    """The moves between free cells as a sparse graph over cell indices ``row · cols + col``."""
    rows, cols = blocked.shape
    index = np.arange(rows * cols).reshape(rows, cols)
    free = ~blocked
    sources, targets, costs = [], [], []
    for dr, dc, step in _MOVES:
        # ``here`` are the cells that have a neighbour at (dr, dc); ``there`` those neighbours.
        here = (slice(max(0, -dr), rows - max(0, dr)), slice(max(0, -dc), cols - max(0, dc)))
        there = (slice(here[0].start + dr, here[0].stop + dr), slice(here[1].start + dc, here[1].stop + dc))
        ok = free[here] & free[there]
        if dr and dc:
            ok &= free[there[0], here[1]] & free[here[0], there[1]]  # no corner cutting
        sources.append(index[here][ok])
        targets.append(index[there][ok])
        costs.append(step * step_factor[there][ok])
    return csr_matrix((np.concatenate(costs), (np.concatenate(sources), np.concatenate(targets))),
                      shape=(rows * cols, rows * cols))


def shortest_path(occupied: np.ndarray, start_rc: tuple[int, int], goal_rc: tuple[int, int],
          allowed: np.ndarray | None = None, extra_cost: np.ndarray | None = None) -> np.ndarray | None:
    """An optimal 8-connected free path from ``start_rc`` to ``goal_rc`` (N×2 int rows/cols).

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
    start_index, goal_index = start[0] * cols + start[1], goal[0] * cols + goal[1]
    cost, predecessor = dijkstra(grid_graph(blocked, step_factor), indices=start_index,
                                 return_predecessors=True)
    if not np.isfinite(cost[goal_index]):
        return None
    path = [goal_index]
    while path[-1] != start_index:
        path.append(int(predecessor[path[-1]]))
    cells = np.array(path[::-1], dtype=np.int64)
    return np.column_stack([cells // cols, cells % cols])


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
