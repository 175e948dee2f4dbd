"""A tiny ONNX graph in the YOLO-11 export layout whose one real box is *computed from the input*.

The graph finds the pure-red pixels of its input (RGB, 0..1: R - G - B == 1) and reports their
bounding box as a person. A decoder that letterboxes with the wrong scale or padding, feeds BGR
or 0..255 values, or maps boxes back wrongly therefore gets the box wrong or no box at all.

Output ``1×(4+3)×4`` (rows cx, cy, w, h in input pixels, then 3 sigmoid class scores):

0. the red box, person 0.9
1. the red box shifted by (+3, +3) px, person 0.6 — NMS must suppress it
2. ``CONSTANT_BOX_CXCYWH``, class 1 at 0.85 — the class filter must drop it
3. ``CONSTANT_BOX_CXCYWH`` moved, person 0.2 — below the default confidence threshold
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

NUM_CLASSES = 3
CONSTANT_BOX_CXCYWH = (100.0, 60.0, 40.0, 80.0)
LOW_CONFIDENCE_BOX_CXCYWH = (200.0, 150.0, 30.0, 30.0)


def _const(name: str, value) -> onnx.TensorProto:
    return numpy_helper.from_array(np.asarray(value, dtype=np.float32), name)


def build_red_box_yolo_graph(input_size: int) -> onnx.ModelProto:
    size = input_size
    inits = [
        _const("w_red", np.array([1.0, -1.0, -1.0]).reshape(1, 3, 1, 1)),
        _const("one", [1.0]), _const("four", [4.0]), _const("half", [0.5]), _const("sharp", [1000.0]),
        _const("zero", [0.0]), _const("far", [1e4]),
        _const("idx_x", np.arange(size).reshape(1, 1, 1, size)),
        _const("idx_y", np.arange(size).reshape(1, 1, size, 1)),
        # xyxy → cxcywh
        _const("to_cxcywh", [[0.5, 0, 0.5, 0], [0, 0.5, 0, 0.5], [-1, 0, 1, 0], [0, -1, 0, 1]]),
        _const("shift", np.array([3.0, 3.0, 0.0, 0.0]).reshape(1, 4, 1)),
        _const("scores_computed", np.array([[0.9, 0.6], [0.0, 0.0], [0.0, 0.0]]).reshape(1, 3, 2)),
        _const("constant_columns", np.array([
            [CONSTANT_BOX_CXCYWH[0], LOW_CONFIDENCE_BOX_CXCYWH[0]],
            [CONSTANT_BOX_CXCYWH[1], LOW_CONFIDENCE_BOX_CXCYWH[1]],
            [CONSTANT_BOX_CXCYWH[2], LOW_CONFIDENCE_BOX_CXCYWH[2]],
            [CONSTANT_BOX_CXCYWH[3], LOW_CONFIDENCE_BOX_CXCYWH[3]],
            [0.1, 0.2], [0.85, 0.0], [0.0, 0.0]]).reshape(1, 7, 2)),
        numpy_helper.from_array(np.array([1, 4, 1], np.int64), "shape_141"),
    ]
    node = helper.make_node
    nodes = [
        # redness = R - G - B; mask = relu(1 - 4 |redness - 1|) is 1 only for pure red in 0..1.
        node("Conv", ["images", "w_red"], ["redness"]),
        node("Sub", ["redness", "one"], ["off"]), node("Abs", ["off"], ["abs_off"]),
        node("Mul", ["abs_off", "four"], ["abs_off4"]), node("Sub", ["one", "abs_off4"], ["mask_raw"]),
        node("Relu", ["mask_raw"], ["mask"]),
        node("ReduceMax", ["mask"], ["col_profile"], axes=[2], keepdims=1),
        node("ReduceMax", ["mask"], ["row_profile"], axes=[3], keepdims=1),
    ]
    for axis, profile, idx in (("x", "col_profile", "idx_x"), ("y", "row_profile", "idx_y")):
        nodes += [
            node("Sub", [profile, "half"], [f"{axis}_c"]), node("Mul", [f"{axis}_c", "sharp"], [f"{axis}_k"]),
            node("Clip", [f"{axis}_k", "zero", "one"], [f"{axis}_in"]),
            # min: indices outside the mask pushed far; max: (index + 1) inside, 0 outside.
            node("Sub", ["one", f"{axis}_in"], [f"{axis}_out"]), node("Mul", [f"{axis}_out", "far"], [f"{axis}_push"]),
            node("Add", [idx, f"{axis}_push"], [f"{axis}_cand_min"]),
            node("ReduceMin", [f"{axis}_cand_min"], [f"{axis}_min"], axes=[2, 3], keepdims=1),
            node("Add", [idx, "one"], [f"{axis}_edge"]), node("Mul", [f"{axis}_edge", f"{axis}_in"], [f"{axis}_cand_max"]),
            node("ReduceMax", [f"{axis}_cand_max"], [f"{axis}_max"], axes=[2, 3], keepdims=1),
        ]
    nodes += [
        node("Concat", ["x_min", "y_min", "x_max", "y_max"], ["xyxy4"], axis=1),
        node("Reshape", ["xyxy4", "shape_141"], ["xyxy"]),
        node("MatMul", ["to_cxcywh", "xyxy"], ["box"]),
        node("Add", ["box", "shift"], ["box_shifted"]),
        node("Concat", ["box", "box_shifted"], ["boxes"], axis=2),
        node("Concat", ["boxes", "scores_computed"], ["computed_columns"], axis=1),
        node("Concat", ["computed_columns", "constant_columns"], ["output0"], axis=2),
    ]
    graph = helper.make_graph(
        nodes, "red_box_yolo",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, size, size])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 4 + NUM_CLASSES, 4])], inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    onnx.checker.check_model(model)
    return model


def save_red_box_yolo_graph(path: Path, input_size: int) -> Path:
    onnx.save(build_red_box_yolo_graph(input_size), str(path))
    return path
