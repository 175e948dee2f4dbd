"""Wiring one flight: the vehicle link, the path streamer, the camera, the detector, the planner
and the executive, and taking them down again whatever happens."""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from mission.context import MissionContext
from mission.executive import Executive
from mission.ground_truth import GroundTruth
from mission.perception_loop import CaptureFn, PerceptionLoop
from mission.navigation.navigator import Navigator
from mission.planning import ApproachPlanner
from mission.relocalise import Relocaliser
from mission.schema import Mission
from mission.statuslog import TLOG
from perception.camera import CameraIntrinsics
from perception.obstacle_map import ObstacleMap

log = logging.getLogger(__name__)

CONNECT_TIMEOUT_S = 30.0
UNFENCED_MAP_M = 40.0     # an unfenced flight maps this far round its start (0.1 m cells: 640,000 of them)
POSITION_TIMEOUT_S = 60.0


def map_bounds_ne(mission: Mission, start_ned) -> tuple[float, float, float, float]:
    """The obstacle map's (north_min, north_max, east_min, east_max): the geofence and a metre
    round it, or without one ``UNFENCED_MAP_M`` round where the vehicle starts."""
    fence = mission.safety.geofence
    if fence is not None:
        return fence.north_min_m - 1.0, fence.north_max_m + 1.0, fence.east_min_m - 1.0, fence.east_max_m + 1.0
    north, east = float(start_ned[0]), float(start_ned[1])
    return north - UNFENCED_MAP_M, north + UNFENCED_MAP_M, east - UNFENCED_MAP_M, east + UNFENCED_MAP_M


def make_detector(mission: Mission, seed: int, oracle_noise: Any = None) -> Any:
    """The mission's detector; ``oracle_noise`` (an ``OracleNoise``) replaces the oracle's default noise."""
    from perception.detectors.oracle import OracleDetector, OracleNoise
    if mission.perception.detector == "oracle":
        return OracleDetector(noise=oracle_noise or OracleNoise(), seed=seed)
    from perception.detectors.yolo_onnx import YoloOnnxDetector
    return YoloOnnxDetector(mission.perception.weights) if mission.perception.weights else YoloOnnxDetector()


def fly(mission: Mission, url: str, capture: CaptureFn, intrinsics: CameraIntrinsics, log_dir: Path, *,
        seed: int = 0, ground_truth: GroundTruth | None = None, progress=None,
        max_duration_s: float = 1800.0, oracle_noise: Any = None, ack_timeout_s: float = 1.0,
        lockstep: Any = None) -> dict:
    """Connect to the vehicle at ``url`` and fly the mission; returns the flight summary.

    ``lockstep`` (a :class:`sim.sitl.lockstep.Lockstep` shared with a built-in SITL in this
    process) puts the link, the path streamer and the executive on the simulated clock; a real
    vehicle or an external SITL flies without one, on the wall clock.

    Raises :class:`flight.errors.LinkError` when the link cannot be opened or the vehicle never
    reports a position estimate.
    """
    from common.signing import load_signing_key
    from flight.link import VehicleLink
    from flight.setpoints import PathStreamer

    log_dir.mkdir(parents=True, exist_ok=True)
    key_file = mission.vehicle.signing_key_file
    link = VehicleLink(url, tlog_path=log_dir / TLOG, link_timeout_s=mission.safety.link_timeout_s,
                       signing_key=load_signing_key(key_file) if key_file else None, ack_timeout_s=ack_timeout_s,
                       clock=lockstep.time_s if lockstep is not None else None)
    if lockstep is not None:
        lockstep.follow(lambda: link.packets_received)
    link.connect(timeout_s=CONNECT_TIMEOUT_S)
    ctx = MissionContext(mission)
    perception = None
    try:
        link.wait_position_estimate(timeout_s=POSITION_TIMEOUT_S)
        ctx.link = link
        # in lockstep the executive sends each setpoint in its tick, at a known simulated time
        ctx.streamer = PathStreamer(link, threaded=lockstep is None)
        ctx.planner = ApproachPlanner(mission.planner.kind, intrinsics, sampling_steps=mission.planner.sampling_steps)
        ctx.obstacle_map = ObstacleMap(map_bounds_ne(mission, link.telemetry.position_ned), mission.vehicle.altitude_m)
        ctx.navigator = Navigator(ctx)
        perception = PerceptionLoop(capture, make_detector(mission, seed, oracle_noise), intrinsics,
                                    confidence_min=mission.perception.confidence_min,
                                    coast_s=mission.perception.coast_s,
                                    match_radius_m=mission.perception.match_radius_m,
                                    obstacle_map=ctx.obstacle_map, relocaliser=_relocaliser(mission, ctx.obstacle_map))
        executive = Executive(ctx, log_dir, perception=perception, ground_truth=ground_truth,
                              progress=progress, max_duration_s=max_duration_s, lockstep=lockstep)
        return executive.run()
    finally:
        if lockstep is not None:
            lockstep.release()
        ctx.stop_flying()
        if perception is not None:
            perception.close()
        ctx.workers.shutdown(wait=False, cancel_futures=True)
        link.close()


def _relocaliser(mission: Mission, obstacle_map: ObstacleMap) -> Relocaliser | None:
    """Matching frames against the survey, for a vehicle whose estimate drifts (none if it does not)."""
    if mission.vehicle.estimate_drift_mps <= 0:
        return None
    return Relocaliser(obstacle_map.origin_ne, obstacle_map.config.resolution_m, obstacle_map.shape)
