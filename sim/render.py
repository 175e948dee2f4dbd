"""The simulated camera: RGB, z-depth and ground-truth person boxes from any camera pose.

A vectorised numpy ray-caster. Rays go through pixel centres with their camera-frame z scaled
to 1, so the distance along a ray *is* the z-depth a RealSense reports. A frame is made in two
passes:

1. visibility: the arena's floor, walls and ceiling (or sky) analytically for every pixel, then
   each primitive (obstacles, occluders, people's limbs) only inside the screen rectangle its
   bounding box projects to, keeping the nearest hit per pixel;
2. shading: each surface shades only the pixels it won (textures, normals, lighting, floor
   shadows), then exposure, vignetting and sensor noise.

Everything random comes from the seed, so a (world, seed, pose, time) always gives the same
frame. Projection conventions are those of :mod:`perception.camera`.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from perception.camera import CameraIntrinsics, CameraPose
from sim import textures
from sim.appearance import Appearance, person_colours, stable_rng
from sim.floor_texture import FloorTexture
from sim.materials import SurfaceHits
from sim.rows import dot3
from sim.scene import Primitive, person_primitives, static_primitives
from sim.shadows import PersonShadows
from sim.world_model import World

# Silhouettes for visibility are sampled on at most this many rays per person.
_SILHOUETTE_SAMPLES = 40_000
_NEAR_M = 0.02
_MIN_HEIGHT_M = 0.01
_FENCE_HEIGHT_M = 1.8

_FLOOR, _WALL_N, _WALL_E, _CEILING, _SKY, _SHAPE = range(6)
# The 12 edges of a bounding box whose 8 corners are numbered by bits (x, y, z) = (4, 2, 1).
_BOX_EDGES = np.array([(i, i | bit) for i in range(8) for bit in (1, 2, 4) if not i & bit])


def _put_rows(colour: np.ndarray, pixels: np.ndarray, rgb: np.ndarray) -> None:
    """``colour[pixels] = rgb`` for N×3 float32 arrays, viewing each row as one 12-byte item
    (NumPy scatters whole items much faster than rows of three floats)."""
    item = np.dtype((np.void, 12))
    colour.view(item).ravel()[pixels] = np.ascontiguousarray(rgb, dtype=np.float32).view(item).ravel()


@dataclass(frozen=True)
class PersonBox:
    """Ground truth for one person whose body projects into the image.

    ``box_xyxy_px`` bounds the whole body as if nothing hid it (clipped to the image);
    ``visible_fraction`` is the share of the body's pixels that the camera actually sees,
    counting pixels hidden by anything nearer and pixels outside the image as unseen;
    ``distance_m`` is the horizontal distance from the camera to the person's feet.
    """

    name: str
    role: str
    box_xyxy_px: np.ndarray
    visible_fraction: float
    distance_m: float
    position_ned: np.ndarray
    visible_box_xyxy_px: np.ndarray | None = None


@dataclass(frozen=True)
class Frame:
    rgb: np.ndarray          # H×W×3 uint8, RGB
    depth_m: np.ndarray      # H×W float32 z-depth; 0 where nothing is in range (sky)
    people: list[PersonBox]
    t_s: float
    pose: CameraPose


class Renderer:
    """Renders ``world`` through a camera with ``intrinsics``; ``seed`` picks the looks."""

    def __init__(self, world: World, intrinsics: CameraIntrinsics | None = None,
                 seed: int = 0) -> None:
        self.world = world
        self.intrinsics = intrinsics or CameraIntrinsics.d455()
        self.seed = int(seed)
        self.appearance = Appearance.draw(self.seed, world.environment, world.floor)
        self.noise = textures.NoiseBank(stable_rng(self.seed, "textures"))
        self._static = static_primitives(world, self.seed, self.appearance)
        self._floor = FloorTexture(world, self.appearance, self.noise, self._static)
        self._person_shadows = PersonShadows(world, self.appearance)
        self._colours = [person_colours(self.seed, p.name, p.shirt_rgb, p.trousers_rgb,
                                        p.skin_rgb) for p in world.people]
        k = self.intrinsics
        u = (np.arange(k.width, dtype=np.float32) + 0.5 - k.cx) / k.fx
        v = (np.arange(k.height, dtype=np.float32) + 0.5 - k.cy) / k.fy
        self._xc, self._yc = np.meshgrid(u, v)
        self._ray_length = np.sqrt(self._xc ** 2 + self._yc ** 2 + 1.0)
        radius = np.sqrt(((self._xc * k.fx) / k.width) ** 2 + ((self._yc * k.fy) / k.width) ** 2)
        vignette = (1.0 - 0.35 * radius ** 2)[..., None]
        # Exposure, light colour and vignetting in one gain; sensor grain as one offset (0..255).
        self._gain = (vignette * self.appearance.light_rgb * self.appearance.exposure
                      * 255.0).astype(np.float32)
        grain = stable_rng(self.seed, "sensor").standard_normal((k.height, k.width, 1))
        self._offset = (grain * self.appearance.sensor_noise + 0.5).astype(np.float32)

    # -- pass 1: visibility ---------------------------------------------------------------
    def render(self, pose: CameraPose, t_s: float = 0.0) -> Frame:
        """The frame the camera at ``pose`` sees at simulated time ``t_s``."""
        given = pose
        origin = np.asarray(pose.position_ned, dtype=float).copy()
        # A landed vehicle's camera can sit a few centimetres "below" the floor plane (the
        # mount hangs under the body origin): render it from just above the floor instead.
        origin[2] = min(origin[2], -_MIN_HEIGHT_M)
        pose = CameraPose(origin, pose.world_from_camera)
        rot = pose.world_from_camera.astype(np.float32)
        dx = rot[0, 0] * self._xc + rot[0, 1] * self._yc + rot[0, 2]
        dy = rot[1, 0] * self._xc + rot[1, 1] * self._yc + rot[1, 2]
        dz = rot[2, 0] * self._xc + rot[2, 1] * self._yc + rot[2, 2]
        zbuf, surface = self._arena_hits(origin, dx, dy, dz)
        primitives = self._static + self._people_primitives(t_s)
        # Near shapes first: what they cover never has to be tested against farther ones' shading.
        primitives.sort(key=lambda p: float(np.linalg.norm(p.centre_ned - origin))
                        if p.owner < 0 else float(np.linalg.norm(p.corners_ned.mean(0) - origin)))
        winner = np.full(zbuf.shape, -1, dtype=np.int16)
        extents = self._screen_rects(np.stack([p.corners_ned for p in primitives]), pose) \
            if primitives else np.zeros((0, 4), dtype=np.int64)
        rects = [self._clipped(extent) for extent in extents]
        for index, prim in enumerate(primitives):
            rect = rects[index]
            if rect is None:
                continue
            r0, r1, c0, c1 = rect
            sub = (slice(r0, r1), slice(c0, c1))
            t = prim.intersect(origin, dx[sub], dy[sub], dz[sub])
            wins = t < zbuf[sub]
            if prim.material.has_cutout and wins.any():
                wins &= ~self._cut(prim, origin, t, dx[sub], dy[sub], dz[sub], wins)
            zbuf[sub][wins] = t[wins]
            winner[sub][wins] = index
            surface[sub][wins] = _SHAPE

        rgb = self._shade(pose, origin, dx, dy, dz, zbuf, surface, winner, primitives, rects, t_s)
        zbuf[np.isinf(zbuf)] = 0.0   # the sky: no depth
        depth_m = zbuf
        people = self._person_boxes(pose, origin, primitives, extents, winner, t_s)
        return Frame(rgb=rgb, depth_m=depth_m, people=people, t_s=float(t_s), pose=given)

    def _arena_hits(self, origin: np.ndarray, dx: np.ndarray, dy: np.ndarray,
                    dz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance to the arena's inside (floor, walls, ceiling) and which surface, per pixel."""
        arena = self.world.arena
        on, oe, od = (float(x) for x in origin)  # Python floats keep the arithmetic float32
        with np.errstate(divide="ignore", invalid="ignore"):
            zbuf = -od / dz
            zbuf[dz <= 0] = np.inf
            surface = np.full(zbuf.shape, _FLOOR, dtype=np.int8)
            walls = ((np.where(dx > 0, arena.north_max, arena.north_min) - on) / dx, _WALL_N), \
                    ((np.where(dy > 0, arena.east_max, arena.east_min) - oe) / dy, _WALL_E)
            for t_wall, kind in walls:
                nearer = (t_wall < zbuf) & (t_wall > 0)
                zbuf[nearer] = t_wall[nearer]
                surface[nearer] = kind
            if self.world.environment == "indoor":
                t_ceiling = (-arena.ceiling_m - od) / dz
                nearer = (dz < 0) & (t_ceiling < zbuf)
                zbuf[nearer] = t_ceiling[nearer]
                surface[nearer] = _CEILING
            else:
                # Outdoors the boundary is a fence with the sky above it.
                over = (surface != _FLOOR) & (-(od + zbuf * dz) > _FENCE_HEIGHT_M)
                zbuf[over] = np.inf
        surface[~np.isfinite(zbuf)] = _SKY
        return zbuf, surface

    def _cut(self, prim: Primitive, origin: np.ndarray, t: np.ndarray, dx: np.ndarray,
             dy: np.ndarray, dz: np.ndarray, wins: np.ndarray) -> np.ndarray:
        """Which winning pixels a see-through material lets pass (mask over the rect)."""
        d = np.stack([dx[wins], dy[wins], dz[wins]])
        p_world = origin.astype(np.float32)[:, None] + t[wins] * d
        p_local = prim.to_local(p_world)
        normals = prim.normals_world(p_local)
        grazing = np.abs(dot3(normals, d)) / np.sqrt(dot3(d, d))
        cut = np.zeros(wins.shape, dtype=bool)
        cut[wins] = prim.material.cutout(p_local, grazing, self.noise)
        return cut

    def _people_primitives(self, t_s: float) -> list[Primitive]:
        parts: list[Primitive] = []
        for index, person in enumerate(self.world.people):
            state = person.state_at(t_s)
            parts += person_primitives(person, state, self._colours[index], index)
        return parts

    def _screen_rects(self, corners_ned: np.ndarray, pose: CameraPose) -> np.ndarray:
        """Pixel rectangles (N×4: r0, r1, c0, c1) that bounding boxes (N×8×3) project to.

        The rectangles are not clipped to the image (but reach at most one image size past
        each side), so a body's share outside the image can be measured; an empty rectangle
        (r1 <= r0) means out of view. A box reaching behind the camera is cut at the near plane
        first (where its edges cross it), so a tall pillar beside the camera still gets a
        tight rectangle.
        """
        k = self.intrinsics
        cam = (corners_ned - pose.position_ned) @ pose.world_from_camera
        z = cam[..., 2]
        front = z > _NEAR_M
        rects = np.zeros((len(cam), 4), dtype=np.int64)
        limits = np.array([-k.height, 2 * k.height, -k.width, 2 * k.width])
        whole = front.all(axis=1)
        if whole.any():
            u = k.fx * cam[whole, :, 0] / z[whole] + k.cx
            v = k.fy * cam[whole, :, 1] / z[whole] + k.cy
            rects[whole] = np.stack([np.floor(v.min(axis=1)), np.ceil(v.max(axis=1)),
                                     np.floor(u.min(axis=1)), np.ceil(u.max(axis=1))], axis=1)
        for index in np.flatnonzero(front.any(axis=1) & ~whole):
            box, ahead = cam[index], front[index]
            a, b = _BOX_EDGES[:, 0], _BOX_EDGES[:, 1]
            crossing = ahead[a] != ahead[b]
            a, b = a[crossing], b[crossing]
            frac = (_NEAR_M - box[a, 2]) / (box[b, 2] - box[a, 2])
            points = np.vstack([box[ahead], box[a] + frac[:, None] * (box[b] - box[a])])
            u = k.fx * points[:, 0] / points[:, 2] + k.cx
            v = k.fy * points[:, 1] / points[:, 2] + k.cy
            rects[index] = (np.floor(v.min()), np.ceil(v.max()), np.floor(u.min()),
                            np.ceil(u.max()))
        rects[~front.any(axis=1)] = 0
        return np.clip(rects, limits[[0, 0, 2, 2]], limits[[1, 1, 3, 3]])

    def _clipped(self, rect: np.ndarray) -> tuple[int, int, int, int] | None:
        """A rectangle cut to the image, or None when nothing of it is inside."""
        k = self.intrinsics
        r0, r1 = max(int(rect[0]), 0), min(int(rect[1]), k.height)
        c0, c1 = max(int(rect[2]), 0), min(int(rect[3]), k.width)
        return (r0, r1, c0, c1) if r1 > r0 and c1 > c0 else None

    # -- pass 2: shading --------------------------------------------------------------------
    def _shade(self, pose: CameraPose, origin: np.ndarray, dx: np.ndarray, dy: np.ndarray,
               dz: np.ndarray,
               zbuf: np.ndarray, surface: np.ndarray, winner: np.ndarray,
               primitives: list[Primitive], rects: list, t_s: float) -> np.ndarray:
        height, width = zbuf.shape
        origin = origin.astype(np.float32)  # keeps the shading arithmetic in float32
        colour = np.empty((height * width, 3), dtype=np.float32)
        flat_surface = surface.ravel()
        fx = self.intrinsics.fx
        app = self.appearance
        light_dir = app.light_dir_ned

        def rays(pixels: np.ndarray) -> np.ndarray:
            """Ray directions (3×K) of flat pixel indices."""
            return np.stack([dx.ravel()[pixels], dy.ravel()[pixels], dz.ravel()[pixels]])

        def lit(albedo: np.ndarray, normals: np.ndarray) -> np.ndarray:
            diffuse = np.maximum(dot3(normals, light_dir), 0.0)
            light = app.ambient * (0.85 - 0.15 * normals[2]) + app.key_light * diffuse
            return albedo * light[:, None]

        def hit_points(pixels: np.ndarray, d: np.ndarray) -> np.ndarray:
            return origin[:, None] + zbuf.ravel()[pixels] * d

        image = colour.reshape(height, width, 3)
        self._shade_floor(image, zbuf, dx, dy, dz, surface == _FLOOR, pose, t_s)
        for kind in (_WALL_N, _WALL_E):
            px = np.flatnonzero(flat_surface == kind)
            if len(px):
                _put_rows(colour, px, self._shade_wall(hit_points(px, rays(px)), kind, lit))
        px = np.flatnonzero(flat_surface == _CEILING)
        if len(px):
            p = hit_points(px, rays(px))
            albedo = textures.ceiling(self.noise, p[0], p[1], app.ceiling_rgb)
            _put_rows(colour, px, albedo * app.ambient * 1.1)
        px = np.flatnonzero(flat_surface == _SKY)
        if len(px):
            _put_rows(colour, px, self._shade_sky(rays(px)))

        for index, prim in enumerate(primitives):
            rect = rects[index]
            if rect is None:
                continue
            r0, r1, c0, c1 = rect
            local = np.flatnonzero(winner[r0:r1, c0:c1] == index)
            if not len(local):
                continue
            px = (local // (c1 - c0) + r0) * width + (local % (c1 - c0) + c0)
            d = rays(px)
            depth = zbuf.ravel()[px]
            p_world = hit_points(px, d)
            p_local = prim.to_local(p_world)
            normals = prim.normals_world(p_local)
            cos_view = np.abs(dot3(normals, d)) / self._ray_length.ravel()[px]
            footprint = depth * self._ray_length.ravel()[px] / fx / np.maximum(cos_view, 0.15)
            hits = SurfaceHits(p_world, p_local, normals, footprint)
            albedo = prim.material.albedo(hits, self.noise)
            _put_rows(colour, px, lit(albedo, prim.material.shading_normals(hits, self.noise)))

        image *= self._gain
        image += self._offset
        # Saturating conversion to uint8 in one C pass (the grain can dip a pixel below 0,
        # which the absolute value folds back by at most a few levels).
        return cv2.convertScaleAbs(image)

    def _shade_floor(self, image: np.ndarray, zbuf: np.ndarray, dx: np.ndarray,
                     dy: np.ndarray, dz: np.ndarray, on_floor: np.ndarray, pose: CameraPose,
                     t_s: float) -> None:
        # A pixel's width on the floor grows with distance and with how obliquely it looks.
        with np.errstate(invalid="ignore"):
            footprint = zbuf * self._ray_length ** 2 / (self.intrinsics.fx
                                                        * np.maximum(np.abs(dz), 0.05))
        self._floor.draw(image, on_floor, footprint, self.intrinsics, pose)
        # People's shadows move: darken the floor near each person, in that patch of image only.
        origin = pose.position_ned
        for feet_ne, tip_ne in self._person_shadows.streaks(t_s):
            lo, hi = self._person_shadows.bounds(feet_ne, tip_ne)
            corners = np.array([[n, e, 0.0] for n in (lo[0], hi[0]) for e in (lo[1], hi[1])
                                for _ in range(2)])
            rect = self._clipped(self._screen_rects(corners[None], pose)[0])
            if rect is None:
                continue
            r0, r1, c0, c1 = rect
            rows, cols = np.nonzero(on_floor[r0:r1, c0:c1])
            if not len(rows):
                continue
            rows += r0
            cols += c0
            depth = zbuf[rows, cols]
            n = origin[0] + depth * dx[rows, cols]
            e = origin[1] + depth * dy[rows, cols]
            factor = self._person_shadows.darkening(n, e, feet_ne, tip_ne)
            image[rows, cols] *= factor[:, None]

    def _shade_wall(self, p: np.ndarray, kind: int, lit) -> np.ndarray:
        app = self.appearance
        arena = self.world.arena
        zero = np.zeros(p.shape[1], dtype=np.float32)
        if kind == _WALL_N:
            along = p[1]
            sign = np.where(p[0] > (arena.north_min + arena.north_max) / 2, -1.0, 1.0)
            normals = np.stack([sign, zero, zero])
        else:
            along = p[0]
            sign = np.where(p[1] > (arena.east_min + arena.east_max) / 2, -1.0, 1.0)
            normals = np.stack([zero, sign, zero])
        height = -p[2]
        if self.world.environment == "outdoor":
            albedo = textures.fence(self.noise, along, height, app.fence_rgb)
        else:
            wall_key = 2 * int(kind == _WALL_E) + (sign > 0)   # which of the four walls
            albedo = textures.painted_wall(self.noise, along, height, wall_key, app.wall_rgb,
                                           app.trim_rgb, app.door_rgb)
        return lit(albedo, normals.astype(np.float32))

    def _shade_sky(self, d: np.ndarray) -> np.ndarray:
        app = self.appearance
        horizontal = np.hypot(d[0], d[1])
        elevation = np.arctan2(-d[2], horizontal)
        azimuth = np.arctan2(d[1], d[0])
        colour = textures.sky(self.noise, elevation, azimuth, app.sky_horizon_rgb,
                              app.sky_zenith_rgb)
        # A line of trees beyond the fence, its top wavering with the direction.
        treeline = 0.06 + 0.1 * self.noise.coarse_at(azimuth * 20.0, np.zeros_like(azimuth), 4.0)
        trees = (elevation < treeline)[:, None]
        leaves = app.treeline_rgb * (0.7 + 0.6 * self.noise.fine_at(
            azimuth * 60.0, elevation * 60.0, 6.0))[:, None]
        return np.where(trees, leaves * app.ambient * 1.6, colour)

    # -- ground truth ---------------------------------------------------------------------
    def _person_boxes(self, pose: CameraPose, origin: np.ndarray, primitives: list[Primitive],
                      extents: np.ndarray, winner: np.ndarray, t_s: float) -> list[PersonBox]:
        k = self.intrinsics
        owner_of = np.array([p.owner for p in primitives] + [-1], dtype=np.int32)
        owner_px = owner_of[winner]  # winner -1 indexes the trailing -1
        boxes: list[PersonBox] = []
        for index, person in enumerate(self.world.people):
            mine = [i for i, p in enumerate(primitives) if p.owner == index]
            parts = [primitives[i] for i in mine]
            seen_rects = extents[mine][(extents[mine, 1] > extents[mine, 0])
                                       & (extents[mine, 3] > extents[mine, 2])]
            if not len(seen_rects):
                continue
            r0, c0 = int(seen_rects[:, 0].min()), int(seen_rects[:, 2].min())
            r1, c1 = int(seen_rects[:, 1].max()), int(seen_rects[:, 3].max())
            stride = max(1, int(np.ceil(np.sqrt((r1 - r0) * (c1 - c0) / _SILHOUETTE_SAMPLES))))
            rows = np.arange(r0, r1, stride)
            cols = np.arange(c0, c1, stride)
            xc = ((cols + 0.5 - k.cx) / k.fx).astype(np.float32)
            yc = ((rows + 0.5 - k.cy) / k.fy).astype(np.float32)
            xg, yg = np.meshgrid(xc, yc)
            rot = pose.world_from_camera.astype(np.float32)
            dx = rot[0, 0] * xg + rot[0, 1] * yg + rot[0, 2]
            dy = rot[1, 0] * xg + rot[1, 1] * yg + rot[1, 2]
            dz = rot[2, 0] * xg + rot[2, 1] * yg + rot[2, 2]
            body = np.zeros(xg.shape, dtype=bool)
            for part in parts:
                body |= np.isfinite(part.intersect(origin, dx, dy, dz))
            in_image = ((rows >= 0) & (rows < k.height))[:, None] & \
                       ((cols >= 0) & (cols < k.width))[None, :]
            if not (body & in_image).any():
                continue
            rr = np.clip(rows, 0, k.height - 1)[:, None]
            cc = np.clip(cols, 0, k.width - 1)[None, :]
            seen = body & in_image & (owner_px[rr, cc] == index)
            body_rows, body_cols = np.nonzero(body)
            half = stride / 2.0
            box = np.array([cols[body_cols].min() + 0.5 - half, rows[body_rows].min() + 0.5 - half,
                            cols[body_cols].max() + 0.5 + half, rows[body_rows].max() + 0.5 + half])
            box = np.clip(box, 0.0, [k.width, k.height, k.width, k.height])
            visible_box = None
            if seen.any():
                seen_rows, seen_cols = np.nonzero(seen)
                visible_box = np.clip(np.array([
                    cols[seen_cols].min() + 0.5 - half, rows[seen_rows].min() + 0.5 - half,
                    cols[seen_cols].max() + 0.5 + half, rows[seen_rows].max() + 0.5 + half]),
                    0.0, [k.width, k.height, k.width, k.height])
            feet = person.position_at(t_s)
            boxes.append(PersonBox(
                name=person.name, role=person.role, box_xyxy_px=box,
                visible_fraction=float(seen.sum() / body.sum()),
                distance_m=float(np.hypot(*(feet[:2] - origin[:2]))),
                position_ned=feet, visible_box_xyxy_px=visible_box))
        return boxes
