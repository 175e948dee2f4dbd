"""Training the denoiser: x0-prediction DDPM loss, EMA weights, checkpoints, resume, DDP.

After the paper: the clean mask x0 is predicted from x_t (squared-cosine schedule, T = 100), and
the loss is ``λ_path · MSE(trajectory) + λ_endpoint · ½ (MSE(start) + MSE(goal))``. Ours: the
weights (λ_path = 1, λ_endpoint = 0.25: the endpoints are inpainted at sampling anyway), a
per-pixel weight ``1 + TRAJECTORY_FOREGROUND_WEIGHT · target`` inside the trajectory MSE (the
line covers ~3 % of the image; without it the model learns "empty" first), mirror augmentation
(a left-right flipped scene is as valid as the original), optional repetition of the detour
samples and an optional extra weight on the straight line's pixels off a detour's trajectory
(``straight_line_weight``, see ``mask_loss``), AdamW with warm-up and cosine decay,
and EMA of the weights (decay 0.999) — the EMA weights are the ones exported.

Runs on CPU or GPU; under ``torchrun`` (``WORLD_SIZE`` > 1) it wraps the model in
DistributedDataParallel and shards each epoch across ranks (rank 0 validates and saves).
"""
from __future__ import annotations

import copy
import logging
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from common.errors import InputError
from planner.dataset import load_split
from planner.evaluate import iou
from planner.masks import to_diffusion, trajectory_mask
from planner.model import ConditionalUNet, UNetConfig, step_features_tensor
from planner.sampling import ddim_sample
from planner.schedule import NoiseSchedule
from planner.torch_backend import TorchDenoiser, save_inference_weights

log = logging.getLogger(__name__)

TRAJECTORY_FOREGROUND_WEIGHT = 3.0
VALIDATION_SAMPLES = 100


@dataclass(frozen=True)
class TrainConfig:
    data_dir: str
    run_dir: str
    epochs: int = 20
    batch_size: int = 32
    learning_rate: float = 2e-3
    weight_decay: float = 1e-4
    warmup_steps: int = 200
    ema_decay: float = 0.999
    lambda_path: float = 1.0
    lambda_endpoint: float = 0.25
    num_train_steps: int = 100
    seed: int = 0
    threads: int = 2
    train_limit: int | None = None
    val_limit: int | None = None
    time_budget_s: float | None = None  # stop (and finish the LR decay) after this much training time
    detour_repeats: int = 1
    straight_line_weight: float = 0.0
    model: UNetConfig = field(default_factory=UNetConfig)


def mask_loss(x0_pred: torch.Tensor, x0: torch.Tensor, lambda_path: float, lambda_endpoint: float,
              straight: torch.Tensor | None = None, straight_line_weight: float = 0.0) -> torch.Tensor:
    """λ_path · weighted MSE(trajectory) + λ_endpoint · ½ (MSE(start) + MSE(goal)), in diffusion space.

    ``straight`` (B×H×W in [0, 1], optional): the straight line start → goal of each sample. Its
    pixels off the true trajectory weigh ``straight_line_weight`` more: drawing the straight line
    is the easy answer, and on a detour these are exactly the pixels where it is wrong (ours).
    """
    foreground = (x0[:, 2] + 1.0) / 2.0
    weight = 1.0 + TRAJECTORY_FOREGROUND_WEIGHT * foreground
    if straight is not None and straight_line_weight > 0:
        weight = weight + straight_line_weight * straight * (1.0 - foreground)
    path = (weight * (x0_pred[:, 2] - x0[:, 2]) ** 2).mean() / weight.mean()
    endpoints = 0.5 * (((x0_pred[:, 0] - x0[:, 0]) ** 2).mean() + ((x0_pred[:, 1] - x0[:, 1]) ** 2).mean())
    return lambda_path * path + lambda_endpoint * endpoints


def straight_line_masks(samples: dict[str, np.ndarray]) -> torch.Tensor:
    """The straight segment start → goal of each sample, drawn as the trajectory is (N×64×64)."""
    return torch.from_numpy(np.stack([trajectory_mask(np.stack([s, g]))
                                      for s, g in zip(samples["start_px"], samples["goal_px"])]))


def q_sample(schedule: NoiseSchedule, x0: torch.Tensor, t: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
    """``NoiseSchedule.q_sample`` on tensors: x_t = √ᾱ_t · x0 + √(1 − ᾱ_t) · ε with the schedule's ᾱ."""
    a_bar = torch.from_numpy(schedule.alpha_bar(t.cpu().numpy())).to(x0.device).view(-1, *([1] * (x0.dim() - 1)))
    return a_bar.sqrt() * x0 + (1.0 - a_bar).sqrt() * noise


def tensors_from_samples(samples: dict[str, np.ndarray]) -> tuple[torch.Tensor, torch.Tensor]:
    """x0 (N×3×64×64 in [-1, 1]) and the condition (N×5×64×64) of dataset samples.

    The condition's heat maps are the mask's own start and goal channels (the same blobs).
    """
    mask = torch.from_numpy(samples["mask"].astype(np.float32))
    rgb = torch.from_numpy(samples["rgb"]).permute(0, 3, 1, 2).float() / 127.5 - 1.0
    return torch.from_numpy(to_diffusion(samples["mask"])), torch.cat([rgb, mask[:, :2]], dim=1)


def mirror(tensors: tuple[torch.Tensor, ...], flip: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """Left-right flip (the last axis) of the samples where ``flip`` (B,) is True, in each tensor."""
    index = flip.nonzero().flatten()
    flipped = []
    for tensor in tensors:
        tensor = tensor.clone()
        tensor[index] = tensor[index].flip(-1)
        flipped.append(tensor)
    return tuple(flipped)


class Ema:
    """Exponential moving average of a model's weights (warming up from a short horizon)."""

    def __init__(self, model: nn.Module, decay: float) -> None:
        self.model = copy.deepcopy(model).eval()
        self.decay = decay
        self.updates = 0
        for p in self.model.parameters():
            p.requires_grad_(False)

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        self.updates += 1
        decay = min(self.decay, (1.0 + self.updates) / (10.0 + self.updates))
        for ema_p, p in zip(self.model.state_dict().values(), model.state_dict().values()):
            if ema_p.dtype.is_floating_point:
                ema_p.mul_(decay).add_(p.detach(), alpha=1.0 - decay)
            else:
                ema_p.copy_(p)


def learning_rate_at(progress: float, step: int, config: TrainConfig) -> float:
    """Linear warm-up over the first steps, then cosine decay to 5 % as ``progress`` goes 0 → 1."""
    if step < config.warmup_steps:
        return config.learning_rate * (step + 1) / config.warmup_steps
    return config.learning_rate * (0.05 + 0.95 * 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress))))


@torch.no_grad()
def validate(model: ConditionalUNet, schedule: NoiseSchedule, x0: torch.Tensor, condition: torch.Tensor,
             detour: torch.Tensor, config: TrainConfig) -> dict[str, float]:
    """Loss at fixed (t, noise) and the mask MSE of 4-step DDIM samples, on the first samples; the
    trajectory IoU of 2-step DDIM samples (the runtime's sampler) on the first detour samples."""
    generator = torch.Generator().manual_seed(1234)
    n = min(VALIDATION_SAMPLES, len(x0))
    first_x0, first_cond = x0[:n].to(_device_of(model)), condition[:n].to(_device_of(model))
    t = torch.randint(0, schedule.num_steps, (n,), generator=generator).to(first_x0.device)
    noise = torch.randn(first_x0.shape, generator=generator).to(first_x0.device)
    model.eval()
    pred = model.predict_x0(q_sample(schedule, first_x0, t, noise), first_cond, t, schedule.num_steps)
    loss = float(mask_loss(pred, first_x0, config.lambda_path, config.lambda_endpoint))
    denoiser = TorchDenoiser(model, schedule.num_steps)
    x0_np = first_x0.cpu().numpy()
    sampled = ddim_sample(denoiser, schedule, first_cond.cpu().numpy(), x0_np, 4, np.random.default_rng(0))
    metrics = {"val_loss": loss, "val_mask_mse_ddim4": float((((sampled - x0_np) / 2.0) ** 2).mean())}
    chosen = detour.nonzero().flatten()[:VALIDATION_SAMPLES]
    if len(chosen):
        detour_x0 = x0[chosen].numpy()
        sampled = ddim_sample(denoiser, schedule, condition[chosen].numpy(), detour_x0, 2, np.random.default_rng(0))
        metrics["val_detour_iou_ddim2"] = float(np.mean([iou((s[2] + 1.0) / 2.0, (d[2] + 1.0) / 2.0)
                                                         for s, d in zip(sampled, detour_x0)]))
    return metrics


def _device_of(model: nn.Module) -> torch.device:
    return next(model.parameters()).device


def _distributed() -> tuple[int, int]:
    world_size = int(os.environ.get("WORLD_SIZE", "1"))
    if world_size > 1 and not torch.distributed.is_initialized():
        torch.distributed.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return (torch.distributed.get_rank() if world_size > 1 else 0), world_size


def train(config: TrainConfig, resume: bool = False, export_to: Path | None = None,
          info: dict | None = None) -> dict:
    """Train (or resume) a run in ``config.run_dir``; returns the last epoch's metrics."""
    torch.set_num_threads(config.threads)
    rank, world_size = _distributed()
    if world_size > 1 and config.time_budget_s is not None:
        # Ranks would stop at different steps and leave the others waiting in an all-reduce.
        raise InputError("a time budget is for single-process runs, not torchrun", field="--time-budget-min")
    device = torch.device(f"cuda:{int(os.environ.get('LOCAL_RANK', 0))}" if torch.cuda.is_available() else "cpu")
    torch.manual_seed(config.seed + rank)
    run_dir = Path(config.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    train_samples = load_split(Path(config.data_dir), "train", config.train_limit)
    train_x0, train_cond = tensors_from_samples(train_samples)
    # The straight-line masks only when they are weighted (131 MB for 8,000 samples).
    train_straight = (straight_line_masks(train_samples) if config.straight_line_weight > 0
                      else torch.zeros(len(train_x0), 1, 1))
    # Each epoch sees every sample once and each detour (a ground truth that is not one straight
    # segment) ``detour_repeats`` times: most views have a free straight line, and a model that
    # only ever draws one scores well on the loss while failing where planning matters.
    detours = torch.from_numpy(np.flatnonzero(train_samples["path_len"] > 2))
    pool = torch.cat([torch.arange(len(train_x0))] + [detours] * (config.detour_repeats - 1))
    del train_samples
    val_samples = load_split(Path(config.data_dir), "val", config.val_limit)
    val_x0, val_cond = tensors_from_samples(val_samples)
    val_detour = torch.from_numpy(val_samples["path_len"] > 2)
    del val_samples
    schedule = NoiseSchedule.squared_cosine(config.num_train_steps)
    model = ConditionalUNet(config.model).to(device)
    ema = Ema(model, config.ema_decay)
    optimizer = torch.optim.AdamW(model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay)
    start_epoch, step, history = 0, 0, []
    checkpoint_path = run_dir / "last.pt"
    if resume:
        if not checkpoint_path.is_file():
            raise InputError("no checkpoint to resume from", file=checkpoint_path)
        state = torch.load(checkpoint_path, map_location=device, weights_only=False)
        model.load_state_dict(state["model"])
        ema.model.load_state_dict(state["ema"])
        ema.updates = state["ema_updates"]
        optimizer.load_state_dict(state["optimizer"])
        start_epoch, step, history = state["epoch"], state["step"], state["history"]
        torch.set_rng_state(state["rng"])
    trained = nn.parallel.DistributedDataParallel(model) if world_size > 1 else model
    per_rank = len(pool) // world_size
    steps_per_epoch = per_rank // config.batch_size
    total_steps = steps_per_epoch * config.epochs
    # With a time budget, progress is whichever of steps and training time is further along, so
    # a run on a busy machine still decays its learning rate and ends on time (at the price of
    # depending on the machine's speed); without one it depends on the seed alone.
    trained_s = state.get("trained_s", 0.0) if resume else 0.0
    for epoch in range(start_epoch, config.epochs):
        if config.time_budget_s is not None and trained_s >= config.time_budget_s:
            break
        began = time.perf_counter()
        generator = torch.Generator().manual_seed(config.seed * 1000 + epoch)
        order = pool[torch.randperm(len(pool), generator=generator)][rank * per_rank:(rank + 1) * per_rank]
        model.train()
        running = 0.0
        bar = tqdm(range(steps_per_epoch), desc=f"epoch {epoch + 1}/{config.epochs}", disable=rank != 0)
        for batch_index in bar:
            index = order[batch_index * config.batch_size:(batch_index + 1) * config.batch_size]
            x0, condition, straight = mirror((train_x0[index], train_cond[index], train_straight[index]),
                                             torch.rand(len(index)) < 0.5)
            x0, condition, straight = x0.to(device), condition.to(device), straight.to(device)
            t = torch.randint(0, schedule.num_steps, (len(index),), device=device)
            x_t = q_sample(schedule, x0, t, torch.randn_like(x0))
            features = step_features_tensor(t, config.model.step_features, schedule.num_steps)
            loss = mask_loss(trained(x_t, condition, features), x0, config.lambda_path, config.lambda_endpoint,
                             straight, config.straight_line_weight)
            elapsed_s = trained_s + time.perf_counter() - began
            progress = step / max(1, total_steps)
            if config.time_budget_s is not None:
                progress = max(progress, elapsed_s / config.time_budget_s)
            for group in optimizer.param_groups:
                group["lr"] = learning_rate_at(progress, step, config)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            ema.update(model)
            step += 1
            running += loss.item()
            bar.set_postfix(loss=f"{running / (batch_index + 1):.4f}")
            if config.time_budget_s is not None and elapsed_s >= config.time_budget_s:
                break
        trained_s += time.perf_counter() - began
        steps_done = batch_index + 1
        if rank != 0:
            continue
        metrics = {"epoch": epoch + 1, "step": step, "train_loss": running / max(1, steps_done),
                   "epoch_s": time.perf_counter() - began,
                   **validate(ema.model, schedule, val_x0, val_cond, val_detour, config)}
        history.append(metrics)
        log.info("epoch %d: %s", epoch + 1, {k: round(v, 5) for k, v in metrics.items()})
        torch.save({"model": model.state_dict(), "ema": ema.model.state_dict(), "ema_updates": ema.updates,
                    "optimizer": optimizer.state_dict(), "epoch": epoch + 1, "step": step, "history": history,
                    "rng": torch.get_rng_state(), "trained_s": trained_s, "config": _config_dict(config)},
                   checkpoint_path)
        export = {"trained_epochs": epoch + 1, "history": history, "train_config": _config_dict(config),
                  **(info or {})}
        save_inference_weights(ema.model.cpu(), schedule.num_steps, run_dir / "unet_ema.pt", export)
        if export_to is not None:
            save_inference_weights(ema.model, schedule.num_steps, Path(export_to), export)
        ema.model.to(device)
    return history[-1] if history else {}


def _config_dict(config: TrainConfig) -> dict:
    data = asdict(config)
    data["model"] = config.model.to_dict()
    return data
