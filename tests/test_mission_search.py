"""The search pattern never flies blind: a dark camera holds the vehicle where it is."""
import numpy as np

from mission.perception_loop import frame_blind
from mission.context import Frame


def _frame(rgb_value: int, depth_value: float | None) -> Frame:
    depth = None if depth_value is None else np.full((4, 4), depth_value, dtype=np.float32)
    return Frame(rgb=np.full((4, 4, 3), rgb_value, dtype=np.uint8), depth_m=depth, pose=None, time_s=0.0)


def test_frame_blind_reads_depth_when_there_is_depth_and_the_image_otherwise():
    assert frame_blind(None)
    assert frame_blind(_frame(0, 0.0))          # a dropout: black, no valid depth
    assert frame_blind(_frame(120, 0.0))        # depth camera failed: no valid pixel
    assert not frame_blind(_frame(0, 3.0))      # a dark room the depth still sees
    assert not frame_blind(_frame(90, None))    # an RGB-only camera with a picture
    assert frame_blind(_frame(0, None))         # an RGB-only camera gone black
