//! `uvu tokenize / decode / transfer / reconstruct`: a motion file is read, cleaned by the
//! built-in BVH pipeline (the build's passes: diameter units, canonical names, its fps),
//! turned into Theta and run through a tokenizer; decoded motions are written on the
//! target file's cleaned skeleton in that file's units and raw joint names.

use std::path::Path;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::clean::config::LoadedPipeline;
use crate::clean::{self, Clip};
use crate::dataset::build::{skeleton_row, theta_row};
use crate::features::{FEATURES_PER_JOINT, Theta};
use crate::ingest;
use crate::metrics::{MotionErrors, motion_errors};
use crate::model::text::{embed_all, nearest_names};
use crate::model::tokenizer::pad_frames;
use crate::model::{Codes, ModelError, SkeletonInput, TextEncoder, Tokenizer};
use crate::motion::Motion;

/// A motion file made ready for a model.
pub struct Prepared {
    /// The cleaned clip (diameter units).
    pub clip: Clip,
    pub theta: Theta,
    pub input: SkeletonInput,
    /// The file's take as read, before cleaning (`--raw-skeleton`).
    pub raw: Clip,
}

/// Why a file could not be tokenized or decoded.
#[derive(Debug, thiserror::Error)]
pub enum TokenizeError {
    #[error(transparent)]
    Ingest(#[from] ingest::IngestError),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("{0}")]
    Invalid(String),
}

/// Reads `path` (its first take, or the one `take` names), cleans it with the built-in
/// pipeline and computes its Theta and the models' skeleton input.
pub fn prepare(
    path: &Path,
    take: Option<&str>,
    text: &mut TextEncoder,
) -> Result<Prepared, TokenizeError> {
    prepare_takes(path, ingest::read_path(path, None)?, take, text)
}

/// [`prepare`] of the takes already read from `path` (for a decode or transfer target:
/// [`ingest::read_skeleton_path`]'s, at rest when the file has no animation).
pub fn prepare_takes(
    path: &Path,
    mut takes: Vec<ingest::Take>,
    take: Option<&str>,
    text: &mut TextEncoder,
) -> Result<Prepared, TokenizeError> {
    let chosen =
        takes.swap_remove(ingest::choose_take(path, &takes, take).map_err(TokenizeError::Invalid)?);
    let clip = clean_builtin(path, &chosen.motion)?;
    let raw = Clip::from_motion(&chosen.motion);
    let row = skeleton_row(&clip, "", "");
    let (values, start, _) = theta_row(&clip, &row.skeleton);
    let embed = embed_all(text, row.canonical_names.iter().cloned())?;
    Ok(Prepared {
        theta: Theta {
            frames: clip.frames,
            joints: clip.joints(),
            values,
            start_position: DVec3::from_array(start),
        },
        input: row.input(&embed),
        clip,
        raw,
    })
}

/// `motion` (read from `path`) cleaned by the built-in BVH pipeline, names mapped by the
/// rules and the nearest-phrase fallback, as the build cleans it.
pub fn clean_builtin(path: &Path, motion: &Motion) -> Result<Clip, TokenizeError> {
    let pipeline = LoadedPipeline::builtin().pipeline;
    let mut clip = clean::clip_of(motion, &pipeline);
    let nearest = nearest_names();
    clean::run(
        &mut clip,
        &clean::Context::new(&pipeline).with_nearest(&nearest),
    )
    .map_err(|(stage, why)| {
        TokenizeError::Invalid(format!(
            "{}: rejected by {stage}: {}",
            path.display(),
            why.0
        ))
    })?;
    Ok(clip)
}

/// CODES.json (CONTRACTS.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CodesFile {
    pub model: String,
    pub fps: f64,
    /// T, the frames before padding to a multiple of `downsample`.
    pub frames: usize,
    pub downsample: usize,
    pub start_position: [f64; 3],
    /// T/r (rounded up) lists of R ints.
    pub codes: Vec<Vec<i64>>,
}

impl CodesFile {
    /// Reads and checks a CODES.json.
    pub fn load(path: &Path) -> Result<CodesFile, TokenizeError> {
        let bad = |m: String| TokenizeError::Invalid(format!("{}: {m}", path.display()));
        let text = crate::fsio::read_text(path).map_err(|e| bad(e.reason()))?;
        let file: CodesFile = serde_json::from_str(&text).map_err(|e| {
            bad(format!(
                "line {}: {e} (not a CODES.json of `uvu tokenize`)",
                e.line()
            ))
        })?;
        let depth = file.codes.first().map_or(0, Vec::len);
        if file.codes.iter().any(|c| c.len() != depth) || depth == 0 {
            return Err(bad(
                "every step needs the same number (R >= 1) of codes".into()
            ));
        }
        if file.codes.len() * file.downsample < file.frames || file.fps.is_nan() || file.fps <= 0.0
        {
            return Err(bad(format!(
                "{} steps of {} frames cannot hold {} frames at {} fps",
                file.codes.len(),
                file.downsample,
                file.frames,
                file.fps
            )));
        }
        Ok(file)
    }

    fn codes(&self) -> Codes {
        Codes {
            steps: self.codes.len(),
            depth: self.codes.first().map_or(0, Vec::len),
            values: self.codes.iter().flatten().copied().collect(),
        }
    }
}

/// The codes of a prepared clip.
pub fn tokenize(model: &mut Tokenizer, p: &Prepared) -> Result<CodesFile, TokenizeError> {
    let r = model.downsample();
    let padded = pad_frames(&p.theta, r);
    let codes = model.encode(&[&padded], &p.input)?.remove(0);
    Ok(CodesFile {
        model: model.info.name.clone(),
        fps: p.clip.fps(),
        frames: p.theta.frames,
        downsample: r,
        start_position: p.theta.start_position.to_array(),
        codes: codes.rows(),
    })
}

/// Whether `model` can decode `codes`: they were made by it (CODES.json `model`), with
/// its downsampling, its number of quantizer layers and codes inside its codebook.
pub fn check_codes(model: &Tokenizer, codes: &CodesFile) -> Result<(), TokenizeError> {
    let name = &model.info.name;
    let refuse = |why: String| Err(TokenizeError::Invalid(format!("{why}: not decoded")));
    if codes.model != *name {
        return refuse(format!(
            "the codes were made by model {:?}, not by {name:?} (give --model of that one)",
            codes.model
        ));
    }
    if codes.downsample != model.downsample() {
        return refuse(format!(
            "the codes have downsample {}, model {name} has {}",
            codes.downsample,
            model.downsample()
        ));
    }
    if let Some(q) = &model.info.quantizer {
        let depth = codes.codes.first().map_or(0, Vec::len);
        if depth != q.depth {
            return refuse(format!(
                "the codes have {depth} layers per step, model {name} has {}",
                q.depth
            ));
        }
        if let Some(c) = codes
            .codes
            .iter()
            .flatten()
            .find(|&&c| c < 0 || c as usize >= q.codebook_size)
        {
            return refuse(format!(
                "code {c} is outside model {name}'s codebook of {}",
                q.codebook_size
            ));
        }
    }
    Ok(())
}

/// Theta of codes decoded onto `target`'s skeleton, cropped to the file's frames; codes
/// `model` cannot decode are refused ([`check_codes`]).
pub fn decode(
    model: &mut Tokenizer,
    codes: &CodesFile,
    target: &Prepared,
) -> Result<Theta, TokenizeError> {
    check_codes(model, codes)?;
    let mut values = model.decode(&[&codes.codes()], &target.input)?.remove(0);
    let joints = target.input.joints();
    values.truncate(codes.frames * joints * 9);
    Ok(Theta {
        frames: codes.frames,
        joints,
        values,
        start_position: DVec3::from_array(codes.start_position),
    })
}

/// Theta on `target`'s skeleton as a motion in the target file's units, raw names: on
/// the cleaned skeleton, or with `raw_skeleton` on the file's own joints as read
/// ([`Clip::on_raw_skeleton`]).
#[must_use]
pub fn motion_on(target: &Prepared, theta: &Theta, fps: f64, raw_skeleton: bool) -> Motion {
    let clip = target.clip.with_theta(theta, 1.0 / fps).in_raw_units();
    if raw_skeleton {
        clip.on_raw_skeleton(&target.raw).to_motion(false)
    } else {
        clip.to_motion(false)
    }
}

/// A prepared clip encoded and decoded on its own skeleton, with its errors.
pub fn reconstruct(
    model: &mut Tokenizer,
    p: &Prepared,
) -> Result<(Theta, MotionErrors), TokenizeError> {
    let codes = tokenize(model, p)?;
    let theta = decode(model, &codes, p)?;
    let parents = &p.clip.parents;
    let errors = motion_errors(parents, &p.clip.offsets, &p.theta, &theta);
    Ok((theta, errors))
}

/// A prepared clip through the tokenizer on its own skeleton (`uvu denoise`): what the
/// codes can say of it, the frame count kept; with `keep_trajectory` the root's per-frame
/// displacement (Theta's root `dx, dy, dz`) is the input's, so the path is exactly the
/// input's and only the poses come from the codes.
pub fn denoise(
    model: &mut Tokenizer,
    p: &Prepared,
    keep_trajectory: bool,
) -> Result<Theta, TokenizeError> {
    let (mut theta, _) = reconstruct(model, p)?;
    if keep_trajectory {
        let row = p.theta.joints * FEATURES_PER_JOINT;
        for t in 0..theta.frames {
            let at = t * row;
            theta.values[at..at + 3].copy_from_slice(&p.theta.values[at..at + 3]);
        }
        theta.start_position = p.theta.start_position;
    }
    Ok(theta)
}

/// How `uvu compose` joins motions at each seam.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Join {
    /// The parts' codes one after the other, decoded together: the decoder makes the seam.
    Tokens,
    /// Theta rows one after the other: the root path goes on, the pose jumps.
    Concat,
    /// A linear crossfade over this many frames centred on the seam (each side's end
    /// held past it), the frame count kept.
    Crossfade(usize),
}

/// One motion on the first part's skeleton from `parts` in order, `frames` their sum.
/// A part on another skeleton (other canonical names or parents) is transferred onto the
/// first's through the codes before [`Join::Concat`] or [`Join::Crossfade`] join it; the
/// parts must share one frame rate (the built-in pipeline's, or their own below it).
pub fn compose(
    model: &mut Tokenizer,
    parts: &[(&Path, Prepared)],
    join: Join,
) -> Result<Theta, TokenizeError> {
    let [(first_path, first), rest @ ..] = parts else {
        return Err(TokenizeError::Invalid(
            "compose needs at least two motions".into(),
        ));
    };
    for (path, p) in rest {
        if (p.clip.fps() - first.clip.fps()).abs() > 1e-9 {
            return Err(TokenizeError::Invalid(format!(
                "{} is at {} fps after cleaning, {} at {}: compose joins one rate",
                path.display(),
                p.clip.fps(),
                first_path.display(),
                first.clip.fps()
            )));
        }
    }
    if let Join::Crossfade(len) = join
        && let Some((path, p)) = parts.iter().find(|(_, p)| p.theta.frames < len)
    {
        return Err(TokenizeError::Invalid(format!(
            "{} has {} frames, fewer than the crossfade's {len}",
            path.display(),
            p.theta.frames
        )));
    }
    if join == Join::Tokens {
        return decode_joined(model, parts.iter().map(|(_, p)| p), first);
    }
    let mut thetas = Vec::with_capacity(parts.len());
    for (_, p) in parts {
        let same = p.clip.canonical == first.clip.canonical && p.clip.parents == first.clip.parents;
        thetas.push(if same {
            p.theta.clone()
        } else {
            let codes = tokenize(model, p)?;
            decode(model, &codes, first)?
        });
    }
    let mut out = thetas.remove(0);
    for next in thetas {
        out = match join {
            Join::Crossfade(len) => crossfade(&out, &next, len),
            _ => concat(&out, &next),
        };
    }
    Ok(out)
}

/// The parts' codes concatenated and decoded on `target`, each part's padding frames
/// dropped again.
fn decode_joined<'a>(
    model: &mut Tokenizer,
    parts: impl Iterator<Item = &'a Prepared>,
    target: &Prepared,
) -> Result<Theta, TokenizeError> {
    let mut frames = Vec::new();
    let mut joined: Option<Codes> = None;
    for p in parts {
        let codes = tokenize(model, p)?.codes();
        frames.push((p.theta.frames, codes.steps * model.downsample()));
        match &mut joined {
            Some(j) => {
                j.steps += codes.steps;
                j.values.extend(codes.values);
            }
            None => joined = Some(codes),
        }
    }
    let joined = joined.expect("at least one part");
    let decoded = model.decode(&[&joined], &target.input)?.remove(0);
    let all = Theta {
        frames: decoded.len() / (target.input.joints() * FEATURES_PER_JOINT),
        joints: target.input.joints(),
        values: decoded,
        start_position: target.theta.start_position,
    };
    Ok(keep_parts(&all, &frames))
}

/// The frames of `all` that each part keeps: `parts` lists (kept, taken) frames in order,
/// a part taking `taken` frames of `all` (its padded length) and keeping its first `kept`.
#[must_use]
pub fn keep_parts(all: &Theta, parts: &[(usize, usize)]) -> Theta {
    let row = all.joints * FEATURES_PER_JOINT;
    let mut values = Vec::with_capacity(all.values.len());
    let mut at = 0;
    for &(kept, taken) in parts {
        values.extend_from_slice(&all.values[at * row..(at + kept) * row]);
        at += taken;
    }
    Theta {
        frames: parts.iter().map(|p| p.0).sum(),
        values,
        ..all.clone()
    }
}

/// `a` then `b`; `b`'s first root displacement (0 in Theta) is its second, so the root
/// keeps moving over the seam.
fn concat(a: &Theta, b: &Theta) -> Theta {
    let row = a.joints * FEATURES_PER_JOINT;
    let mut values = a.values.clone();
    values.extend_from_slice(&b.values);
    if b.frames > 1 {
        let at = a.frames * row;
        let second: [f32; 3] = std::array::from_fn(|i| b.values[row + i]);
        values[at..at + 3].copy_from_slice(&second);
    }
    Theta {
        frames: a.frames + b.frames,
        values,
        ..a.clone()
    }
}

/// [`concat`] with the `len` frames around the seam (half before it) blended linearly
/// from `a` (its last frame held after its end) to `b` (its first held before its
/// start), on every Theta channel.
fn crossfade(a: &Theta, b: &Theta, len: usize) -> Theta {
    let mut out = concat(a, b);
    let row = a.joints * FEATURES_PER_JOINT;
    let start = a.frames - len / 2;
    let (a_rows, b_rows) = (
        out.values[..a.frames * row].to_vec(),
        out.values[a.frames * row..].to_vec(),
    );
    for k in 0..len {
        let t = start + k;
        let w = (k as f32 + 0.5) / len as f32;
        let from = &a_rows[t.min(a.frames - 1) * row..][..row];
        let to = &b_rows[t.saturating_sub(a.frames) * row..][..row];
        for (i, v) in out.values[t * row..(t + 1) * row].iter_mut().enumerate() {
            *v = (1.0 - w) * from[i] + w * to[i];
        }
    }
    out
}
