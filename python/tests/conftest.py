"""Shared fixtures of the Python binding's tests: the repo's uvu binary (the command line the
binding must agree with), the corpus files in ../shared/data, a uvu dataset folder.

Without ../shared/data or target/debug/uvu the tests that need them skip, saying so, except
under CI, where that is an error.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

# Hugging Face `datasets` (test_hub.py) reads local folders only: nothing is downloaded.
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")

REPO = Path(__file__).resolve().parents[2]
CORPUS = REPO.parent / "shared" / "data"
UVU = REPO / "target" / "debug" / "uvu"
FORMATS = (".bvh", ".fbx", ".gltf", ".glb", ".npz")


def need(ok: bool, msg: str) -> None:
    if not ok:
        assert os.environ.get("CI") is None, f"CI must have it: {msg}"
        pytest.skip(f"SKIPPED: {msg}")


@pytest.fixture(scope="session")
def uvu_bin() -> Path:
    need(UVU.exists(), f"no {UVU} (cargo build)")
    return UVU


@pytest.fixture(scope="session")
def corpus_files(tmp_path_factory) -> list[Path]:
    """Every motion file of ../shared/data and samples/, and synthetic AMASS npz files
    (tests/amass_npz.py, NumPy only)."""
    need(CORPUS.exists(), f"no corpus at {CORPUS}")
    files = [p for p in CORPUS.rglob("*") if p.is_file() and p.suffix.lower() in FORMATS]
    files += [p for p in (REPO / "samples").iterdir() if p.suffix.lower() in FORMATS]
    npz = tmp_path_factory.mktemp("amass")
    subprocess.run(
        [sys.executable, str(REPO / "tests" / "amass_npz.py"), "write", str(npz)], check=True
    )
    return sorted(files) + sorted(npz.glob("*.npz"))


@pytest.fixture(scope="session")
def data_dir(tmp_path_factory) -> Path:
    """$UVU_DEV_DATA, else /work/dev-data, else the dev build made here (as train/'s tests)."""
    for p in (os.environ.get("UVU_DEV_DATA"), "/work/dev-data"):
        if p and (Path(p) / "skeletons.parquet").exists():
            return Path(p)
    need(UVU.exists() and CORPUS.exists(), f"no uvu dataset: build {UVU}, provide {CORPUS}")
    out = tmp_path_factory.mktemp("dev-data")
    subprocess.run(
        [str(UVU), "build", "--source", "bvh", "--input", str(CORPUS), "--pipeline",
         str(REPO / "pipelines" / "dev.toml"), "--out", str(out)],
        check=True, capture_output=True,
    )  # fmt: skip
    return out
