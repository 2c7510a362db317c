"""Training batches over the shards that `uvu build` / `uvu augment` write.

The shards are read by uvu.dataset (python/, the `uvu` package: one reader for train/ and
for users), which also pads joints (mask False, parent -1, identity rotation). Here:
name embeddings, skeleton splits, and batches grouping windows of one length and similar
joint counts (length bucketing), so that time is never padded.
"""

from __future__ import annotations

import random

import numpy as np
import torch
from uvu.dataset import (  # noqa: F401 (Window, make_windows, read_*: this module's API)
    Clip,
    Skeleton,
    Window,
    collate,
    make_windows,
    pad_skeletons,
    read_clips,
    read_skeletons,
    window_item,
)

from .text_encoder import EmbeddingCache


def attach_name_embeddings(skeletons: dict[str, Skeleton], cache: EmbeddingCache) -> None:
    """Fill each skeleton's name_embeddings: MiniLM of its canonical names, as written."""
    names = sorted({n for s in skeletons.values() for n in s.canonical_names})
    table = dict(zip(names, cache.get(names), strict=True))
    for s in skeletons.values():
        s.name_embeddings = np.stack([table[n] for n in s.canonical_names]).astype(np.float32)


def skeleton_splits(skeletons: dict[str, Skeleton], clips: list[Clip]) -> dict[str, str]:
    """Held-out skeletons: those the build's split holds out (its corpus or its hash, with or
    without clips) and those whose clips are all in the test split. Others (skeletons of
    train clips, and of other rejected too-short files) are train: OwO pretrains on them."""
    train = {c.skeleton for c in clips if c.split == "train"}
    test = {c.skeleton for c in clips if c.split == "test"}
    return {
        h: ("test" if s.held_out or (h in test and h not in train) else "train")
        for h, s in skeletons.items()
    }


def augmented_skeleton(
    s: Skeleton, rng: np.random.Generator, collapse=0.15, jitter=0.2, turn_deg=30.0
) -> Skeleton:
    """Another skeleton from `s` for OwO pretraining: each single-child joint folded into
    its child with probability `collapse` (the child keeps its rest position, so the rest
    pose is unchanged), every bone scaled by a factor in [1 - jitter, 1 + jitter], then a
    random rest pose (each joint's rest turned up to `turn_deg` about a random axis, the
    offsets below it turned with it). Names and their embeddings follow the kept joints."""
    parents, j = s.parents, s.joints
    at = np.zeros((j, 3))  # rest positions: offsets summed from the root
    for k in range(1, j):
        at[k] = at[parents[k]] + s.offsets[k]
    children = np.bincount(parents[parents >= 0], minlength=j)
    keep = np.ones(j, dtype=bool)
    keep[1:] = ~((children[1:] == 1) & (rng.random(j - 1) < collapse))
    index = np.cumsum(keep) - 1
    kept = np.flatnonzero(keep)
    new_parents = np.full(len(kept), -1, dtype=np.int64)
    offsets = np.zeros((len(kept), 3))
    for n, k in enumerate(kept[1:], 1):
        a = parents[k]
        while not keep[a]:
            a = parents[a]
        new_parents[n] = index[a]
        offsets[n] = at[k] - at[a]
    offsets *= rng.uniform(1 - jitter, 1 + jitter, (len(kept), 1))
    turns = [axis_angle_matrix(rng.normal(size=3), np.radians(turn_deg) * rng.random())]
    for n in range(1, len(kept)):
        p = new_parents[n]
        offsets[n] = turns[p] @ offsets[n]
        turns.append(
            turns[p] @ axis_angle_matrix(rng.normal(size=3), np.radians(turn_deg) * rng.random())
        )
    emb = s.name_embeddings
    return Skeleton(
        hash=f"{s.hash}~",
        names=[s.names[k] for k in kept],
        canonical_names=[s.canonical_names[k] for k in kept],
        parents=new_parents,
        offsets=offsets.astype(np.float32),
        subset=s.subset,
        species=s.species,
        name_embeddings=None if emb is None else emb[kept],
    )


def axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """The rotation by `angle` (radians) about `axis` (Rodrigues)."""
    x, y, z = axis / np.linalg.norm(axis)
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def skeleton_batch(skels: list[Skeleton]) -> dict[str, torch.Tensor]:
    """Pad skeletons to their largest J: name_emb (B, J, 384), parents (B, J) (padding -1),
    offsets (B, J, 3), mask (B, J) bool."""
    for s in skels:
        if s.name_embeddings is None:
            raise ValueError(f"skeleton {s.hash}: name embeddings not attached")
    items = [
        {"parents": s.parents, "offsets": s.offsets, "name_emb": s.name_embeddings} for s in skels
    ]
    return {k: torch.from_numpy(v) for k, v in pad_skeletons(items).items()}


class BucketBatches:
    """Batches of windows sharing a length and a joint-count bucket (length bucketing),
    shuffled per epoch with a seed; under DDP each rank takes every world-th batch, all
    ranks the same number."""

    def __init__(
        self,
        windows,
        joint_counts,
        batch_size,
        seed=0,
        rank=0,
        world=1,
        bucket=8,
        min_size=1,
        weights=None,
    ):
        self.windows = windows
        # With weights, each epoch draws len(windows) windows with replacement by weight.
        self.weights = weights
        self.keys = [(w.length, joint_counts[k] // bucket) for k, w in enumerate(windows)]
        # Batches smaller than min_size are dropped (the evaluator asks for 2: one window
        # gives a contrastive loss nothing to contrast).
        self.min_size = min_size
        self.batch_size = batch_size
        self.seed, self.rank, self.world = seed, rank, world
        self.groups = self._groups(range(len(windows)))

    def _groups(self, picked) -> list[list[int]]:
        groups: dict[tuple[int, int], list[int]] = {}
        for k in picked:
            groups.setdefault(self.keys[k], []).append(k)
        return [groups[k] for k in sorted(groups)]

    def epoch(self, epoch: int) -> list[list[int]]:
        rng = random.Random(self.seed * 100003 + epoch)
        groups = self.groups
        if self.weights is not None:
            n = len(self.windows)
            groups = self._groups(sorted(rng.choices(range(n), weights=self.weights, k=n)))
        batches = []
        for g in groups:
            g = g[:]
            rng.shuffle(g)
            cut = [g[i : i + self.batch_size] for i in range(0, len(g), self.batch_size)]
            batches += [c for c in cut if len(c) >= self.min_size]
        rng.shuffle(batches)
        n = len(batches) // self.world * self.world
        return batches[self.rank : n : self.world]


def skeleton_weights(clips: list[Clip], windows: list[Window], balance: float) -> list[float]:
    """Each window's sampling weight n_s^-balance, n_s the windows of its skeleton."""
    skeleton = [clips[w.clip].skeleton for w in windows]
    counts: dict[str, int] = {}
    for s in skeleton:
        counts[s] = counts.get(s, 0) + 1
    return [counts[s] ** -balance for s in skeleton]


def motion_batch(
    clips: list[Clip], skeletons: dict[str, Skeleton], windows: list[Window]
) -> dict[str, torch.Tensor]:
    """Windows of one length -> theta (B, T, J, 9) padded with identity joints, plus the
    skeleton tensors of skeleton_batch (uvu.collate; its other fields ride along)."""
    lengths = {w.length for w in windows}
    if len(lengths) != 1:
        raise ValueError(f"a batch mixes window lengths {sorted(lengths)}")
    items = []
    for w in windows:
        c = clips[w.clip]
        s = skeletons[c.skeleton]
        if s.name_embeddings is None:
            raise ValueError(f"skeleton {s.hash}: name embeddings not attached")
        items.append(window_item(c, s, w.start, w.length))
    return collate(items, tensors="torch")
