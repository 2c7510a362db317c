"""Text to motion over NEC codes (issue 20): a MoMask-style masked transformer over the
first RVQ layer's codes and a residual transformer for layers 2..R, both conditioned on
the caption's MiniLM embedding (dropped for a share of the steps: classifier-free
guidance). The codes are those of the shipped tokenizer, encoded once per clip from
Python with onnxruntime on its encoder.onnx (the same file `uvu tokenize` runs).

Token ids: 0..K-1 the codebook, K the mask, K+1 padding."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from . import data as D
from .config import GeneratorConfig
from .layers import Attention


def mask_id(codebook: int) -> int:
    return codebook


def pad_id(codebook: int) -> int:
    return codebook + 1


class Conditioned(nn.Module):
    """A transformer encoder over [condition, tokens]: the condition is the caption's
    embedding projected, or a learned null vector where `keep` is False."""

    def __init__(self, cfg: GeneratorConfig, text_dim: int):
        super().__init__()
        d = cfg.dim
        self.cond = nn.Linear(text_dim, d)
        self.null = nn.Parameter(torch.zeros(d))
        self.pos = nn.Parameter(0.02 * torch.randn(1, cfg.max_steps + 1, d))
        self.body = nn.ModuleList(Attention(d, cfg.heads, cfg.ff) for _ in range(cfg.layers))
        self.norm = nn.LayerNorm(d)

    def forward(self, x, text, keep, pad):
        """x (B, T, d) token embeddings, text (B, D), keep (B,) bool, pad (B, T) bool."""
        c = torch.where(keep[:, None], self.cond(text), self.null)
        h = torch.cat([c[:, None], x], 1) + self.pos[:, : x.shape[1] + 1]
        real = torch.cat([torch.ones_like(pad[:, :1]), ~pad], 1)
        for block in self.body:
            h = block(h, real)
        return self.norm(h[:, 1:])


class MaskedTransformer(nn.Module):
    """Logits (B, T, K) of the first layer's codes at every position, from tokens where
    the unknown ones are the mask id."""

    def __init__(self, cfg: GeneratorConfig, codebook: int, text_dim: int = 384):
        super().__init__()
        self.codebook = codebook
        self.tok = nn.Embedding(codebook + 2, cfg.dim)
        self.body = Conditioned(cfg, text_dim)
        self.head = nn.Linear(cfg.dim, codebook)

    def forward(self, tokens, text, keep, pad):
        return self.head(self.body(self.tok(tokens), text, keep, pad))


class ResidualTransformer(nn.Module):
    """Logits (B, T, K) of layer q's codes (q in 1..R-1, one per clip) from the codes of
    the layers below it, summed as embeddings (one table per layer), and q's embedding."""

    def __init__(self, cfg: GeneratorConfig, codebook: int, depth: int, text_dim: int = 384):
        super().__init__()
        self.codebook, self.depth = codebook, depth
        self.tok = nn.Embedding(depth * codebook, cfg.dim)
        self.layer = nn.Embedding(depth, cfg.dim)
        self.body = Conditioned(cfg, text_dim)
        self.head = nn.Parameter(0.02 * torch.randn(depth, cfg.dim, codebook))

    def forward(self, codes, q, text, keep, pad):
        """codes (B, T, R) (layers >= q are ignored), q (B,) int64."""
        r = torch.arange(self.depth, device=codes.device)
        ids = codes.clamp(0, self.codebook - 1) + r * self.codebook
        below = (r[None] < q[:, None]).to(self.tok.weight.dtype)  # (B, R)
        x = (self.tok(ids) * below[:, None, :, None]).sum(2) + self.layer(q)[:, None]
        h = self.body(x, text, keep, pad)
        return torch.einsum("btd,bdk->btk", h, self.head[q])


class Generator(nn.Module):
    def __init__(self, cfg: GeneratorConfig, codebook: int, depth: int):
        super().__init__()
        self.masked = MaskedTransformer(cfg, codebook)
        self.residual = ResidualTransformer(cfg, codebook, depth)


def cosine_mask(lengths: torch.Tensor, steps: int) -> torch.Tensor:
    """(B, T) bool: for each clip a share cos(u pi / 2) (u uniform) of its first
    `lengths` positions, at least one, chosen at random (MoMask's training schedule)."""
    b = len(lengths)
    ratio = torch.cos(torch.rand(b, device=lengths.device) * math.pi / 2)
    n = (ratio * lengths).ceil().clamp(min=1)
    scores = torch.rand(b, steps, device=lengths.device)
    pos = torch.arange(steps, device=lengths.device)
    scores = scores.masked_fill(pos[None] >= lengths[:, None], 2.0)
    rank = scores.argsort(1).argsort(1)
    return rank < n[:, None]


class GeneratorLoss(nn.Module):
    """forward(batch) -> the masked and residual cross-entropies (codes (B, T, R) long,
    lengths (B,), text_emb (B, D))."""

    def __init__(self, model: Generator, cfg: GeneratorConfig):
        super().__init__()
        self.model, self.cfg = model, cfg

    def forward(self, batch):
        codes, lengths, text = batch["codes"], batch["lengths"], batch["text_emb"]
        b, t, depth = codes.shape
        k = self.model.masked.codebook
        pad = torch.arange(t, device=codes.device)[None] >= lengths[:, None]
        keep = torch.rand(b, device=codes.device) >= self.cfg.cond_drop
        hidden = cosine_mask(lengths, t)
        first = codes[..., 0]
        tokens = torch.where(hidden, torch.full_like(first, mask_id(k)), first)
        tokens = tokens.masked_fill(pad, pad_id(k))
        logits = self.model.masked(tokens, text, keep, pad)
        out = {"masked": F.cross_entropy(logits[hidden], first[hidden])}
        out["_masked_accuracy"] = (logits[hidden].argmax(-1) == first[hidden]).float().mean()
        if depth > 1:
            q = torch.randint(1, depth, (b,), device=codes.device)
            logits = self.model.residual(codes, q, text, keep, pad)
            target = codes.gather(2, q[:, None, None].expand(b, t, 1))[..., 0]
            out["residual"] = F.cross_entropy(logits[~pad], target[~pad])
        return out


# ---------------------------------------------------------------- the codes of a corpus


def encode_clips(clips: list[D.Clip], skeletons: dict, tokenizer: Path) -> dict[str, np.ndarray]:
    """The codes (T/r, R) int64 of every clip, by the tokenizer's encoder.onnx (onnxruntime,
    CPU), each clip's Theta padded to a multiple of r by repeating its last frame with zero
    displacement, as `uvu tokenize` does."""
    import json

    import onnxruntime as ort

    info = json.loads((tokenizer / "model.json").read_text())
    r = int(info["downsample"])
    session = ort.InferenceSession(
        str(tokenizer / "encoder.onnx"), providers=["CPUExecutionProvider"]
    )
    out = {}
    for c in clips:
        s = skeletons[c.skeleton]
        theta = c.theta.astype(np.float32)
        extra = -len(theta) % r
        if extra:
            last = theta[-1:].copy()
            last[:, 0, :3] = 0.0
            theta = np.concatenate([theta, np.repeat(last, extra, 0)])
        feeds = {
            "theta": theta[None],
            "name_embeddings": s.name_embeddings[None].astype(np.float32),
            "parents": s.parents[None].astype(np.int64),
            "offsets": s.offsets[None].astype(np.float32),
        }
        out[c.id] = session.run(None, feeds)[0][0].astype(np.int64)
    return out


def code_batches(codes: list[np.ndarray], text_emb: list[np.ndarray], batch_size, seed, step):
    """Endless random batches: codes padded to the batch's longest (pad id), lengths, and
    one of each clip's captions' embeddings (text_emb[i]: (captions, D))."""
    rng = np.random.default_rng(seed * 7919 + step)
    while True:
        idx = rng.integers(0, len(codes), batch_size)
        t = max(len(codes[i]) for i in idx)
        depth = codes[idx[0]].shape[1]
        batch = np.zeros((batch_size, t, depth), dtype=np.int64)
        for n, i in enumerate(idx):
            batch[n, : len(codes[i])] = codes[i]
        yield {
            "codes": torch.from_numpy(batch),
            "lengths": torch.tensor([len(codes[i]) for i in idx]),
            "text_emb": torch.from_numpy(
                np.stack([text_emb[i][rng.integers(len(text_emb[i]))] for i in idx])
            ),
        }
