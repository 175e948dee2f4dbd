"""The forward (noising) process: the squared-cosine beta schedule and ``q_sample``.

Follows Nichol & Dhariwal (2021), "Improved denoising diffusion probabilistic models", eq. 17:
``ᾱ(t) = f(t)/f(0)`` with ``f(t) = cos²(((t/T) + s)/(1 + s) · π/2)``, ``s = 0.008``, and
``β_t = 1 − ᾱ_t/ᾱ_{t−1}`` clipped at 0.999 so the last step is not singular. The paper uses this
schedule with T = 100 training steps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch


def squared_cosine_betas(num_steps: int, offset_s: float = 0.008, max_beta: float = 0.999) -> torch.Tensor:
    """The betas (``num_steps``,) of the squared-cosine schedule, in float64."""
    def alpha_bar(frac: float) -> float:
        return math.cos((frac + offset_s) / (1.0 + offset_s) * math.pi / 2.0) ** 2

    betas = [min(1.0 - alpha_bar((i + 1) / num_steps) / alpha_bar(i / num_steps), max_beta)
             for i in range(num_steps)]
    return torch.tensor(betas, dtype=torch.float64)


@dataclass(frozen=True)
class NoiseSchedule:
    """Precomputed terms of a discrete diffusion with ``num_steps`` steps (index t = 0..T-1)."""

    betas: torch.Tensor
    alphas_cumprod: torch.Tensor

    @classmethod
    def squared_cosine(cls, num_steps: int = 100) -> "NoiseSchedule":
        betas = squared_cosine_betas(num_steps)
        return cls(betas=betas, alphas_cumprod=torch.cumprod(1.0 - betas, dim=0))

    @property
    def num_steps(self) -> int:
        return int(self.betas.shape[0])

    def alpha_bar(self, t: torch.Tensor) -> torch.Tensor:
        """ᾱ_t for integer steps ``t`` (any shape), as float32."""
        return self.alphas_cumprod.to(t.device)[t].float()

    def q_sample(self, x0: torch.Tensor, t: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """x_t = √ᾱ_t · x0 + √(1 − ᾱ_t) · ε, for a batch ``x0`` (B×C×H×W) and steps ``t`` (B,)."""
        a_bar = self.alpha_bar(t).view(-1, *([1] * (x0.dim() - 1)))
        return a_bar.sqrt() * x0 + (1.0 - a_bar).sqrt() * noise
