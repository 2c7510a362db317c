//! Pipeline files (`pipelines/*.toml`): pass order, thresholds, fps, windows, split rule
//! and subset / species labels for one source folder.

use std::path::Path;

use serde::Deserialize;
use sha2::{Digest, Sha256};
use thiserror::Error;

/// The subsets of the Unified BVH Universe.
pub const SUBSETS: [&str; 7] = [
    "human",
    "quadruped",
    "biped",
    "flying",
    "multileg",
    "serpentine",
    "other",
];

/// A pipeline: what `uvu build` does to each file of one source.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pipeline {
    /// A one-line description.
    #[serde(default)]
    pub description: String,
    /// The passes, in order (see `uvu passes`).
    #[serde(default = "default_passes")]
    pub passes: Vec<String>,
    /// Target frame rate of the clips.
    #[serde(default = "default_fps")]
    pub fps: f64,
    /// The longest clip in frames; longer ones are cut into windows without overlap.
    #[serde(default = "default_window")]
    pub window: usize,
    /// Clips (and window tails) shorter than this many frames are not clips.
    #[serde(default = "default_min_frames")]
    pub min_frames: usize,
    /// A non-root translation that varies by at most this fraction of the diameter
    /// becomes its mean offset; more rejects the clip.
    #[serde(default = "default_translation_tolerance")]
    pub translation_tolerance: f64,
    /// A bone longer than this fraction of the diameter rejects the clip.
    #[serde(default = "default_max_bone")]
    pub max_bone: f64,
    /// Joint-name patterns (`*` matches anything) of helper joints to drop, e.g.
    /// `"*Footsteps"`.
    #[serde(default)]
    pub drop_joints: Vec<String>,
    /// Joint-name patterns of dummy roots (outside the body) to fold into their one child.
    #[serde(default = "default_dummy_roots")]
    pub dummy_roots: Vec<String>,
    #[serde(default)]
    pub split: Split,
    /// Labels by path prefix (relative to `--input`); the longest matching prefix wins.
    #[serde(default)]
    pub labels: Vec<Label>,
    /// Captions from file names and the CMU index (src/build/captions.rs).
    #[serde(default)]
    pub captions: CaptionRules,
    /// The `names` pass's nearest-neighbour fallback.
    #[serde(default)]
    pub names: NameOptions,
    /// Input files larger than this many bytes are rejected unread (default 2 GiB).
    #[serde(default = "default_max_file_bytes")]
    pub max_file_bytes: u64,
}

/// A pipeline's `[names]` table.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NameOptions {
    /// A name the rules cannot map takes its nearest vocabulary phrase (MiniLM cosine
    /// similarity) from this similarity up; above 1 turns the fallback off. The default,
    /// 0.82, takes `finger tip` -> `finger` (0.83) and `toe tip` -> `toe` (0.83) and leaves
    /// `face jaw shaper` -> `face jaw` (0.81), `skull` -> `head` (0.72) and `armor` ->
    /// `chest` (0.54) unmapped.
    #[serde(default = "default_nearest")]
    pub nearest_min_similarity: f64,
}

impl Default for NameOptions {
    fn default() -> Self {
        NameOptions {
            nearest_min_similarity: default_nearest(),
        }
    }
}

fn default_nearest() -> f64 {
    0.82
}

/// A pipeline's `[captions]` table.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaptionRules {
    /// Bandai and Labrador file-name captions.
    #[serde(default)]
    pub file_names: bool,
    /// The CMU trial index CSV, relative to `--input` or a folder above it.
    #[serde(default)]
    pub cmu_index: Option<String>,
}

/// How clips are split into train / val / test.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Split {
    /// `hash`: a seeded hash of `raw_path`; `species`: at least one species of every
    /// subset in test (the paper's Truebones rule), then by hash.
    #[serde(default = "default_rule")]
    pub rule: String,
    #[serde(default)]
    pub seed: u64,
    /// Share of files in test.
    #[serde(default = "default_test")]
    pub test: f64,
    /// Share of files in val.
    #[serde(default)]
    pub val: f64,
    /// Corpora (the labels' `corpus`) whose clips all go to test: unseen sources.
    #[serde(default)]
    pub holdout_sources: Vec<String>,
    /// Share of skeletons whose clips all go to test (a seeded hash of each skeleton hash,
    /// so about this share of every species' skeletons, decided per skeleton alone):
    /// unseen skeletons. `test` and `val` split the rest by file.
    #[serde(default)]
    pub holdout_skeletons: f64,
}

impl Default for Split {
    fn default() -> Self {
        Split {
            rule: default_rule(),
            seed: 0,
            test: default_test(),
            val: 0.0,
            holdout_sources: Vec::new(),
            holdout_skeletons: 0.0,
        }
    }
}

/// Subset, species and corpus of the files under a path prefix.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Label {
    #[serde(default)]
    pub prefix: String,
    pub subset: String,
    pub species: String,
    /// The corpus the files come from (e.g. `bandai`): the motions' `corpus` column, what
    /// `uvu eval` reports per source and `split.holdout_sources` names.
    #[serde(default)]
    pub corpus: Option<String>,
    /// The terms of the files under the prefix, as their source states them (the dataset
    /// card lists them).
    #[serde(default)]
    pub license: Option<String>,
}

impl Default for Label {
    /// A file no label covers: subset `other` (which the build then infers from the
    /// skeleton where it can), species `unknown`.
    fn default() -> Self {
        Label {
            prefix: String::new(),
            subset: "other".into(),
            species: "unknown".into(),
            corpus: None,
            license: None,
        }
    }
}

fn default_passes() -> Vec<String> {
    crate::clean::PASSES
        .iter()
        .map(|p| p.name().to_string())
        .collect()
}
fn default_fps() -> f64 {
    30.0
}
fn default_window() -> usize {
    240
}
fn default_min_frames() -> usize {
    16
}
fn default_translation_tolerance() -> f64 {
    1e-3
}
fn default_max_file_bytes() -> u64 {
    crate::fsio::MAX_FILE_BYTES
}
fn default_max_bone() -> f64 {
    0.6
}
fn default_dummy_roots() -> Vec<String> {
    [
        "joint_Root",
        "Bip01",
        "Root",
        "Armature",
        "Reference",
        "World",
    ]
    .map(String::from)
    .to_vec()
}
fn default_rule() -> String {
    "hash".into()
}
fn default_test() -> f64 {
    0.15
}

/// Why a pipeline file cannot be used.
#[derive(Debug, Error)]
pub enum PipelineError {
    #[error(transparent)]
    File(#[from] crate::fsio::FileError),
    #[error("{path}: {err}")]
    Toml { path: String, err: toml::de::Error },
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

/// A pipeline and where it came from.
#[derive(Clone, Debug)]
pub struct LoadedPipeline {
    pub pipeline: Pipeline,
    /// The file name, or `builtin:bvh.toml`.
    pub file: String,
    /// sha256 of the file's text, hex.
    pub sha256: String,
}

/// The generic BVH pipeline, compiled in.
pub const BUILTIN_BVH: &str = include_str!("../../pipelines/bvh.toml");

/// The HumanML3D pipeline, compiled in.
pub const BUILTIN_HUMANML3D: &str = include_str!("../../pipelines/humanml3d.toml");

impl LoadedPipeline {
    /// Reads and checks a pipeline file.
    pub fn load(path: &Path) -> Result<LoadedPipeline, PipelineError> {
        let shown = path.display().to_string();
        Self::parse(&crate::fsio::read_text(path)?, shown)
    }

    /// The built-in pipeline for a source kind.
    pub fn builtin() -> LoadedPipeline {
        Self::parse(BUILTIN_BVH, "builtin:pipelines/bvh.toml".into())
            .expect("the built-in pipeline is valid")
    }

    /// The built-in pipeline of a source kind: `pipelines/SOURCE.toml` for humanml3d,
    /// objaverse and truebones, the BVH one otherwise.
    pub fn builtin_for(source: &str) -> LoadedPipeline {
        let text = match source {
            "humanml3d" => BUILTIN_HUMANML3D,
            "objaverse" => include_str!("../../pipelines/objaverse.toml"),
            "truebones" => include_str!("../../pipelines/truebones.toml"),
            _ => return Self::builtin(),
        };
        Self::parse(text, format!("builtin:pipelines/{source}.toml"))
            .expect("the built-in pipeline is valid")
    }

    fn parse(text: &str, file: String) -> Result<LoadedPipeline, PipelineError> {
        let pipeline: Pipeline = toml::from_str(text).map_err(|err| PipelineError::Toml {
            path: file.clone(),
            err,
        })?;
        pipeline
            .validate()
            .map_err(|message| PipelineError::Invalid {
                path: file.clone(),
                message,
            })?;
        Ok(LoadedPipeline {
            pipeline,
            file,
            sha256: hex(&Sha256::digest(text.as_bytes())),
        })
    }
}

impl Pipeline {
    fn validate(&self) -> Result<(), String> {
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(format!("fps must be > 0, found {}", self.fps));
        }
        if self.window == 0 || self.min_frames == 0 || self.min_frames > self.window {
            return Err("need 0 < min_frames <= window".into());
        }
        for name in &self.passes {
            if crate::clean::pass(name).is_none() {
                return Err(format!(
                    "unknown pass {name:?} (see `uvu passes` for the list)"
                ));
            }
        }
        for l in &self.labels {
            if !SUBSETS.contains(&l.subset.as_str()) {
                return Err(format!(
                    "subset {:?} is not one of {}",
                    l.subset,
                    SUBSETS.join(", ")
                ));
            }
        }
        if !["hash", "species"].contains(&self.split.rule.as_str()) {
            return Err(format!(
                "split rule {:?} is not hash or species",
                self.split.rule
            ));
        }
        let shares = self.split.test + self.split.val;
        if !(0.0..=1.0).contains(&shares) {
            return Err("split.test + split.val must be within 0..1".into());
        }
        if !(0.0..=1.0).contains(&self.split.holdout_skeletons) {
            return Err("split.holdout_skeletons must be within 0..1".into());
        }
        for c in &self.split.holdout_sources {
            if !self.labels.iter().any(|l| l.corpus.as_ref() == Some(c)) {
                return Err(format!(
                    "split.holdout_sources names {c:?}, which no label's corpus is"
                ));
            }
        }
        Ok(())
    }

    /// The licenses its labels state: corpus (else path prefix, else `all files`) -> terms.
    #[must_use]
    pub fn licenses(&self) -> std::collections::BTreeMap<String, String> {
        self.labels
            .iter()
            .filter_map(|l| {
                let key = l.corpus.clone().unwrap_or_else(|| match l.prefix.as_str() {
                    "" => "all files".into(),
                    p => p.into(),
                });
                Some((key, l.license.clone()?))
            })
            .collect()
    }

    /// The label of a file by its path relative to `--input` (`/`-separated).
    #[must_use]
    pub fn label(&self, raw_path: &str) -> Label {
        self.labels
            .iter()
            .filter(|l| raw_path.starts_with(&l.prefix))
            .max_by_key(|l| l.prefix.len())
            .cloned()
            .unwrap_or_default()
    }
}

/// Whether `name` matches `pattern`, where `*` matches any run of characters and the
/// comparison ignores ASCII case.
#[must_use]
pub fn matches(pattern: &str, name: &str) -> bool {
    let (p, n) = (pattern.to_ascii_lowercase(), name.to_ascii_lowercase());
    let parts: Vec<&str> = p.split('*').collect();
    if parts.len() == 1 {
        return p == n;
    }
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if !n.starts_with(first) || !n[first.len()..].ends_with(last) {
        return false;
    }
    let mut rest = &n[first.len()..n.len() - last.len()];
    for part in &parts[1..parts.len() - 1] {
        match rest.find(part) {
            Some(i) => rest = &rest[i + part.len()..],
            None => return false,
        }
    }
    true
}

/// Lower-case hex of bytes.
#[must_use]
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glob_patterns() {
        assert!(matches("*Footsteps", "Bip01_Footsteps"));
        assert!(matches("joint_root", "joint_Root"));
        assert!(matches("a*b*c", "aXXbYYc"));
        assert!(!matches("a*b*c", "aXXc"));
        assert!(!matches("*Footsteps", "Footstep"));
    }

    #[test]
    fn the_builtin_pipeline_has_the_contract_defaults() {
        let p = LoadedPipeline::builtin().pipeline;
        assert_eq!((p.fps, p.window, p.min_frames), (30.0, 240, 16));
        assert_eq!(p.translation_tolerance, 1e-3);
        assert_eq!((p.split.rule.as_str(), p.split.test), ("hash", 0.15));
    }
}
