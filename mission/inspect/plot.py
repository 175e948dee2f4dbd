"""A top-down map of a flight: the world, the flown track, the planned paths, the goal estimates
with their covariance ellipses, the detections, and where each step began and ended.

North is up and east to the right (the axes are the world's local NED metres). The track is
the vehicle's ``LOCAL_POSITION_NED`` from the tlog; paths, goals and detections come from the
blackboard keys the status log recorded (``/planner/plan``, ``/targets/<role>``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.patches as mpatches  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mission import blackboard as bb  # noqa: E402
from mission.behaviours.find import CoastToLastKnownGoal  # noqa: E402
from mission.inspect import episodes  # noqa: E402
from mission.inspect.logdir import FlightLog  # noqa: E402
from mission.inspect.report import standoff_from_mission  # noqa: E402

FIGURE_SIZE_IN = (13.0, 10.0)
DPI = 100
ELLIPSE_SIGMA = 2.0
MAX_ELLIPSES_PER_ROLE = 25     # beyond that the ellipses hide the map
MAX_CLOSE_UPS = 2
CLOSE_UP_HALF_M = 2.0
MAP_MARGIN_M = 1.0
ROLE_COLOURS = ("tab:blue", "tab:red", "tab:purple", "tab:olive", "tab:cyan")
_RESULT_COLOURS = {"succeeded": "tab:green", "failed": "tab:red", "preempted": "tab:orange", "running": "grey"}


@dataclass(frozen=True)
class GoalEstimate:
    role: str
    time_s: float
    goal_ne: np.ndarray
    covariance_ne: np.ndarray | None
    state: str
    detected_ne: np.ndarray | None   # the detection the filter took in this frame, if any


def goal_estimates(log: FlightLog) -> list[GoalEstimate]:
    """The goal estimates the mission acted on, and the detection behind each where there was one.

    That is while the target was tracked, and while coasting only as long as the tree flew on
    the coasting goal: a track left behind (the mission moved on to someone else) is a bare
    prediction, drifting and growing, that says nothing about the flight.
    """
    coasting = [stretch for node in log.history.nodes if node.cls == CoastToLastKnownGoal.__name__
                for stretch in episodes.running_intervals(log.history, node.id)]
    estimates: list[GoalEstimate] = []
    for key in sorted({key for _, changed in log.history.board for key in changed if key.startswith("/targets/")}):
        role = key.rsplit("/", 1)[1]
        for time_s, target in log.history.key_changes(key):
            if not isinstance(target, dict) or target.get("goal_ned") is None:
                continue
            state = str(target.get("state", ""))
            if not (state == "tracking" or (state == "coasting" and _within(coasting, time_s))):
                continue
            covariance, detected = target.get("covariance_ne"), target.get("detected_ne")
            estimates.append(GoalEstimate(role, time_s, np.asarray(target["goal_ned"][:2], dtype=float),
                                          None if covariance is None else np.asarray(covariance, dtype=float),
                                          state, None if detected is None else np.asarray(detected, dtype=float)))
    return estimates


def _within(stretches: list[episodes.Interval], time_s: float) -> bool:
    return any(s.start_s <= time_s and (s.end_s is None or time_s <= s.end_s) for s in stretches)


def transit_routes(log: FlightLog) -> list[np.ndarray]:
    """The waypoints (N×3, NED) of every transit route the navigator flew."""
    return [np.asarray(route["waypoints_ned"], dtype=float) for _, route in log.history.key_changes(bb.ROUTE)
            if isinstance(route, dict) and route.get("waypoints_ned")]


def planned_paths(log: FlightLog) -> list[np.ndarray]:
    """The waypoints (N×3, NED) of every approach path the tree flew."""
    return [np.asarray(plan["waypoints_ned"], dtype=float) for _, plan in log.history.key_changes(bb.PLAN)
            if isinstance(plan, dict) and plan.get("waypoints_ned")]


def draw_map(log: FlightLog) -> tuple[plt.Figure, plt.Axes]:
    fig = plt.figure(figsize=FIGURE_SIZE_IN, dpi=DPI)
    ax = fig.add_axes((0.05, 0.06, 0.58, 0.88))
    key_ax = fig.add_axes((0.62, 0.06, 0.37, 0.88))
    key_ax.axis("off")
    world = log.world()
    roles = sorted({estimate.role for estimate in goal_estimates(log)} | _people_roles(world))
    colours = {role: ROLE_COLOURS[i % len(ROLE_COLOURS)] for i, role in enumerate(roles)}
    _draw_flight(ax, log, world, colours)
    track = log.track
    _draw_steps(ax, key_ax, log)
    _draw_approaches(fig, log, world, colours)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    _set_limits(ax, world, track)
    ax.set_aspect("equal", adjustable="box")
    ax.grid(True, lw=0.3, alpha=0.5)
    summary = log.summary
    duration_s = summary.get("duration_s", log.history.times_s[-1] - log.history.times_s[0])
    ax.set_title(f"{log.name}: {summary['outcome']} after {duration_s:.0f} s", fontsize=11)
    handles, labels = ax.get_legend_handles_labels()
    key_ax.legend(handles, labels, loc="lower left", fontsize=8.5, frameon=False)
    return fig, ax


def _draw_flight(ax: plt.Axes, log: FlightLog, world, colours: dict[str, str]) -> None:
    """The world, the planned paths, the goal estimates and the track."""
    if world is not None:
        _draw_world(ax, world, colours, end_s=log.history.times_s[-1])
    for i, route_ned in enumerate(transit_routes(log)):
        ax.plot(route_ned[:, 1], route_ned[:, 0], color="tab:purple", lw=0.6, alpha=0.35, ls="--", zorder=3,
                label="planned routes" if i == 0 else None)
    for i, path_ned in enumerate(planned_paths(log)):
        ax.plot(path_ned[:, 1], path_ned[:, 0], color="tab:cyan", lw=0.8, alpha=0.6, zorder=3,
                label="planned paths" if i == 0 else None)
    _draw_goals(ax, goal_estimates(log), colours)
    track = log.track
    if len(track):
        ax.plot(track.position_ned[:, 1], track.position_ned[:, 0], color="black", lw=1.4, zorder=5,
                label="flown (LOCAL_POSITION_NED)")
    _draw_contact(ax, log.summary)


def _draw_contact(ax: plt.Axes, summary: dict) -> None:
    """Where the body touched something (a crash), and the closest true approach to obstacles."""
    closest = summary.get("closest_obstacle")
    if closest:
        north, east = closest["position_ned"][:2]
        ax.plot(east, north, "D", ms=6, color="gold", mec="black", mew=0.5, zorder=8,
                label=f"closest to an obstacle: {closest['distance_m']:.2f} m")
    contact = summary.get("contact")
    if contact:
        north, east = contact["position_ned"][:2]
        ax.plot(east, north, "*", ms=16, color="red", mec="black", mew=0.7, zorder=9,
                label=f"crash: hit {contact['what']}")


def _draw_approaches(fig: plt.Figure, log: FlightLog, world, colours: dict[str, str]) -> None:
    """A close-up of each approach, around the last goal it planned for, with the stand-off circle."""
    last_goal_ne: dict[str, np.ndarray] = {}
    for _, plan in log.history.key_changes(bb.PLAN):
        if isinstance(plan, dict) and plan.get("goal_ned") is not None:
            last_goal_ne[plan["role"]] = np.asarray(plan["goal_ned"][:2], dtype=float)
    standoff_m = standoff_from_mission(log.mission_text)
    for i, (role, goal_ne) in enumerate(list(last_goal_ne.items())[:MAX_CLOSE_UPS]):
        zoom = fig.add_axes((0.64 + i * 0.18, 0.36, 0.16, 0.22))
        _draw_flight(zoom, log, world, colours)
        if standoff_m is not None:
            zoom.add_patch(mpatches.Circle((goal_ne[1], goal_ne[0]), standoff_m, fill=False, ls="--", lw=0.8,
                                           ec=colours.get(role, "grey"), zorder=4))
        zoom.set_xlim(goal_ne[1] - CLOSE_UP_HALF_M, goal_ne[1] + CLOSE_UP_HALF_M)
        zoom.set_ylim(goal_ne[0] - CLOSE_UP_HALF_M, goal_ne[0] + CLOSE_UP_HALF_M)
        zoom.set_aspect("equal", adjustable="box")
        zoom.tick_params(labelsize=6)
        zoom.set_title(f"approach to {role}" + (f" ({standoff_m:g} m stand-off)" if standoff_m else ""),
                       fontsize=8)


def save_plot(log: FlightLog, path: Path) -> None:
    fig, _ = draw_map(log)
    try:
        fig.savefig(path, dpi=DPI)
    finally:
        plt.close(fig)


def _set_limits(ax: plt.Axes, world, track) -> None:
    """The arena (or the track) and a margin: far-off ellipses must not shrink the map."""
    if world is not None:
        arena = world.arena
        north, east = (arena.north_min, arena.north_max), (arena.east_min, arena.east_max)
    elif len(track):
        north = (track.position_ned[:, 0].min(), track.position_ned[:, 0].max())
        east = (track.position_ned[:, 1].min(), track.position_ned[:, 1].max())
    else:
        return
    ax.set_xlim(east[0] - MAP_MARGIN_M, east[1] + MAP_MARGIN_M)
    ax.set_ylim(north[0] - MAP_MARGIN_M, north[1] + MAP_MARGIN_M)


def _people_roles(world) -> set[str]:
    return {person.role for person in world.people} if world is not None else set()


def _draw_world(ax: plt.Axes, world, colours: dict[str, str], end_s: float) -> None:
    """The arena, obstacles, occluders, sites and home; people where they started, and where
    walking ones were at ``end_s`` (the world's clock is the mission's)."""
    from sim.world import BoxObstacle, CylinderObstacle

    arena = world.arena
    ax.add_patch(mpatches.Rectangle((arena.east_min, arena.north_min), arena.east_max - arena.east_min,
                                    arena.north_max - arena.north_min, fill=False, ls="--", lw=0.8,
                                    ec="grey", label="arena"))
    for i, obstacle in enumerate(world.obstacles):
        label = "obstacles" if i == 0 else None
        if isinstance(obstacle, BoxObstacle):
            corners_ne = _rectangle_ne(obstacle.centre_ne, obstacle.size_m[:2], obstacle.yaw_rad)
            ax.add_patch(mpatches.Polygon(corners_ne[:, ::-1], closed=True, fc="0.55", ec="0.3", zorder=2,
                                          label=label))
        elif isinstance(obstacle, CylinderObstacle):
            ax.add_patch(mpatches.Circle((obstacle.centre_ne[1], obstacle.centre_ne[0]), obstacle.radius_m,
                                         fc="0.55", ec="0.3", zorder=2, label=label))
    for i, occluder in enumerate(world.occluders):
        ax.add_patch(mpatches.Ellipse((occluder.centre_ne[1], occluder.centre_ne[0]), occluder.size_m[1],
                                      occluder.size_m[0], angle=-math.degrees(occluder.yaw_rad), fc="tab:green",
                                      alpha=0.3, ec="darkgreen", zorder=2, label="occluders" if i == 0 else None))
    for name, site in world.sites.items():
        ax.plot(site.position_ned[1], site.position_ned[0], marker="^", ms=8, color="tab:orange", zorder=4)
        ax.annotate(name, (site.position_ned[1], site.position_ned[0]), xytext=(5, 5),
                    textcoords="offset points", fontsize=8, color="tab:orange")
    ax.plot(world.home_ned[1], world.home_ned[0], marker="s", ms=7, color="black", mfc="none", zorder=4)
    ax.annotate("home", (world.home_ned[1], world.home_ned[0]), xytext=(5, -10), textcoords="offset points",
                fontsize=8)
    walkers_labelled = False
    for person in world.people:
        route_ne = person.route_ned[:, :2]
        if person.moves:
            ax.plot(route_ne[:, 1], route_ne[:, 0], ls=":", color=colours[person.role], lw=1.0, zorder=3)
            end_ned = world.person_position_ned(person, end_s)
            ax.plot(end_ned[1], end_ned[0], marker="*", ms=13, mfc="none", mec=colours[person.role], mew=1.2,
                    zorder=6, label=None if walkers_labelled else "walking people at the end")
            walkers_labelled = True
        ax.plot(person.position_ned[1], person.position_ned[0], marker="*", ms=13, color=colours[person.role],
                mec="black", mew=0.5, zorder=6)
        ax.annotate(person.name if person.name == person.role else f"{person.name} ({person.role})",
                    (person.position_ned[1], person.position_ned[0]), xytext=(6, -12), textcoords="offset points",
                    fontsize=8, color=colours[person.role])


def _draw_goals(ax: plt.Axes, estimates: list[GoalEstimate], colours: dict[str, str]) -> None:
    for role in sorted({estimate.role for estimate in estimates}):
        mine = [estimate for estimate in estimates if estimate.role == role]
        colour = colours[role]
        goals_ne = np.array([estimate.goal_ne for estimate in mine])
        ax.plot(goals_ne[:, 1], goals_ne[:, 0], ".", ms=3, color=colour, alpha=0.7, zorder=6,
                label=f"{role} goal estimates")
        seen = np.array([e.detected_ne for e in mine if e.detected_ne is not None]).reshape(-1, 2)
        ax.plot(seen[:, 1], seen[:, 0], "x", ms=5, mew=1.0, color="black", mec=colour, zorder=8,
                label=f"{role} detections")
        with_cov = [estimate for estimate in mine if estimate.covariance_ne is not None]
        step = max(1, math.ceil(len(with_cov) / MAX_ELLIPSES_PER_ROLE))
        for i, estimate in enumerate(with_cov[::step]):
            assert estimate.covariance_ne is not None
            ax.add_patch(_ellipse(estimate.goal_ne, estimate.covariance_ne, colour,
                                  f"{role} goal {ELLIPSE_SIGMA:g}σ" if i == 0 else None))


def _draw_steps(ax: plt.Axes, key_ax: plt.Axes, log: FlightLog) -> None:
    track = log.track
    lines = ["Steps (● began, ■ ended)"]
    for run in episodes.steps(log.history, log.summary):
        colour = _RESULT_COLOURS.get(run.result, "grey")
        duration_s = (run.end_s if run.end_s is not None else log.history.times_s[-1]) - run.start_s
        lines.append(f"{run.name}: {run.result}, {duration_s:.0f} s")
        start_ned = track.position_at(run.start_s)
        if start_ned is None:
            continue
        ax.plot(start_ned[1], start_ned[0], "o", ms=6, color=colour, mec="black", mew=0.5, zorder=7)
        ax.annotate(run.name.split()[0], (start_ned[1], start_ned[0]), xytext=(-10, 4), textcoords="offset points",
                    fontsize=8, weight="bold", zorder=8)
        end_ned = track.position_at(run.end_s) if run.end_s is not None else None
        if end_ned is not None:
            ax.plot(end_ned[1], end_ned[0], "s", ms=5, color=colour, mec="black", mew=0.5, zorder=7)
    fallbacks = episodes.fallbacks(log.history, log.summary)
    preempted = [fallback for fallback in fallbacks if fallback.kind == "safe state"]
    for i, fallback in enumerate(preempted):
        at_ned = track.position_at(fallback.start_s)
        if at_ned is not None:
            ax.plot(at_ned[1], at_ned[0], "X", ms=10, color="red", mec="black", mew=0.5, zorder=8,
                    label="safe state began" if i == 0 else None)
    if fallbacks:
        t0_s = log.history.times_s[0]
        lines += ["", "Fallbacks"]
        lines += [f"{fallback.start_s - t0_s:6.0f} s  {fallback.kind}: {_short(fallback.text)}"
                  for fallback in fallbacks]
    key_ax.text(0.0, 1.0, "\n".join(lines), va="top", ha="left", family="monospace", fontsize=8.5,
                transform=key_ax.transAxes)


def _rectangle_ne(centre_ne: np.ndarray, size_ne: np.ndarray, yaw_rad: float) -> np.ndarray:
    """The four corners (north, east) of a footprint yawed from north towards east."""
    half_n, half_e = np.asarray(size_ne, dtype=float) / 2.0
    local = np.array([[half_n, half_e], [half_n, -half_e], [-half_n, -half_e], [-half_n, half_e]])
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.asarray(centre_ne, dtype=float) + local @ np.array([[c, s], [-s, c]])


def _ellipse(centre_ne: np.ndarray, covariance_ne: np.ndarray, colour: str, label: str | None) -> mpatches.Ellipse:
    """The ``ELLIPSE_SIGMA`` ellipse of a north–east covariance, drawn in (east, north) axes."""
    eigenvalues, eigenvectors = np.linalg.eigh(covariance_ne)
    major_n, major_e = eigenvectors[:, 1]
    width, height = 2.0 * ELLIPSE_SIGMA * np.sqrt(np.maximum(eigenvalues[::-1], 0.0))
    angle_deg = math.degrees(math.atan2(major_n, major_e))  # from the east axis towards north
    return mpatches.Ellipse((centre_ne[1], centre_ne[0]), width, height, angle=angle_deg, fill=False,
                            ec=colour, lw=0.7, alpha=0.8, zorder=6, label=label)


def _short(text: str, width: int = 44) -> str:
    return text if len(text) <= width else text[: width - 1] + "…"
