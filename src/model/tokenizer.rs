//! The exported models of `train/` (CONTRACTS.md "Models"): a folder with `model.json` and
//! its ONNX files. Tokenizers (NEC, zero-pad baseline) turn Theta into codes and codes
//! into Theta on a target skeleton; the evaluator embeds motions and captions.
//!
//! Theta is `(B, T, J, 9)` float32 as in the shards; T must be a multiple of the model's
//! downsampling `r`: [`pad_frames`] repeats the last frame (zero displacement), and the
//! decoded Theta is cropped back. A batch holds clips of one skeleton and one length.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ort::session::Session;
use ort::value::TensorRef;
use serde::Deserialize;

use super::{ModelError, session};
use crate::features::{Theta, smooth_frames};

/// What `model.json` says (the fields `uvu` uses).
#[derive(Clone, Debug, Deserialize)]
pub struct ModelInfo {
    /// `tokenizer` or `evaluator`.
    pub kind: String,
    #[serde(default)]
    pub default: bool,
    /// nec-rvq, nec-vq, zeropad-rvq or evaluator.
    pub variant: String,
    /// The folder name at export.
    #[serde(default)]
    pub name: String,
    /// Role (`encoder`, `decoder`, `owo`, `motion`, `text`) -> ONNX file.
    pub onnx: BTreeMap<String, String>,
    #[serde(default)]
    pub quantizer: Option<Quantizer>,
    /// The temporal downsampling r (tokenizers).
    #[serde(default)]
    pub downsample: Option<usize>,
    /// A Gaussian low-pass over time on the decoded Theta, its sigma in frames, 0 to 16
    /// (none where absent): the decoder repeats each code step's features over its `r`
    /// frames, which shakes, and the filter takes that out (`features::smooth_frames`).
    #[serde(default)]
    pub decode_smoothing: Option<f32>,
    /// The zero-pad baseline's layout size.
    #[serde(default)]
    pub max_joints: Option<usize>,
    /// The skeleton hashes of its training data: the skeletons `uvu eval` counts as seen
    /// (None where model.json does not list them).
    #[serde(default)]
    pub train_skeletons: Option<Vec<String>>,
    /// A generator's tokenizer (its folder name under models/).
    #[serde(default)]
    pub tokenizer: Option<String>,
    /// A generator's longest motion, in code steps.
    #[serde(default)]
    pub max_steps: Option<usize>,
    /// A generator's training motions' lengths in code steps (what a length is drawn from).
    #[serde(default)]
    pub lengths: Option<Vec<usize>>,
    /// The folder it was read from.
    #[serde(skip)]
    pub dir: PathBuf,
}

/// `model.json`'s quantizer.
#[derive(Clone, Debug, Deserialize)]
pub struct Quantizer {
    #[serde(rename = "type")]
    pub kind: String,
    pub depth: usize,
    pub codebook_size: usize,
}

impl ModelInfo {
    /// Whether the model can take a skeleton of `joints` joints (the zero-pad baseline
    /// only up to its layout), and why not.
    pub fn check_joints(&self, joints: usize) -> Result<(), String> {
        match self.max_joints {
            Some(max) if joints > max => Err(format!(
                "{}: a skeleton of {joints} joints is larger than its zero-pad layout ({max} joints)",
                self.name
            )),
            _ => Ok(()),
        }
    }

    /// Reads `dir/model.json`.
    pub fn load(dir: &Path) -> Result<ModelInfo, ModelError> {
        let path = dir.join("model.json");
        let err = |message: String| ModelError::Model {
            path: path.display().to_string(),
            message,
        };
        let text = std::fs::read_to_string(&path).map_err(|e| {
            err(format!(
                "{e} (a model folder holds model.json and its ONNX files: see models/)"
            ))
        })?;
        let mut info: ModelInfo = serde_json::from_str(&text).map_err(|e| err(e.to_string()))?;
        if let Some(sigma) = info.decode_smoothing
            && !(0.0..=16.0).contains(&sigma)
        {
            return Err(err(format!(
                "decode_smoothing is {sigma}: a Gaussian's sigma in frames, 0 to 16"
            )));
        }
        info.dir = dir.to_path_buf();
        if info.name.is_empty() {
            info.name = dir
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        }
        Ok(info)
    }

    /// The file of an ONNX role, or an error naming the role.
    pub fn file(&self, role: &str) -> Result<PathBuf, ModelError> {
        self.onnx
            .get(role)
            .map(|f| self.dir.join(f))
            .ok_or_else(|| ModelError::Model {
                path: self.dir.join("model.json").display().to_string(),
                message: format!("no ONNX file for the role {role:?} (a {} model)", self.kind),
            })
    }

    pub(super) fn session(&self, role: &str, threads: usize) -> Result<Session, ModelError> {
        session(&self.file(role)?, threads)
    }

    pub(super) fn err(&self, message: String) -> ModelError {
        ModelError::Model {
            path: self.dir.display().to_string(),
            message,
        }
    }
}

/// The folder of shipped models: `models/` of the working directory, else of the
/// repository the executable or the library was built in.
#[must_use]
pub fn models_dir() -> PathBuf {
    super::project_roots()
        .into_iter()
        .map(|r| r.join("models"))
        .find(|d| d.is_dir())
        .unwrap_or_else(|| PathBuf::from("models"))
}

/// The shipped model marked `"default": true` for `variant` (a variant, or a prefix of
/// one such as `nec` or `evaluator`).
pub fn default_model(variant: &str) -> Result<ModelInfo, ModelError> {
    let dir = models_dir();
    let mut found = Vec::new();
    for entry in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
        if let Ok(info) = ModelInfo::load(&entry.path())
            && info.default
            && info.variant.starts_with(variant)
        {
            found.push(info);
        }
    }
    found.sort_by(|a, b| a.dir.cmp(&b.dir));
    found.into_iter().next().ok_or_else(|| ModelError::Model {
        path: dir.display().to_string(),
        message: format!(
            "no default {variant} model (a model.json with \"default\": true); pass --model DIR"
        ),
    })
}

/// A skeleton as the models take it: parents (root -1), offsets in diameter units and
/// the MiniLM embeddings of the canonical joint names.
#[derive(Clone, Debug, PartialEq)]
pub struct SkeletonInput {
    pub parents: Vec<i64>,
    /// `J x 3`, flattened.
    pub offsets: Vec<f32>,
    /// `J x 384`, flattened.
    pub name_embeddings: Vec<f32>,
}

impl SkeletonInput {
    #[must_use]
    pub fn joints(&self) -> usize {
        self.parents.len()
    }
}

/// Codes of one clip: `steps x depth` ints, row-major.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Codes {
    pub steps: usize,
    pub depth: usize,
    pub values: Vec<i64>,
}

impl Codes {
    /// One list of `depth` ints per step (CODES.json's `codes`).
    #[must_use]
    pub fn rows(&self) -> Vec<Vec<i64>> {
        self.values
            .chunks(self.depth.max(1))
            .map(<[i64]>::to_vec)
            .collect()
    }
}

/// `theta` with frames appended (copies of the last, zero displacement) up to a multiple
/// of `r`.
#[must_use]
pub fn pad_frames(theta: &Theta, r: usize) -> Theta {
    let r = r.max(1);
    let frames = theta.frames.max(1).div_ceil(r) * r;
    let row = theta.joints * 9;
    let mut values = theta.values.clone();
    let last: Vec<f32> = if theta.frames == 0 {
        (0..theta.joints)
            .flat_map(|_| [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0])
            .collect()
    } else {
        let mut last = values[values.len() - row..].to_vec();
        last[..3].fill(0.0);
        last
    };
    while values.len() < frames * row {
        values.extend_from_slice(&last);
    }
    Theta {
        frames,
        values,
        ..theta.clone()
    }
}

/// The inputs named `name_embeddings`, `parents`, `offsets` for a batch of `b` clips of
/// one skeleton: the skeleton repeated, and the batch and joint counts.
struct SkeletonTensors {
    emb: Vec<f32>,
    parents: Vec<i64>,
    offsets: Vec<f32>,
    b: usize,
    j: usize,
}

impl SkeletonTensors {
    fn new(s: &SkeletonInput, b: usize) -> SkeletonTensors {
        let repeat = |v: &[f32]| -> Vec<f32> { (0..b).flat_map(|_| v.iter().copied()).collect() };
        SkeletonTensors {
            emb: repeat(&s.name_embeddings),
            parents: (0..b).flat_map(|_| s.parents.iter().copied()).collect(),
            offsets: repeat(&s.offsets),
            b,
            j: s.joints(),
        }
    }

    fn emb(&self) -> Result<TensorRef<'_, f32>, ort::Error> {
        TensorRef::from_array_view(([self.b, self.j, super::text::DIM], &self.emb[..]))
    }

    fn parents(&self) -> Result<TensorRef<'_, i64>, ort::Error> {
        TensorRef::from_array_view(([self.b, self.j], &self.parents[..]))
    }

    fn offsets(&self) -> Result<TensorRef<'_, f32>, ort::Error> {
        TensorRef::from_array_view(([self.b, self.j, 3], &self.offsets[..]))
    }
}

pub(super) fn ort_err(info: &ModelInfo) -> impl Fn(ort::Error) -> ModelError + '_ {
    move |e| info.err(e.to_string())
}

/// A tokenizer's encoder and decoder sessions.
pub struct Tokenizer {
    pub info: ModelInfo,
    encoder: Session,
    decoder: Session,
}

impl Tokenizer {
    /// Loads the tokenizer in `dir` with `threads` intra-op threads (0: one per core).
    pub fn load(dir: &Path, threads: usize) -> Result<Tokenizer, ModelError> {
        let info = ModelInfo::load(dir)?;
        if info.kind != "tokenizer" {
            return Err(info.err(format!("a {} model, not a tokenizer", info.kind)));
        }
        Ok(Tokenizer {
            encoder: info.session("encoder", threads)?,
            decoder: info.session("decoder", threads)?,
            info,
        })
    }

    /// `count` copies of the tokenizer in `dir` (0: one per core), each with
    /// single-threaded sessions, for running batches side by side ([`crate::metrics::eval`]): on
    /// the CPU one batch per core outruns one session spreading each batch over the
    /// cores (`scripts/bench_tokenizer.py`). On CUDA, one copy with the default threads.
    pub fn workers(dir: &Path, count: usize) -> Result<Vec<Tokenizer>, ModelError> {
        if super::device()? == "cuda" {
            return Ok(vec![Tokenizer::load(dir, 0)?]);
        }
        let count = if count == 0 {
            std::thread::available_parallelism().map_or(1, usize::from)
        } else {
            count
        };
        (0..count).map(|_| Tokenizer::load(dir, 1)).collect()
    }

    /// The temporal downsampling r.
    #[must_use]
    pub fn downsample(&self) -> usize {
        self.info.downsample.unwrap_or(1).max(1)
    }

    /// Whether the model can take a skeleton of `joints` joints (the zero-pad baseline
    /// only up to its layout), and why not.
    pub fn check_joints(&self, joints: usize) -> Result<(), String> {
        self.info.check_joints(joints)
    }

    fn zeropad(&self) -> bool {
        self.info.variant.starts_with("zeropad")
    }

    /// Codes of clips on one skeleton, all of the same length, a multiple of r.
    pub fn encode(
        &mut self,
        thetas: &[&Theta],
        skeleton: &SkeletonInput,
    ) -> Result<Vec<Codes>, ModelError> {
        let Some(first) = thetas.first() else {
            return Ok(Vec::new());
        };
        let (b, t, j) = (thetas.len(), first.frames, skeleton.joints());
        if thetas.iter().any(|x| x.frames != t || x.joints != j) || t % self.downsample() != 0 {
            return Err(self.info.err(format!(
                "a batch needs clips of one length, a multiple of {}, on one skeleton of {j} joints",
                self.downsample()
            )));
        }
        self.check_joints(j).map_err(|m| self.info.err(m))?;
        let theta: Vec<f32> = thetas
            .iter()
            .flat_map(|x| x.values.iter().copied())
            .collect();
        let shape = [b, t, j, 9];
        let err = ort_err(&self.info);
        let theta_in = TensorRef::from_array_view((shape, &theta[..])).map_err(&err)?;
        let outputs = if self.zeropad() {
            self.encoder.run(ort::inputs!["theta" => theta_in])
        } else {
            let sk = SkeletonTensors::new(skeleton, b);
            self.encoder.run(ort::inputs![
                "theta" => theta_in,
                "name_embeddings" => sk.emb().map_err(&err)?,
                "parents" => sk.parents().map_err(&err)?,
                "offsets" => sk.offsets().map_err(&err)?,
            ])
        }
        .map_err(&err)?;
        let (shape, values) = outputs["codes"].try_extract_tensor::<i64>().map_err(&err)?;
        if shape.len() != 3 || shape[0] as usize != b {
            return Err(self
                .info
                .err(format!("codes of shape {shape:?}, expected [{b}, T/r, R]")));
        }
        let (steps, depth) = (shape[1] as usize, shape[2] as usize);
        Ok(values
            .chunks(steps * depth)
            .map(|c| Codes {
                steps,
                depth,
                values: c.to_vec(),
            })
            .collect())
    }

    /// Theta values (`steps * r` frames) of codes decoded onto `skeleton`; all codes of
    /// one length.
    pub fn decode(
        &mut self,
        codes: &[&Codes],
        skeleton: &SkeletonInput,
    ) -> Result<Vec<Vec<f32>>, ModelError> {
        let Some(first) = codes.first() else {
            return Ok(Vec::new());
        };
        let (b, j) = (codes.len(), skeleton.joints());
        let (steps, depth) = (first.steps, first.depth);
        if codes.iter().any(|c| (c.steps, c.depth) != (steps, depth)) {
            return Err(self.info.err("a batch needs codes of one length".into()));
        }
        if let Some(q) = &self.info.quantizer
            && (depth != q.depth
                || first
                    .values
                    .iter()
                    .any(|&c| c < 0 || c as usize >= q.codebook_size))
        {
            return Err(self.info.err(format!(
                "codes need {} ints per step in 0..{}",
                q.depth, q.codebook_size
            )));
        }
        self.check_joints(j).map_err(|m| self.info.err(m))?;
        let flat: Vec<i64> = codes
            .iter()
            .flat_map(|c| c.values.iter().copied())
            .collect();
        let err = ort_err(&self.info);
        let codes_in = TensorRef::from_array_view(([b, steps, depth], &flat[..])).map_err(&err)?;
        let sk = SkeletonTensors::new(skeleton, b);
        let parents_in = sk.parents().map_err(&err)?;
        let outputs = if self.zeropad() {
            self.decoder
                .run(ort::inputs!["codes" => codes_in, "parents" => parents_in])
        } else {
            self.decoder.run(ort::inputs![
                "codes" => codes_in,
                "name_embeddings" => sk.emb().map_err(&err)?,
                "parents" => parents_in,
                "offsets" => sk.offsets().map_err(&err)?,
            ])
        }
        .map_err(&err)?;
        let (shape, values) = outputs["theta"].try_extract_tensor::<f32>().map_err(&err)?;
        if shape.len() != 4 || shape[0] as usize != b || shape[2] as usize != j || shape[3] != 9 {
            return Err(self.info.err(format!(
                "theta of shape {shape:?}, expected [{b}, T, {j}, 9]"
            )));
        }
        let per = values.len() / b;
        let mut out: Vec<Vec<f32>> = values.chunks(per).map(<[f32]>::to_vec).collect();
        if let Some(sigma) = self.info.decode_smoothing {
            for v in &mut out {
                smooth_frames(v, j, sigma);
            }
        }
        Ok(out)
    }
}

/// The evaluator's motion and text towers.
pub struct Evaluator {
    pub info: ModelInfo,
    motion: Session,
    text: Session,
}

impl Evaluator {
    /// Loads the evaluator in `dir`.
    pub fn load(dir: &Path, threads: usize) -> Result<Evaluator, ModelError> {
        let info = ModelInfo::load(dir)?;
        if info.kind != "evaluator" {
            return Err(info.err(format!("a {} model, not an evaluator", info.kind)));
        }
        Ok(Evaluator {
            motion: info.session("motion", threads)?,
            text: info.session("text", threads)?,
            info,
        })
    }

    /// Embeddings of clips on one skeleton, all of one length.
    pub fn embed_motions(
        &mut self,
        thetas: &[&[f32]],
        frames: usize,
        skeleton: &SkeletonInput,
    ) -> Result<Vec<Vec<f32>>, ModelError> {
        if thetas.is_empty() {
            return Ok(Vec::new());
        }
        let (b, j) = (thetas.len(), skeleton.joints());
        let theta: Vec<f32> = thetas.iter().flat_map(|x| x.iter().copied()).collect();
        if theta.len() != b * frames * j * 9 {
            return Err(self
                .info
                .err("a batch needs clips of one length on one skeleton".into()));
        }
        let err = ort_err(&self.info);
        let sk = SkeletonTensors::new(skeleton, b);
        let outputs = self
            .motion
            .run(ort::inputs![
                "theta" => TensorRef::from_array_view(([b, frames, j, 9], &theta[..])).map_err(&err)?,
                "name_embeddings" => sk.emb().map_err(&err)?,
                "parents" => sk.parents().map_err(&err)?,
                "offsets" => sk.offsets().map_err(&err)?,
            ])
            .map_err(&err)?;
        rows(&self.info, &outputs, b)
    }

    /// Embeddings of captions given as MiniLM embeddings (`B x 384`).
    pub fn embed_texts(&mut self, minilm: &[Vec<f32>]) -> Result<Vec<Vec<f32>>, ModelError> {
        let b = minilm.len();
        if b == 0 {
            return Ok(Vec::new());
        }
        let flat: Vec<f32> = minilm.iter().flatten().copied().collect();
        let err = ort_err(&self.info);
        let input = TensorRef::from_array_view(([b, super::text::DIM], &flat[..])).map_err(&err)?;
        let outputs = self
            .text
            .run(ort::inputs!["text_embedding" => input])
            .map_err(&err)?;
        rows(&self.info, &outputs, b)
    }
}

/// The `embedding` output, one row per batch entry.
fn rows(
    info: &ModelInfo,
    outputs: &ort::session::SessionOutputs,
    b: usize,
) -> Result<Vec<Vec<f32>>, ModelError> {
    let (shape, values) = outputs["embedding"]
        .try_extract_tensor::<f32>()
        .map_err(|e| info.err(e.to_string()))?;
    if shape.len() != 2 || shape[0] as usize != b {
        return Err(info.err(format!("embedding of shape {shape:?}, expected [{b}, D]")));
    }
    Ok(values
        .chunks(shape[1] as usize)
        .map(<[f32]>::to_vec)
        .collect())
}
