"""Shadows and contact darkening on the floor.

Obstacles and occluders do not move, so their shadows are drawn once into a floor grid: each
shape's points are projected along the key light onto the floor and the convex hull filled
(every primitive is convex). Soft edges come from blurring the grid, more indoors where light
is diffuse. People move, so each frame darkens a soft streak per person from their feet away
from the light, evaluated only on the floor pixels near it.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from sim.appearance import Appearance
from sim.scene import Primitive
from sim.world_model import World

_PERSON_SHADOW_HALF_WIDTH_M = 0.16


def _surface_points(prim: Primitive) -> np.ndarray:
    """Points on (or bounding) a primitive, enough for its shadow's outline."""
    if prim.shape == "box":
        return prim.corners_ned
    angles = np.linspace(0.0, 2.0 * math.pi, 32, endpoint=False)
    if prim.shape == "cylinder":
        radius, half_h = prim.params
        ring = np.stack([radius * np.cos(angles), radius * np.sin(angles)], axis=1)
        local = np.vstack([np.column_stack([ring, np.full(32, z)]) for z in (-half_h, half_h)])
    else:
        lat = np.linspace(-math.pi / 2, math.pi / 2, 9)
        lon, lat = np.meshgrid(angles, lat)
        local = np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)],
                         axis=-1).reshape(-1, 3) * prim.params[0]
    return local @ np.linalg.inv(prim.local_from_world).T + prim.centre_ned


def static_floor_shadows(world: World, static: list[Primitive], appearance: Appearance,
                         origin_ne: np.ndarray, resolution_m: float,
                         shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Shadow (0..1 of the key light blocked) and contact occlusion (0..1) on a floor grid.

    Grid cell ``[i, j]`` is at north ``origin_ne[0] + i*resolution_m``, east likewise.
    """
    light = appearance.light_dir_ned.astype(float)
    shadow = np.zeros(shape, dtype=np.uint8)
    footprints = np.zeros(shape, dtype=np.uint8)
    for prim in static:
        points = _surface_points(prim)
        on_floor = points - (points[:, 2] / light[2])[:, None] * light
        _fill_hull(shadow, on_floor[:, :2], origin_ne, resolution_m)
        _fill_hull(footprints, points[:, :2], origin_ne, resolution_m)
    sigma_m = 0.18 if world.environment == "indoor" else 0.04
    soft = cv2.GaussianBlur(shadow.astype(np.float32) / 255.0, (0, 0), sigma_m / resolution_m)
    distance_px = cv2.distanceTransform(255 - footprints, cv2.DIST_L2, 5)
    occlusion = np.exp(-distance_px * resolution_m / 0.2).astype(np.float32)
    occlusion[footprints > 0] = 1.0
    return soft * appearance.shadow_strength, occlusion


def _fill_hull(image: np.ndarray, points_ne: np.ndarray, origin_ne: np.ndarray,
               resolution_m: float) -> None:
    cells = (points_ne - origin_ne) / resolution_m
    # OpenCV points are (x = column = east, y = row = north), here in quarter cells.
    hull = cv2.convexHull(np.round(cells[:, ::-1] * 4).astype(np.int32))
    cv2.fillConvexPoly(image, hull, 255, lineType=cv2.LINE_AA, shift=2)


class PersonShadows:
    """The darkening people's shadows and feet cause on the floor, frame by frame."""

    def __init__(self, world: World, appearance: Appearance) -> None:
        self.people = world.people
        light = appearance.light_dir_ned.astype(float)
        self._streak_per_m = -light[:2] / max(-light[2], 0.2)  # floor shift per metre of height
        sun = appearance.key_light * max(-light[2], 0.0)
        # Share of the floor's light that a full shadow removes.
        self._depth = appearance.shadow_strength * sun / (sun + appearance.ambient)

    def streaks(self, t_s: float) -> list[tuple[np.ndarray, np.ndarray]]:
        """Each person's shadow on the floor at ``t_s``: from the feet (n, e) to the tip."""
        out = []
        for person in self.people:
            feet = person.position_at(t_s)[:2]
            # Someone lying casts a short shadow: their body is a hand's breadth high.
            height = 0.25 if person.posture == "lying" else person.height_m
            out.append((feet, feet + self._streak_per_m * height))
        return out

    @staticmethod
    def bounds(feet_ne: np.ndarray, tip_ne: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The (north, east) box outside which a shadow darkens nothing."""
        margin = 1.5 * _PERSON_SHADOW_HALF_WIDTH_M + 0.3
        return np.minimum(feet_ne, tip_ne) - margin, np.maximum(feet_ne, tip_ne) + margin

    def darkening(self, n: np.ndarray, e: np.ndarray, feet_ne: np.ndarray,
                  tip_ne: np.ndarray) -> np.ndarray:
        """Brightness factor (K, 0..1) at floor points from one person's shadow and feet."""
        q = np.stack([n, e], axis=1) - feet_ne
        axis = tip_ne - feet_ne
        along = np.clip(q @ axis / max(float(axis @ axis), 1e-9), 0.0, 1.0)
        distance = np.linalg.norm(q - along[:, None] * axis, axis=1)
        streak = np.clip(1.5 - distance / _PERSON_SHADOW_HALF_WIDTH_M, 0.0, 1.0)
        contact = np.exp(-np.linalg.norm(q, axis=1) / 0.2)
        return 1.0 - np.maximum(streak * self._depth, 0.4 * contact)
