"""Procedural textures: tileable noise and the floor, wall, sky and foliage patterns.

Patterns are functions of world coordinates (metres), evaluated only for the pixels that show
the surface, and return albedo as float32 RGB in 0..1. ``footprint_m`` is the size of one
pixel on the surface; thin lines (tile grout, plank gaps) fade to their average colour when a
pixel is wider than they are, which keeps far floors from shimmering.
"""
from __future__ import annotations

import cv2
import numpy as np

_BITS = 8
_SIZE = 1 << _BITS
# The smooth texture is stored this many times finer, so close-ups show no blocks.
_COARSE_UPSAMPLE_BITS = 2


def _fractal_noise(rng: np.random.Generator, size: int, beta: float) -> np.ndarray:
    """Tileable 1/f^beta noise, uniformly distributed over 0..1.

    Filtering white noise in the Fourier domain makes it wrap around; ranking the values
    spreads them evenly over 0..1, so thresholds on the noise mean the same area fractions.
    """
    white = rng.standard_normal((size, size))
    freq = np.fft.fftfreq(size)
    radius = np.sqrt(freq[:, None] ** 2 + freq[None, :] ** 2)
    radius[0, 0] = 1.0
    spectrum = np.fft.fft2(white) / radius ** beta
    spectrum[0, 0] = 0.0
    field = np.real(np.fft.ifft2(spectrum)).ravel()
    ranks = np.empty(field.size)
    ranks[np.argsort(field)] = np.arange(field.size) / (field.size - 1)
    return ranks.reshape(size, size).astype(np.float32)


class NoiseBank:
    """Noise textures and a random table, all drawn from one generator."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.fine = _fractal_noise(rng, _SIZE, 1.0)
        coarse = _fractal_noise(rng, _SIZE, 2.0)
        # Upsample with wrap-around padding so the finer copy still tiles.
        pad = 4
        padded = np.pad(coarse, pad, mode="wrap")
        scale = 1 << _COARSE_UPSAMPLE_BITS
        big = cv2.resize(padded, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
        self.coarse = np.ascontiguousarray(big[pad * scale:-pad * scale, pad * scale:-pad * scale])
        self.table = rng.random((64, 64, 3)).astype(np.float32)

    @staticmethod
    def _sample(texture: np.ndarray, bits: int, a: np.ndarray, b: np.ndarray,
                texels_per_m: float) -> np.ndarray:
        mask = (1 << bits) - 1
        i = (a * texels_per_m).astype(np.int32) & mask
        j = (b * texels_per_m).astype(np.int32) & mask
        # One flat take is much faster than indexing the 2-D texture with two arrays.
        return np.take(texture.ravel(), (i << bits) | j)

    def fine_at(self, a: np.ndarray, b: np.ndarray, texels_per_m: float) -> np.ndarray:
        return self._sample(self.fine, _BITS, a, b, texels_per_m)

    def coarse_at(self, a: np.ndarray, b: np.ndarray, texels_per_m: float) -> np.ndarray:
        """Smooth noise; ``texels_per_m`` counts texels of the 256² original."""
        bits = _BITS + _COARSE_UPSAMPLE_BITS
        return self._sample(self.coarse, bits, a, b, texels_per_m * (1 << _COARSE_UPSAMPLE_BITS))

    def cell_random(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Three random numbers in 0..1 per integer cell (N×3), the same every time."""
        flat = ((i.astype(np.int32) & 63) << 6) | (j.astype(np.int32) & 63)
        return np.take(self.table.reshape(-1, 3), flat, axis=0)


def _line_mask(coord: np.ndarray, period_m: float, width_m: float,
               footprint_m: np.ndarray) -> np.ndarray:
    """Coverage (0..1) of lines ``width_m`` wide every ``period_m``, filtered by pixel size."""
    frac = np.mod(coord, period_m)
    distance = np.minimum(frac, period_m - frac)
    blur = np.maximum(footprint_m, width_m)
    # A line wider on screen than a pixel is crisp; a thinner one keeps its average darkness.
    inside = (distance < blur * 0.5).astype(np.float32)
    return inside * np.minimum(1.0, width_m / blur)


def tiles(noise: NoiseBank, n: np.ndarray, e: np.ndarray, footprint_m: np.ndarray,
          base_rgb: np.ndarray, grout_rgb: np.ndarray, tile_m: float,
          variation: float) -> np.ndarray:
    cell = noise.cell_random(np.floor(n / tile_m), np.floor(e / tile_m))
    # Mostly brightness, a little hue: real tiles of one floor differ only slightly.
    tint = 1.0 + variation * (cell[:, 0:1] - 0.5) + 0.2 * variation * (cell - 0.5)
    speckle = 0.9 + 0.2 * noise.fine_at(n, e, 40.0)
    colour = base_rgb * tint * speckle[:, None]
    grout = np.maximum(_line_mask(n, tile_m, 0.012, footprint_m),
                       _line_mask(e, tile_m, 0.012, footprint_m))[:, None]
    return colour * (1.0 - grout) + grout_rgb * grout


def concrete(noise: NoiseBank, n: np.ndarray, e: np.ndarray, footprint_m: np.ndarray,
             base_rgb: np.ndarray) -> np.ndarray:
    stain = 0.8 + 0.35 * noise.coarse_at(n, e, 6.0)
    grain = 0.9 + 0.2 * noise.fine_at(n, e, 55.0)
    joints = np.maximum(_line_mask(n, 3.0, 0.01, footprint_m),
                        _line_mask(e, 3.0, 0.01, footprint_m))[:, None]
    colour = base_rgb * (stain * grain)[:, None]
    return colour * (1.0 - 0.5 * joints)


def wood(noise: NoiseBank, n: np.ndarray, e: np.ndarray, footprint_m: np.ndarray,
         base_rgb: np.ndarray, plank_m: float) -> np.ndarray:
    row = np.floor(e / plank_m)
    # Plank ends are staggered row by row.
    offset = noise.cell_random(row, np.zeros_like(row))[:, 0] * 1.2
    column = np.floor((n + offset) / 1.2)
    cell = noise.cell_random(row, column)
    tint = 0.8 + 0.4 * cell[:, 0:1]
    grain = 0.85 + 0.3 * noise.fine_at(n * 0.15, e * 4.0, 40.0)
    gaps = np.maximum(_line_mask(e, plank_m, 0.004, footprint_m),
                      _line_mask(n + offset, 1.2, 0.004, footprint_m))[:, None]
    colour = base_rgb * tint * grain[:, None]
    return colour * (1.0 - 0.6 * gaps)


def grass(noise: NoiseBank, n: np.ndarray, e: np.ndarray, base_rgb: np.ndarray,
          dry_rgb: np.ndarray) -> np.ndarray:
    patches = np.clip((noise.coarse_at(n, e, 3.0) - 0.7) * 3.0, 0.0, 1.0)[:, None]
    blades = (0.7 + 0.6 * noise.fine_at(n, e, 90.0))[:, None]
    mottling = (0.85 + 0.3 * noise.coarse_at(e, n, 12.0))[:, None]
    colour = base_rgb * (1.0 - patches) + dry_rgb * patches
    return colour * blades * mottling


def painted_wall(noise: NoiseBank, along: np.ndarray, height: np.ndarray,
                 wall_key: np.ndarray,
                 base_rgb: np.ndarray, trim_rgb: np.ndarray, door_rgb: np.ndarray) -> np.ndarray:
    """A painted wall with a skirting board, and doors and windows here and there.

    The wall is cut into 4 m bays; a bay's random draw (per ``wall_key``, so the four walls
    differ) gives it a door, a window or nothing. Window panes come out above 1: daylight.
    """
    shade = (0.92 + 0.12 * noise.coarse_at(along, height, 4.0))[:, None]
    colour = base_rgb * shade
    bay = np.floor(along / 4.0)
    draw = noise.cell_random(bay, np.broadcast_to(wall_key, bay.shape))
    offset = np.mod(along, 4.0) - (1.0 + 2.0 * draw[:, 1])   # distance from the bay's feature
    door = (draw[:, 0] < 0.3) & (np.abs(offset) < 0.5) & (height < 2.15)
    window = ((draw[:, 0] > 0.6) & (np.abs(offset) < 0.45 + 0.5 * draw[:, 2])
              & (height > 0.9) & (height < 2.2))
    frame = (door & ((np.abs(offset) > 0.44) | (height > 2.09))) | (
        window & ((np.abs(offset) > 0.40 + 0.5 * draw[:, 2]) | (height < 0.95) | (height > 2.15)
                  | (np.abs(offset) < 0.025)))
    pane = np.float32(1.25) * np.array([0.85, 0.92, 1.0], dtype=np.float32)
    colour = np.where(window[:, None], pane, colour)
    colour = np.where(door[:, None], door_rgb * shade, colour)
    colour = np.where(frame[:, None], trim_rgb, colour)
    skirting = ((height < 0.12) & ~door)[:, None]
    return np.where(skirting, trim_rgb, colour)


def fence(noise: NoiseBank, along: np.ndarray, height: np.ndarray,
          base_rgb: np.ndarray) -> np.ndarray:
    board = np.floor(along / 0.14)
    tint = 0.75 + 0.4 * noise.cell_random(board, np.zeros_like(board))[:, 0:1]
    grain = (0.85 + 0.3 * noise.fine_at(along * 4.0, height * 0.2, 40.0))[:, None]
    frac = np.mod(along, 0.14)
    gap = ((frac < 0.012) | (np.abs(height - 0.4) < 0.03) | (np.abs(height - 1.4) < 0.03))
    colour = base_rgb * tint * grain
    return np.where(gap[:, None], colour * 0.45, colour)


def ceiling(noise: NoiseBank, n: np.ndarray, e: np.ndarray, base_rgb: np.ndarray) -> np.ndarray:
    """Ceiling boards with a light panel every 4 m; panel pixels come out above 1 (emissive)."""
    colour = base_rgb * (0.95 + 0.1 * noise.fine_at(n, e, 20.0))[:, None]
    pn, pe = np.mod(n, 4.0), np.mod(e, 4.0)
    panel = ((np.abs(pn - 2.0) < 0.6) & (np.abs(pe - 2.0) < 0.3))[:, None]
    return np.where(panel, np.float32(2.2), colour)


def sky(noise: NoiseBank, elevation: np.ndarray, azimuth: np.ndarray, horizon_rgb: np.ndarray,
        zenith_rgb: np.ndarray) -> np.ndarray:
    """Sky colour by direction: horizon haze to zenith blue, with soft clouds."""
    mix = np.clip(elevation / 0.9, 0.0, 1.0)[:, None]
    colour = horizon_rgb * (1.0 - mix) + zenith_rgb * mix
    clouds = noise.coarse_at(azimuth * 8.0, elevation * 20.0, 8.0)
    cover = np.clip((clouds - 0.55) * 3.0, 0.0, 1.0)[:, None]
    return colour * (1.0 - cover) + np.float32(0.95) * cover


def _facing_plane(p: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Texture coordinates on a curved surface: each point projected on the axis plane it
    faces most, so no side of the shape gets stretched streaks (the seams where the plane
    changes vanish in leafy noise)."""
    x, y, z = p
    ax, ay, az = np.abs(normals)
    faces_x = (ax >= ay) & (ax >= az)
    faces_y = ~faces_x & (ay >= az)
    a = np.where(faces_x, y, np.where(faces_y, z, x))
    b = np.where(faces_x, z, np.where(faces_y, x, y))
    return a, b


def foliage(noise: NoiseBank, p: np.ndarray, normals: np.ndarray,
            base_rgb: np.ndarray) -> np.ndarray:
    """Leafy green at points ``p`` (3×K, normals likewise): light and dark clumps, bright
    leaves, dark gaps."""
    a, b = _facing_plane(p, normals)
    clumps = noise.coarse_at(a, b, 18.0)
    leaves = noise.fine_at(a, b, 90.0)
    light = 0.35 + 0.7 * clumps + 0.5 * leaves
    light = np.where(leaves < 0.12, 0.2, light)[:, None]  # gaps between the leaves
    tint = np.stack([0.85 + 0.35 * leaves, np.ones_like(leaves), 0.8 + 0.3 * clumps], axis=1)
    return base_rgb * light * tint
