"""Boot and EKF warm-up, stage by stage, as the reference ArduCopter session shows them.

Each stage happens at a fraction of ``ekf_ready_s`` taken from the reference timeline (GPS
detected at 9.7 s, EKF origin set at 19.9 s, "EKF3 IMU0 is using GPS" at 41.5 s of a 41.5 s
warm-up), so a short warm-up in tests goes through the same sequence, only faster.
"""
from __future__ import annotations

from dataclasses import dataclass

REFERENCE_READY_S = 41.53
SEVERITY_CRITICAL, SEVERITY_INFO = 2, 6

# (time in the reference session, stage reached, STATUSTEXT lines at severity 6)
_STAGES = (
    (1.83, "baro", ("Barometer 1 calibration complete", "Barometer 2 calibration complete")),
    (2.35, "ready", ("ArduPilot Ready", "AHRS: DCM active")),
    (4.35, "ekf_init", ("EKF3 IMU0 initialised", "EKF3 IMU1 initialised", "AHRS: EKF3 active")),
    (5.70, "tilt", ("EKF3 IMU0 tilt alignment complete", "EKF3 IMU1 tilt alignment complete")),
    (5.80, "yaw", ("EKF3 IMU0 MAG0 initial yaw alignment complete",
                   "EKF3 IMU1 MAG0 initial yaw alignment complete")),
    (9.73, "gps", ("GPS 1: detected u-blox",)),
    (19.93, "origin", ("EKF3 IMU0 origin set", "EKF3 IMU1 origin set")),
    (41.53, "using_gps", ("EKF3 IMU0 is using GPS", "EKF3 IMU1 is using GPS")),
)
_ORDER = ["boot"] + [name for _, name, _ in _STAGES]


@dataclass
class BootStatus:
    """Where the warm-up is; ``stage`` is one of boot, baro, ready, ekf_init, tilt, yaw, gps, origin, using_gps."""

    stage: str = "boot"

    def reached(self, stage: str) -> bool:
        return _ORDER.index(self.stage) >= _ORDER.index(stage)

    @property
    def attitude_ok(self) -> bool:
        return self.reached("tilt")

    @property
    def gps_fix(self) -> bool:
        return self.reached("gps")

    @property
    def origin_set(self) -> bool:
        return self.reached("origin")

    @property
    def position_ok(self) -> bool:
        return self.reached("using_gps")

    def ekf_flags(self) -> int:
        """EKF_STATUS_REPORT.flags as the reference reports them at each stage."""
        if not self.reached("ekf_init"):
            return 1024                      # EKF_UNINITIALIZED
        if self.position_ok:
            return 831                       # attitude, velocities, positions, predicted positions
        if self.attitude_ok:
            return 167                       # attitude, velocities, relative position, const-pos mode
        return 0

    def arming_reasons(self) -> list[str]:
        """Why arming fails now (the reference's severity-2 lines), empty once armable."""
        if not self.reached("ekf_init"):
            return ["Need Alt Estimate", "EKF attitude is bad", "AHRS: waiting for home"]
        if not self.origin_set:
            return ["AHRS: waiting for home", "Need Position Estimate"]
        if not self.position_ok:
            return ["Need Position Estimate"]
        return []


class BootSequence:
    """Advances a :class:`BootStatus` with the simulated clock and yields the STATUSTEXT lines."""

    def __init__(self, ekf_ready_s: float) -> None:
        scale = max(ekf_ready_s, 0.0) / REFERENCE_READY_S
        self._pending = [(t * scale, name, texts) for t, name, texts in _STAGES]
        self.status = BootStatus()

    def step(self, now_s: float) -> list[tuple[int, str]]:
        texts: list[tuple[int, str]] = []
        while self._pending and now_s >= self._pending[0][0]:
            _, name, lines = self._pending.pop(0)
            self.status.stage = name
            texts.extend((SEVERITY_INFO, line) for line in lines)
        return texts
