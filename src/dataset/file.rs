//! One input file through reading, the passes and the windows, to shard rows.

use std::path::Path;

use glam::DVec3;
use sha2::{Digest, Sha256};

use super::captions::Captions;
use crate::clean::config::{Label, Pipeline, hex};
use crate::clean::{self, Clip, window};
use crate::dataset::shards::{MotionRow, RejectRow, SkeletonRow};
use crate::features::theta_from_rotations;
use crate::ingest;

/// What one input became.
pub struct FileResult {
    pub sha256: String,
    pub motions: Vec<MotionRow>,
    /// The cleaned skeletons (also of clips and takes rejected as too short).
    pub skeletons: Vec<SkeletonRow>,
    pub rejects: Vec<RejectRow>,
    pub tail_frames_dropped: u64,
    /// Raw names neither the name rules nor their nearest-neighbour fallback could map.
    pub unmapped: Vec<String>,
    /// Raw names the rules could not map that took their nearest vocabulary phrase.
    pub nearest: Vec<String>,
}

impl FileResult {
    /// An empty result for an input with these bytes' hash.
    #[must_use]
    pub fn new(sha256: String) -> FileResult {
        FileResult {
            sha256,
            motions: Vec::new(),
            skeletons: Vec::new(),
            rejects: Vec::new(),
            tail_frames_dropped: 0,
            unmapped: Vec::new(),
            nearest: Vec::new(),
        }
    }

    /// Adds a reject of input `rel` at `stage`.
    pub fn reject(&mut self, rel: &str, stage: &str, reason: String) {
        self.rejects.push(RejectRow {
            raw_path: rel.to_string(),
            stage: stage.to_string(),
            reason,
        });
    }
}

/// The sha256 of bytes, hex.
#[must_use]
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// The label of a file: the pipeline's; for `truebones`, the species is the first folder
/// of the path (its subset still comes from the labels).
#[must_use]
pub fn labels_of(rel: &str, source: &str, pipeline: &Pipeline) -> Label {
    let mut label = pipeline.label(rel);
    if let Some((folder, _)) = rel.split_once('/')
        && source == "truebones"
    {
        label.species = folder.to_string();
    }
    label
}

/// Reads, cleans and cuts one file (`rel`, relative to `input`): every take of it (FBX
/// stacks, glTF animations; a BVH file is one take), with ids
/// `SOURCE/RELPATH[:TAKE]#WINDOW`. Scene formats are sampled at the pipeline's fps; every
/// window carries the file's caption, if `captions` give one.
#[must_use]
pub fn process_file(
    input: &Path,
    rel: &str,
    source: &str,
    cx: &clean::Context,
    captions: &Captions,
) -> FileResult {
    let pipeline = cx.pipeline;
    let path = input.join(rel);
    let bytes = match crate::fsio::read_file(&path, pipeline.max_file_bytes) {
        Ok(b) => b,
        Err(e) => {
            let mut result = FileResult::new(String::new());
            result.reject(rel, "read", e.reason());
            return result;
        }
    };
    let mut result = FileResult::new(sha256_hex(&bytes));
    // A BVH file's frames that `resample` drops are checked, not converted (clip_of).
    let step = |frame_time_s: f64| {
        clean::frame_step(crate::motion::nominal_fps(1.0 / frame_time_s), pipeline)
    };
    let takes = match ingest::read_bytes_every(&path, &bytes, Some(pipeline.fps), step) {
        Ok(t) => t,
        Err(e) => {
            result.reject(rel, "read", e.reason());
            return result;
        }
    };
    let label = labels_of(rel, source, pipeline);
    let split = split_of(rel, &label.subset, &label.species, pipeline);
    let stem = rel.rsplit_once('.').map_or(rel, |(s, _)| s);
    let caption: Vec<String> = captions.caption(rel).into_iter().collect();
    for (take, step) in takes {
        let (name, reason_prefix) = match &take.name {
            Some(t) => (format!("{stem}:{t}"), format!("take {t}: ")),
            None => (stem.to_string(), String::new()),
        };
        let mut clip = match step {
            1 => clean::clip_of(&take.motion, pipeline),
            m => clean::clip_every(&take.motion, m),
        };
        if let Err((stage, why)) = clean::run(&mut clip, cx) {
            result.reject(rel, stage, format!("{reason_prefix}{}", why.0));
            continue;
        }
        let meta = ClipMeta {
            source,
            rel,
            name: &name,
            label: &label,
            split: &split,
            reason_prefix: &reason_prefix,
            texts: &|_, _| caption.clone(),
        };
        add_windows(&clip, &meta, pipeline, &mut result);
    }
    result
}

/// Where the windows of one cleaned clip go and what they carry.
pub struct ClipMeta<'a> {
    pub source: &'a str,
    /// The input, relative to `--input` (`raw_path`).
    pub rel: &'a str,
    /// RELPATH of the ids: the raw path without extension, or HumanML3D's clip name.
    pub name: &'a str,
    /// Subset, species and corpus.
    pub label: &'a Label,
    /// The file's split (held-out skeletons and corpora go to test instead).
    pub split: &'a str,
    /// Put before a reject's reason (e.g. `000123: `) where an input holds several clips.
    pub reason_prefix: &'a str,
    /// The texts of the window at clip frame `start` with `frames` frames.
    pub texts: &'a dyn Fn(usize, usize) -> Vec<String>,
}

/// Cuts a cleaned clip into windows and adds their rows, its skeleton and its unmapped
/// names to `result` (or its reject when it is too short).
pub fn add_windows(clip: &Clip, meta: &ClipMeta, pipeline: &Pipeline, result: &mut FileResult) {
    let label = meta.label;
    let (subset, species) = match label.subset.as_str() {
        "other" => infer_subset(&clip.canonical, &clip.parents, &clip.offsets)
            .unwrap_or(("other", &label.species)),
        subset => (subset, label.species.as_str()),
    };
    let mut skeleton = skeleton_row(clip, subset, species);
    let corpus = label.corpus.as_deref();
    skeleton.held_out = held_out(corpus, &proportions(clip), pipeline).map(str::to_string);
    let split = if skeleton.held_out.is_some() {
        "test"
    } else {
        meta.split
    };
    result
        .unmapped
        .extend(clip.unmapped.iter().map(|&j| clip.names[j].clone()));
    if clip.passes.iter().any(|p| p == "names") {
        let rules = crate::clean::names::NameRules::builtin();
        result.nearest.extend(
            (0..clip.joints())
                .filter(|j| !clip.unmapped.contains(j))
                .filter(|&j| rules.canonical(&clip.names[j]).is_none())
                .map(|j| clip.names[j].clone()),
        );
    }
    match window::cut(clip, pipeline.window, pipeline.min_frames) {
        Err(why) => result.reject(
            meta.rel,
            "window",
            format!("{}{}", meta.reason_prefix, why.0),
        ),
        Ok((windows, dropped)) => {
            result.tail_frames_dropped += dropped as u64;
            for (w, c) in windows.iter().enumerate() {
                let (theta, start, content_hash) = theta_row(c, &skeleton.skeleton);
                result.motions.push(MotionRow {
                    id: format!("{}/{}#{w}", meta.source, meta.name),
                    source: meta.source.to_string(),
                    corpus: corpus.map(str::to_string),
                    subset: subset.to_string(),
                    species: species.to_string(),
                    split: split.to_string(),
                    skeleton: skeleton.skeleton.clone(),
                    fps: c.fps(),
                    frames: c.frames as i64,
                    joints: c.joints() as i64,
                    theta,
                    start_position: start,
                    texts: (meta.texts)(w * pipeline.window, c.frames),
                    raw_path: meta.rel.to_string(),
                    raw_start_frame: c.raw_start_frame as i64,
                    raw_sha256: result.sha256.clone(),
                    passes: clip.passes.clone(),
                    duplicate_of: None,
                    diameter_raw: c.diameter_raw,
                    content_hash,
                    augmented_from: None,
                    augmentation: None,
                });
            }
        }
    }
    result.skeletons.push(skeleton);
}

/// The function of the clips' `content_hash`, recorded in `build.json`: a build resumes and
/// merges only chunks hashed the same way (before it, sha256).
pub const CONTENT_HASH: &str = "xxh3-128";

/// A clip's Theta (flattened), start position and content hash (the 128-bit xxh3, 32 hex
/// chars, of the skeleton hash, Theta's bytes and the start position: the dedupe key;
/// `CONTENT_HASH`).
#[must_use]
pub fn theta_row(c: &Clip, skeleton: &str) -> (Vec<f32>, [f64; 3], String) {
    let n = c.joints();
    let roots: Vec<DVec3> = c.translations.iter().step_by(n).copied().collect();
    let theta = theta_from_rotations(n, &c.rotations, &roots);
    let start = theta.start_position.to_array();
    let mut h = xxhash_rust::xxh3::Xxh3::new();
    h.update(skeleton.as_bytes());
    h.update(bytemuck::cast_slice(&theta.values));
    for v in start {
        h.update(&v.to_le_bytes());
    }
    (theta.values, start, format!("{:032x}", h.digest128()))
}

/// The skeleton row of a cleaned clip; its hash covers canonical names, parents and
/// offsets rounded to 1e-6 (16 hex chars of a sha256). A root's OFFSET is zero in the row
/// and the hash (`bone_offsets`).
#[must_use]
pub fn skeleton_row(clip: &Clip, subset: &str, species: &str) -> SkeletonRow {
    let parents: Vec<i32> = clip
        .parents
        .iter()
        .map(|p| p.map_or(-1, |p| p as i32))
        .collect();
    let offsets = bone_offsets(clip);
    let mut h = Sha256::new();
    for (j, name) in clip.canonical.iter().enumerate() {
        h.update(name.as_bytes());
        h.update([0]);
        h.update(parents[j].to_le_bytes());
        for v in offsets[j].to_array() {
            h.update(((v * 1e6).round() as i64).to_le_bytes());
        }
    }
    SkeletonRow {
        skeleton: hex(&h.finalize()[..8]),
        names: clip.names.clone(),
        canonical_names: clip.canonical.clone(),
        parents,
        offsets: offsets
            .iter()
            .flat_map(|o| o.to_array().map(|v| v as f32))
            .collect(),
        diameter_raw: clip.diameter_raw,
        subset: subset.to_string(),
        species: species.to_string(),
        rotation_orders: clip.orders.iter().map(|o| o.name()).collect(),
        end_site_parents: clip.end_sites.iter().map(|e| e.parent as i32).collect(),
        end_site_offsets: clip
            .end_sites
            .iter()
            .flat_map(|e| e.offset.to_array().map(|v| v as f32))
            .collect(),
        name_embeddings: Vec::new(),
        held_out: None,
    }
}

/// What a skeleton is whatever its rest pose: a hash of its canonical names, parents and
/// bone lengths rounded to 1e-4 (16 hex chars of a sha256). The held-out skeletons are
/// chosen by it, so a pass that turns the rest pose (`canonical_rest`) keeps the split.
#[must_use]
pub fn proportions(clip: &Clip) -> String {
    let mut h = Sha256::new();
    for (j, (name, offset)) in clip.canonical.iter().zip(bone_offsets(clip)).enumerate() {
        h.update(name.as_bytes());
        h.update([0]);
        h.update(clip.parents[j].map_or(-1, |p| p as i64).to_le_bytes());
        h.update(((offset.length() * 1e4).round() as i64).to_le_bytes());
    }
    hex(&h.finalize()[..8])
}

/// The clip's offsets with a root's set to zero: its position channels replace its OFFSET
/// (CONTRACTS.md, BVH semantics) and Theta holds its path (the start position too), so it
/// says where a file put the rig, not what the rig is. Two files of one rig that differ
/// only there (the MANN dog captures do) are one skeleton.
fn bone_offsets(clip: &Clip) -> Vec<DVec3> {
    clip.offsets
        .iter()
        .zip(&clip.parents)
        .map(|(o, p)| if p.is_some() { *o } else { DVec3::ZERO })
        .collect()
}

/// The subset (and species, where it follows) of a cleaned skeleton that no label names,
/// from its canonical joint names and rest pose: a `Head` (or a `Neck`), `LeftFoot` and
/// `RightFoot` (and a `Hips` or the root) are needed; with a joint named `Tail...`, or with
/// the angle between hips-to-head and hips-to-feet (the feet's mean) under 135 degrees, it
/// is a `quadruped` (a head ahead of the body), else (the head on the far side of the hips
/// from the feet) a `human`. None where the names are missing: the subset stays `other`.
#[must_use]
pub fn infer_subset(
    canonical: &[String],
    parents: &[Option<usize>],
    offsets: &[DVec3],
) -> Option<(&'static str, &'static str)> {
    let find = |name: &str| canonical.iter().position(|n| n == name);
    let head = find("Head").or_else(|| find("Neck"))?;
    let (left, right) = (find("LeftFoot")?, find("RightFoot")?);
    let hips = find("Hips").unwrap_or(0);
    let mut rest = vec![DVec3::ZERO; parents.len()];
    for (j, p) in parents.iter().enumerate() {
        if let Some(p) = *p {
            rest[j] = rest[p] + offsets[j];
        }
    }
    let up = rest[head] - rest[hips];
    let down = (rest[left] + rest[right]) / 2.0 - rest[hips];
    let angle = up.angle_between(down).to_degrees();
    let tail = canonical.iter().any(|n| n.starts_with("Tail"));
    if tail || angle < 135.0 {
        Some(("quadruped", "unknown"))
    } else {
        Some(("human", "human"))
    }
}

/// Why a skeleton's clips are held out (all in test), if they are: its `corpus` is one of
/// the split's `holdout_sources`, or its `key` (its [`proportions`]; seeded) falls in the
/// `holdout_skeletons` share.
#[must_use]
pub fn held_out(corpus: Option<&str>, key: &str, pipeline: &Pipeline) -> Option<&'static str> {
    let s = &pipeline.split;
    if corpus.is_some_and(|c| s.holdout_sources.iter().any(|h| h == c)) {
        Some("corpus")
    } else if unit(s.seed, &format!("skeleton:{key}")) < s.holdout_skeletons {
        Some("skeleton")
    } else {
        None
    }
}

/// A seeded hash of `key` in [0, 1).
fn unit(seed: u64, key: &str) -> f64 {
    let d = Sha256::digest(format!("{seed}:{key}").as_bytes());
    u64::from_le_bytes(d[..8].try_into().expect("8 bytes")) as f64 / 2f64.powi(64)
}

/// The split of a file: a seeded hash of its path (so windows never straddle splits); under
/// the `species` rule, one species of every subset (the lowest seeded hash among the
/// pipeline's labels) goes to test whole.
#[must_use]
pub fn split_of(rel: &str, subset: &str, species: &str, pipeline: &Pipeline) -> String {
    let s = &pipeline.split;
    let unit = |key: &str| unit(s.seed, key);
    if s.rule == "species" {
        let test_species = pipeline
            .labels
            .iter()
            .filter(|l| l.subset == subset)
            .min_by(|a, b| unit(&a.species).total_cmp(&unit(&b.species)))
            .map(|l| l.species.as_str());
        if test_species == Some(species) {
            return "test".into();
        }
    }
    let u = unit(rel);
    if u < s.test {
        "test".into()
    } else if u < s.test + s.val {
        "val".into()
    } else {
        "train".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clean::config::LoadedPipeline;

    #[test]
    fn hash_splits_are_about_85_15_and_stable() {
        let p = LoadedPipeline::builtin().pipeline;
        let splits: Vec<String> = (0..2000)
            .map(|i| split_of(&format!("dir/file{i}.bvh"), "human", "human", &p))
            .collect();
        let test = splits.iter().filter(|s| *s == "test").count();
        assert!((240..360).contains(&test), "{test} of 2000 in test");
        assert_eq!(split_of("dir/file7.bvh", "human", "human", &p), splits[7]);
    }

    #[test]
    fn proportions_do_not_change_with_the_rest_pose() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/samples/cmu_02_01_walk.bvh");
        let motion = ingest::bvh::read_file(path.as_ref()).unwrap().motion;
        let mut p = LoadedPipeline::builtin().pipeline;
        let cleaned = |p: &Pipeline| {
            let mut clip = Clip::from_motion(&motion);
            clean::run(&mut clip, &clean::Context::new(p)).unwrap();
            clip
        };
        let canonical = cleaned(&p);
        p.passes.retain(|name| name != "canonical_rest");
        let own = cleaned(&p);
        assert_ne!(canonical.offsets, own.offsets);
        assert_eq!(proportions(&canonical), proportions(&own));
        let mut longer = own.clone();
        longer.offsets[3] *= 1.1;
        assert_ne!(proportions(&longer), proportions(&own));
        // Where a file puts the rig (the root's OFFSET) is not part of what the rig is.
        let mut moved = own.clone();
        moved.offsets[0] += DVec3::new(1.1, 0.6, 4.4);
        assert_eq!(proportions(&moved), proportions(&own));
        let (row, moved_row) = (skeleton_row(&own, "", ""), skeleton_row(&moved, "", ""));
        assert_eq!(row.skeleton, moved_row.skeleton);
        assert_eq!(moved_row.offsets[..3], [0.0; 3]);
        assert_ne!(row.skeleton, skeleton_row(&longer, "", "").skeleton);
    }

    #[test]
    fn held_out_sources_and_a_share_of_skeletons_go_to_test() {
        let mut p = LoadedPipeline::builtin().pipeline;
        p.split.holdout_sources = vec!["zoo".into()];
        p.split.holdout_skeletons = 0.3;
        let skeleton = |i: usize| format!("{i:016x}");
        assert!((0..100).all(|i| held_out(Some("zoo"), &skeleton(i), &p) == Some("corpus")));
        let held = (0..2000)
            .filter(|&i| held_out(Some("farm"), &skeleton(i), &p) == Some("skeleton"))
            .count();
        assert!(
            (500..700).contains(&held),
            "{held} of 2000 skeletons held out"
        );
        assert_eq!(
            held_out(None, &skeleton(7), &p),
            held_out(Some("x"), &skeleton(7), &p)
        );
        p.split.holdout_skeletons = 0.0;
        assert!((0..100).all(|i| held_out(Some("farm"), &skeleton(i), &p).is_none()));
    }

    #[test]
    fn the_species_rule_puts_one_species_of_every_subset_in_test() {
        let mut p = LoadedPipeline::builtin().pipeline;
        p.split.rule = "species".into();
        p.labels = ["dog", "cat", "horse", "eagle", "crow"]
            .iter()
            .map(|s| Label {
                prefix: format!("{s}/"),
                subset: if ["eagle", "crow"].contains(s) {
                    "flying"
                } else {
                    "quadruped"
                }
                .into(),
                species: (*s).into(),
                corpus: None,
                license: None,
            })
            .collect();
        for subset in ["quadruped", "flying"] {
            let whole_test: Vec<&Label> = p
                .labels
                .iter()
                .filter(|l| l.subset == subset)
                .filter(|l| {
                    (0..50).all(|i| {
                        split_of(&format!("{}f{i}.bvh", l.prefix), &l.subset, &l.species, &p)
                            == "test"
                    })
                })
                .collect();
            assert_eq!(whole_test.len(), 1, "{subset}");
        }
    }
}
