"""Reverse diffusion with inpainting: DDPM ancestral sampling and few-step DDIM.

Both samplers work on masks in diffusion space ([-1, 1]) and keep the start and goal channels
known: at every reverse step they are replaced by the known values noised to that step (the
paper's inpainting). The denoiser predicts x0 directly (as in the paper), which is clipped to
[-1, 1] before use.

- ``ddpm_sample``: ancestral sampling over all T steps with the posterior q(x_{t-1} | x_t, x0)
  (Ho et al. 2020, eq. 7). The paper samples this way.
- ``ddim_sample``: deterministic DDIM (Song et al. 2021, η = 0) over a few evenly spaced steps;
  ours, for the CPU latency budget. The known channels are put into x0 before each update, so the
  update itself carries them to the next step.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import torch

from planner.schedule import NoiseSchedule

# x0 = denoiser(x_t, condition, t) for integer steps t (B,).
Denoiser = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]

KNOWN_CHANNELS = (0, 1)  # start, goal


def _with_known(x: torch.Tensor, known_x: torch.Tensor) -> torch.Tensor:
    x = x.clone()
    x[:, KNOWN_CHANNELS] = known_x[:, KNOWN_CHANNELS]
    return x


@torch.no_grad()
def ddpm_sample(denoiser: Denoiser, schedule: NoiseSchedule, condition: torch.Tensor,
                known_x0: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """A clean mask (B×3×H×W, [-1, 1]) by ancestral sampling over all steps."""
    betas = schedule.betas.float()
    a_bar = schedule.alphas_cumprod.float()
    x = torch.randn(known_x0.shape, generator=generator)
    x0_hat = known_x0
    for t in range(schedule.num_steps - 1, -1, -1):
        steps = torch.full((x.shape[0],), t, dtype=torch.long)
        x0_hat = _with_known(denoiser(x, condition, steps).clamp(-1.0, 1.0), known_x0)
        if t == 0:
            break
        a_bar_prev = a_bar[t - 1]
        coef_x0 = a_bar_prev.sqrt() * betas[t] / (1.0 - a_bar[t])
        coef_xt = (1.0 - betas[t]).sqrt() * (1.0 - a_bar_prev) / (1.0 - a_bar[t])
        variance = betas[t] * (1.0 - a_bar_prev) / (1.0 - a_bar[t])
        noise = torch.randn(x.shape, generator=generator)
        x = coef_x0 * x0_hat + coef_xt * x + variance.sqrt() * noise
        known_noise = torch.randn(x.shape, generator=generator)
        x = _with_known(x, a_bar_prev.sqrt() * known_x0 + (1.0 - a_bar_prev).sqrt() * known_noise)
    return x0_hat


def ddim_steps(num_train_steps: int, num_sample_steps: int) -> list[int]:
    """Evenly spaced steps from T-1 down to 0 (``num_sample_steps`` of them, no repeats)."""
    steps = np.linspace(num_train_steps - 1, 0, num_sample_steps).round().astype(int)
    return sorted(set(int(s) for s in steps), reverse=True)


@torch.no_grad()
def ddim_sample(denoiser: Denoiser, schedule: NoiseSchedule, condition: torch.Tensor,
                known_x0: torch.Tensor, num_sample_steps: int = 4,
                generator: torch.Generator | None = None) -> torch.Tensor:
    """A clean mask (B×3×H×W, [-1, 1]) by deterministic DDIM over a few steps."""
    a_bar = schedule.alphas_cumprod.float()
    steps = ddim_steps(schedule.num_steps, num_sample_steps)
    x = torch.randn(known_x0.shape, generator=generator)
    x0_hat = known_x0
    for index, t in enumerate(steps):
        t_batch = torch.full((x.shape[0],), t, dtype=torch.long)
        x0_hat = _with_known(denoiser(x, condition, t_batch).clamp(-1.0, 1.0), known_x0)
        if index == len(steps) - 1:
            break
        eps = (x - a_bar[t].sqrt() * x0_hat) / (1.0 - a_bar[t]).sqrt()
        a_bar_next = a_bar[steps[index + 1]]
        x = a_bar_next.sqrt() * x0_hat + (1.0 - a_bar_next).sqrt() * eps
    return x0_hat
