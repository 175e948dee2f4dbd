"""MAVLink messages built from the vehicle, with ArduCopter's field conventions and units.

Values follow the reference session: sensor bitmasks in SYS_STATUS, EKF flags 1024/167/831,
GPS fix type 6 with 10 satellites, lat/lon 0 before the EKF origin exists, LOCAL_POSITION_NED
only once the position estimate is good, motor PWM about 1590 in hover (VFR_HUD throttle 36 %).
"""
from __future__ import annotations

import math
import time
from typing import Any, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.sitl import modes
from sim.sitl.config import SitlConfig
from sim.sitl.dynamics import GRAVITY_MPS2
from sim.sitl.geo import ned_to_latlon
from sim.sitl.vehicle import Vehicle

# SYS_STATUS sensor bitmasks as the reference ArduCopter SITL reports them.
SENSORS_PRESENT = 1399979055
SENSORS_ENABLED = 1382153263
SENSORS_HEALTH_NO_POSITION = 1196555311
SENSORS_HEALTH_OK = 1467087919
HOVER_THROTTLE = 0.36
HOVER_PWM, IDLE_PWM, MIN_PWM = 1590, 1153, 1000
RC_CHANNELS_PWM = (1500, 1500, 1000, 1500, 1800, 1000, 1000, 1800)   # reference; throttle at minimum
FLIGHT_SW_VERSION = (4 << 24) | (7 << 16) | (0 << 8) | 0            # 4.7.0-dev
CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                # the mission protocol holds fences and rallies too (sim.sitl.groundstation)
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
# ArduPilot's vendor and product ids for its SITL, and a uid so that clients tell vehicles apart
VENDOR_ID, PRODUCT_ID, UID = 0x1209, 0x5740, 0x48444946   # "HDIF"
FLIGHT_CUSTOM_VERSION = list(b"hdsitl00")                 # the git-hash field: this SITL's name


class TelemetryBuilder:
    def __init__(self, mav: mavlink.MAVLink, vehicle: Vehicle, config: SitlConfig) -> None:
        self._mav = mav
        self._v = vehicle
        self._config = config
        self._unix_at_boot_s = time.time()
        self._builders: dict[str, Callable[[], Any]] = {
            "HEARTBEAT": self.heartbeat, "SYS_STATUS": self.sys_status,
            "SYSTEM_TIME": self.system_time, "GPS_RAW_INT": self.gps_raw_int,
            "ATTITUDE": self.attitude, "LOCAL_POSITION_NED": self.local_position_ned,
            "GLOBAL_POSITION_INT": self.global_position_int,
            "SERVO_OUTPUT_RAW": self.servo_output_raw, "RC_CHANNELS": self.rc_channels,
            "VFR_HUD": self.vfr_hud, "BATTERY_STATUS": self.battery_status,
            "EKF_STATUS_REPORT": self.ekf_status_report, "HOME_POSITION": self.home_position,
            "GPS_GLOBAL_ORIGIN": self.gps_global_origin, "EXTENDED_SYS_STATE": self.extended_sys_state,
        }

    def build(self, name: str) -> Any | None:
        """The message ``name`` now, or None when the autopilot would not send it yet."""
        builder = self._builders.get(name)
        return builder() if builder else None

    # -- helpers -----------------------------------------------------------------------------
    @property
    def _time_boot_ms(self) -> int:
        return int(self._v.now_s * 1000.0)

    def _latlon_e7(self, north_m: float, east_m: float) -> tuple[int, int]:
        lat, lon = ned_to_latlon(north_m, east_m, self._config.origin_lat_deg, self._config.origin_lon_deg)
        return int(round(lat * 1e7)), int(round(lon * 1e7))

    def _amsl_mm(self, down_m: float) -> int:
        return int(round((self._config.origin_alt_m - down_m) * 1000.0))

    def _throttle(self) -> float:
        v = self._v
        if not v.armed or v.last_setpoint.motors_off:
            return 0.0
        return HOVER_THROTTLE * (GRAVITY_MPS2 - v.body.ad) / GRAVITY_MPS2

    # -- messages --------------------------------------------------------------------------------
    def heartbeat(self) -> Any:
        v = self._v
        return self._mav.heartbeat_encode(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
            modes.base_mode(v.mode, v.armed), v.mode, v.system_status())

    def sys_status(self) -> Any:
        v, bat = self._v, self._v.battery
        health = SENSORS_HEALTH_OK if v.position_ok else SENSORS_HEALTH_NO_POSITION
        return self._mav.sys_status_encode(
            SENSORS_PRESENT, SENSORS_ENABLED, health, 0, int(bat.voltage_v * 1000),
            int(bat.current_a * 100), int(bat.remaining_pct), 0, 0, 0, 0, 0, 0)

    def system_time(self) -> Any:
        unix_us = 0
        if self._v.boot.status.gps_fix:   # no wall-clock time before the GPS supplies it
            unix_us = int((self._unix_at_boot_s + self._v.now_s) * 1e6)
        return self._mav.system_time_encode(unix_us, self._time_boot_ms)

    def gps_raw_int(self) -> Any:
        v, body = self._v, self._v.body
        if not v.boot.status.gps_fix:
            return self._mav.gps_raw_int_encode(0, 0, 0, 0, 0, 65535, 65535, 0, 0, 0)
        lat, lon = self._latlon_e7(body.n, body.e)
        speed = math.hypot(body.vn, body.ve)
        cog = int(math.degrees(math.atan2(body.ve, body.vn)) % 360 * 100) if speed > 0.1 else 0
        return self._mav.gps_raw_int_encode(
            int(v.now_s * 1e6), mavlink.GPS_FIX_TYPE_RTK_FIXED, lat, lon, self._amsl_mm(body.d),
            121, 200, int(speed * 100), cog, 10, self._amsl_mm(body.d), 300, 300, 0, 0, 0)

    def attitude(self) -> Any:
        v = self._v
        roll, pitch = v.body.attitude(math.radians(v.params["ANGLE_MAX"] / 100.0))
        return self._mav.attitude_encode(self._time_boot_ms, roll, pitch, v.body.yaw,
                                         0.0, 0.0, v.body.yaw_rate)

    def local_position_ned(self) -> Any | None:
        v = self._v
        if not v.position_ok:
            return None
        n, e, d = v.est_position()
        return self._mav.local_position_ned_encode(self._time_boot_ms, n, e, d,
                                                   v.body.vn, v.body.ve, v.body.vd)

    def global_position_int(self) -> Any:
        v = self._v
        if not v.boot.status.origin_set:
            return self._mav.global_position_int_encode(self._time_boot_ms, 0, 0, 0, 0, 0, 0, 0,
                                                        self._heading_cdeg())
        n, e, d = v.est_position()
        lat, lon = self._latlon_e7(n, e)
        relative_mm = int(round((v.home_ned[2] - d) * 1000.0))
        return self._mav.global_position_int_encode(
            self._time_boot_ms, lat, lon, self._amsl_mm(d), relative_mm,
            int(v.body.vn * 100), int(v.body.ve * 100), int(v.body.vd * 100), self._heading_cdeg())

    def _heading_cdeg(self) -> int:
        return int(math.degrees(self._v.body.yaw) % 360.0 * 100) % 36000

    def servo_output_raw(self) -> Any:
        v = self._v
        if not v.armed:
            motor = MIN_PWM
        elif v.last_setpoint.motors_off:
            motor = IDLE_PWM
        else:
            motor = min(2000, int(MIN_PWM + (HOVER_PWM - MIN_PWM) * self._throttle() / HOVER_THROTTLE))
        return self._mav.servo_output_raw_encode(
            int(v.now_s * 1e6) & 0xFFFFFFFF, 0, motor, motor, motor, motor, 0, 0, 0,
            v.gripper.servo8_pwm(), 0, 0, 0, 0, 0, 0, 0, 0)

    def rc_channels(self) -> Any:
        return self._mav.rc_channels_encode(self._time_boot_ms, 8, *RC_CHANNELS_PWM, *([0] * 10), 255)

    def vfr_hud(self) -> Any:
        body = self._v.body
        speed = math.hypot(body.vn, body.ve)
        return self._mav.vfr_hud_encode(speed, speed, self._heading_cdeg() // 100,
                                        int(round(self._throttle() * 100)),
                                        self._config.origin_alt_m - self._v.est_position()[2], -body.vd)

    def battery_status(self) -> Any:
        bat = self._v.battery
        charge_state = {"": mavlink.MAV_BATTERY_CHARGE_STATE_OK, "low": mavlink.MAV_BATTERY_CHARGE_STATE_LOW,
                        "critical": mavlink.MAV_BATTERY_CHARGE_STATE_CRITICAL}[self._v.battery_failsafe]
        cells = [int(bat.voltage_v * 1000)] + [65535] * 9
        return self._mav.battery_status_encode(
            0, mavlink.MAV_BATTERY_FUNCTION_UNKNOWN, mavlink.MAV_BATTERY_TYPE_UNKNOWN, 32767, cells,
            int(bat.current_a * 100), int(bat.consumed_mah), int(bat.consumed_wh * 36),
            int(bat.remaining_pct), 0, charge_state, [0, 0, 0, 0], 0, 0)

    def ekf_status_report(self) -> Any:
        status = self._v.boot.status
        small = 0.0005 if status.position_ok else 0.0
        return self._mav.ekf_status_report_encode(status.ekf_flags(), small, small, small, small, 0.0)

    def extended_sys_state(self) -> Any:
        """The landed state, as ArduCopter reports it (clients such as MAVSDK read ``in_air``
        from it): on the ground, taking off, landing (LAND, or RTL's final descent), in the air."""
        v = self._v
        if not v.armed or v.land_complete:
            landed = mavlink.MAV_LANDED_STATE_ON_GROUND
        elif v.mode == modes.GUIDED and v.guided.taking_off:
            landed = mavlink.MAV_LANDED_STATE_TAKEOFF
        elif v.mode == modes.LAND:
            landed = mavlink.MAV_LANDED_STATE_LANDING
        else:
            landed = mavlink.MAV_LANDED_STATE_IN_AIR
        return self._mav.extended_sys_state_encode(mavlink.MAV_VTOL_STATE_UNDEFINED, landed)

    def home_position(self) -> Any | None:
        v = self._v
        if not v.boot.status.origin_set:
            return None
        n, e, d = v.home_ned
        lat, lon = self._latlon_e7(n, e)
        nan = float("nan")
        return self._mav.home_position_encode(lat, lon, self._amsl_mm(d), n, e, d,
                                              [nan, nan, nan, nan], 0.0, 0.0, 0.0, int(v.now_s * 1e6))

    def gps_global_origin(self) -> Any | None:
        if not self._v.boot.status.origin_set:
            return None
        lat, lon = self._latlon_e7(0.0, 0.0)
        return self._mav.gps_global_origin_encode(lat, lon, self._amsl_mm(0.0), int(self._v.now_s * 1e6))

    def autopilot_version(self) -> Any:
        return self._mav.autopilot_version_encode(CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0,
                                                  FLIGHT_CUSTOM_VERSION, [0] * 8, [0] * 8, VENDOR_ID, PRODUCT_ID, UID)
