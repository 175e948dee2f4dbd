"""``humandiffusion sitl-params MISSION.yaml [--for ardupilot|builtin]``: the parameter file that
makes an autopilot ready for a mission, so that its preflight check passes unchanged.

The values are the dry run's (:func:`mission.dryrun.sitl_params`): the GCS failsafe on and
watching the executive's system id, ``RTL_ALT`` under the ceiling, ``WPNAV_SPEED`` and
``RTL_SPEED`` under the mission's speed limit, the gripper. ``--for ardupilot`` (the default)
adds what ArduPilot's own SITL needs besides: its simulated gripper on servo 8
(``SIM_GRPS_*``), the battery it simulates, and stream rates for a client that connects
straight to its port (``MAV1_*`` on ArduCopter 4.7, ``SR0_*`` before; the other name is ignored
with a warning). The header says where home is and how to start the SITL with the file.
"""
from __future__ import annotations

import argparse

NAME = "sitl-params"
HELP = "print the parameter file (.parm) that makes a SITL autopilot ready for a mission"

GRIPPER_SERVO = 8
SERVO_FUNCTION_GRIPPER = 28
GRIPPER_PWM = {"GRIP_GRAB": 1900, "GRIP_RELEASE": 1100, "GRIP_NEUTRAL": 1500}
STREAM_RATES_HZ = {"POSITION": 10, "EXTRA1": 10, "EXTRA2": 10, "EXTRA3": 2, "EXT_STAT": 2, "RC_CHAN": 2}
DEFAULT_CEILING_M = 5.0      # a mission without a world or a fence: a hall's


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mission", help="mission YAML file")
    parser.add_argument("--for", dest="target", choices=("ardupilot", "builtin"), default="ardupilot",
                        help="ArduPilot's own SITL (default) or the built-in one")


def mission_parameters(mission, ceiling_m: float, target: str = "ardupilot") -> list[tuple[str, float, str]]:
    """(name, value, why) for each parameter the mission needs set on ``target``'s SITL."""
    from mission.dryrun import BATTERY_CAPACITY_MAH, sitl_params

    why = {"FS_GCS_ENABLE": ("GCS failsafe when the executive's heartbeats stop: SmartRTL, else RTL (3); or land "
                             "where it is (5) when the position is the executive's fixes, which stop with it"),
           "SRTL_ACCURACY": "SmartRTL remembers the way back every half metre",
           "MAV_GCS_SYSID": "the failsafe watches the executive's system id",
           "RTL_ALT": f"cm: the autopilot's own return stays under the {ceiling_m:g} m ceiling",
           "FS_GCS_TIMEOUT": "s: the executive rides out a quiet link for a second less",
           "GRIP_ENABLE": "the gripper the grip steps use",
           "BATT_CAPACITY": "mAh of the pack the battery guard counts on",
           "WPNAV_SPEED": f"cm/s: under safety.max_speed_mps {mission.safety.max_speed_mps:g} m/s, with room for wind",
           "RTL_SPEED": "cm/s: the autopilot's own return as slow",
           "VISO_TYPE": "the EKF takes the executive's position fixes (VISION_POSITION_ESTIMATE) ...",
           "EK3_SRC1_POSXY": "... as its horizontal position source (ExternalNav): a drifting estimate is corrected"}
    # ArduPilot's SITL flies on its simulated GPS, which does not drift; as an ExternalNav source
    # the fixes would have to stream without a gap, which a camera's view cannot promise
    params = sitl_params(mission, ceiling_m, external_nav=target != "ardupilot")
    rows = [(name, float(value), why.get(name, "")) for name, value in params.items()]
    if target == "ardupilot":
        rows += [("GRIP_TYPE", 1, "a servo gripper"),
                 (f"SERVO{GRIPPER_SERVO}_FUNCTION", SERVO_FUNCTION_GRIPPER, "the gripper on servo 8"),
                 *((name, pwm, "PWM") for name, pwm in GRIPPER_PWM.items()),
                 ("SIM_GRPS_ENABLE", 1, "ArduPilot's simulated gripper"),
                 ("SIM_GRPS_PIN", GRIPPER_SERVO, "on servo 8"),
                 ("SIM_BATT_CAP_AH", BATTERY_CAPACITY_MAH / 1000.0, "the simulated pack, as BATT_CAPACITY")]
        for prefix in ("MAV1_", "SR0_"):
            rows += [(f"{prefix}{stream}", rate, "Hz, for a client on the SITL's own port")
                     for stream, rate in STREAM_RATES_HZ.items()]
    return rows


def parameter_file(mission, target: str = "ardupilot", source: str = "MISSION") -> str:
    """The ``.parm`` text for ``mission`` on ``target``'s SITL, with its header."""
    from sim.sitl.config import SitlConfig

    ceiling_m = mission.safety.geofence.ceiling_m if mission.safety.geofence is not None else DEFAULT_CEILING_M
    if mission.world_path is not None:
        from sim.world import load_world
        ceiling_m = min(ceiling_m, load_world(mission.world_path).arena.ceiling_m)
    lines = [f"# {mission.name}: parameters for {'ArduPilot SITL' if target == 'ardupilot' else 'the built-in SITL'}"
             f" (humandiffusion sitl-params {source})"]
    if target == "ardupilot":
        lines += [f"# sim_vehicle.py -v ArduCopter --add-param-file FILE --custom-location={home_text(SitlConfig())}",
                  f"# arducopter --model + --defaults copter.parm,FILE --home {home_text(SitlConfig())}"]
    else:
        lines.append("# humandiffusion sitl --world WORLD --param-file FILE")
    for name, value, why in mission_parameters(mission, ceiling_m, target):
        text = f"{value:g}" if value != int(value) else f"{int(value)}"
        lines.append(f"{name:<18} {text:<8}" + (f"  # {why}" if why else ""))
    return "\n".join(lines) + "\n"


def home_text(config) -> str:
    """``lat,lon,alt,heading`` of the SITL's origin, as ArduPilot's ``--home`` takes it."""
    return f"{config.origin_lat_deg:.7f},{config.origin_lon_deg:.7f},{config.origin_alt_m:g},0"


def run(args: argparse.Namespace) -> int:
    from mission.loader import load_mission

    print(parameter_file(load_mission(args.mission), args.target, args.mission), end="")
    return 0
