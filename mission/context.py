"""What the behaviours need besides the blackboard: the vehicle link, the path streamer, the
planner, the latest camera frame, a worker pool for slow work, and the mission clock.

A tree is built against a context that may have no services yet (``validate`` and ``show``
build trees without a vehicle); behaviours only touch the services once ticked.
"""
from __future__ import annotations

import logging
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from mission.people import PeopleMemory
from mission.schema import Geofence, Mission


class MissionClock:
    """The mission's time: the vehicle's clock while the link lives, wall time scaled after.

    The executive ticks on the vehicle's clock (so a SITL running K times faster than real time
    speeds the whole mission up). When the link dies the vehicle clock stops; the mission clock
    then keeps running on the wall clock at the last measured speedup, so that timeouts in the
    safe state still expire.
    """

    def __init__(self, vehicle_time_s: Callable[[], float]) -> None:
        self._vehicle_time_s = vehicle_time_s
        self._lock = threading.Lock()
        self._last_vehicle_s: float | None = None
        self._last_wall_s = time.monotonic()
        self._offset_s = 0.0
        self.speedup = 1.0

    def now_s(self) -> float:
        with self._lock:
            wall_s = time.monotonic()
            vehicle_s = self._vehicle_time_s()
            if self._last_vehicle_s is None:
                self._last_vehicle_s, self._last_wall_s = vehicle_s, wall_s
            elif vehicle_s > self._last_vehicle_s:
                dt_wall = wall_s - self._last_wall_s
                if dt_wall > 0.02:  # measure the speedup over spans long enough to be meaningful
                    self.speedup = max(0.1, (vehicle_s - self._last_vehicle_s) / dt_wall)
                    self._last_vehicle_s, self._last_wall_s = vehicle_s, wall_s
            elif wall_s - self._last_wall_s > 1.0:
                # the vehicle clock has stalled (link lost): run on, on the wall clock
                self._offset_s += (wall_s - self._last_wall_s) * self.speedup
                self._last_wall_s = wall_s
            return vehicle_s + self._offset_s


WARNING_SEVERITY = 4    # MAV_SEVERITY_WARNING: warnings, errors and the critical ones




class SimulatedClock:
    """The mission's time in a lockstep dry run: the simulator's own clock, read in-process.

    No wall-clock fallback: in lockstep the clock stands still only while the executive holds
    it (a slow frame or plan), and that pause must not count as mission time.
    """

    speedup = 1.0

    def __init__(self, time_s: Callable[[], float]) -> None:
        self._time_s = time_s

    def now_s(self) -> float:
        return self._time_s()


def tracked_goals_ne(exclude_role: str | None = None) -> list[np.ndarray]:
    """The goal estimate of every person the perception tracks (``/targets/ROLE`` on the
    blackboard), but ``exclude_role``'s."""
    import py_trees

    goals = []
    for key, target in py_trees.blackboard.Blackboard.storage.items():
        if exclude_role is not None and key == f"/targets/{exclude_role}":
            continue
        if key.startswith("/targets/") and isinstance(target, dict) and target.get("goal_ned") is not None:
            goals.append(np.asarray(target["goal_ned"][:2], dtype=float))
    return goals


@dataclass
class Frame:
    """The latest camera frame the perception saw, with the camera pose it was taken at."""

    rgb: np.ndarray
    depth_m: np.ndarray | None
    pose: Any                      # perception.camera.CameraPose
    time_s: float


@dataclass
class MissionContext:
    mission: Mission
    link: Any = None               # flight.link.VehicleLink
    streamer: Any = None           # flight.setpoints.PathStreamer
    planner: Any = None            # mission.planning.ApproachPlanner
    obstacle_map: Any = None       # perception.obstacle_map.ObstacleMap: what the depth has shown
    navigator: Any = None          # mission.navigation.navigator.Navigator: flies every leg
    clock: MissionClock | SimulatedClock | None = None
    latest_frame: Frame | None = None
    # everyone the camera has seen, whoever the mission looks for, where they stand
    people: PeopleMemory = field(default_factory=PeopleMemory)
    workers: ThreadPoolExecutor = field(default_factory=lambda: ThreadPoolExecutor(
        max_workers=2, thread_name_prefix="mission-work"))
    events: list[dict] = field(default_factory=list)   # step results, safety trips: for summary.json
    # Computations started this tick (plans): a lockstep dry run finishes them before its clock moves.
    computing: list[Future] = field(default_factory=list)
    # The modes the mission has the vehicle in, once airborne (none before take-off; two while
    # a change it commanded goes through): the autopilot leaving them on its own is a failsafe
    # or a crash (behaviours.guards.AutopilotFlying).
    expected_modes: tuple[str, ...] = ()
    # How long a quiet link is ridden out (mission.executive); the preflight check sets it from
    # the autopilot's FS_GCS_TIMEOUT. Until then: not at all.
    link_ride_out_s: float = 0.0
    link_resumed_s: float = -1.0   # when the link last came back from a quiet spell
    # The autopilot's EKF takes the companion's position fixes (VISO_TYPE, EK3_SRC1_POSXY 6): the
    # drift is corrected in the autopilot itself (mission.relocalise). Read by the preflight check.
    external_nav: bool = False
    # where a reflex (mission.keeper) last sent the vehicle, and when: what holds a point moves its
    # point there rather than pull the vehicle back into what it was kept from
    reflex_ned: np.ndarray | None = None
    reflex_s: float = -1.0

    def now_s(self) -> float:
        return self.clock.now_s() if self.clock is not None else 0.0

    def saw_people(self, frame: Frame, people_ne: list[list[float]], intrinsics: Any) -> None:
        """Fold one frame's detections into the memory of people (:mod:`mission.people`)."""
        self.people.update(frame.time_s, people_ne, frame.depth_m, intrinsics, frame.pose)

    def people_near_ne(self, now_s: float) -> list[np.ndarray]:
        """Where the people seen stand, as far as the camera knows (each seen in two frames), and
        where the people the mission tracks are estimated to be."""
        return self.people.people_ne(now_s) + tracked_goals_ne()

    @property
    def geofence(self) -> Geofence | None:
        """The mission's geofence as the executive must keep to it now (:meth:`fence_in_world`)."""
        return self.fence_in_world(self.mission.safety.geofence)

    def fence_in_world(self, fence: Geofence | None) -> Geofence | None:
        """The part of ``fence`` (world frame) where the autopilot, too, believes the vehicle inside.

        Its estimate may have drifted off the world frame (:mod:`mission.relocalise`); its own
        fence, the ground station's map and the flight log all go by the estimate. So a place is
        inside only when it is inside in both frames: the fence shrinks on the side the estimate
        drifted toward.
        """
        world = getattr(self.link, "world", None)
        if fence is None or world is None:
            return fence
        offset_n, offset_e = (float(v) for v in world.offset_ne)
        if offset_n == 0.0 and offset_e == 0.0:
            return fence
        north = _overlap(fence.north_min_m, fence.north_max_m, offset_n)
        east = _overlap(fence.east_min_m, fence.east_max_m, offset_e)
        return Geofence(north[0], north[1], east[0], east[1], fence.ceiling_m)

    def stop_flying(self) -> None:
        """Stop streaming the path and hold (in the air); never raises (it runs while things go wrong)."""
        if self.streamer is None:
            return
        try:
            # on the ground a hold setpoint means nothing, and a link gone quiet takes nothing
            self.streamer.stop(hold=self.link is None or (bool(self.link.telemetry.armed) and not self.link.link_lost))
        except Exception as error:  # a dead link cannot take the hold setpoint: the failsafe will act
            logging.getLogger(__name__).warning("could not hold: %s", error)

    def submit(self, fn: Callable[..., Any], *args: Any, compute: bool = False) -> Future:
        """Run slow work (commands that wait for acks, planning) beside the tree.

        ``compute``: pure computation (a plan), which takes wall time but no vehicle time; a
        lockstep dry run waits for it before the simulated clock moves on (:meth:`finish_computing`).
        Never for work that waits on the vehicle (an ack, a heartbeat): that needs the clock to move.
        """
        future = self.workers.submit(fn, *args)
        if compute:
            self.computing.append(future)
        return future

    def finish_computing(self) -> None:
        """Wait for every computation started so far."""
        futures, self.computing = self.computing, []
        wait(futures)

    def autopilot_warning(self) -> str | None:
        """The autopilot's latest warning (or worse) STATUSTEXT, if it sent any."""
        if self.link is None:
            return None
        warnings = [text for _, severity, text in self.link.statustexts if severity <= WARNING_SEVERITY]
        return warnings[-1] if warnings else None

    def record(self, **event: Any) -> None:
        self.events.append({"time_s": round(self.now_s(), 3), **event})


def _overlap(low: float, high: float, offset: float) -> tuple[float, float]:
    """[low, high] and the same shifted by -offset, overlapped (a point when they do not)."""
    new_low, new_high = max(low, low - offset), min(high, high - offset)
    if new_low > new_high:
        new_low = new_high = 0.5 * (new_low + new_high)
    return new_low, new_high
