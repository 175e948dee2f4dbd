"""Rendered frames with person ground truth, from random worlds, for training and testing detectors.

Each world of a split is drawn by :func:`sim.generate.random_world` from the seed
``(DETECTOR_SEED_KEY, seed, split index, world index)``, cycling through the families, and
seen from ``frames_per_world`` random viewpoints (:func:`sim.viewpoints.random_viewpoint`: many
altitudes, pitches and distances, mostly aimed at someone) at random times, so people walk and
hide behind occluders. Train, val and test worlds come from different seeds: a detector tested
on ``test`` has never seen those worlds, their looks or their people.

A person is *labelled* (a box a detector should find) when enough of them is visible and their
visible box is big enough; people who project into the frame but are mostly hidden are neither
labelled nor counted as false positives when found (see :func:`labelled`).
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from perception.camera import CameraIntrinsics
from sim.generate import FAMILIES, random_world
from sim.ground_truth import PersonBox
from sim.render import Frame, Renderer
from sim.viewpoints import random_viewpoint

SPLITS = ("train", "val", "test")
# Keeps detector worlds apart from the planner's, which are drawn from (seed, split, index).
DETECTOR_SEED_KEY = 7_000
# How much of a person must show, and how big the seen part must be, to be a label.
MIN_LABEL_VISIBLE_FRACTION = 0.2
MIN_LABEL_BOX_PX = 4.0
# People walk along their paths; a random time in this window shows them anywhere on it.
_TIME_WINDOW_S = 120.0


@dataclass(frozen=True)
class DetectorFrame:
    """One rendered frame of a split: the frame, the world's family and indices that name it."""

    frame: Frame
    family: str
    world_index: int
    view_index: int

    @property
    def name(self) -> str:
        return f"w{self.world_index:05d}_v{self.view_index:02d}"


def labelled(person: PersonBox) -> bool:
    """Whether a detector should report ``person``: at least a fifth visible, the seen part at
    least a few pixels across. Its label box is ``visible_box_xyxy_px`` (what the camera sees)."""
    box = person.visible_box_xyxy_px
    if box is None or person.visible_fraction < MIN_LABEL_VISIBLE_FRACTION:
        return False
    return bool(min(box[2] - box[0], box[3] - box[1]) >= MIN_LABEL_BOX_PX)


def split_frames(split: str, count: int, seed: int = 0, frames_per_world: int = 8,
                 width: int = 640, height: int = 480) -> Iterator[DetectorFrame]:
    """``count`` frames of ``split`` at ``width`` × ``height`` (D455-like field of view), in order."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; expected one of {', '.join(SPLITS)}")
    intrinsics = CameraIntrinsics.d455(width, height)
    produced, world_index = 0, 0
    while produced < count:
        rng = np.random.default_rng([DETECTOR_SEED_KEY, seed, SPLITS.index(split), world_index])
        family = FAMILIES[world_index % len(FAMILIES)]
        try:
            world = random_world(rng, family)
        except RuntimeError:
            world = None  # the generator found no room for this layout: the next world will do
        if world is not None:
            renderer = Renderer(world, intrinsics=intrinsics, seed=int(rng.integers(2**31)))
            for view_index in range(min(frames_per_world, count - produced)):
                t_s = float(rng.uniform(0.0, _TIME_WINDOW_S))
                pose = random_viewpoint(rng, world, t_s)
                yield DetectorFrame(renderer.render(pose, t_s), family, world_index, view_index)
                produced += 1
        world_index += 1
