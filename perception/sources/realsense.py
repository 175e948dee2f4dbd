"""An Intel RealSense camera (D455 and kin) through pyrealsense2: RGB with depth aligned to it.

Needs the ``realsense`` extra (``pip install -e '.[realsense]'``); it is imported only when a
RealSense source is opened. Depth is aligned to the colour stream, so both share the colour
camera's intrinsics, which the device reports from its factory calibration; depth is converted
from the device's units to metres (0 where the camera has no depth). Frames are timed with the
device's own timestamps.
"""
from __future__ import annotations

import importlib

import numpy as np

from common.errors import InputError
from perception.camera import CameraIntrinsics
from perception.sources.base import CameraReading

_FRAME_TIMEOUT_MS = 2000


def _pyrealsense2():
    try:
        return importlib.import_module("pyrealsense2")
    except ImportError:
        raise InputError("pyrealsense2 is not installed; install the RealSense extra: "
                         "pip install -e '.[realsense]'", field="--camera") from None


class RealSenseSource:
    """Colour and aligned depth of a RealSense camera (the first one found, or ``serial``)."""

    def __init__(self, serial: str | None = None, width: int = 640, height: int = 480, fps: int = 30) -> None:
        rs = _pyrealsense2()
        self.serial = serial
        config = rs.config()
        if serial:
            config.enable_device(serial)
        config.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
        config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
        self._pipeline = rs.pipeline()
        try:
            profile = self._pipeline.start(config)
        except RuntimeError as error:
            which = f"RealSense {serial}" if serial else "a RealSense camera"
            raise InputError(f"cannot start {which} at {width}×{height} {fps} fps "
                             f"({' '.join(str(error).split())})", field="--camera") from None
        self._depth_scale_m = float(profile.get_device().first_depth_sensor().get_depth_scale())
        self._align = rs.align(rs.stream.color)
        k = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self._intrinsics = CameraIntrinsics(int(k.width), int(k.height), float(k.fx), float(k.fy),
                                            float(k.ppx), float(k.ppy))

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self._intrinsics

    def read(self) -> CameraReading | None:
        try:
            frames = self._pipeline.wait_for_frames(_FRAME_TIMEOUT_MS)
        except RuntimeError:
            return None  # no frame within the timeout: the camera stopped
        aligned = self._align.process(frames)
        colour, depth = aligned.get_color_frame(), aligned.get_depth_frame()
        if not colour or not depth:
            return None
        rgb = np.asanyarray(colour.get_data()).copy()
        depth_m = np.asanyarray(depth.get_data()).astype(np.float32) * self._depth_scale_m
        return CameraReading(rgb, depth_m, float(frames.get_timestamp()) / 1000.0)

    def close(self) -> None:
        try:
            self._pipeline.stop()
        except RuntimeError:
            pass  # already stopped
