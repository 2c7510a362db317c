"""Synthetic AMASS files and an independent forward kinematics for tests/amass.rs.

No UvU code: NumPy writes the npz files with AMASS's keys, shapes and dtypes, and NumPy +
SciPy (Rotation.from_rotvec) compute the joint positions that UvU's clips must match.

    python amass_npz.py write DIR        writes the synthetic files listed in FILES
    python amass_npz.py fk CHECK.json    compares UvU's positions with SciPy's FK
    python amass_npz.py folder DIR N     a HumanML3D folder of N npz files (for benchmarks)
    python amass_npz.py formulas DIR     the HumanML3D folder of the features fixture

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


def joints(poses, trans):
    """Joint positions (T x 22 x 3, metres) of AMASS poses and trans, turned as HumanML3D
    turns them (raw_pose_processing.ipynb: `@ trans_matrix`, then x *= -1)."""
    poses, trans = poses[:, :66].astype(np.float64), trans.astype(np.float64)
    rot = [Rotation.from_rotvec(poses[:, 3 * j:3 * j + 3]) for j in range(22)]
    glob = [None] * 22
    pos = np.zeros((len(poses), 22, 3))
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
    return pos


def swap_left_right(pos):
    """HumanML3D's mirrored copy: x negated, left and right joints swapped."""
    pos = pos.copy()
    pos[..., 0] *= -1
    swap = {n: NAMES.index(n.replace("Left", "#").replace("Right", "Left").replace("#", "Right"))
            for n in NAMES}
    return pos[:, [swap[n] for n in NAMES]]


def fk(check_path):
    """CHECK.json: npz, step, first (20-fps frame of the clip's start), frames, names,
    positions (frames x joints x 3, diameter units, UvU's joint order)."""
    check = json.loads(pathlib.Path(check_path).read_text())
    data = np.load(check["npz"])
    fps = float(data["mocap_framerate"] if "mocap_framerate" in data else data["mocap_frame_rate"])
    step = int(fps / 20)
    assert step == check["step"], (step, check["step"])
    first, frames = check["first"], check["frames"]
    pos = joints(data["poses"][::step][first:first + frames],
                 data["trans"][::step][first:first + frames])
    if check.get("mirrored"):
        pos = swap_left_right(pos)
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


# The folder of the HumanML3D features fixture (tests/humanml3d_reference.py): motions
# made by formulas, not random draws, so that it does not change with NumPy's generators.
# AMASS path: frame rate, frames. The 50 fps file is read every 2nd frame and labelled
# 20 fps (HumanML3D's rule): really 25 fps.
FORMULA_FILES = {"KIT/1/walk_poses": (120.0, 360), "BMLrub/r1/turn_poses": (50.0, 90)}
# AMASS path, start and end frame (at 20 fps), name, split.
FORMULA_ROWS = [("KIT/1/walk_poses", 0, 60, "000000", "train"),
                ("KIT/1/walk_poses", 10, 40, "000001", "train"),
                ("BMLrub/r1/turn_poses", 2, 44, "000002", "test")]
FORMULA_TEXTS = {"000000": "a person walks forward and turns left.#a/DET person/NOUN walk/VERB "
                           "forward/ADV and/CCONJ turn/VERB left/ADV#0.0#0.0\n"
                           "someone swings the right arm.#someone/PRON swing/VERB the/DET "
                           "right/ADJ arm/NOUN#0.5#2.0\n"}


def formula_motion(fps, frames):
    """SMPL-H poses (T x 156) and trans (T x 3): every body joint swinging at its own rate,
    the root upright in AMASS's Z-up frame, turning and walking a curve."""
    t = np.arange(frames)[:, None] / fps
    k = np.arange(3, 66)[None, :]
    poses = np.zeros((frames, 156))
    poses[:, 3:66] = 0.35 * np.sin(2 * np.pi * (0.6 + 0.1 * (k % 7)) * t + 0.7 * k)
    yaw = 0.6 * np.sin(0.8 * t[:, 0]) + 0.4 * t[:, 0]
    sway = np.stack([0.08 * np.sin(5.0 * t[:, 0]), 0.05 * np.cos(3.0 * t[:, 0]),
                     np.zeros(frames)], axis=1)
    root = (Rotation.from_euler("z", yaw[:, None]) * Rotation.from_euler("x", np.pi / 2)
            * Rotation.from_rotvec(sway))
    poses[:, :3] = root.as_rotvec()
    trans = np.stack([0.9 * t[:, 0] + 0.1 * np.sin(2 * t[:, 0]), 0.4 * np.sin(t[:, 0]),
                      0.92 + 0.03 * np.sin(6 * t[:, 0])], axis=1)
    return poses, trans


def formulas(root):
    root = pathlib.Path(root)
    for rel, (fps, frames) in FORMULA_FILES.items():
        poses, trans = formula_motion(fps, frames)
        save(root / "amass" / f"{rel}.npz", poses=poses, trans=trans, betas=np.zeros(16),
             mocap_framerate=np.array(fps), gender=np.array("male", dtype="<U4"))
    rows = [f"./pose_data/{rel}.npy,{a},{b},{name}.npy" for rel, a, b, name, _ in FORMULA_ROWS]
    (root / "index.csv").write_text("source_path,start_frame,end_frame,new_name\n"
                                    + "\n".join(rows) + "\n")
    for split in ["train", "val", "test"]:
        names = [n for *_, n, s in FORMULA_ROWS if s == split]
        (root / f"{split}.txt").write_text("".join(f"{n}\nM{n}\n" for n in names))
    (root / "texts").mkdir(exist_ok=True)
    for name, text in FORMULA_TEXTS.items():
        (root / "texts" / f"{name}.txt").write_text(text)


if __name__ == "__main__":
    {"write": write, "fk": fk, "folder": folder, "formulas": formulas}[sys.argv[1]](*sys.argv[2:])
