"""TAT: the topology-agnostic tokenizer (DESIGN.md "Model"), and the NEC model (OwO + TAT).

Encoder: X_tj = MLP(Theta_tj) + Proj(h_j) with h = OwO(skeleton); a learnable virtual joint
is appended at every frame; L blocks each run a strided conv1d + ResNet1D over time (per
joint) and a transformer over the joints (per frame, padded joints masked). Only the
virtual joint's sequence (B, T/r, d) is quantized (VQ or RVQ). The decoder mirrors it: the
TARGET skeleton's OwO embeddings at every (downsampled) frame plus the quantized virtual
joint, transformer over joints then upsampling + ResNet1D over time, and an MLP to Theta.
With `codes_to_joints` (the named configs) each joint token also starts with the code
vector, X_tj = Proj(h_j) + Lin(zq_t), the mirror of the encoder's input sum; with
`pool_queries` (the named configs) the encoder's virtual joint starts as a learned pooling of
the joint tokens, the mirror of that broadcast; with `root_head` the root's row has its
own input and output MLPs; with `film` every decoder block first modulates each joint
token by its target joint's OwO embedding.
"""

from __future__ import annotations

import torch
from torch import nn

from .config import OwOConfig, QuantizerConfig, TATConfig
from .layers import Attention, ResNet1D, Up, down_conv, dummy_mask, mlp, over_joints, over_time
from .owo import OwO
from .quantizer import ResidualVQ

IDENTITY = torch.tensor([0.0, 0, 0, 1, 0, 0, 0, 1, 0])  # a Theta row: no motion, no rotation
# Theta's channels are multiplied by this inside the tokenizers and in the Theta loss: the
# root's displacement (std 0.010 / 0.010 / 0.028 diameters per frame on the dev train split)
# by 50, so that it weighs like the rot6D channels (std about 0.5) instead of about 2,000x
# less; left small, its per-frame errors integrate into a drifting trajectory.
THETA_SCALE = torch.tensor([50.0, 50, 50, 1, 1, 1, 1, 1, 1])


class _Block(nn.Module):
    def __init__(self, cfg: TATConfig, stride: int, up: bool):
        super().__init__()
        self.time = nn.Sequential(
            Up(cfg.dim, stride) if up else down_conv(cfg.dim, stride),
            ResNet1D(cfg.dim, cfg.conv_layers),
        )
        self.joints = nn.ModuleList(
            Attention(cfg.dim, cfg.heads) for _ in range(cfg.transformer_layers)
        )


def _with_virtual(x, v, mask):
    """x (B, T, J, d) + the virtual joint v (B, T, 1, d) -> (B, T, J+1, d) and its mask."""
    m = torch.cat([mask, torch.ones_like(mask[:, :1])], 1)
    return torch.cat([x, v], 2), m


def _root_apart(fn, root_fn, x):
    """fn over the joints of x (B, T, J, C), root_fn (when given) over the root, joint 0."""
    y = fn(x)
    if root_fn is None:
        return y
    return torch.cat([root_fn(x[:, :, :1]), y[:, :, 1:]], 2)


class _Pool(nn.Module):
    """K learned queries, each an attention-weighted sum of the (unmasked) joint tokens at
    every frame; the K sums are concatenated and projected: (B, T, J, d) -> (B, T, 1, d).
    Like the zero-pad baseline's first layer, which maps every joint's channels by its own
    weights, it lets the virtual joint take each joint's features by what the joint is."""

    def __init__(self, dim: int, queries: int):
        super().__init__()
        self.q = nn.Parameter(torch.randn(queries, dim) * dim**-0.5)
        self.key = nn.Linear(dim, dim)
        self.out = nn.Linear(queries * dim, dim)

    def forward(self, x, mask):
        logits = torch.einsum("btjc,kc->btkj", self.key(x), self.q)
        logits = logits.masked_fill(~mask.view(mask.shape[0], 1, 1, -1), float("-inf"))
        pooled = torch.einsum("btkj,btjc->btkc", logits.softmax(-1), x)  # (B, T, K, d)
        return self.out(pooled.flatten(2)).unsqueeze(2)


class TATEncoder(nn.Module):
    def __init__(self, cfg: TATConfig, owo_dim: int):
        super().__init__()
        self.inp = mlp(9, cfg.dim, cfg.dim)
        self.inp_root = mlp(9, cfg.dim, cfg.dim) if cfg.root_head else None
        self.skel = nn.Linear(owo_dim, cfg.dim)
        self.virtual = nn.Parameter(torch.randn(cfg.dim) * 0.02)
        self.pool = _Pool(cfg.dim, cfg.pool_queries) if cfg.pool_queries else None
        self.joint_map = None
        if cfg.virtual_sum:
            self.joint_map = nn.Linear(owo_dim, cfg.dim * cfg.dim)
            nn.init.zeros_(self.joint_map.weight)
            nn.init.zeros_(self.joint_map.bias)
        self.blocks = nn.ModuleList(_Block(cfg, s, up=False) for s in cfg.strides)
        self.out = nn.Linear(cfg.dim, cfg.dim)
        self.register_buffer("scale", THETA_SCALE, persistent=False)

    def forward(self, theta, h, mask):
        # theta (B, T, J, 9), h (B, J, do), mask (B, J) -> z (B, T/r, d)
        feats = _root_apart(self.inp, self.inp_root, theta * self.scale)
        x = feats + self.skel(h).unsqueeze(1)  # (B, T, J, d)
        v = self.virtual + torch.zeros_like(x[:, :, :1])  # (B, T, 1, d); no frozen sizes
        if self.pool is not None:
            v = v + self.pool(x, mask)
        if self.joint_map is not None:
            w = self.joint_map(h).unflatten(-1, (feats.shape[-1], -1))  # (B, J, d, d)
            m = mask.to(feats.dtype)
            summed = torch.einsum("btjc,bjcd,bj->btd", feats, w, m)
            v = v + (summed / m.sum(1).clamp(min=1).view(-1, 1, 1)).unsqueeze(2)
        x, m = _with_virtual(x, v, mask)  # (B, T, J+1, d)
        for blk in self.blocks:
            x = over_time(x, blk.time)
            for layer in blk.joints:
                x = over_joints(x, layer, m)
        return self.out(x[:, :, -1])


class TATDecoder(nn.Module):
    def __init__(self, cfg: TATConfig, owo_dim: int):
        super().__init__()
        self.skel = mlp(owo_dim, cfg.dim, cfg.dim)
        self.inp = nn.Linear(cfg.dim, cfg.dim)
        self.blocks = nn.ModuleList(_Block(cfg, s, up=True) for s in reversed(cfg.strides))
        self.out = mlp(cfg.dim, cfg.dim, 9)
        self.out_root = mlp(cfg.dim, cfg.dim, 9) if cfg.root_head else None
        self.codes_to_joints = cfg.codes_to_joints
        self.film = None
        if cfg.film:
            self.film = nn.ModuleList(nn.Linear(owo_dim, 2 * cfg.dim) for _ in cfg.strides)
            for f in self.film:
                nn.init.zeros_(f.weight)
                nn.init.zeros_(f.bias)
        self.register_buffer("identity", IDENTITY, persistent=False)
        self.register_buffer("scale", THETA_SCALE, persistent=False)

    def forward(self, zq, h, mask):
        # zq (B, T/r, d), h (B, J, do) of the TARGET skeleton, mask (B, J) -> (B, T, J, 9)
        v = self.inp(zq).unsqueeze(2)  # (B, T/r, 1, d)
        x = self.skel(h).unsqueeze(1) + (v if self.codes_to_joints else torch.zeros_like(v))
        x, m = _with_virtual(x, v, mask)  # (B, T/r, J+1, d), the virtual joint last
        for i, blk in enumerate(self.blocks):
            if self.film is not None:
                gamma, beta = self.film[i](h).unsqueeze(1).chunk(2, -1)  # (B, 1, J, d) each
                joints = x[:, :, :-1] * (1 + gamma) + beta
                x = torch.cat([joints, x[:, :, -1:]], 2)
            for layer in blk.joints:
                x = over_joints(x, layer, m)
            x = over_time(x, blk.time)
        # Predicted as a change from the identity rotation (rot6D [1, 0, 0, 0, 1, 0]), so an
        # untrained decoder starts at the rest pose rather than at random rotations.
        return _root_apart(self.out, self.out_root, x[:, :, :-1]) / self.scale + self.identity


class NEC(nn.Module):
    """OwO + TAT encoder + quantizer + TAT decoder. The trainer freezes OwO after its
    pretraining (paper: OwO is pretrained on skeletons alone, then conditions TAT)."""

    def __init__(self, owo: OwOConfig, tat: TATConfig, quantizer: QuantizerConfig):
        super().__init__()
        self.owo = OwO(owo)
        self.encoder = TATEncoder(tat, owo.dim)
        self.quantizer = ResidualVQ(quantizer, tat.dim)
        self.decoder = TATDecoder(tat, owo.dim)
        self.downsample = tat.downsample

    def skeleton(self, name_emb, parents, offsets, mask=None):
        """OwO joint embeddings (B, J, do)."""
        return self.owo(name_emb, parents, offsets, mask)[0]

    def forward(self, theta, src, dst=None):
        """Training path. src / dst: dicts with name_emb, parents, offsets, mask (dst
        defaults to src). Returns (theta_hat, codes, commitment loss, perplexity)."""
        dst = src if dst is None else dst
        with torch.no_grad():
            hs = self.skeleton(src["name_emb"], src["parents"], src["offsets"], src["mask"])
            hd = (
                hs
                if dst is src
                else self.skeleton(dst["name_emb"], dst["parents"], dst["offsets"], dst["mask"])
            )
        z = self.encoder(theta, hs, src["mask"])
        zq, codes, commit, ppl = self.quantizer(z)
        return self.decoder(zq, hd, dst["mask"]), codes, commit, ppl

    def encode(self, theta, name_emb, parents, offsets, mask=None):
        """theta (B, T, J, 9), T a multiple of downsample -> codes (B, T/r, R) int64."""
        mask = dummy_mask(name_emb) if mask is None else mask
        h = self.skeleton(name_emb, parents, offsets, mask)
        return self.quantizer.encode(self.encoder(theta, h, mask))

    def decode(self, codes, name_emb, parents, offsets, mask=None):
        """codes (B, T/r, R) + the target skeleton -> theta (B, T, J, 9)."""
        mask = dummy_mask(name_emb) if mask is None else mask
        h = self.skeleton(name_emb, parents, offsets, mask)
        return self.decoder(self.quantizer.decode(codes), h, mask)
