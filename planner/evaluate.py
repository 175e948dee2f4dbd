"""Planner metrics on the test split, for the diffusion samplers and three baselines.

Per method: mask MSE / RMSE over the three channels (in [0, 1] mask units, as the paper),
trajectory IoU at 0.5, start/goal error (px, the brightest pixel of each endpoint channel against
the true endpoint), success (the path is connected through the predicted trajectory and its
floor projection stays out of the inflated obstacles), the floor length over A*'s, and the time
per plan at batch 1.

"Connected" (ours): along the extracted path, no more than ``MAX_GAP_PX`` consecutive pixels
fall where the predicted trajectory is below 0.3 — the mask itself joins start and goal, not
only the shortest-path step that reads it.
"""
from __future__ import annotations

import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from planner.api import DEFAULT_DDIM_STEPS, Planner
from planner.grid_path import path_length
from planner.dataset import camera_pose_of, load_split, occupancy_grid_of, planner_intrinsics
from planner.depth_astar import CameraView, astar_on_depth_px
from planner.masks import mask_x0
from planner.project import collides, pixels_to_floor_ned
from planner.weights import DEFAULT_WEIGHTS_PT

MAX_GAP_PX = 3
GAP_PROBABILITY = 0.3
IOU_THRESHOLD = 0.5
WARM_UP_PLANS = 3


@dataclass
class MethodResult:
    """Per-sample outcomes of one method."""

    masks: list[np.ndarray]
    paths_px: list[np.ndarray | None]
    seconds: list[float]
    connected: list[bool]


def iou(pred: np.ndarray, target: np.ndarray, threshold: float = IOU_THRESHOLD) -> float:
    a, b = pred > threshold, target > threshold
    union = np.logical_or(a, b).sum()
    return 1.0 if union == 0 else float(np.logical_and(a, b).sum() / union)


def connected_along(probability: np.ndarray, path_px: np.ndarray) -> bool:
    """True when no more than MAX_GAP_PX consecutive path pixels lie off the predicted trajectory."""
    cols = np.clip(path_px[:, 0].astype(int), 0, probability.shape[1] - 1)
    rows = np.clip(path_px[:, 1].astype(int), 0, probability.shape[0] - 1)
    gap = longest = 0
    for off in probability[rows, cols] < GAP_PROBABILITY:
        gap = gap + 1 if off else 0
        longest = max(longest, gap)
    return longest <= MAX_GAP_PX


def endpoint_error_px(channel: np.ndarray, true_px: np.ndarray) -> float:
    row, col = np.unravel_index(int(channel.argmax()), channel.shape)
    return float(np.hypot(col + 0.5 - true_px[0], row + 0.5 - true_px[1]))


def _mean_where(values: list, flags: list[bool], wanted: bool) -> float | None:
    chosen = [v for v, f in zip(values, flags) if f == wanted]
    return float(np.mean(chosen)) if chosen else None


def summarise(result: MethodResult, samples: dict[str, np.ndarray], indices: list[int]) -> dict:
    """The metrics of one method over samples ``indices``."""
    intrinsics = planner_intrinsics()
    mse, ious, start_err, goal_err, success, ratios = [], [], [], [], [], []
    for k, i in enumerate(indices):
        target = samples["mask"][i].astype(np.float32)
        mask = result.masks[k]
        mse.append(float(((mask - target) ** 2).mean()))
        ious.append(iou(mask[2], target[2]))
        start_err.append(endpoint_error_px(mask[0], samples["start_px"][i]))
        goal_err.append(endpoint_error_px(mask[1], samples["goal_px"][i]))
        path_px = result.paths_px[k]
        if path_px is None:
            success.append(False)
            continue
        floor_ne = pixels_to_floor_ned(path_px, intrinsics, camera_pose_of(samples, i))[:, :2]
        ok = result.connected[k] and not collides(floor_ne, occupancy_grid_of(samples, i))
        success.append(ok)
        if ok:
            ratios.append(path_length(floor_ne) / float(samples["astar_length_m"][i]))
    straight = [bool(samples["path_len"][i] == 2) for i in indices]
    seconds = np.array(result.seconds) if result.seconds else np.array([np.nan])
    return {
        "samples": len(indices),
        "mask_mse": float(np.mean(mse)), "mask_rmse": float(np.sqrt(np.mean(mse))),
        "trajectory_iou": float(np.mean(ious)),
        "start_error_px": float(np.mean(start_err)), "goal_error_px": float(np.mean(goal_err)),
        "success_rate": float(np.mean(success)),
        # Views whose ground truth is one straight segment, and those where it bends round something.
        "success_rate_straight": _mean_where(success, straight, True),
        "success_rate_detour": _mean_where(success, straight, False),
        "trajectory_iou_detour": _mean_where(ious, straight, False),
        "length_ratio_mean": float(np.mean(ratios)) if ratios else None,
        "length_ratio_median": float(np.median(ratios)) if ratios else None,
        "latency_ms_mean": float(np.nanmean(seconds) * 1e3) if result.seconds else None,
        "latency_ms_p95": float(np.nanpercentile(seconds, 95) * 1e3) if result.seconds else None,
    }


def run_planner(planner: Planner, samples: dict[str, np.ndarray], indices: list[int],
                timed: bool, with_fallback: bool = False) -> MethodResult:
    """Plans for each sample at batch 1 through ``Planner.plan`` (the runtime path).

    ``with_fallback`` gives the planner the depth image and the camera, so a plan that the depth
    shows colliding is replaced by A* on that depth (a fallback plan counts as connected).
    """
    intrinsics = planner_intrinsics()

    def plan(i: int):
        extra = ((samples["depth_m"][i], CameraView(intrinsics, camera_pose_of(samples, i)))
                 if with_fallback else (None, None))
        return planner.plan(samples["rgb"][i], samples["start_px"][i], samples["goal_px"][i], *extra)

    result = MethodResult([], [], [], [])
    if timed and indices:  # the first calls pay for allocation and kernel selection
        for _ in range(WARM_UP_PLANS):
            plan(indices[0])
    for i in indices:
        began = time.perf_counter()
        made = plan(i)
        if timed:
            result.seconds.append(time.perf_counter() - began)
        result.masks.append(made.mask)
        result.paths_px.append(made.path_px)
        result.connected.append(made.source == "astar" or connected_along(made.mask[2], made.path_px))
    return result


def run_drawn(samples: dict[str, np.ndarray], indices: list[int],
              plan_px: Callable[[int], np.ndarray | None], timed: bool) -> MethodResult:
    """A baseline that produces a pixel path; its mask is that path drawn as the targets are."""
    result = MethodResult([], [], [], [])
    for i in indices:
        began = time.perf_counter()
        path = plan_px(i)
        if timed:
            result.seconds.append(time.perf_counter() - began)
        start, goal = samples["start_px"][i], samples["goal_px"][i]
        mask = mask_x0(start, goal, path if path is not None else np.zeros((0, 2)))
        if path is None:
            mask[2] = 0.0
        result.masks.append(mask)
        result.paths_px.append(path)
        result.connected.append(path is not None)
    return result


def evaluate(data_dir: Path, weights_pt: Path = DEFAULT_WEIGHTS_PT, ddim_steps: tuple[int, ...] = (4,),
             ddpm_subset: int = 50, limit: int | None = None, threads: int = 2, seed: int = 0,
             progress: Callable[[str], None] = lambda _: None, split: str = "test") -> dict:
    """All metrics as a JSON-ready dict; the default sampler (DDIM-2) if asked for, else the first of
    ``ddim_steps``, also runs with the fallback and is compared with DDPM. ``split`` 'val' checks
    on the validation views that a change did not only fit the test split."""
    cv2.setNumThreads(threads)  # the ONNX network runs on OpenCV dnn's thread pool
    load_before = os.getloadavg()  # the times below are only as good as the machine was quiet
    samples = load_split(Path(data_dir), split, limit)
    indices = list(range(len(samples["start_px"])))
    intrinsics = planner_intrinsics()
    methods: dict[str, dict] = {}

    for steps in ddim_steps:
        progress(f"diffusion, DDIM {steps} steps (ONNX on OpenCV dnn)")
        planner = Planner.from_weights("onnx", weights_pt, steps=steps, seed=seed)
        methods[f"diffusion_ddim{steps}"] = summarise(run_planner(planner, samples, indices, True), samples, indices)
    # The runtime's own sampler, when it is among those asked for, is the one run with the
    # fallback and compared with DDPM: that is the configuration the executive flies.
    runtime_steps = DEFAULT_DDIM_STEPS if DEFAULT_DDIM_STEPS in ddim_steps else ddim_steps[0]
    fast = Planner.from_weights("onnx", weights_pt, steps=runtime_steps, seed=seed)
    progress(f"diffusion, DDIM {runtime_steps} steps, A* fallback on the depth image")
    methods[f"diffusion_ddim{runtime_steps}_with_fallback"] = summarise(
        run_planner(fast, samples, indices, True, with_fallback=True), samples, indices)

    subset = indices[:ddpm_subset]
    progress(f"diffusion, DDPM all steps, first {len(subset)} samples (ONNX on OpenCV dnn)")
    slow = Planner.from_weights("onnx", weights_pt, steps=None, seed=seed)
    methods[f"diffusion_ddpm{slow.schedule.num_steps}"] = summarise(
        run_planner(slow, samples, subset, True), samples, subset)
    methods[f"diffusion_ddim{runtime_steps}_on_ddpm_subset"] = summarise(
        run_planner(fast, samples, subset, False), samples, subset)

    progress("baselines")
    zeros = MethodResult([np.zeros((3, 64, 64), np.float32) for _ in indices], [None] * len(indices), [],
                         [False] * len(indices))
    methods["all_zeros"] = summarise(zeros, samples, indices)
    methods["straight_line"] = summarise(run_drawn(
        samples, indices, lambda i: np.stack([samples["start_px"][i], samples["goal_px"][i]]), True),
        samples, indices)
    methods["astar_on_depth"] = summarise(run_drawn(
        samples, indices, lambda i: astar_on_depth_px(
            samples["depth_m"][i], CameraView(intrinsics, camera_pose_of(samples, i)),
            samples["start_px"][i], samples["goal_px"][i], 0.3, 0.1), True), samples, indices)
    return {"date": time.strftime("%Y-%m-%d"), "machine": f"{platform.machine()}, {threads} CPU threads",
            "load_average_before": [round(x, 2) for x in load_before],
            "load_average_after": [round(x, 2) for x in os.getloadavg()],
            "split": split, "samples_scored": len(indices), "ddim_steps": list(ddim_steps), "weights": str(weights_pt),
            "methods": methods}


def markdown_table(report: dict) -> str:
    """The report as a Markdown table (one row per method)."""
    header = ("| method | samples | mask MSE | mask RMSE | traj. IoU@0.5 | start err px | goal err px "
              "| success (straight / detour) | length / A* (mean) | ms per plan (mean, p95) |")
    lines = [header, "|" + "---|" * 10]
    for name, m in report["methods"].items():
        ratio = "—" if m["length_ratio_mean"] is None else f"{m['length_ratio_mean']:.3f}"
        latency = "—" if m["latency_ms_mean"] is None else f"{m['latency_ms_mean']:.1f}, {m['latency_ms_p95']:.1f}"
        lines.append(f"| {name} | {m['samples']} | {m['mask_mse']:.4f} | {m['mask_rmse']:.3f} "
                     f"| {m['trajectory_iou']:.3f} | {m['start_error_px']:.2f} | {m['goal_error_px']:.2f} "
                     f"| {100 * m['success_rate']:.1f} % ({_percent(m['success_rate_straight'])} / "
                     f"{_percent(m['success_rate_detour'])}) | {ratio} | {latency} |")
    return "\n".join(lines)


def _percent(value: float | None) -> str:
    return "—" if value is None else f"{100 * value:.0f} %"
