"""Faults of the simulated camera and detector: dropouts, missed people, false positives.

:class:`CameraFaults` wraps a dry run's capture function ``(camera pose, vehicle time) ->
capture`` where a capture has ``rgb``, ``depth_m`` and ``people`` (the renderer's ground-truth
boxes, which the oracle detector reads). In a dropout window the camera delivers a black frame
with no depth and nobody in it; otherwise each person is dropped from the ground truth with
``miss_probability`` and a Poisson number of person-shaped false boxes is added. With a
drifting position estimate the frame is rendered where the vehicle really is, not where the
autopilot believes it is: the camera sees the world, not the estimate.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

FALSE_POSITIVE_NAME = "false positive"


@dataclass(frozen=True)
class FalseBox:
    """A person-shaped box where there is nobody (reads like the renderer's ``PersonBox``)."""

    box_xyxy_px: np.ndarray
    name: str = FALSE_POSITIVE_NAME
    role: str = ""
    visible_fraction: float = 1.0
    distance_m: float = float("nan")


class CameraFaults:
    def __init__(self, dropouts_s: Sequence[tuple[float, float]] = (), miss_probability: float = 0.0,
                 false_positives_per_frame: float = 0.0, seed: int = 0) -> None:
        self.dropouts_s = tuple(dropouts_s)
        self.miss_probability = miss_probability
        self.false_positives_per_frame = false_positives_per_frame
        self._rng = np.random.default_rng(seed)
        self.frames_dropped = 0

    def in_dropout(self, t_s: float) -> bool:
        return any(start <= t_s < end for start, end in self.dropouts_s)

    def wrap(self, capture: Callable[[Any, float], Any],
             estimate_error_ned: Callable[[], np.ndarray] | None = None) -> Callable[[Any, float], Any]:
        """``capture`` with these faults; ``estimate_error_ned()`` = true minus estimated position."""
        def faulty_capture(pose: Any, t_s: float) -> Any:
            if estimate_error_ned is not None:
                error_ned = np.asarray(estimate_error_ned(), dtype=float)
                if np.any(error_ned != 0.0):
                    pose = dataclasses.replace(pose, position_ned=np.asarray(pose.position_ned) + error_ned)
            shot = capture(pose, t_s)
            return self.apply(shot, t_s)
        return faulty_capture

    def apply(self, shot: Any, t_s: float) -> Any:
        """One capture with the faults due at ``t_s``."""
        if self.in_dropout(t_s):
            self.frames_dropped += 1
            depth = None if shot.depth_m is None else np.zeros_like(shot.depth_m)
            return dataclasses.replace(shot, rgb=np.zeros_like(shot.rgb), depth_m=depth, people=())
        if shot.people is None:      # a real camera: no ground truth to corrupt
            return shot
        # Draw for every person whether or not it is used, so the streams stay aligned across runs.
        keep = self._rng.random(len(shot.people)) >= self.miss_probability
        people = [person for person, kept in zip(shot.people, keep) if kept]
        height, width = shot.rgb.shape[:2]
        for _ in range(self._rng.poisson(self.false_positives_per_frame)):
            box_h = self._rng.uniform(0.15, 0.5) * height
            box_w = box_h * self._rng.uniform(0.3, 0.5)
            u0 = self._rng.uniform(0.0, max(width - box_w, 1.0))
            v0 = self._rng.uniform(0.0, max(height - box_h, 1.0))
            people.append(FalseBox(np.array([u0, v0, u0 + box_w, v0 + box_h])))
        return dataclasses.replace(shot, people=tuple(people))
