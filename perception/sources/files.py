"""Camera sources that replay recordings: a video file, or a folder of images (with depth maps).

A video has no depth. In an image folder, an image ``NAME.png`` (or ``.jpg``) may have a depth
map ``NAME.npy`` beside it (or in ``depth_dir``): H×W z-depth in metres, 0 or NaN for none.
Frames are timed ``index / fps`` from 0. Without explicit intrinsics the D455-like camera at
the frame's size is assumed.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from common.errors import InputError
from perception.camera import CameraIntrinsics
from perception.sources.base import CameraReading

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


class VideoFileSource:
    """Frames of a video file OpenCV can decode, in order."""

    def __init__(self, path: str | Path, intrinsics: CameraIntrinsics | None = None,
                 fps: float | None = None) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise InputError("video file not found", file=self.path)
        self._capture = cv2.VideoCapture(str(self.path))
        if not self._capture.isOpened():
            raise InputError("not a video OpenCV can read", file=self.path)
        width = int(self._capture.get(cv2.CAP_PROP_FRAME_WIDTH))
        height = int(self._capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
        self._intrinsics = _checked_intrinsics(intrinsics, width, height, self.path)
        container_fps = float(self._capture.get(cv2.CAP_PROP_FPS))
        self.fps = float(fps) if fps else (container_fps if container_fps > 0 else 30.0)
        self._index = 0

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self._intrinsics

    def read(self) -> CameraReading | None:
        ok, bgr = self._capture.read()
        if not ok:
            return None
        reading = CameraReading(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), None, self._index / self.fps)
        self._index += 1
        return reading

    def close(self) -> None:
        self._capture.release()


class ImageFolderSource:
    """The images of a folder in name order, each with its depth map where there is one."""

    def __init__(self, folder: str | Path, intrinsics: CameraIntrinsics | None = None, fps: float = 10.0,
                 depth_dir: str | Path | None = None) -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise InputError("image folder not found", file=self.folder)
        self._images = sorted(p for p in self.folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self._images:
            raise InputError(f"no images ({', '.join(IMAGE_SUFFIXES)}) in the folder", file=self.folder)
        self.depth_dir = Path(depth_dir) if depth_dir is not None else self.folder
        first = _read_rgb(self._images[0])
        self._intrinsics = _checked_intrinsics(intrinsics, first.shape[1], first.shape[0], self._images[0])
        self.fps = float(fps)
        self._index = 0

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self._intrinsics

    def __len__(self) -> int:
        return len(self._images)

    def read(self) -> CameraReading | None:
        if self._index >= len(self._images):
            return None
        path = self._images[self._index]
        rgb = _read_rgb(path)
        size = (self._intrinsics.height, self._intrinsics.width)
        if rgb.shape[:2] != size:
            raise InputError(f"image is {rgb.shape[1]}×{rgb.shape[0]}, the camera {size[1]}×{size[0]}",
                             file=path)
        reading = CameraReading(rgb, self._read_depth(path.stem, size), self._index / self.fps)
        self._index += 1
        return reading

    def close(self) -> None:
        self._index = len(self._images)

    def _read_depth(self, stem: str, size: tuple[int, int]) -> np.ndarray | None:
        path = self.depth_dir / f"{stem}.npy"
        if not path.is_file():
            return None
        try:
            depth_m = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as error:
            raise InputError(f"not a readable .npy depth map ({error})", file=path) from None
        if depth_m.shape != size or not np.issubdtype(depth_m.dtype, np.floating):
            raise InputError(f"depth map must be a {size[1]}×{size[0]} float array in metres, "
                             f"got {depth_m.dtype} {depth_m.shape}", file=path)
        return depth_m.astype(np.float32, copy=False)


def _read_rgb(path: Path) -> np.ndarray:
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise InputError("not an image OpenCV can read", file=path)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def _checked_intrinsics(intrinsics: CameraIntrinsics | None, width: int, height: int,
                        path: Path) -> CameraIntrinsics:
    if intrinsics is None:
        return CameraIntrinsics.d455(width, height)
    if (intrinsics.width, intrinsics.height) != (width, height):
        raise InputError(f"frames are {width}×{height} but the intrinsics are for "
                         f"{intrinsics.width}×{intrinsics.height}", file=path)
    return intrinsics
