"""A run folder's checkpoint (OUT/ckpt.pt): written atomically by training, read back into
models by export and the diagnostics."""

from __future__ import annotations

import os
from pathlib import Path

import torch

from .config import RunConfig
from .factory import OwOPretrain, build_main


def save_atomic(obj, path: Path) -> None:
    """torch.save to a temporary file, then rename: a crash never leaves a torn checkpoint."""
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def load_run(run: Path):
    """(config, OwOPretrain, main model or None, checkpoint state) of a run folder."""
    ckpt = run / "ckpt.pt"
    if not ckpt.exists():
        raise FileNotFoundError(f"{ckpt}: no checkpoint (train first: python -m necro.train)")
    state = torch.load(ckpt, map_location="cpu", weights_only=False)
    cfg = RunConfig.from_dict(state["config"])
    pre = OwOPretrain(cfg)
    pre.load_state_dict(state["models"]["owo_pretrain"])
    model = None
    if "main" in state["models"]:
        model = build_main(cfg, None, state["extra"])
        model.load_state_dict(state["models"]["main"])
    return cfg, pre, model, state
