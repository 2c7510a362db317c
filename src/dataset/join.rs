//! `uvu merge` of complete dataset folders: builds of other sources or inputs, and the
//! outputs of `uvu augment`, joined into one dataset. Each input's motion shards are
//! linked (or copied) in order (renumbered), a clip whose motion (content hash) an earlier
//! one has becomes a reject `duplicate of ID` (its shard rewritten without it), skeletons
//! are unioned by hash, rejects concatenated, and manifest.json says which folders were
//! joined.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use super::build::{BuildError, Dedupe, Summary, read_json, write_json};
use super::manifest::{Manifest, PipelineRef};
use super::shards::{self, RejectRow, SCHEMA_VERSION, SkeletonRow};

/// Joins the dataset folders `data` (each with manifest.json, of this schema version) into
/// `out` (none of them; what it holds is replaced only with `force`).
pub fn join(data: &[PathBuf], out: &Path, force: bool) -> Result<Summary, BuildError> {
    let started = std::time::Instant::now();
    let manifests: Vec<Manifest> = data
        .iter()
        .map(|d| read_json(&d.join("manifest.json")))
        .collect::<Result<_, _>>()?;
    for (d, m) in data.iter().zip(&manifests) {
        if m.schema_version != SCHEMA_VERSION {
            return Err(BuildError::Invalid(format!(
                "{}: schema version {}, this uvu joins version {SCHEMA_VERSION}: rebuild it",
                d.display(),
                m.schema_version
            )));
        }
    }
    let shard_paths: Vec<Vec<PathBuf>> = data
        .iter()
        .map(|d| super::motion_shards(d))
        .collect::<Result<_, _>>()?;
    let inputs: Vec<&Path> = data.iter().map(PathBuf::as_path).collect();
    super::prepare_out(out, &inputs, force)?;
    let mut dedupe = Dedupe::default();
    let mut ids: BTreeSet<String> = BTreeSet::new();
    let mut skeletons: BTreeMap<String, SkeletonRow> = BTreeMap::new();
    let mut rejects: Vec<RejectRow> = Vec::new();
    let mut summary = Summary::default();
    let mut written = Vec::new();
    for ((d, m), paths) in data.iter().zip(&manifests).zip(&shard_paths) {
        summary.inputs += m.inputs;
        for path in paths {
            let kept = dedupe.shard(path, out, &mut written, &mut summary, &mut rejects)?;
            if kept.is_empty() {
                super::write_split_shards(out, Vec::new(), &mut written)?;
            }
            for row in &kept {
                if !ids.insert(row.id.clone()) {
                    return Err(BuildError::Invalid(format!(
                        "{}: clip id {} is in an earlier --data folder with other motion: \
                         the datasets cannot share ids (build them with other --source or \
                         input folder names)",
                        d.display(),
                        row.id
                    )));
                }
            }
        }
        for s in shards::read_skeletons(&d.join("skeletons.parquet"))? {
            skeletons.entry(s.skeleton.clone()).or_insert(s);
        }
        rejects.extend(shards::read_rejects(&d.join("rejects.parquet"))?);
    }
    rejects.sort();
    summary.count_rejects(&rejects);
    summary.skeletons = skeletons.len();
    let skeletons: Vec<SkeletonRow> = skeletons.into_values().collect();
    shards::write_skeletons(&out.join("skeletons.parquet"), &skeletons)?;
    shards::write_rejects(&out.join("rejects.parquet"), &rejects)?;
    let unique = |f: fn(&Manifest) -> String| -> Vec<String> {
        let set: BTreeSet<String> = manifests.iter().map(f).collect();
        set.into_iter().collect()
    };
    let shas = unique(|m| m.pipeline.sha256.clone());
    let pipeline = PipelineRef {
        file: unique(|m| m.pipeline.file.clone()).join(" + "),
        sha256: match shas.as_slice() {
            [one] => one.clone(),
            many => super::file::sha256_hex(many.join("\n").as_bytes()),
        },
    };
    let manifest = Manifest {
        joined: Some(data.iter().map(|d| d.display().to_string()).collect()),
        licenses: Some(
            manifests
                .iter()
                .filter_map(|m| m.licenses.clone())
                .flatten()
                .collect(),
        )
        .filter(|l: &std::collections::BTreeMap<String, String>| !l.is_empty()),
        ..Manifest::of(
            &summary,
            unique(|m| m.source.clone()).join("+"),
            pipeline,
            written,
            dedupe.counts,
        )
    };
    write_json(&out.join("manifest.json"), &manifest)?;
    super::card::write(out, &manifest)?;
    summary.seconds = started.elapsed().as_secs_f64();
    Ok(summary)
}
