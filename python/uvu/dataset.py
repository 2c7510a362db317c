"""The shards of a uvu dataset folder (`uvu build`, `uvu augment`; schemas/README.md) as
numpy: skeletons, clips, windows, and `Dataset`, a map-style dataset for PyTorch's
DataLoader with `collate`, which pads joints (and frames) as train/ does.

Reads Parquet with pyarrow; imports torch only for `collate(..., tensors="torch")`.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# rot6D of the identity rotation: what padded joints and frames hold.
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
    name_embeddings: np.ndarray | None = None  # (J, D) float32, of the canonical names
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
    import pyarrow.parquet as pq

    path = Path(data) / "skeletons.parquet"
    if not path.exists():
        raise FileNotFoundError(f"{path}: no skeletons.parquet (is {data} a uvu dataset folder?)")
    out = {}
    for r in pq.read_table(path).to_pylist():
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


def read_clips(data: Path, splits: Sequence[str] | None = None) -> list[Clip]:
    """Every motions-*.parquet row (optionally only some splits), sorted by id."""
    import pyarrow.parquet as pq

    data = Path(data)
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


def window_item(clip: Clip, skeleton: Skeleton, start: int, length: int) -> dict:
    """One window as a dict of numpy arrays (see Dataset)."""
    theta = clip.theta[start : start + length].copy()
    theta[0, 0, 0:3] = 0.0  # the first frame of a window has no displacement (as frame 0)
    item = {
        "id": clip.id,
        "start": start,
        "theta": theta,
        "parents": skeleton.parents,
        "offsets": skeleton.offsets,
        "canonical_names": skeleton.canonical_names,
        "texts": clip.texts,
        "skeleton": skeleton.hash,
        "subset": clip.subset,
        "species": clip.species,
    }
    if skeleton.name_embeddings is not None:
        item["name_emb"] = skeleton.name_embeddings
    return item


def pad_skeletons(items: Sequence[dict]) -> dict[str, np.ndarray]:
    """Skeletons (dicts with parents, offsets, optionally name_emb) padded to their largest
    J: parents (B, J) int64 (padding -1), offsets (B, J, 3), mask (B, J) bool, name_emb
    (B, J, D) when every item has one."""
    j = max(len(it["parents"]) for it in items)
    b = len(items)
    parents = np.full((b, j), -1, dtype=np.int64)
    offsets = np.zeros((b, j, 3), dtype=np.float32)
    mask = np.zeros((b, j), dtype=bool)
    with_emb = all(it.get("name_emb") is not None for it in items)
    if with_emb:
        emb = np.zeros((b, j, items[0]["name_emb"].shape[1]), dtype=np.float32)
    for i, it in enumerate(items):
        n = len(it["parents"])
        parents[i, :n] = it["parents"]
        offsets[i, :n] = it["offsets"]
        mask[i, :n] = True
        if with_emb:
            emb[i, :n] = it["name_emb"]
    out = {"parents": parents, "offsets": offsets, "mask": mask}
    if with_emb:
        out["name_emb"] = emb
    return out


def collate(items: Sequence[dict], tensors: str = "numpy") -> dict:
    """Dataset items -> one batch: theta (B, T, J, 9) float32 with padded joints and frames
    holding the identity (zero displacement, identity rot6D), frame_mask (B, T) bool, the
    padded skeletons of pad_skeletons, and the other fields as lists. tensors="torch" gives
    torch tensors instead of numpy arrays."""
    if tensors not in ("numpy", "torch"):
        raise ValueError(f"tensors={tensors!r}: it must be 'numpy' or 'torch'")
    out = pad_skeletons(items)
    t = max(it["theta"].shape[0] for it in items)
    b, j = out["parents"].shape
    theta = np.zeros((b, t, j, 9), dtype=np.float32)
    theta[..., 3:9] = IDENTITY_6D
    frame_mask = np.zeros((b, t), dtype=bool)
    for i, it in enumerate(items):
        x = it["theta"]
        theta[i, : x.shape[0], : x.shape[1]] = x
        frame_mask[i, : x.shape[0]] = True
    out["theta"] = theta
    out["frame_mask"] = frame_mask
    for k in items[0]:
        if k not in out and k not in ("name_emb",):
            out[k] = [it[k] for it in items]
    if tensors == "torch":
        import torch

        out = {k: torch.from_numpy(v) if isinstance(v, np.ndarray) else v for k, v in out.items()}
    return out


class Dataset:
    """The windows of one split of a uvu dataset folder, as a map-style dataset.

    Item i is a dict: theta (T, J, 9) float32 (Theta, CONTRACTS.md; the first frame's
    displacement zeroed), parents (J,) int64, offsets (J, 3) float32 (diameter units),
    canonical_names, texts, id, start (the window's first frame in the clip), skeleton
    (hash), subset, species, and name_emb (J, D) when `embed` is given: a function from a
    list of names to a (N, D) array, called once for every distinct name.

    Windows are `window` frames long, half overlapping; a shorter clip gives one window cut
    down to a multiple of `multiple`. split=None takes every split. Use with
    torch.utils.data.DataLoader(ds, batch_size=..., collate_fn=uvu.collate); items are
    plain numpy, so any num_workers works.
    """

    def __init__(
        self,
        path: str | Path,
        split: str | None = "train",
        window: int = 64,
        multiple: int = 4,
        embed: Callable[[list[str]], np.ndarray] | None = None,
    ):
        if window < 1 or multiple < 1:
            raise ValueError(f"window={window}, multiple={multiple}: both must be >= 1")
        self.path = Path(path)
        self.skeletons = read_skeletons(self.path)
        self.clips = read_clips(self.path, None if split is None else (split,))
        self.windows = make_windows(self.clips, window, multiple)
        if embed is not None:
            names = sorted({n for s in self.skeletons.values() for n in s.canonical_names})
            table = dict(zip(names, np.asarray(embed(names), dtype=np.float32), strict=True))
            for s in self.skeletons.values():
                s.name_embeddings = np.stack([table[n] for n in s.canonical_names])

    def __len__(self) -> int:
        return len(self.windows)

    def __getitem__(self, i: int) -> dict:
        w = self.windows[i]
        clip = self.clips[w.clip]
        return window_item(clip, self.skeletons[clip.skeleton], w.start, w.length)

    def __repr__(self) -> str:
        return f"uvu.Dataset({str(self.path)!r}: {len(self.clips)} clips, {len(self)} windows)"
