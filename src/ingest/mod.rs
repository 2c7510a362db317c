//! Reading raw motion files: one dispatch by extension over the formats.
//!
//! A file holds one or more takes: a BVH file one (unnamed), an FBX file one per
//! AnimationStack, a glTF / GLB file one per animation. [`read_path`] returns them in file
//! order; `fps` is the rate scene formats (FBX, glTF) are sampled at (`None`: the file's
//! own rate where it has one, else [`DEFAULT_FPS`]); BVH keeps its own frames.

pub mod amass;
pub mod bvh;
pub mod curve;
pub mod fbx;
pub mod glb;
pub mod gltf;
pub mod humanml3d;
pub mod scene;

use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::motion::Motion;

/// The sampling rate of a scene file without a frame rate of its own (glTF has none).
pub const DEFAULT_FPS: f64 = 30.0;

/// The formats `uvu` reads, by file extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Bvh,
    Fbx,
    Gltf,
    /// An AMASS npz (SMPL-H / SMPL-X axis-angle poses).
    Npz,
}

impl Format {
    /// The format of `path` by its extension (ASCII case-insensitive).
    #[must_use]
    pub fn of(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "bvh" => Some(Format::Bvh),
            "fbx" => Some(Format::Fbx),
            "gltf" | "glb" => Some(Format::Gltf),
            "npz" => Some(Format::Npz),
            _ => None,
        }
    }

    /// The name `uvu info` prints: `bvh`, `fbx`, `gltf`, `npz`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Format::Bvh => "bvh",
            Format::Fbx => "fbx",
            Format::Gltf => "gltf",
            Format::Npz => "npz",
        }
    }
}

/// One animation of a file, as a motion.
#[derive(Clone, Debug)]
pub struct Take {
    /// The FBX stack or glTF animation name; `None` for BVH.
    pub name: Option<String>,
    pub motion: Motion,
    /// What the reader tolerated or approximated.
    pub warnings: Vec<String>,
    /// BVH only: the value of `Frames:`.
    pub frames_declared: Option<usize>,
}

/// Why a file gave no take.
#[derive(Debug, Error)]
pub enum IngestError {
    #[error(transparent)]
    File(#[from] crate::fsio::FileError),
    #[error(transparent)]
    Bvh(#[from] bvh::ReadError),
    /// The file cannot be used; `reason` says why (e.g. "no animation").
    #[error("{}: {reason}", path.display())]
    Rejected { path: PathBuf, reason: String },
}

impl IngestError {
    /// The reason without the path (what a reject row records).
    #[must_use]
    pub fn reason(&self) -> String {
        match self {
            IngestError::File(e) => e.reason(),
            IngestError::Bvh(bvh::ReadError::Io { err, .. }) => err.to_string(),
            IngestError::Bvh(bvh::ReadError::Parse { err, .. }) => err.to_string(),
            IngestError::Rejected { reason, .. } => reason.clone(),
        }
    }
}

/// `motion` as the bytes of a file in the format of `path`'s extension: GLB for `.glb` (its
/// animation named `take`), else BVH. The error: a motion the format cannot hold.
pub fn encode(motion: &Motion, take: Option<&str>, path: &Path) -> Result<Vec<u8>, String> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("glb"))
    {
        glb::to_glb(motion, take)
    } else {
        Ok(bvh::to_string(motion).into_bytes())
    }
}

/// The index in `takes` (read from `path`) of the take called `name`, or of the first
/// when `name` is None; else a message naming the file and listing its takes.
pub fn choose_take(path: &Path, takes: &[Take], name: Option<&str>) -> Result<usize, String> {
    let found = match name {
        None => (!takes.is_empty()).then_some(0),
        Some(name) => takes.iter().position(|t| t.name.as_deref() == Some(name)),
    };
    found.ok_or_else(|| {
        let names: Vec<&str> = takes.iter().filter_map(|t| t.name.as_deref()).collect();
        format!(
            "{}: no take {}; the takes are: {}",
            path.display(),
            name.map_or("at all".into(), |n| format!("{n:?}")),
            if names.is_empty() {
                "none".into()
            } else {
                names.join(", ")
            }
        )
    })
}

/// Reads every take of the file at `path` (see the module doc for `fps`); a special file
/// (FIFO, device) or one over [`crate::fsio::MAX_FILE_BYTES`] is refused unread.
pub fn read_path(path: &Path, fps: Option<f64>) -> Result<Vec<Take>, IngestError> {
    let bytes = crate::fsio::read_file(path, crate::fsio::MAX_FILE_BYTES)?;
    read_bytes(path, &bytes, fps)
}

/// The takes of a file whose skeleton is wanted (a target of transfer or decode): as
/// [`read_path`], except that a file without animation gives one still frame at rest, take
/// `rest pose`: an FBX's bind pose, a glTF skin at rest, a BVH of 0 frames at its OFFSETs.
pub fn read_skeleton_path(path: &Path) -> Result<Vec<Take>, IngestError> {
    let bytes = crate::fsio::read_file(path, crate::fsio::MAX_FILE_BYTES)?;
    let mut takes = read_bytes_with(path, &bytes, None, true)?;
    for t in &mut takes {
        let m = &mut t.motion;
        if m.frames == 0 {
            m.frames = 1;
            m.values = vec![0.0; m.skeleton.channel_count()];
            t.warnings
                .push("no frames: one frame of the rest pose (the OFFSETs)".into());
        }
    }
    Ok(takes)
}

/// Reads every take of `bytes`, the contents of the file at `path` (the extension picks
/// the format; glTF resolves external buffers relative to it).
pub fn read_bytes(path: &Path, bytes: &[u8], fps: Option<f64>) -> Result<Vec<Take>, IngestError> {
    read_bytes_with(path, bytes, fps, false)
}

/// [`read_bytes`], but a BVH file keeps only every m-th frame, m = `step(frame_time_s)`
/// ([`bvh::read_every`]); each take with its m (1 for the other formats).
pub fn read_bytes_every(
    path: &Path,
    bytes: &[u8],
    fps: Option<f64>,
    step: impl Fn(f64) -> usize,
) -> Result<Vec<(Take, usize)>, IngestError> {
    match Format::of(path) {
        Some(Format::Bvh) => Ok(vec![bvh_take(path, bytes, step)?]),
        _ => Ok(read_bytes(path, bytes, fps)?
            .into_iter()
            .map(|t| (t, 1))
            .collect()),
    }
}

/// The take of a BVH file that keeps every `step(frame_time_s)`-th frame, and that step.
fn bvh_take(
    path: &Path,
    bytes: &[u8],
    step: impl Fn(f64) -> usize,
) -> Result<(Take, usize), IngestError> {
    let (file, step) = bvh::read_every(bytes, step).map_err(|err| bvh::ReadError::Parse {
        path: path.to_path_buf(),
        err,
    })?;
    let take = Take {
        name: None,
        motion: file.motion,
        warnings: file.warnings,
        frames_declared: file.frames_declared,
    };
    Ok((take, step))
}

/// [`read_bytes`]; with `rest`, scene files without animation give their rest pose.
fn read_bytes_with(
    path: &Path,
    bytes: &[u8],
    fps: Option<f64>,
    rest: bool,
) -> Result<Vec<Take>, IngestError> {
    let reject = |reason: String| IngestError::Rejected {
        path: path.to_path_buf(),
        reason,
    };
    match Format::of(path) {
        Some(Format::Bvh) => Ok(vec![bvh_take(path, bytes, |_| 1)?.0]),
        Some(Format::Fbx) => fbx::read_takes(bytes, fps, rest).map_err(reject),
        Some(Format::Gltf) => gltf::read_takes(path, bytes, fps, rest).map_err(reject),
        Some(Format::Npz) => {
            let name = path.display().to_string();
            let file = amass::parse(bytes, &name).map_err(|e| reject(e.reason()))?;
            let (motion, warnings) =
                amass::to_motion(&file, fps, &name).map_err(|e| reject(e.reason()))?;
            Ok(vec![Take {
                name: None,
                motion,
                warnings,
                frames_declared: None,
            }])
        }
        None => Err(reject(
            "not a motion file by its extension (.bvh, .fbx, .gltf, .glb, .npz)".into(),
        )),
    }
}
