"""YOLO ONNX decoding against a graph that computes its box from the pixels it is fed."""
import numpy as np
import pytest
from onnx import TensorProto, helper

from common.errors import InputError
from perception.detectors import Detector, YoloOnnxDetector
from perception.detectors.letterbox import LetterboxGeometry
from yolo_test_graph import CONSTANT_BOX_CXCYWH, LOW_CONFIDENCE_BOX_CXCYWH, save_red_box_yolo_graph


def _frame_with_red_box(width, height, box_xyxy):
    rgb = np.full((height, width, 3), 40, np.uint8)
    rgb[:, :, 1] = 90  # a green-grey background: not red in any channel order
    x1, y1, x2, y2 = box_xyxy
    rgb[y1:y2, x1:x2] = (255, 0, 0)
    return rgb


@pytest.fixture(scope="module")
def graphs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("yolo")
    return {size: save_red_box_yolo_graph(folder / f"red_{size}.onnx", size) for size in (640, 320)}


# Even box edges keep the 2× downscale (1280×720 → 640, 640×480 → 320) free of blended edge pixels.
@pytest.mark.parametrize("input_size,frame_wh,box", [
    (640, (640, 480), (102, 60, 260, 410)),   # pad 80 rows top and bottom
    (320, (640, 480), (102, 60, 260, 410)),   # scale 0.5, pad 40
    (320, (480, 640), (300, 100, 470, 636)),  # portrait: pad columns instead
    (640, (1280, 720), (900, 200, 1010, 700)),
])
def test_box_computed_from_pixels_comes_back_in_frame_pixels(graphs, input_size, frame_wh, box):
    detector = YoloOnnxDetector(graphs[input_size], input_size=input_size)
    assert isinstance(detector, Detector)
    detections = detector.detect(_frame_with_red_box(*frame_wh, box))
    # The shifted duplicate is suppressed, the class-1 and low-confidence boxes filtered.
    assert len(detections) == 1
    person = detections[0]
    assert person.class_id == 0 and person.confidence == pytest.approx(0.9)
    np.testing.assert_allclose(person.box_xyxy_px, box, atol=1.0)


def test_constant_box_maps_through_letterbox(graphs):
    detector = YoloOnnxDetector(graphs[320], input_size=320, class_ids=None)
    detections = detector.detect(_frame_with_red_box(640, 480, (102, 60, 260, 410)))
    class_one = [d for d in detections if d.class_id == 1]
    assert len(class_one) == 1 and class_one[0].confidence == pytest.approx(0.85)
    cx, cy, w, h = CONSTANT_BOX_CXCYWH
    # Input 320 for a 640×480 frame: scale 0.5, 40 rows of padding on top.
    expected = np.array([cx - w / 2, cy - h / 2 - 40, cx + w / 2, cy + h / 2 - 40]) / 0.5
    expected[1] = max(expected[1], 0.0)  # the box starts in the padding: clipped to the frame
    np.testing.assert_allclose(class_one[0].box_xyxy_px, expected, atol=1e-3)


def test_boxes_are_clipped_to_the_frame(graphs):
    # The constant class-1 box reaches into the top padding: clipped at v = 0.
    detector = YoloOnnxDetector(graphs[640], input_size=640, class_ids=(1,))
    (box,) = [d.box_xyxy_px for d in detector.detect(_frame_with_red_box(640, 480, (102, 60, 260, 410)))]
    assert box[1] == 0.0 and box[3] == pytest.approx(100.0 - 80.0)


def test_nms_and_confidence_threshold_are_applied(graphs):
    rgb = _frame_with_red_box(640, 480, (102, 60, 260, 410))
    loose_nms = YoloOnnxDetector(graphs[640], iou_threshold=0.99).detect(rgb)
    assert [d.confidence for d in loose_nms] == pytest.approx([0.9, 0.6])
    low_threshold = YoloOnnxDetector(graphs[640], conf_threshold=0.15).detect(rgb)
    assert [d.confidence for d in low_threshold] == pytest.approx([0.9, 0.2])
    cx, cy, w, h = LOW_CONFIDENCE_BOX_CXCYWH
    np.testing.assert_allclose(low_threshold[1].box_xyxy_px, [cx - w / 2, cy - h / 2 - 80, cx + w / 2, cy + h / 2 - 80])


def test_frame_without_person_gives_nothing(graphs):
    # With no red pixels the graph's computed box is degenerate (negative size): dropped.
    rgb = _frame_with_red_box(640, 480, (0, 0, 0, 0))
    assert YoloOnnxDetector(graphs[640]).detect(rgb) == []


def test_bgr_frame_is_not_read_as_rgb(graphs):
    # The same frame in BGR order has a blue box, which the graph does not report.
    bgr = _frame_with_red_box(640, 480, (102, 60, 260, 410))[:, :, ::-1].copy()
    assert YoloOnnxDetector(graphs[640]).detect(bgr) == []


def test_letterbox_geometry_matches_ultralytics_rounding():
    geometry = LetterboxGeometry(640, 641, 479)  # odd padding: the extra pixel goes bottom/right
    assert geometry.resized_wh == (640, 478)
    assert geometry.pad_left_top == (0, 81)


def test_missing_model_is_one_line_input_error(tmp_path):
    with pytest.raises(InputError) as error:
        YoloOnnxDetector(tmp_path / "nope.onnx")
    assert str(error.value) == f"{tmp_path / 'nope.onnx'}: model file not found"


def test_unreadable_model_is_one_line_input_error(tmp_path):
    garbage = tmp_path / "garbage.onnx"
    garbage.write_bytes(b"\x00not an onnx model\xff" * 10)
    with pytest.raises(InputError) as error:
        YoloOnnxDetector(garbage)
    message = str(error.value)
    assert message.startswith(f"{garbage}: not a readable ONNX model") and "\n" not in message


def test_model_with_wrong_output_layout_is_rejected(tmp_path):
    graph = helper.make_graph(
        [helper.make_node("ReduceMean", ["images"], ["pooled"], axes=[2, 3], keepdims=0)], "classifier",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, 64, 64])],
        [helper.make_tensor_value_info("pooled", TensorProto.FLOAT, [1, 3])])
    path = tmp_path / "classifier.onnx"
    path.write_bytes(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]).SerializeToString())
    with pytest.raises(InputError, match="expected 1×\\(4\\+classes\\)×N"):
        YoloOnnxDetector(path, input_size=64)


def test_input_size_the_model_was_not_exported_for_is_refused(graphs):
    # OpenCV itself would broadcast the mismatch away and return meaningless boxes.
    with pytest.raises(InputError, match="model was exported for 640×640 input, not 320"):
        YoloOnnxDetector(graphs[640], input_size=320)



def _raw_output(num_classes, rows):
    """A ``1×(4+nc)×N`` output: each row is (cx, cy, w, h, class id, score)."""
    output = np.zeros((1, 4 + num_classes, len(rows)), np.float32)
    for n, (cx, cy, w, h, class_id, score) in enumerate(rows):
        output[0, :4, n] = (cx, cy, w, h)
        output[0, 4 + class_id, n] = score
    return output


@pytest.mark.parametrize("num_classes", [80, 1])
def test_coco_and_person_only_outputs_decode_alike(graphs, num_classes):
    # A COCO export has 84 rows (person = class 0), a person-only one 5; people come out the same.
    detector = YoloOnnxDetector(graphs[320], input_size=320)
    rows = [(100, 120, 40, 80, 0, 0.8)]
    if num_classes == 80:
        rows.append((200, 120, 40, 40, 56, 0.9))  # a chair: not a person
    detections = detector.decode(_raw_output(num_classes, rows), LetterboxGeometry(320, 640, 480))
    assert len(detections) == 1 and detections[0].class_id == 0
    np.testing.assert_allclose(detections[0].box_xyxy_px, [160, 80, 240, 240])


def test_model_input_size_comes_from_the_model(graphs):
    assert YoloOnnxDetector(graphs[320]).input_size == 320
    assert YoloOnnxDetector(graphs[640]).input_size == 640
