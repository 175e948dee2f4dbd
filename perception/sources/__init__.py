"""Camera sources: where frames come from (recordings here; devices and the simulator elsewhere)."""
from perception.sources.base import CameraReading, CameraSource
from perception.sources.files import ImageFolderSource, VideoFileSource

__all__ = ["CameraReading", "CameraSource", "ImageFolderSource", "VideoFileSource"]
