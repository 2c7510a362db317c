//! AMASS `.npz` files (SMPL-H or SMPL-X parameters) as motions on the 22-joint SMPL body.
//!
//! An AMASS file is a zip of `.npy` members (stored or deflated): `poses` (T x 156 for
//! SMPL-H, T x 165 for SMPL-X; axis-angle, radians, 3 values per joint in SMPL joint
//! order), `trans` (T x 3, metres), `betas`, `mocap_framerate` (or `mocap_frame_rate` in
//! the SMPL-X release; a 0-d array) and `gender` (`<U` str or `|S` bytes), float32 or
//! float64. Only the 22 body joints are kept (the first 66 pose values, the same in both
//! layouts): HumanML3D uses them; hands, jaw and eyes are dropped.
//!
//! The skeleton is SMPL's rest pose from a fixed template (below): `betas` are read and
//! checked but change nothing, because the offsets of a particular body need the SMPL
//! body model (its J_regressor and shape blend shapes), which is not redistributable and
//! not shipped. Joint positions therefore match SMPL's for the template body exactly, and
//! any other body up to its own proportions.
//!
//! Axes: AMASS is Z-up. Like HumanML3D (raw_pose_processing.ipynb: `pose @ trans_matrix`
//! swapping y and z, then `x *= -1`), every motion is turned to Y-up by the rotation
//! `(x, y, z) -> (-x, z, y)` (180 degrees about (0, 1, 1) / sqrt 2; a proper rotation, so
//! it is exact on the root's orientation and translation and keeps the left side left).
//! The root's position is `R_yup (trans + J0)`, J0 the template's pelvis, as SMPL places
//! the pelvis at `J0 + trans`.

use std::io::{Cursor, Read};
use std::path::Path;

use glam::{DQuat, DVec3};
use thiserror::Error;

use crate::motion::Motion;
use crate::skeleton::{Channel, EndSite, Skeleton};

/// Joints of the SMPL body kept (of SMPL-H's 52 and SMPL-X's 55).
pub const BODY_JOINTS: usize = 22;

/// The SMPL body joints in SMPL order (= the order of `poses`), named as in the momask
/// template: name, parent, rest offset from the parent in metres (SMPL's Y-up model
/// frame, facing +Z, +X the body's left).
///
/// Source of the figures: EricGuo5513/momask-codes, visualization/data/template.bvh
/// (commit 94a6636c), a public SMPL neutral-body template; the hierarchy agrees with
/// HumanML3D's paramUtil.py `t2m_kinematic_chain` and `t2m_raw_offsets`. The root's
/// offset is SMPL's rest pelvis position J0.
pub const SMPL_BODY: [(&str, i32, [f64; 3]); BODY_JOINTS] = [
    ("Hips", -1, [-0.001795, -0.223333, 0.028219]),
    ("LeftUpLeg", 0, [0.069520, -0.091406, -0.006815]),
    ("RightUpLeg", 0, [-0.067670, -0.090522, -0.004320]),
    ("Spine", 0, [-0.002533, 0.108963, -0.026696]),
    ("LeftLeg", 1, [0.034277, -0.375199, -0.004496]),
    ("RightLeg", 2, [-0.038290, -0.382569, -0.008850]),
    ("Spine1", 3, [0.005487, 0.135180, 0.001092]),
    ("LeftFoot", 4, [-0.013596, -0.397961, -0.043693]),
    ("RightFoot", 5, [0.015774, -0.398415, -0.042312]),
    ("Spine2", 6, [0.001457, 0.052922, 0.025425]),
    ("LeftToe", 7, [0.026358, -0.055791, 0.119288]),
    ("RightToe", 8, [-0.025372, -0.048144, 0.123348]),
    ("Neck", 9, [-0.002778, 0.213870, -0.042857]),
    ("LeftShoulder", 9, [0.078845, 0.121749, -0.034090]),
    ("RightShoulder", 9, [-0.081759, 0.118833, -0.038615]),
    ("Head", 12, [0.005152, 0.064970, 0.051349]),
    ("LeftArm", 13, [0.090977, 0.030469, -0.008868]),
    ("RightArm", 14, [-0.096012, 0.032551, -0.009143]),
    ("LeftForeArm", 16, [0.259612, -0.012772, -0.027456]),
    ("RightForeArm", 17, [-0.253742, -0.013329, -0.021401]),
    ("LeftHand", 18, [0.249234, 0.008986, -0.001171]),
    ("RightHand", 19, [-0.255298, 0.007772, -0.005559]),
];

/// AMASS Z-up to Y-up, as HumanML3D turns its joints: `(x, y, z) -> (-x, z, y)`.
#[must_use]
pub fn z_up_to_y_up() -> DQuat {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    DQuat::from_xyzw(0.0, h, h, 0.0)
}

/// Why an AMASS file could not be read.
#[derive(Debug, Error)]
pub enum AmassError {
    #[error("{path}: {err}")]
    Io { path: String, err: std::io::Error },
    #[error("{path}: not an npz (zip) archive: {message}")]
    Archive { path: String, message: String },
    #[error("{path}: key `{key}`: {message}")]
    Key {
        path: String,
        key: String,
        message: String,
    },
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

impl AmassError {
    /// The message without the path (what a reject row records).
    #[must_use]
    pub fn reason(&self) -> String {
        match self {
            AmassError::Io { err, .. } => err.to_string(),
            AmassError::Archive { message, .. } => format!("not an npz (zip) archive: {message}"),
            AmassError::Key { key, message, .. } => format!("key `{key}`: {message}"),
            AmassError::Invalid { message, .. } => message.clone(),
        }
    }
}

/// The parameters of an AMASS file, as stored (float32 values widened to f64).
#[derive(Clone, Debug, PartialEq)]
pub struct AmassFile {
    /// `frames * pose_dim` axis-angle values, frame-major.
    pub poses: Vec<f64>,
    /// 156 (SMPL-H) or 165 (SMPL-X).
    pub pose_dim: usize,
    /// `frames` root translations (metres, Z-up).
    pub trans: Vec<DVec3>,
    pub betas: Vec<f64>,
    /// `mocap_framerate` or `mocap_frame_rate`.
    pub fps: f64,
    /// `male`, `female` or `neutral` as written; empty where the file has none.
    pub gender: String,
}

impl AmassFile {
    /// The number of frames.
    #[must_use]
    pub fn frames(&self) -> usize {
        self.trans.len()
    }

    /// The body model the pose layout belongs to.
    #[must_use]
    pub fn model(&self) -> &'static str {
        if self.pose_dim == 165 {
            "SMPL-X"
        } else {
            "SMPL-H"
        }
    }
}

/// Reads the AMASS file at `path` as a motion; see [`to_motion`] for `fps`.
pub fn read_file(path: &Path, fps: Option<f64>) -> Result<(Motion, Vec<String>), AmassError> {
    let shown = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|err| AmassError::Io {
        path: shown.clone(),
        err,
    })?;
    let file = parse(&bytes, &shown)?;
    to_motion(&file, fps, &shown)
}

/// Parses the bytes of an AMASS `.npz`; `path` names the file in errors.
pub fn parse(bytes: &[u8], path: &str) -> Result<AmassFile, AmassError> {
    let mut zip = ::zip::ZipArchive::new(Cursor::new(bytes)).map_err(|e| AmassError::Archive {
        path: path.into(),
        message: e.to_string(),
    })?;
    let key_err = |key: &str, message: String| AmassError::Key {
        path: path.into(),
        key: key.into(),
        message,
    };
    let poses =
        numbers(&mut zip, path, "poses")?.ok_or_else(|| key_err("poses", "missing".into()))?;
    let pose_dim = match poses.shape[..] {
        [_, d] if d == 156 || d == 165 => d as usize,
        _ => {
            return Err(key_err(
                "poses",
                format!(
                    "shape {:?}, expected (T, 156) for SMPL-H or (T, 165) for SMPL-X",
                    poses.shape
                ),
            ));
        }
    };
    let frames = poses.shape[0] as usize;
    let trans =
        numbers(&mut zip, path, "trans")?.ok_or_else(|| key_err("trans", "missing".into()))?;
    if trans.shape != [frames as u64, 3] {
        return Err(key_err(
            "trans",
            format!(
                "shape {:?}, expected ({frames}, 3) as poses has {frames} frames",
                trans.shape
            ),
        ));
    }
    let betas =
        numbers(&mut zip, path, "betas")?.ok_or_else(|| key_err("betas", "missing".into()))?;
    if betas.shape.len() > 1 {
        return Err(key_err(
            "betas",
            format!("shape {:?}, expected (B,)", betas.shape),
        ));
    }
    let (rate_key, rate) = match numbers(&mut zip, path, "mocap_framerate")? {
        Some(r) => ("mocap_framerate", r),
        None => (
            "mocap_frame_rate",
            numbers(&mut zip, path, "mocap_frame_rate")?.ok_or_else(|| {
                key_err(
                    "mocap_framerate",
                    "missing (and no mocap_frame_rate either)".into(),
                )
            })?,
        ),
    };
    let fps = match rate.values[..] {
        [f] if f > 0.0 => f,
        [f] => return Err(key_err(rate_key, format!("{f} is not a frame rate > 0"))),
        _ => {
            return Err(key_err(
                rate_key,
                format!("shape {:?}, expected one number", rate.shape),
            ));
        }
    };
    let gender = gender(&mut zip, path)?;
    Ok(AmassFile {
        poses: poses.values,
        pose_dim,
        trans: trans
            .values
            .chunks_exact(3)
            .map(|v| DVec3::new(v[0], v[1], v[2]))
            .collect(),
        betas: betas.values,
        fps,
        gender,
    })
}

/// A numeric array: its shape and values in C order, as f64.
struct Numbers {
    shape: Vec<u64>,
    values: Vec<f64>,
}

/// The bytes of member `KEY.npy`, or None when the archive has no such member.
fn member(
    zip: &mut ::zip::ZipArchive<Cursor<&[u8]>>,
    path: &str,
    key: &str,
) -> Result<Option<Vec<u8>>, AmassError> {
    let mut entry = match zip.by_name(&format!("{key}.npy")) {
        Ok(e) => e,
        Err(::zip::result::ZipError::FileNotFound) => return Ok(None),
        Err(e) => {
            return Err(AmassError::Key {
                path: path.into(),
                key: key.into(),
                message: e.to_string(),
            });
        }
    };
    let mut out = Vec::with_capacity(entry.size().min(1 << 30) as usize);
    entry.read_to_end(&mut out).map_err(|e| AmassError::Key {
        path: path.into(),
        key: key.into(),
        message: e.to_string(),
    })?;
    Ok(Some(out))
}

/// Member `KEY.npy` as numbers (float64, float32 or integers), checked finite.
fn numbers(
    zip: &mut ::zip::ZipArchive<Cursor<&[u8]>>,
    path: &str,
    key: &str,
) -> Result<Option<Numbers>, AmassError> {
    let Some(bytes) = member(zip, path, key)? else {
        return Ok(None);
    };
    let err = |message: String| AmassError::Key {
        path: path.into(),
        key: key.into(),
        message,
    };
    let npy = npyz::NpyFile::new(&bytes[..]).map_err(|e| err(e.to_string()))?;
    let shape = npy.shape().to_vec();
    let fortran = npy.order() == npyz::Order::Fortran;
    let npyz::DType::Plain(ty) = npy.dtype() else {
        return Err(err(format!(
            "dtype {}, expected numbers",
            npy.dtype().descr()
        )));
    };
    let values: Vec<f64> = match (ty.type_char(), ty.size_field()) {
        (npyz::TypeChar::Float, 8) => npy.into_vec::<f64>(),
        (npyz::TypeChar::Float, 4) => npy
            .into_vec::<f32>()
            .map(|v| v.into_iter().map(f64::from).collect()),
        (npyz::TypeChar::Int, _) => npy
            .into_vec::<i64>()
            .map(|v| v.into_iter().map(|x| x as f64).collect()),
        _ => return Err(err(format!("dtype {ty}, expected float64 or float32"))),
    }
    .map_err(|e| err(e.to_string()))?;
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        let at = match shape[..] {
            [_, d] => format!("row {}, column {}", i as u64 / d, i as u64 % d),
            _ => format!("element {i}"),
        };
        return Err(err(format!("non-finite value {} at {at}", values[i])));
    }
    let values = match (fortran, &shape[..]) {
        (true, [rows, cols]) => {
            let (r, c) = (*rows as usize, *cols as usize);
            (0..r * c).map(|i| values[(i % c) * r + i / c]).collect()
        }
        _ => values,
    };
    Ok(Some(Numbers { shape, values }))
}

/// `gender` as text, from a `<U` or `|S` array (0-d or one element); empty when absent.
fn gender(zip: &mut ::zip::ZipArchive<Cursor<&[u8]>>, path: &str) -> Result<String, AmassError> {
    let Some(bytes) = member(zip, path, "gender")? else {
        return Ok(String::new());
    };
    let err = |message: String| AmassError::Key {
        path: path.into(),
        key: "gender".into(),
        message,
    };
    let npy = npyz::NpyFile::new(&bytes[..]).map_err(|e| err(e.to_string()))?;
    let dtype = npy.dtype().descr();
    let text: Vec<String> = npy
        .into_vec::<String>()
        .map_err(|e| err(format!("dtype {dtype}, expected a str or bytes: {e}")))?;
    match &text[..] {
        [g] => Ok(g.trim_end_matches('\0').to_string()),
        _ => Err(err(format!("{} values, expected one", text.len()))),
    }
}

/// The 22-joint SMPL body skeleton ([`SMPL_BODY`]): root with position channels, every
/// joint `Zrotation Yrotation Xrotation` (as the template), a zero End Site on each leaf.
#[must_use]
pub fn smpl_skeleton() -> Skeleton {
    let rot = [Channel::Zrotation, Channel::Yrotation, Channel::Xrotation];
    let pos = [Channel::Xposition, Channel::Yposition, Channel::Zposition];
    let parents: Vec<Option<usize>> = SMPL_BODY
        .iter()
        .map(|(_, p, _)| usize::try_from(*p).ok())
        .collect();
    let end_sites = (0..BODY_JOINTS)
        .filter(|j| !parents.contains(&Some(*j)))
        .map(|parent| EndSite {
            parent,
            offset: DVec3::ZERO,
        })
        .collect();
    Skeleton {
        names: SMPL_BODY.iter().map(|(n, _, _)| n.to_string()).collect(),
        offsets: SMPL_BODY
            .iter()
            .map(|(_, _, o)| DVec3::from_array(*o))
            .collect(),
        channels: (0..BODY_JOINTS)
            .map(|j| {
                let pos = if j == 0 { &pos[..] } else { &[][..] };
                pos.iter().chain(&rot).copied().collect()
            })
            .collect(),
        parents,
        end_sites,
    }
}

/// The rotation of an axis-angle vector (radians), exact: `(cos(a/2), sin(a/2) v/a)`,
/// with the series of `sin(a/2)/a` near zero so tiny angles keep their precision.
#[must_use]
pub fn axis_angle_to_quat(v: DVec3) -> DQuat {
    let a = v.length();
    let s = if a < 1e-4 {
        0.5 - a * a / 48.0
    } else {
        (0.5 * a).sin() / a
    };
    DQuat::from_xyzw(v.x * s, v.y * s, v.z * s, (0.5 * a).cos())
}

/// Which raw frames HumanML3D keeps for a target rate: every `k`-th, `k = int(fps /
/// target)` (raw_pose_processing.ipynb: `down_sample = int(fps / ex_fps)`,
/// `poses[::down_sample]`). None when the file's rate is below the target.
#[must_use]
pub fn frame_step(fps: f64, target: f64) -> Option<usize> {
    let k = (fps / target).floor();
    (k >= 1.0).then_some(k as usize)
}

/// The file as a Y-up motion on [`smpl_skeleton`], with warnings.
///
/// `fps`: None keeps every frame at the file's rate. `Some(F)` keeps every `k`-th frame,
/// `k = int(rate / F)`, and labels the result F fps, exactly as HumanML3D does (its index
/// counts frames of that sequence); when the rate is not a whole multiple of F (59.94,
/// 250) that changes the playback speed, and a warning says by how much.
pub fn to_motion(
    file: &AmassFile,
    fps: Option<f64>,
    path: &str,
) -> Result<(Motion, Vec<String>), AmassError> {
    let mut warnings = Vec::new();
    let (step, frame_time_s) = match fps {
        None => (1, 1.0 / file.fps),
        Some(target) => {
            let k = frame_step(file.fps, target).ok_or_else(|| AmassError::Invalid {
                path: path.into(),
                message: format!(
                    "frame rate {} fps is below the target {target} fps",
                    file.fps
                ),
            })?;
            let ratio = file.fps / target;
            if (ratio - k as f64).abs() > 1e-9 * ratio {
                warnings.push(format!(
                    "{} fps is not a multiple of {target}: every {k}th frame is kept (HumanML3D's \
                     rule) and labelled {target} fps, so it plays at {:.4}x speed",
                    file.fps,
                    ratio / k as f64
                ));
            }
            (k, 1.0 / target)
        }
    };
    let yup = z_up_to_y_up();
    let j0 = DVec3::from_array(SMPL_BODY[0].2);
    let kept: Vec<usize> = (0..file.frames()).step_by(step).collect();
    let mut roots = Vec::with_capacity(kept.len());
    let mut rotations = Vec::with_capacity(kept.len() * BODY_JOINTS);
    for &t in &kept {
        roots.push(yup * (file.trans[t] + j0));
        let pose = &file.poses[t * file.pose_dim..];
        for j in 0..BODY_JOINTS {
            let q = axis_angle_to_quat(DVec3::new(pose[3 * j], pose[3 * j + 1], pose[3 * j + 2]));
            rotations.push(if j == 0 { yup * q } else { q });
        }
    }
    let motion = Motion::from_rotations(smpl_skeleton(), frame_time_s, &roots, &rotations);
    Ok((motion, warnings))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn z_up_to_y_up_is_humanml3ds_axis_map() {
        let v = z_up_to_y_up() * DVec3::new(1.0, 2.0, 3.0);
        assert!(v.distance(DVec3::new(-1.0, 3.0, 2.0)) < 1e-15, "{v}");
    }

    #[test]
    fn axis_angle_matches_glam_and_keeps_tiny_angles() {
        for v in [DVec3::new(0.3, -1.2, 2.0), DVec3::new(3.1, 0.0, 0.1)] {
            let a = axis_angle_to_quat(v);
            let b = DQuat::from_scaled_axis(v);
            assert!(a.dot(b).abs() > 1.0 - 1e-15);
        }
        let q = axis_angle_to_quat(DVec3::new(1e-9, 0.0, 0.0));
        assert!((q.x - 5e-10).abs() < 1e-24 && q.is_normalized());
        assert_eq!(axis_angle_to_quat(DVec3::ZERO), DQuat::IDENTITY);
    }

    #[test]
    fn frame_steps_follow_humanml3d() {
        assert_eq!(frame_step(120.0, 20.0), Some(6));
        assert_eq!(frame_step(59.94, 20.0), Some(2));
        assert_eq!(frame_step(250.0, 20.0), Some(12));
        assert_eq!(frame_step(20.0, 20.0), Some(1));
        assert_eq!(frame_step(15.0, 20.0), None);
    }

    #[test]
    fn the_smpl_skeleton_has_22_joints_parents_first() {
        let s = smpl_skeleton();
        assert_eq!(s.len(), 22);
        assert!(
            s.parents
                .iter()
                .enumerate()
                .all(|(j, p)| p.is_none_or(|p| p < j))
        );
        assert_eq!(s.end_sites.len(), 5);
        assert_eq!(s.channel_count(), 3 + 22 * 3);
    }
}
