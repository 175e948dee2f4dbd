"""Surface materials: the albedo a primitive shows at the points where it is hit.

A material sees only the winning pixels of its primitive, as a :class:`SurfaceHits` batch
(points and normals as 3×K arrays, see :mod:`sim.rows`), and returns float32 RGB albedo in
0..1 per point (K×3). Lighting is applied afterwards by the renderer.
Foliage also has a cut-out: at grazing angles some leafy edge pixels let the ray through, so
bushes get ragged outlines instead of smooth ellipses.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.rows import dot3, middle_of_three, normalise3
from sim.textures import NoiseBank, foliage, grass


@dataclass
class SurfaceHits:
    """The pixels one primitive wins: world and local points, unit world normals, pixel size."""

    p_world: np.ndarray      # 3×K NED metres (one row per axis)
    p_local: np.ndarray      # 3×K in the primitive's frame
    normal_world: np.ndarray  # 3×K, unit
    footprint_m: np.ndarray  # K: the width of one pixel on the surface


class Material:
    """Base: a flat colour. Subclasses change :meth:`albedo`; ``cutout`` is for see-through edges."""

    has_cutout = False

    def __init__(self, rgb: np.ndarray) -> None:
        self.rgb = np.asarray(rgb, dtype=np.float32)

    def albedo(self, hits: SurfaceHits, noise: NoiseBank) -> np.ndarray:
        return np.broadcast_to(self.rgb, (hits.p_world.shape[1], 3)).copy()

    def cutout(self, p_local: np.ndarray, grazing: np.ndarray, noise: NoiseBank) -> np.ndarray:
        """Which hits to let through (K bool); only called when ``has_cutout``."""
        return np.zeros(p_local.shape[1], dtype=bool)

    def shading_normals(self, hits: SurfaceHits, noise: NoiseBank) -> np.ndarray:
        """The normals lighting uses; bumpy materials tilt them."""
        return hits.normal_world


class PaintedMaterial(Material):
    """A painted or plastic surface: gentle blotches and, for boxes, darker worn edges."""

    def __init__(self, rgb: np.ndarray, box_half_m: np.ndarray | None = None) -> None:
        super().__init__(rgb)
        self.box_half_m = box_half_m

    def albedo(self, hits: SurfaceHits, noise: NoiseBank) -> np.ndarray:
        p = hits.p_local
        blotch = 0.9 + 0.2 * noise.coarse_at(p[0] + p[2], p[1] - p[2], 10.0)
        grain = 0.95 + 0.1 * noise.fine_at(p[1] + p[2], p[0] + p[2], 60.0)
        shade = blotch * grain
        if self.box_half_m is not None:
            # Distance to the nearest edge of the face: the middle of the three slack values.
            slack = self.box_half_m[:, None] - np.abs(p)
            edge_m = middle_of_three(slack)
            shade = shade * (0.75 + 0.25 * np.clip(edge_m / 0.04, 0.0, 1.0))
        return self.rgb * shade[:, None]


class BandedMaterial(Material):
    """Colour by height along a body: ``bands`` are (top_height_m, rgb), lowest first, with
    heights measured from ``feet_ned`` along the body's ``up_ned`` (the world's up for someone
    standing, along the floor for someone lying).

    Used for limbs and bodies: shoes under trousers, hands at the end of sleeves.
    """

    def __init__(self, bands: list[tuple[float, np.ndarray]], feet_ned: np.ndarray,
                 up_ned: np.ndarray, cloth: float = 0.12) -> None:
        super().__init__(bands[-1][1])
        self.tops_m = np.array([top for top, _ in bands], dtype=np.float32)
        self.colours = np.array([rgb for _, rgb in bands], dtype=np.float32)
        self.feet_ned = np.asarray(feet_ned, dtype=np.float32)[:, None]
        self.up_ned = np.asarray(up_ned, dtype=np.float32)
        self.cloth = cloth

    def albedo(self, hits: SurfaceHits, noise: NoiseBank) -> np.ndarray:
        p = hits.p_world
        height = dot3(p - self.feet_ned, self.up_ned)
        band = np.minimum(np.searchsorted(self.tops_m, height), len(self.tops_m) - 1)
        folds = 1.0 - self.cloth / 2 + self.cloth * noise.coarse_at(p[0] + p[1], p[2], 25.0)
        return self.colours[band] * folds[:, None]


class HeadMaterial(Material):
    """Skin with hair on top and at the back, and two eyes on the face.

    ``p_local`` is in the head's frame: x forward (the way the person faces), y right, z up,
    scaled so the head is a unit sphere.
    """

    def __init__(self, skin: np.ndarray, hair: np.ndarray, hairline: float) -> None:
        super().__init__(skin)
        self.hair = np.asarray(hair, dtype=np.float32)
        self.hairline = hairline

    def albedo(self, hits: SurfaceHits, noise: NoiseBank) -> np.ndarray:
        x, y, z = hits.p_local
        hair = (z > self.hairline) | ((x < -0.25) & (z > -0.45))
        eye = (x > 0.75) & (np.abs(np.abs(y) - 0.33) < 0.1) & (np.abs(z - 0.12) < 0.08)
        colour = np.where(hair[:, None], self.hair, self.rgb)
        return np.where(eye[:, None], np.float32(0.08), colour)


class FoliageMaterial(Material):
    """Vegetation: noisy leaf clumps, with ragged see-through edges."""

    has_cutout = True

    def albedo(self, hits: SurfaceHits, noise: NoiseBank) -> np.ndarray:
        return foliage(noise, hits.p_world, hits.normal_world, self.rgb)

    def shading_normals(self, hits: SurfaceHits, noise: NoiseBank) -> np.ndarray:
        # Each leaf clump faces its own way, so the bush is lit unevenly, not as a smooth ball.
        x, y, z = hits.p_world
        tilt = np.stack([noise.fine_at(x + z, y, 30.0), noise.fine_at(y - z, x, 30.0),
                         noise.fine_at(x - y, z, 30.0)]) - 0.5
        return normalise3(hits.normal_world + 1.4 * tilt)

    def cutout(self, p_local: np.ndarray, grazing: np.ndarray, noise: NoiseBank) -> np.ndarray:
        leafy = noise.fine_at(p_local[0] * 3.0 + p_local[2], p_local[1] * 3.0, 25.0)
        return leafy > 0.35 + 1.6 * grazing


class GroundMaterial(Material):
    """A grassy mound: the floor's grass pattern on a curved surface."""

    def __init__(self, rgb: np.ndarray, dry_rgb: np.ndarray) -> None:
        super().__init__(rgb)
        self.dry_rgb = np.asarray(dry_rgb, dtype=np.float32)

    def albedo(self, hits: SurfaceHits, noise: NoiseBank) -> np.ndarray:
        return grass(noise, hits.p_world[0], hits.p_world[1], self.rgb, self.dry_rgb)
