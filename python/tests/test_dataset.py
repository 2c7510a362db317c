"""uvu.Dataset and uvu.collate on the dev build: the windows and batches train/ makes,
against the shards read here with pyarrow alone; a DataLoader with 2 workers; no torch
unless asked."""

import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch
from conftest import REPO

import uvu

sys.path.insert(0, str(REPO / "train"))
from necro import data as D  # noqa: E402


def fake_embed(names):
    """A stand-in for the name encoder: row k of the names given."""
    return np.arange(len(names) * 4, dtype=np.float32).reshape(-1, 4)


class Table:
    """train/'s EmbeddingCache interface over fake_embed()."""

    def get(self, names):
        return fake_embed(names)


@pytest.fixture(scope="module")
def test_split(data_dir):
    return uvu.Dataset(data_dir, split="test", window=64, multiple=4, embed=fake_embed)


def test_items_are_the_shards_windows(data_dir, test_split):
    rows = {}
    for shard in sorted(data_dir.glob("motions-*.parquet")):
        t = pq.read_table(shard, columns=["id", "split", "frames", "theta"]).to_pylist()
        rows.update({r["id"]: r for r in t if r["split"] == "test"})
    assert sorted(c.id for c in test_split.clips) == sorted(rows)
    want = 0
    for r in rows.values():  # windows of 64, half overlapping; shorter clips: one window
        length = min(64, r["frames"] // 4 * 4)
        want += len(range(0, r["frames"] - length + 1, max(length // 2, 1))) if length else 0
    assert len(test_split) == want
    for i in range(0, len(test_split), 37):
        item = test_split[i]
        r = rows[item["id"]]
        theta = np.asarray(r["theta"], dtype=np.float32).reshape(r["frames"], -1, 9)
        t = item["theta"].shape[0]
        expect = theta[item["start"] : item["start"] + t].copy()
        expect[0, 0, :3] = 0  # a window starts with no displacement
        assert np.array_equal(item["theta"], expect)
        assert len(item["parents"]) == theta.shape[1] == item["name_emb"].shape[0]


def test_collate_pads_joints_and_frames_with_the_identity(test_split):
    items = [test_split[i] for i in range(0, len(test_split), len(test_split) // 7)][:6]
    b = uvu.collate(items)
    n, t, j, _ = b["theta"].shape
    assert n == len(items) and j == max(len(it["parents"]) for it in items)
    for k, it in enumerate(items):
        tk, jk = it["theta"].shape[:2]
        assert np.array_equal(b["theta"][k, :tk, :jk], it["theta"])
        assert b["mask"][k].sum() == jk and b["frame_mask"][k].sum() == tk
        assert (b["parents"][k, jk:] == -1).all()
        pad = b["theta"][k, :, jk:].reshape(-1, 9)
        assert (pad == [0, 0, 0, 1, 0, 0, 0, 1, 0]).all()
    assert b["id"] == [it["id"] for it in items]


def test_a_dataloader_with_two_workers_gives_the_batches_train_makes(data_dir, test_split):
    skeletons = D.read_skeletons(data_dir)
    D.attach_name_embeddings(skeletons, Table())
    joints = [len(test_split.skeletons[c.skeleton].parents) for c in test_split.clips]
    windows = test_split.windows
    batches = D.BucketBatches(windows, [joints[w.clip] for w in windows], 16).epoch(0)
    loader = torch.utils.data.DataLoader(
        test_split, batch_sampler=batches, num_workers=2, collate_fn=collate_torch
    )
    seen = 0
    for idx, got in zip(batches, loader, strict=True):
        want = D.motion_batch(test_split.clips, skeletons, [windows[i] for i in idx])
        for k in ("theta", "parents", "offsets", "mask", "name_emb"):
            assert torch.equal(got[k], want[k]), k
        seen += len(idx)
    assert seen == len(test_split)


def collate_torch(items):
    return uvu.collate(items, tensors="torch")


def test_the_dataset_imports_no_torch(data_dir):
    code = (
        "import sys, uvu; ds = uvu.Dataset(sys.argv[1], split='test'); "
        "b = uvu.collate([ds[0], ds[1]]); assert 'torch' not in sys.modules, 'torch'; "
        "print(type(b['theta']).__name__)"
    )
    run = subprocess.run([sys.executable, "-c", code, str(data_dir)], capture_output=True)
    assert run.returncode == 0 and run.stdout.strip() == b"ndarray", run.stderr
