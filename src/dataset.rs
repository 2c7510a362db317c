//! Reading a built dataset folder: statistics (polars) and clip export.

use std::path::{Path, PathBuf};

use glam::DVec3;
use polars::prelude::*;

use crate::build::BuildError;
use crate::clean::Clip;
use crate::features::Theta;
use crate::motion::Motion;
use crate::rotation::EulerOrder;
use crate::shards::{self, MotionRow, ShardError, SkeletonRow};
use crate::skeleton::EndSite;

/// The motion shards of a dataset folder, sorted.
pub fn motion_shards(data: &Path) -> Result<Vec<PathBuf>, BuildError> {
    let entries = std::fs::read_dir(data).map_err(|err| BuildError::Io {
        path: data.display().to_string(),
        err,
    })?;
    let mut out: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("motions-") && n.ends_with(".parquet"))
        })
        .collect();
    out.sort();
    if out.is_empty() {
        return Err(BuildError::Invalid(format!(
            "{}: no motions-*.parquet: not a dataset folder (run `uvu build` first)",
            data.display()
        )));
    }
    Ok(out)
}

fn shard_err(path: &Path) -> impl Fn(PolarsError) -> BuildError + '_ {
    move |err| {
        BuildError::Shard(ShardError::Polars {
            path: path.display().to_string(),
            err,
        })
    }
}

/// The statistics tables of `uvu stats`.
pub struct Stats {
    /// Clips, frames, hours, skeletons and mean joints per subset.
    pub by_subset: DataFrame,
    /// Clips, frames and hours per source, subset and split.
    pub by_source_subset_split: DataFrame,
    /// Rejects per stage and reason.
    pub rejects: DataFrame,
}

/// Computes the statistics of a dataset folder.
pub fn stats(data: &Path) -> Result<Stats, BuildError> {
    let cols = [
        "source", "subset", "split", "frames", "fps", "skeleton", "joints",
    ];
    let mut frames = Vec::new();
    for path in motion_shards(data)? {
        frames.push(shards::read_parquet(&path, Some(&cols))?.lazy());
    }
    let motions = concat(frames, UnionArgs::default()).map_err(shard_err(data))?;
    let hours = (col("frames").cast(DataType::Float64) / col("fps")).sum() / lit(3600.0);
    let by_subset = motions
        .clone()
        .group_by([col("subset")])
        .agg([
            len().alias("clips"),
            col("frames").sum().alias("frames"),
            hours.clone().alias("hours"),
            col("skeleton").n_unique().alias("skeletons"),
            col("joints").mean().alias("mean_joints"),
        ])
        .sort(["subset"], SortMultipleOptions::default())
        .collect()
        .map_err(shard_err(data))?;
    let by_source_subset_split = motions
        .group_by([col("source"), col("subset"), col("split")])
        .agg([
            len().alias("clips"),
            col("frames").sum().alias("frames"),
            hours.alias("hours"),
        ])
        .sort(
            ["source", "subset", "split"],
            SortMultipleOptions::default(),
        )
        .collect()
        .map_err(shard_err(data))?;
    let rejects_path = data.join("rejects.parquet");
    let rejects = shards::read_parquet(&rejects_path, None)?
        .lazy()
        .group_by([col("stage"), col("reason")])
        .agg([len().alias("count")])
        .sort(
            ["count", "stage", "reason"],
            SortMultipleOptions::default().with_order_descending_multi([true, false, false]),
        )
        .collect()
        .map_err(shard_err(&rejects_path))?;
    Ok(Stats {
        by_subset,
        by_source_subset_split,
        rejects,
    })
}

/// A clip row and its skeleton row as a clip in diameter units (only the root translates).
#[must_use]
pub fn clip_of(row: &MotionRow, s: &SkeletonRow) -> Clip {
    let j = s.parents.len();
    let (parents, offsets) = s.geometry();
    let end_offsets = crate::shards::vec3s(&s.end_site_offsets);
    let theta = Theta {
        frames: row.frames as usize,
        joints: j,
        values: row.theta.clone(),
        start_position: DVec3::from_array(row.start_position),
    };
    let rest = Clip {
        names: s.names.clone(),
        canonical: s.canonical_names.clone(),
        unmapped: Vec::new(),
        parents,
        offsets,
        orders: s
            .rotation_orders
            .iter()
            .map(|o| {
                EulerOrder::ALL
                    .into_iter()
                    .find(|e| e.name() == *o)
                    .unwrap_or(EulerOrder::ZXY)
            })
            .collect(),
        end_sites: s
            .end_site_parents
            .iter()
            .enumerate()
            .map(|(i, &p)| EndSite {
                parent: p as usize,
                offset: end_offsets[i],
            })
            .collect(),
        moving: Vec::new(),
        frame_time_s: 0.0,
        frames: 0,
        rotations: Vec::new(),
        translations: Vec::new(),
        raw_start_frame: 0,
        raw_step: 1.0,
        diameter_raw: row.diameter_raw,
        passes: row.passes.clone(),
    };
    Clip {
        raw_start_frame: row.raw_start_frame as usize,
        ..rest.with_theta(&theta, 1.0 / row.fps)
    }
}

/// A clip row and its skeleton row as a motion in diameter units, raw or canonical joint
/// names, only the root with position channels.
#[must_use]
pub fn clip_motion(row: &MotionRow, s: &SkeletonRow, canonical_names: bool) -> Motion {
    clip_of(row, s).to_motion(canonical_names)
}

/// One clip of a dataset as a motion in diameter units (its skeleton's diameter is 1),
/// raw or canonical joint names, only the root with position channels.
pub fn export_clip(data: &Path, id: &str, canonical_names: bool) -> Result<Motion, BuildError> {
    for path in motion_shards(data)? {
        let ids = shards::read_parquet(&path, Some(&["id"]))?;
        let hit = ids
            .column("id")
            .and_then(|c| c.str().cloned())
            .map_err(shard_err(&path))?
            .iter()
            .position(|v| v == Some(id));
        let Some(index) = hit else { continue };
        let row = shards::read_motions(&path)?.swap_remove(index);
        let skeletons = shards::read_skeletons(&data.join("skeletons.parquet"))?;
        let s = skeletons
            .iter()
            .find(|s| s.skeleton == row.skeleton)
            .ok_or_else(|| {
                BuildError::Invalid(format!(
                    "skeleton {} of clip {id} is not in skeletons.parquet",
                    row.skeleton
                ))
            })?;
        return Ok(clip_motion(&row, s, canonical_names));
    }
    Err(BuildError::Invalid(format!(
        "{}: no clip {id:?} (ids look like bvh/PATH/WITHOUT/EXTENSION#0)",
        data.display()
    )))
}
