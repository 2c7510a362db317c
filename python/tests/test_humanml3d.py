"""uvu.humanml3d_features against HumanML3D's own published sample: new_joint_vecs/012314.npy
is what its motion_representation.ipynb computed; new_joints/012314.npy the positions those
features hold (already on HumanML3D's skeleton, floor and facing), so the features of the
positions are the published features again, up to float32.
"""

import numpy as np
import pytest
from conftest import CORPUS, need

import uvu

SAMPLE = CORPUS / "raw/humanml3d/EricGuo5513-HumanML3D/HumanML3D"
# The facing direction is smoothed by a Gaussian of radius 80 frames that reaches the clip's
# end: the published features came from one frame more than new_joints holds, so only frames
# whose window ends before the shorter clip's end are the same.
SAME_WINDOW = 88


@pytest.fixture(scope="module")
def sample():
    need(SAMPLE.is_dir(), f"no {SAMPLE}")
    return np.load(SAMPLE / "new_joints/012314.npy"), np.load(SAMPLE / "new_joint_vecs/012314.npy")


def test_features_of_the_published_joints_are_the_published_features(sample):
    joints, vecs = sample
    got = uvu.humanml3d_features(joints.astype(np.float64))
    assert got.shape == (len(joints) - 1, 263)
    err = np.abs(got[:SAME_WINDOW] - vecs[:SAME_WINDOW]).max()
    assert err < 2e-5, err
    # Foot contacts are 0 or 1 and agree on every frame.
    assert np.array_equal(got[:, -4:], vecs[: len(got), -4:])


def test_the_joints_the_features_hold_are_the_published_joints(sample):
    joints, _ = sample
    back = uvu.humanml3d_joints(uvu.humanml3d_features(joints.astype(np.float64)))
    assert back.shape == (len(joints) - 1, 22, 3)
    assert np.abs(back - joints[:-1]).max() < 2e-5


def test_wrong_shapes_are_errors():
    with pytest.raises(uvu.Error, match=r"\(frames, 22, 3\)"):
        uvu.humanml3d_features(np.zeros((10, 24, 3)))
    with pytest.raises(uvu.Error, match="at least 2 frames"):
        uvu.humanml3d_features(np.zeros((1, 22, 3)))
    with pytest.raises(uvu.Error, match=r"\(frames, 263\)"):
        uvu.humanml3d_joints(np.zeros((10, 262)))
