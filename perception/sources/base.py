"""What a camera source is: frames of RGB (and depth, where the camera has it) with timestamps."""
from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from perception.camera import CameraIntrinsics


class CameraReading(NamedTuple):
    """One frame: ``rgb`` H×W×3 uint8 (RGB order), ``depth_m`` H×W float32 z-depth or None, ``t_s``.

    ``t_s`` is on the source's clock (a file's own timeline, a device's timestamps); whoever
    fuses frames with telemetry maps it to the vehicle clock.
    """

    rgb: np.ndarray
    depth_m: np.ndarray | None
    t_s: float


@runtime_checkable
class CameraSource(Protocol):
    """A camera, a recording or a simulator: ``read()`` the next frame, None once there are no more."""

    @property
    def intrinsics(self) -> CameraIntrinsics:
        ...

    def read(self) -> CameraReading | None:
        ...

    def close(self) -> None:
        ...
