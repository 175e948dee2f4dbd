"""The built-in SITL: an ArduCopter-like MAVLink 2 autopilot on loopback (see docs/SITL.md)."""
from sim.sitl.autopilot import SitlAutopilot
from sim.sitl.config import SitlConfig
from sim.sitl.faults import SitlFaults
from sim.sitl.state import VehicleState

__all__ = ["SitlAutopilot", "SitlConfig", "SitlFaults", "VehicleState"]
