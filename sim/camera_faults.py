"""Faults of the simulated camera: dropouts, and the view from where the vehicle really is.

:class:`CameraFaults` wraps a dry run's capture function ``(camera pose, vehicle time) ->
capture`` where a capture has ``rgb``, ``depth_m`` and ``people`` (the renderer's ground-truth
boxes). In a dropout window the camera delivers a black frame with no depth and nobody in it.
With a drifting position estimate the frame is rendered where the vehicle really is, not where
the autopilot believes it is: the camera sees the world, not the estimate. (Detector misses and
false positives belong to the detector: see ``FaultPlan.oracle_noise``.)
"""
from __future__ import annotations

import dataclasses
from typing import Any, Callable, Sequence

import numpy as np


class CameraFaults:
    def __init__(self, dropouts_s: Sequence[tuple[float, float]] = ()) -> None:
        self.dropouts_s = tuple(dropouts_s)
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
            return self.apply(capture(pose, t_s), t_s)
        return faulty_capture

    def apply(self, shot: Any, t_s: float) -> Any:
        """One capture with the faults due at ``t_s``."""
        if not self.in_dropout(t_s):
            return shot
        self.frames_dropped += 1
        depth = None if shot.depth_m is None else np.zeros_like(shot.depth_m)
        return dataclasses.replace(shot, rgb=np.zeros_like(shot.rgb), depth_m=depth, people=())
