"""Reverse diffusion with inpainting: DDPM ancestral sampling and few-step DDIM, in numpy.

Both samplers work on masks in diffusion space ([-1, 1]) and keep the start and goal channels
known: at every reverse step they are replaced by the known values noised to that step (the
paper's inpainting). The denoiser predicts x0 directly (as in the paper), which is clipped to
[-1, 1] before use.

- ``ddpm_sample``: ancestral sampling over all T steps with the posterior q(x_{t-1} | x_t, x0)
  (Ho et al. 2020, eq. 7). The paper samples this way.
- ``ddim_sample``: deterministic DDIM (Song et al. 2021, η = 0) over a few evenly spaced steps;
  ours, for the CPU latency budget. The known channels are put into x0 before each update, so the
  update itself carries them to the next step.

Numpy, not torch: the runtime plans without torch; training's validation passes a torch
denoiser wrapped to the same numpy signature (``planner.torch_backend.TorchDenoiser``).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from planner.schedule import NoiseSchedule

# x0 = denoiser(x_t, condition, t): float32 arrays B×3×H×W, B×5×H×W and integer steps (B,).
Denoiser = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]

KNOWN_CHANNELS = (0, 1)  # start, goal


def _with_known(x: np.ndarray, known_x: np.ndarray) -> np.ndarray:
    x = x.copy()
    x[:, KNOWN_CHANNELS] = known_x[:, KNOWN_CHANNELS]
    return x


def _normal(generator: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    return generator.standard_normal(shape, dtype=np.float32)


def ddpm_sample(denoiser: Denoiser, schedule: NoiseSchedule, condition: np.ndarray,
                known_x0: np.ndarray, generator: np.random.Generator | None = None) -> np.ndarray:
    """A clean mask (B×3×H×W, [-1, 1]) by ancestral sampling over all steps."""
    generator = generator if generator is not None else np.random.default_rng()
    betas = schedule.betas.astype(np.float32)
    a_bar = schedule.alphas_cumprod.astype(np.float32)
    x = _normal(generator, known_x0.shape)
    x0_hat = known_x0
    for t in range(schedule.num_steps - 1, -1, -1):
        steps = np.full((x.shape[0],), t, dtype=np.int64)
        x0_hat = _with_known(np.clip(denoiser(x, condition, steps), -1.0, 1.0), known_x0)
        if t == 0:
            break
        a_bar_prev = a_bar[t - 1]
        coef_x0 = np.sqrt(a_bar_prev) * betas[t] / (1.0 - a_bar[t])
        coef_xt = np.sqrt(1.0 - betas[t]) * (1.0 - a_bar_prev) / (1.0 - a_bar[t])
        variance = betas[t] * (1.0 - a_bar_prev) / (1.0 - a_bar[t])
        x = coef_x0 * x0_hat + coef_xt * x + np.sqrt(variance) * _normal(generator, x.shape)
        known_xt = np.sqrt(a_bar_prev) * known_x0 + np.sqrt(1.0 - a_bar_prev) * _normal(generator, x.shape)
        x = _with_known(x, known_xt)
    return x0_hat


def ddim_steps(num_train_steps: int, num_sample_steps: int) -> list[int]:
    """Evenly spaced steps from T-1 down to 0 (``num_sample_steps`` of them, no repeats)."""
    steps = np.linspace(num_train_steps - 1, 0, num_sample_steps).round().astype(int)
    return sorted(set(int(s) for s in steps), reverse=True)


def ddim_sample(denoiser: Denoiser, schedule: NoiseSchedule, condition: np.ndarray,
                known_x0: np.ndarray, num_sample_steps: int = 4,
                generator: np.random.Generator | None = None) -> np.ndarray:
    """A clean mask (B×3×H×W, [-1, 1]) by deterministic DDIM over a few steps."""
    generator = generator if generator is not None else np.random.default_rng()
    a_bar = schedule.alphas_cumprod.astype(np.float32)
    steps = ddim_steps(schedule.num_steps, num_sample_steps)
    x = _normal(generator, known_x0.shape)
    x0_hat = known_x0
    for index, t in enumerate(steps):
        t_batch = np.full((x.shape[0],), t, dtype=np.int64)
        x0_hat = _with_known(np.clip(denoiser(x, condition, t_batch), -1.0, 1.0), known_x0)
        if index == len(steps) - 1:
            break
        eps = (x - np.sqrt(a_bar[t]) * x0_hat) / np.sqrt(1.0 - a_bar[t])
        a_bar_next = a_bar[steps[index + 1]]
        x = np.sqrt(a_bar_next) * x0_hat + np.sqrt(1.0 - a_bar_next) * eps
    return x0_hat
