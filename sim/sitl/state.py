"""Ground-truth snapshot of the simulated vehicle, for tests, the renderer and evaluation."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class VehicleState:
    """What is really happening, at ``sim_time_s`` (not what the autopilot reports).

    ``position_ned`` is the truth; ``estimated_position_ned`` is what the autopilot believes and
    reports (they differ only under an injected position drift).
    """

    sim_time_s: float
    position_ned: np.ndarray
    velocity_ned: np.ndarray
    estimated_position_ned: np.ndarray
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    armed: bool
    mode: str
    custom_mode: int
    landed: bool
    position_ok: bool
    home_ned: np.ndarray
    battery_voltage_v: float
    battery_current_a: float
    battery_remaining_pct: float
    battery_consumed_mah: float
    gripper: str
    servo8_pwm: int
    gcs_failsafe: bool
    gcs_heartbeat_age_s: float        # simulated s since a heartbeat from MAV_GCS_SYSID (inf: never)
    client_connected: bool
    contact: Any = None               # sim.sitl.crash.Contact: what the body hit (None: nothing)

    @property
    def ground_speed_mps(self) -> float:
        return float(np.hypot(self.velocity_ned[0], self.velocity_ned[1]))

    @property
    def altitude_m(self) -> float:
        """Height above the floor (down = 0)."""
        return float(-self.position_ned[2])
