"""A YOLO11n-shaped network with random weights, exported in the ultralytics ONNX layout.

Same layers, channel widths, strides and detection head as ultralytics' ``yolo11n.yaml``
(depth 0.50, width 0.25; batch norm folded into the convolutions, as an export does), so its
inference costs what the real model's does; the weights are random, so its boxes mean nothing.
The class-score biases start where ultralytics initialises them (``log(5 / nc / (640 / s)²)``),
which keeps the untrained scores near zero: decoding then sees the few candidates a real frame
gives, not 8400. Used to time :class:`perception.detectors.YoloOnnxDetector` without
downloading weights.
"""
from __future__ import annotations

import math
from pathlib import Path

import torch
from torch import nn

NUM_CLASSES = 80
REG_MAX = 16
STRIDES = (8, 16, 32)


class Conv(nn.Sequential):
    """Convolution (batch norm folded in) then SiLU."""

    def __init__(self, c_in: int, c_out: int, k: int = 1, s: int = 1, groups: int = 1, act: bool = True) -> None:
        super().__init__(nn.Conv2d(c_in, c_out, k, s, k // 2, groups=groups), nn.SiLU() if act else nn.Identity())


class Bottleneck(nn.Module):
    def __init__(self, c_in: int, c_out: int, shortcut: bool = True, e: float = 0.5) -> None:
        super().__init__()
        hidden = int(c_out * e)
        self.cv1, self.cv2 = Conv(c_in, hidden, 3), Conv(hidden, c_out, 3)
        self.add = shortcut and c_in == c_out

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.cv2(self.cv1(x))
        return x + y if self.add else y


class C3k(nn.Module):
    def __init__(self, c_in: int, c_out: int, n: int = 2, shortcut: bool = True) -> None:
        super().__init__()
        hidden = c_out // 2
        self.cv1, self.cv2, self.cv3 = Conv(c_in, hidden), Conv(c_in, hidden), Conv(2 * hidden, c_out)
        self.m = nn.Sequential(*(Bottleneck(hidden, hidden, shortcut, e=1.0) for _ in range(n)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.cv3(torch.cat([self.m(self.cv1(x)), self.cv2(x)], 1))


class C3k2(nn.Module):
    def __init__(self, c_in: int, c_out: int, n: int = 1, c3k: bool = False, e: float = 0.5) -> None:
        super().__init__()
        self.c = int(c_out * e)
        self.cv1, self.cv2 = Conv(c_in, 2 * self.c), Conv((2 + n) * self.c, c_out)
        self.m = nn.ModuleList(C3k(self.c, self.c) if c3k else Bottleneck(self.c, self.c) for _ in range(n))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = list(self.cv1(x).chunk(2, 1))
        y.extend(m(y[-1]) for m in self.m)
        return self.cv2(torch.cat(y, 1))


class SPPF(nn.Module):
    def __init__(self, c_in: int, c_out: int, k: int = 5) -> None:
        super().__init__()
        hidden = c_in // 2
        self.cv1, self.cv2 = Conv(c_in, hidden), Conv(hidden * 4, c_out)
        self.m = nn.MaxPool2d(k, 1, k // 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = [self.cv1(x)]
        y.extend(self.m(y[-1]) for _ in range(3))
        return self.cv2(torch.cat(y, 1))


class Attention(nn.Module):
    def __init__(self, dim: int, num_heads: int, attn_ratio: float = 0.5) -> None:
        super().__init__()
        self.num_heads, self.head_dim = num_heads, dim // num_heads
        self.key_dim = int(self.head_dim * attn_ratio)
        self.scale = self.key_dim ** -0.5
        self.qkv = Conv(dim, dim + 2 * self.key_dim * num_heads, act=False)
        self.proj, self.pe = Conv(dim, dim, act=False), Conv(dim, dim, 3, groups=dim, act=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, c, h, w = x.shape
        q, k, v = self.qkv(x).view(b, self.num_heads, 2 * self.key_dim + self.head_dim, h * w).split(
            [self.key_dim, self.key_dim, self.head_dim], dim=2)
        attn = ((q.transpose(-2, -1) @ k) * self.scale).softmax(dim=-1)
        x = (v @ attn.transpose(-2, -1)).view(b, c, h, w) + self.pe(v.reshape(b, c, h, w))
        return self.proj(x)


class C2PSA(nn.Module):
    def __init__(self, c: int, n: int = 1) -> None:
        super().__init__()
        self.c = c // 2
        self.cv1, self.cv2 = Conv(c, 2 * self.c), Conv(2 * self.c, c)
        self.attn = nn.ModuleList(Attention(self.c, self.c // 64) for _ in range(n))
        self.ffn = nn.ModuleList(nn.Sequential(Conv(self.c, 2 * self.c), Conv(2 * self.c, self.c, act=False))
                                 for _ in range(n))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        a, b = self.cv1(x).split((self.c, self.c), dim=1)
        for attn, ffn in zip(self.attn, self.ffn):
            b = b + attn(b)
            b = b + ffn(b)
        return self.cv2(torch.cat((a, b), 1))


class Detect(nn.Module):
    """The YOLO11 head: DFL box branch and depthwise class branch, decoded to cx, cy, w, h + sigmoid."""

    def __init__(self, channels: tuple[int, ...], nc: int = NUM_CLASSES) -> None:
        super().__init__()
        c2, c3 = max(16, channels[0] // 4, REG_MAX * 4), max(channels[0], min(nc, 100))
        self.nc = nc
        self.box = nn.ModuleList(nn.Sequential(Conv(c, c2, 3), Conv(c2, c2, 3), nn.Conv2d(c2, 4 * REG_MAX, 1))
                                 for c in channels)
        self.cls = nn.ModuleList(nn.Sequential(Conv(c, c, 3, groups=c), Conv(c, c3), Conv(c3, c3, 3, groups=c3),
                                               Conv(c3, c3), nn.Conv2d(c3, nc, 1)) for c in channels)
        for branch, stride in zip(self.cls, STRIDES):
            nn.init.constant_(branch[-1].bias, math.log(5 / nc / (640 / stride) ** 2))
        self.register_buffer("dfl_bins", torch.arange(REG_MAX, dtype=torch.float32).view(1, REG_MAX, 1, 1))

    def forward(self, features: list[torch.Tensor]) -> torch.Tensor:
        boxes, scores, anchors, strides = [], [], [], []
        for feature, box, cls, stride in zip(features, self.box, self.cls, STRIDES):
            b, _, h, w = feature.shape
            boxes.append(box(feature).view(b, 4 * REG_MAX, h * w))
            scores.append(cls(feature).view(b, self.nc, h * w))
            ys, xs = torch.meshgrid(torch.arange(h) + 0.5, torch.arange(w) + 0.5, indexing="ij")
            anchors.append(torch.stack([xs.reshape(-1), ys.reshape(-1)]))
            strides.append(torch.full((1, h * w), float(stride)))
        box_dist = torch.cat(boxes, 2)
        b, _, a = box_dist.shape
        # DFL: the expected bin of a softmax over 16 bins, for each of the four box sides.
        bins = box_dist.view(b, 4, REG_MAX, a).transpose(2, 1).softmax(1)
        ltrb = nn.functional.conv2d(bins, self.dfl_bins).view(b, 4, a)
        anchor, stride = torch.cat(anchors, 1).unsqueeze(0), torch.cat(strides, 1).unsqueeze(0)
        lt, rb = ltrb.chunk(2, 1)
        xy1, xy2 = anchor - lt, anchor + rb
        xywh = torch.cat(((xy1 + xy2) / 2, xy2 - xy1), 1) * stride
        return torch.cat((xywh, torch.cat(scores, 2).sigmoid()), 1)


class Yolo11nShaped(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.b0, self.b1 = Conv(3, 16, 3, 2), Conv(16, 32, 3, 2)
        self.b2, self.b3 = C3k2(32, 64, e=0.25), Conv(64, 64, 3, 2)
        self.b4, self.b5 = C3k2(64, 128, e=0.25), Conv(128, 128, 3, 2)
        self.b6, self.b7 = C3k2(128, 128, c3k=True), Conv(128, 256, 3, 2)
        self.b8, self.b9, self.b10 = C3k2(256, 256, c3k=True), SPPF(256, 256), C2PSA(256)
        self.up = nn.Upsample(scale_factor=2, mode="nearest")
        self.h13, self.h16 = C3k2(384, 128), C3k2(256, 64)
        self.h17, self.h19 = Conv(64, 64, 3, 2), C3k2(192, 128)
        self.h20, self.h22 = Conv(128, 128, 3, 2), C3k2(384, 256, c3k=True)
        self.detect = Detect((64, 128, 256))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        p3 = self.b4(self.b3(self.b2(self.b1(self.b0(x)))))
        p4 = self.b6(self.b5(p3))
        p5 = self.b10(self.b9(self.b8(self.b7(p4))))
        h13 = self.h13(torch.cat([self.up(p5), p4], 1))
        h16 = self.h16(torch.cat([self.up(h13), p3], 1))
        h19 = self.h19(torch.cat([self.h17(h16), h13], 1))
        h22 = self.h22(torch.cat([self.h20(h19), p5], 1))
        return self.detect([h16, h19, h22])


def build_yolo11n_shaped(seed: int = 0) -> Yolo11nShaped:
    """The network with random weights drawn from ``seed``, in eval mode."""
    torch.manual_seed(seed)
    return Yolo11nShaped().eval()


def export_onnx(model: nn.Module, path: Path, input_size: int = 640) -> Path:
    """Write ``model`` to ``path`` as ONNX (opset 17, fixed ``1×3×S×S`` input), as ultralytics does."""
    with torch.no_grad():
        torch.onnx.export(model, (torch.zeros(1, 3, input_size, input_size),), str(path), dynamo=False,
                          opset_version=17, input_names=["images"], output_names=["output0"])
    return path
