"""The floor, lit and shadowed once and baked into a texture pyramid over the arena.

Most of a forward camera's pixels show floor, so the floor must be cheap: its pattern, the
static shadows and the contact darkening do not change from frame to frame. The floor is a
plane, so the map from image pixels to floor texels is a homography, and a frame draws the
floor with OpenCV's perspective warp (bilinear). Each pixel takes the pyramid level whose
texels match its footprint on the floor (a mipmap), so distant tiles blur to their average
instead of shimmering; each level is warped only over the image rows that use it.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from perception.camera import CameraIntrinsics, CameraPose
from sim import textures
from sim.appearance import Appearance
from sim.scene import Primitive
from sim.shadows import static_floor_shadows
from sim.world_model import World

_FINEST_TEXEL_M = 0.025
_MAX_TEXELS = 3_000_000


def floor_albedo(floor: str, noise: textures.NoiseBank, n: np.ndarray, e: np.ndarray,
                 footprint_m: np.ndarray, appearance: Appearance) -> np.ndarray:
    """The floor pattern's albedo at floor points (north, east)."""
    app = appearance
    if floor == "tiles":
        return textures.tiles(noise, n, e, footprint_m, app.floor_rgb, app.grout_rgb,
                              app.tile_m, app.tile_variation)
    if floor == "wood":
        return textures.wood(noise, n, e, footprint_m, app.floor_rgb, app.plank_m)
    if floor == "concrete":
        return textures.concrete(noise, n, e, footprint_m, app.floor_rgb)
    return textures.grass(noise, n, e, app.grass_rgb, app.dry_grass_rgb)


class FloorTexture:
    """Lit floor colour at any floor point, filtered for the pixel's footprint."""

    def __init__(self, world: World, appearance: Appearance, noise: textures.NoiseBank,
                 static: list[Primitive]) -> None:
        arena = world.arena
        size_n, size_e = arena.size_ne_m
        texel_m = max(_FINEST_TEXEL_M, math.sqrt(size_n * size_e / _MAX_TEXELS))
        rows, cols = int(math.ceil(size_n / texel_m)), int(math.ceil(size_e / texel_m))
        self.origin_ne = np.array([arena.north_min, arena.east_min], dtype=np.float32)
        n = arena.north_min + (np.arange(rows, dtype=np.float32) + 0.5) * texel_m
        e = arena.east_min + (np.arange(cols, dtype=np.float32) + 0.5) * texel_m
        n_grid, e_grid = (g.ravel() for g in np.meshgrid(n, e, indexing="ij"))
        footprint = np.full(n_grid.shape, texel_m, dtype=np.float32)
        albedo = floor_albedo(world.floor, noise, n_grid, e_grid, footprint, appearance)
        shadow, occlusion = static_floor_shadows(world, static, appearance,
                                                 self.origin_ne.astype(float), texel_m,
                                                 (rows, cols))
        sun = appearance.key_light * max(float(-appearance.light_dir_ned[2]), 0.0)
        light = appearance.ambient * (1.0 - 0.5 * occlusion) + sun * (1.0 - shadow)
        lit = (albedo.reshape(rows, cols, 3) * light[..., None]).astype(np.float32)

        self._levels = [lit]
        while min(self._levels[-1].shape[:2]) > 16 and len(self._levels) < 7:
            self._levels.append(cv2.resize(self._levels[-1], None, fx=0.5, fy=0.5,
                                           interpolation=cv2.INTER_AREA))
        # A pixel uses the first level whose texel is at least 70 % of its footprint.
        self._thresholds = (0.7 * texel_m * 2.0 ** np.arange(1, len(self._levels))
                            ).astype(np.float32)
        self._size_ne = (size_n, size_e)

    def _pixel_to_texel(self, level: int, intrinsics: CameraIntrinsics, pose: CameraPose,
                        first_row: int) -> np.ndarray:
        """The homography from output pixels (x, y from ``first_row``) to texels of ``level``."""
        k = intrinsics
        # Output pixel (x, y) has its centre at (x + 0.5, y + 0.5) in camera.py's convention.
        pixel_to_ray = np.array([[1.0 / k.fx, 0.0, (0.5 - k.cx) / k.fx],
                                 [0.0, 1.0 / k.fy, (first_row + 0.5 - k.cy) / k.fy],
                                 [0.0, 0.0, 1.0]])
        n0, e0, d0 = (float(x) for x in pose.position_ned)
        # A ray (dn, de, dd) from the camera meets the floor at (n0 - d0*dn/dd, e0 - d0*de/dd).
        ray_to_floor = np.array([[-d0, 0.0, n0], [0.0, -d0, e0], [0.0, 0.0, 1.0]])
        rows, cols = self._levels[level].shape[:2]
        sn, se = rows / self._size_ne[0], cols / self._size_ne[1]
        floor_to_texel = np.array([[0.0, se, -self.origin_ne[1] * se - 0.5],
                                   [sn, 0.0, -self.origin_ne[0] * sn - 0.5],
                                   [0.0, 0.0, 1.0]])
        return floor_to_texel @ ray_to_floor @ pose.world_from_camera @ pixel_to_ray

    def draw(self, out: np.ndarray, on_floor: np.ndarray, footprint_m: np.ndarray,
             intrinsics: CameraIntrinsics, pose: CameraPose) -> None:
        """Write the lit floor into the rows of ``out`` (H×W×3) that show floor.

        ``footprint_m`` is the width of each pixel on the floor. A row takes the level of its
        finest floor pixel (a row's footprints differ little), so a band of rows is one warp
        and one copy. Pixels of those rows that are not floor get floor colour too: the
        renderer paints them over with what they really show.
        """
        finest = np.where(on_floor, footprint_m, np.inf).min(axis=1)
        has_floor = np.isfinite(finest)
        level = np.searchsorted(self._thresholds, np.where(has_floor, finest, 0.0))
        level[~has_floor] = -1
        width = out.shape[1]
        # Bands of consecutive rows with one level.
        edges = np.flatnonzero(np.diff(level)) + 1
        for r0, r1 in zip(np.concatenate([[0], edges]), np.concatenate([edges, [len(level)]])):
            k = int(level[r0])
            if k < 0:
                continue
            warp = self._pixel_to_texel(k, intrinsics, pose, int(r0))
            cv2.warpPerspective(self._levels[k], warp, (width, int(r1 - r0)), dst=out[r0:r1],
                                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                borderMode=cv2.BORDER_REPLICATE)
