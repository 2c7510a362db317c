"""Datasets over the shards that `uvu build` / `uvu augment` write (schemas/README.md).

Only Parquet is read here (pyarrow), never BVH. Skeletons have different joint counts, so
batches pad joints (mask False, parent -1, identity rotation) and group windows of one
length and similar joint counts (length bucketing), so that time is never padded.
"""

from __future__ import annotations

import json
import random
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import torch

from .text_encoder import DIM, EmbeddingCache

IDENTITY_6D = np.array([1, 0, 0, 0, 1, 0], dtype=np.float32)


@dataclass
class Skeleton:
    hash: str
    names: list[str]  # raw
    canonical_names: list[str]
    parents: np.ndarray  # (J,) int64, root -1
    offsets: np.ndarray  # (J, 3) float32, diameter units
    subset: str
    species: str
    name_embeddings: np.ndarray | None = None  # (J, 384) float32, of the canonical names
    held_out: bool = False  # the build's split holds it out (skeletons.parquet `held_out`)

    @property
    def joints(self) -> int:
        return len(self.parents)


@dataclass
class Clip:
    id: str
    skeleton: str
    split: str
    subset: str
    species: str
    fps: float
    theta: np.ndarray  # (T, J, 9) float32
    start_position: np.ndarray  # (3,) float64
    raw_path: str
    texts: list[str]

    @property
    def frames(self) -> int:
        return self.theta.shape[0]


def read_skeletons(data: Path) -> dict[str, Skeleton]:
    """skeletons.parquet -> {hash: Skeleton}."""
    path = data / "skeletons.parquet"
    if not path.exists():
        raise FileNotFoundError(f"{path}: no skeletons.parquet (is {data} a uvu dataset folder?)")
    rows = pq.read_table(path).to_pylist()
    out = {}
    for r in rows:
        parents = np.asarray(r["parents"], dtype=np.int64)
        offsets = np.asarray(r["offsets"], dtype=np.float32).reshape(-1, 3)
        if len(offsets) != len(parents) or len(r["canonical_names"]) != len(parents):
            raise ValueError(f"{path}: skeleton {r['skeleton']}: names/parents/offsets disagree")
        if any(p >= j for j, p in enumerate(parents)) or parents[0] != -1:
            raise ValueError(f"{path}: skeleton {r['skeleton']}: a parent follows its child")
        out[r["skeleton"]] = Skeleton(
            hash=r["skeleton"],
            names=list(r["names"]),
            canonical_names=list(r["canonical_names"]),
            parents=parents,
            offsets=offsets,
            subset=r["subset"],
            species=r["species"],
            held_out=r.get("held_out") is not None,
        )
    return out


def read_clips(data: Path, splits: tuple[str, ...] | None = None) -> list[Clip]:
    """Every motions-*.parquet row (optionally only some splits), sorted by id."""
    manifest = data / "manifest.json"
    shards = (
        json.loads(manifest.read_text())["shards"]
        if manifest.exists()
        else sorted(p.name for p in data.glob("motions-*.parquet"))
    )
    if not shards:
        raise FileNotFoundError(f"{data}: no motions-*.parquet shards")
    cols = ["id", "skeleton", "split", "subset", "species", "fps", "frames", "theta"]
    cols += ["start_position", "raw_path", "texts"]
    clips = []
    for name in shards:
        path = data / name
        table = pq.read_table(path, columns=cols)
        theta_col = table.column("theta").combine_chunks()
        flat = theta_col.values.to_numpy(zero_copy_only=False).astype(np.float32)
        bounds = theta_col.offsets.to_numpy()
        meta = table.drop(["theta"]).to_pylist()
        for i, r in enumerate(meta):
            if splits is not None and r["split"] not in splits:
                continue  # (pyarrow's filter has no kernel for polars' string_view columns)
            t = flat[bounds[i] : bounds[i + 1]]
            frames = r["frames"]
            if frames <= 0 or t.size % (frames * 9):
                raise ValueError(
                    f"{path}: clip {r['id']}: theta has {t.size} values for {frames} frames"
                )
            clips.append(
                Clip(
                    id=r["id"],
                    skeleton=r["skeleton"],
                    split=r["split"],
                    subset=r["subset"],
                    species=r["species"],
                    fps=r["fps"],
                    theta=t.reshape(frames, -1, 9),
                    start_position=np.asarray(r["start_position"], dtype=np.float64),
                    raw_path=r["raw_path"],
                    texts=list(r["texts"] or []),
                )
            )
    clips.sort(key=lambda c: c.id)
    return clips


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


def skeleton_batch(skels: list[Skeleton]) -> dict[str, torch.Tensor]:
    """Pad skeletons to their largest J: name_emb (B, J, 384), parents (B, J) (padding -1),
    offsets (B, J, 3), mask (B, J) bool."""
    j = max(s.joints for s in skels)
    b = len(skels)
    emb = np.zeros((b, j, DIM), dtype=np.float32)
    parents = np.full((b, j), -1, dtype=np.int64)
    offsets = np.zeros((b, j, 3), dtype=np.float32)
    mask = np.zeros((b, j), dtype=bool)
    for i, s in enumerate(skels):
        n = s.joints
        if s.name_embeddings is None:
            raise ValueError(f"skeleton {s.hash}: name embeddings not attached")
        emb[i, :n] = s.name_embeddings
        parents[i, :n] = s.parents
        offsets[i, :n] = s.offsets
        mask[i, :n] = True
    return {
        "name_emb": torch.from_numpy(emb),
        "parents": torch.from_numpy(parents),
        "offsets": torch.from_numpy(offsets),
        "mask": torch.from_numpy(mask),
    }


@dataclass(frozen=True)
class Window:
    clip: int
    start: int
    length: int


def make_windows(clips: list[Clip], window: int, multiple: int) -> list[Window]:
    """Windows of `window` frames, half overlapping; a clip shorter than that gives one
    window of its length cut down to a multiple of `multiple` (the model's downsampling)."""
    out = []
    for i, c in enumerate(clips):
        length = min(window, c.frames // multiple * multiple)
        if length < multiple:
            continue
        step = max(length // 2, 1)
        for s in range(0, c.frames - length + 1, step):
            out.append(Window(i, s, length))
    return out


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
    skeleton tensors of skeleton_batch."""
    lengths = {w.length for w in windows}
    if len(lengths) != 1:
        raise ValueError(f"a batch mixes window lengths {sorted(lengths)}")
    skels = [skeletons[clips[w.clip].skeleton] for w in windows]
    out = skeleton_batch(skels)
    t = windows[0].length
    j = out["parents"].shape[1]
    theta = np.zeros((len(windows), t, j, 9), dtype=np.float32)
    theta[..., 3:9] = IDENTITY_6D
    for i, w in enumerate(windows):
        c = clips[w.clip]
        x = c.theta[w.start : w.start + t].copy()
        x[0, 0, 0:3] = 0.0  # the first frame of a window has no displacement (as frame 0)
        theta[i, :, : x.shape[1]] = x
    out["theta"] = torch.from_numpy(theta)
    return out
