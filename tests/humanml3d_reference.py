"""HumanML3D's own feature notebooks, run on the fixture folder, and the comparison with
`uvu export --format humanml3d`.

    python humanml3d_reference.py make REPO OUT.npz [--float32]
        REPO: a checkout of github.com/EricGuo5513/HumanML3D (commit 9176e8f). Writes
        tests/amass_npz.py's `formulas` folder, its joint positions as HumanML3D's
        raw_pose_processing.ipynb leaves them (SciPy forward kinematics on the template
        body, the cut, the mirrored copies), then runs the code cells of REPO's
        motion_representation.ipynb (its `__main__` cell over ./joints, as published) and
        cal_mean_variance.ipynb's `mean_variance` over the train split, and saves what
        they wrote, as float32. The notebooks compute in float32 (torch's `.float()`);
        here they run in float64 (`.float()` made `.double()`, float64 the default dtype)
        so that the fixture tests the algorithm rather than float32 rounding; --float32
        runs them as published. Run it in a scratch venv (numpy, scipy < 2, torch, tqdm),
        never from the project: no code of REPO enters it, only OUT.npz.
    python humanml3d_reference.py compare EXPORT OUT.npz TOLERANCE [--fix-stride] [NAME ...]
        EXPORT: what `uvu export --format humanml3d` wrote for that folder's dataset; the
        clips NAME only, where given (and then not Mean/Std).

The target skeleton: the notebook takes it from joints/000021.npy, a clip that is not
public; REPO's sample new_joints/012314.npy stands in for it (every new_joints file has the
target's bone lengths), as src/features/humanml3d.rs does.
"""

import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import amass_npz

EXACT = "fixstride"


def cells(notebook):
    return ["".join(c["source"]) for c in json.loads(notebook.read_text())["cells"]
            if c["cell_type"] == "code"]


def cut_joints(root):
    """{name: joints (T x 22 x 3)} as raw_pose_processing.ipynb saves them, and the same
    cuts resampled at exactly 20 fps (positions interpolated at t = i / 20 s over the raw
    frames the cut covers) where the rate is not a multiple of 20."""
    out, exact = {}, {}
    for rel, a, b, name, _ in amass_npz.FORMULA_ROWS:
        data = np.load(root / "amass" / f"{rel}.npz")
        fps = float(data["mocap_framerate"])
        step = int(fps / 20)
        pos = amass_npz.joints(data["poses"][::step], data["trans"][::step])[a:b]
        out[name], out["M" + name] = pos, amass_npz.swap_left_right(pos)
        if fps % 20:
            full = amass_npz.joints(data["poses"], data["trans"])
            first, last = a * step, b * step - 1
            times = np.arange(0, (last - first) / fps + 1e-9, 1 / 20)
            raw = first + times * fps
            pos = np.stack([[np.interp(raw, np.arange(len(full)), full[:, j, c])
                             for c in range(3)] for j in range(22)]).transpose(2, 0, 1)
            exact[name], exact["M" + name] = pos, amass_npz.swap_left_right(pos)
    return out, exact


def make(repo, out_path, *flags):
    import torch

    if "--float32" not in flags:
        torch.set_default_dtype(torch.float64)
        torch.Tensor.float = torch.Tensor.double
    repo, out_path = pathlib.Path(repo).resolve(), pathlib.Path(out_path).resolve()
    commit = subprocess.run(["git", "-C", repo, "rev-parse", "HEAD"], check=True,
                            capture_output=True, text=True).stdout.strip()
    work = pathlib.Path(tempfile.mkdtemp())
    amass_npz.formulas(work / "input")
    joints, exact = cut_joints(work / "input")
    (work / "joints").mkdir()
    for name, pos in joints.items():
        np.save(work / "joints" / f"{name}.npy", pos)
    shutil.copy(repo / "HumanML3D/new_joints/012314.npy", work / "joints/000021.npy")
    os.chdir(work)
    sys.path.insert(0, str(repo))
    # REPO's common/quaternion.py uses np.float, an alias of float that NumPy 1.24 removed.
    np.float = float
    env = {"__name__": "__main__"}
    for code in cells(repo / "motion_representation.ipynb"):
        # All but the cells that compare with REPO's own outputs.
        if not code.startswith(("# The given data", "reference", "abs(")):
            exec(code, env)  # noqa: S102 (running the notebook is the point)
    (work / "train").mkdir()
    train = [n for *_, n, s in amass_npz.FORMULA_ROWS if s == "train"]
    for n in train + ["M" + n for n in train]:
        shutil.copy(work / f"HumanML3D/new_joint_vecs/{n}.npy", work / "train")
    stats = {}
    exec(cells(repo / "cal_mean_variance.ipynb")[0], stats)  # noqa: S102
    stats["mean_variance"](str(work / "train"), str(work), 22)
    arrays = {"Mean": np.load(work / "Mean.npy"), "Std": np.load(work / "Std.npy")}
    for name in joints:
        for kind in ["new_joint_vecs", "new_joints"]:
            arrays[f"{kind}/{name}"] = np.load(work / f"HumanML3D/{kind}/{name}.npy")
    for name, pos in exact.items():
        data = env["process_file"](pos, 0.002)[0]
        arrays[f"{EXACT}/new_joint_vecs/{name}"] = data
    arrays = {k: v.astype(np.float32) for k, v in arrays.items()}
    np.savez_compressed(out_path, commit=np.array(commit), **arrays)
    print(f"{out_path}: {len(arrays)} arrays from HumanML3D {commit[:7]}")


def compare(export, fixture, tolerance, *flags):
    """Every array of the fixture against EXPORT's file of the same name; with --fix-stride
    the exactly resampled features where the fixture has them, the others' otherwise."""
    export, ref = pathlib.Path(export), np.load(fixture)
    want = {k: ref[k] for k in ref.files if k != "commit" and not k.startswith(EXACT)}
    if "--fix-stride" in flags:
        exact = {k[len(EXACT) + 1:]: ref[k] for k in ref.files if k.startswith(EXACT)}
        want = {k: v for k, v in want.items() if k.startswith("new_joint_vecs/")} | exact
    names = [f for f in flags if not f.startswith("--")]
    if names:
        want = {k: v for k, v in want.items() if k.rsplit("/", 1)[-1] in names}
    worst = 0.0
    for rel, expected in sorted(want.items()):
        path = export / f"{rel}.npy"
        got = np.load(path)
        if got.shape != expected.shape or got.dtype != expected.dtype:
            sys.exit(f"{path}: {got.shape} {got.dtype}, the reference's "
                     f"{expected.shape} {expected.dtype}")
        err = float(np.abs(got.astype(np.float64) - expected).max())
        worst = max(worst, err)
        print(f"{rel}: {got.shape} max |difference| {err:.2e}")
    if not want or worst > float(tolerance):
        sys.exit(f"worst difference {worst:.2e} > {tolerance} (or no array compared)")


if __name__ == "__main__":
    {"make": make, "compare": compare}[sys.argv[1]](*sys.argv[2:])
