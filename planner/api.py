"""The planner's one entry point: ``Planner.plan(rgb, start_px, goal_px, depth_m=None, view=None)``.

The image is resized to 64×64, the denoiser samples the mask [start, goal, trajectory] with the
start and goal inpainted, and the trajectory channel becomes an ordered pixel path, returned in
the input image's pixels. Given a depth image and the camera's view, the plan's floor projection
is checked against the obstacles the depth shows (person-sized things keep the stand-off, see
``planner.depth_astar``); a plan that would collide is replaced by A* on that floor
(``source='astar'``).

Nothing here imports torch: the ONNX back end runs on OpenCV's dnn module and the samplers are
numpy. ``backend='torch'`` loads the torch side only when asked for.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from common.errors import InputError
from planner.denoisers import OnnxDenoiser
from planner.depth_astar import CameraView, DepthFloor
from planner.masks import MASK_SIZE_PX, condition_tensor, from_diffusion, gaussian_blob, resize_rgb, to_diffusion
from planner.path_from_mask import path_from_mask
from planner.project import collides, pixels_to_floor_ned
from planner.sampling import Denoiser, ddim_sample, ddpm_sample
from planner.schedule import NoiseSchedule
from planner.weights import DEFAULT_WEIGHTS_PT, read_description

DEFAULT_DDIM_STEPS = 2  # on the test split, 2 steps beat 4 and 8 on mask MSE and IoU, at half the time
VEHICLE_CLEARANCE_M = 0.3
FALLBACK_RESOLUTION_M = 0.1


@dataclass(frozen=True)
class Plan:
    path_px: np.ndarray  # N×2 (u, v) in the input image's pixels, start first
    duration_s: float  # wall time of the whole plan() call
    source: str  # 'diffusion' or 'astar'
    collision_free: bool | None = None  # None: not checked (no depth or view given)
    mask: np.ndarray | None = None  # the sampled 3×64×64 mask in [0, 1]


class Planner:
    """Image-conditioned diffusion planner with an A* fallback.

    ``steps`` = None samples with DDPM over all training steps (the paper's sampler); an integer
    samples with DDIM over that many steps.
    """

    def __init__(self, denoiser: Denoiser, num_train_steps: int, *, steps: int | None = DEFAULT_DDIM_STEPS,
                 seed: int = 0, clearance_m: float = VEHICLE_CLEARANCE_M) -> None:
        self.denoiser = denoiser
        self.schedule = NoiseSchedule.squared_cosine(num_train_steps)
        self.steps = steps
        self.clearance_m = clearance_m
        self.generator = np.random.default_rng(seed)

    @classmethod
    def from_weights(cls, backend: str = "onnx", weights_pt: Path = DEFAULT_WEIGHTS_PT, **kwargs) -> "Planner":
        """Weights written by training (``.pt`` with its ``.onnx`` beside it) on ``backend``:
        'onnx' (OpenCV dnn, the runtime path) or 'torch'."""
        weights_pt = Path(weights_pt)
        if backend == "onnx":
            description = read_description(weights_pt)
            num_steps = int(description["num_steps"])
            denoiser: Denoiser = OnnxDenoiser(weights_pt.with_suffix(".onnx"),
                                              int(description["config"]["step_features"]), num_steps)
        else:
            try:
                from planner.torch_backend import TorchDenoiser, load_unet  # torch only on request
            except ModuleNotFoundError as error:
                if error.name != "torch":
                    raise
                raise InputError("the torch back end needs torch: pip install -e '.[train]'",
                                 field="backend") from None
            model, num_steps = load_unet(weights_pt)
            denoiser = TorchDenoiser(model, num_steps)
        return cls(denoiser, num_steps, **kwargs)

    def sample_masks(self, condition: np.ndarray, start_64: np.ndarray, goal_64: np.ndarray) -> np.ndarray:
        """Sampled masks (B×3×64×64 in [0, 1]) for conditions (B×5×64×64) and endpoints (B×2)."""
        empty = np.zeros((MASK_SIZE_PX, MASK_SIZE_PX), dtype=np.float32)  # not known, never read
        known_x0 = to_diffusion(np.stack([np.stack([gaussian_blob(s), gaussian_blob(g), empty])
                                          for s, g in zip(start_64, goal_64)]))
        condition = np.asarray(condition, dtype=np.float32)
        if self.steps is None:
            x0 = ddpm_sample(self.denoiser, self.schedule, condition, known_x0, self.generator)
        else:
            x0 = ddim_sample(self.denoiser, self.schedule, condition, known_x0, self.steps, self.generator)
        return from_diffusion(x0)

    def plan(self, rgb: np.ndarray, start_px: np.ndarray, goal_px: np.ndarray,
             depth_m: np.ndarray | None = None, view: CameraView | None = None) -> Plan:
        """A path from ``start_px`` to ``goal_px`` (pixels of ``rgb``, any size).

        ``depth_m`` (any size) and ``view`` (intrinsics at ``rgb``'s size, the camera pose) turn
        on the collision check and the A* fallback.
        """
        began = time.perf_counter()
        height, width = rgb.shape[:2]
        to_64 = np.array([MASK_SIZE_PX / width, MASK_SIZE_PX / height])
        start_px, goal_px = np.asarray(start_px, dtype=float), np.asarray(goal_px, dtype=float)
        start_64, goal_64 = start_px * to_64, goal_px * to_64
        condition = condition_tensor(resize_rgb(rgb), start_64, goal_64)[None]
        mask = self.sample_masks(condition, start_64[None], goal_64[None])[0]
        path_px = path_from_mask(mask[2], start_64, goal_64) / to_64
        if depth_m is None or view is None:
            return Plan(path_px, time.perf_counter() - began, "diffusion", None, mask)
        ends_ned = pixels_to_floor_ned(np.stack([start_px, goal_px]), view.intrinsics, view.pose, depth_m)
        if not np.isfinite(ends_ned).all():
            return Plan(path_px, time.perf_counter() - began, "diffusion", None, mask)
        floor = DepthFloor(depth_m, view, ends_ned[0, :2], ends_ned[1, :2], self.clearance_m, FALLBACK_RESOLUTION_M)
        path_ned = pixels_to_floor_ned(path_px, view.intrinsics, view.pose, depth_m)
        # The plan stands when it keeps the stand-off from everything person-sized in view; else
        # A* replans, inside the view first, on the strictest grid that still joins start and goal.
        if not collides(path_ned[:, :2], floor.grids[0]):
            return Plan(path_px, time.perf_counter() - began, "diffusion", True, mask)
        astar_px = floor.replan_px()
        if astar_px is None:
            return Plan(path_px, time.perf_counter() - began, "diffusion", False, mask)
        return Plan(astar_px, time.perf_counter() - began, "astar", True, mask)
