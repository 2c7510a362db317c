"""The text-motion evaluator (DESIGN.md "Model"; its embeddings give FID and R-Precision).

Motion tower: per joint MLP(Theta_tj) + Proj(h_j) with h = OwO(skeleton) (frozen), a
virtual joint per frame, transformer layers over the joints at each frame, then over time
two strided convs and a mean, and a projection to the shared space (L2-normalized).
Text tower: an MLP on the MiniLM sentence embedding (L2-normalized). Trained with a
symmetric InfoNCE (CLIP, Radford et al. 2021); windows that share a label are all positives.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from .config import EvaluatorConfig, OwOConfig
from .layers import Attention, ResNet1D, down_conv, dummy_mask, mlp, over_joints
from .owo import OwO
from .text_encoder import DIM as TEXT_DIM


class MotionTower(nn.Module):
    def __init__(self, cfg: EvaluatorConfig, owo_dim: int):
        super().__init__()
        d = cfg.hidden
        self.inp = mlp(9, d, d)
        self.skel = nn.Linear(owo_dim, d)
        self.virtual = nn.Parameter(torch.randn(d) * 0.02)
        self.joints = nn.ModuleList(Attention(d, cfg.heads) for _ in range(cfg.transformer_layers))
        self.time = nn.Sequential(down_conv(d, 2), ResNet1D(d, 1), down_conv(d, 2), ResNet1D(d, 1))
        self.norm = nn.LayerNorm(d)
        self.out = nn.Linear(d, cfg.dim)

    def forward(self, theta, h, mask):
        # theta (B, T, J, 9), h (B, J, do), mask (B, J) -> (B, dim), unit length
        b, t = theta.shape[:2]
        x = self.inp(theta) + self.skel(h).unsqueeze(1)
        x = torch.cat([x, self.virtual + torch.zeros_like(x[:, :, :1])], 2)
        m = torch.cat([mask, torch.ones_like(mask[:, :1])], 1)
        for layer in self.joints:
            x = over_joints(x, layer, m)
        # Pool the joints (masked mean, the virtual joint included) rather than take the
        # virtual joint alone: with it alone, the untrained tower gave nearly one embedding
        # for every clip (spread 3e-4) and the contrastive loss stayed at chance.
        w = m.to(x.dtype).view(m.shape[0], 1, -1, 1)
        pooled = (x * w).sum(2) / w.sum(2)  # (B, T, d)
        y = self.norm(self.time(pooled.transpose(1, 2)).mean(-1))  # (B, d)
        return F.normalize(self.out(y), dim=-1)


class TextTower(nn.Module):
    def __init__(self, cfg: EvaluatorConfig):
        super().__init__()
        self.net = mlp(TEXT_DIM, 2 * cfg.dim, cfg.dim)
        # The mean MiniLM embedding of the training labels, subtracted first: the labels
        # share a large common direction that otherwise maps them all to one point.
        self.register_buffer("center", torch.zeros(TEXT_DIM))

    def forward(self, text_emb):
        # text_emb (B, 384) MiniLM -> (B, dim), unit length
        return F.normalize(self.net(F.normalize(text_emb - self.center, dim=-1)), dim=-1)


class Evaluator(nn.Module):
    def __init__(self, owo: OwOConfig, cfg: EvaluatorConfig):
        super().__init__()
        self.owo = OwO(owo)
        self.motion = MotionTower(cfg, owo.dim)
        self.text = TextTower(cfg)
        self.log_scale = nn.Parameter(torch.tensor(math.log(1.0 / cfg.tau)))

    def embed_motion(self, theta, name_emb, parents, offsets, mask=None):
        mask = dummy_mask(name_emb) if mask is None else mask
        h = self.owo(name_emb, parents, offsets, mask)[0]
        return self.motion(theta, h, mask)

    def loss(self, motion_z, text_z, label_ids):
        """Symmetric InfoNCE; every pair with the same label id is a positive."""
        logits = motion_z @ text_z.T * self.log_scale.exp().clamp(max=100)
        same = (label_ids.unsqueeze(0) == label_ids.unsqueeze(1)).float()
        target = same / same.sum(-1, keepdim=True)
        m2t = -(target * logits.log_softmax(-1)).sum(-1).mean()
        t2m = -(target * logits.T.log_softmax(-1)).sum(-1).mean()
        return 0.5 * (m2t + t2m)
