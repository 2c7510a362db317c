"""ONNX export of tiny untrained models: PyTorch vs onnxruntime on another T and J than
traced (max abs diff <= 1e-4; codes identical), and model.json's contract keys."""

import json
from pathlib import Path

import pytest
import torch

from necro.config import EvaluatorConfig, OwOConfig, QuantizerConfig, RunConfig, TATConfig
from necro.evaluator import Evaluator
from necro.export import data_line, export_models, model_json, sample_skeleton, sample_theta
from necro.owo import OwO
from necro.tat import NEC
from necro.zeropad import ZeroPad


def tiny(kind, qtype="rvq", depth=2):
    return RunConfig(
        name=f"tiny-{kind}", kind=kind,
        owo=OwOConfig(dim=16, blocks=1, heads=2, edge_dim=8),
        tat=TATConfig(dim=16, blocks=2, conv_layers=1, transformer_layers=1, heads=2,
                      strides=[2, 1], window=16, codes_to_joints=True, pool_queries=2,
                      root_head=True),
        quantizer=QuantizerConfig(type=qtype, depth=depth, codebook_size=8),
        evaluator=EvaluatorConfig(dim=16, hidden=16, transformer_layers=1, heads=2),
    )  # fmt: skip


def warm_codebooks(model):
    """Give the codebooks data-like entries (an untrained book is one random draw)."""
    for book in model.quantizer.books:
        book.embed.normal_(0, 0.5)


@pytest.mark.parametrize("qtype,depth", [("rvq", 2), ("vq", 1)])
def test_nec_export(tmp_path, qtype, depth):
    torch.manual_seed(0)
    cfg = tiny("nec", qtype, depth)
    model = NEC(cfg.owo, cfg.tat, cfg.quantizer)
    warm_codebooks(model)
    files = export_models(cfg, model.owo, model, tmp_path)
    assert set(files) == {"owo", "encoder", "decoder"}
    for _, parity in files.values():
        assert parity <= 1e-4
    meta = model_json(cfg, files, tmp_path, True, {})
    for key in ("kind", "default", "variant", "quantizer", "downsample", "config", "onnx"):
        assert key in meta
    assert meta["variant"] == f"nec-{qtype}"
    assert meta["quantizer"] == {"type": qtype, "depth": depth, "codebook_size": 8}
    assert meta["downsample"] == 2
    enc = meta["files"]["encoder.onnx"]
    assert [i["name"] for i in enc["inputs"]] == ["theta", "name_embeddings", "parents", "offsets"]
    assert enc["inputs"][2]["dtype"] == "int64" and enc["outputs"][0]["dtype"] == "int64"
    assert enc["inputs"][0]["shape"] == ["batch", "frames", "joints", 9]
    json.dumps(meta)


def test_film_decoder_exports_and_conditions_on_the_skeleton(tmp_path):
    torch.manual_seed(0)
    cfg = tiny("nec")
    cfg.tat.film = True
    model = NEC(cfg.owo, cfg.tat, cfg.quantizer).eval()
    warm_codebooks(model)
    skel = list(sample_skeleton(5, 0).values())
    with torch.no_grad():
        codes = model.encode(sample_theta(16, 5, 0), *skel)
        plain = model.decode(codes, *skel)
        for f in model.decoder.film:  # zero at initialization: no change until trained
            torch.nn.init.normal_(f.weight, std=0.3)
        assert (model.decode(codes, *skel) - plain).abs().max() > 1e-3
    files = export_models(cfg, model.owo, model, tmp_path / "film")
    assert all(p <= 1e-4 for _, p in files.values())


def test_the_weighted_sum_virtual_joint_exports_and_reads_each_joint(tmp_path):
    torch.manual_seed(0)
    cfg = tiny("nec")
    cfg.tat.virtual_sum = True
    model = NEC(cfg.owo, cfg.tat, cfg.quantizer).eval()
    warm_codebooks(model)
    skel = list(sample_skeleton(5, 0).values())
    theta = sample_theta(16, 5, 0)
    with torch.no_grad():
        plain = model.encoder(theta, model.owo(*skel)[0], torch.ones(1, 5, dtype=torch.bool))
        torch.nn.init.normal_(model.encoder.joint_map.weight, std=0.3)  # zero until trained
        h = model.owo(*skel)[0]
        moved = model.encoder(theta, h, torch.ones(1, 5, dtype=torch.bool))
        assert (moved - plain).abs().max() > 1e-3
        # A padded joint changes nothing.
        padded = torch.cat([theta, theta[:, :, :1]], 2)
        hp = torch.cat([h, torch.randn(1, 1, h.shape[-1])], 1)
        mask = torch.tensor([[True] * 5 + [False]])
        assert torch.allclose(model.encoder(padded, hp, mask), moved, atol=1e-5)
    files = export_models(cfg, model.owo, model, tmp_path / "virtual")
    assert all(p <= 1e-4 for _, p in files.values())


def test_zeropad_export(tmp_path):
    torch.manual_seed(0)
    cfg = tiny("zeropad")
    model = ZeroPad(cfg.tat, cfg.quantizer, max_joints=12)
    warm_codebooks(model)
    files = export_models(cfg, OwO(cfg.owo), model, tmp_path)
    assert set(files) == {"encoder", "decoder"}
    assert all(p <= 1e-4 for _, p in files.values())
    with pytest.raises(ValueError, match="larger than the zero-pad layout"):
        model.check(13)


def test_evaluator_export(tmp_path):
    torch.manual_seed(0)
    cfg = tiny("evaluator")
    model = Evaluator(cfg.owo, cfg.evaluator)
    files = export_models(cfg, model.owo, model, tmp_path)
    assert set(files) == {"owo", "motion", "text"}
    assert all(p <= 1e-4 for _, p in files.values())


def test_the_card_says_how_the_data_was_built(tmp_path):
    root = Path(__file__).resolve().parents[2]
    build = {"source": "bvh", "input": str(root.parent / "corpus"), "pipeline_file": "p.toml"}
    (tmp_path / "build.json").write_text(json.dumps(build))
    line = data_line(tmp_path)
    assert line == "`uvu build --source bvh --input ../corpus --pipeline p.toml`"
    assert "without build.json" in data_line(tmp_path / "nothing")
