"""TAT, the quantizers and the zero-pad baseline on small random inputs."""

import pytest
import torch

from necro.config import OwOConfig, QuantizerConfig, TATConfig
from necro.export import sample_skeleton, sample_theta
from necro.quantizer import ResidualVQ
from necro.tat import NEC
from necro.zeropad import ZeroPad

TAT = TATConfig(
    dim=16, blocks=2, conv_layers=1, transformer_layers=1, heads=2, strides=[2, 2], window=16,
    codes_to_joints=True, pool_queries=2, root_head=True,
)  # fmt: skip
OWO = OwOConfig(dim=16, blocks=1, heads=2, edge_dim=8)


def test_rvq_codes_round_trip_and_depth_helps():
    torch.manual_seed(0)
    z = torch.randn(64, 8)
    errors = []
    for depth in (1, 2, 4):
        q = ResidualVQ(QuantizerConfig(type="rvq", depth=depth, codebook_size=16), 8)
        q.train()
        for _ in range(20):  # EMA steps on the same data
            q(z)
        q.eval()
        zq, codes, commit, _ = q(z)
        assert codes.shape == (64, depth) and codes.dtype == torch.int64
        torch.testing.assert_close(q.decode(q.encode(z)), zq)
        torch.testing.assert_close(q.encode(z), codes)
        errors.append(commit.item())
    assert errors[0] > errors[1] > errors[2]


def test_training_keeps_a_bottleneck_with_fewer_inputs_than_codes():
    # 32 inputs per step for 64 codes: the codebook must learn the distribution, not copy
    # each batch (then training would quantize exactly and held-out data badly).
    torch.manual_seed(0)
    q = ResidualVQ(QuantizerConfig(type="vq", depth=1, codebook_size=64), 8).train()
    for _ in range(200):
        q(torch.randn(32, 8))
    _, _, train_commit, _ = q(torch.randn(32, 8))
    q.eval()
    _, _, held_out, _ = q(torch.randn(32, 8))
    assert 0.5 * held_out < train_commit < 2 * held_out, (train_commit, held_out)
    used = (q.books[0].ema_count > q.cfg.reset_below * 32 / 64).sum()
    assert used > 32  # codes survive between steps


def test_lookup_before_update_quantizes_with_the_codes_before_the_step():
    torch.manual_seed(0)
    z = torch.randn(32, 8)
    for before in (True, False):
        cfg = QuantizerConfig(type="rvq", depth=2, codebook_size=64, lookup_before_update=before)
        q = ResidualVQ(cfg, 8).train()
        q(z)  # the first step draws the codebooks from the data
        books = [b.embed.clone() for b in q.books]
        zq, codes, _, ppl = q(z)
        assert ppl.shape == (2,) and (ppl >= 1).all()  # code usage per RVQ stage
        old = books[0][codes[:, 0]] + books[1][codes[:, 1]]
        if before:
            torch.testing.assert_close(zq, old)
        else:  # looked up again after the EMA step (and its restarts)
            assert (zq - old).abs().max() > 1e-6


def test_straight_through_passes_gradients():
    q = ResidualVQ(QuantizerConfig(type="vq", depth=1, codebook_size=8), 4)
    z = torch.randn(10, 4, requires_grad=True)
    zq, _, commit, _ = q(z)
    (zq.sum() + commit).backward()
    assert z.grad is not None and z.grad.abs().sum() > 0


def batch(j, pad=0, seed=0):
    s = sample_skeleton(j, seed)
    theta = sample_theta(16, j, seed)
    if pad:
        theta = torch.cat([theta, sample_theta(16, pad, seed + 1)], 2)
        s = {
            "name_embeddings": torch.cat([s["name_embeddings"], torch.zeros(1, pad, 384)], 1),
            "parents": torch.cat([s["parents"], torch.full((1, pad), -1)], 1),
            "offsets": torch.cat([s["offsets"], torch.zeros(1, pad, 3)], 1),
        }
    mask = torch.zeros(1, j + pad, dtype=torch.bool)
    mask[:, :j] = True
    return theta, {"name_emb": s["name_embeddings"], "parents": s["parents"],
                   "offsets": s["offsets"], "mask": mask}  # fmt: skip


def test_nec_masks_padding_and_transfers_to_another_skeleton():
    torch.manual_seed(0)
    model = NEC(OWO, TAT, QuantizerConfig(type="rvq", depth=2, codebook_size=8)).eval()
    for book in model.quantizer.books:
        book.embed.normal_()
    theta, skel = batch(5)
    theta_p, skel_p = batch(5, pad=3)
    out, codes, _, _ = model(theta, skel)
    out_p, codes_p, _, _ = model(theta_p, skel_p)
    assert out.shape == (1, 16, 5, 9) and codes.shape == (1, 4, 2)
    torch.testing.assert_close(codes_p, codes)  # padded joints change nothing
    torch.testing.assert_close(out_p[:, :, :5], out, atol=1e-5, rtol=1e-5)
    _, target = batch(9, seed=3)
    moved, _, _, _ = model(theta, skel, target)
    assert moved.shape == (1, 16, 9, 9)


def test_zeropad_refuses_a_larger_skeleton():
    model = ZeroPad(TAT, QuantizerConfig(type="rvq", depth=2, codebook_size=8), max_joints=6)
    theta, skel = batch(5)
    out, codes, _, _ = model(theta, skel)
    assert out.shape == theta.shape and codes.shape == (1, 4, 2)
    theta, skel = batch(7)
    with pytest.raises(ValueError, match="7 joints is larger than the zero-pad layout"):
        model(theta, skel)
