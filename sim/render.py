"""The simulated camera: RGB, z-depth and ground-truth person boxes from any camera pose.

A vectorised numpy ray-caster. Rays go through pixel centres with their camera-frame z scaled
to 1, so the distance along a ray *is* the z-depth a RealSense reports. A frame is made in two
passes:

1. visibility: the arena's floor, walls and ceiling (or sky) analytically for every pixel, then
   each primitive (obstacles, occluders, people's limbs) only inside the screen rectangle its
   bounding box projects to, keeping the nearest hit per pixel;
2. shading: each surface shades only the pixels it won (the floor from its baked texture,
   everything else from textures, normals and lighting), then exposure, vignetting and sensor
   grain.

Ground truth for people comes from :mod:`sim.ground_truth`. Everything random comes from the
seed, so a (world, seed, pose, time) always gives the same frame. Projection conventions are
those of :mod:`perception.camera`; any camera pose works (forward, straight down, rolled).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from perception.camera import CameraIntrinsics, CameraPose
from sim import textures
from sim.appearance import Appearance, person_looks, stable_rng
from sim.backdrop import sky_colours, wall_colours
from sim.floor_texture import FloorTexture
from sim.ground_truth import PersonBox, person_boxes
from sim.materials import SurfaceHits
from sim.rows import dot3
from sim.scene import Primitive, person_primitives, static_primitives
from sim.screen import clipped, floor_box_corners, ray_directions, screen_rects
from sim.shadows import PersonShadows
from sim.world_model import World

__all__ = ["Frame", "PersonBox", "Renderer"]

_MIN_HEIGHT_M = 0.01
_FENCE_HEIGHT_M = 1.8
_FLOOR, _WALL_N, _WALL_E, _CEILING, _SKY, _SHAPE = range(6)


def _put_rows(colour: np.ndarray, pixels: np.ndarray, rgb: np.ndarray) -> None:
    """``colour[pixels] = rgb`` for N×3 float32 arrays, viewing each row as one 12-byte item
    (NumPy scatters whole items much faster than rows of three floats)."""
    item = np.dtype((np.void, 12))
    rgb = np.ascontiguousarray(rgb, dtype=np.float32)
    colour.view(item).ravel()[pixels] = rgb.view(item).ravel()


@dataclass(frozen=True)
class Frame:
    """One camera frame: ``rgb`` (H×W×3 uint8, RGB), ``depth_m`` (H×W float32 z-depth, 0 where
    nothing is in range: the sky), the people whose bodies project into it, the simulated
    time and the camera pose it was rendered from."""

    rgb: np.ndarray
    depth_m: np.ndarray
    people: list[PersonBox]
    t_s: float
    pose: CameraPose


@dataclass
class _Rays:
    """One frame's rays: origin (float64 NED) and world directions (H×W float32 each)."""

    origin: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    dz: np.ndarray

    def at(self, pixels: np.ndarray) -> np.ndarray:
        """Directions (3×K) of flat pixel indices."""
        return np.stack([self.dx.ravel()[pixels], self.dy.ravel()[pixels],
                         self.dz.ravel()[pixels]])


class Renderer:
    """Renders ``world`` through a camera with ``intrinsics``; ``seed`` picks the looks
    (lighting, palettes, default colours, textures, sensor grain), never the geometry."""

    def __init__(self, world: World, intrinsics: CameraIntrinsics | None = None,
                 seed: int = 0) -> None:
        self.world = world
        self.intrinsics = intrinsics or CameraIntrinsics.d455()
        self.seed = int(seed)
        self.appearance = Appearance.draw(self.seed, world.environment, world.floor)
        self.noise = textures.NoiseBank(stable_rng(self.seed, "textures"))
        # Ragged leafy edges are shape, not looks: the same for every seed.
        self._shape_noise = textures.NoiseBank(stable_rng(0, "shapes"))
        self._static = static_primitives(world, self.seed, self.appearance)
        self._floor = FloorTexture(world, self.appearance, self.noise, self._static)
        self._person_shadows = PersonShadows(world, self.appearance)
        self._looks = [person_looks(self.seed, p.name, p.shirt_rgb, p.trousers_rgb, p.skin_rgb,
                                    p.build, p.hair == "long") for p in world.people]
        k = self.intrinsics
        u = (np.arange(k.width, dtype=np.float32) + 0.5 - k.cx) / k.fx
        v = (np.arange(k.height, dtype=np.float32) + 0.5 - k.cy) / k.fy
        self._x_cam, self._y_cam = np.meshgrid(u, v)
        self._ray_length = np.sqrt(self._x_cam ** 2 + self._y_cam ** 2 + 1.0)
        # A floor pixel's width is depth × this / |ray's down component|.
        self._floor_footprint_gain = (self._ray_length ** 2 / k.fx).astype(np.float32)
        radius = np.hypot(self._x_cam * k.fx, self._y_cam * k.fy) / k.width
        vignette = (1.0 - 0.35 * radius ** 2)[..., None]
        # Exposure, light colour and vignetting in one gain; sensor grain as one offset (0..255).
        self._gain = (vignette * self.appearance.light_rgb * self.appearance.exposure
                      * 255.0).astype(np.float32)
        grain = stable_rng(self.seed, "sensor").standard_normal((k.height, k.width, 1))
        self._offset = np.repeat(grain * self.appearance.sensor_noise + 0.5, 3, axis=2
                                 ).astype(np.float32)

    def render(self, pose: CameraPose, t_s: float = 0.0) -> Frame:
        """The frame the camera at ``pose`` sees at simulated time ``t_s``."""
        origin = np.asarray(pose.position_ned, dtype=float).copy()
        # A landed vehicle's camera can sit a few centimetres "below" the floor plane (the
        # mount hangs under the body origin): render it from just above the floor instead.
        origin[2] = min(origin[2], -_MIN_HEIGHT_M)
        view = CameraPose(origin, pose.world_from_camera)
        rays = _Rays(origin, *ray_directions(view, self._x_cam, self._y_cam))
        zbuf, surface = self._arena_hits(rays)
        primitives = self._static + self._people_primitives(t_s)
        # Near shapes first, so farther ones mostly fail the depth test.
        primitives.sort(key=lambda p: float(np.linalg.norm(p.corners_ned.mean(0) - origin)))
        extents = (screen_rects(self.intrinsics, np.stack([p.corners_ned for p in primitives]),
                                view) if primitives else np.zeros((0, 4), dtype=np.int64))
        rects = [clipped(self.intrinsics, extent) for extent in extents]
        winner = self._cast(rays, primitives, rects, zbuf, surface)
        rgb = self._shade(view, rays, zbuf, surface, winner, primitives, rects, t_s)
        zbuf[np.isinf(zbuf)] = 0.0   # the sky: no depth
        people = person_boxes(self.world, self.intrinsics, view, primitives, extents, winner,
                              t_s)
        return Frame(rgb=rgb, depth_m=zbuf, people=people, t_s=float(t_s), pose=pose)

    # -- pass 1: visibility ---------------------------------------------------------------
    def _arena_hits(self, rays: _Rays) -> tuple[np.ndarray, np.ndarray]:
        """Distance to the arena's inside (floor, walls, ceiling) and which surface, per pixel."""
        arena = self.world.arena
        dx, dy, dz = rays.dx, rays.dy, rays.dz
        on, oe, od = (float(x) for x in rays.origin)  # Python floats keep the arithmetic float32
        inside = bool(arena.contains_ne(rays.origin[:2])) and od > -arena.ceiling_m
        with np.errstate(divide="ignore", invalid="ignore"):
            # From inside the arena every plane is ahead along rays that head for it; the
            # others divide by zero or less and come out infinite, not negative.
            t_floor = -od / np.maximum(dz, 0.0)
            f32 = np.float32
            t_north = (np.where(dx >= 0, f32(arena.north_max - on), f32(arena.north_min - on))
                       / dx)
            t_east = (np.where(dy >= 0, f32(arena.east_max - oe), f32(arena.east_min - oe))
                      / dy)
            if not inside:   # a camera outside the arena sees only the walls' far sides
                t_north[~(t_north > 0)] = np.inf
                t_east[~(t_east > 0)] = np.inf
            t_wall = np.minimum(t_north, t_east)
            zbuf = np.minimum(t_floor, t_wall)
            surface = np.full(zbuf.shape, _FLOOR, dtype=np.int8)
            surface[t_east == zbuf] = _WALL_E
            surface[t_north == zbuf] = _WALL_N
            if self.world.environment == "indoor":
                t_ceiling = (arena.ceiling_m + od) / np.maximum(-dz, 0.0)
                surface[t_ceiling < zbuf] = _CEILING
                np.minimum(zbuf, t_ceiling, out=zbuf)
            else:
                # Outdoors the boundary is a fence with the sky above it.
                over = (t_wall == zbuf) & (-(od + zbuf * dz) > _FENCE_HEIGHT_M)
                zbuf[over] = np.inf
        surface[t_floor == zbuf] = _FLOOR
        surface[~np.isfinite(zbuf)] = _SKY
        return zbuf, surface

    def _cast(self, rays: _Rays, primitives: list[Primitive], rects: list, zbuf: np.ndarray,
              surface: np.ndarray) -> np.ndarray:
        """Depth-test every primitive in its rectangle; the winning primitive per pixel (-1:
        the arena's own surface). Updates ``zbuf`` and ``surface``."""
        winner = np.full(zbuf.shape, -1, dtype=np.int16)
        for index, prim in enumerate(primitives):
            if rects[index] is None:
                continue
            r0, r1, c0, c1 = rects[index]
            sub = (slice(r0, r1), slice(c0, c1))
            dx, dy, dz = rays.dx[sub], rays.dy[sub], rays.dz[sub]
            t = prim.intersect(rays.origin, dx, dy, dz)
            wins = t < zbuf[sub]
            if prim.material.has_cutout and wins.any():
                wins &= ~self._cut(prim, rays.origin, t, dx, dy, dz, wins)
            zbuf[sub][wins] = t[wins]
            winner[sub][wins] = index
            surface[sub][wins] = _SHAPE
        return winner

    def _cut(self, prim: Primitive, origin: np.ndarray, t: np.ndarray, dx: np.ndarray,
             dy: np.ndarray, dz: np.ndarray, wins: np.ndarray) -> np.ndarray:
        """Which winning pixels a see-through material lets pass (mask over the rect)."""
        d = np.stack([dx[wins], dy[wins], dz[wins]])
        p_world = origin.astype(np.float32)[:, None] + t[wins] * d
        p_local = prim.to_local(p_world)
        normals = prim.normals_world(p_local)
        grazing = np.abs(dot3(normals, d)) / np.sqrt(dot3(d, d))
        cut = np.zeros(wins.shape, dtype=bool)
        cut[wins] = prim.material.cutout(p_local, grazing, self._shape_noise)
        return cut

    def _people_primitives(self, t_s: float) -> list[Primitive]:
        parts: list[Primitive] = []
        for index, person in enumerate(self.world.people):
            parts += person_primitives(person, person.state_at(t_s), self._looks[index], index)
        return parts

    # -- pass 2: shading --------------------------------------------------------------------
    def _shade(self, view: CameraPose, rays: _Rays, zbuf: np.ndarray, surface: np.ndarray,
               winner: np.ndarray, primitives: list[Primitive], rects: list,
               t_s: float) -> np.ndarray:
        height, width = zbuf.shape
        origin = rays.origin.astype(np.float32)[:, None]  # keeps the arithmetic float32
        colour = np.empty((height * width, 3), dtype=np.float32)
        image = colour.reshape(height, width, 3)
        flat_surface = surface.ravel()
        app = self.appearance

        def lit(albedo: np.ndarray, normals: np.ndarray) -> np.ndarray:
            diffuse = np.maximum(dot3(normals, app.light_dir_ned), 0.0)
            light = app.ambient * (0.85 - 0.15 * normals[2]) + app.key_light * diffuse
            return albedo * light[:, None]

        self._shade_floor(image, zbuf, rays, surface == _FLOOR, view, t_s)
        for kind in (_WALL_N, _WALL_E):
            px = np.flatnonzero(flat_surface == kind)
            if len(px):
                p = origin + zbuf.ravel()[px] * rays.at(px)
                _put_rows(colour, px, wall_colours(self.world, app, self.noise, p,
                                                   kind == _WALL_N, lit))
        px = np.flatnonzero(flat_surface == _CEILING)
        if len(px):
            p = origin + zbuf.ravel()[px] * rays.at(px)
            albedo = textures.ceiling(self.noise, p[0], p[1], app.ceiling_rgb)
            _put_rows(colour, px, albedo * app.ambient * 1.1)
        px = np.flatnonzero(flat_surface == _SKY)
        if len(px):
            _put_rows(colour, px, sky_colours(app, self.noise, rays.at(px)))

        fx = self.intrinsics.fx
        for index, prim in enumerate(primitives):
            if rects[index] is None:
                continue
            r0, r1, c0, c1 = rects[index]
            local = np.flatnonzero(winner[r0:r1, c0:c1] == index)
            if not len(local):
                continue
            px = (local // (c1 - c0) + r0) * width + (local % (c1 - c0) + c0)
            d = rays.at(px)
            depth = zbuf.ravel()[px]
            p_world = origin + depth * d
            p_local = prim.to_local(p_world)
            normals = prim.normals_world(p_local)
            ray_length = self._ray_length.ravel()[px]
            cos_view = np.abs(dot3(normals, d)) / ray_length
            footprint = depth * ray_length / fx / np.maximum(cos_view, 0.15)
            hits = SurfaceHits(p_world, p_local, normals, footprint)
            albedo = prim.material.albedo(hits, self.noise)
            _put_rows(colour, px, lit(albedo, prim.material.shading_normals(hits, self.noise)))

        cv2.multiply(image, self._gain, dst=image)
        cv2.add(image, self._offset, dst=image)
        # Saturating conversion to uint8 in one C pass (the grain can dip a pixel below 0,
        # which the absolute value folds back by at most a few levels).
        return cv2.convertScaleAbs(image)

    def _shade_floor(self, image: np.ndarray, zbuf: np.ndarray, rays: _Rays,
                     on_floor: np.ndarray, view: CameraPose, t_s: float) -> None:
        # A pixel's width on the floor grows with distance and with how obliquely it looks.
        with np.errstate(invalid="ignore"):
            footprint = zbuf * self._floor_footprint_gain / np.maximum(np.abs(rays.dz), 0.05)
        self._floor.draw(image, on_floor, footprint, self.intrinsics, view)
        # People's shadows move: darken the floor near each person, in that patch of image only.
        for feet_ne, tip_ne in self._person_shadows.streaks(t_s):
            lo, hi = self._person_shadows.bounds(feet_ne, tip_ne)
            corners = floor_box_corners(lo, hi)[None]
            rect = clipped(self.intrinsics, screen_rects(self.intrinsics, corners, view)[0])
            if rect is None:
                continue
            r0, r1, c0, c1 = rect
            rows, cols = np.nonzero(on_floor[r0:r1, c0:c1])
            if not len(rows):
                continue
            rows += r0
            cols += c0
            depth = zbuf[rows, cols]
            n = rays.origin[0] + depth * rays.dx[rows, cols]
            e = rays.origin[1] + depth * rays.dy[rows, cols]
            factor = self._person_shadows.darkening(n, e, feet_ne, tip_ne)
            image[rows, cols] *= factor[:, None]
