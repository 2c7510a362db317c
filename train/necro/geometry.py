"""Batched rotation and kinematics on padded skeletons (torch).

Conventions (CONTRACTS.md "BVH semantics"): column vectors, v' = R v; rot6D =
[R00, R10, R20, R01, R11, R21], the first column of R then the second (Zhou et al. 2019);
parents precede their children, the root's parent is -1. Padded joints (mask False) carry
parent -1 and an identity rotation, so they never feed a real joint.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F


def rot6d_to_matrix(r6: torch.Tensor) -> torch.Tensor:
    """rot6D (..., 6) -> rotation matrices (..., 3, 3) by Gram-Schmidt (Zhou et al., sec. 4)."""
    a1, a2 = r6[..., 0:3], r6[..., 3:6]
    b1 = F.normalize(a1, dim=-1, eps=1e-8)
    b2 = F.normalize(a2 - (b1 * a2).sum(-1, keepdim=True) * b1, dim=-1, eps=1e-8)
    b3 = torch.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)  # columns b1, b2, b3


def matrix_to_rot6d(m: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) -> rot6D (..., 6): first column, then second."""
    return torch.cat([m[..., :, 0], m[..., :, 1]], dim=-1)


def root_trajectory(theta: torch.Tensor) -> torch.Tensor:
    """Root positions (B, T, 3) from Theta (B, T, J, 9): the displacements integrated from 0.

    Theta's root row holds [dx, dy, dz] from the previous frame (frame 0: zero), so the
    trajectory is their running sum; the start position is added by whoever knows it.
    """
    return torch.cumsum(theta[:, :, 0, 0:3], dim=1)


def tree_depth(parents: torch.Tensor) -> int:
    """The largest number of bones between a joint and its root, over a batch (B, J)."""
    p = parents.detach().cpu().numpy()
    depth = np.zeros(p.shape, dtype=np.int64)
    for j in range(1, p.shape[1]):
        par = p[:, j]
        depth[:, j] = np.where(par >= 0, depth[np.arange(len(p)), np.maximum(par, 0)] + 1, 0)
    return int(depth.max()) if depth.size else 0


def _gather_joints(x: torch.Tensor, parents: torch.Tensor) -> torch.Tensor:
    """x (B, T, J, ...) -> x at each joint's parent (the root's own row for parent -1)."""
    idx = parents.clamp(min=0)
    b = torch.arange(x.shape[0], device=x.device).unsqueeze(1)
    return x.transpose(1, 2)[b, idx].transpose(1, 2)


def forward_kinematics(
    theta: torch.Tensor, parents: torch.Tensor, offsets: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """World positions (B, T, J, 3) and world rotations (B, T, J, 3, 3) from Theta.

    theta (B, T, J, 9); parents (B, J) int64, root -1; offsets (B, J, 3). The root's world
    rotation is its rot6D (Theta stores the global root orientation), its position the
    integrated trajectory; joint j sits at p_parent + G_parent @ offset_j with
    G_j = G_parent @ L_j. Evaluated level by level: after k sweeps every joint at depth
    <= k is final, so depth-many batched sweeps give the exact result. A padded joint
    (parent -1 past index 0) stays at the root with its own rotation.
    """
    local = rot6d_to_matrix(theta[..., 3:9])  # (B, T, J, 3, 3)
    root_pos = root_trajectory(theta).unsqueeze(2)  # (B, T, 1, 3)
    is_root = (parents < 0).view(parents.shape[0], 1, -1)  # (B, 1, J)
    off = offsets.unsqueeze(1).unsqueeze(-1)  # (B, 1, J, 3, 1)
    world = local
    pos = root_pos.expand(-1, -1, theta.shape[2], -1)
    for _ in range(tree_depth(parents)):
        par_r = _gather_joints(world, parents)
        par_p = _gather_joints(pos, parents)
        world = torch.where(is_root.unsqueeze(-1).unsqueeze(-1), local, par_r @ local)
        pos = torch.where(is_root.unsqueeze(-1), root_pos, par_p + (par_r @ off).squeeze(-1))
    return pos, world


def rest_positions(parents: torch.Tensor, offsets: torch.Tensor) -> torch.Tensor:
    """Rest-pose joint positions (B, J, 3): offsets summed down the chain, the root at 0."""
    is_root = (parents < 0).unsqueeze(-1)
    b = torch.arange(parents.shape[0], device=parents.device).unsqueeze(1)
    pos = torch.zeros_like(offsets)
    for _ in range(tree_depth(parents)):
        pos = torch.where(is_root, torch.zeros_like(pos), pos[b, parents.clamp(min=0)] + offsets)
    return pos


def randomize_rest_pose(
    theta: torch.Tensor, parents: torch.Tensor, offsets: torch.Tensor, t0: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Rest-pose randomization (paper appendix, eqs 1-4): frame t0 becomes the rest pose.

    theta (B, T, J, 9), parents (B, J), offsets (B, J, 3), t0 (B,) int64 -> (theta', offsets')
    with FK(theta', offsets') == FK(theta, offsets) at every frame.

    The one definition of src/augment/rest_pose.rs (`uvu augment --rest-pose`): with G_j(t)
    the global rotation of joint j and p_j(t) its position (eqs. 1-2),
      offsets'_j = p_j(t0) - p_parent(t0) = G_parent(t0) offset_j                (eq. 3)
      L'_j(t)    = G_parent(t0) L_j(t) G_j(t0)^-1   (G_parent = I for the root)  (eq. 4)
    so G'_j(t) = G_j(t) G_j(t0)^-1: at t0 every joint, the root too, has the identity
    rotation (the pose at t0, in world axes, is the new rest pose), and
    p_j = p_parent + G'_parent offsets'_j = p_parent + G_parent offset_j (FK unchanged).
    Root displacements are untouched; padded joints (parent -1 past index 0) keep theirs.
    """
    bsz, joints = theta.shape[0], theta.shape[2]
    batch = torch.arange(bsz, device=theta.device)
    _, world = forward_kinematics(theta, parents, offsets)  # (B, T, J, 3, 3)
    g0 = world[batch, t0]  # (B, J, 3, 3)
    g0_par = g0[batch.unsqueeze(1), parents.clamp(min=0)]  # (B, J, 3, 3)
    eye = torch.eye(3, dtype=theta.dtype, device=theta.device).expand_as(g0)
    is_root = (parents < 0).view(bsz, -1, 1, 1)
    index = torch.arange(joints, device=theta.device).view(1, -1, 1, 1)
    g0_par = torch.where(is_root, eye, g0_par)
    g0 = torch.where(is_root & (index > 0), eye, g0)  # padding keeps its frame
    new_off = (g0_par @ offsets.unsqueeze(-1)).squeeze(-1)
    local = rot6d_to_matrix(theta[..., 3:9])  # (B, T, J, 3, 3)
    new_local = g0_par.unsqueeze(1) @ local @ g0.transpose(-1, -2).unsqueeze(1)
    out = theta.clone()
    out[..., 3:9] = matrix_to_rot6d(new_local)
    return out, new_off
