"""How a world looks under one renderer seed: lighting, surface palettes, default colours.

The world file fixes geometry (and any colours it names); the seed varies everything else, so
one world gives many looks for detector and planner training. Per-object colours come from
``(seed, key)`` through a stable hash, so they do not change when other objects are added.
"""
from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import numpy as np

Rgb = tuple[int, int, int]

_SHIRTS: tuple[Rgb, ...] = (
    (200, 40, 40), (30, 90, 180), (240, 240, 235), (40, 140, 70), (250, 200, 40),
    (120, 60, 150), (240, 120, 30), (30, 30, 35), (130, 180, 220), (200, 100, 140),
    (90, 90, 95), (180, 150, 100), (20, 120, 120), (150, 30, 60))
_TROUSERS: tuple[Rgb, ...] = (
    (40, 55, 90), (30, 30, 35), (110, 100, 80), (80, 80, 85), (60, 80, 120), (150, 130, 100),
    (70, 40, 30), (200, 200, 195))
_SKINS: tuple[Rgb, ...] = (
    (255, 220, 190), (240, 195, 160), (215, 165, 125), (180, 130, 90), (140, 95, 60),
    (95, 65, 45))
_HAIRS: tuple[Rgb, ...] = ((25, 20, 15), (60, 40, 25), (110, 75, 40), (190, 160, 100),
                           (130, 130, 125), (150, 60, 30))
_OBJECTS: tuple[Rgb, ...] = (
    (160, 120, 80), (120, 125, 130), (70, 100, 160), (170, 60, 50), (200, 190, 170),
    (60, 120, 80), (210, 160, 60), (90, 70, 60), (230, 230, 225), (50, 55, 60))


def stable_rng(seed: int, key: str) -> np.random.Generator:
    """A generator that depends only on ``seed`` and ``key`` (not on Python's salted hash)."""
    return np.random.default_rng([seed & 0xFFFFFFFF, zlib.crc32(key.encode("utf-8"))])


def _jitter(rng: np.random.Generator, rgb: Rgb, amount: float = 18.0) -> np.ndarray:
    return np.clip(np.asarray(rgb, dtype=np.float32) + rng.normal(0.0, amount, 3), 0, 255) / 255.0


@dataclass(frozen=True)
class PersonLooks:
    """How one person looks: colours (0..1 RGB), and from the world their build (width
    scale) and hair style (shapes come from the world, never from the seed)."""

    shirt: np.ndarray
    trousers: np.ndarray
    skin: np.ndarray
    hair: np.ndarray
    shoes: np.ndarray
    build: float = 1.0
    long_hair: bool = False


def person_looks(seed: int, name: str, shirt: Rgb | None, trousers: Rgb | None,
                 skin: Rgb | None, build: float = 1.0, long_hair: bool = False) -> PersonLooks:
    """Clothing and skin for one person (the world's colours, or seeded picks), with the
    build and hair the world gives them."""
    rng = stable_rng(seed, f"person:{name}")
    def pick(given: Rgb | None, palette: tuple[Rgb, ...], amount: float) -> np.ndarray:
        choice = palette[int(rng.integers(len(palette)))]
        jittered = _jitter(rng, choice, amount)
        return np.asarray(given, dtype=np.float32) / 255.0 if given is not None else jittered
    return PersonLooks(shirt=pick(shirt, _SHIRTS, 20.0), trousers=pick(trousers, _TROUSERS, 12.0),
                       skin=pick(skin, _SKINS, 8.0), hair=pick(None, _HAIRS, 10.0),
                       shoes=pick(None, ((30, 28, 26), (70, 50, 35), (220, 220, 220)), 8.0),
                       build=build, long_hair=long_hair)


def object_colour(seed: int, key: str, given: Rgb | None) -> np.ndarray:
    if given is not None:
        return np.asarray(given, dtype=np.float32) / 255.0
    rng = stable_rng(seed, f"object:{key}")
    return _jitter(rng, _OBJECTS[int(rng.integers(len(_OBJECTS)))], 20.0)


@dataclass(frozen=True)
class Appearance:
    """Lighting and surface palettes (0..1 RGB) for one seed."""

    light_dir_ned: np.ndarray     # unit vector from a surface towards the key light
    key_light: float              # strength of the directional light
    ambient: float                # light from everywhere
    light_rgb: np.ndarray         # colour of the light
    exposure: float
    floor_rgb: np.ndarray
    grout_rgb: np.ndarray
    tile_m: float
    plank_m: float
    tile_variation: float
    grass_rgb: np.ndarray
    dry_grass_rgb: np.ndarray
    wall_rgb: np.ndarray
    trim_rgb: np.ndarray
    door_rgb: np.ndarray
    ceiling_rgb: np.ndarray
    fence_rgb: np.ndarray
    sky_horizon_rgb: np.ndarray
    sky_zenith_rgb: np.ndarray
    treeline_rgb: np.ndarray
    foliage_rgb: np.ndarray
    shadow_strength: float
    sensor_noise: float

    @classmethod
    def draw(cls, seed: int, environment: str, floor: str) -> "Appearance":
        rng = stable_rng(seed, "appearance")
        outdoor = environment == "outdoor"
        azimuth = rng.uniform(0.0, 2.0 * math.pi)
        elevation = rng.uniform(0.5, 1.2) if outdoor else rng.uniform(0.9, 1.4)
        light_dir = np.array([math.cos(azimuth) * math.cos(elevation),
                              math.sin(azimuth) * math.cos(elevation), -math.sin(elevation)])
        warm = rng.uniform(-1.0, 1.0)
        light_rgb = np.array([1.0 + 0.08 * warm, 1.0, 1.0 - 0.1 * warm], dtype=np.float32)
        floor_base = {
            "tiles": ((200, 195, 185), (170, 175, 180), (150, 120, 100), (225, 225, 220),
                      (120, 125, 135)),
            "concrete": ((150, 150, 145), (170, 165, 155), (125, 128, 130)),
            "wood": ((160, 115, 70), (190, 150, 100), (120, 80, 50)),
            "grass": ((80, 130, 50),),
        }[floor]
        wall = ((225, 222, 210), (200, 210, 220), (230, 215, 190), (190, 200, 185),
                (240, 240, 240), (180, 170, 160))
        def choose(palette, amount=15.0) -> np.ndarray:
            return _jitter(rng, palette[int(rng.integers(len(palette)))], amount)
        return cls(
            light_dir_ned=light_dir.astype(np.float32),
            key_light=float(rng.uniform(0.5, 0.75) if outdoor else rng.uniform(0.25, 0.4)),
            ambient=float(rng.uniform(0.45, 0.6) if outdoor else rng.uniform(0.7, 0.85)),
            light_rgb=light_rgb, exposure=float(rng.uniform(0.85, 1.1)),
            floor_rgb=choose(floor_base, 20.0), grout_rgb=choose(((90, 90, 90), (160, 155, 150))),
            tile_m=float(rng.choice([0.3, 0.4, 0.5, 0.6, 0.8])),
            plank_m=float(rng.uniform(0.12, 0.22)), tile_variation=float(rng.uniform(0.05, 0.3)),
            grass_rgb=choose(((80, 130, 50), (95, 140, 55), (70, 115, 45), (105, 135, 60)), 10.0),
            dry_grass_rgb=choose(((150, 140, 80), (130, 120, 70)), 10.0),
            wall_rgb=choose(wall), trim_rgb=choose(((80, 70, 60), (200, 200, 200), (60, 60, 65))),
            door_rgb=choose(((120, 80, 50), (150, 150, 155), (90, 110, 140), (170, 130, 90))),
            ceiling_rgb=choose(((235, 235, 230), (215, 215, 210)), 8.0),
            fence_rgb=choose(((150, 110, 70), (120, 90, 60), (170, 160, 140)), 12.0),
            sky_horizon_rgb=choose(((200, 215, 230), (220, 220, 215), (190, 205, 225)), 8.0),
            sky_zenith_rgb=choose(((80, 130, 200), (110, 150, 210), (150, 165, 185)), 10.0),
            treeline_rgb=choose(((45, 75, 40), (60, 85, 45)), 8.0),
            foliage_rgb=choose(((60, 110, 40), (45, 95, 35), (80, 120, 45), (55, 100, 60)), 10.0),
            shadow_strength=float(rng.uniform(0.45, 0.7) if outdoor else rng.uniform(0.25, 0.45)),
            sensor_noise=float(rng.uniform(1.0, 4.0)),
        )
