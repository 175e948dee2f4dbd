"""The simulated ArduCopter without its MAVLink side: arming, modes, failsafes, physics, battery.

:class:`Vehicle` is stepped by the autopilot loop on the simulated clock; everything it has to
say goes through ``notify(severity, text)`` (STATUSTEXT) so this module never touches a socket.
"""
from __future__ import annotations

import math
from collections import deque
from typing import Callable

from sim.sitl import modes
from sim.sitl.battery import Battery, motor_current_a
from sim.sitl.boot import BootSequence
from sim.sitl.config import SitlConfig
from sim.sitl.crash import Contact, CrashCheck
from sim.sitl.dynamics import GRAVITY_MPS2, Gains, PointMass, Setpoint
from sim.sitl.faults import SitlFaults
from sim.sitl.guidance import GuidedMode, HoldMode, LandMode, ManualMode, RtlMode, SmartRtlMode, SmartRtlPath
from sim.sitl.gripper import Gripper
from sim.sitl.params import ParamStore

SEV_CRITICAL, SEV_WARNING, SEV_INFO = 2, 4, 6
LAND_DETECT_S = 1.0            # ArduCopter's land detector trigger time
LAND_DISARM_S = 2.0            # reference: "SIM Hit ground" 102.37 s -> "Disarming motors" 104.47 s
PREARM_REPORT_S = 30.0         # ArduCopter repeats failing pre-arm checks every 30 s
EXTNAV_SOURCE = 6              # EK3_SRC1_POSXY: ExternalNav (VISION_POSITION_ESTIMATE, ODOMETRY)
# How far one external fix pulls the estimate: EKF3 weighs a fix (EK3_EXTNAV_NOISE, 0.1 m by
# default) against its own position variance, which a drifting flow or inertial solution has
# grown to about the same by the next fix half a second later.
EXTERNAL_NAV_GAIN = 0.5
EXTNAV_HISTORY_S = 1.0
# FS_GCS_ENABLE -> (mode, the fallback when it cannot be entered): 3 "SmartRTL or RTL", 4
# "SmartRTL or Land"; 6 (Auto DO_LAND_START) needs a mission, so its RTL fallback.
_GCS_FS_ACTION = {1: (modes.RTL, modes.LAND), 2: (modes.RTL, modes.LAND), 3: (modes.SMART_RTL, modes.RTL),
                  4: (modes.SMART_RTL, modes.LAND), 5: (modes.LAND, modes.LAND), 6: (modes.RTL, modes.LAND),
                  7: (modes.BRAKE, modes.LAND)}
_BATT_FS_ACTION = {1: modes.LAND, 2: modes.RTL, 3: modes.RTL, 4: modes.LAND}


class Vehicle:
    def __init__(self, config: SitlConfig, params: ParamStore,
                 notify: Callable[[int, str], None], faults: SitlFaults) -> None:
        self.config = config
        self.params = params
        self.notify = notify
        self.faults = faults
        self.now_s = 0.0
        self.boot = BootSequence(config.ekf_ready_s)
        self.body = PointMass(*config.home_ned, yaw_rad=config.home_yaw_rad)
        self.home_ned = list(config.home_ned)
        self.home_version = 0          # bumped whenever home moves (HOME_POSITION is sent then)
        self.est_offset = [0.0, 0.0, 0.0]
        # (time, estimate) over the last EXTNAV_HISTORY_S: what a late external fix is fused against
        self._est_history: deque[tuple[float, tuple[float, float, float]]] = deque()
        self.mode = modes.STABILIZE
        self.armed = False
        self.land_complete = True
        self.gcs_failsafe = False
        self.battery_failsafe = ""     # "" | "low" | "critical"
        self.gripper = Gripper(params, notify)
        self.battery = Battery(params["BATT_CAPACITY"], params["SIM_BATT_VOLTAGE"],
                               config.internal_resistance_ohm)
        self._modes = {
            modes.GUIDED: GuidedMode(), modes.LOITER: HoldMode(brake=False),
            modes.BRAKE: HoldMode(brake=True), modes.LAND: LandMode(), modes.RTL: RtlMode(),
            modes.STABILIZE: ManualMode(alt_hold=False), modes.ALT_HOLD: ManualMode(alt_hold=True),
            modes.AUTO: HoldMode(brake=False),
            # no RC is fitted: POSHOLD reads the sticks as LOITER does, ACRO as STABILIZE does
            modes.POSHOLD: HoldMode(brake=False), modes.ACRO: ManualMode(alt_hold=False),
        }
        self.smart_rtl_path = SmartRtlPath()
        self._modes[modes.SMART_RTL] = SmartRtlMode(self.smart_rtl_path)
        self._touchdown_s: float | None = None
        self._landed_since_s = 0.0
        self._gcs_last_seen_s: float | None = None
        self._next_prearm_report_s = PREARM_REPORT_S
        self._batt_low_since_s: float | None = None
        self.last_setpoint = Setpoint(motors_off=True)
        self.crash_check = CrashCheck(config.world, config.body_radius_m) if config.world is not None else None
        self.contact: Contact | None = None    # the first thing the body touched, if any

    # -- views used by the flight modes (guidance.FlightContext) --------------------------------
    def est_position(self) -> tuple[float, float, float]:
        b, o = self.body, self.est_offset
        return b.n + o[0], b.e + o[1], b.d + o[2]

    def velocity(self) -> tuple[float, float, float]:
        return self.body.vn, self.body.ve, self.body.vd

    def fuse_external_position(self, north_m: float, east_m: float, at_s: float | None = None) -> bool:
        """A companion's position fix (VISION_POSITION_ESTIMATE), where the EKF takes one: with
        ``VISO_TYPE`` set and external navigation its horizontal position source
        (``EK3_SRC1_POSXY`` 6), the estimate moves ``EXTERNAL_NAV_GAIN`` of the way to the fix.
        As EKF3 fuses a measurement against its state at the measurement's time (its delayed
        horizon), the fix is compared with the estimate at ``at_s`` (boot time) where that is
        within the last ``EXTNAV_HISTORY_S``. Returns whether it was fused."""
        if self.params["VISO_TYPE"] == 0 or int(self.params["EK3_SRC1_POSXY"]) != EXTNAV_SOURCE:
            return False
        estimate = self.est_position()
        if at_s is not None and self._est_history and self._est_history[0][0] <= at_s <= self.now_s:
            estimate = min(self._est_history, key=lambda sample: abs(sample[0] - at_s))[1]
        self.est_offset[0] += EXTERNAL_NAV_GAIN * (north_m - estimate[0])
        self.est_offset[1] += EXTERNAL_NAV_GAIN * (east_m - estimate[1])
        return True

    def yaw(self) -> float:
        return self.body.yaw

    @property
    def guided(self) -> GuidedMode:
        return self._modes[modes.GUIDED]   # type: ignore[return-value]

    @property
    def position_ok(self) -> bool:
        return self.boot.status.position_ok

    @property
    def flying(self) -> bool:
        return self.armed and not self.land_complete

    # -- commands ------------------------------------------------------------------------------
    def prearm_failures(self) -> list[str]:
        """Checks ArduCopter runs all the time while disarmed (reported as "PreArm: ...")."""
        reasons = list(self.boot.status.arming_reasons())
        if 0 < self.params["BATT_ARM_VOLT"] and self.battery.voltage_v < self.params["BATT_ARM_VOLT"]:
            reasons.append("Battery 1 below minimum arming voltage")
        return reasons

    def arming_failures(self) -> list[str]:
        """Pre-arm checks plus those only made when arming is asked for (reported as "Arm: ...")."""
        reasons = self.prearm_failures()
        if self.mode in modes.NOT_ARMABLE_MODES:
            reasons.append("Mode not armable")
        return reasons

    def arm(self, force: bool = False) -> bool:
        if self.armed:
            return True
        if not force and self.params["ARMING_CHECK"] != 0:
            reasons = self.arming_failures()
            if reasons:
                for reason in reasons:
                    self.notify(SEV_CRITICAL, f"Arm: {reason}")
                return False
        self.armed = True
        self._landed_since_s = self.now_s
        self.smart_rtl_path.clear()
        self.notify(SEV_INFO, "Arming motors")
        if self.land_complete:
            # ArduCopter moves home to where it arms (reference: HOME_POSITION re-sent at arming).
            self.set_home(self.est_position())
        if self.mode in self._modes:
            self._modes[self.mode].enter(self)
        return True

    def disarm(self, force: bool = False) -> bool:
        if not self.armed:
            return True
        if not force and not self.land_complete:
            return False
        self.armed = False
        self.notify(SEV_INFO, "Disarming motors")
        return True

    def set_mode(self, custom_mode: int) -> bool:
        if custom_mode not in self._modes:
            return False
        if custom_mode == self.mode:
            return True
        name = modes.mode_name(custom_mode)
        if self.armed and custom_mode in modes.POSITION_MODES and not self.position_ok:
            self.notify(SEV_WARNING, f"Mode change to {name} failed: requires position")
            return False
        if self.armed and custom_mode == modes.AUTO:
            self.notify(SEV_WARNING, "Mode change to AUTO failed: init failed")   # no mission held
            return False
        if custom_mode == modes.SMART_RTL and not self.smart_rtl_path.return_points():
            self.notify(SEV_WARNING, "Mode change to SMART_RTL failed: no path")   # never flown, or lost
            return False
        self.mode = custom_mode
        self._modes[custom_mode].enter(self)
        return True

    def takeoff(self, altitude_m: float) -> bool:
        if self.mode != modes.GUIDED or not self.armed or not self.land_complete or altitude_m <= 0:
            return False
        self.guided.takeoff(self, altitude_m)
        self._landed_since_s = self.now_s
        return True

    def set_home(self, position_ned: tuple[float, float, float]) -> None:
        self.home_ned = [position_ned[0], position_ned[1], position_ned[2]]
        self.home_version += 1

    def gcs_heartbeat(self) -> None:
        self._gcs_last_seen_s = self.now_s

    @property
    def gcs_heartbeat_age_s(self) -> float:
        return math.inf if self._gcs_last_seen_s is None else self.now_s - self._gcs_last_seen_s

    # -- simulation ------------------------------------------------------------------------------
    def step(self, dt: float) -> None:
        self.now_s += dt
        self.faults.update(self.now_s)
        for severity, text in self.boot.step(self.now_s):
            self.notify(severity, text)
        drift = self.faults.position_drift_ned_mps
        if drift != (0.0, 0.0, 0.0):
            for axis in range(3):
                self.est_offset[axis] += drift[axis] * dt
        sp = self._setpoint()
        self.last_setpoint = sp
        was_on_ground = self.body.on_ground
        self.body.step(sp, self._gains(), dt, tuple(self.est_offset), self.faults.wind_ned_mps)
        self._ground_logic(was_on_ground)
        if self.flying:
            self.smart_rtl_path.record(self.est_position(), self.params)
        self._est_history.append((self.now_s, self.est_position()))
        while self._est_history and self._est_history[0][0] < self.now_s - EXTNAV_HISTORY_S:
            self._est_history.popleft()
        self._check_contact()
        self.gripper.step(self.now_s)
        thrust_ratio = (GRAVITY_MPS2 - self.body.ad) / GRAVITY_MPS2
        self.battery.step(motor_current_a(self.config.hover_current_a, thrust_ratio, self.armed,
                                          not self.land_complete), dt, self.faults.battery_sag_v)
        self._check_gcs_failsafe()
        self._check_battery_failsafe()
        self._report_prearm()

    def _gains(self) -> Gains:
        p = self.params
        return Gains(pos_xy_p=p["PSC_POSXY_P"], vel_xy_p=p["PSC_VELXY_P"],
                     vel_xy_i=p["PSC_VELXY_I"], vel_xy_imax_mps2=p["PSC_VELXY_IMAX"] / 100.0, pos_z_p=p["PSC_POSZ_P"],
                     vel_z_p=p["PSC_VELZ_P"], jerk_xy_mps3=p["PSC_JERK_XY"],
                     angle_max_rad=math.radians(p["ANGLE_MAX"] / 100.0))

    def _setpoint(self) -> Setpoint:
        if not self.armed:
            return Setpoint(motors_off=True, yaw_rate_radps=0.0)
        if self.land_complete and not (self.mode == modes.GUIDED and self.guided.taking_off):
            # Landed: motors at idle until a takeoff; targets are not flown from the ground.
            return Setpoint(motors_off=True)
        return self._modes[self.mode].setpoint(self)

    def _ground_logic(self, was_on_ground: bool) -> None:
        body = self.body
        if body.on_ground and not was_on_ground:
            self._touchdown_s = self.now_s
            self.notify(SEV_INFO, f"SIM Hit ground at {body.last_impact_mps:.6f} m/s")
        if not body.on_ground:
            self._touchdown_s = None
            if self.land_complete and self.armed:
                self.land_complete = False
            return
        if self._touchdown_s is not None and not self.land_complete:
            if self.now_s - self._touchdown_s >= LAND_DETECT_S:
                self.land_complete = True
                self._landed_since_s = self.now_s
        if not self.armed:
            self.land_complete = True
            return
        landing = self.mode == modes.LAND or (self.mode in (modes.RTL, modes.SMART_RTL)
                                              and self._modes[self.mode].phase == "land")
        if landing and self._touchdown_s is not None and self.now_s - self._touchdown_s >= LAND_DISARM_S:
            self.disarm(force=True)
        elif (self.land_complete and not self.guided.taking_off
              and self.now_s - self._landed_since_s >= self.params["DISARM_DELAY"] > 0):
            self.disarm(force=True)   # ArduCopter's auto-disarm after DISARM_DELAY on the ground

    def _check_contact(self) -> None:
        """A body that touches something crashes: motors off, it falls and stays disarmed."""
        if self.crash_check is None or not self.flying:
            return
        body = self.body
        what = self.crash_check.touched(self.now_s, (body.n, body.e, body.d), math.hypot(body.vn, body.ve, body.vd))
        if what is None:
            return
        if self.contact is None:
            self.contact = Contact(self.now_s, what, (body.n, body.e, body.d))
        self.notify(SEV_CRITICAL, f"Crash: hit {what}")
        # what it hit stops it: the frame drops where it struck instead of sliding through
        body.vn = body.ve = 0.0
        body.an = body.ae = 0.0
        self.disarm(force=True)

    def _check_gcs_failsafe(self) -> None:
        if self.params["FS_GCS_ENABLE"] == 0 or self._gcs_last_seen_s is None:
            return   # ArduCopter skips the check until the GCS (MAV_GCS_SYSID) has been seen
        lost = self.now_s - self._gcs_last_seen_s > self.params["FS_GCS_TIMEOUT"]
        if lost and not self.gcs_failsafe:
            self.gcs_failsafe = True
            self.notify(SEV_WARNING, "GCS Failsafe")
            self._gcs_failsafe_action()
        elif not lost and self.gcs_failsafe:
            self.gcs_failsafe = False
            self.notify(SEV_WARNING, "GCS Failsafe Cleared")

    def _gcs_failsafe_action(self) -> None:
        if not self.armed:
            return
        if self.land_complete:
            self.disarm(force=True)
            return
        if self.mode == modes.GUIDED and int(self.params["FS_OPTIONS"]) & 4:
            return   # FS_OPTIONS bit 2: continue in GUIDED
        self._failsafe_mode(*_GCS_FS_ACTION.get(int(self.params["FS_GCS_ENABLE"]), (modes.RTL, modes.LAND)))

    def _failsafe_mode(self, mode: int, fallback: int = modes.LAND) -> None:
        if self.mode in (mode, modes.LAND):
            return
        if self.set_mode(mode):
            return
        if fallback != mode and fallback != modes.LAND and self.set_mode(fallback):
            return
        if mode != modes.LAND:
            self.set_mode(modes.LAND)   # RTL without a position estimate falls back to LAND

    def _check_battery_failsafe(self) -> None:
        p, bat = self.params, self.battery
        remaining_mah = bat.capacity_mah - bat.consumed_mah
        critical = ((p["BATT_CRT_VOLT"] > 0 and bat.voltage_v < p["BATT_CRT_VOLT"])
                    or (p["BATT_CRT_MAH"] > 0 and remaining_mah < p["BATT_CRT_MAH"]))
        low = critical or ((p["BATT_LOW_VOLT"] > 0 and bat.voltage_v < p["BATT_LOW_VOLT"])
                           or (p["BATT_LOW_MAH"] > 0 and remaining_mah < p["BATT_LOW_MAH"]))
        if not low:
            self._batt_low_since_s = None
            return
        if self._batt_low_since_s is None:
            self._batt_low_since_s = self.now_s
        if self.now_s - self._batt_low_since_s < p["BATT_LOW_TIMER"]:
            return
        level = "critical" if critical else "low"
        if level == self.battery_failsafe or (self.battery_failsafe == "critical"):
            return
        self.battery_failsafe = level
        self.notify(SEV_CRITICAL, f"Battery 1 is {level} {bat.voltage_v:.2f}V used {bat.consumed_mah:.0f} mAh")
        action = int(p["BATT_FS_CRT_ACT" if critical else "BATT_FS_LOW_ACT"])
        if action in _BATT_FS_ACTION and self.flying:
            self._failsafe_mode(_BATT_FS_ACTION[action])

    def _report_prearm(self) -> None:
        if self.armed or self.now_s < self._next_prearm_report_s:
            return
        self._next_prearm_report_s = self.now_s + PREARM_REPORT_S
        if self.params["ARMING_CHECK"] != 0:
            for reason in self.prearm_failures():
                self.notify(SEV_CRITICAL, f"PreArm: {reason}")

    def system_status(self) -> int:
        """HEARTBEAT system_status: BOOT, STANDBY on the ground, ACTIVE flying, CRITICAL in failsafe."""
        if not self.boot.status.reached("ready"):
            return 1   # MAV_STATE_BOOT
        if self.armed and (self.gcs_failsafe or self.battery_failsafe):
            return 5   # MAV_STATE_CRITICAL
        return 4 if self.flying else 3
