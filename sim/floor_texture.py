"""The floor, lit and shadowed once and baked into a texture pyramid over the arena.

Most of a forward camera's pixels show floor, so the floor must be cheap: its pattern, the
static shadows and the contact darkening do not change from frame to frame, and a frame only
looks them up. Each pixel reads the pyramid level whose texels match its footprint on the
floor (a mipmap), so distant tiles blur to their average instead of shimmering.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from sim import textures
from sim.appearance import Appearance
from sim.scene import Primitive
from sim.shadows import static_floor_shadows
from sim.world_model import World

_FINEST_TEXEL_M = 0.02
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
        self.noise = noise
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

        levels = [lit]
        while min(levels[-1].shape[:2]) > 16 and len(levels) < 7:
            levels.append(cv2.resize(levels[-1], None, fx=0.5, fy=0.5,
                                     interpolation=cv2.INTER_AREA))
        # All levels in one table, so a frame does a single gather whatever the levels.
        self._table = np.concatenate([lvl.reshape(-1, 3) for lvl in levels])
        sizes = [lvl.shape[0] * lvl.shape[1] for lvl in levels]
        self._offset = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int32)
        self._rows = np.array([lvl.shape[0] for lvl in levels], dtype=np.int32)
        self._cols = np.array([lvl.shape[1] for lvl in levels], dtype=np.int32)
        self._inv_texel_n = np.array([lvl.shape[0] / size_n for lvl in levels], dtype=np.float32)
        self._inv_texel_e = np.array([lvl.shape[1] / size_e for lvl in levels], dtype=np.float32)
        # A pixel uses the first level whose texel is at least 70 % of its footprint.
        self._thresholds = (0.7 * texel_m * 2.0 ** np.arange(1, len(levels))).astype(np.float32)
        self.texel_m = texel_m

    def sample(self, n: np.ndarray, e: np.ndarray, footprint_m: np.ndarray) -> np.ndarray:
        """Lit floor colour (K×3) at floor points, from the level matching ``footprint_m``."""
        level = np.searchsorted(self._thresholds, footprint_m)
        i = ((n - self.origin_ne[0]) * self._inv_texel_n[level]).astype(np.int32)
        j = ((e - self.origin_ne[1]) * self._inv_texel_e[level]).astype(np.int32)
        rows, cols = self._rows[level], self._cols[level]
        np.clip(i, 0, rows - 1, out=i)
        np.clip(j, 0, cols - 1, out=j)
        # np.take on rows is several times faster than fancy indexing a 2-D table.
        colour = np.take(self._table, self._offset[level] + i * cols + j, axis=0)
        # Close up, texels are several pixels wide: add grain finer than a texel there.
        near = np.flatnonzero(footprint_m < self.texel_m)
        if len(near):
            weight = 1.0 - footprint_m[near] / self.texel_m
            grain = self.noise.fine_at(n[near], e[near], 160.0) - 0.5
            colour[near] *= (1.0 + 0.25 * weight * grain)[:, None]
        return colour
