"""The runtime denoiser: the exported network on OpenCV's dnn module, ``x0 = denoiser(x_t, condition, t)``.

Numpy in, numpy out, no torch: this is what a plan in flight runs. The torch module behind the
same call signature (training, evaluation of many samples at once) is
``planner.torch_backend.TorchDenoiser``.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from common.errors import InputError
from planner.schedule import timestep_features
from planner.weights import ONNX_INPUTS


class OnnxDenoiser:
    """The exported denoiser on OpenCV dnn (batch 1 per call, as a plan needs)."""

    def __init__(self, path_onnx: Path, step_features: int, num_steps: int) -> None:
        path_onnx = Path(path_onnx)
        if not path_onnx.is_file():
            raise InputError("no such ONNX file", file=path_onnx)
        try:
            self.net = cv2.dnn.readNetFromONNX(str(path_onnx))
        except cv2.error:
            raise InputError("OpenCV dnn cannot read this ONNX file", file=path_onnx) from None
        self.step_features = step_features
        self.num_steps = num_steps

    def __call__(self, x_t: np.ndarray, condition: np.ndarray, t: np.ndarray) -> np.ndarray:
        features = timestep_features(t, self.step_features, self.num_steps)
        outputs = []
        for i in range(x_t.shape[0]):
            for name, value in zip(ONNX_INPUTS, (x_t[i:i + 1], condition[i:i + 1], features[i:i + 1])):
                self.net.setInput(np.ascontiguousarray(value, dtype=np.float32), name)
            outputs.append(np.array(self.net.forward()))
        return np.concatenate(outputs)
