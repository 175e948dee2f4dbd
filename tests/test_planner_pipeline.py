"""The planner end to end on a tiny generated dataset: shards, training + resume, evaluate, plan."""
import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from planner.api import Planner
from planner.masks import gaussian_blob
from planner.dataset import (DatasetConfig, camera_pose_of, generate_split, load_split, occupancy_grid_of,
                             planner_intrinsics)
from planner.project import collides, pixels_to_floor_ned
from planner.model import UNetConfig
from planner.train import TrainConfig, train
from planner.torch_backend import load_unet

pytestmark = pytest.mark.slow   # trains and evaluates a small planner

TINY = DatasetConfig(seed=7, render_width=128, render_height=96)


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    data = tmp_path_factory.mktemp("data")
    for split, count in (("train", 16), ("val", 4), ("test", 4)):
        assert generate_split(data, split, count, TINY) == count
    return data


@pytest.fixture(scope="module")
def tiny_run(tiny_data, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("run")
    # A small network and a 10-step schedule: these tests check the machinery, not quality.
    config = TrainConfig(data_dir=str(tiny_data), run_dir=str(run_dir), epochs=1, batch_size=8, warmup_steps=1,
                         num_train_steps=10, model=UNetConfig(base_channels=8, channel_mults=(1, 2)))
    train(config)
    return config


def test_samples_have_the_documented_shapes_and_a_consistent_ground_truth(tiny_data):
    samples = load_split(tiny_data, "train")
    n = 16
    assert samples["rgb"].shape == (n, 64, 64, 3) and samples["rgb"].dtype == np.uint8
    assert samples["mask"].shape == (n, 3, 64, 64) and samples["depth_m"].shape == (n, 64, 64)
    mask = samples["mask"].astype(np.float32)
    assert mask.min() >= 0 and mask.max() <= 1 and (mask[:, 2].reshape(n, -1).max(axis=1) > 0.99).all()
    intrinsics = planner_intrinsics()
    for i in range(n):
        path_px = samples["path_px"][i, :samples["path_len"][i]]
        assert np.allclose(path_px[0], samples["start_px"][i]) and np.allclose(path_px[-1], samples["goal_px"][i])
        assert ((path_px >= 0) & (path_px <= 64)).all()  # the ground truth stays in view
        floor_ne = pixels_to_floor_ned(path_px, intrinsics, camera_pose_of(samples, i))[:, :2]
        assert not collides(floor_ne, occupancy_grid_of(samples, i))
        assert samples["astar_length_m"][i] > 1.0


def test_generation_is_deterministic_by_seed(tiny_data, tmp_path):
    generate_split(tmp_path, "test", 4, TINY)
    again, first = load_split(tmp_path, "test"), load_split(tiny_data, "test")
    assert np.array_equal(again["rgb"], first["rgb"]) and np.array_equal(again["mask"], first["mask"])


def test_training_resumes_from_its_checkpoint(tiny_run):
    run_dir = tiny_run.run_dir
    first = torch.load(f"{run_dir}/last.pt", weights_only=False)
    assert first["epoch"] == 1
    resumed = TrainConfig(**{**tiny_run.__dict__, "epochs": 2})
    metrics = train(resumed, resume=True)
    second = torch.load(f"{run_dir}/last.pt", weights_only=False)
    assert metrics["epoch"] == 2 and second["step"] == 2 * first["step"]
    assert [h["epoch"] for h in second["history"]] == [1, 2]
    model, num_steps = load_unet(f"{run_dir}/unet_ema.pt")
    assert num_steps == 10 and model.config == tiny_run.model


def test_planner_returns_a_path_from_start_to_goal_in_input_pixels(tiny_run, tiny_data):
    samples = load_split(tiny_data, "test")
    planner = Planner.from_weights("onnx", f"{tiny_run.run_dir}/unet_ema.pt", steps=3)
    big = cv2.resize(samples["rgb"][0], (640, 480), interpolation=cv2.INTER_NEAREST)
    start = samples["start_px"][0] * [10, 7.5]
    goal = samples["goal_px"][0] * [10, 7.5]
    plan = planner.plan(big, start, goal)
    assert plan.source == "diffusion" and plan.duration_s > 0
    assert np.allclose(plan.path_px[0], start) and np.allclose(plan.path_px[-1], goal)
    assert np.allclose(plan.mask[0], gaussian_blob(samples["start_px"][0]), atol=1e-5)  # inpainted


def test_evaluate_json_reports_every_metric(tiny_run, tiny_data):
    done = subprocess.run([sys.executable, "-c", "import sys; from mission.cli import main; sys.exit(main())",
                           "evaluate", "--data", str(tiny_data), "--weights", f"{tiny_run.run_dir}/unet_ema.pt",
                           "--steps", "2", "--ddpm-subset", "1", "--json"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["samples_scored"] == 4 and report["split"] == "test"
    assert {"diffusion_ddim2", "diffusion_ddim2_with_fallback", "diffusion_ddpm10", "all_zeros", "straight_line",
            "astar_on_depth"} <= set(report["methods"])
    for metrics in report["methods"].values():
        assert {"mask_mse", "mask_rmse", "trajectory_iou", "start_error_px", "goal_error_px", "success_rate",
                "length_ratio_mean", "latency_ms_mean"} <= set(metrics)
    assert report["methods"]["all_zeros"]["trajectory_iou"] == 0.0
    assert report["methods"]["diffusion_ddim2"]["start_error_px"] < 1.0  # inpainted


def test_evaluate_scores_the_validation_views_when_asked(tiny_run, tiny_data):
    from planner.evaluate import evaluate

    report = evaluate(tiny_data, Path(tiny_run.run_dir) / "unet_ema.pt", ddim_steps=(2,), ddpm_subset=1, limit=3,
                      threads=1, split="val")
    assert report["split"] == "val" and report["samples_scored"] == 3
    assert report["methods"]["diffusion_ddim2_with_fallback"]["samples"] == 3


def test_bad_data_folder_is_one_line_exit_2(tmp_path):
    done = _cli("train", "--data", str(tmp_path), "--run-dir", str(tmp_path / "run"))
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "no train shards" in done.stderr


def _cli(*args, timeout=120):
    return subprocess.run([sys.executable, "-c", "import sys; from mission.cli import main; sys.exit(main())", *args],
                          capture_output=True, text=True, timeout=timeout)


def test_plan_command_writes_the_path_and_rejects_pixels_off_the_image(tiny_run, tiny_data, tmp_path):
    samples = load_split(tiny_data, "test")
    image = tmp_path / "view.png"
    cv2.imwrite(str(image), cv2.cvtColor(samples["rgb"][1], cv2.COLOR_RGB2BGR))
    np.save(tmp_path / "depth.npy", samples["depth_m"][1])
    start = ",".join(f"{x:.2f}" for x in samples["start_px"][1])
    goal = ",".join(f"{x:.2f}" for x in samples["goal_px"][1])
    weights = f"{tiny_run.run_dir}/unet_ema.pt"
    done = _cli("plan", "--image", str(image), "--depth", str(tmp_path / "depth.npy"), "--start", start,
                "--goal", goal, "--steps", "2", "--weights", weights, "--out", str(tmp_path / "plan.json"))
    assert done.returncode == 0, done.stderr
    plan = json.loads((tmp_path / "plan.json").read_text())
    assert plan["source"] in ("diffusion", "astar") and plan["duration_s"] > 0
    assert np.allclose(plan["path_px"][0], samples["start_px"][1], atol=0.5)
    assert len(plan["path_local_ned"]) == len(plan["path_px"])
    bad = _cli("plan", "--image", str(image), "--start", "500,3", "--goal", goal, "--weights", weights)
    assert bad.returncode == 2 and "--start" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
