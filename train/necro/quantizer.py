"""VQ and residual VQ with EMA codebooks, written plainly so that the code lookup (argmin
over squared distances) and the code -> vector gather export to ONNX.

VQ-VAE (van den Oord et al. 2017): codebooks updated by exponential moving averages of the
assigned vectors, a commitment loss beta * |z - sg(q)|^2, the straight-through estimator.
RVQ (SoundStream, Zeghidour et al. 2021): stage r quantizes the residual left by stages < r.
A code whose EMA usage falls below `reset_below` of the uniform share (inputs per step / K)
is restarted on a random input of the batch.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from .config import QuantizerConfig


def nearest(x: torch.Tensor, codebook: torch.Tensor) -> torch.Tensor:
    """Index of the nearest code (squared L2) for each row: x (M, D), codebook (K, D) -> (M,)."""
    d = (x * x).sum(-1, keepdim=True) - 2 * x @ codebook.T + (codebook * codebook).sum(-1)
    return d.argmin(-1)


class Codebook(nn.Module):
    def __init__(self, size: int, dim: int, decay: float, reset_below: float):
        super().__init__()
        self.decay, self.reset_below = decay, reset_below
        self.register_buffer("embed", torch.randn(size, dim) * 0.1)
        self.register_buffer("ema_count", torch.ones(size))
        self.register_buffer("ema_sum", self.embed.clone())
        self.register_buffer("initialized", torch.tensor(False))

    @torch.no_grad()
    def update(self, x: torch.Tensor, idx: torch.Tensor) -> None:
        """EMA step on rows x (M, D) assigned to idx (M,); under DDP, summed over ranks."""
        if not bool(self.initialized):  # start from data (k-means++-free, a random draw)
            pick = torch.randint(0, x.shape[0], (self.embed.shape[0],), device=x.device)
            share = x.shape[0] / self.embed.shape[0]
            self.embed.copy_(x[pick])
            self.ema_sum.copy_(x[pick] * share)  # so that ema_sum / ema_count == embed
            self.ema_count.fill_(share)
            self.initialized.fill_(True)
            if torch.distributed.is_initialized():
                torch.distributed.broadcast(self.embed, 0)
                torch.distributed.broadcast(self.ema_sum, 0)
            return
        onehot = F.one_hot(idx, self.embed.shape[0]).to(x.dtype)  # (M, K)
        count = onehot.sum(0)
        total = onehot.T @ x
        if torch.distributed.is_initialized():
            torch.distributed.all_reduce(count)
            torch.distributed.all_reduce(total)
        self.ema_count.mul_(self.decay).add_(count, alpha=1 - self.decay)
        self.ema_sum.mul_(self.decay).add_(total, alpha=1 - self.decay)
        n = self.ema_count.sum()
        smoothed = (self.ema_count + 1e-5) / (n + self.embed.shape[0] * 1e-5) * n  # Laplace
        self.embed.copy_(self.ema_sum / smoothed.unsqueeze(1))
        # A code whose EMA usage falls well below its uniform share of the step's inputs is
        # restarted on a random input of the batch (the "reset" of MoMask's EMA quantizer);
        # without it a few codes take every input and the rest never move. The threshold is
        # relative: a fixed "one vector per step" restarts nearly every code each step when
        # a step has fewer inputs than codes, which copies the batch into the codebook and
        # leaves training without a bottleneck.
        share = count.sum() / self.embed.shape[0]
        dead = self.ema_count < self.reset_below * share
        if dead.any():
            pick = torch.randint(0, x.shape[0], (int(dead.sum()),), device=x.device)
            fresh = x[pick]
            if torch.distributed.is_initialized():
                torch.distributed.broadcast(fresh, 0)
            self.embed[dead] = fresh
            self.ema_sum[dead] = fresh * share
            self.ema_count[dead] = share


class ResidualVQ(nn.Module):
    """R codebooks of K codes on vectors of size `dim`; R = 1 is plain VQ."""

    def __init__(self, cfg: QuantizerConfig, dim: int):
        super().__init__()
        self.cfg = cfg
        self.books = nn.ModuleList(
            Codebook(cfg.codebook_size, dim, cfg.ema_decay, cfg.reset_below)
            for _ in range(cfg.depth)
        )

    def encode(self, z: torch.Tensor) -> torch.Tensor:
        """z (..., D) -> codes (..., R) int64."""
        flat = z.flatten(0, -2)
        residual = flat
        codes = []
        for book in self.books:
            idx = nearest(residual, book.embed)
            residual = residual - book.embed[idx]
            codes.append(idx)
        return torch.stack(codes, -1).reshape(*z.shape[:-1], len(self.books))

    def decode(self, codes: torch.Tensor) -> torch.Tensor:
        """codes (..., R) int64 -> the summed code vectors (..., D)."""
        out = self.books[0].embed[codes[..., 0]]
        for r in range(1, len(self.books)):
            out = out + self.books[r].embed[codes[..., r]]
        return out

    def forward(self, z: torch.Tensor):
        """Training path: (straight-through quantized z, codes, commitment loss, perplexity
        of each stage's codes in the batch (R,): the code usage per RVQ stage)."""
        flat = z.flatten(0, -2)
        residual = flat.detach()
        quant = torch.zeros_like(flat)
        codes = []
        for book in self.books:
            idx = nearest(residual, book.embed)
            q = book.embed[idx].clone()
            if self.training:
                book.update(residual, idx)
                if not self.cfg.lookup_before_update:
                    idx = nearest(residual, book.embed)
                    q = book.embed[idx]
            quant = quant + q
            residual = residual - q
            codes.append(idx)
        commit = F.mse_loss(flat, quant.detach())
        out = flat + (quant - flat).detach()  # straight-through
        probs = F.one_hot(torch.stack(codes), self.cfg.codebook_size).float().mean(1)  # (R, K)
        perplexity = torch.exp(-(probs * (probs + 1e-10).log()).sum(-1))
        codes_t = torch.stack(codes, -1).reshape(*z.shape[:-1], len(self.books))
        return out.reshape(z.shape), codes_t, commit, perplexity
