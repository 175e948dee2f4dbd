"""A dry run: the mission flown against a SITL autopilot, with the simulated camera rendered at
the pose the autopilot reports and the world's ground truth scoring the flight.

Without ``connect`` the built-in SITL starts on loopback, configured like the indoor vehicle
the missions are written for: the GCS failsafe on, ``RTL_ALT`` under the arena's ceiling, a
short EKF warm-up; and it runs in lockstep with the executive (:mod:`sim.sitl.lockstep`).

Why in one process: the built-in SITL already runs on a thread of the dry run, so the lockstep
is a shared condition variable rather than a protocol of its own, the executive reads the
simulated clock directly, and MAVLink still carries everything the vehicle is told or tells.
An external SITL (``connect``) keeps its own clock: that dry run, like a real flight, is
paced by the wall clock and is only as reproducible as the host is idle.
"""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import py_trees

from common.errors import InputError
from mission import blackboard as bb
from mission.ground_truth import GroundTruth
from mission.flight_setup import fly
from mission.perception_loop import Capture
from mission.schema import Mission
from perception.camera import CameraIntrinsics

log = logging.getLogger(__name__)

EKF_READY_S = 2.0
GCS_TIMEOUT_S = 5.0        # ArduCopter's FS_GCS_TIMEOUT default
# Where the built-in SITL's clock holds for the executive's first tick: the EKF is ready and the
# link has had the position estimate streamed for a second (see sim.sitl.lockstep).
LOCKSTEP_START_S = EKF_READY_S + 1.0
RTL_ALT_M = 3.0            # over the low obstacles, under a hall's ceiling
CEILING_CLEARANCE_M = 0.5
MIN_ACK_TIMEOUT_S = 0.25   # wall seconds: a loaded host must still answer within it
# The handover vehicle's pack, sized like a real one: a 3S 10 Ah LiPo (a 2.5 kg quad that draws
# the reference's 28 A in hover carries one) lasts 21 minutes to empty, 15 above a 30% reserve:
# twice the longest shipped mission (accident_response, about 7 minutes), as a field team plans.
BATTERY_CAPACITY_MAH = 10000
EXECUTIVE_SYSTEM_ID = 1    # VehicleLink's default source system: the GCS failsafe watches it
AUTOPILOT_SPEED_SHARE = 0.6
SMART_RTL_ACCURACY_M = 0.5
GCS_FAILSAFE_SMART_RTL = 3   # FS_GCS_ENABLE: SmartRTL, else RTL
GCS_FAILSAFE_LAND = 5


REPORTED_SOURCE = "reported position (external autopilot: its own truth is not visible)"


def _reported_position_ned() -> np.ndarray:
    """Where the autopilot says it is, as the executive posted it this tick (scored every tick)."""
    return np.asarray(py_trees.blackboard.Blackboard.storage.get(bb.POSITION_NED, [0.0, 0.0, 0.0]), dtype=float)


def sitl_params(mission: Mission, ceiling_m: float, *, external_nav: bool = True) -> dict[str, float]:
    """The built-in SITL's parameters for this mission.

    In lockstep the link's heartbeat goes out on *simulated* time (twice a second), so the GCS
    failsafe keeps ArduCopter's default timeout (5 s) at any speed-up. ``humandiffusion
    sitl-params`` prints the same, with what ArduPilot's own SITL needs besides, as a .parm file.
    """
    rtl_alt_m = min(RTL_ALT_M, ceiling_m - CEILING_CLEARANCE_M)
    gcs_timeout_s = GCS_TIMEOUT_S
    # a vehicle whose estimate drifts flies as a GPS-denied copter does: its EKF takes the
    # companion's position fixes (mission.relocalise)
    # (``external_nav=False``: an autopilot that flies on a GPS of its own, like ArduPilot's SITL)
    fused = external_nav and mission.vehicle.estimate_drift_mps > 0
    nav_params = {"VISO_TYPE": 1, "EK3_SRC1_POSXY": 6} if fused else {}
    # The GCS failsafe: where the autopilot keeps a true position of its own it flies back along
    # the way the vehicle came (SmartRTL, every half metre), not RTL's straight line at RTL_ALT
    # through whatever stands in it and over people. Where its position is the executive's fixes,
    # they stop with the link and the estimate walks off the truth at the drift's rate: a way
    # back flown on it for 20-40 s passes a metre off the way it came (a tree, a trailer, a bush
    # in search_and_locate under 0.035 m/s), while landing where it hovers takes seconds.
    gcs_failsafe = GCS_FAILSAFE_LAND if fused else GCS_FAILSAFE_SMART_RTL
    return {"FS_GCS_ENABLE": gcs_failsafe, "SRTL_ACCURACY": SMART_RTL_ACCURACY_M,
            "MAV_GCS_SYSID": EXECUTIVE_SYSTEM_ID, "RTL_ALT": round(rtl_alt_m * 100),
            "FS_GCS_TIMEOUT": gcs_timeout_s, "GRIP_ENABLE": 1, "BATT_CAPACITY": BATTERY_CAPACITY_MAH,
            "WPNAV_SPEED": autopilot_speed_cms(mission), "RTL_SPEED": autopilot_speed_cms(mission), **nav_params}


def autopilot_speed_cms(mission: Mission) -> int:
    """WPNAV_SPEED (and RTL_SPEED) for this mission, cm/s.

    They cap the autopilot's own flight (GUIDED position targets and its RTL): at the mission's
    speed limit the wind's push and the controller's overshoot carry the vehicle over it (1.07 to
    1.15 m/s were measured against a 1 m/s limit in a 1 m/s wind). So the cap is
    ``AUTOPILOT_SPEED_SHARE`` of the limit, and never under the mission's own speed plus a
    little, which the vehicle needs to catch up with its setpoints.
    """
    limit_mps = mission.safety.max_speed_mps
    speed_mps = min(limit_mps, max(AUTOPILOT_SPEED_SHARE * limit_mps, mission.vehicle.speed_mps + 0.1))
    return round(speed_mps * 100)


def dry_run(mission: Mission, log_dir: Path, *, connect: str | None = None, speedup: float = 10.0,
            seed: int = 0, intrinsics: CameraIntrinsics | None = None, progress=None,
            sitl_faults=None, sitl_params_override: dict[str, float] | None = None,
            max_duration_s: float = 1800.0, faults=None) -> dict:
    """Fly ``mission`` in its world; returns the summary (also in ``log_dir/summary.json``).

    ``sitl_faults`` (a callable taking the built-in SITL) sets fault injection before the flight.
    ``faults`` (a :class:`sim.faults_config.FaultPlan`) injects faults into the world, the camera
    and the built-in SITL.
    """
    from sim.render import Renderer
    from sim.world import load_world

    if mission.world_path is None:
        raise InputError("a dry run needs a world: add 'world: worlds/NAME.yaml'", file=mission.path, field="world")
    world = load_world(mission.world_path)
    if faults is not None:
        world = faults.apply_to_world(world)
    intrinsics = intrinsics or CameraIntrinsics.d455(320, 240)
    renderer = Renderer(world, intrinsics=intrinsics, seed=seed)

    def capture(pose, t_s: float) -> Capture:
        frame = renderer.render(pose, t_s)
        return Capture(frame.rgb, frame.depth_m, frame.people)

    camera_faults = faults.camera() if faults is not None else None
    oracle_noise = faults.oracle_noise() if faults is not None else None

    def people_ned(t_s: float) -> dict[str, np.ndarray]:
        return {person.name: world.person_position_ned(person, t_s) for person in world.people}

    if connect is not None:
        # An external autopilot's own truth is not visible here: the flight is scored at the
        # position it reports (what the executive posts each tick), against the world's truth.
        from sim.clearance import WorldClearance
        camera = capture if camera_faults is None else camera_faults.wrap(capture)
        truth = GroundTruth(_reported_position_ned, people_ned, obstacle_clearance=WorldClearance(world).obstacle,
                            source=REPORTED_SOURCE, body_radius_m=mission.vehicle.radius_m)
        return fly(mission, connect, camera, intrinsics, log_dir, seed=seed, ground_truth=truth,
                   progress=progress, max_duration_s=max_duration_s, oracle_noise=oracle_noise)

    from common.signing import load_signing_key
    from sim.clearance import WorldClearance
    from sim.camera_faults import CameraFaults
    from sim.faults_config import estimate_error_ned
    from sim.sitl import SitlAutopilot, SitlConfig
    from sim.sitl.lockstep import Lockstep

    params = sitl_params(mission, world.arena.ceiling_m)
    params.update(faults.sitl_params() if faults is not None else {})
    params.update(sitl_params_override or {})
    home_n, home_e, home_d = (float(v) for v in world.home_ned)
    config = SitlConfig(ekf_ready_s=EKF_READY_S, home_ned=(home_n, home_e, home_d),
                        params=params, seed=seed, world=world, body_radius_m=mission.vehicle.radius_m)
    key_file = mission.vehicle.signing_key_file
    lockstep = Lockstep(hold_at_s=LOCKSTEP_START_S, speedup=speedup)
    sitl = SitlAutopilot(listen="tcpin:127.0.0.1:0", speedup=speedup, config=config,
                         faults=faults.sitl_faults() if faults is not None else None,
                         signing_key=load_signing_key(key_file) if key_file else None, lockstep=lockstep)
    if sitl_faults is not None:
        sitl_faults(sitl)
    sitl.start()
    try:
        clearance = WorldClearance(world)
        truth = GroundTruth(lambda: np.asarray(sitl.state.position_ned, dtype=float), people_ned,
                            obstacle_clearance=clearance.obstacle, contact=lambda: sitl.state.contact)
        # The camera sees from where the vehicle really is, whatever its estimate says, faults or
        # none: an EKF that fuses the executive's fixes moves its estimate off the truth by their
        # errors, and a frame drawn at the estimate shows the world moved with it, which the next
        # fix measures again (a dry run with no faults at all corrected 3.4 m and hit a wall).
        camera = (camera_faults or CameraFaults()).wrap(capture, lambda: estimate_error_ned(sitl))
        # The link's ack timeout runs on the wall clock: scaled down with the speed-up (to a floor
        # a loaded host still meets), a lost ack costs the simulated flight seconds, not minutes.
        return fly(mission, sitl.connect_url, camera, intrinsics, log_dir, seed=seed, ground_truth=truth,
                   progress=progress, max_duration_s=max_duration_s, oracle_noise=oracle_noise,
                   ack_timeout_s=max(MIN_ACK_TIMEOUT_S, 1.0 / speedup), lockstep=lockstep)
    finally:
        lockstep.release()
        sitl.stop()
        lockstep.close()
