"""ArduPilot's servo gripper (GRIP_TYPE 1) on the servo output with SERVO8_FUNCTION 28.

Like AP_Gripper it is only created at boot: ``GRIP_ENABLE`` changed later is stored but does
nothing until a reboot, as on ArduCopter. Grab and release drive the servo to GRIP_GRAB /
GRIP_RELEASE at once and report "Gripper load grabbing" ... "grabbed" half a second later.
"""
from __future__ import annotations

from typing import Callable

from sim.sitl.params import ParamStore

ACTION_TIME_S = 0.5   # AP_Gripper_Servo: the servo is assumed to have moved after this long
SEVERITY_INFO = 6


class Gripper:
    def __init__(self, params: ParamStore, notify: Callable[[int, str], None]) -> None:
        self._params = params
        self._notify = notify
        self.enabled = params["GRIP_ENABLE"] == 1 and params["GRIP_TYPE"] == 1
        self.state = "neutral"          # neutral | grabbing | grabbed | releasing | released
        self.pwm = int(params["GRIP_NEUTRAL"])
        self._done_at_s: float | None = None

    def command(self, grab: bool, now_s: float) -> bool:
        """Start grabbing or releasing; False when no gripper exists (MAV_RESULT_FAILED)."""
        if not self.enabled:
            return False
        self.pwm = int(self._params["GRIP_GRAB" if grab else "GRIP_RELEASE"])
        self.state = "grabbing" if grab else "releasing"
        self._notify(SEVERITY_INFO, f"Gripper load {self.state}")
        self._done_at_s = now_s + ACTION_TIME_S
        return True

    def step(self, now_s: float) -> None:
        if self._done_at_s is not None and now_s >= self._done_at_s:
            self._done_at_s = None
            self.state = "grabbed" if self.state == "grabbing" else "released"
            self._notify(SEVERITY_INFO, f"Gripper load {self.state}")

    def servo8_pwm(self) -> int:
        # The gripper only drives servo 8 when that output is assigned to it (function 28).
        if self._params["SERVO8_FUNCTION"] == 28:
            return self.pwm
        return int(self._params["SERVO8_TRIM"])
