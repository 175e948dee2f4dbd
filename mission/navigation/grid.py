"""The grid a leg is planned on: the remembered obstacles (``perception.obstacle_map``) grown by
the vehicle's clearance, people grown by the stand-off, and the geofence.

What keeps what away:

- everything the map has seen standing in the flight band grows by ``clearance_m`` (the body's
  radius and a margin for the controller's tracking error);
- people grow by the stand-off and a margin: those the detector saw (two frames agreeing, see
  ``MissionContext.people_near_ne``), and standing things of a person's footprint and height in
  the map, which covers someone the detector missed;
- outside the geofence less its margin is blocked;
- unseen cells are free but cost more (``UNSEEN_COST``): the route prefers floor it has seen,
  and the vehicle looks where it flies before it gets there;
- cells near anything blocked cost more (``EDGE_COST`` within ``EDGE_MARGIN_M``): routes keep
  to the middle of a gap.

A vehicle inside a margin (an approach ends inside the margin kept from people in transit; a
walker, the wind or a drifted estimate puts it inside one) must be able to plan its way out,
never further in: the cells of the margins it stands in that lie no deeper in them than it does
(and outside what it must never enter: ``never_clearance_m`` from obstacles, its body's radius;
``person_never_m`` from people) are free, at ``ESCAPE_COST`` a cell, so the route leaves by
the shortest way and never round the person or the wall it is too near.

Obstacles grow by half a cell more than their clearance: a point the depth saw lies anywhere in
its cell, and the growth is measured between cell centres. And they grow with the age of what
was seen (``KeepOut.drift_mps`` a second, at most ``MAX_AGE_MARGIN_M``): the position estimate
drifts, so a wall the camera saw a while ago may stand nearer than the map says.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy import ndimage

from mission.geometry import FENCE_MARGIN_M
from mission.schema import Geofence
from perception.obstacle_map import MapSnapshot
from planner.floor_grid import FloorGrid, disk_footprint, inflate

# A standing thing counts as person-sized when its footprint spans at most PERSON_EXTENT_M and its
# top is between PERSON_MIN_TOP_M and PERSON_TOP_M (people are 1.55-1.9 m tall; a pillar seen from
# afar shows its top higher); the same rule as the approach's depth check (planner.depth_astar).
PERSON_EXTENT_M = 1.0
PERSON_MIN_TOP_M = 1.2
PERSON_TOP_M = 2.1
UNSEEN_COST = 0.5
EDGE_COST = 2.0
EDGE_MARGIN_M = 0.4
WINDOW_MARGIN_M = 6.0      # the grid spans start and goal with this much round them
START_FREE_M = 0.3
MAX_AGE_MARGIN_M = 0.3
AGE_STEP_M = 0.1
TIGHT_PERSON_MARGIN_M = 0.1
TIGHT_FENCE_MARGIN_M = 0.3
NEVER_FENCE_MARGIN_M = 0.1
BODY_RADIUS_M = 0.25        # a person's body round its centre (sim.world_model.PERSON_RADIUS_M)
ESCAPE_COST = 5.0


@dataclass(frozen=True)
class KeepOut:
    """How far the vehicle's centre keeps from things."""

    clearance_m: float                    # from anything standing in the flight band
    person_m: float                       # from people (the stand-off and a margin)
    fence: Geofence | None = None
    people_ne: tuple[tuple[float, float], ...] = field(default=())   # people seen, by the detector
    discs: tuple[tuple[float, float, float], ...] = field(default=())  # (north, east, radius): more to keep from
    # (north, east, radius): what the map and the detector show there is not kept from (the
    # person an approach goes to: their own disc, in ``discs``, says how near)
    spare: tuple[tuple[float, float, float], ...] = field(default=())
    hard_clearance_m: float = 0.0         # the tight grid's clearance (0: clearance_m)
    person_hard_m: float = 0.0            # the tight grid's distance from people (0: person_m)
    # never nearer than these, not even to get out of a margin the vehicle finds itself in
    # (0: the hard limits): the body's radius from things, the stand-off's tolerance from people
    never_clearance_m: float = 0.0
    person_never_m: float = 0.0
    drift_mps: float = 0.0                # how fast the position estimate may drift from the truth


@dataclass(frozen=True)
class PlanningGrid:
    grid: FloorGrid                       # blocked cells
    extra_cost: np.ndarray                # per cell, >= 0
    known: np.ndarray                     # cells the map has evidence for


def planning_grid(snapshot: MapSnapshot, start_ne: np.ndarray, goal_ne: np.ndarray, keep: KeepOut, *,
                  tight: bool = False) -> PlanningGrid:
    """The grid over start and goal (and a margin) with everything grown as the docstring says.

    ``tight``: everything grown by its hard limit only (people by ``person_hard_m`` and
    ``TIGHT_PERSON_MARGIN_M``, the fence by ``TIGHT_FENCE_MARGIN_M``): the grid to try when the
    margins close every way, as between two people standing a little more than two stand-offs apart.
    """
    if tight:
        keep = replace(keep, clearance_m=keep.hard_clearance_m or keep.clearance_m,
                       person_m=(keep.person_hard_m or keep.person_m) + TIGHT_PERSON_MARGIN_M)
    window = _window(snapshot, np.stack([start_ne, goal_ne]))
    resolution_m = snapshot.resolution_m
    occupied = snapshot.occupied[window]
    origin_ne = snapshot.origin_ne + np.array([window[0].start, window[1].start]) * resolution_m
    like = FloorGrid(occupied, origin_ne, resolution_m)
    spared = np.zeros(occupied.shape, dtype=bool)
    for north, east, radius_m in keep.spare:
        spared |= _discs(like, [(north, east)], radius_m)
    occupied = occupied & ~spared
    people = person_sized(occupied, snapshot.top_m[window], resolution_m)
    people_ne = [ne for ne in keep.people_ne
                 if not any(np.hypot(ne[0] - n, ne[1] - e) < r for n, e, r in keep.spare)]
    never_m = keep.never_clearance_m or keep.hard_clearance_m or keep.clearance_m
    person_never_m = keep.person_never_m or keep.person_hard_m or keep.person_m
    fence_margin_m = TIGHT_FENCE_MARGIN_M if tight else FENCE_MARGIN_M
    age_s = snapshot.age_s()[window]
    age_margin_m = np.clip(keep.drift_mps * np.where(np.isfinite(age_s), age_s, 0.0), 0.0, MAX_AGE_MARGIN_M)
    blocked, never = (_grown(like, occupied, people, people_ne, keep.discs, keep.fence, clearance_m, person_m,
                             fence_m, disc_cap_m, age_margin_m)
                      for clearance_m, person_m, fence_m, disc_cap_m in (
                          (keep.clearance_m, keep.person_m, fence_margin_m, np.inf),
                          (never_m, person_never_m, NEVER_FENCE_MARGIN_M, person_never_m)))
    start_disc = _discs(like, [tuple(start_ne)], START_FREE_M)
    # how deep each blocked cell lies in the margins: the way out never goes deeper than the start
    depth_m = ndimage.distance_transform_edt(blocked) * resolution_m
    start_rc = like.cells_of(start_ne)[0]
    inside = like.inside(start_rc[None])[0]
    start_depth_m = float(depth_m[start_rc[0], start_rc[1]]) if inside else 0.0
    shallower = depth_m <= start_depth_m + resolution_m
    escape = _escape((blocked & ~never & shallower) | start_disc, start_rc) & blocked
    blocked &= ~(escape | start_disc)
    grid = like.with_occupied(blocked)
    known = snapshot.known[window]
    extra_cost = cost_map(blocked, known, resolution_m) + ESCAPE_COST * escape
    return PlanningGrid(grid, extra_cost, known)


def _grown(like: FloorGrid, occupied: np.ndarray, people: np.ndarray, people_ne, discs, fence: Geofence | None,
           clearance_m: float, person_m: float, fence_margin_m: float, disc_cap_m: float,
           age_margin_m: np.ndarray) -> np.ndarray:
    """Everything blocked with obstacles grown by ``clearance_m`` and people by ``person_m``; the
    discs (people too, only predicted) by their radius, at most ``disc_cap_m`` (the hard limit
    of a person's)."""
    resolution_m = like.resolution_m
    # what was seen long ago grows more: in AGE_STEPS bands of its age's margin
    blocked = np.zeros(occupied.shape, dtype=bool)
    for low_m in np.arange(0.0, MAX_AGE_MARGIN_M + 1e-9, AGE_STEP_M):
        band = occupied & (age_margin_m >= low_m - 1e-9) & (age_margin_m < low_m + AGE_STEP_M - 1e-9)
        if low_m >= MAX_AGE_MARGIN_M - 1e-9:
            band = occupied & (age_margin_m >= low_m - 1e-9)
        if band.any():
            blocked |= inflate(band, clearance_m + 0.5 * resolution_m + float(low_m), resolution_m)
    # the depth shows a body's surface, its centre (where the stand-off is measured) is behind it
    blocked |= inflate(people, person_m - BODY_RADIUS_M, resolution_m)
    blocked |= _discs(like, people_ne, person_m)
    for north, east, radius_m in discs:
        blocked |= _discs(like, [(north, east)], min(radius_m, disc_cap_m))
    if fence is not None:
        blocked |= ~_inside_fence(like, fence, fence_margin_m)
    return blocked


def _escape(margin: np.ndarray, start_rc: np.ndarray) -> np.ndarray:
    """The cells of ``margin`` connected to the start cell (none when the start is not in it)."""
    rows, cols = margin.shape
    r, c = int(start_rc[0]), int(start_rc[1])
    if not (0 <= r < rows and 0 <= c < cols) or not margin[r, c]:
        return np.zeros(margin.shape, dtype=bool)
    labels, _ = ndimage.label(margin, structure=np.ones((3, 3), dtype=bool))
    return labels == labels[r, c]


def cost_map(blocked: np.ndarray, known: np.ndarray, resolution_m: float) -> np.ndarray:
    extra = UNSEEN_COST * ~known
    if blocked.any():
        clearance_m = ndimage.distance_transform_edt(~blocked) * resolution_m
        extra = extra + EDGE_COST * np.clip((EDGE_MARGIN_M - clearance_m) / EDGE_MARGIN_M, 0.0, 1.0)
    return extra


def person_sized(occupied: np.ndarray, top_m: np.ndarray, resolution_m: float) -> np.ndarray:
    """The occupied cells that belong to a standing thing of a person's footprint and height."""
    labels, count = ndimage.label(ndimage.binary_dilation(occupied), structure=np.ones((3, 3), dtype=bool))
    person = np.zeros(occupied.shape, dtype=bool)
    for index, window in enumerate(ndimage.find_objects(labels), start=1):
        if window is None:
            continue
        thing = (labels[window] == index) & occupied[window]
        rows, cols = np.nonzero(thing)
        if len(rows) == 0:
            continue
        extent_m = np.hypot(np.ptp(rows) + 1, np.ptp(cols) + 1) * resolution_m
        top = float(top_m[window][thing].max())
        if extent_m <= PERSON_EXTENT_M and PERSON_MIN_TOP_M <= top <= PERSON_TOP_M:
            person[window] |= thing
    return person


def _window(snapshot: MapSnapshot, points_ne: np.ndarray) -> tuple[slice, slice]:
    low = snapshot.cells_of(points_ne.min(axis=0) - WINDOW_MARGIN_M)[0]
    high = snapshot.cells_of(points_ne.max(axis=0) + WINDOW_MARGIN_M)[0] + 1
    rows, cols = snapshot.shape
    return (slice(int(np.clip(low[0], 0, rows - 1)), int(np.clip(high[0], 1, rows))),
            slice(int(np.clip(low[1], 0, cols - 1)), int(np.clip(high[1], 1, cols))))


def _discs(grid: FloorGrid, centres_ne, radius_m: float) -> np.ndarray:
    """The cells within ``radius_m`` of any of ``centres_ne``."""
    marked = np.zeros(grid.shape, dtype=bool)
    footprint = disk_footprint(radius_m, grid.resolution_m)
    half = footprint.shape[0] // 2
    for centre_ne in centres_ne:
        r, c = grid.cells_of(np.asarray(centre_ne, dtype=float))[0]
        r0, c0 = r - half, c - half
        rs = slice(max(r0, 0), min(r0 + footprint.shape[0], grid.shape[0]))
        cs = slice(max(c0, 0), min(c0 + footprint.shape[1], grid.shape[1]))
        if rs.start >= rs.stop or cs.start >= cs.stop:
            continue
        marked[rs, cs] |= footprint[rs.start - r0:rs.stop - r0, cs.start - c0:cs.stop - c0]
    return marked


def _inside_fence(grid: FloorGrid, fence: Geofence, margin_m: float) -> np.ndarray:
    rows, cols = grid.shape
    centres = grid.centres_of(np.stack(np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij"), axis=-1)
                              .reshape(-1, 2)).reshape(rows, cols, 2)
    north, east = centres[..., 0], centres[..., 1]
    return ((north >= fence.north_min_m + margin_m) & (north <= fence.north_max_m - margin_m)
            & (east >= fence.east_min_m + margin_m) & (east <= fence.east_max_m - margin_m))


def clear_line(snapshot, a_ne: np.ndarray, b_ne: np.ndarray, clearance_m: float, *, seen: bool = False,
               start_clear_m: float | None = None) -> bool:
    """Whether the straight line a→b keeps ``clearance_m`` from everything the map holds standing
    (and, ``seen``, runs over cells the camera has seen through: no move into what nobody looked at).

    ``start_clear_m``: the line starts that near something already (backing off from it): it
    must only draw away, never come nearer than it is."""
    count = max(2, int(np.linalg.norm(b_ne - a_ne) / snapshot.resolution_m) + 1)
    samples = a_ne + np.linspace(0.0, 1.0, count)[:, None] * (b_ne - a_ne)
    if seen:
        cells = snapshot.cells_of(samples[2:]) if len(samples) > 2 else snapshot.cells_of(samples[1:])
        inside = ((cells >= 0) & (cells < np.array(snapshot.shape))).all(axis=1)
        if not inside.all() or (snapshot.log_odds[cells[:, 0], cells[:, 1]] >= 0).any():
            return False
    standing = np.argwhere(snapshot.occupied)
    if not len(standing):
        return True
    centres = snapshot.centres_of(standing)
    near = centres[np.linalg.norm(centres - a_ne, axis=1) < np.linalg.norm(b_ne - a_ne) + clearance_m + 0.5]
    if not len(near):
        return True
    gap_m = np.min(np.linalg.norm(samples[:, None, :] - near[None, :, :], axis=-1), axis=1)
    if start_clear_m is not None:   # backing off: never nearer than the start, and clear at the end
        return bool(np.all(gap_m[1:] >= min(gap_m[0], start_clear_m) - 1e-6) and gap_m[-1] > min(clearance_m, gap_m[0]))
    return float(gap_m.min()) > clearance_m
