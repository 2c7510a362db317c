"""The dataset over real shards (the dev build), and the evaluator's labels."""

import dataclasses

import numpy as np
import pytest
import torch
from conftest import CORPUS

from necro import data as D
from necro.labels import CMU_INDEX, label, read_cmu_index


@pytest.fixture(scope="module")
def shards(data_dir):
    return D.read_skeletons(data_dir), D.read_clips(data_dir)


def test_read_shards(shards, data_dir):
    skeletons, clips = shards
    import json

    manifest = json.loads((data_dir / "manifest.json").read_text())
    assert len(clips) == manifest["clips"] and len(skeletons) == manifest["skeletons"]
    for c in clips[:50]:
        s = skeletons[c.skeleton]
        assert c.theta.shape == (c.frames, s.joints, 9)
        assert np.all(c.theta[0, 0, 0:3] == 0)  # no displacement at frame 0
        assert np.all(c.theta[:, 1:, 0:3] == 0)  # only the root carries displacement
        # rot6D columns are unit vectors
        np.testing.assert_allclose(np.linalg.norm(c.theta[..., 3:6], axis=-1), 1, atol=1e-4)
    assert {c.split for c in clips} <= {"train", "val", "test"}
    assert [c.id for c in D.read_clips(data_dir, ("test",))] == [
        c.id for c in clips if c.split == "test"
    ]


def test_skeleton_splits_hold_out_test_only_skeletons(shards):
    skeletons, clips = shards
    split = D.skeleton_splits(skeletons, clips)
    test = {h for h, s in split.items() if s == "test"}
    assert test, "the dev build has skeletons seen only in test clips"
    assert not test & {c.skeleton for c in clips if c.split == "train"}


def test_windows_and_buckets(shards):
    skeletons, clips = shards
    windows = D.make_windows(clips, 64, 4)
    assert all(w.length % 4 == 0 and w.length <= 64 for w in windows)
    assert all(w.start + w.length <= clips[w.clip].frames for w in windows)
    joints = [clips[w.clip].theta.shape[1] for w in windows]
    s0 = D.BucketBatches(windows, joints, 8, seed=1, rank=0, world=2)
    s1 = D.BucketBatches(windows, joints, 8, seed=1, rank=1, world=2)
    b0, b1 = s0.epoch(0), s1.epoch(0)
    assert len(b0) == len(b1) and not {tuple(b) for b in b0} & {tuple(b) for b in b1}
    assert b0 != s0.epoch(1)
    covered = sorted(i for b in D.BucketBatches(windows, joints, 8).epoch(0) for i in b)
    assert covered == list(range(len(windows)))  # one process, one epoch: every window once
    singles = [b for b in D.BucketBatches(windows, joints, 8).epoch(0) if len(b) == 1]
    assert singles, "the dev data has buckets of one window"
    assert all(len(b) >= 2 for b in D.BucketBatches(windows, joints, 8, min_size=2).epoch(0))
    for b in b0[:20]:
        assert len({windows[i].length for i in b}) == 1
        assert len({joints[i] // 8 for i in b}) == 1


def test_motion_batch_pads_joints(shards):
    skeletons, clips = shards
    # Two clips with different joint counts, windows of one length.
    a = next(i for i, c in enumerate(clips) if c.theta.shape[1] < 30 and c.frames >= 32)
    b = next(i for i, c in enumerate(clips) if c.theta.shape[1] > 40 and c.frames >= 32)
    for s in skeletons.values():
        s.name_embeddings = np.ones((s.joints, 384), dtype=np.float32)
    batch = D.motion_batch(clips, skeletons, [D.Window(a, 3, 32), D.Window(b, 0, 32)])
    ja, jb = clips[a].theta.shape[1], clips[b].theta.shape[1]
    assert batch["theta"].shape == (2, 32, jb, 9)
    assert batch["mask"][0].sum() == ja and batch["mask"][1].all()
    assert (batch["parents"][0, ja:] == -1).all()
    torch.testing.assert_close(batch["theta"][0, 1:, :ja], torch.from_numpy(clips[a].theta[4:35]))
    assert (batch["theta"][0, 0, 0, 0:3] == 0).all()
    pad = batch["theta"][0, :, ja:]
    assert (pad[..., 3:9] == torch.tensor([1.0, 0, 0, 0, 1, 0])).all()


def test_labels_from_file_names():
    assert label("human/bandai/x/dataset-2_walk-turn-left_elderly_002.bvh", {}) == (
        "walk turn left, elderly"
    )
    assert label("nonhuman/labrador/data/raw_mocap_data/dog_jump_002.bvh", {}) == "a dog jump"
    assert label("nonhuman/labrador/data/raw_mocap_data/dog_quad_walkrun_005.bvh", {}) == (
        "a dog walk and run"
    )
    assert label("nonhuman/mann_dog/MotionCapture/D1_ex03_KAN02_014.bvh", {}) is None
    cmu = {(9, 2): "run"}
    assert label("human/cmu/cmu_cgspeed_przestr/data/09/09_02.bvh", cmu) == "run"
    assert label("human/fixtures/pybvh/bvh_data/cmu_12_01_walk.bvh", {(12, 1): "walk"}) == "walk"
    assert label("human/opencollar/res/anims/poses/kneel.bvh", cmu) is None


def test_cmu_index():
    path = CORPUS / CMU_INDEX
    if not path.exists():
        pytest.skip(f"SKIPPED: no CMU index at {path}")
    cmu = read_cmu_index(path)
    assert len(cmu) > 2000
    assert cmu[(1, 2)] == "playground - climb"


def test_rest_pose_randomization_on_real_clips(shards):
    from necro.geometry import forward_kinematics, randomize_rest_pose

    skeletons, clips = shards
    picked = [next(c for c in clips if c.subset == s and c.frames >= 40)
              for s in ("human", "quadruped")]  # fmt: skip
    for c in picked:
        s = skeletons[c.skeleton]
        theta = torch.from_numpy(c.theta[:40]).double().unsqueeze(0)
        parents = torch.from_numpy(s.parents).unsqueeze(0)
        offsets = torch.from_numpy(s.offsets).double().unsqueeze(0)
        new_theta, new_off = randomize_rest_pose(theta, parents, offsets, torch.tensor([17]))
        before, _ = forward_kinematics(theta, parents, offsets)
        after, _ = forward_kinematics(new_theta, parents, new_off)
        torch.testing.assert_close(after, before, atol=1e-9, rtol=0)
        assert (new_off - offsets).abs().max() > 1e-3, c.id


def test_the_builds_captions_are_these_labels(shards):
    """pipelines/dev.toml's [captions] (src/dataset/captions.rs) write into `texts` exactly
    the labels necro.labels derives from raw paths: one rule, two implementations."""
    _, clips = shards
    path = CORPUS / CMU_INDEX
    if not path.exists():
        pytest.skip(f"SKIPPED: {path} is absent")
    cmu = read_cmu_index(path)
    assert any(c.texts for c in clips), "a dataset built before [captions]: rebuild it"
    for c in clips:
        assert (c.texts[0] if c.texts else None) == label(c.raw_path, cmu), c.raw_path


def test_rest_pose_randomization_is_uvu_augments(tmp_path):
    """necro.geometry.randomize_rest_pose and `uvu augment --rest-pose` (Rust) give the same
    Theta and offsets for the same clip and frame: one definition, two implementations."""
    import json
    import subprocess

    import pyarrow.parquet as pq
    from conftest import REPO

    from necro.geometry import randomize_rest_pose

    uvu = REPO / "target" / "debug" / "uvu"
    if not uvu.exists():
        pytest.skip(f"SKIPPED: no {uvu} (cargo build first)")
    ds, aug = tmp_path / "ds", tmp_path / "aug"
    run = {"check": True, "capture_output": True}
    subprocess.run([str(uvu), "build", "--source", "bvh", "--input", str(REPO / "samples"),
                    "--pipeline", str(REPO / "pipelines" / "samples.toml"), "--out", str(ds)],
                   **run)  # fmt: skip
    subprocess.run([str(uvu), "augment", "--data", str(ds), "--out", str(aug), "--rest-pose",
                    "2"], **run)  # fmt: skip
    source = {c.id: c for c in D.read_clips(ds)}
    skeletons = {**D.read_skeletons(ds), **D.read_skeletons(aug)}
    made = {c.id: c for c in D.read_clips(aug)}
    rows = pq.read_table(sorted(aug.glob("motions-*.parquet"))).to_pylist()
    assert len(rows) == 2 * len(source)
    for r in rows:
        src, t0 = source[r["augmented_from"]], json.loads(r["augmentation"])["t0"]
        s, a = skeletons[src.skeleton], skeletons[r["skeleton"]]
        theta = torch.from_numpy(src.theta).double().unsqueeze(0)
        parents = torch.from_numpy(s.parents).unsqueeze(0)
        offsets = torch.from_numpy(s.offsets).double().unsqueeze(0)
        new_theta, new_off = randomize_rest_pose(theta, parents, offsets, torch.tensor([t0]))
        np.testing.assert_allclose(new_off[0].numpy(), a.offsets, atol=1e-5, err_msg=r["id"])
        np.testing.assert_allclose(new_theta[0].numpy(), made[r["id"]].theta, atol=1e-4)


def test_balanced_sampling_gives_rare_skeletons_their_share():
    clips = [D.Clip(id=f"c{i}", skeleton="big" if i < 9 else "rare", split="train",
                    subset="human", species="human", fps=30.0,
                    theta=np.zeros((64, 20, 9), np.float32), start_position=np.zeros(3),
                    raw_path="", texts=[])
             for i in range(10)]  # fmt: skip
    windows = [D.Window(i, s, 16) for i in range(10) for s in range(0, 48, 16)]
    joints = [20] * len(windows)
    rare = [k for k, w in enumerate(windows) if w.clip == 9]

    def share(balance):
        weights = D.skeleton_weights(clips, windows, balance) if balance else None
        sampler = D.BucketBatches(windows, joints, 4, seed=0, weights=weights)
        drawn = [k for e in range(200) for b in sampler.epoch(e) for k in b]
        return sum(k in rare for k in drawn) / len(drawn)

    assert abs(share(0.0) - 0.1) < 0.02  # every window once per epoch: 1 clip in 10
    assert abs(share(1.0) - 0.5) < 0.05  # each skeleton its share
    assert 0.2 < share(0.5) < 0.3  # 1/sqrt(n): sqrt(3) / (sqrt(27) + sqrt(3)) = 0.25


def test_held_out_skeletons_are_test_even_without_clips(shards):
    skeletons, clips = shards
    split = D.skeleton_splits(skeletons, clips)
    held = [h for h, s in skeletons.items() if s.held_out]
    with_clips = {c.skeleton for c in clips}
    if not held:
        pytest.skip("SKIPPED: this dataset holds no skeleton out")
    assert all(split[h] == "test" for h in held)
    train = {c.skeleton for c in clips if c.split == "train"}
    assert not set(held) & train
    # The dev build keeps skeletons of too-short OpenCollar files, held out with the corpus.
    assert any(h not in with_clips for h in held)


def rest_positions(parents, offsets):
    at = np.zeros((len(parents), 3))
    for k in range(1, len(parents)):
        at[k] = at[parents[k]] + offsets[k]
    return at


def test_augmented_skeletons_fold_scale_and_turn(shards):
    skeletons, _ = shards
    s = max(skeletons.values(), key=lambda s: s.joints)
    emb = np.arange(s.joints, dtype=np.float32)[:, None].repeat(4, 1)
    s = dataclasses.replace(s, name_embeddings=emb)
    rng = np.random.default_rng(0)
    # Folding alone keeps every kept joint at its rest position.
    folded = D.augmented_skeleton(s, rng, collapse=1.0, jitter=0.0, turn_deg=0.0)
    assert folded.joints < s.joints
    kept = [s.canonical_names.index(n) for n in folded.canonical_names]
    assert np.allclose(
        rest_positions(folded.parents, folded.offsets),
        rest_positions(s.parents, s.offsets)[kept],
        atol=1e-5,
    )
    assert (folded.parents[1:] < np.arange(1, folded.joints)).all()
    assert np.array_equal(folded.name_embeddings[:, 0], np.array(kept, dtype=np.float32))
    # A rest turn keeps the bone lengths, and moves the joints.
    turned = D.augmented_skeleton(s, rng, collapse=0.0, jitter=0.0, turn_deg=30.0)
    lengths = np.linalg.norm(s.offsets, axis=1)
    assert np.allclose(np.linalg.norm(turned.offsets, axis=1), lengths, atol=1e-5)
    assert not np.allclose(turned.offsets, s.offsets, atol=1e-3)
    # Scaling keeps the directions, each bone by its own factor within the bounds.
    scaled = D.augmented_skeleton(s, rng, collapse=0.0, jitter=0.2, turn_deg=0.0)
    bones = lengths > 1e-6
    k = np.linalg.norm(scaled.offsets, axis=1)[bones] / lengths[bones]
    assert k.min() >= 0.8 - 1e-5 and k.max() <= 1.2 + 1e-5 and k.std() > 0.05
