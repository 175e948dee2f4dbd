"""Decorators on the mission clock: a step's timeout, and a step's result for the summary.

py_trees' own ``Timeout`` runs on the wall clock; a mission runs on the vehicle's clock, which a
SITL may run many times faster than real time.
"""
from __future__ import annotations

import py_trees
from py_trees.common import Access, Status

from mission import blackboard as bb
from mission.context import MissionContext
from mission.schema import ApproachStep, FindStep, Step


class MissionTimeout(py_trees.decorators.Decorator):
    """Fail (and stop the child) when it has run longer than ``duration_s`` of mission time."""

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, ctx: MissionContext,
                 duration_s: float) -> None:
        super().__init__(name=name, child=child)
        self.ctx = ctx
        self.duration_s = duration_s
        self.deadline_s = 0.0

    def initialise(self) -> None:
        self.deadline_s = self.ctx.now_s() + self.duration_s

    def update(self) -> Status:
        if self.decorated.status == Status.RUNNING and self.ctx.now_s() > self.deadline_s:
            self.decorated.stop(Status.INVALID)
            self.feedback_message = f"timed out after {self.duration_s:g} s"
            return Status.FAILURE
        self.feedback_message = self.decorated.feedback_message
        return self.decorated.status


class StepResult(py_trees.decorators.Decorator):
    """Pass its step's status through; say on the blackboard which step runs and log how it ended.

    A step that looks for nobody (all but ``find`` and ``approach``, which say whom themselves)
    clears what the perception looks for: a track left to run after its step is taken over by
    whoever comes near its site (the victim, 4 m from the hospital, became the "doctor" on the
    way to the accident, and the doctor was then taken for the victim).
    """

    def __init__(self, child: py_trees.behaviour.Behaviour, ctx: MissionContext, step: Step) -> None:
        super().__init__(name=f"{step.index + 1} {step.describe()}", child=child)
        self.ctx = ctx
        self.step = step
        self.start_s = 0.0
        self.board = self.attach_blackboard_client(name=self.name)
        self.board.register_key(key=bb.STEP, access=Access.WRITE)
        self.board.register_key(key=bb.LOOK_FOR, access=Access.WRITE)

    def initialise(self) -> None:
        self.start_s = self.ctx.now_s()
        self.board.set(bb.STEP, self.name)
        if not isinstance(self.step, (FindStep, ApproachStep)):
            self.board.set(bb.LOOK_FOR, None)

    def update(self) -> Status:
        self.feedback_message = self.decorated.feedback_message
        return self.decorated.status

    def terminate(self, new_status: Status) -> None:
        if new_status in (Status.SUCCESS, Status.FAILURE):
            result = "succeeded" if new_status == Status.SUCCESS else "failed"
        else:
            result = "preempted"
        if new_status != Status.INVALID or self.status == Status.RUNNING:
            self.ctx.record(event="step", step=self.step.index, kind=self.step.kind, name=self.name,
                            line=self.step.line, result=result, start_s=round(self.start_s, 3),
                            message=self._message())

    def _message(self) -> str:
        """The deepest feedback under the step: the behaviour that decided its result says why."""
        message = self.feedback_message
        for node in self.decorated.iterate():
            if node.status == Status.FAILURE and node.feedback_message:
                message = node.feedback_message
        return message
