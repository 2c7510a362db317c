"""Synthetic AMASS files and an independent forward kinematics for tests/amass.rs.

No UvU code: NumPy writes the npz files with AMASS's keys, shapes and dtypes, and NumPy +
SciPy (Rotation.from_rotvec) compute the joint positions that UvU's clips must match.

    python amass_npz.py write DIR        writes the synthetic files listed in FILES
    python amass_npz.py fk CHECK.json    compares UvU's positions with SciPy's FK
    python amass_npz.py folder DIR N     a HumanML3D folder of N npz files (for benchmarks)

The SMPL body offsets below are figures from momask-codes' template.bvh (the same public
template UvU embeds), written out again here in SMPL joint order.
"""

import json
import pathlib
import sys

import numpy as np
from scipy.spatial.transform import Rotation

NAMES = ["Hips", "LeftUpLeg", "RightUpLeg", "Spine", "LeftLeg", "RightLeg", "Spine1",
         "LeftFoot", "RightFoot", "Spine2", "LeftToe", "RightToe", "Neck", "LeftShoulder",
         "RightShoulder", "Head", "LeftArm", "RightArm", "LeftForeArm", "RightForeArm",
         "LeftHand", "RightHand"]
PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19]
OFFSETS = np.array([
    [-0.001795, -0.223333, 0.028219], [0.069520, -0.091406, -0.006815],
    [-0.067670, -0.090522, -0.004320], [-0.002533, 0.108963, -0.026696],
    [0.034277, -0.375199, -0.004496], [-0.038290, -0.382569, -0.008850],
    [0.005487, 0.135180, 0.001092], [-0.013596, -0.397961, -0.043693],
    [0.015774, -0.398415, -0.042312], [0.001457, 0.052922, 0.025425],
    [0.026358, -0.055791, 0.119288], [-0.025372, -0.048144, 0.123348],
    [-0.002778, 0.213870, -0.042857], [0.078845, 0.121749, -0.034090],
    [-0.081759, 0.118833, -0.038615], [0.005152, 0.064970, 0.051349],
    [0.090977, 0.030469, -0.008868], [-0.096012, 0.032551, -0.009143],
    [0.259612, -0.012772, -0.027456], [-0.253742, -0.013329, -0.021401],
    [0.249234, 0.008986, -0.001171], [-0.255298, 0.007772, -0.005559]])
# HumanML3D's axes: pose @ [[1,0,0],[0,0,1],[0,1,0]], then x *= -1.
TRANS_MATRIX = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])


def motion(frames, dim, seed):
    """Smooth random axis-angle poses (T x dim) and a walking root (T x 3)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, frames)[:, None]
    phase = rng.uniform(0, 2 * np.pi, dim)
    poses = 0.6 * np.sin(2 * np.pi * (1.5 * t + phase)) * rng.uniform(0.2, 1.0, dim)
    poses[:, :3] += [1.4, 0.2, -0.3]  # a root far from identity
    trans = np.hstack([1.5 * t, 0.3 * np.sin(4 * t), 0.9 + 0.05 * np.cos(6 * t)])
    return poses, trans


def save(path, compressed=True, **arrays):
    path.parent.mkdir(parents=True, exist_ok=True)
    (np.savez_compressed if compressed else np.savez)(path, **arrays)


def write(root):
    root = pathlib.Path(root)
    poses, trans = motion(600, 156, 0)
    betas = np.linspace(-1, 1, 16)
    base = dict(poses=poses, trans=trans, betas=betas,
                mocap_framerate=np.array(120.0), gender=np.array("male", dtype="<U6"),
                dmpls=np.zeros((600, 8)))
    save(root / "smplh_u6.npz", **base)
    save(root / "smplh_s6.npz", compressed=False,
         **{**base, "gender": np.array(b"female", dtype="|S6")})
    px, tx = motion(300, 165, 1)
    save(root / "smplx.npz", poses=px, trans=tx, betas=np.zeros(16),
         mocap_frame_rate=np.array(60.0), gender=np.array("neutral", dtype="<U7"))
    save(root / "float32.npz", **{**base, "poses": poses.astype(np.float32),
                                  "trans": trans.astype(np.float32)})
    save(root / "missing_trans.npz", **{k: v for k, v in base.items() if k != "trans"})
    save(root / "wrong_shape.npz", **{**base, "poses": poses[:, :100]})
    nan = poses.copy()
    nan[7, 5] = np.nan
    save(root / "nan.npz", **{**base, "poses": nan})


def fk(check_path):
    """CHECK.json: npz, step, first (20-fps frame of the clip's start), frames, names,
    positions (frames x joints x 3, diameter units, UvU's joint order)."""
    check = json.loads(pathlib.Path(check_path).read_text())
    data = np.load(check["npz"])
    fps = float(data["mocap_framerate"] if "mocap_framerate" in data else data["mocap_frame_rate"])
    step = int(fps / 20)
    assert step == check["step"], (step, check["step"])
    first, frames = check["first"], check["frames"]
    poses = data["poses"][::step][first:first + frames, :66].astype(np.float64)
    trans = data["trans"][::step][first:first + frames].astype(np.float64)
    rot = [Rotation.from_rotvec(poses[:, 3 * j:3 * j + 3]) for j in range(22)]
    glob = [None] * 22
    pos = np.zeros((frames, 22, 3))
    for j in range(22):
        p = PARENTS[j]
        if p < 0:
            glob[j] = rot[j]
            pos[:, j] = trans + OFFSETS[0]
        else:
            glob[j] = glob[p] * rot[j]
            pos[:, j] = pos[:, p] + glob[p].apply(OFFSETS[j])
    pos = pos @ TRANS_MATRIX
    pos[..., 0] *= -1
    if check.get("mirrored"):
        # HumanML3D's swap_left_right: negate x, swap left and right joints.
        pos[..., 0] *= -1
        swap = {n: NAMES.index(n.replace("Left", "#").replace("Right", "Left").replace("#", "Right"))
                for n in NAMES}
        pos = pos[:, [swap[n] for n in NAMES]]
    # The diameter: the longest root-to-leaf path of offset lengths.
    length = [0.0] * 22
    for j in range(1, 22):
        length[j] = length[PARENTS[j]] + np.linalg.norm(OFFSETS[j])
    pos /= max(length)
    got = np.array(check["positions"])
    order = [NAMES.index(n) for n in check["names"]]
    err = np.abs(got - pos[:, order]).max()
    print(f"max error {err:.3e} diameter units over {frames} frames")
    if not err < check["tolerance"]:
        sys.exit(f"FK mismatch: {err} >= {check['tolerance']}")


def folder(root, n):
    """DIR/amass/B/NAME_poses.npz (n files, 10 s at 120 fps each), index.csv with one row
    per file (frames 0..180 of the 200 at 20 fps), train/val/test.txt."""
    root = pathlib.Path(root)
    rows, split = [], {"train": [], "val": [], "test": []}
    for i in range(int(n)):
        poses, trans = motion(1200, 156, i)
        rel = f"B{i // 50}/take{i:05d}_poses"
        save(root / "amass" / f"{rel}.npz", poses=poses, trans=trans, betas=np.zeros(16),
             mocap_framerate=np.array(120.0), gender=np.array("female", dtype="<U6"))
        rows.append(f"./pose_data/{rel}.npy,0,180,{i:06d}.npy")
        s = ["train", "train", "train", "val", "test"][i % 5]
        split[s] += [f"{i:06d}", f"M{i:06d}"]
    (root / "index.csv").write_text("source_path,start_frame,end_frame,new_name\n"
                                    + "\n".join(rows) + "\n")
    for s, names in split.items():
        (root / f"{s}.txt").write_text("\n".join(names) + "\n")


if __name__ == "__main__":
    {"write": write, "fk": fk, "folder": folder}[sys.argv[1]](*sys.argv[2:])
