"""What a mission's straight legs would run into: the warnings ``validate`` prints with a world.

A mission needs no hand-drawn route (every leg is planned round what the camera shows), but a
user should see where the planner will have to go round something: a leg from one point of the
mission to the next (home, the ``via`` points, the sites) that, flown straight at the mission
altitude, would bring the vehicle's body within reach of an obstacle, a wall or an occluder.
"""
from __future__ import annotations

import numpy as np

from mission.schema import GotoStep, Mission, RtlStep

SAMPLE_M = 0.1


def straight_leg_warnings(mission: Mission, world) -> list[str]:
    """One ``file:line: steps[i].goto: warning: ...`` line per leg that crosses something."""
    from sim.clearance import WorldClearance

    clearance = WorldClearance(world)
    limit_m = mission.vehicle.radius_m + 0.05
    down_m = -mission.vehicle.altitude_m
    here_ne = np.asarray(world.home_ned[:2], dtype=float)
    here_name = "home"
    warnings = []
    for step in mission.steps:
        if isinstance(step, GotoStep):
            points = [(np.asarray(p, dtype=float), f"via point {i + 1}") for i, p in enumerate(step.via_ne)]
            points.append((np.asarray(mission.sites_ne[step.site], dtype=float), step.site))
            field = f"steps[{step.index}].goto"
        elif isinstance(step, RtlStep):
            points = [(np.asarray(world.home_ned[:2], dtype=float), "home")]
            field = f"steps[{step.index}].rtl"
        else:
            continue
        for point_ne, name in points:
            hit = _first_hit(clearance, here_ne, point_ne, down_m, limit_m)
            if hit is not None:
                warnings.append(f"{mission.path}:{step.line}: {field}: warning: the straight leg from {here_name} "
                                f"to {name} runs into {hit}: the planner will go round it")
            here_ne, here_name = point_ne, name
    return warnings


def _first_hit(clearance, a_ne: np.ndarray, b_ne: np.ndarray, down_m: float, limit_m: float) -> str | None:
    count = max(2, int(np.linalg.norm(b_ne - a_ne) / SAMPLE_M) + 1)
    for point_ne in a_ne + np.linspace(0.0, 1.0, count)[:, None] * (b_ne - a_ne):
        nearest = clearance.obstacle(np.array([point_ne[0], point_ne[1], down_m]))
        if nearest.distance_m < limit_m:
            return nearest.what
    return None
