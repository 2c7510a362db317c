//! HumanML3D's 263-dimensional motion features, from the 22 SMPL body joint positions.
//!
//! What HumanML3D's `motion_representation.ipynb` computes (EricGuo5513/HumanML3D, commit
//! 9176e8f; the notebook's `process_file` with `feet_thre = 0.002`, and `recover_from_ric`),
//! step by step and with its quirks, so that models trained on HumanML3D (MoMask, T2M-GPT,
//! MDM) read the output unchanged:
//! 1. every motion is retargeted onto one target skeleton: the joint directions are kept
//!    (a swing-only inverse kinematics), the bone lengths become the target's and the root
//!    path is scaled by the ratio of the right lower-leg lengths; frame 0 comes out turned
//!    by the inverse of its own heading (the notebook sets the root rotation of frame 0 to
//!    the identity before forward kinematics);
//! 2. the floor (lowest joint over the clip) goes to y = 0, the root of frame 0 to x = z = 0,
//!    and the whole motion turns so frame 0 faces +Z;
//! 3. per frame t < T - 1: `[root angular velocity about y (half angle), root linear
//!    velocity x, z (in the root's facing frame), root height]` (4), the joints' positions
//!    relative to the root in its facing frame ("ric", 21 x 3), their local rotations as
//!    rot6D (21 x 6), the joints' velocities in the root's facing frame (22 x 3) and foot
//!    contacts (left ankle, left toe, right ankle, right toe; squared displacement per frame
//!    below 0.002 m^2) (4).
//!
//! The facing direction inside the inverse kinematics takes hips and shoulders with
//! opposite signs (left minus right hip plus right minus left shoulder) and is smoothed by
//! a Gaussian of sigma 20 frames in step 3; the alignment of step 2 uses both right minus
//! left. Both are kept as the notebook has them. The reference runs in float32; this runs
//! in f64.

use glam::{DQuat, DVec3};

use crate::rotation::between;

/// Joints: the SMPL body in SMPL order (pelvis first), as HumanML3D keeps them.
pub const JOINTS: usize = 22;
/// Values per frame: 4 + 21 * 3 + 21 * 6 + 22 * 3 + 4.
pub const DIM: usize = 263;
/// The foot-contact threshold on the squared displacement per frame (m^2).
pub const FEET_THRESHOLD: f64 = 0.002;

/// The unit direction of each joint's bone in the rest pose (paramUtil.py `t2m_raw_offsets`).
const RAW_OFFSETS: [[f64; 3]; JOINTS] = [
    [0., 0., 0.],
    [1., 0., 0.],
    [-1., 0., 0.],
    [0., 1., 0.],
    [0., -1., 0.],
    [0., -1., 0.],
    [0., 1., 0.],
    [0., -1., 0.],
    [0., -1., 0.],
    [0., 1., 0.],
    [0., 0., 1.],
    [0., 0., 1.],
    [0., 1., 0.],
    [1., 0., 0.],
    [-1., 0., 0.],
    [0., 0., 1.],
    [0., -1., 0.],
    [0., -1., 0.],
    [0., -1., 0.],
    [0., -1., 0.],
    [0., -1., 0.],
    [0., -1., 0.],
];

/// The kinematic chains, in the notebook's order (paramUtil.py `t2m_kinematic_chain`).
const CHAINS: [&[usize]; 5] = [
    &[0, 2, 5, 8, 11],
    &[0, 1, 4, 7, 10],
    &[0, 3, 6, 9, 12, 15],
    &[9, 14, 17, 19, 21],
    &[9, 13, 16, 18, 20],
];

/// Bone lengths of the target skeleton (metres; joint 0 has none). HumanML3D takes them
/// from frame 0 of its clip 000021, which is not public; these are the bone lengths of the
/// published sample `HumanML3D/new_joints/012314.npy` (frame 0), which every output of the
/// notebook shares, so they equal the target's to float32 precision.
const TARGET_LENGTHS: [f64; JOINTS] = [
    0.0,
    0.103073945,
    0.109883355,
    0.131568247,
    0.393623163,
    0.390188137,
    0.143190257,
    0.432433014,
    0.425643343,
    0.057364704,
    0.143381749,
    0.149418659,
    0.219360001,
    0.137486833,
    0.143382827,
    0.103039270,
    0.131613988,
    0.122984308,
    0.256839854,
    0.263091867,
    0.266011854,
    0.269876299,
];

/// Lower right leg (knee and ankle joints), for the scale of the root path.
const LEG: [usize; 2] = [5, 8];
/// Left ankle and toe, right ankle and toe.
const FEET_L: [usize; 2] = [7, 10];
const FEET_R: [usize; 2] = [8, 11];
/// Right hip, left hip, right shoulder, left shoulder (the notebook's `face_joint_indx`).
const FACE: [usize; 4] = [2, 1, 17, 16];

fn parent(j: usize) -> usize {
    CHAINS
        .iter()
        .find_map(|c| {
            c.iter()
                .position(|&k| k == j)
                .filter(|&i| i > 0)
                .map(|i| c[i - 1])
        })
        .unwrap_or(0)
}

fn raw_offset(j: usize) -> DVec3 {
    DVec3::from_array(RAW_OFFSETS[j])
}

/// scipy's `gaussian_filter1d(x, sigma, mode="nearest")` (truncate 4) along time.
fn gaussian_smooth(x: &[DVec3], sigma: f64) -> Vec<DVec3> {
    let radius = (4.0 * sigma + 0.5) as usize;
    let taps = super::gaussian_taps(sigma, radius);
    let last = x.len().saturating_sub(1);
    (0..x.len())
        .map(|t| {
            taps.iter().enumerate().fold(DVec3::ZERO, |acc, (k, w)| {
                acc + x[(t + k).saturating_sub(radius).min(last)] * *w
            })
        })
        .collect()
}

/// Swing-only inverse kinematics (the notebook's `Skeleton.inverse_kinematics_np`):
/// `T * 22` local rotations, joint 0 the root's heading (identity at frame 0).
fn inverse_kinematics(p: &[DVec3], smooth_forward: bool) -> Vec<DQuat> {
    let frames = p.len() / JOINTS;
    // The notebook unpacks FACE as (l_hip, r_hip, sdr_r, sdr_l), so the hips enter with
    // the opposite sign of the shoulders.
    let [l_hip, r_hip, sdr_r, sdr_l] = FACE;
    let mut forward: Vec<DVec3> = (0..frames)
        .map(|t| {
            let f = &p[t * JOINTS..];
            let across = ((f[r_hip] - f[l_hip]) + (f[sdr_r] - f[sdr_l])).normalize();
            DVec3::Y.cross(across)
        })
        .collect();
    if smooth_forward {
        forward = gaussian_smooth(&forward, 20.0);
    }
    let mut q = vec![DQuat::IDENTITY; p.len()];
    for t in 0..frames {
        let root = if t == 0 {
            DQuat::IDENTITY
        } else {
            between(forward[t].normalize(), DVec3::Z)
        };
        let f = &p[t * JOINTS..(t + 1) * JOINTS];
        let out = &mut q[t * JOINTS..(t + 1) * JOINTS];
        out[0] = root;
        for chain in CHAINS {
            let mut r = root;
            for w in chain.windows(2) {
                let swing = between(raw_offset(w[1]), (f[w[1]] - f[w[0]]).normalize());
                let local = r.conjugate() * swing;
                out[w[1]] = local;
                r *= local;
            }
        }
    }
    q
}

/// Forward kinematics along the chains with bone vectors `offsets` (the notebook's
/// `forward_kinematics_np`).
fn forward_kinematics(q: &[DQuat], root: &[DVec3], offsets: &[DVec3; JOINTS]) -> Vec<DVec3> {
    let mut p = vec![DVec3::ZERO; q.len()];
    for (t, &r0) in root.iter().enumerate() {
        let (q, p) = (&q[t * JOINTS..], &mut p[t * JOINTS..(t + 1) * JOINTS]);
        p[0] = r0;
        for chain in CHAINS {
            let mut r = q[0];
            for w in chain.windows(2) {
                r *= q[w[1]];
                p[w[1]] = r * offsets[w[1]] + p[w[0]];
            }
        }
    }
    p
}

/// Step 1: the motion on the target skeleton.
fn uniform_skeleton(p: &[DVec3]) -> Vec<DVec3> {
    let length = |j: usize| (p[j] - p[parent(j)]).length();
    let scale =
        (TARGET_LENGTHS[LEG[0]] + TARGET_LENGTHS[LEG[1]]) / (length(LEG[0]) + length(LEG[1]));
    let root: Vec<DVec3> = p.chunks_exact(JOINTS).map(|f| f[0] * scale).collect();
    let q = inverse_kinematics(p, false);
    let offsets = std::array::from_fn(|j| raw_offset(j) * TARGET_LENGTHS[j]);
    forward_kinematics(&q, &root, &offsets)
}

/// Why a motion has no HumanML3D features.
#[derive(Debug, PartialEq, Eq)]
pub struct FeatureError(pub String);

/// The features of `positions` (`T * 22` joint positions in metres, frame-major, SMPL
/// joint order, Y up; T >= 2): `(T - 1) * 263` values, frame-major.
pub fn features(positions: &[DVec3]) -> Result<Vec<f64>, FeatureError> {
    if !positions.len().is_multiple_of(JOINTS) || positions.len() < 2 * JOINTS {
        return Err(FeatureError(format!(
            "needs at least 2 frames of {JOINTS} joints, got {} positions",
            positions.len()
        )));
    }
    let frames = positions.len() / JOINTS;
    let mut p = uniform_skeleton(positions);
    // Step 2: floor, origin, facing +Z at frame 0.
    let floor = p.iter().map(|v| v.y).fold(f64::INFINITY, f64::min);
    let origin = DVec3::new(p[0].x, floor, p[0].z);
    let [r_hip, l_hip, sdr_r, sdr_l] = FACE;
    let across = ((p[r_hip] - p[l_hip]) + (p[sdr_r] - p[sdr_l])).normalize();
    let face = between(DVec3::Y.cross(across).normalize(), DVec3::Z);
    for v in &mut p {
        *v = face * (*v - origin);
    }
    // Step 3.
    let q = inverse_kinematics(&p, true);
    let heading: Vec<DQuat> = (0..frames).map(|t| q[t * JOINTS]).collect();
    let mut out = Vec::with_capacity((frames - 1) * DIM);
    for t in 0..frames - 1 {
        let (now, next) = (&p[t * JOINTS..(t + 1) * JOINTS], &p[(t + 1) * JOINTS..]);
        let turn = heading[t + 1] * heading[t].conjugate();
        let velocity = heading[t + 1] * (next[0] - now[0]);
        out.extend([turn.y.asin(), velocity.x, velocity.z, now[0].y]);
        let root_xz = DVec3::new(now[0].x, 0.0, now[0].z);
        for v in &now[1..] {
            out.extend((heading[t] * (*v - root_xz)).to_array());
        }
        for r in &q[t * JOINTS + 1..(t + 1) * JOINTS] {
            out.extend(rot6d(*r));
        }
        for (a, b) in now.iter().zip(next) {
            out.extend((heading[t] * (*b - *a)).to_array());
        }
        for feet in [FEET_L, FEET_R] {
            for j in feet {
                let contact = (next[j] - now[j]).length_squared() < FEET_THRESHOLD;
                out.push(f64::from(u8::from(contact)));
            }
        }
    }
    Ok(out)
}

/// The first two columns of the rotation matrix of `q` (the notebook's
/// `quaternion_to_cont6d_np`, which does not assume a unit quaternion).
fn rot6d(q: DQuat) -> [f64; 6] {
    let (r, i, j, k) = (q.w, q.x, q.y, q.z);
    let s = 2.0 / q.length_squared();
    [
        1.0 - s * (j * j + k * k),
        s * (i * j + k * r),
        s * (i * k - j * r),
        s * (i * j - k * r),
        1.0 - s * (i * i + k * k),
        s * (j * k + i * r),
    ]
}

/// The joint positions the features hold (the notebook's `recover_from_ric`): `N * 22`
/// positions for `N * 263` values, what HumanML3D saves as `new_joints`.
#[must_use]
pub fn recover_from_ric(features: &[f64]) -> Vec<DVec3> {
    let mut angle = 0.0;
    let mut root = DVec3::ZERO;
    let mut out = Vec::with_capacity(features.len() / DIM * JOINTS);
    for (t, f) in features.chunks_exact(DIM).enumerate() {
        if t > 0 {
            let prev = &features[(t - 1) * DIM..t * DIM];
            angle += prev[0];
            let heading = DQuat::from_xyzw(0.0, angle.sin(), 0.0, angle.cos());
            root += heading.conjugate() * DVec3::new(prev[1], 0.0, prev[2]);
        }
        let heading = DQuat::from_xyzw(0.0, angle.sin(), 0.0, angle.cos());
        out.push(DVec3::new(root.x, f[3], root.z));
        for j in 0..JOINTS - 1 {
            let v = heading.conjugate() * DVec3::from_slice(&f[4 + 3 * j..]);
            out.push(v + DVec3::new(root.x, 0.0, root.z));
        }
    }
    out
}

/// Mean and standard deviation per feature, accumulated row by row, as HumanML3D's
/// `cal_mean_variance.ipynb` computes them over its files: the (population) standard
/// deviation is then averaged within each group (root rotation velocity, root linear
/// velocity, root height, ric, rot6D, joint velocities, foot contacts), so that each group
/// is scaled as one.
#[derive(Clone, Debug)]
pub struct MeanStd {
    rows: u64,
    sum: Vec<f64>,
    sum_sq: Vec<f64>,
}

impl Default for MeanStd {
    fn default() -> MeanStd {
        MeanStd {
            rows: 0,
            sum: vec![0.0; DIM],
            sum_sq: vec![0.0; DIM],
        }
    }
}

impl MeanStd {
    /// Adds every row of `features` (`N * 263` values).
    pub fn add(&mut self, features: &[f64]) {
        for row in features.chunks_exact(DIM) {
            for ((s, q), v) in self.sum.iter_mut().zip(&mut self.sum_sq).zip(row) {
                *s += v;
                *q += v * v;
            }
            self.rows += 1;
        }
    }

    /// The rows added.
    #[must_use]
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// `(mean, std)`, 263 values each.
    #[must_use]
    pub fn finish(&self) -> (Vec<f64>, Vec<f64>) {
        let n = self.rows.max(1) as f64;
        let mean: Vec<f64> = self.sum.iter().map(|s| s / n).collect();
        let mut std: Vec<f64> = self
            .sum_sq
            .iter()
            .zip(&mean)
            .map(|(q, m)| (q / n - m * m).max(0.0).sqrt())
            .collect();
        let j = JOINTS;
        let groups = [
            0,
            1,
            3,
            4,
            4 + (j - 1) * 3,
            4 + (j - 1) * 9,
            4 + (j - 1) * 9 + j * 3,
            DIM,
        ];
        for g in groups.windows(2) {
            let part = &mut std[g[0]..g[1]];
            let avg = part.iter().sum::<f64>() / part.len() as f64;
            part.fill(avg);
        }
        (mean, std)
    }
}

/// HumanML3D's mirrored copy of joint positions (raw_pose_processing.ipynb
/// `swap_left_right`): x negated, left and right joints swapped.
#[must_use]
pub fn swap_left_right(positions: &[DVec3]) -> Vec<DVec3> {
    const RIGHT: [usize; 8] = [2, 5, 8, 11, 14, 17, 19, 21];
    const LEFT: [usize; 8] = [1, 4, 7, 10, 13, 16, 18, 20];
    let mut out: Vec<DVec3> = positions
        .iter()
        .map(|p| DVec3::new(-p.x, p.y, p.z))
        .collect();
    for f in out.chunks_exact_mut(JOINTS) {
        for (r, l) in RIGHT.into_iter().zip(LEFT) {
            f.swap(r, l);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parents_follow_the_chains() {
        let parents: Vec<usize> = (1..JOINTS).map(parent).collect();
        assert_eq!(
            parents,
            [
                0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19
            ]
        );
    }

    #[test]
    fn smoothing_keeps_a_constant_and_its_weights_sum_to_one() {
        let x = vec![DVec3::new(1.0, 2.0, 3.0); 7];
        for v in gaussian_smooth(&x, 20.0) {
            assert!((v - x[0]).length() < 1e-12);
        }
    }
}
