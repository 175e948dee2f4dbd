"""Per-frame latency of people detection at 640×480, printed as a Markdown table.

``python bench/detector_latency.py [--frames N]`` times :class:`YoloOnnxDetector` on a
YOLO11n-shaped network with random weights (see ``bench/yolo11n_shaped.py``) at input sizes 640
and 320: letterbox,
OpenCV DNN inference and decoding (score filter, NMS, mapping back) per frame, and the whole
``detect()`` call. It first checks that OpenCV runs the graph as PyTorch does. Then it times
what the dry run does instead: the oracle detector plus target selection (median box depth,
pixel → world) on a rendered frame of ``missions/worlds/accident_response.yaml`` at the hospital.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from perception.camera import CameraMount, camera_pose_from_vehicle  # noqa: E402
from perception.detectors import OracleDetector, OracleNoise, YoloOnnxDetector  # noqa: E402
from perception.detectors.letterbox import letterbox  # noqa: E402
from perception.target import select_target  # noqa: E402
from sim.render import Renderer  # noqa: E402
from sim.world import load_world  # noqa: E402
from yolo11n_shaped import build_yolo11n_shaped, export_onnx  # noqa: E402

WIDTH, HEIGHT = 640, 480


def time_ms(call: Callable[[], object], frames: int, warm_up: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Wall and CPU time (all threads) of each of ``frames`` calls after ``warm_up`` untimed ones, ms.

    On a shared machine the wall time grows with everyone else's load; the CPU time is the work
    itself.
    """
    for _ in range(warm_up):
        call()
    wall, cpu = [], []
    for _ in range(frames):
        wall_start, cpu_start = time.perf_counter(), time.process_time()
        call()
        wall.append((time.perf_counter() - wall_start) * 1e3)
        cpu.append((time.process_time() - cpu_start) * 1e3)
    return np.array(wall), np.array(cpu)


def row(what: str, times_ms: tuple[np.ndarray, np.ndarray]) -> str:
    wall, cpu = times_ms
    return f"| {what} | {np.median(wall):.2f} | {np.percentile(wall, 90):.2f} | {np.median(cpu):.2f} |"


TABLE_HEAD = "| {} | median wall ms | p90 wall ms | median CPU ms |\n|---|---|---|---|"


def bench_input_size(model: torch.nn.Module, rgb: np.ndarray, size: int, frames: int) -> list[str]:
    """Table rows for one network input size, after checking OpenCV against PyTorch."""
    with tempfile.TemporaryDirectory() as folder:
        model_path = export_onnx(model, Path(folder) / "yolo11n_shaped.onnx", input_size=size)
        detector = YoloOnnxDetector(model_path, input_size=size)
        net = cv2.dnn.readNetFromONNX(str(model_path))  # the same network, to time inference alone
    image, geometry = letterbox(rgb, size)
    blob = cv2.dnn.blobFromImage(image, scalefactor=1.0 / 255.0)

    def forward() -> np.ndarray:
        net.setInput(blob)
        return net.forward()

    output = forward()
    with torch.no_grad():
        reference = model(torch.from_numpy(blob)).numpy()
    box_error_px = float(np.abs(output[0, :4] - reference[0, :4]).max())
    print(f"input {size}: cv2.dnn against PyTorch on the same input, max |Δ| {box_error_px:.2g} px in boxes")
    return [
        row(f"{size}: letterbox {WIDTH}×{HEIGHT} → {size}×{size}", time_ms(lambda: letterbox(rgb, size), frames)),
        row(f"{size}: inference (cv2.dnn forward)", time_ms(forward, frames)),
        row(f"{size}: decode (filter, NMS, map back)", time_ms(lambda: detector.decode(output, geometry), frames)),
        row(f"{size}: detect() total", time_ms(lambda: detector.detect(rgb), frames)),
    ]


def bench_oracle_and_selection(frames: int) -> list[str]:
    """Table rows for the oracle and target selection on one rendered frame (render not timed)."""
    world = load_world(Path(__file__).resolve().parents[1] / "missions" / "worlds" / "accident_response.yaml")
    renderer = Renderer(world, seed=0)
    hospital_ned = world.sites["hospital"].position_ned
    pose = camera_pose_from_vehicle(np.array([hospital_ned[0], hospital_ned[1], -1.5]), 0.0, 0.0, 0.0,
                                    CameraMount())
    frame = renderer.render(pose, 0.0)
    oracle = OracleDetector(OracleNoise(), seed=0)
    detections = oracle.detect(frame.rgb, ground_truth=frame.people)
    goal = select_target(detections, frame.depth_m, renderer.intrinsics, pose, expected_ned=hospital_ned)
    assert goal is not None and goal.detection.label == "doctor", "the bench frame must show the doctor"

    def oracle_and_selection() -> object:
        found = oracle.detect(frame.rgb, ground_truth=frame.people)
        return select_target(found, frame.depth_m, renderer.intrinsics, pose, expected_ned=hospital_ned)

    return [
        row(f"oracle detect ({len(frame.people)} people in view)",
            time_ms(lambda: oracle.detect(frame.rgb, ground_truth=frame.people), frames)),
        row("select_target (box depth, pixel → world)",
            time_ms(lambda: select_target(detections, frame.depth_m, renderer.intrinsics, pose,
                                          expected_ned=hospital_ned), frames)),
        row("oracle + select_target", time_ms(oracle_and_selection, frames)),
    ]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=50)
    args = parser.parse_args()

    rgb = np.random.default_rng(0).integers(0, 256, (HEIGHT, WIDTH, 3), dtype=np.uint8)
    model = build_yolo11n_shaped()
    print(f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads, {args.frames} frames of {WIDTH}×{HEIGHT}, "
          f"load average {os.getloadavg()[0]:.1f} at the start")
    rows = [line for size in (640, 320) for line in bench_input_size(model, rgb, size, args.frames)]
    oracle_rows = bench_oracle_and_selection(args.frames * 10)
    print(f"load average {os.getloadavg()[0]:.1f} at the end\n")
    print(TABLE_HEAD.format("input: stage (per frame)"))
    print("\n".join(rows))
    print("\n" + TABLE_HEAD.format("dry-run detection (per frame)"))
    print("\n".join(oracle_rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
