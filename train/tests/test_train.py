"""The trainer on the dev shards with a tiny config: losses fall, checkpoints resume, and
under torchrun (2 CPU processes, gloo) the replicas agree."""

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from necro import data as D
from necro import export
from necro import train as T
from necro.config import (
    EvaluatorConfig,
    GeneratorConfig,
    OptimConfig,
    OwOConfig,
    QuantizerConfig,
    RunConfig,
    TATConfig,
    named,
)
from necro.text_encoder import EmbeddingCache

ROOT = Path(__file__).resolve().parents[2]


def tiny(kind="nec", iters=6, owo_iters=3):
    return RunConfig(
        name=f"tiny-{kind}", kind=kind,
        owo=OwOConfig(dim=16, blocks=1, heads=2, edge_dim=8, pairs=32),
        tat=TATConfig(dim=16, blocks=2, conv_layers=1, transformer_layers=1, heads=2,
                      strides=[2, 1], window=16),
        quantizer=QuantizerConfig(type="rvq", depth=2, codebook_size=16),
        evaluator=EvaluatorConfig(dim=16, hidden=16, transformer_layers=1, heads=2, window=16),
        optim=OptimConfig(iters=iters, batch_size=4, lr=1e-3, lr_min=1e-4, warmup=1),
        owo_optim=OptimConfig(iters=owo_iters, batch_size=4, lr=1e-3, lr_min=1e-4, warmup=1),
        log_every=1, ckpt_every=2,
    )  # fmt: skip


@pytest.fixture(scope="module")
def name_cache(data_dir, tmp_path_factory):
    """The name embeddings of the dev skeletons, computed once for all runs here."""
    path = tmp_path_factory.mktemp("cache") / "names.npz"
    skeletons = D.read_skeletons(data_dir)
    D.attach_name_embeddings(skeletons, EmbeddingCache(path))
    return path


def seeded(out, name_cache):
    (out / "cache").mkdir(parents=True, exist_ok=True)
    shutil.copy(name_cache, out / "cache" / "names.npz")
    return out


def test_train_then_resume(data_dir, name_cache, tmp_path, monkeypatch):
    out = seeded(tmp_path / "run", name_cache)
    cfg = tiny("nec")
    real = D.motion_batch
    calls = {"n": 0}

    def dies_at_step_5(*a, **k):
        calls["n"] += 1
        if calls["n"] == 5:
            raise KeyboardInterrupt("simulated crash")
        return real(*a, **k)

    monkeypatch.setattr(D, "motion_batch", dies_at_step_5)
    with pytest.raises(KeyboardInterrupt):
        T.train(cfg, data_dir, out)
    saved = torch.load(out / "ckpt.pt", weights_only=False)
    assert saved["stage"] == "main" and saved["step"] == 4  # the last checkpoint (every 2)
    assert not list(out.glob("*.tmp"))
    monkeypatch.setattr(D, "motion_batch", real)
    state = T.train(cfg, data_dir, out)
    assert state["stage"] == "done" and state["step"] == 6
    steps = [r["step"] for r in state["history"]["main"]]
    assert steps[-2:] == [5, 6]  # resumed at step 4, not from 0
    assert (out / "loss-curve.png").stat().st_size > 1000
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["test"]) == {"human", "quadruped"}
    assert summary["owo_test"]["skeletons"] >= 1
    train = {c.skeleton for c in D.read_clips(data_dir, ("train",))}
    assert state["extra"]["train_skeletons"] == sorted(train)
    # Another config in the same folder is refused.
    with pytest.raises(ValueError, match="another config"):
        T.train(tiny("nec", iters=7), data_dir, out)


def test_ddp_two_cpu_processes_agree(data_dir, name_cache, tmp_path):
    out = seeded(tmp_path / "ddp", name_cache)
    cfg_file = tmp_path / "tiny.json"
    cfg_file.write_text(json.dumps(tiny("nec", iters=3, owo_iters=2).to_dict()))
    env = {**os.environ, "OMP_NUM_THREADS": "1", "CUDA_VISIBLE_DEVICES": ""}
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--nproc_per_node",
        "2",
        "--master_port",
        "29617",
        "-m",
        "necro.train",
        "--config",
        str(cfg_file),
        "--data",
        str(data_dir),
        "--out",
        str(out),
        "--threads",
        "1",
        "--dump-replicas",
    ]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    r0, r1 = torch.load(out / "replica-0.pt"), torch.load(out / "replica-1.pt")
    assert r0.numel() > 1000
    torch.testing.assert_close(r0, r1, atol=1e-6, rtol=0)
    state = torch.load(out / "ckpt.pt", weights_only=False)
    assert state["stage"] == "done"
    # The ranks trained on different batches: the loss rows average both.
    assert len(state["history"]["main"]) == 3


def test_max_minutes_pauses_with_a_checkpoint(data_dir, name_cache, tmp_path):
    out = seeded(tmp_path / "paused", name_cache)
    cfg_file = tmp_path / "tiny.json"
    cfg_file.write_text(json.dumps(tiny("zeropad", iters=500).to_dict()))
    cmd = [
        sys.executable,
        "-m",
        "necro.train",
        "--config",
        str(cfg_file),
        "--data",
        str(data_dir),
        "--out",
        str(out),
        "--threads",
        "1",
        "--max-minutes",
        "0.05",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 3, done.stderr[-2000:]
    assert "paused at step" in done.stdout
    state = torch.load(out / "ckpt.pt", weights_only=False)
    assert state["stage"] == "main" and 0 < state["step"] < 500


def test_the_velocity_loss_counts_shaking_not_an_offset(data_dir, name_cache, tmp_path):
    ref = torch.randn(2, 8, 5, 3)
    mask = torch.ones(2, 5, dtype=torch.bool)
    assert T.velocity_loss(ref + 0.3, ref, mask) < 1e-12
    # Every joint 0.1 to one side, then to the other: steps of 0.2 in one of 3 coordinates.
    side = torch.tensor([0.1, -0.1] * 4).view(1, 8, 1, 1) * torch.tensor([1.0, 0, 0])
    assert torch.isclose(T.velocity_loss(ref + side, ref, mask), torch.tensor(0.04 / 3))
    cfg = tiny("nec", iters=2, owo_iters=1)
    cfg.loss.velocity = 10.0
    state = T.train(cfg, data_dir, seeded(tmp_path / "run", name_cache))
    assert all(r["velocity"] > 0 for r in state["history"]["main"])


def test_bone_jitter_scales_each_bone_within_its_bounds():
    torch.manual_seed(0)
    offsets = torch.randn(4, 30, 3)
    out = T.jitter_bones(offsets, 0.2)
    k = out.norm(dim=-1) / offsets.norm(dim=-1)
    assert k.min() >= 0.8 - 1e-6 and k.max() <= 1.2 + 1e-6
    assert k.std() > 0.05  # one factor per bone, not one per skeleton
    # Directions kept: only the lengths change.
    cos = torch.nn.functional.cosine_similarity(out, offsets, dim=-1)
    assert torch.allclose(cos, torch.ones_like(cos), atol=1e-5)


def test_the_generator_trains_on_the_codes_of_the_captioned_clips(data_dir, tmp_path):
    cfg = RunConfig(
        name="tiny-generator",
        kind="generator",
        generator=GeneratorConfig(dim=16, layers=1, heads=2, max_steps=64),
        optim=OptimConfig(iters=3, batch_size=4, lr=1e-3, lr_min=1e-4, warmup=1),
        rest_pose_prob=0.0,
        log_every=1,
    )
    state = T.train(cfg, data_dir, tmp_path / "gen")
    assert state["stage"] == "done" and state["step"] == 3
    extra = state["extra"]
    shipped = json.loads((ROOT / "models/nec-rvq6/model.json").read_text())["quantizer"]
    assert (extra["codebook"], extra["depth"]) == (shipped["codebook_size"], shipped["depth"])
    captioned = [c for c in D.read_clips(data_dir, ("train",)) if c.texts]
    assert extra["captions"]["clips"] == len(captioned) > 0
    assert len(extra["lengths"]) == len(captioned)
    codes = dict(np.load(tmp_path / "gen" / "cache" / "codes.npz"))
    c = captioned[0]
    assert codes[c.id].shape == (-(-len(c.theta) // 4), shipped["depth"])
    assert codes[c.id].min() >= 0 and codes[c.id].max() < shipped["codebook_size"]
    # Exported: both transformers agree with onnxruntime on other lengths and batch sizes.
    export.main([str(tmp_path / "gen"), "--out", str(tmp_path / "generator")])
    meta = json.loads((tmp_path / "generator" / "model.json").read_text())
    assert meta["kind"] == "generator" and meta["tokenizer"] == "nec-rvq6"
    assert meta["tokens"] == {"mask": shipped["codebook_size"], "pad": shipped["codebook_size"] + 1}
    assert set(meta["parity"]) == {"masked.onnx", "residual.onnx"}
    assert max(meta["parity"].values()) < 1e-4


def test_command_line_overrides_reach_the_config():
    args = argparse.Namespace(iters=100, owo_iters=None, log_every=None, batch_size=None, seed=3)
    cfg = T.parse_overrides(named("small-nec-rvq6"), args)
    assert (cfg.seed, cfg.optim.iters, cfg.optim.warmup) == (3, 100, 10)
    assert cfg.owo_optim == named("small-nec-rvq6").owo_optim
