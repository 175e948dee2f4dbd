"""Which detected person is the goal, and where that goal is in the world.

A box whose depth shows nothing above the floor is dropped: no one, standing or lying, leaves
bare floor in their box (a detector's false box on the floor is common, and a run of them in
front of the camera would otherwise confirm one another into a person).

For each person box the goal pixel is the box centre. Its position comes from the depth image
(the median of the valid depths over the box's central region, robust to background pixels
and holes) or, where depth is missing, from where the ray through the box's bottom centre (the
feet) meets the floor. Either way the result is the point on the person's vertical axis at the
height the box centre is seen at: the camera sees the person's front surface, so the point is
pushed ``body_depth_m`` further along the horizontal viewing direction.

The person for the current step is chosen by continuity with the current track first, then by
the role's expected place (a named site), with the detector's confidence breaking near ties.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from perception.camera import CameraIntrinsics, CameraPose, pixel_to_world, ray_floor_intersection
from perception.detectors.base import Detection

GoalMethod = Literal["depth", "floor"]
# A lying body: inside its box, nine points in ten of what stands off the floor are lower than this.
LYING_TOP_M = 0.55
LYING_FLOOR_M = 0.05        # nearer the floor than this is the floor (and its noise)
LYING_SAMPLES = 24          # points along the box's shorter side
LYING_MIN_POINTS = 12
# A box's central region shows a person when this share of its points stands this high off the
# floor (a lying body is 0.2-0.3 m thick; floor noise stays under a few centimetres).
OFF_FLOOR_M = 0.1
OFF_FLOOR_FRACTION = 0.2
SelectedBy = Literal["preferred", "track", "site", "confidence"]


@dataclass(frozen=True)
class GoalConfig:
    """How goals are measured and chosen.

    depth_region_fraction: the central part of the box (this fraction of its width and height)
        whose depths are read.
    min_valid_depth_fraction: below this share of valid depths in that region, depth is missing.
    depth_range_m: depths outside (min, max) are not valid (sensor noise, sky, saturation).
    body_depth_m: from the surface the camera sees to the person's vertical axis (about half
        a chest's depth; the simulated people's torso is 0.11 m, a leg 0.07 m).
    floor_down_m: the floor plane's down coordinate, for the no-depth fallback.
    track_gate_m: a person this close (horizontally) to the current track is the same person.
    site_radius_m: a person this close to the role's expected place may be the one sought.
    confidence_weight: how much low confidence costs, against distance in gate or radius units.
    exclude_m: a person this close to someone known as another role is that someone.
    """

    depth_region_fraction: float = 0.3
    min_valid_depth_fraction: float = 0.25
    depth_range_m: tuple[float, float] = (0.1, 20.0)
    body_depth_m: float = 0.10
    floor_down_m: float = 0.0
    track_gate_m: float = 1.5
    site_radius_m: float = 4.0
    confidence_weight: float = 0.5
    exclude_m: float = 0.5


@dataclass(frozen=True)
class GoalEstimate:
    """One person's goal: where in the world (NED), where in the image, and how it was measured."""

    goal_ned: np.ndarray
    goal_px: np.ndarray
    detection: Detection
    depth_m: float | None
    method: GoalMethod
    selected_by: SelectedBy | None = None

    @property
    def goal_ne(self) -> np.ndarray:
        return self.goal_ned[:2].copy()


def _central_region(detection: Detection, shape: tuple[int, ...], config: GoalConfig) -> tuple[int, int, int, int]:
    """The pixel bounds (u0, u1, v0, v1) of the box's central ``depth_region_fraction``."""
    x1, y1, x2, y2 = detection.box_xyxy_px
    (cu, cv), (w, h) = detection.centre_px, detection.size_px
    half_w = max(w * config.depth_region_fraction / 2, 0.5)
    half_h = max(h * config.depth_region_fraction / 2, 0.5)
    height, width = shape
    u0, u1 = int(np.floor(max(cu - half_w, x1, 0))), int(np.ceil(min(cu + half_w, x2, width)))
    v0, v1 = int(np.floor(max(cv - half_h, y1, 0))), int(np.ceil(min(cv + half_h, y2, height)))
    return u0, u1, v0, v1


def box_depth_m(detection: Detection, depth_m: np.ndarray, config: GoalConfig = GoalConfig()) -> float | None:
    """The median valid depth over the central region of the box, or None where too few are valid."""
    u0, u1, v0, v1 = _central_region(detection, depth_m.shape, config)
    region = depth_m[v0:v1, u0:u1]
    if region.size == 0:
        return None
    lo, hi = config.depth_range_m
    with np.errstate(invalid="ignore"):
        valid = region[np.isfinite(region) & (region > lo) & (region < hi)]
    if valid.size == 0 or valid.size < config.min_valid_depth_fraction * region.size:
        return None
    return float(np.median(valid))


def estimate_goal(detection: Detection, depth_m: np.ndarray | None, intrinsics: CameraIntrinsics,
                  pose: CameraPose, config: GoalConfig = GoalConfig()) -> GoalEstimate | None:
    """The goal for one detection; None where neither depth nor the floor can place it."""
    goal_px = detection.centre_px
    if depth_m is not None:
        if depth_m.shape != (intrinsics.height, intrinsics.width):
            raise ValueError(f"depth image is {depth_m.shape[1]}×{depth_m.shape[0]}, "
                             f"the camera {intrinsics.width}×{intrinsics.height}")
        if not stands_off_floor(detection, depth_m, intrinsics, pose, config):
            return None     # nothing there but floor: a false box, not a person
        depth = box_depth_m(detection, depth_m, config)
        if depth is not None:
            surface_ned = pixel_to_world(goal_px[None, :], depth, intrinsics, pose)[0]
            lying_ned = lying_body_centre_ned(detection, depth_m, intrinsics, pose, config)
            goal_ned = lying_ned if lying_ned is not None else _behind_surface(surface_ned, pose, config.body_depth_m)
            return GoalEstimate(goal_ned, goal_px, detection, depth, "depth")
    surface_ned = _surface_from_feet(detection, intrinsics, pose, config.floor_down_m)
    if surface_ned is None:
        return None
    return GoalEstimate(_behind_surface(surface_ned, pose, config.body_depth_m), goal_px, detection, None,
                        "floor")


def select_target(detections: Sequence[Detection], depth_m: np.ndarray | None, intrinsics: CameraIntrinsics,
                  pose: CameraPose, *, expected_ned: np.ndarray | None = None,
                  track_ne: np.ndarray | None = None, config: GoalConfig = GoalConfig(),
                  prefer_ne: np.ndarray | None = None,
                  exclude_ne: Sequence[np.ndarray] = ()) -> GoalEstimate | None:
    """The goal for the person this step is after, or None where no detection qualifies.

    ``track_ne`` is the tracker's current (predicted) goal, None when there is no live track;
    ``expected_ned`` is where the role is expected (its site), None when anywhere will do;
    ``prefer_ne``, someone the step has asked for by place (the person nearest the site, seen
    earlier). Someone within ``track_gate_m`` of ``prefer_ne`` wins; then a person within
    ``track_gate_m`` of the track; failing that, one within ``site_radius_m`` of the expected
    place; with no reference, the most confident. With a reference but nobody near it the
    answer is None: a stranger is not the goal. Nobody within ``exclude_m`` of ``exclude_ne``
    (people known to be someone else: the doctor is not the victim) is a candidate; that is less
    than two people standing side by side are apart, so the victim the doctor kneels beside is.
    """
    estimates = [e for e in (estimate_goal(d, depth_m, intrinsics, pose, config) for d in detections)
                 if e is not None and not _near_any(e.goal_ne, exclude_ne, config.exclude_m)]
    references: list[tuple[SelectedBy, np.ndarray | None, float]] = []
    if prefer_ne is not None:
        references.append(("preferred", np.asarray(prefer_ne, dtype=float)[:2], config.track_gate_m))
    if track_ne is not None:
        references.append(("track", np.asarray(track_ne, dtype=float)[:2], config.track_gate_m))
    if expected_ned is not None:
        references.append(("site", np.asarray(expected_ned, dtype=float)[:2], config.site_radius_m))
    if not references:
        references.append(("confidence", None, 1.0))

    for selected_by, reference_ne, radius_m in references:
        scored = []
        for estimate in estimates:
            distance = 0.0 if reference_ne is None else float(np.linalg.norm(estimate.goal_ne - reference_ne))
            if distance <= radius_m:
                cost = distance / radius_m + config.confidence_weight * (1.0 - estimate.detection.confidence)
                scored.append((cost, estimate))
        if scored:
            best = min(scored, key=lambda pair: pair[0])[1]
            return GoalEstimate(best.goal_ned, best.goal_px, best.detection, best.depth_m, best.method,
                                selected_by)
    return None


def _near_any(goal_ne: np.ndarray, points_ne: Sequence[np.ndarray], radius_m: float) -> bool:
    return any(float(np.linalg.norm(goal_ne - np.asarray(point, dtype=float)[:2])) <= radius_m for point in points_ne)


def stands_off_floor(detection: Detection, depth_m: np.ndarray, intrinsics: CameraIntrinsics,
                     pose: CameraPose, config: GoalConfig = GoalConfig()) -> bool:
    """Whether the depths over the box's central region show something above the floor (False:
    a box on bare floor, which no one, standing or lying, fills). Too few valid depths: True."""
    u0, u1, v0, v1 = _central_region(detection, depth_m.shape, config)
    vv, uu = np.mgrid[v0:v1, u0:u1]
    depth = depth_m[vv, uu].astype(float)
    lo, hi = config.depth_range_m
    valid = np.isfinite(depth) & (depth > lo) & (depth < hi)
    if not valid.any() or valid.sum() < config.min_valid_depth_fraction * valid.size:
        return True
    points_ned = pixel_to_world(np.column_stack([uu[valid] + 0.5, vv[valid] + 0.5]), depth[valid], intrinsics, pose)
    above = config.floor_down_m - points_ned[:, 2] > OFF_FLOOR_M
    return float(np.mean(above)) >= OFF_FLOOR_FRACTION


def _box_points_ned(detection: Detection, depth_m: np.ndarray, intrinsics: CameraIntrinsics,
                    pose: CameraPose, config: GoalConfig) -> np.ndarray | None:
    """World points of the valid depths on a grid over the box (``LYING_SAMPLES`` along its
    shorter side), or None where fewer than ``LYING_MIN_POINTS`` are valid."""
    x1, y1, x2, y2 = (float(v) for v in detection.box_xyxy_px)
    height, width = depth_m.shape
    u0, u1 = int(max(np.floor(x1), 0)), int(min(np.ceil(x2), width))
    v0, v1 = int(max(np.floor(y1), 0)), int(min(np.ceil(y2), height))
    step = max(1, int(min(u1 - u0, v1 - v0) // LYING_SAMPLES))
    vv, uu = np.mgrid[v0:v1:step, u0:u1:step]
    depth = depth_m[vv, uu].astype(float)
    lo, hi = config.depth_range_m
    valid = np.isfinite(depth) & (depth > lo) & (depth < hi)
    if valid.sum() < LYING_MIN_POINTS:
        return None
    return pixel_to_world(np.column_stack([uu[valid] + 0.5, vv[valid] + 0.5]), depth[valid], intrinsics, pose)


def lying_body_centre_ned(detection: Detection, depth_m: np.ndarray, intrinsics: CameraIntrinsics,
                          pose: CameraPose, config: GoalConfig = GoalConfig()) -> np.ndarray | None:
    """Where a body lying on the floor is centred, or None for one that is not lying.

    The box centre's depth lands on the part of a lying body nearest the middle of the image,
    which perspective pulls towards the camera: seen along its length from two metres, a third
    of a metre short of the hips. So where the depth inside the box shows a body no higher than
    ``LYING_TOP_M`` over the floor, the goal is the middle of the floor extent those points cover.
    """
    points_ned = _box_points_ned(detection, depth_m, intrinsics, pose, config)
    if points_ned is None:
        return None
    height_m = config.floor_down_m - points_ned[:, 2]
    body = points_ned[height_m > LYING_FLOOR_M]
    if len(body) < LYING_MIN_POINTS or np.percentile(config.floor_down_m - body[:, 2], 90) > LYING_TOP_M:
        return None
    low, high = np.percentile(body[:, :2], 5, axis=0), np.percentile(body[:, :2], 95, axis=0)
    centre_ne = (low + high) / 2.0
    return np.array([centre_ne[0], centre_ne[1], config.floor_down_m - float(np.median(config.floor_down_m - body[:, 2]))])


def _surface_from_feet(detection: Detection, intrinsics: CameraIntrinsics, pose: CameraPose,
                       floor_down_m: float) -> np.ndarray | None:
    """The centre ray's point at the feet's horizontal range: the front surface at box-centre height."""
    _, _, _, v_bottom = detection.box_xyxy_px
    if v_bottom >= intrinsics.height - 1.0:
        return None  # the box reaches the frame's bottom edge: the feet may be out of view
    feet_ned = ray_floor_intersection(detection.bottom_centre_px[None, :], intrinsics, pose, floor_down_m)[0]
    if not np.isfinite(feet_ned).all():
        return None
    camera_ned = np.asarray(pose.position_ned, dtype=float)
    range_m = float(np.linalg.norm(feet_ned[:2] - camera_ned[:2]))
    centre_ray_ned = intrinsics.rays_cam(detection.centre_px[None, :])[0] @ pose.world_from_camera.T
    horizontal = float(np.linalg.norm(centre_ray_ned[:2]))
    if horizontal < 1e-6:
        return None  # looking straight down the centre ray: no horizontal range to match
    return camera_ned + centre_ray_ned * (range_m / horizontal)


def _behind_surface(surface_ned: np.ndarray, pose: CameraPose, body_depth_m: float) -> np.ndarray:
    """``surface_ned`` moved ``body_depth_m`` away from the camera, horizontally."""
    away_ne = surface_ned[:2] - np.asarray(pose.position_ned, dtype=float)[:2]
    norm = float(np.linalg.norm(away_ne))
    if norm < 1e-6:
        return surface_ned.copy()
    goal_ned = surface_ned.copy()
    goal_ned[:2] += away_ne / norm * body_depth_m
    return goal_ned
