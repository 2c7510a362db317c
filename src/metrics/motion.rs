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
    /// MPJPE over [`WINDOW`]-frame windows (frames 0-63, 64-127, ...; the last may be
    /// shorter), the prediction's root restarting where the truth's is at each window's
    /// first frame: the error without the drift of integrating a whole clip.
    pub mpjpe_w64: f64,
    /// Mean acceleration error: the length of the difference between the two joint
    /// positions' second differences (`p[t+1] - 2 p[t] + p[t-1]`, skeleton units per
    /// frame squared) over the inner frames: how much more (or less) the prediction
    /// shakes than the truth. 0 for clips of fewer than 3 frames.
    pub accel_error: f64,
    /// Frames x joints the means are over.
    pub count: usize,
}

/// The window of [`MotionErrors::mpjpe_w64`], in frames.
pub const WINDOW: usize = 64;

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
    let mean = |a: &[DVec3], b: &[DVec3]| {
        a.iter().zip(b).map(|(x, y)| x.distance(*y)).sum::<f64>() / count as f64
    };
    let at = |theta: &Theta, translate: bool| positions(parents, offsets, theta, start, translate);
    let truth_at = at(truth, true);
    let j = truth.joints;
    let mut windowed = Vec::with_capacity(count);
    for t0 in (0..truth.frames).step_by(WINDOW) {
        let t1 = (t0 + WINDOW).min(truth.frames);
        let window = Theta {
            frames: t1 - t0,
            joints: j,
            values: pred.values[t0 * j * 9..t1 * j * 9].to_vec(),
            start_position: truth_at[t0 * j],
        };
        windowed.extend(positions(
            parents,
            offsets,
            &window,
            window.start_position,
            true,
        ));
    }
    let rotations = |t: &Theta| -> Vec<DQuat> { rotations_from_theta(t).0 };
    let geodist = rotations(truth)
        .iter()
        .zip(rotations(pred))
        .map(|(a, b)| geodesic_deg(*a, b))
        .sum::<f64>()
        / count as f64;
    let pred_at = at(pred, true);
    MotionErrors {
        mpjpe: mean(&truth_at, &pred_at),
        mpjpe_nt: mean(&at(truth, false), &at(pred, false)),
        geodist_deg: geodist,
        mpjpe_w64: mean(&truth_at, &windowed),
        accel_error: accel_error(&truth_at, &pred_at, j),
        count,
    }
}

/// [`MotionErrors::accel_error`] of positions laid out frame by frame, `joints` a frame.
pub fn accel_error(truth: &[DVec3], pred: &[DVec3], joints: usize) -> f64 {
    let second = |p: &[DVec3], k: usize| p[k + 2 * joints] - 2.0 * p[k + joints] + p[k];
    let inner = truth.len().saturating_sub(2 * joints);
    if inner == 0 {
        return 0.0;
    }
    (0..inner)
        .map(|k| (second(pred, k) - second(truth, k)).length())
        .sum::<f64>()
        / inner as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::theta_from_rotations;

    #[test]
    fn windows_restart_the_root_where_the_truth_is() {
        // The truth stands still; the prediction drifts 1 unit per frame along x, so its
        // error grows with the frame's distance from where its root last restarted.
        let frames = 2 * WINDOW;
        let id = DQuat::IDENTITY;
        let truth = chain(&vec![id; 2 * frames], &vec![DVec3::ZERO; frames]);
        let drift: Vec<DVec3> = (0..frames).map(|t| t as f64 * DVec3::X).collect();
        let pred = chain(&vec![id; 2 * frames], &drift);
        let e = motion_errors(&[None, Some(0)], &[DVec3::ZERO, DVec3::Y], &truth, &pred);
        let n = frames as f64;
        assert!((e.mpjpe - (n - 1.0) / 2.0).abs() < 1e-9, "{}", e.mpjpe);
        let w = WINDOW as f64;
        assert!(
            (e.mpjpe_w64 - (w - 1.0) / 2.0).abs() < 1e-9,
            "{}",
            e.mpjpe_w64
        );
    }

    #[test]
    fn the_acceleration_error_counts_shaking_not_drift() {
        let frames = 10;
        let id = DQuat::IDENTITY;
        let (parents, offsets) = ([None, Some(0)], [DVec3::ZERO, DVec3::Y]);
        let truth = chain(&vec![id; 2 * frames], &vec![DVec3::ZERO; frames]);
        let drift: Vec<DVec3> = (0..frames).map(|t| t as f64 * DVec3::X).collect();
        let drifting = chain(&vec![id; 2 * frames], &drift);
        let e = motion_errors(&parents, &offsets, &truth, &drifting);
        assert!(e.mpjpe > 4.0 && e.accel_error < 1e-9, "{e:?}");
        // Both joints a tenth to one side, then to the other: second differences of 0.4.
        let side: Vec<DVec3> = (0..frames)
            .map(|t| if t % 2 == 0 { 0.1 } else { -0.1 } * DVec3::X)
            .collect();
        let shaking = chain(&vec![id; 2 * frames], &side);
        let e = motion_errors(&parents, &offsets, &truth, &shaking);
        assert!((e.accel_error - 0.4).abs() < 1e-6, "{e:?}");
        assert!(motion_errors(&parents, &offsets, &truth, &truth).accel_error < 1e-12);
    }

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
        // One window: the same as MPJPE.
        assert!((e.mpjpe_w64 - e.mpjpe).abs() < 1e-12);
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
