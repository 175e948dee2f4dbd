"""Which camera source a ``--camera`` argument names.

- ``realsense`` or ``realsense:SERIAL``: an Intel RealSense (colour + aligned depth);
- ``/dev/videoN`` or a bare device index ``N``: a V4L2 camera through OpenCV;
- a folder: its images in name order (with depth maps beside them);
- a file: a video OpenCV can decode.
"""
from __future__ import annotations

from pathlib import Path

from common.errors import InputError
from perception.sources.base import CameraSource

SPEC_HELP = "a video file, a folder of frames, a V4L2 device (/dev/video0 or 0) or realsense[:SERIAL]"


def open_camera(spec: str) -> CameraSource:
    """The opened source ``spec`` names; :class:`InputError` (one line) when it cannot be opened."""
    from perception.sources.files import ImageFolderSource, VideoFileSource

    if spec == "realsense" or spec.startswith("realsense:"):
        from perception.sources.realsense import RealSenseSource
        return RealSenseSource(serial=spec.partition(":")[2] or None)
    if spec.startswith("/dev/video") or spec.isdigit():
        from perception.sources.device import DeviceSource
        return DeviceSource(int(spec) if spec.isdigit() else spec)
    path = Path(spec)
    if path.is_dir():
        return ImageFolderSource(path)
    if path.is_file():
        return VideoFileSource(path)
    raise InputError(f"no camera source at {spec!r} ({SPEC_HELP})", field="--camera")
