"""Build the behaviour tree of a mission.

Every mission gets the same frame around its steps, whether the file asks for it or not::

    Mission                       Selector (memory): the steps, or else the safe state
    ├── Fly the mission           Sequence (no memory): guards re-checked on every tick
    │   ├── Safety guards         link alive, battery above minimum, inside the geofence
    │   └── Steps                 Sequence (memory): preflight check, then each step's subtree
    └── Safe state                hold, then home on a planned route and land (or land there)

A guard that fails latches, so the mission is preempted into the safe state once; a step that
fails ends in the safe state too. Each step's subtree is wrapped in a :class:`StepResult`
that records its result for the flight summary.
"""
from __future__ import annotations

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.composites import Selector, Sequence

from mission.behaviours.approach import ApproachTarget
from mission.behaviours.decorators import MissionTimeout, StepResult
from mission.behaviours.find import (CoastToLastKnownGoal, ExpandingSquare, LookFor, NotFound,
                                     TargetTracked, YawScan)
from mission.behaviours.guards import AutopilotFlying, BatteryAbove, InsideGeofence, LinkAlive
from mission.behaviours.preflight import PreflightCheck
from mission.behaviours.vehicle import EndFlight, FlyTo, Grip, Hold, ReturnHome, Takeoff
from mission.context import MissionContext
from mission.schema import (ApproachStep, FindStep, GotoStep, GripStep, HoldStep, LandStep, Mission,
                            RtlStep, Step, TakeoffStep)

ROOT_NAME = "Mission"
FLY_NAME = "Fly the mission"
SAFE_NAME = "Safe state"


def build_tree(mission: Mission, ctx: MissionContext) -> Behaviour:
    """The root of the mission's tree (see the module docstring for its shape)."""
    steps = Sequence("Steps", memory=True, children=[
        PreflightCheck(ctx, needs_gripper=any(isinstance(s, GripStep) for s in mission.steps)),
        *(StepResult(_step_subtree(step, mission, ctx), ctx, step) for step in mission.steps),
    ])
    fly = Sequence(FLY_NAME, memory=False, children=[_guards(mission, ctx), steps])
    return Selector(ROOT_NAME, memory=True, children=[fly, _safe_state(mission, ctx)])


def _guards(mission: Mission, ctx: MissionContext) -> Behaviour:
    guards: list[Behaviour] = [LinkAlive(ctx), AutopilotFlying(ctx), BatteryAbove(ctx, mission.safety.min_battery_pct)]
    if mission.safety.geofence is not None:
        guards.append(InsideGeofence(ctx, mission.safety.geofence))
    return Sequence("Safety guards", memory=False, children=guards)


def _safe_state(mission: Mission, ctx: MissionContext) -> Behaviour:
    """Hold, then home on a planned route and land there (``on_fault: rtl``) or land where it is
    (``land``). A return that finds no way home, or cannot fly (the link down, the autopilot in
    a failsafe of its own), gives way to LAND where the vehicle is: the autopilot's own RTL
    flies a straight line at RTL_ALT, through whatever stands in it, and is left for when the
    link is gone (its GCS failsafe)."""
    hold = Hold(ctx, mission.safety.hold_s, only_if_armed=True, fence=mission.safety.geofence)
    land_here = EndFlight(ctx, "LAND", name="Land (safe state)")
    if mission.safety.on_fault != "rtl":
        return Sequence(SAFE_NAME, memory=True, children=[hold, land_here])
    home = Sequence("Home and land (safe state)", memory=True, children=[
        ReturnHome(ctx, "Fly home (safe state)"), EndFlight(ctx, "LAND", name="Land at home (safe state)")])
    return Sequence(SAFE_NAME, memory=True, children=[
        hold, Selector("Leave safely", memory=True, children=[home, land_here])])


def _step_subtree(step: Step, mission: Mission, ctx: MissionContext) -> Behaviour:
    if isinstance(step, TakeoffStep):
        return Takeoff(ctx, step.altitude_m)
    if isinstance(step, GotoStep):
        return FlyTo(ctx, step.site, mission.sites_ne[step.site], step.via_ne)
    if isinstance(step, FindStep):
        return MissionTimeout(f"Within {step.timeout_s:g} s", Sequence(f"Find {step.role}", memory=True, children=[
            LookFor(ctx, step.role, step.near, mission.sites_ne[step.near]),
            _keep_in_sight(step.role, step.near, mission, ctx, mission.safety.standoff_m, choose=True),
        ]), ctx, step.timeout_s)
    if isinstance(step, ApproachStep):
        return MissionTimeout(f"Within {step.timeout_s:g} s", Sequence(f"Approach {step.target}", memory=True, children=[
            LookFor(ctx, step.target, step.near, mission.sites_ne[step.near]),
            Sequence(f"{step.target.capitalize()} in sight, closing in", memory=False, children=[
                _keep_in_sight(step.target, step.near, mission, ctx, step.standoff_m),
                ApproachTarget(ctx, step.target, step.standoff_m, mission.planner),
            ]),
        ]), ctx, step.timeout_s)
    if isinstance(step, GripStep):
        return Grip(ctx, step.grab)
    if isinstance(step, HoldStep):
        return Hold(ctx, step.seconds)
    if isinstance(step, LandStep):
        return EndFlight(ctx, "LAND")
    if isinstance(step, RtlStep):
        return Sequence("Return to launch", memory=True, children=[
            ReturnHome(ctx), EndFlight(ctx, "LAND", name="Land at home")])
    raise TypeError(f"no subtree for {step!r}")


def _keep_in_sight(role: str, near: str, mission: Mission, ctx: MissionContext, standoff_m: float,
                   choose: bool = False) -> Behaviour:
    """Tracked → coast on the last known goal → search around the site → not found. ``choose``
    (a find step): the track must be the person nearest the site that the camera has seen."""
    search = Sequence(f"Search near {near}", memory=True, children=[
        YawScan(ctx, role),
        ExpandingSquare(ctx, near, mission.sites_ne[near], fence=mission.safety.geofence, role=role,
                        standoff_m=standoff_m),
    ])
    return Selector(f"{role.capitalize()} in sight", memory=False, children=[
        TargetTracked(ctx, role, mission.sites_ne[near] if choose else None),
        CoastToLastKnownGoal(ctx, role, mission.perception.coast_s, standoff_m),
        # a search that flew its whole pattern without a sighting has failed
        py_trees.decorators.SuccessIsFailure("Search until seen", search),
        NotFound(ctx, role, near),
    ])
