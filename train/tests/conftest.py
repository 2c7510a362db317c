"""Shared fixtures: one torch thread (the CI machine has 2 shared cores), the dev data when present."""

import os
from pathlib import Path

import pytest
import torch

os.environ.setdefault("HF_HUB_OFFLINE", "1")
torch.set_num_threads(1)  # 1: fastest on a shared CPU

REPO = Path(__file__).resolve().parents[2]


def dev_data() -> Path | None:
    """A uvu dataset folder: $UVU_DEV_DATA, else /work/dev-data, else None."""
    for p in (os.environ.get("UVU_DEV_DATA"), "/work/dev-data"):
        if p and (Path(p) / "skeletons.parquet").exists():
            return Path(p)
    return None


@pytest.fixture(scope="session")
def data_dir() -> Path:
    d = dev_data()
    if d is None:
        pytest.skip("SKIPPED: no uvu dataset (set UVU_DEV_DATA to a `uvu build` output folder)")
    return d
