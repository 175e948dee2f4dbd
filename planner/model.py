"""The denoiser: a small conditional UNet that predicts the clean mask x0 from a noisy one.

Input (B×8×64×64): the noisy mask x_t (3 channels: start, goal, trajectory, in [-1, 1]), the RGB
image (3 channels, in [-1, 1]) and the start and goal heat maps (2 channels, in [0, 1]), stacked
along channels; plus the diffusion step as sinusoidal features. Output: x0 (B×3×64×64).

After the paper: a conditional UNet DDPM that predicts x0 (not ε) from the image, the start and
the goal. Ours: the exact layout, sized for a 2-core CPU (3 levels, one self-attention block at
the coarsest level so the path can be routed across the whole image), the conditioning by
channel concatenation, and the step features computed outside the network
(``planner.schedule.timestep_features``) so that the exported ONNX graph holds only
convolutions, matrix products and pointwise operations.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional as F

from planner.schedule import timestep_features

MASK_CHANNELS = 3  # start, goal, trajectory
COND_CHANNELS = 5  # RGB, start heat map, goal heat map


@dataclass(frozen=True)
class UNetConfig:
    base_channels: int = 16
    channel_mults: tuple[int, ...] = (1, 2, 4)
    step_features: int = 64
    groups: int = 8

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "UNetConfig":
        return cls(**{**data, "channel_mults": tuple(data["channel_mults"])})


def step_features_tensor(t: torch.Tensor, dim: int, num_steps: int = 100) -> torch.Tensor:
    """``planner.schedule.timestep_features`` of steps ``t`` (B,) as a tensor on ``t``'s device."""
    return torch.from_numpy(timestep_features(t.cpu().numpy(), dim, num_steps)).to(t.device)


class ResBlock(nn.Module):
    """GroupNorm → SiLU → conv, twice, with the step embedding added between; residual skip."""

    def __init__(self, in_ch: int, out_ch: int, emb_dim: int, groups: int) -> None:
        super().__init__()
        self.norm1 = nn.GroupNorm(min(groups, in_ch), in_ch)
        self.conv1 = nn.Conv2d(in_ch, out_ch, 3, padding=1)
        self.emb = nn.Linear(emb_dim, out_ch)
        self.norm2 = nn.GroupNorm(min(groups, out_ch), out_ch)
        self.conv2 = nn.Conv2d(out_ch, out_ch, 3, padding=1)
        self.skip = nn.Conv2d(in_ch, out_ch, 1) if in_ch != out_ch else nn.Identity()

    def forward(self, x: torch.Tensor, emb: torch.Tensor) -> torch.Tensor:
        h = self.conv1(F.silu(self.norm1(x)))
        h = h + self.emb(emb)[:, :, None, None]
        h = self.conv2(F.silu(self.norm2(h)))
        return h + self.skip(x)


class SelfAttention(nn.Module):
    """Single-head self-attention over all positions of a feature map."""

    def __init__(self, channels: int, groups: int) -> None:
        super().__init__()
        self.norm = nn.GroupNorm(min(groups, channels), channels)
        self.qkv = nn.Conv2d(channels, 3 * channels, 1)
        self.out = nn.Conv2d(channels, channels, 1)
        self.scale = channels ** -0.5

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, c, h, w = x.shape
        q, k, v = self.qkv(self.norm(x)).reshape(b, 3, c, h * w).unbind(1)
        weights = torch.softmax(torch.matmul(q.transpose(1, 2), k) * self.scale, dim=-1)
        attended = torch.matmul(v, weights.transpose(1, 2)).reshape(b, c, h, w)
        return x + self.out(attended)


class ConditionalUNet(nn.Module):
    """x0 = f(x_t, condition, step features)."""

    def __init__(self, config: UNetConfig = UNetConfig()) -> None:
        super().__init__()
        self.config = config
        widths = [config.base_channels * m for m in config.channel_mults]
        emb_dim = 2 * config.step_features
        self.step_mlp = nn.Sequential(nn.Linear(config.step_features, emb_dim), nn.SiLU(),
                                      nn.Linear(emb_dim, emb_dim))
        self.stem = nn.Conv2d(MASK_CHANNELS + COND_CHANNELS, widths[0], 3, padding=1)
        self.down_blocks = nn.ModuleList()
        self.downsamples = nn.ModuleList()
        in_ch = widths[0]
        for level, width in enumerate(widths):
            self.down_blocks.append(ResBlock(in_ch, width, emb_dim, config.groups))
            in_ch = width
            if level < len(widths) - 1:
                self.downsamples.append(nn.Conv2d(width, width, 3, stride=2, padding=1))
        self.mid_block1 = ResBlock(in_ch, in_ch, emb_dim, config.groups)
        self.mid_attention = SelfAttention(in_ch, config.groups)
        self.mid_block2 = ResBlock(in_ch, in_ch, emb_dim, config.groups)
        self.up_blocks = nn.ModuleList()
        for width in reversed(widths):
            self.up_blocks.append(ResBlock(in_ch + width, width, emb_dim, config.groups))
            in_ch = width
        self.head = nn.Sequential(nn.GroupNorm(min(config.groups, in_ch), in_ch), nn.SiLU(),
                                  nn.Conv2d(in_ch, MASK_CHANNELS, 3, padding=1))

    def forward(self, x_t: torch.Tensor, condition: torch.Tensor, step_features: torch.Tensor) -> torch.Tensor:
        emb = self.step_mlp(step_features)
        h = self.stem(torch.cat([x_t, condition], dim=1))
        skips = []
        for level, block in enumerate(self.down_blocks):
            h = block(h, emb)
            skips.append(h)
            if level < len(self.downsamples):
                h = self.downsamples[level](h)
        h = self.mid_block2(self.mid_attention(self.mid_block1(h, emb)), emb)
        for level, block in enumerate(self.up_blocks):
            if level > 0:  # the first up block works at the middle's resolution
                h = F.interpolate(h, scale_factor=2.0, mode="nearest")
            h = block(torch.cat([h, skips.pop()], dim=1), emb)
        return self.head(h)

    def predict_x0(self, x_t: torch.Tensor, condition: torch.Tensor, t: torch.Tensor,
                   num_steps: int) -> torch.Tensor:
        """x0 for steps ``t`` (B,) of a ``num_steps``-step schedule."""
        return self(x_t, condition, step_features_tensor(t, self.config.step_features, num_steps))


def parameter_bytes(model: nn.Module) -> int:
    """Size of the fp32 weights in bytes."""
    return 4 * sum(p.numel() for p in model.parameters())
