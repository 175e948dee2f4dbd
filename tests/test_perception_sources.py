"""Recorded camera sources: a video file and an image folder with depth maps."""
import cv2
import numpy as np
import pytest

from common.errors import InputError
from perception.camera import CameraIntrinsics
from perception.sources import CameraSource, ImageFolderSource, VideoFileSource


def _rgb(index, width=64, height=48):
    """A frame whose colour encodes its index, red on the left half so channel order shows."""
    rgb = np.zeros((height, width, 3), np.uint8)
    rgb[:, : width // 2, 0] = 200
    rgb[:, width // 2:, 2] = 20 * index
    return rgb


def test_video_frames_come_back_in_order_as_rgb_with_file_time(tmp_path):
    path = tmp_path / "flight.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 5.0, (64, 48))
    for index in range(4):
        writer.write(cv2.cvtColor(_rgb(index), cv2.COLOR_RGB2BGR))
    writer.release()

    source = VideoFileSource(path)
    assert isinstance(source, CameraSource)
    assert source.intrinsics == CameraIntrinsics.d455(64, 48)
    readings = []
    while (reading := source.read()) is not None:
        readings.append(reading)
    source.close()
    assert [r.t_s for r in readings] == pytest.approx([0.0, 0.2, 0.4, 0.6])
    assert all(r.depth_m is None for r in readings)
    for index, (rgb, _, _) in enumerate(readings):
        assert abs(int(rgb[:, :32, 0].mean()) - 200) < 8  # red stayed red: converted from BGR
        assert abs(float(rgb[:, 32:, 2].mean()) - 20 * index) < 8


def test_image_folder_pairs_images_with_depth_maps(tmp_path):
    for index in range(3):
        cv2.imwrite(str(tmp_path / f"frame_{index:03d}.png"), cv2.cvtColor(_rgb(index), cv2.COLOR_RGB2BGR))
    np.save(tmp_path / "frame_001.npy", np.full((48, 64), 2.5, np.float32))
    intrinsics = CameraIntrinsics.from_fov(64, 48, 1.2)
    source = ImageFolderSource(tmp_path, intrinsics=intrinsics, fps=4.0)
    assert source.intrinsics is intrinsics and len(source) == 3
    readings = [source.read() for _ in range(3)]
    assert source.read() is None
    assert [r.t_s for r in readings] == [0.0, 0.25, 0.5]
    assert readings[0].depth_m is None and readings[2].depth_m is None
    assert readings[1].depth_m.dtype == np.float32 and float(readings[1].depth_m[10, 10]) == 2.5
    np.testing.assert_array_equal(readings[2].rgb, _rgb(2))


def test_missing_or_bad_recordings_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="video file not found"):
        VideoFileSource(tmp_path / "none.mp4")
    (tmp_path / "junk.mp4").write_bytes(b"junk")
    with pytest.raises(InputError, match="not a video OpenCV can read"):
        VideoFileSource(tmp_path / "junk.mp4")
    with pytest.raises(InputError, match="no images"):
        ImageFolderSource(tmp_path)


def test_depth_map_of_the_wrong_size_names_its_file(tmp_path):
    cv2.imwrite(str(tmp_path / "a.png"), _rgb(0))
    np.save(tmp_path / "a.npy", np.ones((10, 10), np.float32))
    source = ImageFolderSource(tmp_path)
    with pytest.raises(InputError) as error:
        source.read()
    assert str(error.value).startswith(f"{tmp_path / 'a.npy'}: depth map must be a 64×48 float array")


def test_intrinsics_for_another_frame_size_are_refused(tmp_path):
    cv2.imwrite(str(tmp_path / "a.png"), _rgb(0))
    with pytest.raises(InputError, match="frames are 64×48 but the intrinsics are for 640×480"):
        ImageFolderSource(tmp_path, intrinsics=CameraIntrinsics.d455())
