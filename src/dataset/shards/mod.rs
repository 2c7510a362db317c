//! The dataset's Parquet files (schemas/README.md): one schema function per shard type,
//! one place that sets the writer's properties, atomic writes (temp file + rename).
//!
//! Written and read with polars. Lists of joints are flattened: `theta` is `T x J x 9` in
//! (t, j, c) order, `offsets` is `J x 3` in (j, xyz) order.

mod rows;

use std::fs::File;
use std::path::Path;

use polars::prelude::*;
use thiserror::Error;

pub use rows::{
    IndexRow, MotionRow, RejectRow, SkeletonRow, read_index, read_motion_at, read_motion_metadata,
    read_motions, read_rejects, read_skeletons, read_skeletons_without_embeddings, vec3s,
    write_index, write_motions, write_rejects, write_skeletons,
};

/// The version of the shard schemas; bumped when a column is renamed, retyped or dropped,
/// or one the models read is added (2: skeletons' `name_embeddings`).
pub const SCHEMA_VERSION: u32 = 2;

/// A shard that cannot be written or read.
#[derive(Debug, Error)]
pub enum ShardError {
    #[error("{path}: {err}")]
    Io { path: String, err: std::io::Error },
    #[error("{path}: {err}")]
    Polars { path: String, err: PolarsError },
    #[error("{path}: column {column}: {message}")]
    Column {
        path: String,
        column: String,
        message: String,
    },
}

fn polars_err(path: &Path) -> impl Fn(PolarsError) -> ShardError + '_ {
    move |err| ShardError::Polars {
        path: path.display().to_string(),
        err,
    }
}

/// Writes `df` to `path` through a temporary file in the same folder and a rename, so a
/// crash never leaves a half-written shard. Zstd level 1 (on Theta 0.8% smaller than
/// level 3, and faster: bench/README.md), statistics on, one row group per 4096 rows: the
/// same bytes for the same rows on every machine.
pub fn write_parquet(path: &Path, df: &mut DataFrame) -> Result<(), ShardError> {
    let zstd_level = polars_utils::compression::ZstdLevel::try_new(1).expect("a zstd level");
    let tmp = path.with_extension("parquet.tmp");
    let io = |err| ShardError::Io {
        path: tmp.display().to_string(),
        err,
    };
    let file = File::create(&tmp).map_err(io)?;
    ParquetWriter::new(file)
        .with_compression(ParquetCompression::Zstd(Some(zstd_level)))
        .with_row_group_size(Some(4096))
        .finish(df)
        .map_err(polars_err(path))?;
    std::fs::rename(&tmp, path).map_err(|err| ShardError::Io {
        path: path.display().to_string(),
        err,
    })
}

/// Reads a Parquet file (all columns, or those named).
/// The columns of a Parquet file and their types (no rows read).
pub fn parquet_schema(path: &Path) -> Result<Schema, ShardError> {
    Ok(read_parquet_slice(path, 0, 0)?.schema().as_ref().clone())
}

/// Reads `len` rows of a Parquet file from row `start`.
pub fn read_parquet_slice(path: &Path, start: usize, len: usize) -> Result<DataFrame, ShardError> {
    let file = File::open(path).map_err(|err| ShardError::Io {
        path: path.display().to_string(),
        err,
    })?;
    ParquetReader::new(file)
        .with_slice(Some((start, len)))
        .finish()
        .map_err(polars_err(path))
}

/// Reads a Parquet file (optionally only some columns).
pub fn read_parquet(path: &Path, columns: Option<&[&str]>) -> Result<DataFrame, ShardError> {
    let file = File::open(path).map_err(|err| ShardError::Io {
        path: path.display().to_string(),
        err,
    })?;
    let mut reader = ParquetReader::new(file);
    if let Some(cols) = columns {
        reader = reader.with_columns(Some(cols.iter().map(|c| c.to_string()).collect()));
    }
    reader.finish().map_err(polars_err(path))
}
