"""What a built-in SITL instance is configured with (everything that is not a MAVLink parameter)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class SitlConfig:
    """Settings of one simulated autopilot.

    ``ekf_ready_s`` is the simulated time from boot until the EKF uses GPS and arming is allowed
    (ArduCopter in the reference session: about 42 s); the intermediate boot stages (GPS found,
    EKF origin set, ...) scale with it, so tests use a short value such as 2 s.
    """

    ekf_ready_s: float = 42.0
    # Rate of every telemetry stream until a client asks otherwise (REQUEST_DATA_STREAM,
    # MAV_CMD_SET_MESSAGE_INTERVAL); the reference client asked for 4 Hz.
    stream_rate_hz: float = 4.0
    physics_rate_hz: float = 200.0
    # EKF origin (the local NED frame's origin) as latitude/longitude/AMSL altitude; the
    # default is the reference session's (ArduPilot SITL's CMAC field).
    origin_lat_deg: float = -35.3632610
    origin_lon_deg: float = 149.1652299
    origin_alt_m: float = 584.09
    # Where the vehicle boots, in the local NED frame (the world's home when a world is given).
    home_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    home_yaw_rad: float = 0.0
    # Parameter values at boot, overriding the ArduCopter defaults (like a ``--defaults`` file).
    params: dict[str, float] = field(default_factory=dict)
    # Battery model: hover current and internal resistance of the simulated 3S pack.
    hover_current_a: float = 28.0
    internal_resistance_ohm: float = 0.012
    seed: int = 0
    # The world the vehicle flies in (a sim.world.World): touching an obstacle, a wall, the
    # ceiling, an occluder or a person with the body (a sphere of body_radius_m round the
    # true position) is a crash. None: an empty sky.
    world: Any = None
    body_radius_m: float = 0.25
