"""The mission as the executive sees it: plain, validated dataclasses.

:mod:`mission.loader` builds these from a YAML file (see ``missions/README.md`` for the
format); :mod:`mission.tree` turns them into a behaviour tree. Every step remembers the line it
came from so that the tree, the status log and error messages can point back at the file.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class VehicleConfig:
    connection: str | None = None
    altitude_m: float = 1.5
    speed_mps: float = 0.3
    radius_m: float = 0.25       # the body: a sphere round the centre (the paper's frame, props included)
    # how fast the position estimate may drift from the truth (m/s): what the obstacle map saw a
    # while ago is kept from by this much more a second (at most 0.3 m more), and the drift is
    # measured from the camera and corrected (mission.relocalise); 0: the estimate is trusted
    estimate_drift_mps: float = 0.02
    signing_key_file: Path | None = None   # MAVLink 2 signing key (common.signing), read at connect time


@dataclass(frozen=True)
class Geofence:
    """A box in local NED: north/east bounds and a ceiling above the floor (all metres)."""

    north_min_m: float
    north_max_m: float
    east_min_m: float
    east_max_m: float
    ceiling_m: float

    def contains(self, position_ned: np.ndarray, margin_m: float = 0.0) -> bool:
        north, east, down = (float(x) for x in position_ned[:3])
        return (self.north_min_m - margin_m <= north <= self.north_max_m + margin_m
                and self.east_min_m - margin_m <= east <= self.east_max_m + margin_m
                and -down <= self.ceiling_m + margin_m)


@dataclass(frozen=True)
class SafetyConfig:
    standoff_m: float = 1.0
    max_speed_mps: float = 1.0
    geofence: Geofence | None = None
    min_battery_pct: float = 20.0
    link_timeout_s: float = 2.0      # quiet this long: hold still (nothing that moves is sent)
    # quiet this long: the mission is over (None: the autopilot's FS_GCS_TIMEOUT less a second)
    link_ride_out_s: float | None = None
    hold_s: float = 2.0          # how long the safe state holds before it leaves (RTL or land)
    on_fault: str = "rtl"        # "rtl" | "land"


@dataclass(frozen=True)
class PlannerConfig:
    kind: str = "diffusion"      # "diffusion" | "astar"
    # "map": every leg planned round what the camera has shown; "straight": legs flown as straight
    # lines without looking (no obstacle map, no guard): what a mission that draws its own route
    # gets, and a comparison
    transit: str = "map"
    replan_period_s: float = 2.0
    replan_goal_moved_m: float = 0.3
    sampling_steps: int | None = None


@dataclass(frozen=True)
class PerceptionConfig:
    detector: str = "yolo"       # "yolo" | "oracle"
    confidence_min: float = 0.3  # the shipped detector on 500 validation frames: precision 0.97, recall 0.96
    weights: Path | None = None
    coast_s: float = 8.0         # how long a lost target is flown to on its predicted goal
    match_radius_m: float = 4.0  # how far from the expected site a person may be to be the target


@dataclass(frozen=True)
class Step:
    """Base of every step: its index in ``steps`` (0-based) and its line in the file."""

    index: int
    line: int | None

    @property
    def kind(self) -> str:
        return type(self).__name__.removesuffix("Step").lower()

    def describe(self) -> str:
        return self.kind


@dataclass(frozen=True)
class TakeoffStep(Step):
    altitude_m: float = 1.5

    def describe(self) -> str:
        return f"take off to {self.altitude_m:g} m"


@dataclass(frozen=True)
class GotoStep(Step):
    site: str = ""
    via_ne: tuple[tuple[float, float], ...] = ()

    def describe(self) -> str:
        return f"go to {self.site}"


@dataclass(frozen=True)
class FindStep(Step):
    role: str = ""
    near: str = ""
    timeout_s: float = 60.0

    def describe(self) -> str:
        return f"find {self.role} near {self.near}"


@dataclass(frozen=True)
class ApproachStep(Step):
    target: str = ""
    near: str = ""               # the site of the find step that looked for this target
    standoff_m: float = 1.0
    timeout_s: float = 120.0

    def describe(self) -> str:
        return f"approach {self.target} to {self.standoff_m:g} m"


@dataclass(frozen=True)
class GripStep(Step):
    grab: bool = True

    def describe(self) -> str:
        return "grab" if self.grab else "release"


@dataclass(frozen=True)
class HoldStep(Step):
    seconds: float = 1.0

    def describe(self) -> str:
        return f"hold {self.seconds:g} s"


@dataclass(frozen=True)
class LandStep(Step):
    def describe(self) -> str:
        return "land"


@dataclass(frozen=True)
class RtlStep(Step):
    def describe(self) -> str:
        return "return to launch"


@dataclass(frozen=True)
class Mission:
    name: str
    path: Path
    text: str                                   # the file as read: the log keeps the mission as flown
    vehicle: VehicleConfig
    safety: SafetyConfig
    planner: PlannerConfig
    perception: PerceptionConfig
    steps: tuple[Step, ...]
    world_path: Path | None = None
    sites_ne: dict[str, tuple[float, float]] = field(default_factory=dict)
    faults: Any = None                          # the 'faults:' section as read (sim.faults_config)
