"""The base of every mission behaviour: the context, blackboard access and worker jobs."""
from __future__ import annotations

import functools
from concurrent.futures import Future
from typing import Any, Callable, Iterable

import numpy as np
import py_trees
from py_trees.common import Access, Status

from mission import blackboard as bb
from mission.context import MissionContext
from mission.proximity import DepthProximity, travel_heading_rad


class MissionBehaviour(py_trees.behaviour.Behaviour):
    """A behaviour that reads the vehicle's state from the blackboard and may write ``writes``."""

    def __init__(self, name: str, ctx: MissionContext, *, reads: Iterable[str] = (),
                 writes: Iterable[str] = ()) -> None:
        super().__init__(name)
        self.ctx = ctx
        self.board = self.attach_blackboard_client(name=name)
        for key in (*bb.VEHICLE_KEYS, *reads):
            self.board.register_key(key=key, access=Access.READ)
        for key in writes:
            self.board.register_key(key=key, access=Access.WRITE)
        self._proximity: DepthProximity | None = None   # made on first use: it remembers recent frames

    def read(self, key: str, default: Any = None) -> Any:
        try:
            return self.board.get(key)
        except KeyError:
            return default

    def now_s(self) -> float:
        return float(self.read(bb.TIME_S, 0.0))

    def position_ned(self) -> np.ndarray:
        return np.asarray(self.read(bb.POSITION_NED, [0.0, 0.0, 0.0]), dtype=float)

    def altitude_m(self) -> float:
        return -float(self.position_ned()[2])

    def held_point(self, point_ned: np.ndarray, anchored_s: float) -> tuple[np.ndarray, float]:
        """The point a behaviour holds, anchored at ``anchored_s``: where a reflex has sent the
        vehicle since (mission.keeper), if it has; the point and its anchoring time."""
        if self.ctx.reflex_ned is not None and self.ctx.reflex_s > anchored_s:
            return self.ctx.reflex_ned.copy(), self.ctx.reflex_s
        return point_ned, anchored_s

    def travel_heading_rad(self) -> float:
        """Where the vehicle is going: its velocity's heading, or the camera's while it hovers."""
        return travel_heading_rad(self.read(bb.VELOCITY_NED, [0.0, 0.0, 0.0]), self.read(bb.YAW_RAD, 0.0))

    def standoff_intrusion_m(self, position_ned: np.ndarray, goal_ned: np.ndarray, standoff_m: float) -> float | None:
        """How far ahead the latest depth frame shows a body inside the stand-off, in the direction
        of travel (or of the camera, when hovering); None when nothing is, or with no planner's
        camera model to read the depth with (:mod:`mission.proximity`)."""
        if self.ctx.planner is None:
            return None
        if self._proximity is None:
            self._proximity = DepthProximity(self.ctx.planner.intrinsics, self.ctx.mission.vehicle.altitude_m)
        return self._proximity.inside_standoff_m(self.ctx.latest_frame, position_ned,
                                                 self.read(bb.VELOCITY_NED, [0.0, 0.0, 0.0]),
                                                 self.read(bb.YAW_RAD, 0.0), self.now_s(), goal_ned, standoff_m)


    def retried(self, attempt: int, error: BaseException, backoff_s: float) -> None:
        """A command of this behaviour's was refused for now or went unanswered: say so (the
        summary's events and the log), it goes again after ``backoff_s``."""
        self.ctx.record(event="retry", behaviour=self.name, attempt=attempt, error=str(error),
                        backoff_s=backoff_s)


class Job:
    """One piece of slow work running beside the tree, polled from ``update()``."""

    def __init__(self, ctx: MissionContext, fn: Callable[..., Any], *args: Any, compute: bool = False,
                 **kwargs: Any) -> None:
        self.future: Future = ctx.submit(functools.partial(fn, **kwargs) if kwargs else fn, *args, compute=compute)

    @property
    def running(self) -> bool:
        return not self.future.done()

    @property
    def error(self) -> BaseException | None:
        return None if self.running else self.future.exception()

    def result(self) -> Any:
        return self.future.result()

    def poll(self, what: str, behaviour: py_trees.behaviour.Behaviour) -> Status | None:
        """RUNNING while the job runs, FAILURE (with the reason) if it raised, None once done."""
        if self.running:
            behaviour.feedback_message = f"waiting for {what}"
            return Status.RUNNING
        if self.error is not None:
            behaviour.feedback_message = f"{what} failed: {self.error}"
            return Status.FAILURE
        return None
