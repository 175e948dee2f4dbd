"""Handover missions nobody routed: a random world of one family and the mission to fly in it.

:func:`handover_scenario` draws a world with :func:`sim.generate.handover_world` (a doctor near
the hospital, a victim near the accident, bystanders), checks on the world's ground truth that
a vehicle can do the handover at all (every site and both stand-off rings reachable from home
with the clearance, people kept at the stand-off), drawing again when not, and writes the
mission: take off, fetch from the doctor, deliver to the victim, return. There is no ``via``:
routing is the executive's job. The same (family, seed) always gives the same scenario.

``humandiffusion campaign --worlds FAMILY:N,...`` flies them; ``humandiffusion scenario`` writes
one out for a user to look at, edit and fly.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from planner.route import plan_route

MISSION_TEMPLATE = """\
# A generated handover ({family}, seed {seed}): fetch a kit from the doctor, bring it to the victim.
name: {name}
world: world.yaml
vehicle:
  altitude_m: 1.5
  speed_mps: 0.4
safety:
  standoff_m: 1.0
  max_speed_mps: 1.0
  min_battery_pct: 30
planner:
  kind: diffusion
perception:
  detector: yolo
  match_radius_m: 5.0
steps:
  - takeoff
  - goto: hospital
  - find: {{role: doctor, near: hospital, timeout_s: 90}}
  - approach: {{target: doctor, timeout_s: 150}}
  - grip: grab
  - goto: accident
  - find: {{role: victim, near: accident, timeout_s: 90}}
  - approach: {{target: victim, timeout_s: 150}}
  - grip: release
  - rtl
"""
# What the ground-truth check keeps: the vehicle's clearance (its radius and a margin) from
# obstacles and the stand-off from people; an approach ends on the ring just outside it. The
# clearance is a little more than the tightest the executive flies (its radius and 0.12 m,
# and half a map cell): a doorway that passes the check is one it can fly through.
CHECK_CLEARANCE_M = 0.45
CHECK_STANDOFF_M = 1.0
RING_M = (1.15, 1.45)
CHECK_RESOLUTION_M = 0.1
ATTEMPTS = 20


@dataclass(frozen=True)
class Scenario:
    family: str
    seed: int
    world_data: dict
    mission_text: str

    @property
    def name(self) -> str:
        return f"{self.family}-{self.seed:04d}"

    def write(self, directory: Path) -> Path:
        """Write ``world.yaml`` and ``mission.yaml`` into ``directory``; the mission's path."""
        directory.mkdir(parents=True, exist_ok=True)
        (directory / "world.yaml").write_text(yaml.safe_dump(self.world_data, sort_keys=False), encoding="utf-8")
        path = directory / "mission.yaml"
        path.write_text(self.mission_text, encoding="utf-8")
        return path


def handover_scenario(family: str, seed: int) -> Scenario:
    """The scenario of ``family`` and ``seed`` (see the module docstring)."""
    from sim.generate import FAMILIES, handover_world
    from sim.world import world_to_data

    if family not in FAMILIES:
        raise ValueError(f"unknown world family {family!r}; expected one of {', '.join(FAMILIES)}")
    rng = np.random.default_rng([seed, FAMILIES.index(family)])
    for _ in range(ATTEMPTS):
        try:
            world = handover_world(rng, family, name=f"{family}-{seed:04d}")
        except RuntimeError:        # too crowded to place everything: draw again
            continue
        if feasible(world):
            mission = MISSION_TEMPLATE.format(family=family, seed=seed, name=f"handover-{family}-{seed:04d}")
            return Scenario(family, seed, world_to_data(world), mission)
    raise RuntimeError(f"no feasible {family} handover in {ATTEMPTS} draws for seed {seed}")


def feasible(world) -> bool:
    """Whether home reaches both sites and both people's stand-off rings on the ground truth."""
    grid = world.occupancy_grid(CHECK_RESOLUTION_M, CHECK_CLEARANCE_M, CHECK_STANDOFF_M)
    floor = _as_floor_grid(grid)
    home_ne = np.asarray(world.home_ned[:2], dtype=float)
    for site in world.sites.values():
        if plan_route(floor, home_ne, site.position_ned[:2], goal_tolerance_m=0.3) is None:
            return False
    centres = floor.centres_of(np.argwhere(np.ones(floor.shape, dtype=bool))).reshape(*floor.shape, 2)
    for role in ("doctor", "victim"):
        person = next(p for p in world.people if p.role == role)
        distance_m = np.linalg.norm(centres - person.position_at(0.0)[:2], axis=-1)
        ring = (distance_m >= RING_M[0]) & (distance_m <= RING_M[1])
        if plan_route(floor, home_ne, person.position_at(0.0)[:2], goal_cells=ring) is None:
            return False
    return True


def _as_floor_grid(grid):
    from planner.floor_grid import FloorGrid
    return FloorGrid(grid.occupied, grid.origin_ne, grid.resolution_m)


def parse_worlds(text: str) -> tuple[tuple[str, int], ...]:
    """``open_room:25,yard:10`` as ((family, count), ...); ValueError names what is wrong."""
    from sim.generate import FAMILIES

    worlds = []
    for item in text.split(","):
        family, _, count = item.strip().partition(":")
        if family not in FAMILIES:
            raise ValueError(f"unknown world family {family!r} (families: {', '.join(FAMILIES)})")
        if not count.strip().isdigit() or not 1 <= int(count) <= 10_000:
            raise ValueError(f"{family}: give a count from 1 to 10000, as {family}:25")
        worlds.append((family, int(count)))
    return tuple(worlds)
