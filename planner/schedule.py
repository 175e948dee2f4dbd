"""The forward (noising) process: the squared-cosine beta schedule and ``q_sample``, in numpy.

Follows Nichol & Dhariwal (2021), "Improved denoising diffusion probabilistic models", eq. 17:
``ᾱ(t) = f(t)/f(0)`` with ``f(t) = cos²(((t/T) + s)/(1 + s) · π/2)``, ``s = 0.008``, and
``β_t = 1 − ᾱ_t/ᾱ_{t−1}`` clipped at 0.999 so the last step is not singular. The paper uses this
schedule with T = 100 training steps.

This module is the one source of the schedule's numbers; the runtime samples with it in numpy
and training wraps its arrays as tensors (``planner.train.q_sample``), so no torch here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def squared_cosine_betas(num_steps: int, offset_s: float = 0.008, max_beta: float = 0.999) -> np.ndarray:
    """The betas (``num_steps``,) of the squared-cosine schedule, in float64."""
    def alpha_bar(frac: float) -> float:
        return math.cos((frac + offset_s) / (1.0 + offset_s) * math.pi / 2.0) ** 2

    return np.array([min(1.0 - alpha_bar((i + 1) / num_steps) / alpha_bar(i / num_steps), max_beta)
                     for i in range(num_steps)], dtype=np.float64)


@dataclass(frozen=True)
class NoiseSchedule:
    """Precomputed terms of a discrete diffusion with ``num_steps`` steps (index t = 0..T-1)."""

    betas: np.ndarray
    alphas_cumprod: np.ndarray

    @classmethod
    def squared_cosine(cls, num_steps: int = 100) -> "NoiseSchedule":
        betas = squared_cosine_betas(num_steps)
        return cls(betas=betas, alphas_cumprod=np.cumprod(1.0 - betas))

    @property
    def num_steps(self) -> int:
        return int(self.betas.shape[0])

    def alpha_bar(self, t: np.ndarray | int) -> np.ndarray:
        """ᾱ_t for integer steps ``t`` (any shape), as float32."""
        return self.alphas_cumprod[np.asarray(t)].astype(np.float32)

    def q_sample(self, x0: np.ndarray, t: np.ndarray, noise: np.ndarray) -> np.ndarray:
        """x_t = √ᾱ_t · x0 + √(1 − ᾱ_t) · ε, for a batch ``x0`` (B×C×H×W) and steps ``t`` (B,)."""
        a_bar = self.alpha_bar(t).reshape(-1, *([1] * (x0.ndim - 1)))
        return np.sqrt(a_bar) * x0 + np.sqrt(1.0 - a_bar) * noise


def timestep_features(t: np.ndarray, dim: int, num_steps: int = 100) -> np.ndarray:
    """Sinusoidal features (B×dim, float32) of diffusion steps ``t`` (B,), as in the Transformer.

    The network takes these as an input (computed outside it, so the ONNX graph stays plain).
    """
    half = dim // 2
    frequencies = np.exp(-math.log(10000.0) * np.arange(half, dtype=np.float32) / half).astype(np.float32)
    # Scale the step to 0..1000 so a 100-step schedule spans the same phases as the usual 1000.
    angles = (np.asarray(t, dtype=np.float32) * np.float32(1000.0 / num_steps))[:, None] * frequencies[None, :]
    return np.concatenate([np.sin(angles), np.cos(angles)], axis=1).astype(np.float32)
