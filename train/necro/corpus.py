"""One dataset folder as training and the diagnostics see it: skeletons and clips with their
name embeddings, the skeleton splits, LCA matrices and the evaluator's labels."""

from __future__ import annotations

from pathlib import Path

import torch

from . import data as D
from .dist import Dist
from .labels import CMU_INDEX, clip_label, read_cmu_index
from .owo import lca_matrix
from .text_encoder import EmbeddingCache


class Corpus:
    """The shards of one dataset folder, with name (and label) embeddings attached."""

    def __init__(self, data: Path, cache_dir: Path, dist: Dist, corpus_root: Path | None):
        self.skeletons = D.read_skeletons(data)
        self.clips = D.read_clips(data)
        if dist.main:  # rank 0 fills the cache, the others read it
            D.attach_name_embeddings(self.skeletons, EmbeddingCache(cache_dir / "names.npz"))
        dist.barrier()
        D.attach_name_embeddings(self.skeletons, EmbeddingCache(cache_dir / "names.npz"))
        self.skel_split = D.skeleton_splits(self.skeletons, self.clips)
        self.lca = {h: torch.from_numpy(lca_matrix(s.parents)) for h, s in self.skeletons.items()}
        self.corpus_root = corpus_root
        self.cache_dir = cache_dir
        self.dist = dist

    def clips_of(self, split: str) -> list[D.Clip]:
        return [c for c in self.clips if c.split == split]

    def skeleton_batch(self, hashes: list[str]) -> dict:
        return self.batch_of([self.skeletons[h] for h in hashes])

    def batch_of(self, skels: list[D.Skeleton]) -> dict:
        """D.skeleton_batch with the LCA matrices (computed for a skeleton not in the
        corpus, such as an augmented one)."""
        b = D.skeleton_batch(skels)
        j = b["parents"].shape[1]
        lca = torch.zeros(len(skels), j, j, dtype=torch.long)
        for i, s in enumerate(skels):
            m = self.lca.get(s.hash)
            m = torch.from_numpy(lca_matrix(s.parents)) if m is None else m
            lca[i, : s.joints, : s.joints] = m
        b["lca"] = lca
        return b

    def labels(self, clips: list[D.Clip]) -> list[str | None]:
        """Evaluator labels (necro.labels): texts, else raw_path with the CMU index."""
        cmu = {}
        if self.corpus_root is not None and (self.corpus_root / CMU_INDEX).exists():
            cmu = read_cmu_index(self.corpus_root / CMU_INDEX)
        return [clip_label(c.texts, c.raw_path, cmu) for c in clips]
