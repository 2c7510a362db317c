"""The text-to-motion generator's model and training loss (issue 20), on random codes."""

import torch

from necro.config import GeneratorConfig
from necro.generator import Generator, GeneratorLoss, cosine_mask, pad_id

K, R = 32, 4
CFG = GeneratorConfig(dim=32, layers=2, heads=4, max_steps=16)


def batch(b=6, t=12):
    torch.manual_seed(0)
    lengths = torch.randint(3, t + 1, (b,))
    lengths[0] = t
    return {
        "codes": torch.randint(0, K, (b, t, R)),
        "lengths": lengths,
        "text_emb": torch.randn(b, 384),
    }


def test_the_cosine_mask_hides_at_least_one_position_and_never_padding():
    lengths = torch.tensor([1, 5, 12, 12])
    for _ in range(50):
        m = cosine_mask(lengths, 12)
        assert (m.sum(1) >= 1).all()
        assert not m[torch.arange(12)[None] >= lengths[:, None]].any()


def test_the_loss_trains_both_transformers():
    model = Generator(CFG, K, R)
    losses = GeneratorLoss(model, CFG)(batch())
    assert set(losses) >= {"masked", "residual"}
    total = losses["masked"] + losses["residual"]
    assert torch.isfinite(total)
    total.backward()
    assert model.masked.tok.weight.grad.abs().sum() > 0
    assert model.residual.head.grad.abs().sum() > 0


def test_padding_and_the_layers_above_q_change_nothing():
    model = Generator(CFG, K, R).eval()
    b = batch()
    codes, lengths, text = b["codes"], b["lengths"], b["text_emb"]
    pad = torch.arange(codes.shape[1])[None] >= lengths[:, None]
    keep = torch.ones(len(codes), dtype=torch.bool)
    tokens = codes[..., 0].masked_fill(pad, pad_id(K))
    other = tokens.clone()
    other[pad] = 3  # what sits under the padding
    with torch.no_grad():
        a = model.masked(tokens, text, keep, pad)
        c = model.masked(other, text, keep, pad)
        assert torch.allclose(a[~pad], c[~pad], atol=1e-5)
        q = torch.full((len(codes),), 2)
        changed = codes.clone()
        changed[..., 2:] = (changed[..., 2:] + 1) % K
        x = model.residual(codes, q, text, keep, pad)
        y = model.residual(changed, q, text, keep, pad)
        assert torch.allclose(x, y, atol=1e-5)
        changed[..., 1] = (changed[..., 1] + 1) % K
        assert not torch.allclose(x, model.residual(changed, q, text, keep, pad), atol=1e-3)
        # No caption: the null condition, whatever the text.
        off = torch.zeros_like(keep)
        assert torch.allclose(
            model.masked(tokens, text, off, pad), model.masked(tokens, -text, off, pad)
        )
