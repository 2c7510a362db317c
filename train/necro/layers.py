"""Small building blocks shared by TAT, the zero-pad baseline and the evaluator. Written
by hand (no nn.TransformerEncoderLayer fast path) so that they trace to ONNX as they run."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


class Attention(nn.Module):
    """Pre-LN multi-head self-attention + FFN over a set of tokens with a key mask."""

    def __init__(self, dim: int, heads: int, ffn_mult: int = 2):
        super().__init__()
        self.h = heads
        self.ln1, self.ln2 = nn.LayerNorm(dim), nn.LayerNorm(dim)
        self.qkv, self.out = nn.Linear(dim, 3 * dim), nn.Linear(dim, dim)
        self.ffn = nn.Sequential(
            nn.Linear(dim, ffn_mult * dim), nn.GELU(), nn.Linear(ffn_mult * dim, dim)
        )

    def forward(self, x: torch.Tensor, key_mask: torch.Tensor | None = None) -> torch.Tensor:
        # x (B, N, d); key_mask (B, N) bool, True = a real token
        b, n, d = x.shape
        dh = d // self.h
        q, k, v = self.qkv(self.ln1(x)).view(b, n, 3, self.h, dh).unbind(2)  # (B, N, H, dh)
        logits = torch.einsum("bihc,bjhc->bhij", q, k) / math.sqrt(dh)
        if key_mask is not None:
            logits = logits.masked_fill(~key_mask.view(b, 1, 1, n), float("-inf"))
        y = torch.einsum("bhij,bjhc->bihc", logits.softmax(-1), v).reshape(b, n, d)
        x = x + self.out(y)
        return x + self.ffn(self.ln2(x))


class ResNet1D(nn.Module):
    """Dilated residual conv stack over time (as in the T2M-GPT / MoMask VQ-VAEs):
    x + conv1x1(relu(conv3_dilated(relu(x)))), dilation 3^i. x (B, C, T) -> same shape."""

    def __init__(self, dim: int, layers: int):
        super().__init__()
        self.convs = nn.ModuleList(
            nn.Sequential(
                nn.ReLU(),
                nn.Conv1d(dim, dim, 3, padding=3**i, dilation=3**i),
                nn.ReLU(),
                nn.Conv1d(dim, dim, 1),
            )
            for i in range(layers)
        )

    def forward(self, x):
        for c in self.convs:
            x = x + c(x)
        return x


def down_conv(dim: int, stride: int) -> nn.Conv1d:
    """A conv that divides T by stride exactly when stride divides T (k 4, p 1 for 2)."""
    if stride == 1:
        return nn.Conv1d(dim, dim, 3, padding=1)
    return nn.Conv1d(dim, dim, 2 * stride, stride=stride, padding=stride // 2)


class Up(nn.Module):
    """Nearest upsampling by `stride` then a conv: T -> T * stride."""

    def __init__(self, dim: int, stride: int):
        super().__init__()
        self.stride = stride
        self.conv = nn.Conv1d(dim, dim, 3, padding=1)

    def forward(self, x):
        if self.stride > 1:
            # Each frame repeated `stride` times by broadcasting (repeat_interleave exports
            # with the traced length frozen in).
            x = (x.unsqueeze(-1) + x.new_zeros(self.stride)).flatten(-2)
        return self.conv(x)


def over_time(x: torch.Tensor, fn) -> torch.Tensor:
    """Apply fn (B*, C, T) -> (B*, C, T') to every token of x (B, T, N, C) -> (B, T', N, C)."""
    b, t, n, c = x.shape
    y = fn(x.permute(0, 2, 3, 1).flatten(0, 1))  # flatten: sizes stay dynamic in ONNX
    return y.reshape(b, n, c, y.shape[-1]).permute(0, 3, 1, 2)


def over_joints(x: torch.Tensor, layer: Attention, mask: torch.Tensor) -> torch.Tensor:
    """Apply a joint-set attention layer at every frame: x (B, T, N, C), mask (B, N)."""
    b, t, n, c = x.shape
    m = (mask.unsqueeze(1) & torch.ones_like(x[..., 0], dtype=torch.bool)).flatten(0, 1)
    return layer(x.flatten(0, 1), m).reshape(b, t, n, c)


def masked_mse(a: torch.Tensor, b: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean squared error over (B, T, J, C) where mask (B, J) is True."""
    m = mask.view(mask.shape[0], 1, -1, 1).to(a.dtype)
    return ((a - b).pow(2) * m).sum() / (m.sum() * a.shape[1] * a.shape[-1]).clamp(min=1)


def mlp(i: int, h: int, o: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(i, h), nn.GELU(), nn.Linear(h, o))


def dummy_mask(x: torch.Tensor) -> torch.Tensor:
    """An all-True (B, J) mask for x (B, ..., J, C) when none is given."""
    return torch.ones_like(x[..., 0], dtype=torch.bool)


__all__ = [
    "Attention",
    "ResNet1D",
    "Up",
    "down_conv",
    "over_time",
    "over_joints",
    "masked_mse",
    "mlp",
    "dummy_mask",
    "F",
]
