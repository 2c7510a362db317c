"""Held-out diagnostics computed at the end of training (training-side only; the benchmark
numbers of the cards come from Rust's `uvu eval`, the one metric implementation).

    python -m necro.report runs/NAME --data DIR     # re-run them on a finished run
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from .checkpoint import load_run
from .corpus import Corpus
from .dist import Dist
from .geometry import forward_kinematics, rest_positions, rot6d_to_matrix
from .owo import tree_from_lca


@torch.no_grad()
def owo_report(pre, corpus, split: str = "test", seed: int = 0) -> dict | None:
    """On the skeletons of `split` (held out from OwO pretraining): offset error (mean L2,
    diameter units), any-pair offset error, LCA accuracy (all pairs), tree reconstruction
    from the predicted LCAs (fraction of right parents, exact trees), and name retrieval
    among every canonical name of the dataset: for joints whose name is hidden from OwO
    (15%, seeded) and with every name hidden (structure alone)."""
    hashes = sorted(h for h, s in corpus.skel_split.items() if s == split)
    if not hashes:
        return None
    pre = pre.cpu().eval()
    b = corpus.skeleton_batch(hashes)
    mask, parents = b["mask"], b["parents"]
    h, _ = pre.owo(b["name_emb"], parents, b["offsets"], mask)
    heads = pre.heads
    valid = mask & (parents >= 0)
    off_err = (heads.offsets(h, parents) - b["offsets"]).norm(dim=-1)[valid].mean().item()
    rest = rest_positions(parents, b["offsets"])
    pair = mask.unsqueeze(2) & mask.unsqueeze(1)
    d_err = (heads.pair_offsets(h) - (rest.unsqueeze(1) - rest.unsqueeze(2))).norm(dim=-1)
    logits = heads.lca_logits(h).masked_fill(~mask.view(len(hashes), 1, 1, -1), -1e9)
    pred = logits.argmax(-1)
    lca_acc = (pred == b["lca"])[pair].float().mean().item()
    right, total, exact = 0, 0, 0
    for i, hsh in enumerate(hashes):
        n = corpus.skeletons[hsh].joints
        rebuilt = tree_from_lca(pred[i, :n, :n].numpy())
        truth = corpus.skeletons[hsh].parents
        right += int((rebuilt[1:] == truth[1:]).sum())
        total += n - 1
        exact += int(np.array_equal(rebuilt, truth))
    vocab = sorted({n for s in corpus.skeletons.values() for n in s.canonical_names})
    vocab_emb = torch.from_numpy(corpus_vocab_embeddings(corpus, vocab))
    truth_idx = torch.full(mask.shape, -1, dtype=torch.long)
    for i, hsh in enumerate(hashes):
        names = corpus.skeletons[hsh].canonical_names
        truth_idx[i, : len(names)] = torch.tensor([vocab.index(n) for n in names])
    gen = torch.Generator().manual_seed(seed)
    hidden = (torch.rand(mask.shape, generator=gen) < 0.15) & mask

    def retrieval(hide):
        hh, _ = pre.owo(b["name_emb"], parents, b["offsets"], mask, ~hide)
        z = heads.name_vectors(hh)
        got = (z @ vocab_emb.T).argmax(-1)
        return (got == truth_idx)[hide].float().mean().item() if hide.any() else None

    return {
        "skeletons": len(hashes),
        "joints": int(mask.sum()),
        "offset_error": off_err,
        "pair_offset_error": d_err[pair].mean().item(),
        "lca_accuracy": lca_acc,
        "tree_parent_accuracy": right / max(total, 1),
        "trees_exact": f"{exact}/{len(hashes)}",
        "name_retrieval_hidden_15pct": retrieval(hidden),
        "name_retrieval_all_hidden": retrieval(mask.clone()),
        "name_vocabulary": len(vocab),
    }


def corpus_vocab_embeddings(corpus, vocab: list[str]) -> np.ndarray:
    table = {}
    for s in corpus.skeletons.values():
        for n, e in zip(s.canonical_names, s.name_embeddings, strict=True):
            table[n] = e
    return np.stack([table[n] for n in vocab])


def clip_errors(out: torch.Tensor, theta: torch.Tensor, parents, offsets) -> dict:
    """MPJPE, MPJPE-NT (root translation removed) and GeoDist (degrees) of one clip,
    (1, T, J, 9) each, as DESIGN.md "Metrics" defines them."""
    p_hat, _ = forward_kinematics(out, parents, offsets)
    p, _ = forward_kinematics(theta, parents, offsets)
    mpjpe = (p_hat - p).norm(dim=-1).mean().item()
    nt = ((p_hat - p_hat[:, :, :1]) - (p - p[:, :, :1])).norm(dim=-1).mean().item()
    r_hat, r = rot6d_to_matrix(out[..., 3:9]), rot6d_to_matrix(theta[..., 3:9])
    tr = (r.transpose(-1, -2) @ r_hat).diagonal(dim1=-2, dim2=-1).sum(-1)
    geo = torch.rad2deg(torch.arccos(((tr - 1) / 2).clamp(-1, 1))).mean().item()
    return {"mpjpe": mpjpe, "mpjpe_nt": nt, "geodist_deg": geo}


@torch.no_grad()
def tokenizer_report(model, clips, corpus) -> dict:
    """Reconstruction errors per subset on `clips` (each whole, cut to a multiple of the
    downsampling): means over all frames and joints of the subset, as `uvu eval`'s."""
    model = model.cpu().eval()
    r = model.downsample
    acc: dict[str, dict[str, float]] = {}
    weights: dict[str, int] = {}  # frames x joints per subset
    for c in clips:
        t = c.frames // r * r
        if t < r:
            continue
        sk = corpus.skeletons[c.skeleton]
        if hasattr(model, "max_joints") and sk.joints > model.max_joints:
            continue
        theta = torch.from_numpy(c.theta[:t].copy()).unsqueeze(0)
        theta[0, 0, 0, 0:3] = 0
        skel = {
            "name_emb": torch.from_numpy(sk.name_embeddings).unsqueeze(0),
            "parents": torch.from_numpy(sk.parents).unsqueeze(0),
            "offsets": torch.from_numpy(sk.offsets).unsqueeze(0),
            "mask": torch.ones(1, sk.joints, dtype=torch.bool),
        }
        out, _, _, _ = model(theta, skel)
        e = clip_errors(out, theta, skel["parents"], skel["offsets"])
        a = acc.setdefault(
            c.subset, {"clips": 0, "frames": 0, "mpjpe": 0.0, "mpjpe_nt": 0.0, "geodist_deg": 0.0}
        )
        a["clips"] += 1
        a["frames"] += t
        weights[c.subset] = weights.get(c.subset, 0) + t * sk.joints
        for k, v in e.items():
            a[k] += v * t * sk.joints
    for subset, a in acc.items():
        for k in ("mpjpe", "mpjpe_nt", "geodist_deg"):
            a[k] /= max(weights[subset], 1)
    return acc


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m necro.report", description=__doc__)
    ap.add_argument("run", type=Path)
    ap.add_argument("--data", type=Path, required=True)
    args = ap.parse_args(argv)
    cfg, pre, model, _ = load_run(args.run)
    corpus = Corpus(args.data, args.run / "cache", Dist(), None)
    out = {"owo_test": owo_report(pre, corpus, "test") if cfg.kind != "zeropad" else None}
    if cfg.kind in ("nec", "zeropad"):
        out["test"] = tokenizer_report(model, corpus.clips_of("test"), corpus)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
