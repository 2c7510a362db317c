"""`uvu denoise` against capture noise, beside a classical filter (issue 19, item 2).

    .venv/bin/python bench/denoise.py --data DEV_DATASET [--uvu target/debug/uvu] [--clips 40]

DEV_DATASET is a built dataset (`uvu build --source bvh --input ../shared/data --pipeline
pipelines/dev.toml --out dev`). Clips of its test split (a seeded draw of --clips) are
exported as BVH (diameter units), given capture-like noise in Theta (the paper's
features, where the tokenizer works):
- jitter: every joint's rotation turned by a random axis-angle, sigma 1.5 degrees a frame;
- spikes: two joints per clip turned 25 degrees for 4 frames (a marker swap);
- drops: 5% of the frames repeat the frame before (the root holds, then catches up).
Then each noisy clip is cleaned three ways and compared with the clean clip (world
positions and rotations by forward kinematics, diameter units): as it is (noisy), by
`uvu denoise --keep-trajectory`, and by a Savitzky-Golay filter (order 2) on every Theta
channel, its window picked on train clips (the MPJPE-best of 5..21 frames). Prints one
table: MPJPE, GeoDist (degrees, rotations relative to the parent) and jerk (mean |third
difference| of joint positions, diameters per frame cubed; the clean clips' beside it)
per method, over the clips, and where each wins.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import uvu
from scipy.signal import savgol_filter

ROOT = Path(__file__).resolve().parent.parent


def rot6d_to_matrix(r6: np.ndarray) -> np.ndarray:
    """(..., 6) columns [R00, R10, R20, R01, R11, R21] -> (..., 3, 3), Gram-Schmidt."""
    a, b = r6[..., 0:3], r6[..., 3:6]
    x = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b - (x * b).sum(-1, keepdims=True) * x
    y = b / np.linalg.norm(b, axis=-1, keepdims=True)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


def matrix_to_rot6d(m: np.ndarray) -> np.ndarray:
    return np.concatenate([m[..., :, 0], m[..., :, 1]], axis=-1)


def axis_angle(v: np.ndarray) -> np.ndarray:
    """(..., 3) rotation vectors -> (..., 3, 3) (Rodrigues)."""
    angle = np.linalg.norm(v, axis=-1, keepdims=True)[..., None]
    k = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
    kx = np.zeros(v.shape[:-1] + (3, 3))
    kx[..., 0, 1], kx[..., 0, 2] = -k[..., 2], k[..., 1]
    kx[..., 1, 0], kx[..., 1, 2] = k[..., 2], -k[..., 0]
    kx[..., 2, 0], kx[..., 2, 1] = -k[..., 1], k[..., 0]
    eye = np.broadcast_to(np.eye(3), kx.shape)
    return eye + np.sin(angle) * kx + (1 - np.cos(angle)) * (kx @ kx)


def add_noise(theta: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Jitter, spikes and drops (module doc) on Theta (T, J, 9)."""
    t, j, _ = theta.shape
    out = theta.astype(np.float64).copy()
    turn = rng.normal(0.0, np.radians(1.5), (t, j, 3))
    for joint in rng.choice(np.arange(1, j), size=min(2, j - 1), replace=False):
        start = rng.integers(0, max(1, t - 4))
        axis = rng.normal(size=3)
        turn[start : start + 4, joint] += np.radians(25.0) * axis / np.linalg.norm(axis)
    rot = rot6d_to_matrix(out[..., 3:9]) @ axis_angle(turn)
    out[..., 3:9] = matrix_to_rot6d(rot)
    for frame in sorted(
        rng.choice(np.arange(1, t), size=max(1, t // 20), replace=False)
    ):
        if frame + 1 < t:
            out[frame + 1, 0, :3] += out[frame, 0, :3]
        out[frame, 1:] = out[frame - 1, 1:]
        out[frame, 0, 3:] = out[frame - 1, 0, 3:]
        out[frame, 0, :3] = 0.0
    return out.astype(np.float32)


def savgol(theta: np.ndarray, window: int) -> np.ndarray:
    if theta.shape[0] <= window:
        return theta
    return savgol_filter(theta.astype(np.float64), window, 2, axis=0).astype(np.float32)


def quat_angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    dot = np.abs((a * b).sum(-1)).clip(0.0, 1.0)
    return np.degrees(2 * np.arccos(dot))


def jerk(p: np.ndarray) -> float:
    if p.shape[0] < 4:
        return float("nan")
    return float(np.linalg.norm(np.diff(p, n=3, axis=0), axis=-1).mean())


def compare(clean: uvu.Motion, other: uvu.Motion) -> dict[str, float] | None:
    """MPJPE and GeoDist of `other` to `clean` and both jerks, joints matched by name."""
    names = clean.names
    index = {n: i for i, n in enumerate(other.names)}
    if other.frames != clean.frames or any(n not in index for n in names):
        return None
    order = [index[n] for n in names]
    p, q = clean.world_positions(), other.world_positions()[:, order]
    # GeoDist on the rotations relative to the parent (the root's: global), as uvu's metric.
    r, s = clean.local_rotations(), other.local_rotations()[:, order]
    return {
        "mpjpe": float(np.linalg.norm(p - q, axis=-1).mean()),
        "geodist": float(quat_angle_deg(r, s).mean()),
        "jerk": jerk(q),
        "clean_jerk": jerk(p),
    }


def from_theta(theta: np.ndarray, skeleton: uvu.Motion, start) -> uvu.Motion:
    return uvu.Motion.from_theta(theta, skeleton, skeleton.fps, tuple(start))


def clips_of(data: Path, split: str, species: str | None = None) -> list[str]:
    """The ids of the split's clips of at least 32 frames (of one species if given)."""
    ids = []
    for shard in sorted(data.glob("motions-*.parquet")):
        columns = ["id", "split", "frames", "species"]
        for r in pq.read_table(shard, columns=columns).to_pylist():
            wanted = species is None or r["species"] == species
            if r["split"] == split and r["frames"] >= 32 and wanted:
                ids.append(r["id"])
    return sorted(ids)


def export(uvu_bin: str, data: Path, clip: str, out: Path, *flags: str) -> uvu.Motion:
    command = [uvu_bin, "export", "--data", str(data), "--clip", clip, "-o", str(out)]
    subprocess.run([*command, "--force", *flags], check=True, capture_output=True)
    return uvu.read(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--uvu", default=str(ROOT / "target/debug/uvu"))
    ap.add_argument("--clips", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    tmp = Path(tempfile.mkdtemp(prefix="uvu-denoise-"))

    def pick(ids: list[str], n: int) -> list[str]:
        return sorted(rng.choice(ids, size=min(n, len(ids)), replace=False))

    train, test = (
        pick(clips_of(args.data, "train"), 20),
        pick(clips_of(args.data, "test"), args.clips),
    )

    # The filter's window, tuned on train clips.
    windows = [5, 7, 9, 11, 15, 21]
    errors = {w: [] for w in windows}
    for i, clip in enumerate(train):
        clean = export(args.uvu, args.data, clip, tmp / f"train{i}.bvh")
        theta, start = clean.theta()
        noisy = add_noise(theta, rng)
        for w in windows:
            errors[w].append(
                compare(clean, from_theta(savgol(noisy, w), clean, start))["mpjpe"]
            )
    window = min(windows, key=lambda w: np.mean(errors[w]))

    rows: dict[str, list[dict[str, float]]] = {"noisy": [], "denoise": [], "savgol": []}
    skipped = []
    for i, clip in enumerate(test):
        clean = export(args.uvu, args.data, clip, tmp / f"clean{i}.bvh")
        theta, start = clean.theta()
        noisy = from_theta(add_noise(theta, rng), clean, start)
        noisy_path = tmp / f"noisy{i}.bvh"
        noisy.write(noisy_path)
        out = tmp / f"denoised{i}.bvh"
        subprocess.run(
            [
                args.uvu,
                "denoise",
                str(noisy_path),
                "-o",
                str(out),
                "--keep-trajectory",
                "--force",
            ],
            check=True,
            capture_output=True,
        )
        results = {
            "noisy": compare(clean, noisy),
            "denoise": compare(clean, uvu.read(out)),
            "savgol": compare(
                clean, from_theta(savgol(noisy.theta()[0], window), clean, start)
            ),
        }
        if any(v is None for v in results.values()):
            skipped.append(clip)
            continue
        for k, v in results.items():
            rows[k].append(v)

    n = len(rows["noisy"])
    print(
        f"{n} dev test clips ({len(skipped)} skipped: joints not matched), seed {args.seed}; "
        f"Savitzky-Golay window {window} (order 2, picked on {len(train)} train clips)"
    )
    clean_jerk = np.mean([r["clean_jerk"] for r in rows["noisy"]])
    print("| method | MPJPE | GeoDist (deg) | jerk (x 1e-3) |")
    print("|---|---|---|---|")
    print(f"| clean clip | 0 | 0 | {clean_jerk * 1e3:.2f} |")
    for k, label in [
        ("noisy", "noisy input"),
        ("denoise", "uvu denoise --keep-trajectory"),
        ("savgol", f"Savitzky-Golay {window}"),
    ]:
        m = {
            key: np.mean([r[key] for r in rows[k]])
            for key in ("mpjpe", "geodist", "jerk")
        }
        print(
            f"| {label} | {m['mpjpe']:.4f} | {m['geodist']:.2f} | {m['jerk'] * 1e3:.2f} |"
        )
    wins = sum(d["mpjpe"] < s["mpjpe"] for d, s in zip(rows["denoise"], rows["savgol"]))
    better = sum(
        d["mpjpe"] < s["mpjpe"] for d, s in zip(rows["denoise"], rows["noisy"])
    )
    print(
        f"uvu denoise has the lower MPJPE than the filter on {wins} of {n} clips, "
        f"than the noisy input on {better} of {n}"
    )


if __name__ == "__main__":
    main()
