"""Ground-truth person boxes and occlusion-aware visibility for rendered frames.

For each person whose body projects into the image, the body alone is ray-cast on a grid of
pixels over its whole screen rectangle, even past the image edges (at most
``SILHOUETTE_SAMPLES`` rays, striding when the body is large). That silhouette gives the
amodal box (clipped to the image) and the denominator of ``visible_fraction``; the numerator
is the silhouette pixels that lie inside the image *and* that the frame's visibility pass gave
to this person, so anything nearer and the image edges both count as hiding.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.camera import CameraIntrinsics, CameraPose
from sim.scene import Primitive
from sim.screen import ray_directions
from sim.world_model import World

SILHOUETTE_SAMPLES = 40_000


@dataclass(frozen=True)
class PersonBox:
    """Ground truth for one person whose body projects into the image.

    ``box_xyxy_px`` bounds the whole body as if nothing hid it (clipped to the image);
    ``visible_fraction`` is the share of the body's pixels that the camera actually sees,
    counting pixels hidden by anything nearer and pixels outside the image as unseen (0 when
    the body is in the image but entirely hidden); ``visible_box_xyxy_px`` bounds the seen
    pixels (None when none are); ``distance_m`` is the horizontal distance from the camera to
    the person's feet, ``position_ned`` where the feet are.
    """

    name: str
    role: str
    box_xyxy_px: np.ndarray
    visible_fraction: float
    distance_m: float
    position_ned: np.ndarray
    visible_box_xyxy_px: np.ndarray | None = None


def _bounds(mask: np.ndarray, rows: np.ndarray, cols: np.ndarray, stride: int,
            intrinsics: CameraIntrinsics) -> np.ndarray:
    """The xyxy box of a sampled mask's pixels (each sample stands for stride² pixels)."""
    r, c = np.nonzero(mask)
    half = stride / 2.0
    box = np.array([cols[c].min() + 0.5 - half, rows[r].min() + 0.5 - half,
                    cols[c].max() + 0.5 + half, rows[r].max() + 0.5 + half])
    k = intrinsics
    return np.clip(box, 0.0, [k.width, k.height, k.width, k.height])


def person_boxes(world: World, intrinsics: CameraIntrinsics, pose: CameraPose,
                 primitives: list[Primitive], extents: np.ndarray, winner: np.ndarray,
                 t_s: float) -> list[PersonBox]:
    """Boxes for the people of ``world`` in a frame.

    ``primitives`` are the frame's shapes (people's parts carry ``owner`` = person index),
    ``extents`` their unclipped screen rectangles and ``winner`` the index of the primitive
    each pixel shows (-1 for floor, walls, sky).
    """
    k = intrinsics
    origin = np.asarray(pose.position_ned, dtype=float)
    owner_of = np.array([p.owner for p in primitives] + [-1], dtype=np.int32)
    owner_px = owner_of[winner]  # a winner of -1 indexes the trailing -1
    boxes: list[PersonBox] = []
    for index, person in enumerate(world.people):
        mine = [i for i, p in enumerate(primitives) if p.owner == index]
        rects = extents[mine]
        rects = rects[(rects[:, 1] > rects[:, 0]) & (rects[:, 3] > rects[:, 2])]
        if not len(rects):
            continue
        r0, c0 = int(rects[:, 0].min()), int(rects[:, 2].min())
        r1, c1 = int(rects[:, 1].max()), int(rects[:, 3].max())
        stride = max(1, int(np.ceil(np.sqrt((r1 - r0) * (c1 - c0) / SILHOUETTE_SAMPLES))))
        rows, cols = np.arange(r0, r1, stride), np.arange(c0, c1, stride)
        x_cam, y_cam = np.meshgrid(((cols + 0.5 - k.cx) / k.fx).astype(np.float32),
                                   ((rows + 0.5 - k.cy) / k.fy).astype(np.float32))
        dx, dy, dz = ray_directions(pose, x_cam, y_cam)
        body = np.zeros(x_cam.shape, dtype=bool)
        for i in mine:
            # Each part only where its own rectangle falls on the sample grid.
            pr0, pr1, pc0, pc1 = extents[i]
            a, b = np.searchsorted(rows, pr0), np.searchsorted(rows, pr1)
            c, d = np.searchsorted(cols, pc0), np.searchsorted(cols, pc1)
            if b <= a or d <= c:
                continue
            sub = (slice(a, b), slice(c, d))
            body[sub] |= np.isfinite(primitives[i].intersect(origin, dx[sub], dy[sub], dz[sub]))
        in_image = (((rows >= 0) & (rows < k.height))[:, None]
                    & ((cols >= 0) & (cols < k.width))[None, :])
        if not (body & in_image).any():
            continue
        shown = owner_px[np.clip(rows, 0, k.height - 1)[:, None],
                         np.clip(cols, 0, k.width - 1)[None, :]] == index
        seen = body & in_image & shown
        feet = person.position_at(t_s)
        boxes.append(PersonBox(
            name=person.name, role=person.role,
            box_xyxy_px=_bounds(body, rows, cols, stride, k),
            visible_fraction=float(seen.sum() / body.sum()),
            distance_m=float(np.hypot(*(feet[:2] - origin[:2]))), position_ned=feet,
            visible_box_xyxy_px=_bounds(seen, rows, cols, stride, k) if seen.any() else None))
    return boxes
