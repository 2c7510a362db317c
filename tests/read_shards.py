"""Reads a dataset folder written by `uvu build` with pyarrow alone (no UvU code) and
checks the columns and shapes of CONTRACTS.md "Shards". Usage: python read_shards.py DIR"""

import json
import pathlib
import sys

import pyarrow as pa
import pyarrow.parquet as pq

MOTION_COLUMNS = {
    "id": pa.string(), "source": pa.string(), "subset": pa.string(), "species": pa.string(),
    "split": pa.string(), "skeleton": pa.string(), "fps": pa.float64(), "frames": pa.int64(),
    "raw_path": pa.string(), "raw_start_frame": pa.int64(), "raw_sha256": pa.string(),
    "duplicate_of": pa.string(),
}
SUBSETS = {"human", "quadruped", "biped", "flying", "multileg", "serpentine", "other"}


def same_kind(actual: pa.DataType, expected: pa.DataType) -> bool:
    """Equal types, counting every Arrow string flavour (polars writes string_view) as one."""
    def is_str(t: pa.DataType) -> bool:
        return pa.types.is_string(t) or pa.types.is_large_string(t) or t == pa.string_view()
    return actual == expected or (is_str(actual) and is_str(expected))


def is_list(t: pa.DataType) -> bool:
    return pa.types.is_list(t) or pa.types.is_large_list(t)


def main(folder: pathlib.Path) -> None:
    manifest = json.loads((folder / "manifest.json").read_text())
    skeletons = pq.read_table(folder / "skeletons.parquet").to_pylist()
    by_hash = {s["skeleton"]: s for s in skeletons}
    clips = 0
    for shard in sorted(folder.glob("motions-*.parquet")):
        table = pq.read_table(shard)
        for name, dtype in MOTION_COLUMNS.items():
            actual = table.schema.field(name).type
            assert same_kind(actual, dtype), (shard, name, actual)
        theta = table.schema.field("theta").type
        assert is_list(theta) and theta.value_type == pa.float32(), theta
        for row in table.to_pylist():
            skeleton = by_hash[row["skeleton"]]
            joints = len(skeleton["parents"])
            assert len(row["theta"]) == row["frames"] * joints * 9, row["id"]
            assert len(row["start_position"]) == 3
            assert row["subset"] in SUBSETS and row["split"] in {"train", "val", "test"}
            assert row["id"].startswith(row["source"] + "/") and "#" in row["id"]
            assert len(row["skeleton"]) == 16 and len(row["raw_sha256"]) == 64
            clips += 1
    for s in skeletons:
        assert len(s["offsets"]) == 3 * len(s["parents"]) and s["parents"][0] == -1
        assert len(s["names"]) == len(s["canonical_names"]) == len(s["parents"])
    rejects = pq.read_table(folder / "rejects.parquet")
    assert rejects.column_names == ["raw_path", "stage", "reason"]
    assert clips == manifest["clips"], (clips, manifest["clips"])
    assert rejects.num_rows == manifest["rejects"]
    print(f"pyarrow read {clips} clips, {len(skeletons)} skeletons, {rejects.num_rows} rejects")


if __name__ == "__main__":
    main(pathlib.Path(sys.argv[1]))
