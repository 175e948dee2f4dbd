"""A route across a floor grid to a goal, or as near to it as the grid allows.

The transit legs' planner: one Dijkstra from the start over the free cells (8-connected, no
corner cutting, :func:`planner.grid_path.grid_graph`) under a cost map, then the goal is the
reachable free cell nearest the wanted point within ``goal_tolerance_m`` (a search corner inside
a crate, a site beside a wall: the nearest place the vehicle can be). The cell path is pulled
taut by line-of-sight shortcuts, so the vehicle flies straight lines between the corners.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import dijkstra

from planner.grid_path import grid_graph, shortcut
from planner.floor_grid import FloorGrid


@dataclass(frozen=True)
class Route:
    points_ne: np.ndarray     # N×2, the start first
    cost: float               # the search's cost (metres, weighted by the cost map)
    reached_goal: bool        # False: it ends at the nearest reachable point within the tolerance

    @property
    def end_ne(self) -> np.ndarray:
        return self.points_ne[-1]


def plan_route(grid: FloorGrid, start_ne: np.ndarray, goal_ne: np.ndarray, *, goal_tolerance_m: float = 0.0,
               goal_cells: np.ndarray | None = None, extra_cost: np.ndarray | None = None,
               taut: bool = True) -> Route | None:
    """The cheapest route from ``start_ne`` to the free cell nearest ``goal_ne`` (within the
    tolerance) that ``grid`` lets it reach; None when there is none (or the start is blocked).

    ``goal_cells`` (a boolean map of the grid's shape) makes any of those cells a goal instead:
    the route goes to the one cheapest to reach (a ring round a person, say).
    """
    start_ne, goal_ne = np.asarray(start_ne, dtype=float), np.asarray(goal_ne, dtype=float)
    blocked = grid.occupied
    rows, cols = grid.shape
    start_rc = grid.cells_of(start_ne)[0]
    if not grid.inside(start_rc[None])[0] or blocked[start_rc[0], start_rc[1]]:
        return None
    step_factor = np.ones(grid.shape) if extra_cost is None else 1.0 + np.asarray(extra_cost, dtype=float)
    start_index = int(start_rc[0] * cols + start_rc[1])
    cost, predecessor = dijkstra(grid_graph(blocked, step_factor), indices=start_index, return_predecessors=True)
    cost = cost.reshape(rows, cols) * grid.resolution_m
    if goal_cells is not None:
        reachable = np.asarray(goal_cells, dtype=bool) & np.isfinite(cost)
        goal_index = int(np.argmin(np.where(reachable, cost, np.inf))) if reachable.any() else None
    else:
        goal_index = _goal_cell(grid, cost, goal_ne, goal_tolerance_m)
    if goal_index is None:
        return None
    path = [goal_index]
    while path[-1] != start_index:
        path.append(int(predecessor[path[-1]]))
    cells = np.array(path[::-1], dtype=np.int64)
    cells_rc = np.column_stack([cells // cols, cells % cols])
    if taut:
        cells_rc = shortcut(blocked, cells_rc)
    points_ne = grid.centres_of(cells_rc)
    points_ne[0] = start_ne
    goal_rc = grid.cells_of(goal_ne)[0]
    reached = bool(grid.inside(goal_rc[None])[0] and goal_rc[0] * cols + goal_rc[1] == goal_index)
    if reached:
        points_ne[-1] = goal_ne
    if len(points_ne) == 1:
        points_ne = np.vstack([points_ne, points_ne])
    return Route(points_ne, float(cost.reshape(-1)[goal_index]), reached)


def _goal_cell(grid: FloorGrid, cost: np.ndarray, goal_ne: np.ndarray, tolerance_m: float) -> int | None:
    """The flat index of the reachable cell nearest ``goal_ne`` within ``tolerance_m`` (the
    cheaper one between equally near cells); None when no reachable cell is that near."""
    radius_cells = int(np.ceil(tolerance_m / grid.resolution_m)) + 1
    centre_rc = grid.cells_of(goal_ne)[0]
    if grid.inside(centre_rc[None])[0] and np.isfinite(cost[centre_rc[0], centre_rc[1]]):
        return int(centre_rc[0] * grid.shape[1] + centre_rc[1])     # the goal itself is reachable
    low = np.maximum(centre_rc - radius_cells, 0)
    high = np.minimum(centre_rc + radius_cells + 1, np.array(grid.shape))
    if np.any(high <= low):
        return None
    window = cost[low[0]:high[0], low[1]:high[1]]
    rr, cc = np.mgrid[low[0]:high[0], low[1]:high[1]]
    distance_m = np.linalg.norm(grid.centres_of(np.column_stack([rr.ravel(), cc.ravel()])) - goal_ne, axis=1)
    distance_m = distance_m.reshape(window.shape)
    candidates = np.isfinite(window) & (distance_m <= tolerance_m + 0.5 * grid.resolution_m)
    if not candidates.any():
        return None
    # nearest first; among cells within a cell's width of the nearest, the cheapest to reach
    nearest_m = distance_m[candidates].min()
    near = candidates & (distance_m <= nearest_m + grid.resolution_m)
    index = np.argmin(np.where(near, window, np.inf))
    r, c = np.unravel_index(index, window.shape)
    return int((r + low[0]) * grid.shape[1] + (c + low[1]))
