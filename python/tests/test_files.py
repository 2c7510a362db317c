"""The binding against the command line on every corpus file, and against independent
NumPy/SciPy math: Euler angles to quaternions, forward kinematics, Theta, resampling."""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO
from scipy.spatial.transform import Rotation

import uvu

CMU = REPO / "samples" / "cmu_02_01_walk.bvh"


def cli(uvu_bin: Path, *args) -> subprocess.CompletedProcess:
    return subprocess.run([str(uvu_bin), *map(str, args)], capture_output=True, text=True)


def check_all(files, check) -> None:
    """Runs check(file) on every file; fails once, listing the files that disagree."""
    bad = []
    for f in files:
        try:
            check(f)
        except AssertionError as e:
            bad.append(f"{f}: {e}")
    assert not bad, f"{len(bad)} of {len(files)} files disagree:\n" + "\n".join(bad[:10])


def test_read_agrees_with_uvu_info_on_every_corpus_file(uvu_bin, corpus_files):
    readable = 0

    def check(f):
        nonlocal readable
        run = cli(uvu_bin, "info", "--json", f)
        if run.returncode != 0:
            message = run.stderr.strip().removeprefix("error: ")
            with pytest.raises(uvu.Error) as e:
                uvu.read(f)
            assert str(e.value) == message
            return
        info = json.loads(run.stdout)
        m = uvu.read(f)
        readable += 1
        assert m.names == info["names"]
        assert m.parents.tolist() == info["parents"]
        assert m.channels == info["channels"]
        assert (m.frames, m.joints, len(m.end_sites)) == (
            info["frames"],
            info["joints"],
            info["end_sites"],
        )
        assert (m.frame_time, m.fps, m.diameter) == (
            info["frame_time"],
            info["fps"],
            info["diameter"],
        )
        assert (m.take, m.warnings) == (info["take"], info["warnings"])
        assert uvu.takes(f) == info["takes"]
        assert m.values.shape == (m.frames, sum(len(c) for c in m.channels))
        assert m.values.dtype == np.float64 and m.values.flags.c_contiguous

    check_all(corpus_files, check)
    assert readable > 600  # the corpus reads (a few files are refused on purpose)


def test_to_bvh_is_what_uvu_convert_writes_on_every_corpus_file(uvu_bin, corpus_files, tmp_path):
    out = tmp_path / "out.bvh"

    def check(f):
        run = cli(uvu_bin, "convert", f, "-o", out, "--force")
        if run.returncode != 0:
            return  # refused files: the test above
        text = out.read_text()
        m = uvu.read(f)
        assert m.to_bvh() == text
        back = uvu.read(out)  # and the text reads back to the same values, bit for bit
        assert np.array_equal(back.values[:, columns(back, m)], m.values)

    check_all(corpus_files, check)


def columns(a, b) -> list[int]:
    """The columns of a's values that hold b's channels in b's order: BVH lists joints depth
    first, so a skeleton in another order (SMPL's, from an npz) reads back reordered."""
    starts = np.cumsum([0] + [len(c) for c in a.channels])
    at = {n: j for j, n in enumerate(a.names)}
    return [
        starts[at[n]] + k for n, c in zip(b.names, b.channels, strict=True) for k in range(len(c))
    ]


def test_write_round_trips_bit_for_bit_and_refuses_special_files(tmp_path):
    m = uvu.read(CMU)
    m.write(tmp_path / "a.bvh")
    back = uvu.read(tmp_path / "a.bvh")
    assert np.array_equal(back.values, m.values)
    assert back.offsets.tolist() == m.offsets.tolist() and back.end_sites == m.end_sites
    os.mkfifo(tmp_path / "fifo.bvh")
    with pytest.raises(uvu.Error, match="FIFO"):
        m.write(tmp_path / "fifo.bvh")


def test_write_glb_reads_back_to_the_same_world_positions(tmp_path):
    m = uvu.read(CMU)
    m.write(tmp_path / "a.glb")
    assert (tmp_path / "a.glb").read_bytes()[:4] == b"glTF" == m.to_glb()[:4]
    back = uvu.read(tmp_path / "a.glb", fps=m.fps)
    assert back.names == m.names and back.frames == m.frames
    assert np.abs(back.world_positions() - m.world_positions()).max() < 1e-5 * m.diameter
    with pytest.raises(uvu.Error, match="writes .bvh, .glb"):
        m.write(tmp_path / "a.fbx")


def test_local_rotations_match_scipy_on_the_channel_orders(corpus_files):
    for f in [p for p in corpus_files if p.suffix.lower() == ".bvh"][::25]:
        m = uvu.read(f)
        q = m.local_rotations()
        starts = np.cumsum([0] + [len(c) for c in m.channels])
        for j, chans in enumerate(m.channels):
            rot = [c for c in chans if c.endswith("rotation")]
            if len(rot) != 3:
                continue
            cols = [starts[j] + chans.index(c) for c in rot]
            order = "".join(c[0] for c in rot)  # intrinsic, as BVH applies them
            want = Rotation.from_euler(order, m.values[:, cols], degrees=True).as_quat()
            got = q[:, j][:, [1, 2, 3, 0]]  # (w, x, y, z) -> scipy's (x, y, z, w)
            dots = np.abs(np.sum(want * got, axis=1))
            assert np.all(dots > 1 - 1e-9), f"{f}: joint {m.names[j]} ({order})"


def numpy_fk(parents, rotations, translations):
    """World positions from local (w, x, y, z) quaternions and translations."""
    r = Rotation.from_quat(rotations[..., [1, 2, 3, 0]].reshape(-1, 4))
    mats = r.as_matrix().reshape(*rotations.shape[:2], 3, 3)
    world_r = np.zeros_like(mats)
    world_p = np.zeros(translations.shape)
    for j, p in enumerate(parents):
        if p < 0:
            world_r[:, j], world_p[:, j] = mats[:, j], translations[:, j]
        else:
            world_r[:, j] = world_r[:, p] @ mats[:, j]
            world_p[:, j] = world_p[:, p] + np.einsum(
                "tij,tj->ti", world_r[:, p], translations[:, j]
            )
    return world_p


def test_world_positions_match_numpy_forward_kinematics(corpus_files):
    for f in [p for p in corpus_files if p.suffix.lower() in (".bvh", ".fbx", ".glb")][::20]:
        try:
            m = uvu.read(f)
        except uvu.Error:
            continue
        want = numpy_fk(m.parents, m.local_rotations(), m.local_translations())
        scale = max(m.diameter, 1e-9)
        assert np.abs(m.world_positions() - want).max() <= 1e-9 * scale, f


def test_clean_then_theta_round_trips_and_matches_the_build(uvu_bin, tmp_path):
    pipeline = REPO / "pipelines" / "samples.toml"
    cleaned, report = uvu.clean(uvu.read(CMU), pipeline=pipeline)
    assert report["rejected"] is None and [p["pass"] for p in report["passes"]][:2] == [
        "drop_joints",
        "root_fix",
    ]
    assert abs(cleaned.diameter - 1.0) < 1e-9  # the scale pass: diameter units
    theta, start = cleaned.theta()
    assert theta.shape == (cleaned.frames, cleaned.joints, 9) and theta.dtype == np.float32
    back = uvu.Motion.from_theta(theta, cleaned, start_position=tuple(start))
    assert np.abs(back.world_positions() - cleaned.world_positions()).max() < 1e-5

    out = tmp_path / "ds"
    run = cli(uvu_bin, "build", "--source", "bvh", "--input", REPO / "samples",
              "--pipeline", pipeline, "--out", out)  # fmt: skip
    assert run.returncode == 0, run.stderr
    clips = {c.id: c for c in uvu.dataset.read_clips(out)}
    first = next(c for i, c in sorted(clips.items()) if i.startswith("bvh/cmu_02_01_walk"))
    # The build's first window is this clip's (to float32 rounding: the build's binary is
    # compiled at another opt-level, which may order float operations differently).
    assert np.allclose(first.theta, theta[: first.frames], rtol=0, atol=1e-6)
    assert np.array_equal(first.start_position, start)


def test_clean_reports_a_rejection_with_its_stage(tmp_path):
    rows = "\n".join(f"0 0 0 0 0 0 0 {t} 0 0 0 0 0 0 0" for t in range(40))  # Spine slides
    (tmp_path / "slide.bvh").write_text(
        "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n"
        " CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
        " JOINT Spine\n {\n  OFFSET 0 10 0\n"
        "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
        "  End Site\n  {\n   OFFSET 0 10 0\n  }\n }\n"
        " JOINT Leg\n {\n  OFFSET 0 -10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "  End Site\n  {\n   OFFSET 0 -10 0\n  }\n }\n}\n"
        f"MOTION\nFrames: 40\nFrame Time: 0.033333\n{rows}\n"
    )
    cleaned, report = uvu.clean(uvu.read(tmp_path / "slide.bvh"))
    assert cleaned is None
    assert report["rejected"]["stage"] == "translation"
    assert "Spine" in report["rejected"]["reason"]
    assert [p["pass"] for p in report["passes"]] == uvu.passes()[:2]  # those before it ran


def test_resample_takes_every_mth_frame_of_a_whole_multiple():
    m = uvu.read(CMU)  # 120 fps
    r = m.resample(30)
    assert r.frames == len(range(0, m.frames, 4)) and abs(r.fps - 30) < 1e-9
    assert np.abs(r.world_positions() - m.world_positions()[::4]).max() < 1e-9 * m.diameter


def test_errors_are_value_errors_with_the_command_lines_message(tmp_path):
    assert issubclass(uvu.Error, ValueError)
    with pytest.raises(uvu.Error, match="nothing.bvh"):
        uvu.read(tmp_path / "nothing.bvh")
    os.mkfifo(tmp_path / "f.bvh")
    with pytest.raises(uvu.Error, match="FIFO"):
        uvu.read(tmp_path / "f.bvh")  # refused unread: opening a FIFO would block
    (tmp_path / "a.txt").write_text("x")
    with pytest.raises(uvu.Error, match="not a motion file"):
        uvu.read(tmp_path / "a.txt")
    with pytest.raises(uvu.Error, match="a BVH keeps its frames"):
        uvu.read(CMU, fps=30)
    with pytest.raises(uvu.Error, match="out of range"):
        uvu.read(REPO / "samples" / "blender_cmu_02_01.glb", fps=1e9)
    with pytest.raises(uvu.Error, match="no take"):
        uvu.read(CMU, take="Run")
    with pytest.raises(uvu.Error, match="source"):
        uvu.clean(uvu.read(CMU), source="zoo")
