"""A dataset folder as other tools load it, with no uvu code: Hugging Face `datasets`
(offline, through the card README.md that `uvu build / augment / merge` write), polars and
duckdb. On a fresh dev build of ../shared/data, its augmentation and their merge."""

import json
import subprocess

import pytest
from conftest import CORPUS, REPO, need


@pytest.fixture(scope="module")
def folders(uvu_bin, tmp_path_factory):
    need(CORPUS.exists(), f"no corpus at {CORPUS}")
    root = tmp_path_factory.mktemp("hub")
    runs = [
        ["build", "--source", "bvh", "--input", CORPUS, "--pipeline",
         REPO / "pipelines" / "dev.toml", "--out", root / "dev"],
        ["augment", "--data", root / "dev", "--out", root / "aug", "--mirror"],
        ["merge", "--data", root / "dev", "--data", root / "aug", "--out", root / "both"],
    ]  # fmt: skip
    for args in runs:
        run = subprocess.run([str(uvu_bin), *map(str, args)], capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
    return {name: root / name for name in ("dev", "aug", "both")}


@pytest.mark.parametrize("name", ["dev", "aug", "both"])
def test_datasets_loads_clips_by_split_and_the_skeletons_and_rejects(folders, name, tmp_path):
    datasets = pytest.importorskip("datasets")
    folder = folders[name]
    manifest = json.loads((folder / "manifest.json").read_text())
    cache = str(tmp_path / "cache")
    clips = datasets.load_dataset(str(folder), cache_dir=cache)
    assert sum(len(s) for s in clips.values()) == manifest["clips"]
    for split, rows in clips.items():
        assert set(rows["split"]) == {split}, name
    assert "test" in clips and "train" in clips
    skeletons = datasets.load_dataset(str(folder), "skeletons", cache_dir=cache)["train"]
    assert len(skeletons) == manifest["skeletons"]
    assert set(skeletons["skeleton"]) >= set(clips["test"]["skeleton"])
    rejects = datasets.load_dataset(str(folder), "rejects", cache_dir=cache)["train"]
    assert len(rejects) == manifest["rejects"]
    row = clips["test"][0]
    j = len(next(s for s in skeletons if s["skeleton"] == row["skeleton"])["parents"])
    assert len(row["theta"]) == row["frames"] * j * 9
    card = (folder / "README.md").read_text()
    assert "CC BY-NC 4.0" in card and "| labrador | MIT" in card  # the labels' licenses


def test_polars_and_duckdb_read_the_shards_as_they_are(folders):
    pl = pytest.importorskip("polars")
    duckdb = pytest.importorskip("duckdb")
    folder = folders["dev"]
    manifest = json.loads((folder / "manifest.json").read_text())
    pattern = str(folder / "motions-*.parquet")
    by_split = pl.scan_parquet(pattern).group_by("split").len().collect()
    counts = dict(zip(by_split["split"], by_split["len"], strict=True))
    assert sum(counts.values()) == manifest["clips"]
    rows = duckdb.sql(f"SELECT split, count(*) FROM '{pattern}' GROUP BY split").fetchall()
    assert dict(rows) == counts
    joined = duckdb.sql(
        f"SELECT count(*) FROM '{pattern}' m JOIN '{folder}/skeletons.parquet' s USING (skeleton)"
    ).fetchall()
    assert joined == [(manifest["clips"],)]
