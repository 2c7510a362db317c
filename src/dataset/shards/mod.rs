//! The dataset's Parquet files (schemas/README.md): one schema function per shard type,
//! one place that sets the writer's properties, atomic writes (temp file + rename).
//!
//! Written and read with polars. Lists of joints are flattened: `theta` is `T x J x 9` in
//! (t, j, c) order, `offsets` is `J x 3` in (j, xyz) order.

mod pages;
mod rows;

use std::fs::File;
use std::path::Path;

use polars::prelude::*;
use polars_parquet::write::{
    Page, StatisticsOptions, Version, WriteOptions, array_to_columns, compress, get_dtype_encoding,
};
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
/// level 3, and faster: bench/README.md), statistics on, one row group per 4096 rows, the
/// pages of numeric lists encoded by `pages::list_pages`: the same bytes for the same rows
/// on every machine.
pub fn write_parquet(path: &Path, df: &DataFrame) -> Result<(), ShardError> {
    let tmp = path.with_extension("parquet.tmp");
    let io = |err| ShardError::Io {
        path: tmp.display().to_string(),
        err,
    };
    // Buffered: polars writes the footer's thrift fields a few bytes at a time.
    let mut file = std::io::BufWriter::new(File::create(&tmp).map_err(io)?);
    write_frame(&mut file, df).map_err(polars_err(path))?;
    std::io::Write::flush(&mut file).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(|err| ShardError::Io {
        path: path.display().to_string(),
        err,
    })
}

/// Rows per row group.
const ROW_GROUP: usize = 4096;

/// The Parquet file of `df`, written to `out` by polars, but for the pages of numeric lists.
fn write_frame<W: std::io::Write>(out: W, df: &DataFrame) -> PolarsResult<()> {
    let level = polars_utils::compression::ZstdLevel::try_new(1).expect("a zstd level");
    let compression = ParquetCompression::Zstd(Some(level));
    let mut writer = ParquetWriter::new(out)
        .with_compression(compression)
        .batched(df.schema())?;
    let options = WriteOptions {
        statistics: StatisticsOptions::default(),
        compression: compression.into(),
        version: Version::V1,
        data_page_size: None,
    };
    let types = writer.parquet_schema().fields().to_vec();
    for start in (0..df.height()).step_by(ROW_GROUP) {
        let group = df.slice(start as i64, ROW_GROUP);
        let arrays = group.rechunk_to_arrow(CompatLevel::newest());
        let mut columns = Vec::new();
        for (array, type_) in arrays.iter().zip(&types) {
            let compressed = |pages: &mut dyn Iterator<Item = PolarsResult<Page>>| {
                pages
                    .map(|p| Ok(compress(p?, Vec::new(), options.compression)?))
                    .collect::<PolarsResult<Vec<_>>>()
            };
            match pages::list_pages(array.as_ref(), type_) {
                Some(pages) => columns.push(compressed(&mut pages.map(Ok))?),
                None => {
                    let encoding = get_dtype_encoding(array.dtype());
                    for mut leaf in array_to_columns(array, type_.clone(), options, &encoding)? {
                        columns.push(compressed(&mut leaf)?);
                    }
                }
            }
        }
        writer.write_row_group(group.height() as u64, &columns)?;
    }
    writer.finish()?;
    Ok(())
}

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
