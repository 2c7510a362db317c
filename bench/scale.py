"""How `uvu build` scales: synthetic corpora of 1,000, 10,000 and 50,000 files made by
copying the dev corpus (../shared/data), each copy a distinct clip (its root's first
channel shifted by a small per-copy offset in every frame, so neither the resume hash
nor the dedupe pass folds copies together). Builds each with the release binary and
prints files/s, MB/s, peak RSS and the ratio of time per file to the smallest corpus;
then checks that 4 `--shard` builds joined by `uvu merge` give the same bytes as one.
With `--baseline BIN` (another uvu binary, e.g. a release build of an earlier commit) each
corpus is built by both, one after the other, and the table gives the speed-up; with
`--baseline-root DIR` the baseline runs in DIR, so that it finds DIR/models/text-encoder
(the text encoder as that commit's setup exported it) before this checkout's.

    python3 bench/scale.py [--sizes 1000 10000 50000] [--work /tmp/uvu-scale] [--keep]
                           [--baseline BIN [--baseline-root DIR]]
"""

import argparse
import filecmp
import json
import pathlib
import os
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
DATA = ROOT.parent / "shared" / "data"
UVU = ROOT / "target" / "release" / "uvu"
PIPELINE = ROOT / "pipelines" / "dev.toml"


def sources() -> list[tuple[str, list[str], int]]:
    """Each dev-corpus BVH as (relative path, lines, index of the first data row)."""
    out = []
    for path in sorted(DATA.rglob("*.bvh")):
        lines = path.read_bytes().decode("latin-1").splitlines()
        first = next(i for i, l in enumerate(lines) if l.strip().startswith("Frame Time")) + 1
        out.append((str(path.relative_to(DATA)), lines, first))
    return out


def shifted(lines: list[str], first: int, offset: float) -> str:
    """The file with `offset` added to the first value of every data row."""
    out = lines[:first]
    for line in lines[first:]:
        parts = line.split(None, 1)
        try:
            value = float(parts[0])
        except (ValueError, IndexError):
            out.append(line)
            continue
        out.append(f"{value + offset:.6f} {parts[1] if len(parts) > 1 else ''}".rstrip())
    return "\n".join(out) + "\n"


def make_corpus(folder: pathlib.Path, size: int, files) -> int:
    """Writes `size` files under `folder`; returns their total bytes."""
    if folder.exists():
        shutil.rmtree(folder)
    # The pipeline's caption index, read relative to --input.
    index = DATA / "human" / "cmu" / "index"
    shutil.copytree(index, folder / index.relative_to(DATA))
    total = 0
    for k in range(size):
        rel, lines, first = files[k % len(files)]
        copy = k // len(files)
        text = shifted(lines, first, 1e-3 * copy) if copy else "\n".join(lines) + "\n"
        target = folder / f"copy{copy:03d}" / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text, encoding="latin-1")
        total += len(text)
    return total


def run(args: list[str], uvu: pathlib.Path = UVU, cwd: pathlib.Path | None = None) -> tuple[dict, float, float]:
    """Runs uvu (in `cwd`); returns its JSON summary, wall seconds and its own peak RSS in MiB."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        start = time.perf_counter()
        child = subprocess.Popen([str(uvu), *args, "--json"], stdout=out, stderr=err, cwd=cwd)
        _, status, usage = os.wait4(child.pid, 0)
        wall = time.perf_counter() - start
        out.seek(0)
        err.seek(0)
        if os.waitstatus_to_exitcode(status) != 0:
            sys.exit(f"uvu {' '.join(args)} failed:\n{err.read()}")
        summary = json.loads(out.read())
        # A build that did less work (e.g. a baseline without ONNX Runtime: no name
        # embeddings) would time less; say so beside its figures.
        for warning in summary.get("warnings", []):
            print(f"warning ({uvu}): {warning.splitlines()[0]}", file=sys.stderr)
        return summary, wall, usage.ru_maxrss / 1024


def same_dataset(a: pathlib.Path, b: pathlib.Path) -> bool:
    names = sorted(p.name for p in a.iterdir() if p.is_file() and p.name != "build.json")
    other = sorted(p.name for p in b.iterdir() if p.is_file() and p.name != "build.json")
    return names == other and all(filecmp.cmp(a / n, b / n, shallow=False) for n in names)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 50000])
    parser.add_argument("--work", type=pathlib.Path, default=pathlib.Path("/tmp/uvu-scale"))
    parser.add_argument("--shard-check", type=int, default=10000, help="corpus size for the 4-shard check")
    parser.add_argument("--keep", action="store_true", help="keep the corpora")
    parser.add_argument("--baseline", type=pathlib.Path, help="another uvu binary to build each corpus with too")
    parser.add_argument("--baseline-root", type=pathlib.Path, help="the folder the baseline runs in (its models/)")
    args = parser.parse_args()
    if not UVU.exists():
        subprocess.run(["cargo", "build", "--release", "--locked"], cwd=ROOT, check=True)
    files = sources()
    rows, baselines = [], []
    for size in sorted(args.sizes):
        corpus = args.work / f"corpus-{size}"
        t0 = time.perf_counter()
        total = make_corpus(corpus, size, files)
        made = time.perf_counter() - t0
        out = args.work / f"build-{size}"
        build = ["build", "--source", "bvh", "--input", str(corpus), "--out", str(out), "--pipeline", str(PIPELINE)]
        if args.baseline:
            shutil.rmtree(out, ignore_errors=True)
            summary, wall, rss = run(build, args.baseline, args.baseline_root)
            baselines.append((size, total, wall, rss, summary))
            report("baseline", size, total, made, wall, rss, summary)
        shutil.rmtree(out, ignore_errors=True)
        summary, wall, rss = run(build)
        rows.append((size, total, wall, rss, summary))
        report("uvu", size, total, made, wall, rss, summary)
        if size == args.shard_check:
            workers = []
            for i in range(4):
                w = args.work / f"shard-{size}-{i}"
                shutil.rmtree(w, ignore_errors=True)
                run(["build", "--source", "bvh", "--input", str(corpus), "--out", str(w), "--pipeline", str(PIPELINE), "--shard", f"{i}/4"])
                workers.append(w)
            merged = args.work / f"merged-{size}"
            shutil.rmtree(merged, ignore_errors=True)
            merge_args = ["merge", "--out", str(merged)]
            for w in workers:
                merge_args += ["--data", str(w)]
            run(merge_args)
            print(f"  4 shards + merge == one build: {same_dataset(out, merged)}", flush=True)
        if not args.keep:
            shutil.rmtree(corpus)
    base = rows[0][2] / rows[0][0]
    print("\nsize    s/file ratio to smallest")
    for size, _, wall, _, _ in rows:
        print(f"{size:>6}  {wall / size * 1e3:.3f} ms  {wall / size / base:.2f}")
    if baselines:
        print("\n| files | MB | baseline s | uvu s | speed-up | baseline MB/s | uvu MB/s | baseline files/s | uvu files/s | baseline peak RSS MiB | uvu peak RSS MiB |")
        print("|---|---|---|---|---|---|---|---|---|---|---|")
        for (size, total, bw, brss, _), (_, _, w, rss, _) in zip(baselines, rows):
            print(f"| {size} | {total / 1e6:.0f} | {bw:.1f} | {w:.1f} | {bw / w:.2f}x | {total / 1e6 / bw:.0f} | "
                  f"{total / 1e6 / w:.0f} | {size / bw:.0f} | {size / w:.0f} | {brss:.0f} | {rss:.0f} |")


def report(who: str, size: int, total: int, made: float, wall: float, rss: float, summary: dict) -> None:
    print(f"{who:>8} {size:>6} files {total / 1e6:>8.0f} MB  made in {made:.0f} s  built in {wall:.1f} s  "
          f"{size / wall:>6.0f} files/s  {total / 1e6 / wall:>6.0f} MB/s  peak RSS {rss:.0f} MiB  "
          f"clips {summary['clips']}  rejects {summary['rejects']}", flush=True)


if __name__ == "__main__":
    main()
