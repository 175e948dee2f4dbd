"""Colours of the arena's own surfaces seen past everything else: walls, fence and sky.

The floor has its own baked texture (:mod:`sim.floor_texture`); the ceiling is a texture
lit by ambient light. Points and directions are 3×K arrays (:mod:`sim.rows`).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from sim import textures
from sim.appearance import Appearance
from sim.world_model import World

Lighting = Callable[[np.ndarray, np.ndarray], np.ndarray]   # (albedo K×3, normals 3×K) -> K×3


def wall_colours(world: World, appearance: Appearance, noise: textures.NoiseBank,
                 p: np.ndarray, facing_north: bool, lit: Lighting) -> np.ndarray:
    """Lit colours (K×3) at points ``p`` on the walls across north (``facing_north``, the
    walls at north_min/max) or across east."""
    arena = world.arena
    zero = np.zeros(p.shape[1], dtype=np.float32)
    if facing_north:
        along = p[1]
        sign = np.where(p[0] > (arena.north_min + arena.north_max) / 2, -1.0, 1.0)
        normals = np.stack([sign, zero, zero])
    else:
        along = p[0]
        sign = np.where(p[1] > (arena.east_min + arena.east_max) / 2, -1.0, 1.0)
        normals = np.stack([zero, sign, zero])
    height = -p[2]
    if world.environment == "outdoor":
        albedo = textures.fence(noise, along, height, appearance.fence_rgb)
    else:
        wall_key = 2 * int(not facing_north) + (sign > 0)   # which of the four walls
        albedo = textures.painted_wall(noise, along, height, wall_key, appearance.wall_rgb,
                                       appearance.trim_rgb, appearance.door_rgb)
    return lit(albedo, normals.astype(np.float32))


def sky_colours(appearance: Appearance, noise: textures.NoiseBank, d: np.ndarray) -> np.ndarray:
    """Sky colours (K×3) for ray directions ``d``, with a line of trees along the horizon."""
    horizontal = np.hypot(d[0], d[1])
    elevation = np.arctan2(-d[2], horizontal)
    azimuth = np.arctan2(d[1], d[0])
    colour = textures.sky(noise, elevation, azimuth, appearance.sky_horizon_rgb,
                          appearance.sky_zenith_rgb)
    # The trees' tops waver with the direction.
    treeline = 0.06 + 0.1 * noise.coarse_at(azimuth * 20.0, np.zeros_like(azimuth), 4.0)
    trees = (elevation < treeline)[:, None]
    leaves = appearance.treeline_rgb * (0.7 + 0.6 * noise.fine_at(
        azimuth * 60.0, elevation * 60.0, 6.0))[:, None]
    return np.where(trees, leaves * appearance.ambient * 1.6, colour)
