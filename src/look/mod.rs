//! Looking at motion: [`Figure`] (a motion as world points per frame), `uvu render`
//! ([`render`]: PNG and GIF drawn in software) and `uvu view` ([`view`]: a local web page
//! with a WebGL player, served on 127.0.0.1).

pub mod figure;
pub mod render;
pub mod view;

use std::path::Path;

pub use figure::Figure;

use crate::dataset::build::BuildError;
use crate::dataset::export_clip;
use crate::ingest::{self, IngestError};
use crate::tokenize::TokenizeError;

/// Why a motion could not be shown.
#[derive(Debug, thiserror::Error)]
pub enum LookError {
    #[error(transparent)]
    Ingest(#[from] IngestError),
    #[error(transparent)]
    Dataset(#[from] BuildError),
    #[error(transparent)]
    Shard(#[from] crate::dataset::shards::ShardError),
    #[error(transparent)]
    Tokenize(#[from] TokenizeError),
    #[error(transparent)]
    Render(#[from] render::RenderError),
    #[error("{0}")]
    Invalid(String),
}

/// The figure of a motion file's take (`take`, default the first), labelled by its name.
pub fn file_figure(path: &Path, take: Option<&str>) -> Result<Figure, LookError> {
    let takes = ingest::read_path(path, None)?;
    let chosen = ingest::choose_take(path, &takes, take).map_err(LookError::Invalid)?;
    let label = path
        .file_name()
        .map_or(String::new(), |n| n.to_string_lossy().into_owned());
    Ok(Figure::from_motion(&takes[chosen].motion, &label))
}

/// The figure of clip `id` of the dataset at `data`, labelled by its id.
pub fn clip_figure(data: &Path, id: &str) -> Result<Figure, LookError> {
    Ok(Figure::from_motion(&export_clip(data, id, true)?, id))
}
