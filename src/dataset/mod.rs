//! Dataset folders (CONTRACTS.md "Shards"): the Parquet rows ([`shards`]), the build
//! driver and merge ([`build`], one input file in [`file`], the HumanML3D source in
//! [`humanml3d`], captions from file names in [`captions`]), `uvu augment`'s driver
//! ([`augment`]), and reading a built folder back: statistics and clip export (here).

pub mod augment;
pub mod build;
pub mod captions;
pub mod card;
mod file;
pub use file::infer_subset;
pub mod humanml3d;
pub mod humanml3d_export;
pub mod join;
pub mod manifest;
pub mod shards;

use std::path::{Path, PathBuf};

use glam::DVec3;
use polars::prelude::*;

use crate::clean::Clip;
use crate::dataset::build::BuildError;
use crate::features::Theta;
use crate::motion::Motion;
use crate::rotation::EulerOrder;
use crate::skeleton::EndSite;
use shards::{MotionRow, ShardError, SkeletonRow};

/// Whether `name` is a file a dataset folder is made of (what `--force` replaces).
fn is_dataset_file(name: &str) -> bool {
    matches!(
        name,
        "manifest.json"
            | "build.json"
            | "skeletons.parquet"
            | "rejects.parquet"
            | ".chunks"
            | "README.md"
    ) || (name.starts_with("motions-") && name.ends_with(".parquet"))
}

/// Readies the output folder of a command that reads `inputs`
/// ([`crate::fsio::check_out_dir`]): a folder that holds anything is refused unless
/// `force`, which removes the dataset files in it (and nothing else); then it is created.
pub(crate) fn prepare_out(out: &Path, inputs: &[&Path], force: bool) -> Result<(), BuildError> {
    prepare_out_with(out, inputs, force, is_dataset_file)
}

/// [`prepare_out`] for an output folder made of the files `is_ours` names.
pub(crate) fn prepare_out_with(
    out: &Path,
    inputs: &[&Path],
    force: bool,
    is_ours: fn(&str) -> bool,
) -> Result<(), BuildError> {
    crate::fsio::check_out_dir(out, inputs)?;
    if !crate::fsio::is_empty_dir(out) {
        if !force {
            let what = if out.join("manifest.json").is_file() || out.join("build.json").is_file() {
                "holds a dataset"
            } else {
                "is not empty"
            };
            return Err(BuildError::Invalid(format!(
                "{}: {what}; give --force to replace it, or another --out",
                out.display()
            )));
        }
        let io = build::io_err(out);
        for entry in std::fs::read_dir(out).map_err(&io)? {
            let entry = entry.map_err(&io)?;
            if !is_ours(&entry.file_name().to_string_lossy()) {
                continue;
            }
            let path = entry.path();
            let removed = if entry.file_type().map_err(&io)?.is_dir() {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
            removed.map_err(build::io_err(&path))?;
        }
    }
    std::fs::create_dir_all(out).map_err(build::io_err(out))
}

/// Writes `rows` into `out` as motion shards of one split each (train, val, test, then any
/// other split in name order; within a split the rows keep their order), named
/// `motions-NNNNN.parquet` from `written.len()` on, and adds the names to `written`. No rows
/// give one empty shard. One split per shard is what lets a dataset card map files to
/// splits (card.rs).
pub(crate) fn write_split_shards(
    out: &Path,
    rows: Vec<MotionRow>,
    written: &mut Vec<String>,
) -> Result<(), BuildError> {
    for rows in split_groups(rows) {
        let name = format!("motions-{:05}.parquet", written.len());
        shards::write_motions(&out.join(&name), rows)?;
        written.push(name);
    }
    Ok(())
}

/// `rows` by split, in the shard order of [`write_split_shards`] (no rows: one empty group).
pub(crate) fn split_groups(rows: Vec<MotionRow>) -> Vec<Vec<MotionRow>> {
    let rank = |split: &str| ["train", "val", "test"].iter().position(|s| *s == split);
    let mut groups: std::collections::BTreeMap<(usize, String), Vec<MotionRow>> =
        std::collections::BTreeMap::new();
    for row in rows {
        let key = (rank(&row.split).unwrap_or(3), row.split.clone());
        groups.entry(key).or_default().push(row);
    }
    if groups.is_empty() {
        groups.insert((0, "train".into()), Vec::new());
    }
    groups.into_values().collect()
}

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
    if out.is_empty() && data.join("build.json").is_file() {
        return Err(BuildError::Invalid(format!(
            "{}: the folder of a `uvu build --shard` worker (or an unfinished build), not a \
             dataset yet: `uvu merge --data` every worker's folder `--out DIR` makes one",
            data.display()
        )));
    }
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

/// One cell of a statistics table.
#[derive(Clone, Debug, PartialEq)]
pub enum Cell {
    Text(String),
    Int(i64),
    Float(f64),
}

/// A statistics table: column names and rows of cells.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    pub columns: Vec<&'static str>,
    pub rows: Vec<Vec<Cell>>,
}

/// The statistics tables of `uvu stats`.
pub struct Stats {
    /// Clips, frames, hours, skeletons and mean joints per subset.
    pub by_subset: Table,
    /// Clips, frames and hours per source, subset and split.
    pub by_source_subset_split: Table,
    /// Rejects per stage and reason, most frequent first.
    pub rejects: Table,
}

/// Clips, frames, hours, distinct skeletons and summed joints of a group of clips.
#[derive(Default)]
struct Group {
    clips: i64,
    frames: i64,
    seconds: f64,
    skeletons: std::collections::BTreeSet<String>,
    joints: i64,
}

impl Group {
    fn add(&mut self, frames: i64, fps: f64, skeleton: &str, joints: i64) {
        self.clips += 1;
        self.frames += frames;
        self.seconds += frames as f64 / fps;
        self.skeletons.insert(skeleton.to_string());
        self.joints += joints;
    }

    fn hours(&self) -> Cell {
        Cell::Float(self.seconds / 3600.0)
    }
}

fn column_strings(df: &DataFrame, path: &Path, name: &str) -> Result<Vec<String>, BuildError> {
    let c = df.column(name).map_err(shard_err(path))?;
    let s = c.str().map_err(shard_err(path))?;
    Ok(s.iter()
        .map(|v| v.unwrap_or_default().to_string())
        .collect())
}

/// Computes the statistics of a dataset folder.
pub fn stats(data: &Path) -> Result<Stats, BuildError> {
    use std::collections::BTreeMap;
    let cols = [
        "source", "subset", "split", "frames", "fps", "skeleton", "joints",
    ];
    let mut by_subset: BTreeMap<String, Group> = BTreeMap::new();
    let mut by_sss: BTreeMap<(String, String, String), Group> = BTreeMap::new();
    for path in motion_shards(data)? {
        let df = shards::read_parquet(&path, Some(&cols))?;
        let [source, subset, split, skeleton] =
            ["source", "subset", "split", "skeleton"].map(|c| column_strings(&df, &path, c));
        let (source, subset, split, skeleton) = (source?, subset?, split?, skeleton?);
        let ints = |name: &str| -> Result<Vec<i64>, BuildError> {
            let c = df.column(name).map_err(shard_err(&path))?;
            let s = c.i64().map_err(shard_err(&path))?;
            Ok(s.iter().map(|v| v.unwrap_or(0)).collect())
        };
        let (frames, joints) = (ints("frames")?, ints("joints")?);
        let fps = df.column("fps").map_err(shard_err(&path))?;
        let fps: Vec<f64> = fps
            .f64()
            .map_err(shard_err(&path))?
            .iter()
            .map(|v| v.unwrap_or(f64::NAN))
            .collect();
        for i in 0..source.len() {
            let (f, r, k, j) = (frames[i], fps[i], &skeleton[i], joints[i]);
            by_subset
                .entry(subset[i].clone())
                .or_default()
                .add(f, r, k, j);
            by_sss
                .entry((source[i].clone(), subset[i].clone(), split[i].clone()))
                .or_default()
                .add(f, r, k, j);
        }
    }
    let by_subset = Table {
        columns: vec![
            "subset",
            "clips",
            "frames",
            "hours",
            "skeletons",
            "mean_joints",
        ],
        rows: by_subset
            .into_iter()
            .map(|(subset, g)| {
                vec![
                    Cell::Text(subset),
                    Cell::Int(g.clips),
                    Cell::Int(g.frames),
                    g.hours(),
                    Cell::Int(g.skeletons.len() as i64),
                    Cell::Float(g.joints as f64 / g.clips as f64),
                ]
            })
            .collect(),
    };
    let by_source_subset_split = Table {
        columns: vec!["source", "subset", "split", "clips", "frames", "hours"],
        rows: by_sss
            .into_iter()
            .map(|((source, subset, split), g)| {
                vec![
                    Cell::Text(source),
                    Cell::Text(subset),
                    Cell::Text(split),
                    Cell::Int(g.clips),
                    Cell::Int(g.frames),
                    g.hours(),
                ]
            })
            .collect(),
    };
    let mut counts: BTreeMap<(String, String), i64> = BTreeMap::new();
    for r in shards::read_rejects(&data.join("rejects.parquet"))? {
        *counts.entry((r.stage, r.reason)).or_default() += 1;
    }
    let mut rejects: Vec<((String, String), i64)> = counts.into_iter().collect();
    // Most frequent first; ties by stage, then reason (the map's order, kept by a stable sort).
    rejects.sort_by_key(|(_, n)| std::cmp::Reverse(*n));
    let rejects = Table {
        columns: vec!["stage", "reason", "count"],
        rows: rejects
            .into_iter()
            .map(|((stage, reason), n)| vec![Cell::Text(stage), Cell::Text(reason), Cell::Int(n)])
            .collect(),
    };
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
    let end_offsets = crate::dataset::shards::vec3s(&s.end_site_offsets);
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
        rest_turns: Vec::new(),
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
        let row = shards::read_motion_at(&path, index)?;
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
