//! The paper's motion features Theta (NECromancer section 3.1), `T x J x 9` float32.
//!
//! Root row: `[dx, dy, dz]`, the root's displacement from the previous frame along the
//! world axes (zero at frame 0; the start position is kept beside Theta in f64), then
//! rot6D of the root's global orientation. Other rows: `[0, 0, 0]` then rot6D of the
//! rotation relative to the parent. rot6D is `[R00, R10, R20, R01, R11, R21]`.

pub mod humanml3d;

use glam::{DQuat, DVec3};
use thiserror::Error;

use crate::motion::Motion;
use crate::rotation::{quat_to_rot6d, rot6d_to_quat};
use crate::skeleton::Skeleton;

/// Values per joint and frame.
pub const FEATURES_PER_JOINT: usize = 9;

/// Theta of one motion.
#[derive(Clone, Debug, PartialEq)]
pub struct Theta {
    pub frames: usize,
    pub joints: usize,
    /// `frames * joints * 9`, in (t, j, c) order.
    pub values: Vec<f32>,
    /// The root's position at frame 0, in the skeleton's units.
    pub start_position: DVec3,
}

/// Why a motion has no Theta.
#[derive(Debug, Error, PartialEq)]
pub enum FeatureError {
    #[error(
        "joint {joint:?} has position channels: Theta allows translation on the root only; \
         run the translation reassignment pass first (`uvu build` applies it)"
    )]
    NonRootTranslation { joint: String },
    #[error("Theta has {theta} joints but the skeleton has {skeleton}")]
    JointCount { theta: usize, skeleton: usize },
}

impl Theta {
    /// The 9 features of joint `j` at frame `t`.
    #[must_use]
    pub fn get(&self, t: usize, j: usize) -> &[f32] {
        let at = (t * self.joints + j) * FEATURES_PER_JOINT;
        &self.values[at..at + FEATURES_PER_JOINT]
    }
}

/// A Gaussian's weights over `-radius..=radius` frames, summing to 1.
#[must_use]
pub fn gaussian_taps(sigma: f64, radius: usize) -> Vec<f64> {
    let r = radius as f64;
    let taps: Vec<f64> = (0..=2 * radius)
        .map(|k| (-0.5 * ((k as f64 - r) / sigma).powi(2)).exp())
        .collect();
    let total: f64 = taps.iter().sum();
    taps.iter().map(|w| w / total).collect()
}

/// Theta values (`frames * joints * 9`, (t, j, c) order) low-passed over time, in place:
/// each channel convolved with a Gaussian of `sigma` frames (taps to 2 sigma, the edge
/// frames repeated). What a tokenizer's `decode_smoothing` asks of its decoded motion.
pub fn smooth_frames(values: &mut [f32], joints: usize, sigma: f32) {
    let width = joints * FEATURES_PER_JOINT;
    let frames = values.len() / width.max(1);
    if sigma <= 0.0 || frames < 2 {
        return;
    }
    let reach = (2.0 * sigma).ceil() as usize;
    let taps = gaussian_taps(sigma.into(), reach);
    let source = values.to_vec();
    for t in 0..frames {
        for c in 0..width {
            let at = |k: usize| (t + k).saturating_sub(reach).min(frames - 1) * width + c;
            let sum: f64 = (taps.iter().enumerate())
                .map(|(k, w)| w * f64::from(source[at(k)]))
                .sum();
            values[t * width + c] = sum as f32;
        }
    }
}

/// Theta of a motion in which only the root translates.
pub fn motion_to_theta(motion: &Motion) -> Result<Theta, FeatureError> {
    if let Some(&j) = motion.translating_joints().first() {
        return Err(FeatureError::NonRootTranslation {
            joint: motion.skeleton.names[j].clone(),
        });
    }
    let joints = motion.skeleton.len();
    let roots: Vec<DVec3> = motion
        .local_translations()
        .into_iter()
        .step_by(joints.max(1))
        .collect();
    Ok(theta_from_rotations(
        joints,
        &motion.local_rotations(),
        &roots,
    ))
}

/// Theta from local rotations (`frames * joints`, frame-major) and root positions
/// (`frames`).
#[must_use]
pub fn theta_from_rotations(joints: usize, rotations: &[DQuat], roots: &[DVec3]) -> Theta {
    let frames = roots.len();
    let mut values = Vec::with_capacity(frames * joints * FEATURES_PER_JOINT);
    for t in 0..frames {
        let d = if t == 0 {
            DVec3::ZERO
        } else {
            roots[t] - roots[t - 1]
        };
        for j in 0..joints {
            let head = if j == 0 { d.to_array() } else { [0.0; 3] };
            let r6 = quat_to_rot6d(rotations[t * joints + j]);
            values.extend(head.iter().chain(&r6).map(|&v| v as f32));
        }
    }
    Theta {
        frames,
        joints,
        values,
        start_position: roots.first().copied().unwrap_or(DVec3::ZERO),
    }
}

/// Local rotations (`frames * joints`) and root positions (`frames`) from Theta: the
/// root trajectory integrated from the displacements, starting at the start position.
#[must_use]
pub fn rotations_from_theta(theta: &Theta) -> (Vec<DQuat>, Vec<DVec3>) {
    let mut root = theta.start_position;
    let mut roots = Vec::with_capacity(theta.frames);
    let mut rotations = Vec::with_capacity(theta.frames * theta.joints);
    for t in 0..theta.frames {
        for j in 0..theta.joints {
            let f = theta.get(t, j);
            if j == 0 {
                if t > 0 {
                    root += DVec3::new(f[0].into(), f[1].into(), f[2].into());
                }
                roots.push(root);
            }
            let r6: [f64; 6] = std::array::from_fn(|i| f[3 + i].into());
            rotations.push(rot6d_to_quat(r6));
        }
    }
    (rotations, roots)
}

/// The motion that Theta describes on `skeleton` (names, hierarchy, offsets), with the
/// root trajectory integrated from the displacements starting at `theta.start_position`.
/// The channel layout is that of [`Motion::from_rotations`].
pub fn theta_to_motion(
    theta: &Theta,
    skeleton: &Skeleton,
    frame_time_s: f64,
) -> Result<Motion, FeatureError> {
    if theta.joints != skeleton.len() {
        return Err(FeatureError::JointCount {
            theta: theta.joints,
            skeleton: skeleton.len(),
        });
    }
    let (rotations, roots) = rotations_from_theta(theta);
    Ok(Motion::from_rotations(
        skeleton.clone(),
        frame_time_s,
        &roots,
        &rotations,
    ))
}

/// The largest world-position distance between two motions of the same shape.
#[must_use]
pub fn max_position_error(a: &Motion, b: &Motion) -> f64 {
    let (_, pa) = a.world();
    let (_, pb) = b.world();
    pa.iter()
        .zip(&pb)
        .map(|(x, y)| x.distance(*y))
        .fold(0.0, f64::max)
}

/// The largest rotation angle (degrees) between the local rotations of two motions.
#[must_use]
pub fn max_rotation_error_deg(a: &Motion, b: &Motion) -> f64 {
    let ra: Vec<DQuat> = a.local_rotations();
    let rb: Vec<DQuat> = b.local_rotations();
    ra.iter()
        .zip(&rb)
        .map(|(x, y)| crate::rotation::geodesic_deg(*x, *y))
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Channel;
    use crate::skeleton::tests::tiny;

    fn walking(frames: usize) -> Motion {
        let mut skeleton = tiny();
        skeleton.channels[3] = vec![Channel::Zrotation, Channel::Xrotation];
        let mut values = Vec::new();
        for t in 0..frames {
            let t = t as f64;
            values.extend([0.5 * t, 90.0, -t * t, 10.0 * t, 170.0, -t]);
            values.extend([t, 2.0 * t, 3.0 * t, 40.0, 89.9, -t, 7.0, -t]);
        }
        Motion {
            skeleton,
            frame_time_s: 0.01,
            frames,
            values,
        }
    }

    #[test]
    fn theta_round_trip() {
        let m = walking(12);
        let theta = motion_to_theta(&m).unwrap();
        assert_eq!(theta.values.len(), 12 * 4 * 9);
        assert_eq!(theta.start_position, DVec3::new(0.0, 90.0, 0.0));
        assert_eq!(&theta.get(0, 0)[..3], &[0.0, 0.0, 0.0]);
        assert_eq!(&theta.get(3, 0)[..3], &[0.5, 0.0, -5.0]);
        assert_eq!(&theta.get(3, 2)[..3], &[0.0, 0.0, 0.0]);
        let back = theta_to_motion(&theta, &m.skeleton, m.frame_time_s).unwrap();
        assert!(max_position_error(&m, &back) < 1e-4);
        assert!(max_rotation_error_deg(&m, &back) < 1e-4);
        let again = motion_to_theta(&back).unwrap();
        let diff = again
            .values
            .iter()
            .zip(&theta.values)
            .map(|(a, b)| (a - b).abs());
        assert!(diff.fold(0.0, f32::max) < 1e-6);
    }

    #[test]
    fn translation_on_another_joint_is_refused() {
        let mut m = walking(2);
        m.skeleton.channels[1].push(Channel::Xposition);
        m.skeleton.channels[0].pop();
        let err = motion_to_theta(&m).unwrap_err();
        assert!(
            err.to_string().contains("translation reassignment pass"),
            "{err}"
        );
    }

    #[test]
    fn smoothing_keeps_constants_and_spreads_a_spike() {
        let (joints, frames) = (2, 9);
        let width = joints * FEATURES_PER_JOINT;
        let mut flat = vec![0.25_f32; frames * width];
        smooth_frames(&mut flat, joints, 1.0);
        assert!(flat.iter().all(|v| (v - 0.25).abs() < 1e-6));
        let mut spike = vec![0.0_f32; frames * width];
        spike[4 * width + 3] = 1.0;
        let before = spike.clone();
        smooth_frames(&mut spike, joints, 0.0);
        assert_eq!(spike, before);
        smooth_frames(&mut spike, joints, 1.0);
        let channel: Vec<f32> = (0..frames).map(|t| spike[t * width + 3]).collect();
        assert!((channel.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert!(channel[4] > channel[3] && channel[3] > channel[2] && channel[2] > 0.0);
        assert_eq!(channel[3], channel[5]);
        assert_eq!((channel[1], channel[7]), (0.0, 0.0));
        assert!(
            spike
                .iter()
                .enumerate()
                .all(|(i, &v)| i % width == 3 || v == 0.0)
        );
    }
}
