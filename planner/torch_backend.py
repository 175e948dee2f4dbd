"""The torch side of the denoiser: the module behind the samplers' numpy call, and its weights on disk.

- ``TorchDenoiser``: the UNet as a ``planner.sampling.Denoiser`` (numpy in, numpy out), for
  training's validation and the ``--backend torch`` plan.
- ``save_inference_weights`` / ``load_unet``: the ``.pt`` (state dict + config) with its ONNX
  export and JSON description beside it (see ``planner.weights``).
- ``export_onnx``: the network as the plain ONNX graph OpenCV's dnn module reads.

Only training, evaluation with torch and the torch back end import this module.
"""
from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import torch

from common.errors import InputError
from planner.masks import MASK_SIZE_PX
from planner.model import COND_CHANNELS, MASK_CHANNELS, ConditionalUNet, UNetConfig
from planner.weights import DEFAULT_WEIGHTS_PT, ONNX_INPUTS


class TorchDenoiser:
    def __init__(self, model: ConditionalUNet, num_steps: int) -> None:
        self.model = model.eval()
        self.num_steps = num_steps

    @torch.no_grad()
    def __call__(self, x_t: np.ndarray, condition: np.ndarray, t: np.ndarray) -> np.ndarray:
        device = next(self.model.parameters()).device
        x0 = self.model.predict_x0(torch.as_tensor(x_t, device=device), torch.as_tensor(condition, device=device),
                                   torch.as_tensor(t, device=device), self.num_steps)
        return x0.cpu().numpy()


def save_inference_weights(model: ConditionalUNet, num_steps: int, path_pt: Path, info: dict) -> None:
    """Write ``path_pt`` (state dict + config), its ONNX export and a JSON description beside it."""
    path_pt = Path(path_pt)
    path_pt.parent.mkdir(parents=True, exist_ok=True)
    payload = {"config": model.config.to_dict(), "num_steps": num_steps, "state_dict": model.state_dict()}
    torch.save(payload, path_pt)
    export_onnx(model, path_pt.with_suffix(".onnx"))
    description = {"config": model.config.to_dict(), "num_steps": num_steps, **info}
    path_pt.with_suffix(".json").write_text(json.dumps(description, indent=2) + "\n")


def load_unet(path_pt: Path = DEFAULT_WEIGHTS_PT) -> tuple[ConditionalUNet, int]:
    """The model (eval mode) and its schedule length from a ``.pt`` written by ``save_inference_weights``."""
    path_pt = Path(path_pt)
    if not path_pt.is_file():
        raise InputError("no such weights file", file=path_pt)
    try:
        payload = torch.load(path_pt, map_location="cpu", weights_only=True)
        model = ConditionalUNet(UNetConfig.from_dict(payload["config"]))
        model.load_state_dict(payload["state_dict"])
    except (KeyError, RuntimeError, TypeError, ValueError) as error:
        raise InputError(f"not planner weights ({error.__class__.__name__})", file=path_pt) from None
    return model.eval(), int(payload["num_steps"])


def export_onnx(model: ConditionalUNet, path_onnx: Path) -> None:
    """The denoiser as ONNX with inputs x_t (B×3×64×64), condition (B×5×64×64), step_features (B×F)."""
    was_training = model.training
    model.eval()
    device = next(model.parameters()).device
    example = (torch.zeros(1, MASK_CHANNELS, MASK_SIZE_PX, MASK_SIZE_PX, device=device),
               torch.zeros(1, COND_CHANNELS, MASK_SIZE_PX, MASK_SIZE_PX, device=device),
               torch.zeros(1, model.config.step_features, device=device))
    # The TorchScript exporter writes a plain opset-17 graph that OpenCV's dnn module reads; its
    # deprecation and tracing notices say nothing about this fixed-shape network.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        torch.onnx.export(model, example, str(path_onnx), input_names=list(ONNX_INPUTS), output_names=["x0"],
                          opset_version=17, dynamo=False)
    model.train(was_training)
