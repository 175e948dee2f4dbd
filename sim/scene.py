"""The world turned into shapes the renderer can ray-cast: boxes, cylinders, spheres, capsules.

Each :class:`Primitive` has its own local frame, ``local = local_from_world @ (p - centre_ned)``,
in which it is a canonical shape (local z points up). Obstacles and occluders become primitives
once per renderer; people are rebuilt for every frame from where they stand and how far into
their stride they are.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim import raycast
from sim.appearance import Appearance, PersonLooks, object_colour
from sim.rows import apply3, normalise3
from sim.materials import (BandedMaterial, FoliageMaterial, GroundMaterial, HeadMaterial,
                           Material, PaintedMaterial)
from sim.world_model import BoxObstacle, Occluder, Person, PersonState, World

_UP_FROM_NED = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
# Walking: one full stride cycle (left and right step) per this distance, legs swing this far.
_STRIDE_CYCLE_M = 1.3
_LEG_SWING_RAD = 0.38


@dataclass
class Primitive:
    """One ray-castable shape with its material; ``owner`` is a person index or -1."""

    shape: str                       # box | cylinder | sphere | capsule
    local_from_world: np.ndarray     # 3×3
    centre_ned: np.ndarray           # 3
    params: tuple                    # box: (half,), cylinder: (r, half_h), sphere: (r,), capsule: (a, b, r)
    material: Material
    owner: int = -1
    corners_ned: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        lo, hi = self._local_bounds()
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                            for z in (lo[2], hi[2])])
        world_from_local = np.linalg.inv(self.local_from_world)
        self.corners_ned = corners @ world_from_local.T + self.centre_ned
        # Ray casting runs in float32: float64 constants would silently promote every array.
        self._matrix32 = self.local_from_world.astype(np.float32)
        self._centre32 = self.centre_ned.astype(np.float32)[:, None]
        self._params32 = tuple(np.asarray(p, dtype=np.float32) if isinstance(p, np.ndarray)
                               else float(p) for p in self.params)

    def _local_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        if self.shape == "box":
            half = self.params[0]
            return -half, half
        if self.shape == "cylinder":
            radius, half_h = self.params
            extent = np.array([radius, radius, half_h])
            return -extent, extent
        if self.shape == "sphere":
            radius = self.params[0]
            return -np.full(3, radius), np.full(3, radius)
        a_end, b_end, radius = self.params
        return np.minimum(a_end, b_end) - radius, np.maximum(a_end, b_end) + radius

    def intersect(self, origin_ned: np.ndarray, dx: np.ndarray, dy: np.ndarray,
                  dz: np.ndarray) -> np.ndarray:
        """Distances along rays from ``origin_ned`` with world directions (dx, dy, dz)."""
        m = self._matrix32
        o = (self.local_from_world @ (origin_ned - self.centre_ned)).astype(np.float32)
        lx = m[0, 0] * dx + m[0, 1] * dy + m[0, 2] * dz
        ly = m[1, 0] * dx + m[1, 1] * dy + m[1, 2] * dz
        lz = m[2, 0] * dx + m[2, 1] * dy + m[2, 2] * dz
        params = self._params32
        if self.shape == "box":
            return raycast.intersect_box(o, lx, ly, lz, params[0])
        if self.shape == "cylinder":
            return raycast.intersect_cylinder(o, lx, ly, lz, *params)
        if self.shape == "sphere":
            return raycast.intersect_sphere(o, lx, ly, lz, params[0])
        return raycast.intersect_capsule(o, lx, ly, lz, *params)

    def to_local(self, p_world: np.ndarray) -> np.ndarray:
        """Local coordinates (3×K) of world points (3×K)."""
        return apply3(self._matrix32, p_world - self._centre32)

    def normals_world(self, p_local: np.ndarray) -> np.ndarray:
        """Unit outward normals in the world (3×K) at local surface points (3×K)."""
        if self.shape == "box":
            n_local = raycast.normal_box(p_local, self.params[0])
        elif self.shape == "cylinder":
            n_local = raycast.normal_cylinder(p_local, *self.params)
        elif self.shape == "sphere":
            n_local = raycast.normal_sphere(p_local)
        else:
            n_local = raycast.normal_capsule(p_local, self.params[0], self.params[1])
        # Normals map by the transpose of the world-to-local map.
        return normalise3(apply3(self._matrix32.T, n_local.astype(np.float32, copy=False)))


def _yawed_frame(yaw_rad: float, scale: np.ndarray | None = None) -> np.ndarray:
    """World-to-local: x along the yawed north side, y to its right, z up; optionally scaled."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    rows = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, -1.0]])
    return rows if scale is None else np.diag(1.0 / scale) @ rows


def static_primitives(world: World, seed: int, appearance: Appearance) -> list[Primitive]:
    """Obstacles and occluders as primitives."""
    primitives: list[Primitive] = []
    for index, obstacle in enumerate(world.obstacles):
        colour = object_colour(seed, f"obstacle{index}", obstacle.colour_rgb)
        if isinstance(obstacle, BoxObstacle):
            half = obstacle.size_m / 2.0
            centre = np.array([*obstacle.centre_ne, -half[2]])
            primitives.append(Primitive("box", _yawed_frame(obstacle.yaw_rad), centre, (half,),
                                        PaintedMaterial(colour, box_half_m=half)))
        else:
            half_h = obstacle.height_m / 2.0
            centre = np.array([*obstacle.centre_ne, -half_h])
            primitives.append(Primitive("cylinder", _UP_FROM_NED.copy(), centre,
                                        (obstacle.radius_m, half_h), PaintedMaterial(colour)))
    for index, occluder in enumerate(world.occluders):
        primitives.append(_occluder_primitive(occluder, index, seed, appearance))
    return primitives


def _occluder_primitive(occluder: Occluder, index: int, seed: int,
                        appearance: Appearance) -> Primitive:
    semi = occluder.size_m / 2.0
    if occluder.kind == "hill":
        # A half-ellipsoid: the floor hides the lower half.
        semi = np.array([semi[0], semi[1], occluder.height_m])
        centre = np.array([*occluder.centre_ne, 0.0])
        colour = (object_colour(seed, f"occluder{index}", occluder.colour_rgb)
                  if occluder.colour_rgb is not None else appearance.grass_rgb)
        material: Material = GroundMaterial(colour, appearance.dry_grass_rgb)
    else:
        # A bush: widest a quarter of the way up, sunk into the floor so it does not float.
        semi = np.array([semi[0], semi[1], 0.75 * occluder.height_m])
        centre = np.array([*occluder.centre_ne, -0.25 * occluder.height_m])
        colour = (np.asarray(occluder.colour_rgb, dtype=np.float32) / 255.0
                  if occluder.colour_rgb is not None else appearance.foliage_rgb)
        material = FoliageMaterial(colour)
    return Primitive("sphere", _yawed_frame(occluder.yaw_rad, semi), centre, (1.0,), material)


def person_primitives(person: Person, state: PersonState, looks: PersonLooks,
                      owner: int) -> list[Primitive]:
    """A person as capsules and spheres: legs, shoes, torso, arms, neck, head (and long hair
    for some), at human proportions of their height, widened by their build; standing, or
    lying on their back with the head towards their heading."""
    h = person.height_m
    w = h * looks.build      # lateral sizes scale with the build
    heading = state.heading_rad
    forward = np.array([math.cos(heading), math.sin(heading), 0.0])
    right = np.array([-math.sin(heading), math.cos(heading), 0.0])
    up = np.array([0.0, 0.0, -1.0])
    lying = person.posture == "lying"
    # The body is built standing with its feet here; a lying one is then turned about them.
    feet = state.position_ned - 0.5 * h * forward if lying else state.position_ned
    lift = 0.066 * w   # raises a lying body by half its torso depth, so its back is on the floor
    body_feet, body_up = (feet + lift * up, forward) if lying else (feet, up)
    swing = (_LEG_SWING_RAD * math.sin(2.0 * math.pi * state.walked_m / _STRIDE_CYCLE_M)
             if state.walking else 0.0)

    def at(fwd: float, side: float, height: float) -> np.ndarray:
        return feet + fwd * forward + side * right + height * up

    def banded(bands: list[tuple[float, np.ndarray]]) -> BandedMaterial:
        return BandedMaterial(bands, body_feet, body_up)

    identity = np.eye(3)
    origin = np.zeros(3)
    leg_r, arm_r = 0.042 * w, 0.03 * w
    hip_h, shoulder_h = 0.50 * h, 0.805 * h
    legs = banded([(0.07 * h, looks.shoes), (h, looks.trousers)])
    arms = banded([(0.5 * h, looks.skin), (h, looks.shirt)])
    parts: list[Primitive] = []
    for side, phase in ((-1.0, 1.0), (1.0, -1.0)):
        angle = phase * swing
        hip = at(0.0, side * 0.055 * w, hip_h)
        ankle = hip + (hip_h - leg_r) * (math.sin(angle) * forward - math.cos(angle) * up)
        parts.append(Primitive("capsule", identity, origin, (hip, ankle, leg_r), legs, owner))
        toe = ankle + 0.09 * h * forward
        parts.append(Primitive("capsule", identity, origin, (ankle, toe, 0.026 * h),
                               Material(looks.shoes), owner))
        shoulder = at(0.0, side * 0.125 * w, shoulder_h - arm_r)
        arm_angle = -0.8 * angle
        hand = (shoulder + 0.32 * h * (math.sin(arm_angle) * forward - math.cos(arm_angle) * up)
                + side * 0.02 * h * right)
        parts.append(Primitive("capsule", identity, origin, (shoulder, hand, arm_r), arms, owner))

    # The torso is a capsule squashed front to back, in the body frame (x fwd, y right, z up).
    body_from_world = np.array([forward, right, up])
    torso_r = 0.105 * w
    parts.append(Primitive("capsule", np.diag([1.0 / 0.62, 1.0, 1.0]) @ body_from_world, feet,
                           (np.array([0.0, 0.0, 0.58 * h]),
                            np.array([0.0, 0.0, shoulder_h - 0.9 * torso_r]), torso_r),
                           banded([(0.505 * h, looks.trousers), (h, looks.shirt)]), owner))
    parts.append(Primitive("capsule", identity, origin,
                           (at(0.0, 0.0, 0.80 * h), at(0.0, 0.0, 0.88 * h), 0.032 * h),
                           Material(looks.skin * 0.92), owner))
    head_semi = np.array([0.062, 0.056, 0.07]) * h
    head_centre = at(0.01 * h, 0.0, h - head_semi[2])
    parts.append(Primitive("sphere", np.diag(1.0 / head_semi) @ body_from_world, head_centre,
                           (1.0,), HeadMaterial(looks.skin, looks.hair, hairline=0.45), owner))
    if looks.long_hair:
        # Hair falling behind the head to the shoulders: a flattened ellipsoid at the back.
        hair_semi = np.array([0.045, 0.07, 0.1]) * h
        hair_centre = head_centre - 0.03 * h * forward - 0.06 * h * up
        parts.append(Primitive("sphere", np.diag(1.0 / hair_semi) @ body_from_world,
                               hair_centre, (1.0,), Material(looks.hair), owner))
    if lying:
        # On the back: the body's up turns to the heading and its front to the sky.
        turn = np.outer(forward, up) + np.outer(up, forward) - np.outer(right, right)
        parts = [_turned(part, turn, feet, lift * up) for part in parts]
    return parts


def _turned(part: Primitive, turn: np.ndarray, pivot_ned: np.ndarray,
            shift_ned: np.ndarray) -> Primitive:
    """``part`` rotated by ``turn`` about ``pivot_ned``, then moved by ``shift_ned``."""
    def move(point: np.ndarray) -> np.ndarray:
        return pivot_ned + turn @ (point - pivot_ned) + shift_ned

    in_world = not part.centre_ned.any() and np.array_equal(part.local_from_world, np.eye(3))
    if part.shape == "capsule" and in_world:
        a_end, b_end, radius = part.params
        return Primitive("capsule", part.local_from_world, part.centre_ned,
                         (move(a_end), move(b_end), radius), part.material, part.owner)
    return Primitive(part.shape, part.local_from_world @ turn.T, move(part.centre_ned),
                     part.params, part.material, part.owner)
