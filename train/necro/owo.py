"""OwO: the skeleton graph encoder (paper appendix C.2; DESIGN.md "Model").

Nodes: one per joint, initialized by a projection of its name's MiniLM embedding, plus one
global node linked both ways to every joint. Edges: the tree (both directions), the global
links and self-loops, each with features from both endpoints, its type and a sinusoidal
embedding of the offset between the endpoints. L edge-conditioned graph-attention blocks
(attention logits biased by the edge, messages carry the edge) with FFN + LayerNorm, and
edge updates. Dense (B, N, N) edges, N = J + 1 (global node last), so dynamic J exports.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from .config import OwOConfig
from .geometry import rest_positions
from .text_encoder import DIM as NAME_DIM

# Edge types (i attends to j).
SELF, TO_PARENT, TO_CHILD, TO_GLOBAL, FROM_GLOBAL, NONE = range(6)


def sinusoidal(x: torch.Tensor, freqs: int) -> torch.Tensor:
    """(..., 3) -> (..., 3 * 2 * freqs): sin and cos of x * 2^k * pi, k < freqs (NeRF-style)."""
    scales = (2.0 ** torch.arange(freqs, dtype=x.dtype, device=x.device)) * math.pi
    a = x.unsqueeze(-1) * scales  # (..., 3, F)
    return torch.cat([a.sin(), a.cos()], dim=-1).flatten(-2)


def graph(parents: torch.Tensor, offsets: torch.Tensor, mask: torch.Tensor):
    """Edge types (B, N, N) int64 and offset vectors p_j - p_i (B, N, N, 3) of the OwO graph."""
    bsz, joints = parents.shape
    idx = torch.arange(joints, device=parents.device)
    child_of = (parents.unsqueeze(-1) == idx.view(1, 1, -1)) & mask.unsqueeze(-1)  # i -> parent j
    types = torch.full((bsz, joints, joints), NONE, dtype=torch.long, device=parents.device)
    types = torch.where(child_of, torch.full_like(types, TO_PARENT), types)
    types = torch.where(child_of.transpose(1, 2), torch.full_like(types, TO_CHILD), types)
    eye = (idx.view(-1, 1) == idx.view(1, -1)).unsqueeze(0)  # (EyeLike has no bool kernel)
    types = torch.where(eye, torch.full_like(types, SELF), types)
    to_g = torch.where(mask, TO_GLOBAL, NONE).unsqueeze(-1)  # (B, J, 1)
    from_g = torch.where(mask, FROM_GLOBAL, NONE).unsqueeze(1)  # (B, 1, J)
    corner = torch.full((bsz, 1, 1), SELF, dtype=torch.long, device=parents.device)
    types = torch.cat([torch.cat([types, to_g], 2), torch.cat([from_g, corner], 2)], 1)
    # p_j - p_i: -offset_i when j is i's parent, offset_j when i is j's parent.
    cf = child_of.to(offsets.dtype).unsqueeze(-1)
    vec = -cf * offsets.unsqueeze(2) + cf.transpose(1, 2) * offsets.unsqueeze(1)
    vec = F.pad(vec, (0, 0, 0, 1, 0, 1))  # global edges: zero offset
    return types, vec


class Block(nn.Module):
    """Edge-conditioned graph attention + FFN, each with a residual and LayerNorm; then an
    edge update e_ij <- LN(e_ij + MLP(x_i, x_j, e_ij))."""

    def __init__(self, cfg: OwOConfig):
        super().__init__()
        d, de, self.h = cfg.dim, cfg.edge_dim, cfg.heads
        self.qkv = nn.Linear(d, 3 * d)
        self.edge_bias = nn.Linear(de, cfg.heads)
        self.edge_value = nn.Linear(de, d)
        self.out = nn.Linear(d, d)
        self.ln1, self.ln2, self.ln_e = nn.LayerNorm(d), nn.LayerNorm(d), nn.LayerNorm(de)
        self.ffn = nn.Sequential(
            nn.Linear(d, cfg.ffn_mult * d), nn.GELU(), nn.Linear(cfg.ffn_mult * d, d)
        )
        self.e_src, self.e_dst, self.e_self = nn.Linear(d, de), nn.Linear(d, de), nn.Linear(de, de)
        self.e_out = nn.Sequential(nn.GELU(), nn.Linear(de, de))

    def forward(self, x, e, adj):
        # x (B, N, d), e (B, N, N, de), adj (B, N, N) bool
        b, n, d = x.shape
        dh = d // self.h
        q, k, v = self.qkv(x).view(b, n, 3, self.h, dh).unbind(2)  # (B, N, H, dh)
        logits = torch.einsum("bihc,bjhc->bhij", q, k) / math.sqrt(dh)
        logits = logits + self.edge_bias(e).permute(0, 3, 1, 2)  # (B, H, N, N)
        logits = logits.masked_fill(~adj.unsqueeze(1), float("-inf"))
        att = logits.softmax(-1)
        ev = self.edge_value(e).view(b, n, n, self.h, dh)  # (B, N, N, H, dh)
        msg = torch.einsum("bhij,bjhc->bihc", att, v) + torch.einsum("bhij,bijhc->bihc", att, ev)
        x = self.ln1(x + self.out(msg.reshape(b, n, d)))
        x = self.ln2(x + self.ffn(x))
        upd = self.e_src(x).unsqueeze(2) + self.e_dst(x).unsqueeze(1) + self.e_self(e)
        e = self.ln_e(e + self.e_out(upd))
        return x, e


class OwO(nn.Module):
    """(name_emb (B, J, 384), parents (B, J), offsets (B, J, 3), mask (B, J)) ->
    joint embeddings h (B, J, d) and the global node g (B, d)."""

    def __init__(self, cfg: OwOConfig):
        super().__init__()
        self.cfg = cfg
        d, de = cfg.dim, cfg.edge_dim
        self.name_proj = nn.Linear(NAME_DIM, d)
        self.name_mask = nn.Parameter(torch.zeros(d))
        self.global_node = nn.Parameter(torch.randn(d) * 0.02)
        self.edge_type = nn.Embedding(NONE + 1, de)
        # An MLP on [x_i, x_j, sin(offset), offset], its first layer split by part so that
        # it broadcasts over (i, j) (no explicit N x N expand, which would freeze N in ONNX).
        self.edge_src = nn.Linear(d, de)
        self.edge_dst = nn.Linear(d, de, bias=False)
        self.edge_geo = nn.Linear(6 * cfg.offset_freqs + 3, de, bias=False)
        self.edge_out = nn.Sequential(nn.GELU(), nn.Linear(de, de))
        self.blocks = nn.ModuleList(Block(cfg) for _ in range(cfg.blocks))

    def forward(self, name_emb, parents, offsets, mask=None, name_keep=None):
        b, j, _ = name_emb.shape
        if mask is None:
            mask = torch.ones_like(name_emb[..., 0], dtype=torch.bool)
        x = self.name_proj(name_emb)
        if name_keep is not None:  # hidden names (the Con. objective's masking)
            x = torch.where(name_keep.unsqueeze(-1), x, self.name_mask.expand_as(x))
        g = self.global_node + torch.zeros_like(x[:, :1])  # (B, 1, d)
        x = torch.cat([x, g], dim=1)  # (B, N, d)
        types, vec = graph(parents, offsets, mask)
        adj = types != NONE
        geo = torch.cat([sinusoidal(vec, self.cfg.offset_freqs), vec], dim=-1)
        first = self.edge_src(x).unsqueeze(2) + self.edge_dst(x).unsqueeze(1) + self.edge_geo(geo)
        e = self.edge_out(first) + self.edge_type(types)
        for blk in self.blocks:
            x, e = blk(x, e, adj)
        return x[:, :j], x[:, j]


def lca_matrix(parents: np.ndarray) -> np.ndarray:
    """(J, J) lowest common ancestors of a tree given by parents (root -1, parents first)."""
    j = len(parents)
    depth = np.zeros(j, dtype=np.int64)
    for i in range(1, j):
        depth[i] = depth[parents[i]] + 1 if parents[i] >= 0 else 0
    out = np.zeros((j, j), dtype=np.int64)
    for a in range(j):
        for b in range(a, j):
            x, y = a, b
            while depth[x] > depth[y]:
                x = parents[x]
            while depth[y] > depth[x]:
                y = parents[y]
            while x != y:
                x, y = parents[x], parents[y]
            out[a, b] = out[b, a] = x
    return out


def tree_from_lca(lca: np.ndarray) -> np.ndarray:
    """Parents (J,) from an LCA matrix, by the paper's constructive proof: the root is the
    joint that is the LCA of itself with every other; the other joints split into the root's
    child subtrees (i, j share one iff LCA(i, j) != root); each subtree recurses, its own
    root's parent being the root. On a noisy (predicted) matrix the root is the joint that is
    most often its own pairs' LCA, and two joints share a subtree when they agree on most others."""
    j = lca.shape[0]
    parents = np.full(j, -1, dtype=np.int64)

    def solve(nodes: list[int], parent: int) -> None:
        sub = lca[np.ix_(nodes, nodes)]
        score = (sub == np.asarray(nodes)[:, None]).sum(1)
        root = nodes[int(np.argmax(score))]
        parents[root] = parent
        rest = [n for n in nodes if n != root]
        if not rest:
            return
        # Same subtree iff LCA != root. Two joints of one subtree have the same row of this
        # relation, so a pair is joined only when its rows agree on >= 3/4 of the joints:
        # exact on a true LCA matrix, and one wrong entry does not merge two subtrees.
        same = lca[np.ix_(rest, rest)] != root
        np.fill_diagonal(same, True)
        agree = (same[:, None, :] == same[None, :, :]).mean(-1) >= 0.75
        link = same & same.T & agree
        group = list(range(len(rest)))

        def find(a):
            while group[a] != a:
                group[a] = group[group[a]]
                a = group[a]
            return a

        for a, b in zip(*np.nonzero(np.triu(link, 1)), strict=True):
            group[find(a)] = find(b)
        subtrees: dict[int, list[int]] = {}
        for k, n in enumerate(rest):
            subtrees.setdefault(find(k), []).append(n)
        for s in subtrees.values():
            solve(s, root)

    solve(list(range(j)), -1)
    return parents


class PretextHeads(nn.Module):
    """The four pretext objectives of paper C.2 on OwO's joint embeddings; each switchable."""

    def __init__(self, cfg: OwOConfig):
        super().__init__()
        self.cfg = cfg
        d = cfg.dim
        self.offset = nn.Sequential(nn.Linear(2 * d, d), nn.GELU(), nn.Linear(d, 3))
        self.dist_a, self.dist_b = nn.Linear(d, d), nn.Linear(d, d)
        self.dist_out = nn.Sequential(nn.GELU(), nn.Linear(d, 3))
        self.lca_q, self.lca_qs, self.lca_k = nn.Linear(d, d), nn.Linear(d, d), nn.Linear(d, d)
        self.con = nn.Linear(d, NAME_DIM)
        self.log_scale = nn.Parameter(torch.tensor(math.log(1.0 / cfg.tau)))

    def offsets(self, h, parents):
        """Predicted offset of each joint from its parent (B, J, 3)."""
        b = torch.arange(h.shape[0], device=h.device).unsqueeze(1)
        hp = h[b, parents.clamp(min=0)]
        return self.offset(torch.cat([h, hp], -1))

    def pair_offsets(self, h):
        """Predicted rest p_j - p_i for every pair (B, J, J, 3)."""
        return self.dist_out(self.dist_a(h).unsqueeze(2) + self.dist_b(h).unsqueeze(1))

    def lca_logits(self, h, hi=None, hj=None):
        """Over joints m, how likely m is LCA(i, j), symmetric in (i, j): for every pair
        (B, J, J, J), or for given pair rows hi, hj (B, P, d) -> (B, P, J)."""
        if hi is None:
            hi, hj = h.unsqueeze(2), h.unsqueeze(1)
        q = self.lca_q(hi * hj) + self.lca_qs(hi) + self.lca_qs(hj)
        k = self.lca_k(h)
        return torch.einsum("b...c,bmc->b...m", q, k) / math.sqrt(h.shape[-1])

    def name_vectors(self, h):
        """Joint embeddings in the MiniLM space, L2-normalized (B, J, 384)."""
        return F.normalize(self.con(h), dim=-1)

    def losses(self, h, batch) -> dict[str, torch.Tensor]:
        """Weighted loss per enabled objective; batch has parents, offsets, mask, name_emb, lca."""
        cfg, mask, parents = self.cfg, batch["mask"], batch["parents"]
        out = {}
        if cfg.offset:
            valid = mask & (parents >= 0)
            err = (self.offsets(h, parents) - batch["offsets"]).pow(2).sum(-1)
            out["offset"] = cfg.geo_weight * (err * valid).sum() / valid.sum().clamp(min=1)
        # Dist. and LCA on `pairs` random pairs per skeleton (all J^2 pairs cost J^3 for LCA).
        b = h.shape[0]
        n = mask.sum(1, keepdim=True)  # real joints come first
        i = (torch.rand(b, cfg.pairs, device=h.device) * n).long()
        j = (torch.rand(b, cfg.pairs, device=h.device) * n).long()
        rows = torch.arange(b, device=h.device).unsqueeze(1)
        hi, hj = h[rows, i], h[rows, j]
        if cfg.dist:
            rest = rest_positions(parents, batch["offsets"])
            target = rest[rows, j] - rest[rows, i]
            pred = self.dist_out(self.dist_a(hi) + self.dist_b(hj))
            out["dist"] = cfg.geo_weight * (pred - target).pow(2).sum(-1).mean()
        if cfg.lca:
            logits = self.lca_logits(h, hi, hj).masked_fill(~mask.unsqueeze(1), -1e9)
            out["lca"] = cfg.lca_weight * F.cross_entropy(
                logits.flatten(0, 1), batch["lca"][rows, i, j].flatten()
            )
        if cfg.con:
            z = self.name_vectors(h)[mask]  # (M, 384)
            names = batch["name_emb"][mask]  # (M, 384), unit vectors
            logits = z @ names.T * self.log_scale.exp().clamp(max=100)
            same = (names @ names.T > 0.9999).float()  # several joints may share a name
            target = same / same.sum(-1, keepdim=True)
            keep = batch.get("name_hidden")
            ce = -(target * logits.log_softmax(-1)).sum(-1)
            if keep is not None and keep[mask].any():
                ce = ce[keep[mask]]  # the hidden names: the ones OwO must infer
            out["con"] = cfg.con_weight * ce.mean()
        return out
