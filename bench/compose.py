"""`uvu compose` at the seams, beside a plain concatenation and a crossfade (issue 19, item 3).

    .venv/bin/python bench/compose.py --data DEV_DATASET [--uvu target/debug/uvu] [--pairs 40]

DEV_DATASET is a built dataset (`uvu build --source bvh --input ../shared/data --pipeline
pipelines/dev.toml --out dev`). Pairs of its test clips of one species (a seeded draw:
--pairs of humans, half as many of dogs; the second clip often on another skeleton) are
exported as BVH (diameter units, canonical names) and joined by `uvu compose A B` three
ways: --method tokens (the codes joined and decoded together), concat (Theta rows one
after the other) and crossfade (--blend 8 frames). Measured on world positions (diameter
units), in the 16 frames around the seam:
- jerk: mean |third difference| of the joint positions, diameters per frame cubed;
- foot skate: mean horizontal step per frame of the feet (canonical LeftFoot, RightFoot,
  LeftToe, RightToe, and a dog's front feet LeftHand, RightHand) while they touch the
  floor (within 0.03 diameters of their lowest height in the clip);
and away from the seam (more than 16 frames from it) the method's own jerk, and its pose
error to the first clip before that (root-relative MPJPE: what the method changes of the
motion it starts from). The row "parts" measures the two clips as they are, each over its
own 8 frames at the seam side (no seam inside).
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import uvu
from denoise import ROOT, clips_of, export

FEET = {"LeftFoot", "RightFoot", "LeftToe", "RightToe"}
FRONT_FEET = {"LeftHand", "RightHand"}
HALF = 8  # frames each side of the seam
LABELS = {"parts": "the parts (no seam)", "crossfade": "crossfade 8"}


def jerk(p: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(p, n=3, axis=0), axis=-1).mean())


def skate(p: np.ndarray, feet: list[int], floor: np.ndarray) -> float:
    """Mean horizontal step of the feet (Y up) on frames where they touch the floor."""
    f = p[:, feet]
    step = np.linalg.norm(np.diff(f[:, :, [0, 2]], axis=0), axis=-1)
    touch = (f[1:, :, 1] - floor) < 0.03
    return float(step[touch].mean()) if touch.any() else float("nan")


def feet_of(m: uvu.Motion, species: str) -> list[int]:
    names = FEET | (FRONT_FEET if species != "human" else set())
    return [i for i, n in enumerate(m.names) if n in names]


def seam_side(p: np.ndarray, feet: list[int]) -> dict:
    """Jerk and skate of positions `p` (frames, joints, 3) at one clip's end."""
    return {"jerk": jerk(p), "skate": skate(p, feet, p[:, feet, 1].min(axis=0))}


def measure(m: uvu.Motion, seam: int, first: np.ndarray, species: str) -> dict:
    """Seam jerk and skate, jerk away from it, pose error to `first` (root-relative)."""
    p = m.world_positions()
    feet = feet_of(m, species)
    floor = p[:, feet, 1].min(axis=0)
    near = p[seam - HALF : seam + HALF]
    before, after = p[: seam - 2 * HALF], p[seam + 2 * HALF :]
    rel = before - before[:, :1]
    return {
        "jerk": jerk(near),
        "skate": skate(near, feet, floor),
        "far_jerk": np.mean(
            [jerk(x) for x in (before, after) if len(x) >= 4] or [np.nan]
        ),
        "pose": float(np.linalg.norm(rel - first[: len(rel)], axis=-1).mean()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--uvu", default=str(ROOT / "target/debug/uvu"))
    ap.add_argument("--pairs", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    tmp = Path(tempfile.mkdtemp(prefix="uvu-compose-"))
    methods = {
        "tokens": ["--method", "tokens"],
        "concat": ["--method", "concat"],
        "crossfade": ["--method", "crossfade", "--blend", "8"],
    }
    for species, n in [("human", args.pairs), ("dog", args.pairs // 2)]:
        ids = clips_of(args.data, "test", species)
        rows: dict[str, list[dict]] = {k: [] for k in ["parts", *methods]}
        other_skeleton = 0
        for i in range(n):
            a_id, b_id = rng.choice(ids, size=2, replace=False)
            a = export(
                args.uvu, args.data, a_id, tmp / f"a{i}.bvh", "--canonical-names"
            )
            b = export(
                args.uvu, args.data, b_id, tmp / f"b{i}.bvh", "--canonical-names"
            )
            other_skeleton += a.names != b.names or not np.allclose(
                a.offsets, b.offsets
            )
            pa, pb = a.world_positions(), b.world_positions()
            ends = [seam_side(pa[-HALF:], feet_of(a, species))]
            ends.append(seam_side(pb[:HALF], feet_of(b, species)))
            rows["parts"].append(
                {
                    "jerk": np.mean([e["jerk"] for e in ends]),
                    "skate": np.nanmean([e["skate"] for e in ends]),
                    "pose": 0.0,
                }
            )
            for method, flags in methods.items():
                out = tmp / f"{method}{i}.bvh"
                command = [
                    args.uvu,
                    "compose",
                    str(tmp / f"a{i}.bvh"),
                    str(tmp / f"b{i}.bvh"),
                ]
                subprocess.run(
                    [*command, "-o", str(out), "--force", *flags],
                    check=True,
                    capture_output=True,
                )
                m = uvu.read(out)
                assert m.frames == a.frames + b.frames, (method, a_id, b_id)
                # The joints the output kept (cleaning a cleaned file can fold a
                # zero-length joint whose rotation canonical_rest made constant).
                keep = [a.names.index(name) for name in m.names]
                first = (pa - pa[:, :1])[:, keep]
                rows[method].append(measure(m, a.frames, first, species))
        print(
            f"\n{species}: {n} pairs of dev test clips (seed {args.seed}; "
            f"{other_skeleton} with the second on another skeleton)"
        )
        print(
            "| method | seam jerk (x 1e-3) | seam foot skate (x 1e-3) | "
            "jerk away from the seam (x 1e-3) | pose error to the first clip |"
        )
        print("|---|---|---|---|---|")
        for k, r in rows.items():
            m = {
                key: np.nanmean([x[key] for x in r])
                for key in ("jerk", "skate", "pose")
            }
            label = LABELS.get(k, k)
            far = (
                "-"
                if k == "parts"
                else f"{np.nanmean([x['far_jerk'] for x in r]) * 1e3:.2f}"
            )
            print(
                f"| {label} | {m['jerk'] * 1e3:.2f} | {m['skate'] * 1e3:.2f} | "
                f"{far} | {m['pose']:.4f} |"
            )
        wins = sum(
            t["jerk"] < min(c["jerk"], x["jerk"])
            for t, c, x in zip(rows["tokens"], rows["concat"], rows["crossfade"])
        )
        print(f"tokens has the lowest seam jerk on {wins} of {n} pairs")


if __name__ == "__main__":
    main()
