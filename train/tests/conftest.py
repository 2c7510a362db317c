"""Shared fixtures: one torch thread (CI has 2 shared cores); a uvu dataset folder.

The dataset is $UVU_DEV_DATA, else /work/dev-data, else one built here by the repo's own
`target/debug/uvu build --source bvh --input ../shared/data --pipeline pipelines/dev.toml`
(.ci/run builds the binary first). Without any of these the data tests skip, saying so,
except under CI, where that is an error.
"""

import os
import subprocess
from pathlib import Path

import pytest
import torch

os.environ.setdefault("HF_HUB_OFFLINE", "1")
torch.set_num_threads(1)  # 1: fastest on a shared CPU

REPO = Path(__file__).resolve().parents[2]
CORPUS = REPO.parent / "shared" / "data"


def _given() -> Path | None:
    for p in (os.environ.get("UVU_DEV_DATA"), "/work/dev-data"):
        if p and (Path(p) / "skeletons.parquet").exists():
            return Path(p)
    return None


@pytest.fixture(scope="session")
def data_dir(tmp_path_factory) -> Path:
    given = _given()
    if given is not None:
        return given
    uvu = REPO / "target" / "debug" / "uvu"
    if uvu.exists() and CORPUS.exists():
        out = tmp_path_factory.mktemp("dev-data")
        subprocess.run(
            [str(uvu), "build", "--source", "bvh", "--input", str(CORPUS), "--pipeline",
             str(REPO / "pipelines" / "dev.toml"), "--out", str(out)],
            check=True, capture_output=True,
        )  # fmt: skip
        return out
    msg = f"no uvu dataset: set UVU_DEV_DATA, or build {uvu} and provide {CORPUS}"
    assert os.environ.get("CI") is None, f"CI must have the dev data ({msg})"
    pytest.skip(f"SKIPPED: {msg}")
