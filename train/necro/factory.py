"""The models of a RunConfig, built the same way by training, checkpoint loading, export and
the diagnostics: OwO with its pretext heads, and the main model of each kind."""

from __future__ import annotations

import torch
from torch import nn

from .config import RunConfig
from .corpus import Corpus
from .evaluator import Evaluator
from .generator import Generator
from .owo import OwO, PretextHeads
from .tat import NEC
from .zeropad import ZeroPad


class OwOPretrain(nn.Module):
    """OwO + pretext heads; forward(batch) -> losses. Names are hidden from node init with
    probability name_mask_prob (their Con. loss is taken on those)."""

    def __init__(self, cfg: RunConfig):
        super().__init__()
        self.owo, self.heads = OwO(cfg.owo), PretextHeads(cfg.owo)
        self.mask_prob = cfg.owo.name_mask_prob

    def forward(self, batch):
        keep = None
        if self.training and self.mask_prob > 0:
            hidden = (torch.rand_like(batch["offsets"][..., 0]) < self.mask_prob) & batch["mask"]
            batch = {**batch, "name_hidden": hidden}
            keep = ~hidden
        h, _ = self.owo(batch["name_emb"], batch["parents"], batch["offsets"], batch["mask"], keep)
        return self.heads.losses(h, batch)


def build_main(cfg: RunConfig, corpus: Corpus | None, extra: dict):
    """The main-stage model of cfg.kind (nec, zeropad or evaluator). The zero-pad baseline's
    width is the train split's max J, taken from `corpus` once and kept in `extra` (saved in
    the checkpoint), so that loading needs no corpus."""
    if cfg.kind == "nec":
        return NEC(cfg.owo, cfg.tat, cfg.quantizer)
    if cfg.kind == "generator":
        # The tokenizer's codebook, kept in `extra` as the zero-pad width is.
        if "codebook" not in extra:
            q = tokenizer_info(cfg)["quantizer"]
            extra.update(codebook=q["codebook_size"], depth=q["depth"])
        return Generator(cfg.generator, extra["codebook"], extra["depth"])
    if cfg.kind == "zeropad":
        if "max_joints" not in extra:
            extra["max_joints"] = max(c.theta.shape[1] for c in corpus.clips_of("train"))
        return ZeroPad(cfg.tat, cfg.quantizer, extra["max_joints"])
    return Evaluator(cfg.owo, cfg.evaluator)


def tokenizer_info(cfg: RunConfig) -> dict:
    """model.json of the generator's tokenizer (a folder, relative to the repository root
    when not absolute)."""
    import json
    from pathlib import Path

    d = Path(cfg.generator.tokenizer)
    if not d.is_absolute():
        d = Path(__file__).resolve().parents[2] / d
    path = d / "model.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: the generator's tokenizer has no model.json")
    info = json.loads(path.read_text())
    info["dir"] = str(d)
    return info
