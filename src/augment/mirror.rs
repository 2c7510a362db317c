//! Mirroring across the body's sagittal plane, by canonical left/right names.
//!
//! Joint `j` takes the motion of its counterpart `s(j)` (the joint whose canonical name has
//! `Left` and `Right` swapped; itself when it has none), reflected by `M`, the reflection
//! of the lateral axis: `p'_j(t) = M p_s(j)(t)`. With `s` an automorphism of the tree
//! (`parent(s(j)) = s(parent(j))`), this holds exactly when every local rotation becomes
//! `M L_s(j) M` (a proper rotation) and every offset and translation `M t_s(j)`. The
//! lateral axis is the world axis along which paired joints differ most in the rest pose.
//! Mirroring twice is the identity.

use std::collections::HashMap;

use glam::{DQuat, DVec3};

use crate::clean::Clip;
use crate::kinematics;
use crate::skeleton::EndSite;

/// A mirrored clip and the world axis it reflected (0 = x, 1 = y, 2 = z).
#[derive(Clone, Debug)]
pub struct Mirrored {
    pub clip: Clip,
    pub axis: usize,
    /// Each joint's counterpart.
    pub counterparts: Vec<usize>,
}

/// The name with its first `Left` turned into `Right` or the other way round.
#[must_use]
pub fn opposite_name(name: &str) -> Option<String> {
    let left = name.find("Left");
    let right = name.find("Right");
    match (left, right) {
        (Some(l), r) if r.is_none_or(|r| l < r) => Some(name.replacen("Left", "Right", 1)),
        (_, Some(_)) => Some(name.replacen("Right", "Left", 1)),
        _ => None,
    }
}

/// Each joint's counterpart by canonical name, checked to be a mirror symmetry of the tree.
pub fn counterparts(clip: &Clip) -> Result<Vec<usize>, String> {
    let index: HashMap<&str, usize> = clip
        .canonical
        .iter()
        .enumerate()
        .map(|(j, name)| (name.as_str(), j))
        .collect();
    let s: Vec<usize> = clip
        .canonical
        .iter()
        .enumerate()
        .map(|(j, name)| {
            opposite_name(name)
                .and_then(|o| index.get(o.as_str()).copied())
                .unwrap_or(j)
        })
        .collect();
    if s.iter().enumerate().all(|(j, &k)| j == k) {
        return Err("no left/right pairs among the canonical joint names".into());
    }
    for j in 0..s.len() {
        let mirrored_parent = clip.parents[j].map(|p| s[p]);
        if s[s[j]] != j || clip.parents[s[j]] != mirrored_parent {
            return Err(format!(
                "the hierarchy is not left/right symmetric at {:?} and {:?}",
                clip.canonical[j], clip.canonical[s[j]]
            ));
        }
    }
    Ok(s)
}

/// Reflects a vector along `axis`.
fn reflect(v: DVec3, axis: usize) -> DVec3 {
    let mut a = v.to_array();
    a[axis] = -a[axis];
    DVec3::from_array(a)
}

/// `M R M` for the reflection `M` of `axis`: the axial part changes sign off the axis.
fn reflect_rotation(q: DQuat, axis: usize) -> DQuat {
    let v = -reflect(DVec3::new(q.x, q.y, q.z), axis);
    DQuat::from_xyzw(v.x, v.y, v.z, q.w)
}

/// The world axis along which paired joints differ most in the rest pose.
fn lateral_axis(clip: &Clip, s: &[usize]) -> Result<usize, String> {
    let n = clip.joints();
    let rest =
        kinematics::forward_kinematics(&clip.parents, &vec![DQuat::IDENTITY; n], &clip.offsets).1;
    let spread = (0..n).fold(DVec3::ZERO, |acc, j| acc + (rest[j] - rest[s[j]]).abs());
    let axis = spread.max_position();
    if spread[axis] <= 1e-9 * clip.diameter().max(1e-300) {
        return Err("left and right joints coincide in the rest pose".into());
    }
    Ok(axis)
}

/// The clip mirrored across its sagittal plane (see the module doc); an error says why a
/// clip cannot be mirrored.
pub fn mirror(clip: &Clip) -> Result<Mirrored, String> {
    let s = counterparts(clip)?;
    let axis = lateral_axis(clip, &s)?;
    let n = clip.joints();
    let mut out = clip.clone();
    out.offsets = s.iter().map(|&k| reflect(clip.offsets[k], axis)).collect();
    out.moving = s.iter().map(|&k| clip.moving[k]).collect();
    out.end_sites = clip
        .end_sites
        .iter()
        .map(|e| EndSite {
            parent: s[e.parent],
            offset: reflect(e.offset, axis),
        })
        .collect();
    out.end_sites.sort_by_key(|e| e.parent);
    for t in 0..clip.frames {
        for (j, &k) in s.iter().enumerate() {
            let (to, from) = (t * n + j, t * n + k);
            out.rotations[to] = reflect_rotation(clip.rotations[from], axis);
            out.translations[to] = reflect(clip.translations[from], axis);
        }
    }
    Ok(Mirrored {
        clip: out,
        axis,
        counterparts: s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::augment::tests::legs_clip;

    #[test]
    fn names_swap_sides() {
        assert_eq!(opposite_name("LeftThigh").as_deref(), Some("RightThigh"));
        assert_eq!(
            opposite_name("RightHandEnd").as_deref(),
            Some("LeftHandEnd")
        );
        assert_eq!(
            opposite_name("Dog_LeftArmor001").as_deref(),
            Some("Dog_RightArmor001")
        );
        assert_eq!(opposite_name("Spine"), None);
    }

    #[test]
    fn reflected_rotations_reflect_the_vectors_they_turn() {
        let q = DQuat::from_euler(glam::EulerRot::ZXY, 0.3, -1.1, 0.7);
        let v = DVec3::new(0.2, -0.5, 0.9);
        for axis in 0..3 {
            let want = reflect(q * reflect(v, axis), axis);
            assert!((reflect_rotation(q, axis) * v).distance(want) < 1e-12);
        }
    }

    #[test]
    fn mirroring_reflects_the_world_and_twice_is_the_identity() {
        let clip = legs_clip();
        let n = clip.joints();
        let m = mirror(&clip).unwrap();
        assert_eq!(m.axis, 0);
        assert_eq!(m.counterparts, [0, 1, 4, 5, 2, 3]);
        let (before, after) = (clip.world_positions(), m.clip.world_positions());
        for t in 0..clip.frames {
            for j in 0..n {
                let want = reflect(before[t * n + m.counterparts[j]], 0);
                assert!(after[t * n + j].distance(want) < 1e-12);
            }
        }
        let twice = mirror(&m.clip).unwrap().clip;
        for (a, b) in twice.world_positions().iter().zip(&before) {
            assert!(a.distance(*b) < 1e-12);
        }
        for (a, b) in twice.rotations.iter().zip(&clip.rotations) {
            assert!(crate::rotation::geodesic_deg(*a, *b) < 1e-9);
        }
        assert_eq!(twice.end_sites, clip.end_sites);
    }

    #[test]
    fn asymmetric_or_sideless_skeletons_are_refused() {
        let mut clip = legs_clip();
        clip.canonical[2] = "Tail".into();
        assert!(
            mirror(&clip)
                .unwrap_err()
                .contains("not left/right symmetric")
        );
        clip.canonical[4] = "Tail2".into();
        clip.canonical[3] = "A".into();
        clip.canonical[5] = "B".into();
        assert!(mirror(&clip).unwrap_err().contains("no left/right pairs"));
    }
}
