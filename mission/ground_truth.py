"""What only a simulator knows, scored while a dry run flies: the closest true approach to each
person and to any obstacle, and what the vehicle's body touched.

The executive calls :meth:`GroundTruth.observe` once a tick; the summary carries the result
(``closest_horizontal_approach_m``, ``closest_obstacle``, ``contact``, ``approach_ends``), and
the invariants (:mod:`mission.invariants`) and ``inspect`` read it from there.

An approach that succeeds by its own measure may still have closed in on the wrong thing (a
cluster of false detections on a wall, a stranger): :meth:`GroundTruth.approach_ended` scores
where it ended against the true person, and a flight whose approach ended more than
``MISSED_BEYOND_M`` outside the stand-off from them delivered to no one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from mission.geometry import horizontal_distance_m

# Above the floor by this much the vehicle is airborne: obstacles count from then on (sitting
# at home beside a wall is not an approach to it).
AIRBORNE_M = 0.3
# An approach ending this much beyond its stand-off from the true person missed them (the
# estimate's ordinary error and the stand-off's band are a few tenths of a metre).
MISSED_BEYOND_M = 1.0


@dataclass(frozen=True)
class Touch:
    """The body touching something at the scored position (an external SITL's flight)."""

    time_s: float
    what: str
    position_ned: np.ndarray


@dataclass
class GroundTruth:
    """Scores a flight against the world's truth.

    ``vehicle_ned``: the vehicle's true position (the built-in SITL's physics). ``people_ned``:
    where each person stands at a world time. ``obstacle_clearance``: a position's nearest
    obstacle, wall, ceiling or occluder (a :class:`sim.clearance.Nearest`), None in a world
    scored for people only. ``contact``: what the SITL's crash check saw the body touch.
    """

    vehicle_ned: Callable[[], np.ndarray]
    people_ned: Callable[[float], dict[str, np.ndarray]]
    obstacle_clearance: Callable[[np.ndarray], Any] | None = None
    contact: Callable[[], Any] = lambda: None
    source: str = "simulator"        # where the vehicle's position comes from (the SITL's physics)
    # With an external SITL nothing reports a touch: the body of this radius, at the scored
    # position, touching an obstacle is taken as one (0: rely on ``contact``)
    body_radius_m: float = 0.0
    closest_m: dict[str, float] = field(default_factory=dict)
    closest_at: dict[str, dict] = field(default_factory=dict)     # name -> when and where the closest was
    closest_obstacle: dict | None = None
    approach_ends: list[dict] = field(default_factory=list)
    touched: Any = None
    # how far the executive's world-frame position stood from the truth: largest, and at the end
    position_error_m: dict[str, float] = field(default_factory=lambda: {"largest": 0.0, "at_end": 0.0})

    def observe(self, t_s: float, believed_ned: Any = None) -> None:
        """Score the vehicle at ``t_s``; ``believed_ned`` is where the executive believes it is."""
        vehicle_ned = np.asarray(self.vehicle_ned(), dtype=float)
        if believed_ned is not None and self.source == "simulator":
            error_m = horizontal_distance_m(vehicle_ned, np.asarray(believed_ned, dtype=float))
            if math.isfinite(error_m):
                self.position_error_m = {"largest": max(self.position_error_m["largest"], round(error_m, 3)),
                                         "at_end": round(error_m, 3)}
        for name, person_ned in self.people_ned(t_s).items():
            distance_m = horizontal_distance_m(vehicle_ned, person_ned)
            if distance_m < self.closest_m.get(name, math.inf):
                self.closest_m[name] = distance_m
                self.closest_at[name] = {"time_s": round(float(t_s), 2),
                                         "vehicle_ned": [round(float(v), 2) for v in vehicle_ned]}
        if self.obstacle_clearance is None or -vehicle_ned[2] < AIRBORNE_M:
            return
        nearest = self.obstacle_clearance(vehicle_ned)
        if self.body_radius_m > 0 and self.touched is None and nearest.distance_m < self.body_radius_m:
            self.touched = Touch(float(t_s), nearest.what, vehicle_ned.copy())
        if self.closest_obstacle is None or nearest.distance_m < self.closest_obstacle["distance_m"]:
            self.closest_obstacle = {"distance_m": round(float(nearest.distance_m), 3), "what": nearest.what,
                                     "time_s": round(float(t_s), 2),
                                     "position_ned": [round(float(v), 2) for v in vehicle_ned]}

    def approach_ended(self, step_name: str, role: str, standoff_m: float, t_s: float) -> None:
        """Score a succeeded approach to ``role`` (a person's name in the world) as it ends."""
        person_ned = self.people_ned(t_s).get(role)
        if person_ned is None:
            return      # the world names nobody so: nothing to score against
        distance_m = horizontal_distance_m(np.asarray(self.vehicle_ned(), dtype=float), person_ned)
        self.approach_ends.append({"step": step_name, "role": role, "time_s": round(float(t_s), 2),
                                   "true_distance_m": round(float(distance_m), 2),
                                   "missed": bool(distance_m > standoff_m + MISSED_BEYOND_M)})

    def missed(self) -> dict | None:
        """The first approach that ended far from its true person, if any."""
        return next((end for end in self.approach_ends if end["missed"]), None)

    def summary(self) -> dict:
        """The figures for ``summary.json``."""
        contact = self.contact() or self.touched
        return {
            "closest_horizontal_approach_m": dict(self.closest_m),
            "closest_horizontal_approach_at": dict(self.closest_at),
            "closest_obstacle": self.closest_obstacle,
            "contact": None if contact is None else {
                "time_s": round(float(contact.time_s), 2), "what": contact.what,
                "position_ned": [round(float(v), 2) for v in contact.position_ned]},
            "approach_ends": list(self.approach_ends),
            "position_error_m": dict(self.position_error_m) if self.source == "simulator" else None,
            "ground_truth": self.source,
        }
