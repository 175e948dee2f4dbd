"""YOLO (v8/11 detection head) ONNX models run with OpenCV's DNN module.

The model is expected in the layout ``ultralytics export format=onnx nms=False`` writes:

- input ``1×3×S×S`` float32, RGB, values 0..1, the frame letterboxed into the square;
- output ``1×(4+nc)×N``: for each of N candidates the rows ``cx, cy, w, h`` in input pixels,
  then ``nc`` class scores that are already sigmoid-activated; no NMS inside the graph.

Decoding follows ultralytics' ``non_max_suppression``: each candidate takes its best class,
candidates below ``conf_threshold`` or outside ``class_ids`` are dropped, then class-aware NMS.
Any number of classes works: a COCO export (80, person = 0) or a person-only one (1).

Without an explicit ``input_size`` the model says its own: the input's fixed size, or for a
model exported with dynamic axes the ``imgsz`` ultralytics writes into the ONNX metadata.
"""
from __future__ import annotations

import ast
import re
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import onnx

from common.errors import InputError
from perception.detectors.base import PERSON_CLASS_ID, Detection, clip_boxes_xyxy
from perception.detectors.letterbox import LetterboxGeometry, letterbox

MAX_DETECTIONS = 300
# The input size of a model with dynamic axes that does not name one.
DEFAULT_INPUT_SIZE = 640
# The person detector the project ships (trained by ``humandiffusion train-detector``).
SHIPPED_WEIGHTS_ONNX = Path(__file__).resolve().parents[1] / "weights" / "yolo11n_person.onnx"


class YoloOnnxDetector:
    """People (or any COCO classes) from a YOLO ONNX model; see the module docstring for the layout."""

    def __init__(self, model_path: str | Path = SHIPPED_WEIGHTS_ONNX, input_size: int | None = None,
                 conf_threshold: float = 0.25, iou_threshold: float = 0.45,
                 class_ids: Sequence[int] | None = (PERSON_CLASS_ID,)) -> None:
        self.model_path = Path(model_path)
        self.conf_threshold = float(conf_threshold)
        self.iou_threshold = float(iou_threshold)
        self.class_ids = None if class_ids is None else tuple(int(c) for c in class_ids)
        self._net = _read_net(self.model_path)
        self.input_size = self._checked_input_size(input_size)
        self._check_output_layout()

    def detect(self, rgb: np.ndarray) -> list[Detection]:
        """Detections in ``rgb`` (H×W×3 uint8, RGB), boxes in its pixels, best first."""
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"expected an H×W×3 RGB image, got shape {rgb.shape}")
        image, geometry = letterbox(rgb, self.input_size)
        return self.decode(self._forward(image), geometry)

    def decode(self, output: np.ndarray, geometry: LetterboxGeometry) -> list[Detection]:
        """Detections from the raw ``1×(4+nc)×N`` output of a frame letterboxed with ``geometry``."""
        candidates = np.asarray(output, dtype=np.float32)[0].T  # N × (4 + nc)
        scores = candidates[:, 4:]
        class_ids = scores.argmax(axis=1)
        confidences = scores[np.arange(len(scores)), class_ids]
        # Degenerate boxes (no width or height) say nothing about where anything is.
        keep = (confidences >= self.conf_threshold) & (candidates[:, 2] > 0) & (candidates[:, 3] > 0)
        if self.class_ids is not None:
            keep &= np.isin(class_ids, self.class_ids)
        candidates, class_ids, confidences = candidates[keep], class_ids[keep], confidences[keep]
        if len(candidates) == 0:
            return []

        cx, cy, w, h = candidates[:, 0], candidates[:, 1], candidates[:, 2], candidates[:, 3]
        boxes_xywh_input = np.stack([cx - w / 2, cy - h / 2, w, h], axis=1)
        kept = cv2.dnn.NMSBoxesBatched(boxes_xywh_input.tolist(), confidences.tolist(), class_ids.tolist(),
                                       self.conf_threshold, self.iou_threshold)
        kept = np.asarray(kept, dtype=int).reshape(-1)
        kept = kept[np.argsort(-confidences[kept], kind="stable")][:MAX_DETECTIONS]

        boxes_xyxy_input = np.column_stack([boxes_xywh_input[kept, :2],
                                            boxes_xywh_input[kept, :2] + boxes_xywh_input[kept, 2:]])
        boxes_xyxy_px = clip_boxes_xyxy(geometry.to_frame(boxes_xyxy_input),
                                        geometry.frame_width, geometry.frame_height)
        # A box that lies wholly in the padding has nothing left once clipped to the frame.
        return [Detection(box, float(confidences[i]), int(class_ids[i]))
                for box, i in zip(boxes_xyxy_px, kept) if box[2] > box[0] and box[3] > box[1]]

    def _forward(self, image: np.ndarray) -> np.ndarray:
        # The letterboxed image is already S×S and RGB: the blob only scales to 0..1 and goes CHW.
        blob = cv2.dnn.blobFromImage(image, scalefactor=1.0 / 255.0, swapRB=False)
        self._net.setInput(blob)
        return self._net.forward()

    def _checked_input_size(self, input_size: int | None) -> int:
        """The asked input size, or the model's own; refuse one the graph was not exported for:
        OpenCV would run it regardless, broadcasting mismatched shapes into boxes that mean nothing."""
        try:
            model = onnx.load(str(self.model_path), load_external_data=False)
        except Exception as error:  # onnx raises protobuf's DecodeError and others; all mean "unreadable"
            raise InputError(f"not a readable ONNX model ({type(error).__name__})",
                             file=self.model_path) from None
        graph = model.graph
        initializers = {tensor.name for tensor in graph.initializer}
        inputs = [value for value in graph.input if value.name not in initializers]
        if len(inputs) != 1:
            raise InputError(f"model has {len(inputs)} inputs, expected one image input",
                             file=self.model_path)
        dims = [d.dim_value if d.HasField("dim_value") else None
                for d in inputs[0].type.tensor_type.shape.dim]
        if len(dims) != 4 or dims[1] not in (3, None):
            raise InputError(f"model input has shape {dims}, expected 1×3×S×S", file=self.model_path)
        fixed = {d for d in dims[2:] if d is not None}
        if input_size is None:
            return fixed.pop() if len(fixed) == 1 else _metadata_imgsz(model) or DEFAULT_INPUT_SIZE
        if fixed and fixed != {int(input_size)}:
            raise InputError(f"model was exported for {dims[2]}×{dims[3]} input, not {input_size}",
                             file=self.model_path)
        return int(input_size)

    def _check_output_layout(self) -> None:
        """Run the model once on a grey input so a wrong kind of model fails here, not mid-flight."""
        grey = np.full((self.input_size, self.input_size, 3), 114, np.uint8)
        try:
            output = self._forward(grey)
        except cv2.error as error:
            raise InputError(f"model does not run with a 1×3×{self.input_size}×{self.input_size} input "
                             f"({_cv_message(error)})", file=self.model_path) from None
        if output.ndim != 3 or output.shape[0] != 1 or output.shape[1] < 5:
            raise InputError(f"model output has shape {tuple(output.shape)}, expected 1×(4+classes)×N "
                             "(a YOLO detection export without NMS)", file=self.model_path)


def _read_net(model_path: Path) -> cv2.dnn.Net:
    if not model_path.is_file():
        raise InputError("model file not found", file=model_path)
    try:
        net = cv2.dnn.readNetFromONNX(str(model_path))
    except cv2.error as error:
        raise InputError(f"not a readable ONNX model ({_cv_message(error)})", file=model_path) from None
    if net.empty():
        raise InputError("not a readable ONNX model", file=model_path)
    return net


def _metadata_imgsz(model: onnx.ModelProto) -> int | None:
    """The square ``imgsz`` ultralytics records in an export's metadata (``[320, 320]``), if any."""
    for prop in model.metadata_props:
        if prop.key == "imgsz":
            try:
                size = ast.literal_eval(prop.value)
            except (ValueError, SyntaxError):
                return None
            sizes = {int(v) for v in (size if isinstance(size, (list, tuple)) else [size])}
            return sizes.pop() if len(sizes) == 1 else None
    return None


def _cv_message(error: Exception) -> str:
    """The human part of an OpenCV error (it also carries the C++ source path and function)."""
    text = " ".join(str(error).split())
    match = re.search(r"error: \([^)]*\) (.*?)(?: in function '[^']*')?$", text)
    return match.group(1) if match else text
