"""Saving and loading the denoiser: training checkpoints, the shipped EMA weights, the ONNX export.

Shipped files (under ``planner/weights/``): ``unet_ema.pt`` (the EMA weights and the model
config, for torch) and ``unet_ema.onnx`` (the same network for ONNX inference), and
``unet_ema.json`` (config, schedule length and how the weights were made).
"""
from __future__ import annotations

import json
import warnings
from pathlib import Path

import torch

from common.errors import InputError
from planner.model import COND_CHANNELS, MASK_CHANNELS, ConditionalUNet, UNetConfig
from planner.masks import MASK_SIZE_PX

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
DEFAULT_WEIGHTS_PT = WEIGHTS_DIR / "unet_ema.pt"
DEFAULT_WEIGHTS_ONNX = WEIGHTS_DIR / "unet_ema.onnx"
ONNX_INPUTS = ("x_t", "condition", "step_features")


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
    example = (torch.zeros(1, MASK_CHANNELS, MASK_SIZE_PX, MASK_SIZE_PX),
               torch.zeros(1, COND_CHANNELS, MASK_SIZE_PX, MASK_SIZE_PX),
               torch.zeros(1, model.config.step_features))
    # The TorchScript exporter writes a plain opset-17 graph that OpenCV's dnn module reads; its
    # deprecation and tracing notices say nothing about this fixed-shape network.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        torch.onnx.export(model, example, str(path_onnx), input_names=list(ONNX_INPUTS), output_names=["x0"],
                          opset_version=17, dynamo=False)
    model.train(was_training)
