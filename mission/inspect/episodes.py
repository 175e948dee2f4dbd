"""What happened during a flight, read from the status log: the steps and the fallbacks taken.

A fallback is the tree doing something other than the plain plan: coasting on the last known
goal while the person is hidden, searching (yaw scan, expanding square), replanning an
approach, a step timing out or not finding its person, a safety guard preempting the mission
into the safe state. Each is found from the behaviours' classes and statuses, so it does not
depend on the names a mission gives its steps.
"""
from __future__ import annotations

from dataclasses import dataclass

from mission.behaviours.decorators import MissionTimeout, StepResult
from mission.behaviours.find import CoastToLastKnownGoal, ExpandingSquare, NotFound, YawScan
from mission.behaviours.guards import SafetyGuard
from mission.inspect.history import TreeHistory
from mission.tree import SAFE_NAME

GUARD_CLASSES = frozenset(cls.__name__ for cls in SafetyGuard.__subclasses__())
SEARCH_CLASSES = frozenset({YawScan.__name__, ExpandingSquare.__name__})


@dataclass(frozen=True)
class Interval:
    """One stretch of a behaviour RUNNING."""

    node: int
    name: str
    start_s: float
    end_s: float | None        # None: still running when the log ends
    end_status: str | None
    message: str               # the last feedback message of the stretch

    def duration_s(self, log_end_s: float) -> float:
        return (self.end_s if self.end_s is not None else log_end_s) - self.start_s


@dataclass(frozen=True)
class StepRun:
    name: str
    start_s: float
    end_s: float | None
    result: str                # succeeded, failed, preempted, running
    message: str


@dataclass(frozen=True)
class Fallback:
    kind: str                  # coast, search, replan, timeout, not found, safety, safe state, and
                               # the transit's: guard, look, blocked, link quiet, retry, ...
    start_s: float
    end_s: float | None
    step: str | None           # the step it happened in
    text: str


def running_intervals(history: TreeHistory, node_id: int) -> list[Interval]:
    name = history.nodes[node_id].name
    intervals: list[Interval] = []
    start_s: float | None = None
    message = ""
    for change in history.changes:
        if change.node != node_id:
            continue
        if change.status == "RUNNING":
            if start_s is None:
                start_s = change.time_s
            message = change.message
        elif start_s is not None:
            intervals.append(Interval(node_id, name, start_s, change.time_s, change.status,
                                      change.message or message))
            start_s = None
    if start_s is not None:
        intervals.append(Interval(node_id, name, start_s, None, None, message))
    return intervals


def steps(history: TreeHistory, summary: dict) -> list[StepRun]:
    """Each step the tree started, with its result: the summary's record, else the status log's."""
    recorded = {step["name"]: step for step in summary.get("steps", [])}
    runs: list[StepRun] = []
    for node in history.nodes:
        if node.cls != StepResult.__name__:
            continue
        if node.name in recorded:
            step = recorded[node.name]
            runs.append(StepRun(node.name, float(step["start_s"]), float(step["time_s"]), step["result"],
                                step.get("message") or ""))
            continue
        for interval in running_intervals(history, node.id):
            result = {"SUCCESS": "succeeded", "FAILURE": "failed", "INVALID": "preempted", None: "running"}
            runs.append(StepRun(node.name, interval.start_s, interval.end_s, result[interval.end_status],
                                interval.message))
    return sorted(runs, key=lambda run: run.start_s)


def fallbacks(history: TreeHistory, summary: dict) -> list[Fallback]:
    """Every fallback taken, in time order."""
    runs = steps(history, summary)
    end_s = history.times_s[-1]
    found: list[Fallback] = []

    def add(kind: str, start_s: float, stop_s: float | None, text: str) -> None:
        found.append(Fallback(kind, start_s, stop_s, _step_at(runs, start_s), text))

    for node in history.nodes:
        if node.cls == CoastToLastKnownGoal.__name__:
            for stretch in running_intervals(history, node.id):
                add("coast", stretch.start_s, stretch.end_s,
                    f"{node.name} for {stretch.duration_s(end_s):.1f} s{_why(stretch)}")
        elif node.cls in SEARCH_CLASSES:
            for stretch in running_intervals(history, node.id):
                add("search", stretch.start_s, stretch.end_s,
                    f"{node.name} for {stretch.duration_s(end_s):.1f} s{_why(stretch)}")
        elif node.name == SAFE_NAME:
            for stretch in running_intervals(history, node.id):
                outcome = stretch.end_status.lower() if stretch.end_status else "still running"
                add("safe state", stretch.start_s, stretch.end_s, f"ran for {stretch.duration_s(end_s):.1f} s "
                    f"({outcome})")
    for change in history.status_changes():
        node = history.nodes[change.node]
        if change.status != "FAILURE":
            continue
        if node.cls in GUARD_CLASSES:
            add("safety", change.time_s, None, f"{node.name} failed: {change.message} (mission preempted)")
        elif node.cls == MissionTimeout.__name__ and "timed out" in change.message:
            add("timeout", change.time_s, None, f"{history.nodes[node.parent].name}: {change.message}"
                if node.parent is not None else change.message)
        elif node.cls == NotFound.__name__:
            add("not found", change.time_s, None, change.message)
    found.extend(_replans(summary, runs))
    for event in summary.get("transit_events", []):
        text = {"guard": lambda e: f"stopped on {e['leg']}: {e['reason']}",
                "look": lambda e: f"no way yet to {e['leg']}: looked {e['heading_deg']}°",
                "blocked": lambda e: e["message"]}.get(event["event"], lambda e: ", ".join(
                    f"{k} {v}" for k, v in e.items() if k not in ("time_s", "event")))(event)
        add(event["event"], float(event["time_s"]), None, text)
    return sorted(found, key=lambda fallback: fallback.start_s)


def _replans(summary: dict, runs: list[StepRun]) -> list[Fallback]:
    """An approach step that planned more than once replanned (on its period or a moved goal)."""
    by_step: dict[str | None, list[dict]] = {}
    for plan in summary.get("plans", []):
        by_step.setdefault(_step_at(runs, float(plan["time_s"])), []).append(plan)
    replans = []
    for step, plans in by_step.items():
        if len(plans) < 2:
            continue
        sources = sorted({plan["source"] for plan in plans})
        replans.append(Fallback("replan", float(plans[1]["time_s"]), float(plans[-1]["time_s"]), step,
                                f"{len(plans) - 1} replans for {plans[0]['role']} ({', '.join(sources)})"))
    return replans


def _step_at(runs: list[StepRun], time_s: float) -> str | None:
    """The step running at ``time_s``; at a hand-over tick the one starting, else the one ending."""
    for run in runs:
        if run.start_s <= time_s and (run.end_s is None or time_s < run.end_s):
            return run.name
    for run in runs:
        if run.end_s == time_s:
            return run.name
    return None


def _why(stretch: Interval) -> str:
    if stretch.end_s is None:
        return " (still running)"
    return f": {stretch.message}" if stretch.message else ""
