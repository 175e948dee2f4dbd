"""The executive loop: tick the mission's tree at 10 Hz on the vehicle's clock.

Each tick it copies the vehicle's telemetry onto the blackboard, hands the pose to the
perception loop and posts its latest targets, ticks the tree, and writes the tick to
``tree.jsonl.gz``. It ends when the tree does (the mission flown, or the safe state reached), on
SIGINT/SIGTERM (the vehicle is sent to RTL or LAND first), or when ``max_duration_s`` runs out.

With a ``lockstep`` (a dry run's built-in SITL, :mod:`sim.sitl.lockstep`) the tick runs on the
simulated clock and holds it: each tick waits until the SITL has reached the tick's time and
the link has read everything it sent by then, and after the tick the path streamer's setpoint
goes out, the camera frame and any plan started in the tick are finished, and only then is the
clock granted the next tick. A frame or a plan thus takes one tick of simulated time whatever
it took the host, and a run does the same thing on a loaded host as on an idle one.
"""
from __future__ import annotations

import logging
import shutil
import signal
import threading
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import py_trees
from py_trees.common import Access, Status

from flight.link import HEARTBEAT_PERIOD_S
from mission import blackboard as bb
from mission.behaviours.guards import LINK_LOST
from mission.context import MissionClock, MissionContext, SimulatedClock
from mission.ground_truth import GroundTruth
from mission.keeper import StandoffKeeper
from mission.relocalise import CAREFUL_STEP_M, FREE_STEP_M, NEAR_PERSON_M, DriftFilter, Fix
from mission.statuslog import MISSION_FILE, SUMMARY, TreeLog, TREE_LOG, WORLD_FILE, write_summary
from mission.tree import FLY_NAME, build_tree

log = logging.getLogger(__name__)

TICK_PERIOD_S = 0.1
# Wall seconds to wait for the telemetry the SITL sent before ticking without it (loopback:
# only a link that is going down makes this run out).
LOCKSTEP_TELEMETRY_WAIT_S = 5.0

OUTCOME_SUCCEEDED = "succeeded"
OUTCOME_ABORTED = "aborted"          # a guard or a failed step sent the vehicle to the safe state
OUTCOME_INTERRUPTED = "interrupted"  # SIGINT/SIGTERM or out of time
OUTCOME_LINK_LOST = "link lost"
TRANSIT_EVENTS = ("guard", "look", "blocked", "via skipped", "corner skipped", "link quiet", "link back", "retry",
                  "inside standoff", "backed off", "landing spot")
OUTCOME_CRASHED = "crashed"          # the vehicle's body touched something (a simulator's truth)
OUTCOME_MISSED = "missed"            # an approach ended far from the true person (a simulator's truth)


class Executive:
    def __init__(self, ctx: MissionContext, log_dir: Path, *, perception: Any = None,
                 ground_truth: GroundTruth | None = None, max_duration_s: float = 1800.0,
                 progress: Callable[[str], None] | None = None, lockstep: Any = None) -> None:
        self.ctx = ctx
        self.lockstep = lockstep
        self.log_dir = Path(log_dir)
        self.perception = perception
        self.ground_truth = ground_truth
        self._scored_events = 0           # ctx.events already handed to the ground truth
        self.max_duration_s = max_duration_s
        self.progress = progress
        self._interrupted = threading.Event()
        self.tick_durations_s: list[float] = []
        self._heartbeat_s = -HEARTBEAT_PERIOD_S
        self._quiet = False           # riding out a quiet link (see _riding_out)
        self.keeper = StandoffKeeper(ctx)
        # the world frame against the estimate's drift (mission.relocalise); zero drift: none
        self.drift = DriftFilter(ctx.mission.vehicle.estimate_drift_mps)
        self._last_tick_s: float | None = None

    def interrupt(self) -> None:
        """Ask the loop to stop at the next tick and bring the vehicle to a safe state."""
        self._interrupted.set()

    def run(self) -> dict:
        """Fly the mission; returns the summary (also written to ``summary.json``)."""
        ctx = self.ctx
        self.log_dir.mkdir(parents=True, exist_ok=True)
        (self.log_dir / MISSION_FILE).write_text(ctx.mission.text, encoding="utf-8")
        if ctx.mission.world_path is not None:  # the world as flown, for ``inspect --plot``
            shutil.copyfile(ctx.mission.world_path, self.log_dir / WORLD_FILE)
        py_trees.blackboard.Blackboard.clear()
        if self.lockstep is not None:
            ctx.clock = SimulatedClock(self.lockstep.time_s)
        ctx.clock = ctx.clock or MissionClock(ctx.link.vehicle_time_s)
        writer = py_trees.blackboard.Client(name="Executive")
        for key in (*bb.VEHICLE_KEYS, bb.LOOK_FOR, bb.SAFETY_TRIPPED, bb.DETECTIONS, bb.LINK_QUIET):
            writer.register_key(key=key, access=Access.WRITE)
        writer.set(bb.SAFETY_TRIPPED, None)
        writer.set(bb.LOOK_FOR, None)
        if self.lockstep is not None:   # the first tick at the time the SITL holds for it
            self.lockstep.wait_reached(self.lockstep.hold_at_s)
        root = build_tree(ctx.mission, ctx)
        fly = next(node for node in root.children if node.name == FLY_NAME)
        tree_log = TreeLog(self.log_dir / TREE_LOG, root)
        previous_board: dict = {}
        start_s = ctx.now_s()
        wall_start_s = time.monotonic()
        next_tick_s = start_s
        tick = 0
        outcome = None
        restore = self._install_signal_handlers()
        try:
            while True:
                now_s = self._wait_until(next_tick_s)
                next_tick_s = max(next_tick_s + TICK_PERIOD_S, now_s)
                if self._interrupted.is_set() or now_s - start_s > self.max_duration_s:
                    outcome = OUTCOME_INTERRUPTED
                    break
                began = time.perf_counter()
                self._correct_world_frame(now_s)
                self._post_vehicle_state(writer, now_s)
                if self._riding_out(writer):
                    ticked: set = set()      # the tree waits: nothing it would send gets through
                else:
                    self._post_perception(writer, now_s)
                    ticked = {node.id for node in root.tick()}
                    self.keeper.after_tick(py_trees.blackboard.Blackboard.storage)
                duration_s = time.perf_counter() - began
                self.tick_durations_s.append(duration_s)
                board = bb.snapshot()
                tree_log.write(now_s, tick, duration_s, ticked, bb.changed_keys(previous_board, board))
                previous_board = board
                if self.ground_truth is not None:
                    self.ground_truth.observe(now_s, writer.get(bb.POSITION_NED))
                    self._score_approach_ends(now_s)
                if self.progress is not None and tick % 10 == 0:
                    self.progress(self._progress_line(now_s - start_s, writer))
                tick += 1
                if root.status in (Status.SUCCESS, Status.FAILURE):
                    break
                if self.lockstep is not None:
                    self._finish_tick(next_tick_s)
        finally:
            if self.lockstep is not None:
                self.lockstep.release()   # what follows (the safe state, landing) runs freely
            restore()
            tree_log.close()
        if outcome == OUTCOME_INTERRUPTED:
            root.stop(Status.INVALID)
            self._make_safe()
            reason = "interrupted by a signal" if self._interrupted.is_set() else "out of mission time"
        else:
            reason = writer.get(bb.SAFETY_TRIPPED)
            outcome = (OUTCOME_SUCCEEDED if fly.status == Status.SUCCESS
                       else OUTCOME_LINK_LOST if reason == LINK_LOST else OUTCOME_ABORTED)
        summary = self._summary(outcome, ctx.now_s() - start_s, time.monotonic() - wall_start_s, tick, reason)
        write_summary(self.log_dir / SUMMARY, summary)
        return summary

    # --- one tick ---------------------------------------------------------------------------------

    def _wait_until(self, tick_s: float) -> float:
        """Sleep (briefly, on the wall clock) until the mission clock reaches ``tick_s``."""
        if self.lockstep is not None:
            _, packets_sent = self.lockstep.wait_reached(tick_s)
            if not self.ctx.link.wait_received(packets_sent, LOCKSTEP_TELEMETRY_WAIT_S):
                log.warning("lockstep: telemetry up to %.2f s not all received", tick_s)
            return self.ctx.now_s()
        while True:
            now_s = self.ctx.now_s()
            if now_s >= tick_s or self._interrupted.is_set():
                return now_s
            speedup = self.ctx.clock.speedup if self.ctx.clock is not None else 1.0
            time.sleep(min(0.02, max(0.0005, (tick_s - now_s) / max(speedup, 1.0))))

    def _finish_tick(self, next_tick_s: float) -> None:
        """Lockstep: send this tick's setpoint, finish the work it started, grant the next tick."""
        ctx = self.ctx
        if ctx.streamer is not None and not ctx.streamer.threaded:
            try:
                ctx.streamer.step()
            except Exception as error:  # noqa: BLE001 - as the streaming thread: the link may come back
                log.warning("setpoint not sent: %s", error)
        if next_tick_s - self._heartbeat_s >= HEARTBEAT_PERIOD_S - 1e-6:
            # on simulated time, from the tick: the GCS failsafe hears it however busy the host
            ctx.link.send_heartbeat()
            self._heartbeat_s = next_tick_s
        if self.perception is not None:
            self.perception.finish()
        ctx.finish_computing()
        self.lockstep.grant(next_tick_s, ctx.link.packets_sent)

    def _riding_out(self, writer: py_trees.blackboard.Client) -> bool:
        """Whether the link is quiet but still within the ride-out window.

        A radio that drops for a few seconds is ordinary. Once the vehicle has been silent for
        ``link_timeout_s``, the executive stops everything that moves (the path streamer stops;
        no setpoint that moves is sent) and stops ticking the tree, so no step acts on stale
        telemetry; when the link comes back within the window the steps go on from where they
        are, planning afresh. Past the window (``MissionContext.link_ride_out_s``: the
        autopilot's own GCS failsafe is about to act) ``LINK_OK`` goes false and the link guard
        sends the mission to its safe state.
        """
        ctx = self.ctx
        quiet_s = ctx.link.telemetry.message_age_s if ctx.link.link_lost else 0.0
        riding_out = 0.0 < quiet_s <= ctx.link_ride_out_s and writer.get(bb.SAFETY_TRIPPED) is None
        writer.set(bb.LINK_OK, quiet_s <= ctx.link_ride_out_s)
        writer.set(bb.LINK_QUIET, riding_out)
        if riding_out and not self._quiet:
            ctx.stop_flying()
            ctx.record(event="link quiet", after_s=round(quiet_s, 2))
            log.warning("link quiet for %.1f s: holding, riding it out for up to %.1f s", quiet_s, ctx.link_ride_out_s)
        elif self._quiet and not riding_out and quiet_s == 0.0:
            ctx.record(event="link back")
            ctx.link_resumed_s = ctx.now_s()
            if ctx.navigator is not None:
                ctx.navigator.resume()
        self._quiet = riding_out
        return riding_out

    def _correct_world_frame(self, now_s: float) -> None:
        """Carry the drift filter to ``now_s`` and move the link's world frame with it."""
        if not self.drift.enabled:
            return
        dt_s = 0.0 if self._last_tick_s is None else now_s - self._last_tick_s
        self._last_tick_s = now_s
        self.drift.predict(now_s)
        if not self.ctx.external_nav:    # the autopilot corrects itself otherwise
            self.ctx.link.world.offset_ne = self.drift.step_applied(dt_s)

    def _take_fix(self, fix: Fix) -> None:
        """A frame's measurement of the drift: to the autopilot's EKF where it takes one, else
        into the drift filter that moves the world frame (mission.relocalise)."""
        if not self.ctx.external_nav:
            self.drift.update(fix)
            return
        telemetry = self.ctx.link.telemetry     # the position, and the autopilot time it is of
        here_ned = np.asarray(telemetry.position_ned, dtype=float)
        near_person = any(float(np.linalg.norm(np.asarray(person_ne) - here_ned[:2])) < NEAR_PERSON_M
                          for person_ne in self.ctx.people.people_ne(self.ctx.now_s()))
        correction_ne = self.drift.fed(fix, CAREFUL_STEP_M if near_person else FREE_STEP_M,
                                       now_s=float(telemetry.vehicle_time_s))
        if correction_ne is None:
            return
        try:
            self.ctx.link.send_vision_position(here_ned - [*correction_ne, 0.0], fix.covariance_ne,
                                               telemetry.vehicle_time_s)
        except Exception as error:     # a fix lost is a fix lost: the next frame brings another
            log.warning("could not send the position fix: %s", error)

    def _post_vehicle_state(self, writer: py_trees.blackboard.Client, now_s: float) -> None:
        link = self.ctx.link
        telemetry = link.telemetry
        writer.set(bb.TIME_S, now_s)
        writer.set(bb.POSITION_NED, [float(v) for v in telemetry.position_ned])
        writer.set(bb.VELOCITY_NED, [float(v) for v in telemetry.velocity_ned])
        writer.set(bb.YAW_RAD, float(telemetry.yaw_rad))
        battery_pct = telemetry.battery_remaining_pct
        writer.set(bb.BATTERY_PCT, None if not np.isfinite(battery_pct) else float(battery_pct))
        writer.set(bb.MODE, telemetry.mode)
        writer.set(bb.ARMED, bool(telemetry.armed))
        writer.set(bb.POSITION_OK, bool(telemetry.position_ok))

    def _post_perception(self, writer: py_trees.blackboard.Client, now_s: float) -> None:
        if self.perception is None:
            return
        prior = self.drift.prior() if self.drift.enabled and self.perception.relocaliser is not None else None
        result = self.perception.offer(self.ctx.link.telemetry, now_s, writer.get(bb.LOOK_FOR), prior)
        if result is None:
            return
        if result.drift_fix is not None:
            self._take_fix(result.drift_fix)
        self.ctx.latest_frame = result.frame
        self.ctx.saw_people(result.frame, result.people_ne, self.perception.intrinsics)
        if result.map_update is not None and self.ctx.obstacle_map is not None:
            self.ctx.obstacle_map.apply(result.map_update)
        writer.set(bb.DETECTIONS, result.detections)
        for role, target in result.targets.items():
            key = bb.target_key(role)
            if not writer.is_registered(key=key):
                writer.register_key(key=key, access=Access.WRITE)
            writer.set(key, target)

    def _progress_line(self, elapsed_s: float, writer: py_trees.blackboard.Client) -> str:
        step = py_trees.blackboard.Blackboard.storage.get(bb.STEP) or "preflight"
        n, e, d = writer.get(bb.POSITION_NED)
        return f"t={elapsed_s:6.1f} s  {step:<40.40}  at ({n:5.1f}, {e:5.1f}, {-d:4.1f} m)  {writer.get(bb.MODE)}"

    # --- the end ----------------------------------------------------------------------------------

    def _make_safe(self) -> None:
        """Interrupted mid-flight: stop the path and leave it to the autopilot's RTL or LAND."""
        ctx = self.ctx
        ctx.stop_flying()
        try:
            if ctx.link.telemetry.armed:
                (ctx.link.rtl if ctx.mission.safety.on_fault == "rtl" else ctx.link.land)()
        except Exception as error:  # the autopilot's own failsafe is what is left
            log.warning("could not command the safe state: %s", error)

    def _summary(self, outcome: str, duration_s: float, wall_s: float, ticks: int, safety: str | None) -> dict:
        steps = [e for e in self.ctx.events if e["event"] == "step"]
        durations_ms = np.array(self.tick_durations_s) * 1000.0 if self.tick_durations_s else np.zeros(1)
        summary = {
            "mission": self.ctx.mission.name,
            "outcome": outcome,
            "reason": safety or next((e["message"] for e in self.ctx.events
                                      if e["event"] in ("step", "preflight") and e["result"] == "failed"), None),
            "duration_s": duration_s,
            "wall_s": wall_s,
            "ticks": ticks,
            "tick_ms": {"median": float(np.median(durations_ms)), "p99": float(np.percentile(durations_ms, 99))},
            "steps": steps,
            "plans": [e for e in self.ctx.events if e["event"] == "plan"],
            "routes": sum(e["event"] == "route" for e in self.ctx.events),
            # what the transit's navigator did besides flying its routes
            "transit_events": [e for e in self.ctx.events if e["event"] in TRANSIT_EVENTS],
            "safety_events": [e for e in self.ctx.events if e["event"] == "safety"],
            "frames_perceived": getattr(self.perception, "frames", 0),
            "vehicle_at_end": self._vehicle_at_end(),
            "world_frame": {**self.drift.summary(), "corrected_by_autopilot": bool(self.ctx.external_nav)},
        }
        if self.ground_truth is not None:
            summary.update(self.ground_truth.summary())
            missed = self.ground_truth.missed()
            if summary["contact"] is not None:   # a touch is a crash, whatever the steps said
                summary["outcome"] = OUTCOME_CRASHED
                summary["reason"] = f"crashed: hit {summary['contact']['what']}"
            elif missed is not None and summary["outcome"] != OUTCOME_INTERRUPTED:
                summary["outcome"] = OUTCOME_MISSED
                summary["reason"] = (f"missed: {missed['step']} ended {missed['true_distance_m']:.2f} m from the "
                                     f"true {missed['role']}")
        return summary

    def _score_approach_ends(self, now_s: float) -> None:
        """Hand each approach that has just succeeded to the ground truth, to score where it ended."""
        assert self.ground_truth is not None
        events = self.ctx.events
        for event in events[self._scored_events:]:
            if event["event"] == "step" and event["kind"] == "approach" and event["result"] == "succeeded":
                step = self.ctx.mission.steps[event["step"]]
                self.ground_truth.approach_ended(event["name"], step.target, step.standoff_m, now_s)
        self._scored_events = len(events)

    def _vehicle_at_end(self) -> dict:
        """What the autopilot last reported: the mode it was left in, armed, where."""
        telemetry = self.ctx.link.telemetry
        return {"mode": telemetry.mode, "armed": bool(telemetry.armed),
                "position_ned": [float(v) for v in telemetry.position_ned], "link_lost": bool(self.ctx.link.link_lost)}

    def _install_signal_handlers(self) -> Callable[[], None]:
        """SIGINT/SIGTERM end the loop at the next tick (only from the main thread)."""
        if threading.current_thread() is not threading.main_thread():
            return lambda: None
        previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
        for sig in previous:
            signal.signal(sig, lambda signum, frame: self.interrupt())

        def restore() -> None:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        return restore
