"""Camera sources: where frames come from (recordings, V4L2 devices, RealSense; the simulator elsewhere)."""
from perception.sources.base import CameraReading, CameraSource
from perception.sources.device import DeviceSource
from perception.sources.files import ImageFolderSource, VideoFileSource
from perception.sources.spec import open_camera

__all__ = ["CameraReading", "CameraSource", "DeviceSource", "ImageFolderSource", "VideoFileSource", "open_camera"]
