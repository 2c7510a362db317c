//! Scene graphs (FBX, glTF) to a [`Motion`]: per-frame local transforms of every joint in,
//! BVH channels out.
//!
//! FBX and glTF animate translation, rotation and scale of any node; BVH has an offset and
//! position channels per joint, rotation channels, and no scale. The conversion goes
//! through world space so that every joint's world position is kept exactly:
//!
//! 1. world matrices `G_j = G_parent * M(L_j)` (the root's parent is [`Rig::base`]: the
//!    folded ancestors, the unit scale and the axis conversion);
//! 2. each `G_j` split into a position `p_j` and a rotation `Q_j` (its 3x3 part with the
//!    scale divided out);
//! 3. BVH locals `q_j = Q_parent^-1 Q_j` and `t_j = Q_parent^-1 (p_j - p_parent)`.
//!
//! Constant uniform scale is thereby baked into the children's offsets exactly (an
//! ancestor scaled by `s` makes every offset below it `s` times longer). Non-uniform or
//! animated scale cannot be carried by a BVH rotation: world positions still come out
//! exact, but bone lengths then vary over the clip (the translation pass rejects the clip
//! when they vary by more than its tolerance) and the rotation is the orthonormalized 3x3
//! part; either case adds a warning naming the joint.
//!
//! Joints whose `t_j` varies over the clip get `Xposition Yposition Zposition` channels
//! (CONTRACTS.md: a position channel replaces that component of the offset), so the
//! translation pass decides what to do with them; the root always has them. Rotations
//! are written as `Zrotation Xrotation Yrotation` on every joint.

use glam::{DMat3, DMat4, DQuat, DVec3};

use crate::motion::Motion;
use crate::rotation::{EulerOrder, quat_to_euler};
use crate::skeleton::{Channel, Skeleton};

/// A local transform, applied as `v' = T R S v`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trs {
    pub translation: DVec3,
    pub rotation: DQuat,
    pub scale: DVec3,
}

impl Trs {
    /// No translation, no rotation, unit scale.
    pub const IDENTITY: Trs = Trs {
        translation: DVec3::ZERO,
        rotation: DQuat::IDENTITY,
        scale: DVec3::ONE,
    };

    /// The 4x4 matrix `T R S`.
    #[must_use]
    pub fn matrix(&self) -> DMat4 {
        DMat4::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
    }
}

/// The joints of a scene skeleton: names, parents (parents precede children, joint 0 is
/// the root) and what lies above the root.
#[derive(Clone, Debug, PartialEq)]
pub struct Rig {
    pub names: Vec<String>,
    pub parents: Vec<Option<usize>>,
    /// The world transform of the root's parent (constant over the clip).
    pub base: DMat4,
}

/// The rotation and uniform scale of a 3x3 matrix: columns normalized (Gram-Schmidt) into
/// a rotation; the scale is the mean column length; `uniform` is false when the column
/// lengths differ, the columns are not orthogonal (1e-4 relative, float32 data) or the matrix mirrors
/// (negative determinant: the third column is then replaced by the cross product).
fn split_rotation(m: DMat3) -> (DQuat, f64, bool) {
    let (a, b, c) = (m.x_axis, m.y_axis, m.z_axis);
    let lengths = [a.length(), b.length(), c.length()];
    let scale = (lengths[0] + lengths[1] + lengths[2]) / 3.0;
    let x = a.normalize_or_zero();
    let y = (b - x * x.dot(b)).normalize_or_zero();
    let tol = 1e-4 * scale.max(f64::MIN_POSITIVE);
    let uniform = lengths.iter().all(|l| (l - scale).abs() <= tol)
        && a.dot(b).abs() <= tol * scale
        && a.dot(c).abs() <= tol * scale
        && b.dot(c).abs() <= tol * scale
        && m.determinant() > 0.0;
    let q = DQuat::from_mat3(&DMat3::from_cols(x, y, x.cross(y))).normalize();
    (q, scale, uniform)
}

/// The most frames a scene file is sampled to (over 9 hours at 30 fps).
pub const MAX_FRAMES: usize = 1_000_000;

/// The frames that sample `start..=stop` seconds at `fps`, refused over [`MAX_FRAMES`].
/// A key time within two float32 steps of a frame counts as on it: glTF stores times as
/// float32, so the last key of a clip written at exact frame times lands a hair early.
pub fn frame_count(start: f64, stop: f64, fps: f64) -> Result<usize, String> {
    let slack = 1e-6_f64.max((start.abs() + stop.abs()) * fps * 2.0 * f64::from(f32::EPSILON));
    let frames = ((stop - start) * fps + slack).floor() + 1.0;
    if !(frames.is_finite() && frames <= MAX_FRAMES as f64) {
        return Err(format!(
            "{:.3} s of animation at {fps} fps is {frames} frames, over the cap of {MAX_FRAMES}",
            stop - start
        ));
    }
    Ok(frames.max(1.0) as usize)
}

/// A motion from `local` transforms (`frames * joints`, frame-major) of `rig`'s joints,
/// and the warnings the conversion raised (non-uniform or animated scale).
#[must_use]
pub fn motion_from_trs(rig: &Rig, frame_time_s: f64, local: &[Trs]) -> (Motion, Vec<String>) {
    let m: Vec<DMat4> = local.iter().map(Trs::matrix).collect();
    motion_from_matrices(rig, frame_time_s, &m)
}

/// [`motion_from_trs`] for local transforms given as affine matrices (any 3x3 part).
#[must_use]
pub fn motion_from_matrices(
    rig: &Rig,
    frame_time_s: f64,
    local: &[DMat4],
) -> (Motion, Vec<String>) {
    let n = rig.names.len();
    let frames = local.len().checked_div(n).unwrap_or(0);
    let mut rotations = vec![DQuat::IDENTITY; frames * n];
    let mut translations = vec![DVec3::ZERO; frames * n];
    let mut non_uniform = vec![false; n];
    let mut scale0 = vec![0.0; n];
    let mut animated_scale = vec![false; n];
    let mut world = vec![DMat4::IDENTITY; n];
    let mut world_q = vec![DQuat::IDENTITY; n];
    let mut world_s = vec![1.0; n];
    for t in 0..frames {
        for j in 0..n {
            let parent = rig.parents[j].map_or(rig.base, |p| world[p]);
            world[j] = parent * local[t * n + j];
            let (q, s, uniform) = split_rotation(DMat3::from_mat4(world[j]));
            non_uniform[j] |= !uniform;
            // The joint's own scale: its world scale over its parent's.
            let own = s / rig.parents[j].map_or(1.0, |p| world_s[p]);
            if t == 0 {
                scale0[j] = own;
            } else if (own - scale0[j]).abs() > 1e-5 * scale0[j] {
                animated_scale[j] = true;
            }
            world_q[j] = q;
            world_s[j] = s;
            let p = world[j].w_axis.truncate();
            let i = t * n + j;
            match rig.parents[j] {
                None => {
                    rotations[i] = q;
                    translations[i] = p;
                }
                Some(par) => {
                    let qp = world_q[par].inverse();
                    rotations[i] = qp * q;
                    translations[i] = qp * (p - world[par].w_axis.truncate());
                }
            }
        }
    }
    let mut warnings = Vec::new();
    for j in 0..n {
        if non_uniform[j] {
            warnings.push(format!(
                "joint {}: non-uniform, sheared or mirrored scale; world positions are kept, \
                 its rotation is the orthonormalized part",
                rig.names[j]
            ));
        } else if animated_scale[j] {
            warnings.push(format!(
                "joint {}: animated scale; world positions are kept, bone lengths below it vary",
                rig.names[j]
            ));
        }
    }
    (
        to_motion(rig, frame_time_s, frames, &rotations, &translations),
        warnings,
    )
}

/// BVH channels for local rotations and translations: position channels where a joint's
/// translation varies (the root always), `ZXY` rotations everywhere.
fn to_motion(
    rig: &Rig,
    frame_time_s: f64,
    frames: usize,
    rotations: &[DQuat],
    translations: &[DVec3],
) -> Motion {
    let n = rig.names.len();
    let offsets: Vec<DVec3> = translations.iter().take(n).copied().collect();
    let moving: Vec<bool> = (0..n)
        .map(|j| {
            j == 0
                || (1..frames).any(|t| {
                    let d = translations[t * n + j] - offsets[j];
                    d.abs().max_element() > 1e-6 * (1.0 + offsets[j].length())
                })
        })
        .collect();
    let order = EulerOrder::ZXY;
    let rot = order.axes().map(Channel::rotation);
    let pos = [Channel::Xposition, Channel::Yposition, Channel::Zposition];
    let channels: Vec<Vec<Channel>> = moving
        .iter()
        .map(|&m| {
            let p = if m { &pos[..] } else { &[][..] };
            p.iter().chain(&rot).copied().collect()
        })
        .collect();
    let skeleton = Skeleton {
        names: rig.names.clone(),
        parents: rig.parents.clone(),
        offsets,
        channels,
        end_sites: Vec::new(),
    };
    let mut values = Vec::with_capacity(frames * skeleton.channel_count());
    for t in 0..frames {
        for j in 0..n {
            if moving[j] {
                values.extend(translations[t * n + j].to_array());
            }
            values.extend(quat_to_euler(rotations[t * n + j], order));
        }
    }
    Motion {
        skeleton,
        frame_time_s,
        frames,
        values,
    }
}

/// World matrices of every joint, `frames * joints`, straight from the scene graph (no
/// BVH in between): what tests compare a converted clip against.
#[must_use]
pub fn world_matrices(rig: &Rig, local: &[DMat4]) -> Vec<DMat4> {
    let n = rig.names.len();
    let mut out = Vec::with_capacity(local.len());
    for (t, frame) in local.chunks_exact(n.max(1)).enumerate() {
        for (j, l) in frame.iter().enumerate() {
            let parent = rig.parents[j].map_or(rig.base, |p| out[t * n + p]);
            out.push(parent * *l);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chain() -> Rig {
        Rig {
            names: ["root", "mid", "tip"].map(String::from).to_vec(),
            parents: vec![None, Some(0), Some(1)],
            base: DMat4::from_scale(DVec3::splat(0.5)),
        }
    }

    fn trs(t: [f64; 3], angle: f64, s: f64) -> Trs {
        Trs {
            translation: DVec3::from(t),
            rotation: DQuat::from_rotation_y(angle),
            scale: DVec3::splat(s),
        }
    }

    #[test]
    fn uniform_scale_is_baked_into_offsets_and_world_positions_are_exact() {
        let rig = chain();
        let local: Vec<Trs> = (0..3)
            .flat_map(|t| {
                let a = 0.3 * t as f64;
                [
                    trs([1.0, 2.0 + t as f64, 0.0], a, 2.0),
                    trs([0.0, 1.0, 0.0], -a, 3.0),
                    trs([0.0, 1.0, 1.0], 2.0 * a, 1.0),
                ]
            })
            .collect();
        let (m, warnings) = motion_from_trs(&rig, 1.0 / 30.0, &local);
        assert!(warnings.is_empty(), "{warnings:?}");
        // base 0.5 * root 2 = 1 above mid: its offset keeps length 1; mid's 3 makes tip's 3x.
        assert!((m.skeleton.offsets[1].length() - 1.0).abs() < 1e-12);
        assert!((m.skeleton.offsets[2].length() - 3.0 * 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(m.translating_joints(), Vec::<usize>::new());
        let world = world_matrices(&rig, &local.iter().map(Trs::matrix).collect::<Vec<_>>());
        for (p, g) in m.world().1.iter().zip(&world) {
            assert!(p.distance(g.w_axis.truncate()) < 1e-12);
        }
    }

    #[test]
    fn animated_translation_gets_position_channels_and_animated_scale_a_warning() {
        let rig = chain();
        let local: Vec<Trs> = (0..2)
            .flat_map(|t| {
                [
                    trs([0.0; 3], 0.0, 1.0),
                    trs([0.0, 1.0 + t as f64, 0.0], 0.0, 1.0 + t as f64),
                    trs([0.0, 1.0, 0.0], 0.0, 1.0),
                ]
            })
            .collect();
        let (m, warnings) = motion_from_trs(&rig, 1.0 / 30.0, &local);
        assert_eq!(m.translating_joints(), vec![1, 2]);
        assert_eq!(warnings.len(), 1);
        assert!(warnings[0].contains("joint mid: animated scale"));
        let world = world_matrices(&rig, &local.iter().map(Trs::matrix).collect::<Vec<_>>());
        for (p, g) in m.world().1.iter().zip(&world) {
            assert!(p.distance(g.w_axis.truncate()) < 1e-12);
        }
    }
}
