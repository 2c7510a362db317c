#!/usr/bin/env python3
"""DataLoader throughput: train/'s batches (necro.data: BucketBatches + motion_batch) against
uvu.Dataset + torch's DataLoader + uvu.collate, on one dataset folder, in one process.

    .venv/bin/python bench/loader.py [DATA] [--epochs 3] [--workers 0,2]

DATA defaults to /work/dev-data (the dev build, pipelines/dev.toml). Both sides read the
shards first (timed apart: "load"), then make the same batches (the train split's windows of
64 frames, batch 32, one epoch of BucketBatches' order) with zero name embeddings (the text
encoder is not what is measured), each twice, timing the second. Prints windows/s and the
ratio to train/'s loop. Since train/ reads through uvu.dataset, its loop is uvu.collate
without DataLoader (before, with its own reader: see bench/README.md).
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "train"))
import uvu
from necro import data as D


def zeros(names):
    return np.zeros((len(names), 384), dtype=np.float32)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", nargs="?", default="/work/dev-data")
    ap.add_argument("--epochs", type=int, default=3)
    ap.add_argument("--workers", default="0,2")
    a = ap.parse_args()
    torch.set_num_threads(1)

    t0 = time.perf_counter()
    skeletons = D.read_skeletons(Path(a.data))
    clips = D.read_clips(Path(a.data), ("train",))
    for s in skeletons.values():
        s.name_embeddings = zeros(s.canonical_names)
    load_train = time.perf_counter() - t0
    windows = D.make_windows(clips, 64, 4)
    joints = [clips[w.clip].theta.shape[1] for w in windows]
    sampler = D.BucketBatches(windows, joints, 32, seed=0)
    batches = [b for e in range(a.epochs) for b in sampler.epoch(e)]
    n = sum(len(b) for b in batches)

    for _ in range(
        2
    ):  # the second pass is timed (the first warms caches and allocators)
        t0 = time.perf_counter()
        for b in batches:
            D.motion_batch(clips, skeletons, [windows[i] for i in b])
    base = n / (time.perf_counter() - t0)
    rows = [("train/ (necro.data.motion_batch)", load_train, base)]

    t0 = time.perf_counter()
    ds = uvu.Dataset(a.data, split="train", window=64, multiple=4, embed=zeros)
    load_uvu = time.perf_counter() - t0
    assert len(ds) == len(windows), (len(ds), len(windows))
    for w in map(int, a.workers.split(",")):
        loader = torch.utils.data.DataLoader(
            ds,
            batch_sampler=batches,
            num_workers=w,
            collate_fn=lambda b: uvu.collate(b, "torch"),
        )
        for _ in range(2):
            t0 = time.perf_counter()
            for _ in loader:
                pass
        rows.append(
            (
                f"uvu.Dataset + DataLoader, {w} workers",
                load_uvu,
                n / (time.perf_counter() - t0),
            )
        )

    print(
        f"{a.data}: {len(clips)} train clips, {len(windows)} windows, {n} windows timed"
    )
    print(f"{'loader':42} {'load s':>7} {'windows/s':>10} {'ratio':>6}")
    for name, load, rate in rows:
        print(f"{name:42} {load:7.2f} {rate:10.0f} {rate / base:6.2f}")


if __name__ == "__main__":
    main()
