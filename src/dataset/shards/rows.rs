//! Rows of the three shard types and their columns: one table per row type ([`MOTION`],
//! [`SKELETON`], [`REJECT`]) names each column, its type and the row field it holds, and
//! drives the writer, the reader and so the schema. A null in a required column is an error
//! naming the shard, the row and the column.

use std::collections::HashMap;
use std::path::Path;

use polars::prelude::*;

use super::{ShardError, read_parquet, write_parquet};
use crate::model::SkeletonInput;

/// One clip: a row of `motions-NNNNN.parquet` (CONTRACTS.md "Shards").
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MotionRow {
    pub id: String,
    pub source: String,
    /// The pipeline label's corpus (e.g. `bandai`), if it names one.
    pub corpus: Option<String>,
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
#[derive(Clone, Debug, Default, PartialEq)]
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
    /// Why the pipeline's split holds this skeleton out (`corpus` or `skeleton`): every clip
    /// on it is in test, and training uses it for nothing (OwO pretraining included); null
    /// where its clips follow their files' split.
    pub held_out: Option<String>,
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
#[derive(Clone, Debug, Default, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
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

fn string_lists<'a>(name: &str, n: usize, values: impl Iterator<Item = &'a [String]>) -> Column {
    let mut b = ListStringChunkedBuilder::new(name.into(), n, n * 4);
    for v in values {
        b.append_values_iter(v.iter().map(String::as_str));
    }
    b.finish().into_series().into_column()
}

/// A list column of numbers, its values buffer allocated once.
fn lists<T: PolarsNumericType>(name: &str, values: &[&[T::Native]]) -> Column {
    let total = values.iter().map(|v| v.len()).sum();
    let mut b = ListPrimitiveChunkedBuilder::<T>::new(
        name.into(),
        values.len(),
        total,
        T::get_static_dtype(),
    );
    for v in values {
        b.append_slice(v);
    }
    b.finish().into_series().into_column()
}

/// How a column reads and writes its row field.
enum Field<R> {
    Str(fn(&R) -> &str, fn(&mut R, String)),
    /// Nullable; all null where the column is absent (shards written before it).
    OptStr(fn(&R) -> Option<&str>, fn(&mut R, Option<String>)),
    F64(fn(&R) -> f64, fn(&mut R, f64)),
    I64(fn(&R) -> i64, fn(&mut R, i64)),
    Strs(fn(&R) -> &[String], fn(&mut R, Vec<String>)),
    I32s(fn(&R) -> &[i32], fn(&mut R, Vec<i32>)),
    F32s(fn(&R) -> &[f32], fn(&mut R, Vec<f32>)),
    F64s(fn(&R) -> &[f64], fn(&mut R, Vec<f64>)),
}

/// A column of a shard: its name, its field, and whether a shard may lack it (then every
/// row keeps the field's default).
pub struct Col<R: 'static> {
    pub name: &'static str,
    field: Field<R>,
    optional: bool,
}

const fn col<R>(name: &'static str, field: Field<R>) -> Col<R> {
    Col {
        name,
        field,
        optional: false,
    }
}

/// The columns of `motions-NNNNN.parquet`, in order.
pub static MOTION: &[Col<MotionRow>] = &[
    col("id", Field::Str(|r| &r.id, |r, v| r.id = v)),
    col("source", Field::Str(|r| &r.source, |r, v| r.source = v)),
    Col {
        optional: true,
        ..col(
            "corpus",
            Field::OptStr(|r| r.corpus.as_deref(), |r, v| r.corpus = v),
        )
    },
    col("subset", Field::Str(|r| &r.subset, |r, v| r.subset = v)),
    col("species", Field::Str(|r| &r.species, |r, v| r.species = v)),
    col("split", Field::Str(|r| &r.split, |r, v| r.split = v)),
    col(
        "skeleton",
        Field::Str(|r| &r.skeleton, |r, v| r.skeleton = v),
    ),
    col("fps", Field::F64(|r| r.fps, |r, v| r.fps = v)),
    col("frames", Field::I64(|r| r.frames, |r, v| r.frames = v)),
    col("joints", Field::I64(|r| r.joints, |r, v| r.joints = v)),
    col("theta", Field::F32s(|r| &r.theta, |r, v| r.theta = v)),
    col(
        "start_position",
        Field::F64s(
            |r| &r.start_position,
            |r, v| {
                for (k, x) in v.into_iter().take(3).enumerate() {
                    r.start_position[k] = x;
                }
            },
        ),
    ),
    col("texts", Field::Strs(|r| &r.texts, |r, v| r.texts = v)),
    col(
        "raw_path",
        Field::Str(|r| &r.raw_path, |r, v| r.raw_path = v),
    ),
    col(
        "raw_start_frame",
        Field::I64(|r| r.raw_start_frame, |r, v| r.raw_start_frame = v),
    ),
    col(
        "raw_sha256",
        Field::Str(|r| &r.raw_sha256, |r, v| r.raw_sha256 = v),
    ),
    col("passes", Field::Strs(|r| &r.passes, |r, v| r.passes = v)),
    col(
        "duplicate_of",
        Field::OptStr(|r| r.duplicate_of.as_deref(), |r, v| r.duplicate_of = v),
    ),
    col(
        "diameter_raw",
        Field::F64(|r| r.diameter_raw, |r, v| r.diameter_raw = v),
    ),
    col(
        "content_hash",
        Field::Str(|r| &r.content_hash, |r, v| r.content_hash = v),
    ),
    Col {
        optional: true,
        ..col(
            "augmented_from",
            Field::OptStr(|r| r.augmented_from.as_deref(), |r, v| r.augmented_from = v),
        )
    },
    Col {
        optional: true,
        ..col(
            "augmentation",
            Field::OptStr(|r| r.augmentation.as_deref(), |r, v| r.augmentation = v),
        )
    },
];

/// The columns of `skeletons.parquet`, in order.
pub static SKELETON: &[Col<SkeletonRow>] = &[
    col(
        "skeleton",
        Field::Str(|r| &r.skeleton, |r, v| r.skeleton = v),
    ),
    col("names", Field::Strs(|r| &r.names, |r, v| r.names = v)),
    col(
        "canonical_names",
        Field::Strs(|r| &r.canonical_names, |r, v| r.canonical_names = v),
    ),
    col("parents", Field::I32s(|r| &r.parents, |r, v| r.parents = v)),
    col("offsets", Field::F32s(|r| &r.offsets, |r, v| r.offsets = v)),
    col(
        "diameter_raw",
        Field::F64(|r| r.diameter_raw, |r, v| r.diameter_raw = v),
    ),
    col("subset", Field::Str(|r| &r.subset, |r, v| r.subset = v)),
    col("species", Field::Str(|r| &r.species, |r, v| r.species = v)),
    col(
        "rotation_orders",
        Field::Strs(|r| &r.rotation_orders, |r, v| r.rotation_orders = v),
    ),
    col(
        "end_site_parents",
        Field::I32s(|r| &r.end_site_parents, |r, v| r.end_site_parents = v),
    ),
    col(
        "end_site_offsets",
        Field::F32s(|r| &r.end_site_offsets, |r, v| r.end_site_offsets = v),
    ),
    Col {
        optional: true,
        ..col(
            "name_embeddings",
            Field::F32s(|r| &r.name_embeddings, |r, v| r.name_embeddings = v),
        )
    },
    Col {
        optional: true,
        ..col(
            "held_out",
            Field::OptStr(|r| r.held_out.as_deref(), |r, v| r.held_out = v),
        )
    },
];

/// The columns of `rejects.parquet`, in order.
pub static REJECT: &[Col<RejectRow>] = &[
    col(
        "raw_path",
        Field::Str(|r| &r.raw_path, |r, v| r.raw_path = v),
    ),
    col("stage", Field::Str(|r| &r.stage, |r, v| r.stage = v)),
    col("reason", Field::Str(|r| &r.reason, |r, v| r.reason = v)),
];

/// One clip's motion embedding: a row of `search-index.parquet` (`uvu search`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IndexRow {
    pub id: String,
    /// The evaluator's name and the key the index was built for (the dataset's
    /// manifest.json and the evaluator's motion tower, hashed): a mismatch means rebuild.
    pub evaluator: String,
    pub key: String,
    /// The evaluator's motion embedding (L2-normalized).
    pub embedding: Vec<f32>,
}

/// The columns of `search-index.parquet`, in order.
pub static INDEX: &[Col<IndexRow>] = &[
    col("id", Field::Str(|r| &r.id, |r, v| r.id = v)),
    col(
        "evaluator",
        Field::Str(|r| &r.evaluator, |r, v| r.evaluator = v),
    ),
    col("key", Field::Str(|r| &r.key, |r, v| r.key = v)),
    col(
        "embedding",
        Field::F32s(|r| &r.embedding, |r, v| r.embedding = v),
    ),
];

/// The rows as a DataFrame of `cols`.
fn frame<R>(path: &Path, cols: &[Col<R>], rows: &[R]) -> Result<DataFrame, ShardError> {
    let n = rows.len();
    let columns = cols
        .iter()
        .map(|c| {
            let name = c.name;
            match c.field {
                Field::Str(get, _) => strings(name, rows.iter().map(get)),
                Field::OptStr(get, _) => {
                    Column::new(name.into(), rows.iter().map(get).collect::<Vec<_>>())
                }
                Field::F64(get, _) => {
                    Column::new(name.into(), rows.iter().map(get).collect::<Vec<_>>())
                }
                Field::I64(get, _) => {
                    Column::new(name.into(), rows.iter().map(get).collect::<Vec<_>>())
                }
                Field::Strs(get, _) => string_lists(name, n, rows.iter().map(get)),
                Field::I32s(get, _) => {
                    lists::<Int32Type>(name, &rows.iter().map(get).collect::<Vec<_>>())
                }
                Field::F32s(get, _) => {
                    lists::<Float32Type>(name, &rows.iter().map(get).collect::<Vec<_>>())
                }
                Field::F64s(get, _) => {
                    lists::<Float64Type>(name, &rows.iter().map(get).collect::<Vec<_>>())
                }
            }
        })
        .collect();
    DataFrame::new_infer_height(columns).map_err(super::polars_err(path))
}

/// Writes `rows` as a shard of `cols` (atomically, see [`write_parquet`]).
fn write<R>(path: &Path, cols: &[Col<R>], rows: &[R]) -> Result<(), ShardError> {
    write_parquet(path, &frame(path, cols, rows)?)
}

/// A column's values, with errors that name the shard, the column and the row of a null.
struct Values<'a> {
    path: &'a Path,
    column: &'static str,
}

impl Values<'_> {
    fn err(&self, message: impl ToString) -> ShardError {
        ShardError::Column {
            path: self.path.display().to_string(),
            column: self.column.into(),
            message: message.to_string(),
        }
    }

    fn required<T>(&self, row: usize, v: Option<T>) -> Result<T, ShardError> {
        v.ok_or_else(|| self.err(format!("row {row}: null in a required column")))
    }

    /// Each row's list, its items read by `item`.
    fn lists<T>(
        &self,
        c: &Column,
        item: impl Fn(&Series) -> PolarsResult<Vec<Option<T>>>,
        mut set: impl FnMut(usize, Vec<T>),
    ) -> Result<(), ShardError> {
        let l = c.list().map_err(|e| self.err(e))?;
        for i in 0..l.len() {
            let series = self.required(i, l.get_as_series(i))?;
            let items = item(&series).map_err(|e| self.err(e))?;
            let items = items
                .into_iter()
                .map(|v| self.required(i, v))
                .collect::<Result<Vec<T>, _>>()?;
            set(i, items);
        }
        Ok(())
    }
}

/// Reads a shard of `cols` into rows.
fn read<R: Default + Clone + 'static>(path: &Path, cols: &[Col<R>]) -> Result<Vec<R>, ShardError> {
    rows_of(path, &read_parquet(path, None)?, cols)
}

/// The rows of `df`, read from `path`.
fn rows_of<'c, R: Default + Clone + 'static>(
    path: &Path,
    df: &DataFrame,
    cols: impl IntoIterator<Item = &'c Col<R>>,
) -> Result<Vec<R>, ShardError> {
    let mut rows = vec![R::default(); df.height()];
    for c in cols {
        let v = Values {
            path,
            column: c.name,
        };
        let column = match df.column(c.name) {
            Ok(column) => column,
            Err(_) if c.optional => continue,
            Err(e) => return Err(v.err(e)),
        };
        match c.field {
            Field::Str(_, set) => {
                let s = column.str().map_err(|e| v.err(e))?;
                for (i, x) in s.iter().enumerate() {
                    set(&mut rows[i], v.required(i, x)?.to_string());
                }
            }
            Field::OptStr(_, set) => {
                let s = column.str().map_err(|e| v.err(e))?;
                for (i, x) in s.iter().enumerate() {
                    set(&mut rows[i], x.map(str::to_string));
                }
            }
            Field::F64(_, set) => {
                let s = column.f64().map_err(|e| v.err(e))?;
                for (i, x) in s.iter().enumerate() {
                    set(&mut rows[i], v.required(i, x)?);
                }
            }
            Field::I64(_, set) => {
                let s = column.i64().map_err(|e| v.err(e))?;
                for (i, x) in s.iter().enumerate() {
                    set(&mut rows[i], v.required(i, x)?);
                }
            }
            Field::Strs(_, set) => v.lists(
                column,
                |s| Ok(s.str()?.iter().map(|x| x.map(str::to_string)).collect()),
                |i, x| set(&mut rows[i], x),
            )?,
            Field::I32s(_, set) => v.lists(
                column,
                |s| Ok(s.i32()?.iter().collect()),
                |i, x| set(&mut rows[i], x),
            )?,
            Field::F32s(_, set) => v.lists(
                column,
                |s| Ok(s.f32()?.iter().collect()),
                |i, x| set(&mut rows[i], x),
            )?,
            Field::F64s(_, set) => v.lists(
                column,
                |s| Ok(s.f64()?.iter().collect()),
                |i, x| set(&mut rows[i], x),
            )?,
        }
    }
    Ok(rows)
}

/// Writes clips as one `motions-NNNNN.parquet` shard.
pub fn write_motions(path: &Path, rows: Vec<MotionRow>) -> Result<(), ShardError> {
    // The rows go before the encoding: Theta is held once, in the frame, while it is written.
    let df = frame(path, MOTION, &rows)?;
    drop(rows);
    write_parquet(path, &df)
}

/// Writes `skeletons.parquet`.
pub fn write_skeletons(path: &Path, rows: &[SkeletonRow]) -> Result<(), ShardError> {
    write(path, SKELETON, rows)
}

/// Writes `rejects.parquet`.
pub fn write_rejects(path: &Path, rows: &[RejectRow]) -> Result<(), ShardError> {
    write(path, REJECT, rows)
}

/// Reads a `motions-NNNNN.parquet` shard.
pub fn read_motions(path: &Path) -> Result<Vec<MotionRow>, ShardError> {
    read(path, MOTION)
}

/// Writes `search-index.parquet`.
pub fn write_index(path: &Path, rows: &[IndexRow]) -> Result<(), ShardError> {
    write(path, INDEX, rows)
}

/// Reads `search-index.parquet`.
pub fn read_index(path: &Path) -> Result<Vec<IndexRow>, ShardError> {
    read(path, INDEX)
}

/// Reads a motion shard without its Theta (left empty): every clip's metadata, for lists.
pub fn read_motion_metadata(path: &Path) -> Result<Vec<MotionRow>, ShardError> {
    read_except(path, MOTION, "theta")
}

/// Reads `skeletons.parquet` without the name embeddings (left empty; the largest column
/// by far of an augmented dataset, where every variant has a skeleton of its own).
pub fn read_skeletons_without_embeddings(path: &Path) -> Result<Vec<SkeletonRow>, ShardError> {
    read_except(path, SKELETON, "name_embeddings")
}

/// Reads a shard of `cols` but column `skip` (whose field keeps its default).
fn read_except<R: Default + Clone + 'static>(
    path: &Path,
    cols: &[Col<R>],
    skip: &str,
) -> Result<Vec<R>, ShardError> {
    let present = super::parquet_schema(path)?;
    let names: Vec<&str> = cols
        .iter()
        .map(|c| c.name)
        .filter(|n| *n != skip && present.contains(n))
        .collect();
    let df = read_parquet(path, Some(&names))?;
    rows_of(path, &df, cols.iter().filter(|c| c.name != skip))
}

/// Reads row `index` of a motion shard (only the row groups that hold it are decoded).
pub fn read_motion_at(path: &Path, index: usize) -> Result<MotionRow, ShardError> {
    let df = super::read_parquet_slice(path, index, 1)?;
    rows_of(path, &df, MOTION)?
        .pop()
        .ok_or_else(|| ShardError::Column {
            path: path.display().to_string(),
            column: "id".into(),
            message: format!("no row {index}"),
        })
}

/// Reads `skeletons.parquet`.
pub fn read_skeletons(path: &Path) -> Result<Vec<SkeletonRow>, ShardError> {
    read(path, SKELETON)
}

/// Reads `rejects.parquet`.
pub fn read_rejects(path: &Path) -> Result<Vec<RejectRow>, ShardError> {
    read(path, REJECT)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_round_trip_and_a_null_in_a_required_column_names_shard_row_and_column() {
        let dir = std::env::temp_dir().join(format!("uvu-rows-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("motions-00000.parquet");
        let rows: Vec<MotionRow> = (0..3)
            .map(|i| MotionRow {
                id: format!("bvh/a#{i}"),
                fps: 30.0,
                frames: 2,
                joints: 1,
                theta: vec![0.5; 18],
                start_position: [1.0, 2.0, 3.0],
                texts: vec!["walk".into()],
                augmented_from: (i == 1).then(|| "bvh/b#0".to_string()),
                ..MotionRow::default()
            })
            .collect();
        write_motions(&path, rows.clone()).unwrap();
        assert_eq!(read_motions(&path).unwrap(), rows);
        // The same shard with row 2's fps null.
        let mut df = read_parquet(&path, None).unwrap();
        let fps = Column::new("fps".into(), [Some(30.0), Some(30.0), None]);
        df.with_column(fps).unwrap();
        write_parquet(&path, &df).unwrap();
        let err = read_motions(&path).unwrap_err().to_string();
        assert!(
            err.ends_with("motions-00000.parquet: column fps: row 2: null in a required column"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
