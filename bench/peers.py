#!/usr/bin/env python3
"""Peer benchmark: uvu against other BVH parsers on the same real files.

Run from the repository root:

    bench/.venv/bin/python bench/peers.py [--files bench/files.txt] [--repeat N] [--json]

Each Python peer parses each file in its own subprocess (one subprocess per
peer and file, with a timeout), so a hang or a crash is recorded as a failure
of that file and the run goes on. The Rust side (uvu and bvh_anim) comes from
`target/release/examples/bench_parse`, which prints one JSON object.

What is measured (see bench/README.md for the fairness notes):
  parse: wall time from opening the file to a parsed motion in which every
         frame's channel values are numbers, the way each library does it;
         bytes are whole-file bytes; MB = 1e6 bytes.
  FK:    wall time from the parsed motion to world positions of every joint
         at every frame (bvhio: the first --bvhio-fk-frames frames only).
Throughput per peer is computed only over the files that peer parsed; the
"common" columns use the subset of files that every peer parsed.
"""

import argparse
import importlib
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
DEFAULT_FILES = REPO / "bench" / "files.txt"
DEFAULT_UVU_BIN = REPO / "target" / "release" / "examples" / "bench_parse"
UVU_EXAMPLE_SRC = REPO / "examples" / "bench_parse.rs"

# Python peers: key used on the worker command line -> label in the table.
PYTHON_PEERS = {
    "bvh": "bvh (20tab)",
    "pymotion": "upc-pymotion",
    "pybvh": "pybvh",
    "bvhio": "bvhio",
    "uvupy": "uvu (Python)",
}
RUST_PEERS = {"uvu": "uvu", "bvh_anim": "bvh_anim"}

# Keep numpy single-threaded, like the single-threaded Rust benchmark.
SINGLE_THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
}


# ---------------------------------------------------------------------------
# Worker side: runs inside a subprocess, one peer and one file.
# Each parse_* returns (frames, parsed_object); each fk_* returns joint-frames.
# ---------------------------------------------------------------------------

def parse_bvh20tab(path):
    """20tab `bvh`: read the text, Bvh(text) tokenizes it into string rows,
    then every row of `frames` is converted with float() (the library itself
    leaves values as strings until a frame_joint_channel(s) call)."""
    import bvh
    with open(path, "r") as f:
        text = f.read()
    mocap = bvh.Bvh(text)
    values = [[float(v) for v in row] for row in mocap.frames]
    return len(values), (mocap, values)


def parse_pymotion(path):
    """upc-pymotion: BVH().load(path) fills numpy arrays of local positions
    and Euler rotations (n_frames x n_joints x 3), sized from `Frames:`."""
    from pymotion.io.bvh import BVH
    motion = BVH()
    motion.load(path)
    return int(motion.data["rotations"].shape[0]), motion


def parse_pybvh(path):
    """pybvh: read_bvh_file(path) with its defaults: np.loadtxt of the motion
    block, degrees -> radians, plus its world-up inference on frame 0."""
    import pybvh
    motion = pybvh.read_bvh_file(path)
    return int(motion.frame_count), motion


def parse_bvhio(path):
    """bvhio: readAsBvh(path) builds a BvhJoint tree whose per-joint keyframes
    are Poses (position vec3 + quaternion made from the Euler channels)."""
    import bvhio
    container = bvhio.readAsBvh(path)
    return len(container.Root.Keyframes), container


def parse_uvupy(path):
    """uvu's Python module (python/): uvu.read(path), the Rust reader, values in a numpy
    array (frames x channels, float64)."""
    import uvu
    motion = uvu.read(path)
    return motion.frames, motion


def fk_uvupy(motion):
    """uvu's Python module: world_positions() (Euler -> quaternions and FK in Rust, into a
    frames x joints x 3 numpy array)."""
    world = motion.world_positions()
    return int(world.shape[0] * world.shape[1])


def fk_pymotion(motion):
    """upc-pymotion FK as in its README: get_data() (Euler -> unit quaternions,
    unrolled) then pymotion.ops.skeleton.fk on all frames at once."""
    from pymotion.ops import skeleton
    rots, pos, parents, offsets, _, _ = motion.get_data()
    world, _ = skeleton.fk(rots, pos[:, 0, :], offsets, parents)
    return int(world.shape[0] * world.shape[1])


def prepare_pybvh(motion, _cap):
    """A copy of the parsed pybvh motion, so its FK cache starts empty."""
    return motion.copy()


def fk_pybvh(motion):
    """pybvh FK: joint_positions(), all frames (its FK also computes end
    sites; only joints are counted)."""
    world = motion.joint_positions()
    return int(world.shape[0] * world.shape[1])


def prepare_bvhio(container, cap):
    """A copy of a bvhio BvhContainer's joint tree keeping only the first
    `cap` keyframes (the Pose objects are shared, not copied)."""
    import bvhio

    def truncated(joint):
        copy = bvhio.BvhJoint(joint.Name, joint.Offset)
        copy.EndSite = joint.EndSite
        copy.Channels = joint.Channels
        copy.Keyframes = joint.Keyframes[:cap]
        copy.Children = [truncated(child) for child in joint.Children]
        return copy
    return truncated(container.Root)


def fk_bvhio(root_bvh):
    """bvhio FK: convertBvhToHierarchy (its rest-pose correction of the
    keyframes) then, per frame, loadPose and PositionWorld of every joint."""
    import bvhio
    root = bvhio.convertBvhToHierarchy(root_bvh).loadRestPose(recursive=True)
    joint_frames = 0
    for frame in range(len(root_bvh.Keyframes)):
        positions = [j.PositionWorld for j, _, _ in root.loadPose(frame).layout()]
        joint_frames += len(positions)
    return joint_frames


def no_prepare(parsed, _cap):
    """FK input is the parsed object itself."""
    return parsed


# Modules imported before any timing, so import time is never measured.
PEER_MODULES = {
    "bvh": ["bvh"],
    "pymotion": ["pymotion.io.bvh", "pymotion.ops.skeleton"],
    "pybvh": ["pybvh"],
    "bvhio": ["bvhio"],
    "uvupy": ["uvu", "uvu._uvu"],
}

# peer -> (parse, untimed FK preparation, FK); FK is None where a peer has none.
WORKERS = {
    "bvh": (parse_bvh20tab, None, None),
    "pymotion": (parse_pymotion, no_prepare, fk_pymotion),
    "pybvh": (parse_pybvh, prepare_pybvh, fk_pybvh),
    "bvhio": (parse_bvhio, prepare_bvhio, fk_bvhio),
    "uvupy": (parse_uvupy, no_prepare, fk_uvupy),
}


def time_parse(peer, path, repeat):
    """Mean seconds of `repeat` parses of `path`; returns (frames, obj, s)."""
    parse = WORKERS[peer][0]
    total = 0.0
    for _ in range(repeat):
        start = time.perf_counter()
        frames, parsed = parse(path)
        total += time.perf_counter() - start
    return frames, parsed, total / repeat


def time_fk(peer, parsed, repeat, cap):
    """Mean seconds of `repeat` FK runs, each on a freshly prepared input
    (preparation not timed); returns (joint_frames, seconds)."""
    _, prepare, fk = WORKERS[peer]
    total = 0.0
    joint_frames = 0
    for _ in range(repeat):
        fk_input = prepare(parsed, cap)
        start = time.perf_counter()
        joint_frames = fk(fk_input)
        total += time.perf_counter() - start
    return joint_frames, total / repeat


def error_record(exc):
    """What a failure looks like in a result: class name and a short message."""
    return {"error": type(exc).__name__, "message": str(exc)[:200]}


def run_worker(peer, path, repeat, fk_cap, do_fk):
    """Measure one peer on one file; print one JSON line on stdout."""
    record = {"ok": False, "bytes": os.path.getsize(path)}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # pyglm's import notice
        for module in PEER_MODULES[peer]:
            importlib.import_module(module)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            frames, parsed, seconds = time_parse(peer, path, repeat)
            record.update(ok=True, frames=frames, seconds=seconds)
        except Exception as exc:  # recorded, not hidden
            record.update(error_record(exc))
        if record["ok"] and do_fk and WORKERS[peer][2] is not None:
            try:
                jf, fk_seconds = time_fk(peer, parsed, repeat, fk_cap)
                record.update(fk_joint_frames=jf, fk_seconds=fk_seconds)
            except Exception as exc:  # recorded, not hidden
                record["fk_error"] = "{error}: {message}".format(**error_record(exc))
    record["warnings"] = len(caught)
    if caught:
        record["first_warning"] = str(caught[0].message)[:200]
    print(json.dumps(record))


# ---------------------------------------------------------------------------
# Driver side: run the workers, the Rust binary, and summarise.
# ---------------------------------------------------------------------------

def read_file_list(list_path):
    """Paths from a list file (one per line, relative to the repo root;
    blank lines and lines starting with # are skipped)."""
    paths = []
    for line in Path(list_path).read_text().splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            paths.append(line)
    return paths


def measure_file(peer, rel_path, args):
    """Run one worker subprocess; a timeout or a crash becomes a failure."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", peer,
           rel_path, "--repeat", str(args.repeat),
           "--bvhio-fk-frames", str(args.bvhio_fk_frames)]
    if args.no_fk:
        cmd.append("--no-fk")
    env = dict(os.environ, **SINGLE_THREAD_ENV)
    base = {"file": rel_path, "ok": False, "bytes": (REPO / rel_path).stat().st_size}
    try:
        proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True,
                              text=True, timeout=args.timeout)
    except subprocess.TimeoutExpired:
        return dict(base, error="Timeout", message=f"over {args.timeout} s")
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        tail = proc.stderr.strip().splitlines()[-1:] or ["no output"]
        return dict(base, error=f"WorkerExit{proc.returncode}", message=tail[0][:200])
    return dict(json.loads(lines[-1]), file=rel_path)


def run_python_peer(peer, files, args):
    """Per-file records of one Python peer over all files."""
    records = []
    for index, rel_path in enumerate(files, 1):
        record = measure_file(peer, rel_path, args)
        status = "ok" if record["ok"] else record["error"]
        log(f"  {PYTHON_PEERS[peer]:<13} [{index:>2}/{len(files)}] {status:<12} {rel_path}")
        records.append(record)
    return records


def totals(records, only=None):
    """Sum bytes, frames, seconds (and FK) over parsed files, or over the
    files in `only` when given."""
    picked = [r for r in records if r["ok"] and (only is None or r["file"] in only)]
    fk = [r for r in picked if "fk_seconds" in r]
    return {
        "files_ok": len(picked),
        "files_failed": sum(1 for r in records if not r["ok"]),
        "bytes": sum(r["bytes"] for r in picked),
        "frames": sum(r["frames"] for r in picked),
        "seconds": sum(r["seconds"] for r in picked),
        "fk_files": len(fk),
        "fk_joint_frames": sum(r["fk_joint_frames"] for r in fk),
        "fk_seconds": sum(r["fk_seconds"] for r in fk),
    }


def pairwise(per_peer, ours="uvupy"):
    """uvu's Python module against each other Python peer on the files both parsed (and
    both ran FK on): each side's parse MB/s and FK joint-frames/s, and ours / theirs."""
    if ours not in per_peer:
        return []
    out = []
    for peer, records in per_peer.items():
        if peer == ours:
            continue
        both = {r["file"] for r in records if r["ok"]} & {
            r["file"] for r in per_peer[ours] if r["ok"]}
        a, b = totals(per_peer[ours], only=both), totals(records, only=both)
        fk_both = {r["file"] for r in records if "fk_seconds" in r} & {
            r["file"] for r in per_peer[ours] if "fk_seconds" in r}
        fa, fb = totals(per_peer[ours], only=fk_both), totals(records, only=fk_both)
        row = {"peer": PYTHON_PEERS[peer], "files": len(both),
               "mb_s": rate(a["bytes"] / 1e6, a["seconds"]),
               "peer_mb_s": rate(b["bytes"] / 1e6, b["seconds"]),
               "fk_files": len(fk_both),
               "fk_mjf_s": rate(fa["fk_joint_frames"] / 1e6, fa["fk_seconds"]),
               "peer_fk_mjf_s": rate(fb["fk_joint_frames"] / 1e6, fb["fk_seconds"])}
        row["parse_x"] = row["mb_s"] / row["peer_mb_s"] if both and row["peer_mb_s"] else None
        row["fk_x"] = (row["fk_mjf_s"] / row["peer_fk_mjf_s"]
                       if fk_both and row["peer_fk_mjf_s"] else None)
        out.append(row)
    return out


def print_pairwise(rows):
    """The table of pairwise()."""
    if not rows:
        return
    print()
    print("uvu (Python) against each Python peer, on the files both parsed (FK: both ran it):")
    cells = [["peer", "files", "uvu MB/s", "peer MB/s", "x parse", "FK files", "uvu MJF/s",
              "peer MJF/s", "x FK"]]
    for r in rows:
        cells.append([r["peer"], str(r["files"]), fmt(r["mb_s"]), fmt(r["peer_mb_s"]),
                      fmt(r["parse_x"]), str(r["fk_files"]), fmt(r["fk_mjf_s"]),
                      fmt(r["peer_fk_mjf_s"]), fmt(r["fk_x"])])
    widths = [max(len(c[i]) for c in cells) for i in range(len(cells[0]))]
    for c in cells:
        print("  ".join(x.rjust(w) for x, w in zip(c, widths)))


def failures(records):
    """{file: 'ErrorClass: message'} for the files a peer failed to parse,
    and 'FK ErrorClass: message' where only its FK failed."""
    failed = {r["file"]: f"{r['error']}: {r.get('message', '')}"
              for r in records if not r["ok"]}
    failed.update({r["file"]: f"FK {r['fk_error']}" for r in records if "fk_error" in r})
    return failed


def rust_binary(args):
    """Path of bench_parse; built with cargo first when it is missing (or
    always with --build). Returns (path, None) or (None, reason)."""
    if args.uvu_bin:
        path = Path(args.uvu_bin)
        return (path, None) if path.exists() else (None, f"{path} not found")
    if args.build or not DEFAULT_UVU_BIN.exists():
        if not UVU_EXAMPLE_SRC.exists():
            return None, f"{UVU_EXAMPLE_SRC.relative_to(REPO)} not written yet (or pass --uvu-bin PATH)"
        log("building: cargo build --release --example bench_parse")
        proc = subprocess.run(["cargo", "build", "--release", "--example", "bench_parse"],
                              cwd=REPO, capture_output=True, text=True)
        if proc.returncode != 0:
            return None, "cargo build failed: " + proc.stderr.strip()[-300:]
    return DEFAULT_UVU_BIN, None


def run_rust(binary, list_path, repeat):
    """Run bench_parse on a list file; its single JSON object, or raise."""
    proc = subprocess.run([str(binary), "--list", str(list_path), "--repeat", str(repeat)],
                          cwd=REPO, capture_output=True, text=True, timeout=3600)
    if proc.returncode != 0:
        raise RuntimeError(f"bench_parse exited {proc.returncode}: {proc.stderr.strip()[-300:]}")
    return json.loads(proc.stdout)


def run_rust_on(binary, files, repeat):
    """bench_parse over `files`, written to a temporary list file."""
    with tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False) as tmp:
        tmp.write("\n".join(files) + "\n")
    try:
        return run_rust(binary, tmp.name, repeat)
    finally:
        os.unlink(tmp.name)


def rate(amount, seconds):
    """amount per second, or None when nothing was timed."""
    return amount / seconds if seconds and seconds > 0 else None


def make_row(label, own, common, note=""):
    """One table row from own-file totals and common-subset totals."""
    fk_frames = own.get("fk_joint_frames", 0)
    return {
        "library": label,
        "files_ok": own.get("files_ok"),
        "files_failed": own.get("files_failed"),
        "mb_s": rate(own.get("bytes", 0) / 1e6, own.get("seconds")),
        "frames_s": rate(own.get("frames", 0), own.get("seconds")),
        "common_mb_s": rate(common["bytes"] / 1e6, common["seconds"]) if common else None,
        "common_frames_s": rate(common["frames"], common["seconds"]) if common else None,
        "fk_mjf_s": rate(fk_frames / 1e6, own.get("fk_seconds")) if fk_frames else None,
        "note": note,
    }


def add_ratios(rows):
    """Ratio of each row's common MB/s and FK rate to uvu's (uvu = 1.0)."""
    uvu = next((r for r in rows if r["library"] == "uvu"), None)
    for row in rows:
        for key, base in (("common_mb_s", "parse_x_uvu"), ("fk_mjf_s", "fk_x_uvu")):
            ref = uvu and uvu.get(key)
            row[base] = row[key] / ref if ref and row.get(key) else None
    return rows


def fmt(value, digits=2):
    """Table cell for a number that may be missing (small ones keep 3
    significant digits)."""
    if value is None:
        return "-"
    if value >= 1000:
        return f"{value:,.0f}"
    if value < 1:
        return f"{value:.3g}"
    return f"{value:.{digits}f}"


def print_table(rows, n_files, n_common, repeat, fk_cap, load=None):
    """The one results table, with the notes needed to read it."""
    head = ["library", "ok/fail", "MB/s", "frames/s", "MB/s*", "frames/s*",
            "x uvu*", "FK Mjf/s", "FK x uvu"]
    body = []
    for r in rows:
        okf = "missing" if r["files_ok"] is None else f"{r['files_ok']}/{r['files_failed']}"
        body.append([r["library"], okf, fmt(r["mb_s"]), fmt(r["frames_s"], 0),
                     fmt(r["common_mb_s"]), fmt(r["common_frames_s"], 0),
                     fmt(r["parse_x_uvu"], 3), fmt(r["fk_mjf_s"], 3), fmt(r["fk_x_uvu"], 3)])
    widths = [max(len(str(x)) for x in col) for col in zip(head, *body)]
    line = lambda cells: "  ".join(str(c).rjust(w) if i else str(c).ljust(w)
                                   for i, (c, w) in enumerate(zip(cells, widths)))
    print(line(head))
    print(line(["-" * w for w in widths]))
    for cells in body:
        print(line(cells))
    print(f"\n{n_files} files, repeat {repeat}; MB = 1e6 bytes of whole files.")
    print("MB/s, frames/s: over the files that library parsed (its own ok count).")
    print(f"* columns: over the {n_common} files every Python peer parsed (the fair "
          "comparison); x uvu = MB/s* / uvu's MB/s*.")
    print("FK Mjf/s: million joint-frames per second (world position of every joint, "
          f"every frame); bvhio: first {fk_cap} frames of each file only.")
    if load:
        print(f"1-minute load average at start / end: {load[0]:.2f} / {load[1]:.2f} "
              f"on {os.cpu_count()} CPUs (anything else running skews the numbers).")
    for r in rows:
        if r["note"]:
            print(f"note {r['library']}: {r['note']}")


def rust_rows(args, files, common_files):
    """Table rows for uvu and bvh_anim (marked missing if the binary is not
    there or fails), plus their raw JSON."""
    binary, reason = rust_binary(args)
    raw = {}
    if binary is not None:
        try:
            log(f"running {binary} on {len(files)} files")
            raw["all"] = run_rust_on(binary, files, args.repeat)
            if common_files:
                log(f"running {binary} on the {len(common_files)} common files")
                raw["common"] = run_rust_on(binary, common_files, args.repeat)
        except (RuntimeError, ValueError, OSError, subprocess.TimeoutExpired) as exc:
            reason = f"{type(exc).__name__}: {exc}"
    rows = []
    for key, label in RUST_PEERS.items():
        own = raw.get("all", {}).get(key)
        if own is None:
            rows.append(make_row(label, {"files_ok": None}, None,
                                 note=f"missing: {reason or 'no ' + key + ' key in JSON'}"))
            continue
        common = raw.get("common", {}).get(key)
        note = ""
        if common and common.get("files_failed"):
            note = f"failed {common['files_failed']} of the common files; * columns cover its ok ones"
        rows.append(make_row(label, own, common, note))
    return rows, raw


def log(message):
    """Progress goes to stderr, so --json output stays clean."""
    print(message, file=sys.stderr, flush=True)


def parse_args(argv):
    """Command-line options of both the driver and the worker."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--files", default=str(DEFAULT_FILES), help="list of .bvh paths, relative to the repo root")
    p.add_argument("--repeat", type=int, default=3, help="parses (and FK runs) per file; the mean is used")
    p.add_argument("--json", action="store_true", help="print all results as JSON instead of the table")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds per peer and file (all repeats)")
    p.add_argument("--peers", default=",".join(PYTHON_PEERS), help="comma-separated Python peers to run")
    p.add_argument("--bvhio-fk-frames", type=int, default=100, help="bvhio FK: frames per file")
    p.add_argument("--no-fk", action="store_true", help="skip the Python FK measurements")
    p.add_argument("--uvu-bin", help="bench_parse binary to use (no cargo build)")
    p.add_argument("--build", action="store_true", help="run cargo build even if the binary exists")
    p.add_argument("--worker", nargs=2, metavar=("PEER", "FILE"), help=argparse.SUPPRESS)
    return p.parse_args(argv)


def main(argv):
    """Run every peer over the file list and print the table (or JSON)."""
    args = parse_args(argv)
    if args.worker:
        peer, path = args.worker
        run_worker(peer, path, args.repeat, args.bvhio_fk_frames, not args.no_fk)
        return 0
    files = read_file_list(args.files)
    peers = [p for p in args.peers.split(",") if p]
    started = time.perf_counter()
    load_start = os.getloadavg()[0]
    per_peer = {}
    for peer in peers:
        log(f"{PYTHON_PEERS[peer]}: {len(files)} files")
        per_peer[peer] = run_python_peer(peer, files, args)
    common = [f for f in files if all(any(r["file"] == f and r["ok"] for r in per_peer[p])
                                       for p in peers)]
    rows, rust_raw = rust_rows(args, files, common)
    for peer in peers:
        rows.append(make_row(PYTHON_PEERS[peer], totals(per_peer[peer]),
                             totals(per_peer[peer], only=set(common))))
    add_ratios(rows)
    load = (load_start, os.getloadavg()[0])
    if args.json:
        print(json.dumps({
            "repeat": args.repeat, "load_average": load, "files": files,
            "common_files": common,
            "rows": rows, "rust": rust_raw, "uvu_python_pairwise": pairwise(per_peer),
            "python": {PYTHON_PEERS[p]: {"totals": totals(per_peer[p]),
                                          "failures": failures(per_peer[p]),
                                          "per_file": per_peer[p]} for p in peers},
        }, indent=2))
    else:
        print_table(rows, len(files), len(common), args.repeat, args.bvhio_fk_frames, load)
        print_pairwise(pairwise(per_peer))
        for peer in peers:
            for path, why in failures(per_peer[peer]).items():
                print(f"failed {PYTHON_PEERS[peer]}: {path}: {why}")
    log(f"total wall time {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
