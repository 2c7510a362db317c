//! manifest.json (CONTRACTS.md "Shards"): one typed struct, written by `uvu build` / `uvu
//! merge` and `uvu augment`, read back by `uvu augment`.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::build::Summary;
use super::shards::SCHEMA_VERSION;
use crate::clean::names_pass::Nearest;

/// manifest.json.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`super::shards::SCHEMA_VERSION`] of the files beside it.
    pub schema_version: u32,
    pub uvu_version: String,
    /// The `--source` of the build.
    pub source: String,
    pub pipeline: PipelineRef,
    /// `uvu augment`: the dataset folder the clips were made from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub augmented_from: Option<String>,
    /// `uvu augment`: what was made of each clip.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub augment: Option<AugmentRecord>,
    pub inputs: usize,
    pub clips: usize,
    pub rejects: usize,
    pub skeletons: usize,
    pub frames: u64,
    pub hours: f64,
    /// The motion shards, in order (one split each).
    pub shards: Vec<String>,
    /// The terms of the sources, as the pipeline's labels state them: corpus (or path
    /// prefix) -> license; the dataset card lists them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub licenses: Option<std::collections::BTreeMap<String, String>>,
    pub counts: Counts,
    /// `uvu merge` of complete datasets: the folders joined, in order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joined: Option<Vec<String>>,
    /// A build: frames dropped after the last window (fewer than the shortest clip).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tail_frames_dropped: Option<u64>,
    /// A build: raw names neither the rules nor the nearest phrase could map, and in how
    /// many files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unmapped_names: Option<BTreeMap<String, usize>>,
    /// A build: raw names mapped by their nearest vocabulary phrase.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nearest_names: Option<BTreeMap<String, Nearest>>,
}

impl Manifest {
    /// The manifest of a dataset folder whose files `summary` counts (nothing of a build's
    /// names or of `uvu augment` yet).
    #[must_use]
    pub fn of(
        summary: &Summary,
        source: String,
        pipeline: PipelineRef,
        shards: Vec<String>,
        counts: Counts,
    ) -> Manifest {
        Manifest {
            schema_version: SCHEMA_VERSION,
            uvu_version: env!("CARGO_PKG_VERSION").to_string(),
            source,
            pipeline,
            augmented_from: None,
            augment: None,
            joined: None,
            inputs: summary.inputs,
            clips: summary.clips,
            rejects: summary.rejects,
            skeletons: summary.skeletons,
            frames: summary.frames,
            hours: summary.hours,
            shards,
            licenses: None,
            counts,
            tail_frames_dropped: None,
            unmapped_names: None,
            nearest_names: None,
        }
    }
}

/// The pipeline file of a build and the sha256 of its text.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PipelineRef {
    pub file: String,
    pub sha256: String,
}

/// The options of `uvu augment`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AugmentRecord {
    pub rest_pose: usize,
    pub mirror: bool,
    pub topology: usize,
    pub seed: u64,
}

/// Clip counts per source, subset and split.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    pub source: BTreeMap<String, usize>,
    pub subset: BTreeMap<String, usize>,
    pub split: BTreeMap<String, usize>,
}

impl Counts {
    pub fn add(&mut self, row: &super::shards::MotionRow) {
        *self.source.entry(row.source.clone()).or_default() += 1;
        *self.subset.entry(row.subset.clone()).or_default() += 1;
        *self.split.entry(row.split.clone()).or_default() += 1;
    }
}
