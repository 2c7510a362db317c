//! Rows of the three shard types and their DataFrame schemas.

use std::collections::HashMap;
use std::path::Path;

use polars::prelude::*;

use super::{ShardError, read_parquet, write_parquet};
use crate::model::SkeletonInput;

/// One clip: a row of `motions-NNNNN.parquet` (CONTRACTS.md "Shards").
#[derive(Clone, Debug, PartialEq)]
pub struct MotionRow {
    pub id: String,
    pub source: String,
    pub subset: String,
    pub species: String,
    pub split: String,
    pub skeleton: String,
    pub fps: f64,
    pub frames: i64,
    pub joints: i64,
    pub theta: Vec<f32>,
    pub start_position: [f64; 3],
    pub texts: Vec<String>,
    pub raw_path: String,
    pub raw_start_frame: i64,
    pub raw_sha256: String,
    pub passes: Vec<String>,
    pub duplicate_of: Option<String>,
    /// What the scaling pass divided this clip by, in its raw file's units. Clips of
    /// files that differ only in scale share one cleaned skeleton (whose row keeps the
    /// first file's factor), so the factor is kept per clip too.
    pub diameter_raw: f64,
    /// sha256 (hex, 32 chars) of the skeleton hash, Theta and start position: equal for
    /// identical clips (the dedupe key).
    pub content_hash: String,
    /// The clip an augmented clip was made from (`uvu augment`); null in built datasets.
    pub augmented_from: Option<String>,
    /// How it was made, JSON text, e.g. `{"kind":"rest_pose","t0":17,"seed":0}`.
    pub augmentation: Option<String>,
}

/// One cleaned skeleton: a row of `skeletons.parquet`.
#[derive(Clone, Debug, PartialEq)]
pub struct SkeletonRow {
    pub skeleton: String,
    pub names: Vec<String>,
    pub canonical_names: Vec<String>,
    pub parents: Vec<i32>,
    /// `J x 3`, flattened, diameter units.
    pub offsets: Vec<f32>,
    pub diameter_raw: f64,
    pub subset: String,
    pub species: String,
    /// Each joint's Euler order for writing BVH, e.g. "ZXY".
    pub rotation_orders: Vec<String>,
    /// The joint each End Site hangs from, and its offsets (`E x 3`, flattened).
    pub end_site_parents: Vec<i32>,
    pub end_site_offsets: Vec<f32>,
    /// `J x 384`, flattened: the MiniLM embeddings (models/text-encoder) of the canonical
    /// names; empty where the build had no text encoder (and in shards written before).
    pub name_embeddings: Vec<f32>,
}

/// Flattened `x, y, z` floats as vectors.
#[must_use]
pub fn vec3s(flat: &[f32]) -> Vec<glam::DVec3> {
    flat.chunks_exact(3)
        .map(|o| glam::DVec3::new(o[0].into(), o[1].into(), o[2].into()))
        .collect()
}

impl SkeletonRow {
    /// The models' input for this skeleton: parents, offsets and the name embeddings from
    /// `embed` (one vector per canonical name).
    #[must_use]
    pub fn input(&self, embed: &HashMap<String, Vec<f32>>) -> SkeletonInput {
        SkeletonInput {
            parents: self.parents.iter().map(|&p| i64::from(p)).collect(),
            offsets: self.offsets.clone(),
            name_embeddings: self
                .canonical_names
                .iter()
                .flat_map(|n| embed.get(n).into_iter().flatten().copied())
                .collect(),
        }
    }

    /// Parents (`None` for the root) and rest offsets as forward kinematics takes them.
    #[must_use]
    pub fn geometry(&self) -> (Vec<Option<usize>>, Vec<glam::DVec3>) {
        let parents = self
            .parents
            .iter()
            .map(|&p| usize::try_from(p).ok())
            .collect();
        (parents, vec3s(&self.offsets))
    }
}

/// An input that did not become a clip: a row of `rejects.parquet`.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct RejectRow {
    pub raw_path: String,
    /// `read`, a pass name, `window` or `dedupe`.
    pub stage: String,
    pub reason: String,
}

fn strings(name: &str, values: impl Iterator<Item = impl AsRef<str>>) -> Column {
    let v: Vec<String> = values.map(|s| s.as_ref().to_string()).collect();
    Column::new(name.into(), v)
}

fn string_lists<'a>(name: &str, n: usize, values: impl Iterator<Item = &'a Vec<String>>) -> Column {
    let mut b = ListStringChunkedBuilder::new(name.into(), n, n * 4);
    for v in values {
        b.append_values_iter(v.iter().map(String::as_str));
    }
    b.finish().into_series().into_column()
}

fn f32_lists<'a>(name: &str, n: usize, values: impl Iterator<Item = &'a [f32]>) -> Column {
    let mut b =
        ListPrimitiveChunkedBuilder::<Float32Type>::new(name.into(), n, n, DataType::Float32);
    for v in values {
        b.append_slice(v);
    }
    b.finish().into_series().into_column()
}

fn f64_lists<'a>(name: &str, n: usize, values: impl Iterator<Item = &'a [f64]>) -> Column {
    let mut b =
        ListPrimitiveChunkedBuilder::<Float64Type>::new(name.into(), n, n, DataType::Float64);
    for v in values {
        b.append_slice(v);
    }
    b.finish().into_series().into_column()
}

fn i32_lists<'a>(name: &str, n: usize, values: impl Iterator<Item = &'a [i32]>) -> Column {
    let mut b = ListPrimitiveChunkedBuilder::<Int32Type>::new(name.into(), n, n, DataType::Int32);
    for v in values {
        b.append_slice(v);
    }
    b.finish().into_series().into_column()
}

fn frame(path: &Path, columns: Vec<Column>) -> Result<DataFrame, ShardError> {
    DataFrame::new_infer_height(columns).map_err(super::polars_err(path))
}

/// Writes clips as one `motions-NNNNN.parquet` shard.
pub fn write_motions(path: &Path, rows: &[MotionRow]) -> Result<(), ShardError> {
    let n = rows.len();
    let mut df = frame(
        path,
        vec![
            strings("id", rows.iter().map(|r| &r.id)),
            strings("source", rows.iter().map(|r| &r.source)),
            strings("subset", rows.iter().map(|r| &r.subset)),
            strings("species", rows.iter().map(|r| &r.species)),
            strings("split", rows.iter().map(|r| &r.split)),
            strings("skeleton", rows.iter().map(|r| &r.skeleton)),
            Column::new("fps".into(), rows.iter().map(|r| r.fps).collect::<Vec<_>>()),
            Column::new(
                "frames".into(),
                rows.iter().map(|r| r.frames).collect::<Vec<_>>(),
            ),
            Column::new(
                "joints".into(),
                rows.iter().map(|r| r.joints).collect::<Vec<_>>(),
            ),
            f32_lists("theta", n, rows.iter().map(|r| r.theta.as_slice())),
            f64_lists(
                "start_position",
                n,
                rows.iter().map(|r| &r.start_position[..]),
            ),
            string_lists("texts", n, rows.iter().map(|r| &r.texts)),
            strings("raw_path", rows.iter().map(|r| &r.raw_path)),
            Column::new(
                "raw_start_frame".into(),
                rows.iter().map(|r| r.raw_start_frame).collect::<Vec<_>>(),
            ),
            strings("raw_sha256", rows.iter().map(|r| &r.raw_sha256)),
            string_lists("passes", n, rows.iter().map(|r| &r.passes)),
            Column::new(
                "duplicate_of".into(),
                rows.iter()
                    .map(|r| r.duplicate_of.clone())
                    .collect::<Vec<_>>(),
            ),
            Column::new(
                "diameter_raw".into(),
                rows.iter().map(|r| r.diameter_raw).collect::<Vec<_>>(),
            ),
            strings("content_hash", rows.iter().map(|r| &r.content_hash)),
            Column::new(
                "augmented_from".into(),
                rows.iter()
                    .map(|r| r.augmented_from.clone())
                    .collect::<Vec<_>>(),
            ),
            Column::new(
                "augmentation".into(),
                rows.iter()
                    .map(|r| r.augmentation.clone())
                    .collect::<Vec<_>>(),
            ),
        ],
    )?;
    write_parquet(path, &mut df)
}

/// Writes `skeletons.parquet`.
pub fn write_skeletons(path: &Path, rows: &[SkeletonRow]) -> Result<(), ShardError> {
    let n = rows.len();
    let mut df = frame(
        path,
        vec![
            strings("skeleton", rows.iter().map(|r| &r.skeleton)),
            string_lists("names", n, rows.iter().map(|r| &r.names)),
            string_lists(
                "canonical_names",
                n,
                rows.iter().map(|r| &r.canonical_names),
            ),
            i32_lists("parents", n, rows.iter().map(|r| r.parents.as_slice())),
            f32_lists("offsets", n, rows.iter().map(|r| r.offsets.as_slice())),
            Column::new(
                "diameter_raw".into(),
                rows.iter().map(|r| r.diameter_raw).collect::<Vec<_>>(),
            ),
            strings("subset", rows.iter().map(|r| &r.subset)),
            strings("species", rows.iter().map(|r| &r.species)),
            string_lists(
                "rotation_orders",
                n,
                rows.iter().map(|r| &r.rotation_orders),
            ),
            i32_lists(
                "end_site_parents",
                n,
                rows.iter().map(|r| r.end_site_parents.as_slice()),
            ),
            f32_lists(
                "end_site_offsets",
                n,
                rows.iter().map(|r| r.end_site_offsets.as_slice()),
            ),
            f32_lists(
                "name_embeddings",
                n,
                rows.iter().map(|r| r.name_embeddings.as_slice()),
            ),
        ],
    )?;
    write_parquet(path, &mut df)
}

/// Writes `rejects.parquet`.
pub fn write_rejects(path: &Path, rows: &[RejectRow]) -> Result<(), ShardError> {
    let mut df = frame(
        path,
        vec![
            strings("raw_path", rows.iter().map(|r| &r.raw_path)),
            strings("stage", rows.iter().map(|r| &r.stage)),
            strings("reason", rows.iter().map(|r| &r.reason)),
        ],
    )?;
    write_parquet(path, &mut df)
}

/// Column access with errors that name the file and the column.
struct Reader<'a> {
    path: &'a Path,
    df: DataFrame,
}

impl Reader<'_> {
    fn err(&self, column: &str, e: impl ToString) -> ShardError {
        ShardError::Column {
            path: self.path.display().to_string(),
            column: column.into(),
            message: e.to_string(),
        }
    }

    fn strings(&self, name: &str) -> Result<Vec<String>, ShardError> {
        let c = self.df.column(name).map_err(|e| self.err(name, e))?;
        let s = c.str().map_err(|e| self.err(name, e))?;
        Ok(s.iter()
            .map(|v| v.unwrap_or_default().to_string())
            .collect())
    }

    /// Nullable strings; all null where the column is absent (shards written before it).
    fn opt_strings(&self, name: &str) -> Result<Vec<Option<String>>, ShardError> {
        let Ok(c) = self.df.column(name) else {
            return Ok(vec![None; self.df.height()]);
        };
        let s = c.str().map_err(|e| self.err(name, e))?;
        Ok(s.iter().map(|v| v.map(str::to_string)).collect())
    }

    fn f64s(&self, name: &str) -> Result<Vec<f64>, ShardError> {
        let c = self.df.column(name).map_err(|e| self.err(name, e))?;
        let s = c.f64().map_err(|e| self.err(name, e))?;
        Ok(s.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
    }

    fn i64s(&self, name: &str) -> Result<Vec<i64>, ShardError> {
        let c = self.df.column(name).map_err(|e| self.err(name, e))?;
        let s = c.i64().map_err(|e| self.err(name, e))?;
        Ok(s.iter().map(|v| v.unwrap_or(0)).collect())
    }

    fn lists(&self, name: &str) -> Result<Vec<Series>, ShardError> {
        let c = self.df.column(name).map_err(|e| self.err(name, e))?;
        let l = c.list().map_err(|e| self.err(name, e))?;
        Ok((0..l.len())
            .map(|i| l.get_as_series(i).unwrap_or_default())
            .collect())
    }

    fn string_lists(&self, name: &str) -> Result<Vec<Vec<String>>, ShardError> {
        self.lists(name)?
            .iter()
            .map(|s| {
                let s = s.str().map_err(|e| self.err(name, e))?;
                Ok(s.iter()
                    .map(|v| v.unwrap_or_default().to_string())
                    .collect())
            })
            .collect()
    }

    fn f32_lists(&self, name: &str) -> Result<Vec<Vec<f32>>, ShardError> {
        self.lists(name)?
            .iter()
            .map(|s| {
                let s = s.f32().map_err(|e| self.err(name, e))?;
                Ok(s.iter().map(|v| v.unwrap_or_default()).collect())
            })
            .collect()
    }

    fn f64_lists(&self, name: &str) -> Result<Vec<Vec<f64>>, ShardError> {
        self.lists(name)?
            .iter()
            .map(|s| {
                let s = s.f64().map_err(|e| self.err(name, e))?;
                Ok(s.iter().map(|v| v.unwrap_or_default()).collect())
            })
            .collect()
    }

    fn i32_lists(&self, name: &str) -> Result<Vec<Vec<i32>>, ShardError> {
        self.lists(name)?
            .iter()
            .map(|s| {
                let s = s.i32().map_err(|e| self.err(name, e))?;
                Ok(s.iter().map(|v| v.unwrap_or_default()).collect())
            })
            .collect()
    }
}

fn reader(path: &Path) -> Result<Reader<'_>, ShardError> {
    Ok(Reader {
        path,
        df: read_parquet(path, None)?,
    })
}

/// Reads a `motions-NNNNN.parquet` shard.
pub fn read_motions(path: &Path) -> Result<Vec<MotionRow>, ShardError> {
    let r = reader(path)?;
    let (id, source, subset, species) = (
        r.strings("id")?,
        r.strings("source")?,
        r.strings("subset")?,
        r.strings("species")?,
    );
    let (split, skeleton, fps, frames, joints) = (
        r.strings("split")?,
        r.strings("skeleton")?,
        r.f64s("fps")?,
        r.i64s("frames")?,
        r.i64s("joints")?,
    );
    let (theta, start, texts, raw_path) = (
        r.f32_lists("theta")?,
        r.f64_lists("start_position")?,
        r.string_lists("texts")?,
        r.strings("raw_path")?,
    );
    let diameter = r.f64s("diameter_raw")?;
    let (raw_start, sha, passes, dup, content) = (
        r.i64s("raw_start_frame")?,
        r.strings("raw_sha256")?,
        r.string_lists("passes")?,
        r.opt_strings("duplicate_of")?,
        r.strings("content_hash")?,
    );
    let (augmented_from, augmentation) = (
        r.opt_strings("augmented_from")?,
        r.opt_strings("augmentation")?,
    );
    let mut out = Vec::with_capacity(id.len());
    let mut theta = theta.into_iter();
    let mut texts = texts.into_iter();
    let mut passes = passes.into_iter();
    for i in 0..id.len() {
        let s = &start[i];
        out.push(MotionRow {
            id: id[i].clone(),
            source: source[i].clone(),
            subset: subset[i].clone(),
            species: species[i].clone(),
            split: split[i].clone(),
            skeleton: skeleton[i].clone(),
            fps: fps[i],
            frames: frames[i],
            joints: joints[i],
            theta: theta.next().unwrap_or_default(),
            start_position: [s[0], s[1], s[2]],
            texts: texts.next().unwrap_or_default(),
            raw_path: raw_path[i].clone(),
            raw_start_frame: raw_start[i],
            raw_sha256: sha[i].clone(),
            passes: passes.next().unwrap_or_default(),
            duplicate_of: dup[i].clone(),
            diameter_raw: diameter[i],
            content_hash: content[i].clone(),
            augmented_from: augmented_from[i].clone(),
            augmentation: augmentation[i].clone(),
        });
    }
    Ok(out)
}

/// Reads `skeletons.parquet`.
pub fn read_skeletons(path: &Path) -> Result<Vec<SkeletonRow>, ShardError> {
    let r = reader(path)?;
    let (skeleton, names, canonical, parents, offsets) = (
        r.strings("skeleton")?,
        r.string_lists("names")?,
        r.string_lists("canonical_names")?,
        r.i32_lists("parents")?,
        r.f32_lists("offsets")?,
    );
    let (diameter, subset, species, orders, es_parents, es_offsets) = (
        r.f64s("diameter_raw")?,
        r.strings("subset")?,
        r.strings("species")?,
        r.string_lists("rotation_orders")?,
        r.i32_lists("end_site_parents")?,
        r.f32_lists("end_site_offsets")?,
    );
    let embeddings = if r.df.column("name_embeddings").is_ok() {
        r.f32_lists("name_embeddings")?
    } else {
        vec![Vec::new(); skeleton.len()]
    };
    Ok((0..skeleton.len())
        .map(|i| SkeletonRow {
            skeleton: skeleton[i].clone(),
            names: names[i].clone(),
            canonical_names: canonical[i].clone(),
            parents: parents[i].clone(),
            offsets: offsets[i].clone(),
            diameter_raw: diameter[i],
            subset: subset[i].clone(),
            species: species[i].clone(),
            rotation_orders: orders[i].clone(),
            end_site_parents: es_parents[i].clone(),
            end_site_offsets: es_offsets[i].clone(),
            name_embeddings: embeddings[i].clone(),
        })
        .collect())
}

/// Reads `rejects.parquet`.
pub fn read_rejects(path: &Path) -> Result<Vec<RejectRow>, ShardError> {
    let r = reader(path)?;
    let (raw_path, stage, reason) = (
        r.strings("raw_path")?,
        r.strings("stage")?,
        r.strings("reason")?,
    );
    Ok((0..raw_path.len())
        .map(|i| RejectRow {
            raw_path: raw_path[i].clone(),
            stage: stage[i].clone(),
            reason: reason[i].clone(),
        })
        .collect())
}
