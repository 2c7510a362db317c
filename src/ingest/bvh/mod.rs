//! BVH: the reader, the writer and the row policy of CONTRACTS.md ("BVH semantics").
//!
//! Reading keeps every channel value exactly as written (f64) and the per-joint channel
//! layout; End Sites are kept for writing. Rows: `frames` counts the well-formed rows (as
//! many numbers as the hierarchy has channels); rows beyond or short of `Frames:` are kept
//! with a warning; lines that are not frames after the last frame are dropped with a
//! warning; anything else malformed is an error naming the line and the column.

mod number;
mod read;
mod write;

use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::motion::Motion;

pub use number::parse_f64;
pub use read::{read, read_every};
pub use write::{to_string, write};

/// A BVH file as read: the motion, what `Frames:` declared, and what was tolerated.
#[derive(Clone, Debug)]
pub struct BvhFile {
    pub motion: Motion,
    /// The value of `Frames:`, when the file has that line.
    pub frames_declared: Option<usize>,
    /// What the reader tolerated (row counts that disagree with `Frames:`, dropped lines).
    pub warnings: Vec<String>,
}

/// A malformed BVH text, located at a 1-based line and column.
#[derive(Clone, Debug, Error, PartialEq)]
#[error("line {line}, column {column}: {message}")]
pub struct ParseError {
    pub line: usize,
    pub column: usize,
    pub message: String,
}

/// Why a BVH file could not be read.
#[derive(Debug, Error)]
pub enum ReadError {
    #[error("{}: {err}", path.display())]
    Io { path: PathBuf, err: std::io::Error },
    #[error("{}: {err}", path.display())]
    Parse { path: PathBuf, err: ParseError },
}

/// Reads the BVH file at `path`.
pub fn read_file(path: &Path) -> Result<BvhFile, ReadError> {
    let bytes = std::fs::read(path).map_err(|err| ReadError::Io {
        path: path.to_path_buf(),
        err,
    })?;
    read(&bytes).map_err(|err| ReadError::Parse {
        path: path.to_path_buf(),
        err,
    })
}
