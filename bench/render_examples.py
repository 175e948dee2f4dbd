"""Writes the example renders in docs/images/ (``python bench/render_examples.py``).

Two views from the shipped worlds as the dry run's forward camera sees them (1.5 m altitude,
30° down), with the ground-truth person boxes drawn on: red where at least half the body is
visible, blue where less is. Rendered at 640×480 and shrunk to 480×360 so each PNG stays
under 300 KB (sensor grain does not compress).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from perception.camera import CameraIntrinsics, CameraMount, camera_pose_from_vehicle  # noqa: E402
from sim.render import Frame, Renderer  # noqa: E402
from sim.world import load_world  # noqa: E402

OUT = ROOT / "docs" / "images"
# (world, vehicle north, east, yaw in degrees, simulated time, file)
VIEWS = [("accident_response", 3.5, -4.0, -25.0, 0.0, "render_accident_response.png"),
         ("search_and_locate", 12.0, 1.0, 20.0, 30.0, "render_search_and_locate.png"),
         ("search_and_locate", 12.0, 1.0, 45.0, 62.0, "render_search_behind_bush.png")]


def annotated(frame: Frame) -> np.ndarray:
    bgr = np.ascontiguousarray(frame.rgb[:, :, ::-1])
    for person in frame.people:
        x0, y0, x1, y1 = person.box_xyxy_px.astype(int)
        colour = (0, 0, 255) if person.visible_fraction >= 0.5 else (255, 80, 0)
        cv2.rectangle(bgr, (x0, y0), (x1 - 1, y1 - 1), colour, 1)
        label = f"{person.role} {person.visible_fraction:.2f} {person.distance_m:.1f} m"
        cv2.putText(bgr, label, (x0, max(10, y0 - 3)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, 1,
                    cv2.LINE_AA)
    return bgr


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    for world_name, north, east, yaw_deg, t_s, name in VIEWS:
        world = load_world(ROOT / "missions" / "worlds" / f"{world_name}.yaml")
        renderer = Renderer(world, CameraIntrinsics.d455(), seed=1)
        pose = camera_pose_from_vehicle(np.array([north, east, -1.5]), 0.0, 0.0,
                                        math.radians(yaw_deg), CameraMount())
        small = cv2.resize(annotated(renderer.render(pose, t_s)), (480, 360),
                           interpolation=cv2.INTER_AREA)
        cv2.imwrite(str(OUT / name), small, [cv2.IMWRITE_PNG_COMPRESSION, 9])
        print(f"{OUT / name}: {(OUT / name).stat().st_size // 1024} KB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
