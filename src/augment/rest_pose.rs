//! Rest-pose randomization (paper section 3.4 and appendix, eqs. 1-4).
//!
//! The pose at frame `t0` becomes the rest pose. With `G_j(t)` the global rotation of joint
//! `j` and `p_j(t)` its position (eqs. 1-2, forward kinematics) and `p` its parent:
//! - eq. 3, the new offsets are the bones at `t0` in world axes:
//!   `o'_j = G_p(t0) o_j = p_j(t0) - p_p(t0)` (the root's offset stays);
//! - eq. 4, the new local rotations are `L'_j(t) = G_p(t0) L_j(t) G_j(t0)^-1`
//!   (`G_p = I` for the root), so `G'_j(t) = G_j(t) G_j(t0)^-1`.
//!
//! Then `p'_j(t) = p'_p(t) + G'_p(t) o'_j = p_p(t) + G_p(t) o_j = p_j(t)` at every frame:
//! the motion is the same in world space, its rest pose is the pose at `t0`, and its local
//! rotations (hence Theta) differ. Bone lengths, and so the diameter, are unchanged.

use glam::DQuat;

use crate::clean::Clip;
use crate::kinematics;

/// The clip with the pose at frame `t0` as its rest pose (`t0 < clip.frames`).
#[must_use]
pub fn rest_pose(clip: &Clip, t0: usize) -> Clip {
    let n = clip.joints();
    let global0 = kinematics::local_to_global(&clip.parents, &clip.rotations[t0 * n..(t0 + 1) * n]);
    let parent0: Vec<DQuat> = clip
        .parents
        .iter()
        .map(|p| p.map_or(DQuat::IDENTITY, |p| global0[p]))
        .collect();
    let mut out = clip.clone();
    for (j, offset) in out.offsets.iter_mut().enumerate().skip(1) {
        *offset = parent0[j] * *offset;
    }
    for e in &mut out.end_sites {
        e.offset = global0[e.parent] * e.offset;
    }
    for t in 0..clip.frames {
        for j in 0..n {
            let i = t * n + j;
            out.rotations[i] = (parent0[j] * clip.rotations[i] * global0[j].inverse()).normalize();
            if j > 0 {
                out.translations[i] = parent0[j] * clip.translations[i];
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clean::clip::tests::moving_clip;

    #[test]
    fn the_world_stays_and_the_rest_pose_is_frame_t0() {
        let clip = moving_clip();
        let n = clip.joints();
        for t0 in 0..clip.frames {
            let out = rest_pose(&clip, t0);
            for (a, b) in out.world_positions().iter().zip(clip.world_positions()) {
                assert!(a.distance(b) < 1e-12);
            }
            // The rest pose (identity rotations) puts every joint where frame t0 had it,
            // relative to the root.
            let rest = kinematics::forward_kinematics(
                &out.parents,
                &vec![DQuat::IDENTITY; n],
                &out.offsets,
            )
            .1;
            let world = clip.world_positions();
            for j in 1..n {
                let want = world[t0 * n + j] - world[t0 * n];
                assert!(
                    (rest[j] - rest[0]).distance(want) < 1e-12,
                    "t0 {t0} joint {j}"
                );
            }
            for j in 0..n {
                assert!(
                    crate::rotation::geodesic_deg(out.rotations[t0 * n + j], DQuat::IDENTITY)
                        < 1e-9
                );
            }
        }
    }
}
