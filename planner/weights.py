"""Where the denoiser's weights live and what they say about themselves, without torch.

Shipped files (under ``planner/weights/``): ``unet_ema.pt`` (the EMA weights and the model
config, for torch), ``unet_ema.onnx`` (the same network for ONNX inference) and
``unet_ema.json`` (config, schedule length and how the weights were made). The runtime reads
only the ``.onnx`` and the ``.json``; writing and loading the ``.pt`` is the torch side's
(``planner.torch_backend``).
"""
from __future__ import annotations

import json
from pathlib import Path

from common.errors import InputError

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
DEFAULT_WEIGHTS_PT = WEIGHTS_DIR / "unet_ema.pt"
DEFAULT_WEIGHTS_ONNX = WEIGHTS_DIR / "unet_ema.onnx"
ONNX_INPUTS = ("x_t", "condition", "step_features")


def read_description(path_pt: Path = DEFAULT_WEIGHTS_PT) -> dict:
    """The ``.json`` written beside ``path_pt``: at least ``config`` (the UNet's) and ``num_steps``."""
    path_json = Path(path_pt).with_suffix(".json")
    if not path_json.is_file():
        raise InputError("no weights description (.json) beside the weights", file=path_json)
    try:
        description = json.loads(path_json.read_text())
        int(description["num_steps"]), int(description["config"]["step_features"])
    except (ValueError, KeyError, TypeError) as error:
        raise InputError(f"not a weights description ({error.__class__.__name__})", file=path_json) from None
    return description
