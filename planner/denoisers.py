"""Denoiser back ends with one call signature: ``x0 = denoiser(x_t, condition, t)``.

``OnnxDenoiser`` runs the exported network with OpenCV's dnn module (the runtime path);
``TorchDenoiser`` runs the torch module (training, evaluation of many samples at once).
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import torch

from common.errors import InputError
from planner.model import ConditionalUNet, timestep_features
from planner.weights import ONNX_INPUTS


class TorchDenoiser:
    def __init__(self, model: ConditionalUNet, num_steps: int) -> None:
        self.model = model.eval()
        self.num_steps = num_steps

    @torch.no_grad()
    def __call__(self, x_t: torch.Tensor, condition: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        return self.model.predict_x0(x_t, condition, t, self.num_steps)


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

    def __call__(self, x_t: torch.Tensor, condition: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        features = timestep_features(t, self.step_features, self.num_steps)
        outputs = []
        for i in range(x_t.shape[0]):
            for name, value in zip(ONNX_INPUTS, (x_t[i:i + 1], condition[i:i + 1], features[i:i + 1])):
                self.net.setInput(np.ascontiguousarray(value.numpy(), dtype=np.float32), name)
            outputs.append(torch.from_numpy(np.array(self.net.forward())))
        return torch.cat(outputs)
