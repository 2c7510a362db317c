//! `uvu augment`'s driver: every clip of a dataset folder through
//! [`crate::augment::variants`], written as a dataset folder of its own.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use rayon::prelude::*;

use super::manifest::{AugmentRecord, Counts, Manifest};
use crate::augment::{AugmentOptions, variants};
use crate::dataset::build::{BuildError, Summary, read_json, skeleton_row, theta_row, write_json};
use crate::dataset::shards::{self, MotionRow, RejectRow, SkeletonRow};
use crate::dataset::{clip_of, motion_shards};
use crate::progress::Progress;

/// What one source clip became.
struct Made {
    motions: Vec<MotionRow>,
    skeletons: Vec<SkeletonRow>,
    rejects: Vec<RejectRow>,
    /// The rejects' stages and reasons without the clip id, for the summary.
    skipped: Vec<(String, String)>,
}

fn augment_row(
    row: &MotionRow,
    skeletons: &HashMap<String, SkeletonRow>,
    opts: &AugmentOptions,
) -> Made {
    let mut made = Made {
        motions: Vec::new(),
        skeletons: Vec::new(),
        rejects: Vec::new(),
        skipped: Vec::new(),
    };
    let (variants, skipped) = match skeletons.get(&row.skeleton) {
        Some(s) => variants(&clip_of(row, s), &row.id, opts),
        None => (
            Vec::new(),
            vec![(
                "augment".to_string(),
                "its skeleton is not in skeletons.parquet".to_string(),
            )],
        ),
    };
    for v in variants {
        let skeleton = skeleton_row(&v.clip, &row.subset, &row.species);
        let (theta, start, content_hash) = theta_row(&v.clip, &skeleton.skeleton);
        made.motions.push(MotionRow {
            id: format!("{}+{}#{}", row.id, v.kind, v.n),
            skeleton: skeleton.skeleton.clone(),
            joints: v.clip.joints() as i64,
            theta,
            start_position: start,
            content_hash,
            augmented_from: Some(row.id.clone()),
            augmentation: Some(v.augmentation.to_string()),
            ..row.clone()
        });
        made.skeletons.push(skeleton);
    }
    for (stage, why) in &skipped {
        made.rejects.push(RejectRow {
            raw_path: row.raw_path.clone(),
            stage: stage.clone(),
            reason: format!("{}: {why}", row.id),
        });
    }
    made.skipped = skipped;
    made
}

/// Augments every clip of the dataset `data` and writes the augmented clips as a dataset
/// folder `out`: `motions-NNNNN.parquet` (one per source shard, same name),
/// `skeletons.parquet` (the new skeletons), `rejects.parquet` (the variants that could
/// not be made, stage = kind, reason naming the source clip) and `manifest.json`.
pub fn augment(
    data: &Path,
    out: &Path,
    opts: &AugmentOptions,
    force: bool,
    progress: &dyn Progress,
) -> Result<Summary, BuildError> {
    let started = std::time::Instant::now();
    crate::fsio::check_out_dir(out, &[data])?;
    let skeletons: HashMap<String, SkeletonRow> =
        shards::read_skeletons(&data.join("skeletons.parquet"))?
            .into_iter()
            .map(|s| (s.skeleton.clone(), s))
            .collect();
    let source: Manifest = read_json(&data.join("manifest.json"))?;
    super::prepare_out(out, &[data], force)?;
    progress.set_total(source.clips as u64);
    let mut summary = Summary::default();
    let mut new_skeletons: BTreeMap<String, SkeletonRow> = BTreeMap::new();
    let mut rejects = Vec::new();
    let mut counts = Counts::default();
    let mut written: Vec<String> = Vec::new();
    for path in motion_shards(data)? {
        let rows = shards::read_motions(&path)?;
        summary.inputs += rows.len();
        let made: Vec<Made> = rows
            .par_iter()
            .map(|row| {
                let m = augment_row(row, &skeletons, opts);
                progress.advance(1);
                m
            })
            .collect();
        let mut motions = Vec::new();
        for m in made {
            for r in &m.motions {
                counts.add(r);
                summary.frames += r.frames as u64;
                summary.hours += r.frames as f64 / r.fps / 3600.0;
            }
            motions.extend(m.motions);
            for s in m.skeletons {
                new_skeletons.entry(s.skeleton.clone()).or_insert(s);
            }
            rejects.extend(m.rejects);
            for (stage, why) in m.skipped {
                *summary
                    .rejects_by_reason
                    .entry(stage)
                    .or_default()
                    .entry(why)
                    .or_default() += 1;
            }
        }
        summary.clips += motions.len();
        super::write_split_shards(out, motions, &mut written)?;
    }
    crate::dataset::build::remove_stale_shards(out, &written)?;
    rejects.sort();
    summary.rejects = rejects.len();
    summary.skeletons = new_skeletons.len();
    let mut new_skeletons: Vec<SkeletonRow> = new_skeletons.into_values().collect();
    crate::dataset::build::embed_names_or_warn(
        &mut new_skeletons,
        &crate::model::text::nearest_names(),
        None,
        &mut summary,
    );
    shards::write_skeletons(&out.join("skeletons.parquet"), &new_skeletons)?;
    shards::write_rejects(&out.join("rejects.parquet"), &rejects)?;
    let manifest = Manifest {
        augmented_from: Some(data.display().to_string()),
        augment: Some(AugmentRecord {
            rest_pose: opts.rest_pose,
            mirror: opts.mirror,
            topology: opts.topology,
            seed: opts.seed,
        }),
        licenses: source.licenses.clone(),
        ..Manifest::of(&summary, source.source, source.pipeline, written, counts)
    };
    write_json(&out.join("manifest.json"), &manifest)?;
    super::card::write(out, &manifest)?;
    summary.seconds = started.elapsed().as_secs_f64();
    Ok(summary)
}
