//! Forward kinematics and global <-> local rotations, batched over frames.
//!
//! All arrays are frame-major: element `t * J + j` is joint `j` at frame `t`. Parents
//! precede their children (joint 0 is the root), so one pass in joint order suffices.

use glam::{DQuat, DVec3};

/// World rotations and positions of every joint at every frame from local rotations and
/// local translations (both `T * J`, frame-major). `parents[j]` is `None` for the root.
#[must_use]
pub fn forward_kinematics(
    parents: &[Option<usize>],
    local_rotations: &[DQuat],
    local_translations: &[DVec3],
) -> (Vec<DQuat>, Vec<DVec3>) {
    let mut rotations = vec![DQuat::IDENTITY; local_rotations.len()];
    let mut positions = vec![DVec3::ZERO; local_rotations.len()];
    forward_kinematics_into(
        parents,
        local_rotations,
        local_translations,
        &mut rotations,
        &mut positions,
    );
    (rotations, positions)
}

/// [`forward_kinematics`] into caller-provided buffers of the same length as the inputs.
///
/// # Panics
/// When the slices differ in length or are not a whole number of frames.
pub fn forward_kinematics_into(
    parents: &[Option<usize>],
    local_rotations: &[DQuat],
    local_translations: &[DVec3],
    rotations: &mut [DQuat],
    positions: &mut [DVec3],
) {
    let j = parents.len();
    let n = local_rotations.len();
    assert!(
        j > 0 && n.is_multiple_of(j),
        "frames must hold {j} joints each"
    );
    assert!(local_translations.len() == n && rotations.len() == n && positions.len() == n);
    for (((lr, lt), gr), gp) in local_rotations
        .chunks_exact(j)
        .zip(local_translations.chunks_exact(j))
        .zip(rotations.chunks_exact_mut(j))
        .zip(positions.chunks_exact_mut(j))
    {
        for (k, parent) in parents.iter().enumerate() {
            match *parent {
                None => {
                    gr[k] = lr[k];
                    gp[k] = lt[k];
                }
                Some(p) => {
                    gr[k] = gr[p] * lr[k];
                    gp[k] = gp[p] + gr[p] * lt[k];
                }
            }
        }
    }
}

/// Global rotations from local ones (`T * J`, frame-major).
#[must_use]
pub fn local_to_global(parents: &[Option<usize>], local: &[DQuat]) -> Vec<DQuat> {
    let mut global = local.to_vec();
    for frame in global.chunks_exact_mut(parents.len()) {
        for (k, parent) in parents.iter().enumerate() {
            if let Some(p) = *parent {
                frame[k] = frame[p] * frame[k];
            }
        }
    }
    global
}

/// Local rotations from global ones (`T * J`, frame-major): `local = parent^-1 * global`.
#[must_use]
pub fn global_to_local(parents: &[Option<usize>], global: &[DQuat]) -> Vec<DQuat> {
    let mut local = global.to_vec();
    for (out, frame) in local
        .chunks_exact_mut(parents.len())
        .zip(global.chunks_exact(parents.len()))
    {
        for (k, parent) in parents.iter().enumerate() {
            if let Some(p) = *parent {
                out[k] = frame[p].inverse() * frame[k];
            }
        }
    }
    local
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bent_arm() {
        // root at (1, 0, 0); elbow 2 along x; hand 1 along x; elbow turned 90 deg about z.
        let parents = [None, Some(0), Some(1)];
        let rot = [
            DQuat::IDENTITY,
            DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2),
            DQuat::IDENTITY,
        ];
        let trans = [DVec3::X, DVec3::new(2.0, 0.0, 0.0), DVec3::X];
        let (_, pos) = forward_kinematics(&parents, &rot, &trans);
        assert!(pos[1].distance(DVec3::new(3.0, 0.0, 0.0)) < 1e-12);
        assert!(pos[2].distance(DVec3::new(3.0, 1.0, 0.0)) < 1e-12);
    }

    #[test]
    fn global_local_round_trip() {
        let parents = [None, Some(0), Some(1), Some(0)];
        let local: Vec<DQuat> = (0..8)
            .map(|i| DQuat::from_euler(glam::EulerRot::ZXY, i as f64, 0.3 * i as f64, -0.2))
            .collect();
        let back = global_to_local(&parents, &local_to_global(&parents, &local));
        for (a, b) in local.iter().zip(&back) {
            assert!(a.dot(*b).abs() > 1.0 - 1e-12);
        }
    }
}
