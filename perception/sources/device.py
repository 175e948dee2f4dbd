"""A live camera through OpenCV's ``VideoCapture``: a V4L2 device such as ``/dev/video0``.

A UVC camera reports no calibration, so the intrinsics are the ones given (from a calibration)
or, without them, the D455-like field of view at the size the device delivers. Frames are timed
on the monotonic clock when they are read.
"""
from __future__ import annotations

import time

import cv2

from common.errors import InputError
from perception.camera import CameraIntrinsics
from perception.sources.base import CameraReading

_OPEN_TRIES = 5  # a device that has just been opened often returns a few empty frames


class DeviceSource:
    """Frames of a camera device (a path like ``/dev/video0`` or an index like 0)."""

    def __init__(self, device: str | int, width: int = 640, height: int = 480, fps: float = 30.0,
                 intrinsics: CameraIntrinsics | None = None) -> None:
        self.device = device
        name = f"/dev/video{device}" if isinstance(device, int) else str(device)
        # OpenCV logs its own warnings on a failed open; the one error line below says it all.
        log_level = cv2.utils.logging.getLogLevel()
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
        try:
            self._capture = cv2.VideoCapture(device, cv2.CAP_V4L2)
        finally:
            cv2.utils.logging.setLogLevel(log_level)
        if not self._capture.isOpened():
            raise InputError("cannot open the camera device (is it connected, and free?)", file=name)
        self._capture.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        self._capture.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        self._capture.set(cv2.CAP_PROP_FPS, fps)
        first = None
        for _ in range(_OPEN_TRIES):
            ok, bgr = self._capture.read()
            if ok and bgr is not None:
                first = bgr
                break
        if first is None:
            self._capture.release()
            raise InputError("the camera device gives no frames", file=name)
        frame_h, frame_w = first.shape[:2]
        if intrinsics is None:
            intrinsics = CameraIntrinsics.d455(frame_w, frame_h)
        elif (intrinsics.width, intrinsics.height) != (frame_w, frame_h):
            self._capture.release()
            raise InputError(f"the device delivers {frame_w}×{frame_h} but the intrinsics are for "
                             f"{intrinsics.width}×{intrinsics.height}", file=name)
        self._intrinsics = intrinsics
        self._pending = first  # the frame read to check the device is the first one returned

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self._intrinsics

    def read(self) -> CameraReading | None:
        t_s = time.monotonic()
        if self._pending is not None:
            bgr, self._pending = self._pending, None
        else:
            ok, bgr = self._capture.read()
            if not ok or bgr is None:
                return None
        return CameraReading(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), None, t_s)

    def close(self) -> None:
        self._capture.release()
