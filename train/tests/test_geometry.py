"""Rotations, FK and rest-pose randomization on small random skeletons (float64)."""

import numpy as np
import torch

from necro.geometry import (
    forward_kinematics,
    matrix_to_rot6d,
    randomize_rest_pose,
    rest_positions,
    rot6d_to_matrix,
)


def random_rotations(*shape, gen):
    q = torch.randn(*shape, 4, generator=gen, dtype=torch.float64)
    q = q / q.norm(dim=-1, keepdim=True)
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        [
            1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
            2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
            2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
        ],
        -1,
    ).reshape(*shape, 3, 3)  # fmt: skip


def random_motion(b=2, t=7, gen=None):
    """Two skeletons padded to one J: a 6-joint tree and a 4-joint chain (+2 padding)."""
    gen = gen or torch.Generator().manual_seed(0)
    parents = torch.tensor([[-1, 0, 1, 1, 0, 4], [-1, 0, 1, 2, -1, -1]])
    mask = parents >= 0
    mask[:, 0] = True
    offsets = torch.randn(b, 6, 3, generator=gen, dtype=torch.float64) * 0.2
    offsets[~mask] = 0
    theta = torch.zeros(b, t, 6, 9, dtype=torch.float64)
    theta[..., 3:9] = matrix_to_rot6d(random_rotations(b, t, 6, gen=gen))
    theta[:, 1:, 0, 0:3] = torch.randn(b, t - 1, 3, generator=gen, dtype=torch.float64) * 0.05
    return theta, parents, offsets, mask


def test_rot6d_round_trip_and_gram_schmidt():
    gen = torch.Generator().manual_seed(1)
    r = random_rotations(50, gen=gen)
    np.testing.assert_allclose(rot6d_to_matrix(matrix_to_rot6d(r)), r, atol=1e-12)
    # Gram-Schmidt makes a rotation of any (non-degenerate) 6D input.
    m = rot6d_to_matrix(torch.randn(50, 6, generator=gen, dtype=torch.float64))
    eye = torch.eye(3, dtype=torch.float64).expand(50, 3, 3)
    np.testing.assert_allclose(m.transpose(1, 2) @ m, eye, atol=1e-12)
    np.testing.assert_allclose(torch.linalg.det(m), np.ones(50), atol=1e-12)
    # Convention: rot6D = [R00, R10, R20, R01, R11, R21] (first column, then second).
    assert matrix_to_rot6d(r)[0, 1] == r[0, 1, 0]


def test_fk_of_identity_is_the_rest_pose():
    theta, parents, offsets, _ = random_motion()
    theta[..., 3:9] = torch.tensor([1.0, 0, 0, 0, 1, 0], dtype=torch.float64)
    theta[..., 0:3] = 0
    pos, _ = forward_kinematics(theta, parents, offsets)
    rest = rest_positions(parents, offsets)
    np.testing.assert_allclose(pos[:, 3], rest, atol=1e-12)
    # Joint 3 of skeleton 0 hangs from joint 1: offsets 1 + 3.
    np.testing.assert_allclose(rest[0, 3], offsets[0, 1] + offsets[0, 3], atol=1e-12)


def test_fk_root_trajectory_integrates_displacements():
    theta, parents, offsets, _ = random_motion()
    pos, _ = forward_kinematics(theta, parents, offsets)
    np.testing.assert_allclose(pos[:, 0, 0], np.zeros((2, 3)), atol=1e-12)
    np.testing.assert_allclose(pos[:, -1, 0], theta[:, :, 0, 0:3].sum(1), atol=1e-12)


def test_rest_pose_randomization_keeps_fk():
    theta, parents, offsets, mask = random_motion()
    t0 = torch.tensor([3, 5])
    new_theta, new_off = randomize_rest_pose(theta, parents, offsets, t0)
    before, _ = forward_kinematics(theta, parents, offsets)
    after, _ = forward_kinematics(new_theta, parents, new_off)
    np.testing.assert_allclose(
        after[mask.unsqueeze(1).expand(-1, 7, -1)],
        before[mask.unsqueeze(1).expand(-1, 7, -1)],
        atol=1e-10,
    )
    # The rest pose did change, bone lengths did not, and at t0 every joint has the identity
    # rotation (the new rest pose is the pose at t0, in world axes).
    assert (new_off - offsets).abs().max() > 1e-3
    np.testing.assert_allclose(new_off.norm(dim=-1), offsets.norm(dim=-1), atol=1e-12)
    _, world = forward_kinematics(new_theta, parents, new_off)
    for b in range(2):
        for j in np.nonzero(mask[b].numpy())[0]:
            np.testing.assert_allclose(world[b, t0[b], j], torch.eye(3).double(), atol=1e-10)
    # Root displacements are untouched.
    np.testing.assert_array_equal(new_theta[..., 0, 0:3], theta[..., 0, 0:3])
