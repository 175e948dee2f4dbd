"""Safety guards: conditions ticked above the steps on every tick.

A guard succeeds while its condition holds. The first time it fails it *latches*: it stays
failed for the rest of the flight and writes why on the blackboard, so the mission is preempted
into the safe state once and never resumes on a flickering link or a noisy battery reading.
"""
from __future__ import annotations

from py_trees.common import Status

from mission import blackboard as bb
from mission.behaviours.base import MissionBehaviour
from mission.context import MissionContext
from mission.schema import Geofence


class SafetyGuard(MissionBehaviour):
    """Base of the latching guards; subclasses say what is wrong (or None) in :meth:`problem`."""

    def __init__(self, name: str, ctx: MissionContext) -> None:
        super().__init__(name, ctx, writes=(bb.SAFETY_TRIPPED,))
        self.tripped: str | None = None

    def problem(self) -> str | None:
        raise NotImplementedError

    def update(self) -> Status:
        if self.tripped is None:
            self.tripped = self.problem()
            if self.tripped is not None:
                if self.read(bb.SAFETY_TRIPPED) is None:
                    self.board.set(bb.SAFETY_TRIPPED, self.tripped)
                self.ctx.record(event="safety", guard=self.name, reason=self.tripped)
        self.feedback_message = self.tripped or "ok"
        return Status.FAILURE if self.tripped else Status.SUCCESS


LINK_LOST = "vehicle link lost"


class LinkAlive(SafetyGuard):
    def __init__(self, ctx: MissionContext) -> None:
        super().__init__("Link alive", ctx)

    def problem(self) -> str | None:
        return None if self.read(bb.LINK_OK, True) else LINK_LOST


class AutopilotFlying(SafetyGuard):
    """Once airborne in GUIDED, the vehicle stays armed and in the mode the mission last set.

    Anything else means the autopilot has taken over or stopped: its own failsafe switched
    mode (a GCS or battery failsafe), or it disarmed in the air (ArduCopter's crash check, a
    motor failure). The mission must not fly on as if it still had the vehicle: the guard says
    why, from the autopilot's own words (its last warning STATUSTEXT) where it gave any.
    """

    def __init__(self, ctx: MissionContext) -> None:
        super().__init__("Autopilot flying", ctx)

    def problem(self) -> str | None:
        expected = self.ctx.expected_modes
        if not expected:            # not yet airborne under the mission's control
            return None
        mode, armed = self.read(bb.MODE), bool(self.read(bb.ARMED, False))
        if armed and mode in expected:
            return None
        if not armed and any(m in ("RTL", "LAND") for m in expected):   # the ending modes end disarmed
            return None
        said = self.ctx.autopilot_warning()
        what = f"disarmed in flight in {mode}" if not armed else f"the autopilot switched to {mode}"
        return f"{what}" + (f": {said}" if said else "")


LOW_BATTERY = "battery"    # how a battery trip's reason begins


def low_battery(reason: str | None) -> bool:
    """Whether a guard's trip ``reason`` is the battery's."""
    return reason is not None and reason.startswith(LOW_BATTERY)


class BatteryAbove(SafetyGuard):
    def __init__(self, ctx: MissionContext, min_pct: float) -> None:
        super().__init__(f"Battery above {min_pct:g}%", ctx)
        self.min_pct = min_pct

    def problem(self) -> str | None:
        battery_pct = self.read(bb.BATTERY_PCT)
        if battery_pct is None or battery_pct < 0:  # the autopilot does not report it
            return None
        if battery_pct < self.min_pct:
            return f"{LOW_BATTERY} {battery_pct:.0f}% is below the minimum {self.min_pct:g}%"
        return None


class InsideGeofence(SafetyGuard):
    def __init__(self, ctx: MissionContext, fence: Geofence) -> None:
        super().__init__("Inside geofence", ctx)
        self.fence = fence

    def problem(self) -> str | None:
        position_ned = self.position_ned()
        fence = self.ctx.fence_in_world(self.fence)
        if fence is not None and fence.contains(position_ned):
            return None
        north, east, down = position_ned
        return f"left the geofence at north {north:.2f} m, east {east:.2f} m, altitude {-down:.2f} m"
