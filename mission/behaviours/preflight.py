"""The check before take-off: what the autopilot says about itself, against what the mission needs.

It reads the position estimate, the battery, the gripper (``GRIP_ENABLE`` and a servo output
with the gripper function), the GCS failsafe (and its timeout, which sets how long a quiet link
is ridden out), the speeds the autopilot's own return would fly (``WPNAV_SPEED``,
``RTL_SPEED``) against the mission's limit, and ``RTL_ALT`` against the arena ceiling, and
refuses with one message listing everything that is wrong.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor, as_completed

from py_trees.common import Status

from flight.errors import CommandRejected, CommandTimeout
from mission import blackboard as bb
from mission.behaviours.base import Job, MissionBehaviour
from mission.context import MissionContext

SERVO_FUNCTION_GRIPPER = 28
EXTNAV_SOURCE = 6             # EK3_SRC1_POSXY: ExternalNav
SERVO_OUTPUTS = 16
# RTL climbs to RTL_ALT; indoors it must stay this far under the ceiling.
CEILING_CLEARANCE_M = 0.3
# A quiet link is ridden out until this long before the autopilot's GCS failsafe acts: its
# heartbeat-based timer and the executive's message-based one start a heartbeat apart.
RIDE_OUT_MARGIN_S = 1.0
# Of vehicle time, for the reads to get through a lossy link. On the ground waiting costs nothing,
# and a dry run's lockstep lets one unanswered read (its timeout on the wall clock) take seconds
# of the vehicle's: 10 s left no room for a second try.
PARAMETERS_BUDGET_S = 30.0


class PreflightCheck(MissionBehaviour):
    def __init__(self, ctx: MissionContext, *, needs_gripper: bool) -> None:
        super().__init__("Preflight check", ctx)
        self.needs_gripper = needs_gripper
        self.job: Job | None = None

    def initialise(self) -> None:
        # the reads go again, like every command, when a lossy link drops one (flight.retry)
        link = self.ctx.link
        self.job = Job(self.ctx, link.retrying, self.problems, what="preflight parameters",
                       budget_s=PARAMETERS_BUDGET_S, on_retry=self.retried)

    def update(self) -> Status:
        assert self.job is not None       # made in initialise()
        status = self.job.poll("parameters", self)
        if status is not None:
            return status
        problems = self.job.result()
        if problems:
            self.feedback_message = "preflight refused: " + "; ".join(problems)
            self.ctx.record(event="preflight", result="failed", message=self.feedback_message)
            return Status.FAILURE
        self.feedback_message = "ready"
        return Status.SUCCESS

    def problems(self) -> list[str]:
        """Everything that should stop the take-off (runs on a worker: parameter reads wait)."""
        link, mission = self.ctx.link, self.ctx.mission
        problems = []
        if not self.read(bb.POSITION_OK, False):
            problems.append("no position estimate from the autopilot")
        battery_pct = self.read(bb.BATTERY_PCT)
        if battery_pct is not None and 0 <= battery_pct <= mission.safety.min_battery_pct:
            problems.append(f"battery {battery_pct:.0f}% is not above the minimum {mission.safety.min_battery_pct:g}%")
        if self.needs_gripper:
            if link.get_param("GRIP_ENABLE") < 1:
                problems.append("gripper disabled (set GRIP_ENABLE 1)")
            elif not _has_gripper_output(link):
                problems.append(f"no servo output has the gripper function (set a SERVOn_FUNCTION {SERVO_FUNCTION_GRIPPER})")
        if link.get_param("FS_GCS_ENABLE") < 1:
            problems.append("GCS failsafe off (set FS_GCS_ENABLE): a lost link would leave the vehicle flying")
        elif int(link.get_param("MAV_GCS_SYSID")) != link.source_system:
            # the failsafe only watches heartbeats from that system: it must be us
            problems.append(f"the GCS failsafe watches system {int(link.get_param('MAV_GCS_SYSID'))}, not this "
                            f"link's {link.source_system} (set MAV_GCS_SYSID {link.source_system})")
        else:
            problems += self._ride_out(link.get_param("FS_GCS_TIMEOUT"))
        problems += _return_speed(link, mission.safety.max_speed_mps)
        if mission.vehicle.estimate_drift_mps > 0:
            self.ctx.external_nav = _takes_external_nav(link)
        fence = mission.safety.geofence
        if fence is not None:
            rtl_alt_m = link.get_param("RTL_ALT") / 100.0
            if rtl_alt_m > fence.ceiling_m - CEILING_CLEARANCE_M:
                problems.append(f"RTL_ALT {rtl_alt_m:g} m would climb into the {fence.ceiling_m:g} m ceiling "
                                f"(set RTL_ALT at most {int((fence.ceiling_m - CEILING_CLEARANCE_M) * 100)})")
        return problems


    def _ride_out(self, gcs_timeout_s: float) -> list[str]:
        """Set how long a quiet link is ridden out: until a second before the autopilot's GCS
        failsafe (FS_GCS_TIMEOUT) would act, or the mission's ``link_ride_out_s`` if shorter."""
        safety = self.ctx.mission.safety
        window_s = max(safety.link_timeout_s, gcs_timeout_s - RIDE_OUT_MARGIN_S)
        if safety.link_ride_out_s is not None:
            if safety.link_ride_out_s >= gcs_timeout_s:
                return [f"safety.link_ride_out_s {safety.link_ride_out_s:g} s is not under the autopilot's "
                        f"FS_GCS_TIMEOUT {gcs_timeout_s:g} s: its failsafe would act while the mission waits"]
            window_s = max(safety.link_timeout_s, safety.link_ride_out_s)
        self.ctx.link_ride_out_s = window_s
        return []


def _return_speed(link, max_speed_mps: float) -> list[str]:
    """The autopilot's own return (its RTL, a failsafe's) flies at RTL_SPEED, or WPNAV_SPEED when
    that is 0 (ArduCopter's default: 1000 cm/s): it must keep the mission's speed limit too."""
    wpnav_cms = link.get_param("WPNAV_SPEED")
    rtl_cms = link.get_param("RTL_SPEED")
    return_cms = rtl_cms if rtl_cms > 0 else wpnav_cms
    limit_cms = int(max_speed_mps * 100)
    problems = []
    if wpnav_cms > limit_cms:
        problems.append(f"WPNAV_SPEED {wpnav_cms:g} cm/s is over safety.max_speed_mps "
                        f"{max_speed_mps:g} m/s (set WPNAV_SPEED at most {limit_cms})")
    if return_cms > limit_cms and rtl_cms > 0:
        problems.append(f"RTL_SPEED {rtl_cms:g} cm/s would return faster than safety.max_speed_mps "
                        f"{max_speed_mps:g} m/s (set RTL_SPEED at most {limit_cms})")
    return problems


def _has_gripper_output(link) -> bool:
    """Whether any SERVOn_FUNCTION is the gripper's.

    The reads go out together and the first match answers: an autopilot stays silent about
    outputs it lacks, and waiting out each of those in turn would take many seconds. Those left
    unanswered are asked once more before the answer is no: on a lossy link the one that
    matters may be among them.
    """
    from flight.errors import VehicleError

    def function_of(n: int) -> float | None:
        try:
            return link.get_param(f"SERVO{n}_FUNCTION")
        except VehicleError:
            return None

    unanswered = list(range(1, SERVO_OUTPUTS + 1))
    for _ in range(2):
        pool = ThreadPoolExecutor(max_workers=len(unanswered), thread_name_prefix="servo-param")
        try:
            futures = {pool.submit(function_of, n): n for n in unanswered}
            unanswered = []
            for future in as_completed(futures):
                function = future.result()
                if function == SERVO_FUNCTION_GRIPPER:
                    return True
                if function is None:
                    unanswered.append(futures[future])
        finally:
            pool.shutdown(wait=False, cancel_futures=True)
        if not unanswered:
            break
    return False


def _takes_external_nav(link) -> bool:
    """Whether the autopilot's EKF fuses a companion's position (ArduPilot: ``VISO_TYPE`` set and
    ``EK3_SRC1_POSXY`` 6, ExternalNav). An autopilot without those parameters does not."""
    try:
        return link.get_param("VISO_TYPE") > 0 and int(link.get_param("EK3_SRC1_POSXY")) == EXTNAV_SOURCE
    except (CommandTimeout, CommandRejected):
        return False
