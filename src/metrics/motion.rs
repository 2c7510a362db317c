//! Reconstruction metrics between a ground-truth and a predicted Theta on one skeleton:
//! MPJPE, MPJPE-NT and GeoDist (DESIGN.md "Metrics").

use glam::{DQuat, DVec3};

use crate::features::{Theta, rotations_from_theta};
use crate::kinematics::forward_kinematics;
use crate::rotation::geodesic_deg;

/// Errors of one clip: means over its frames and joints.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotionErrors {
    /// Mean joint position error, the prediction's root trajectory integrated from its
    /// displacements starting where the truth starts (skeleton units: diameter units in
    /// shards).
    pub mpjpe: f64,
    /// The same with the root translation removed from both (root orientation kept).
    pub mpjpe_nt: f64,
    /// Mean geodesic angle between the rotations (root: global orientation; others: local),
    /// in degrees.
    pub geodist_deg: f64,
    /// Frames x joints the means are over.
    pub count: usize,
}

/// Joint positions (`frames * joints`) of a Theta on a skeleton, the root starting at
/// `start`, or kept at the origin when `translate` is false.
#[must_use]
pub fn positions(
    parents: &[Option<usize>],
    offsets: &[DVec3],
    theta: &Theta,
    start: DVec3,
    translate: bool,
) -> Vec<DVec3> {
    let theta = Theta {
        start_position: start,
        ..theta.clone()
    };
    let (rotations, roots) = rotations_from_theta(&theta);
    let n = parents.len();
    let translations: Vec<DVec3> = roots
        .iter()
        .flat_map(|&r| {
            let r = if translate { r } else { DVec3::ZERO };
            std::iter::once(r).chain(offsets[1..n].iter().copied())
        })
        .collect();
    forward_kinematics(parents, &rotations, &translations).1
}

/// MPJPE, MPJPE-NT and GeoDist of `pred` against `truth` (same skeleton, same frames).
#[must_use]
pub fn motion_errors(
    parents: &[Option<usize>],
    offsets: &[DVec3],
    truth: &Theta,
    pred: &Theta,
) -> MotionErrors {
    assert_eq!((truth.frames, truth.joints), (pred.frames, pred.joints));
    let count = truth.frames * truth.joints;
    if count == 0 {
        return MotionErrors::default();
    }
    let start = truth.start_position;
    let mean_distance = |translate: bool| {
        let a = positions(parents, offsets, truth, start, translate);
        let b = positions(parents, offsets, pred, start, translate);
        a.iter().zip(&b).map(|(x, y)| x.distance(*y)).sum::<f64>() / count as f64
    };
    let rotations = |t: &Theta| -> Vec<DQuat> { rotations_from_theta(t).0 };
    let geodist = rotations(truth)
        .iter()
        .zip(rotations(pred))
        .map(|(a, b)| geodesic_deg(*a, b))
        .sum::<f64>()
        / count as f64;
    MotionErrors {
        mpjpe: mean_distance(true),
        mpjpe_nt: mean_distance(false),
        geodist_deg: geodist,
        count,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::theta_from_rotations;

    /// A 2-joint chain (root + a bone of length 1 along y), `frames` frames.
    fn chain(rotations: &[DQuat], roots: &[DVec3]) -> Theta {
        theta_from_rotations(2, rotations, roots)
    }

    #[test]
    fn hand_computed_errors() {
        let parents = [None, Some(0)];
        let offsets = [DVec3::ZERO, DVec3::Y];
        let id = DQuat::IDENTITY;
        let quarter = DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2);
        let truth = chain(&[id, id, id, id], &[DVec3::ZERO, DVec3::X]);
        // Frame 1 of the prediction: the root one unit further along x and turned 90
        // degrees about z, which swings the child.
        let pred = chain(&[id, id, quarter, id], &[DVec3::ZERO, 2.0 * DVec3::X]);
        let e = motion_errors(&parents, &offsets, &truth, &pred);
        // Frame 0: no error. Frame 1: root off by 1; child truth (1, 1, 0), predicted
        // (2, 0, 0) + R_z(90) (0, 1, 0) = (1, 0, 0): off by 1. Mean over 4 = 0.5.
        assert!((e.mpjpe - 0.5).abs() < 1e-6, "{}", e.mpjpe);
        // Without translation only the child differs: |(0,1) - (-1,0)| = sqrt 2, over 4.
        assert!(
            (e.mpjpe_nt - 2f64.sqrt() / 4.0).abs() < 1e-6,
            "{}",
            e.mpjpe_nt
        );
        // One rotation of four off by 90 degrees.
        assert!((e.geodist_deg - 22.5).abs() < 1e-4, "{}", e.geodist_deg);
        assert_eq!(e.count, 4);
        let same = motion_errors(&parents, &offsets, &truth, &truth);
        assert!(same.mpjpe < 1e-12 && same.mpjpe_nt < 1e-12 && same.geodist_deg < 1e-4);
    }

    #[test]
    fn the_prediction_starts_where_the_truth_starts() {
        let parents = [None, Some(0)];
        let offsets = [DVec3::ZERO, DVec3::Y];
        let id = DQuat::IDENTITY;
        let truth = chain(&[id, id], &[DVec3::ONE]);
        let pred = chain(&[id, id], &[DVec3::new(5.0, 5.0, 5.0)]);
        assert!(motion_errors(&parents, &offsets, &truth, &pred).mpjpe < 1e-12);
    }
}
