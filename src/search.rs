//! `uvu search`: text -> motion and motion -> motion retrieval in the evaluator's space
//! (its two towers, trained so that a caption and its motion land close: both embeddings
//! are L2-normalized, so the cosine ranks as R-Precision's Euclidean distance does).
//!
//! Every clip's motion embedding is computed once and kept in the dataset folder as
//! [`INDEX_FILE`] (a Parquet file keyed by clip id, with the evaluator's name and a key);
//! the key hashes the dataset's manifest.json and the evaluator's motion tower, so a
//! rebuilt, merged or augmented dataset, or another evaluator, rebuilds the index.

use std::collections::HashMap;
use std::path::Path;

use crate::dataset::build::BuildError;
use crate::dataset::motion_shards;
use crate::dataset::shards::{self, IndexRow};
use crate::metrics::eval::{EvalError, EvalSet, embed_motions};
use crate::model::{Evaluator, TextEncoder};
use crate::progress::Progress;
use crate::tokenize::{self, TokenizeError};

/// The index's file name in a dataset folder.
pub const INDEX_FILE: &str = "search-index.parquet";

/// Why a search could not run.
#[derive(Debug, thiserror::Error)]
pub enum SearchError {
    #[error(transparent)]
    Eval(#[from] EvalError),
    #[error(transparent)]
    Tokenize(#[from] TokenizeError),
    #[error(transparent)]
    Shard(#[from] shards::ShardError),
    #[error("{0}")]
    Invalid(String),
}

impl From<crate::model::ModelError> for SearchError {
    fn from(e: crate::model::ModelError) -> SearchError {
        SearchError::Eval(e.into())
    }
}

/// Every clip of a dataset with its motion embedding.
pub struct Index {
    pub clips: Vec<Clip>,
    /// Whether this call built it (absent, or its key did not match).
    pub built: bool,
}

/// One clip of the index.
#[derive(Clone, Debug)]
pub struct Clip {
    pub id: String,
    pub texts: Vec<String>,
    pub skeleton: String,
    pub species: String,
    pub split: String,
    pub embedding: Vec<f32>,
}

/// One hit, best first.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Hit {
    pub id: String,
    /// Cosine similarity to the query in the evaluator's space, in [-1, 1].
    pub score: f32,
    pub texts: Vec<String>,
    pub skeleton: String,
    pub species: String,
}

/// How much Theta (bytes) [`Index::open`] reads before embedding it (the dev corpus' 108
/// MB fit in one round).
const INDEX_BATCH_BYTES: usize = 256 << 20;

/// The key an index of `data` by `evaluator` must have.
fn index_key(data: &Path, evaluator: &Evaluator) -> Result<String, SearchError> {
    use sha2::{Digest, Sha256};
    let mut hash = Sha256::new();
    for path in [data.join("manifest.json"), evaluator.info.file("motion")?] {
        let bytes = crate::fsio::read_file(&path, crate::fsio::MAX_FILE_BYTES)
            .map_err(|e| SearchError::Invalid(e.to_string()))?;
        hash.update(&bytes);
    }
    Ok(hash.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

impl Index {
    /// The index of `data`: read from [`INDEX_FILE`] when its key matches, else built
    /// (every clip through the evaluator's motion tower, `progress` counting clips) and
    /// written there.
    pub fn open(
        data: &Path,
        evaluator: &mut Evaluator,
        text: &mut TextEncoder,
        progress: &dyn Progress,
    ) -> Result<Index, SearchError> {
        Index::open_batched(data, evaluator, text, progress, INDEX_BATCH_BYTES)
    }

    /// [`Index::open`], building the index from shards read until their Theta fills
    /// `batch_bytes` (then embedded, sorted by id as `uvu eval` batches them): the Theta
    /// in memory stays bounded at any dataset size.
    pub fn open_batched(
        data: &Path,
        evaluator: &mut Evaluator,
        text: &mut TextEncoder,
        progress: &dyn Progress,
        batch_bytes: usize,
    ) -> Result<Index, SearchError> {
        let key = index_key(data, evaluator)?;
        let paths = motion_shards(data)?;
        let mut meta = Vec::new();
        for shard in &paths {
            meta.extend(shards::read_motion_metadata(shard)?);
        }
        let path = data.join(INDEX_FILE);
        let name = evaluator.info.name.clone();
        let stored = if path.is_file() {
            shards::read_index(&path)?
        } else {
            Vec::new()
        };
        let fresh = stored.len() == meta.len()
            && stored.iter().all(|r| r.key == key && r.evaluator == name);
        let mut by_id: HashMap<String, Vec<f32>> = if fresh {
            stored.into_iter().map(|r| (r.id, r.embedding)).collect()
        } else {
            let mut set = EvalSet::skeletons(data, text)?;
            progress.set_total(meta.len() as u64);
            let mut rows: Vec<IndexRow> = Vec::with_capacity(meta.len());
            for (i, shard) in paths.iter().enumerate() {
                set.read_clips(shard, "all")?;
                let bytes: usize = set.clips.iter().map(|c| c.theta.values.len() * 4).sum();
                if bytes < batch_bytes && i + 1 < paths.len() {
                    continue;
                }
                set.clips.sort_by(|a, b| a.id.cmp(&b.id));
                let thetas: Vec<_> = set.clips.iter().map(|c| Some(&c.theta)).collect();
                let vectors = embed_motions(evaluator, &set, &thetas, &|n| {
                    progress.advance(n as u64);
                })?;
                rows.extend(set.clips.drain(..).zip(vectors).map(|(c, v)| IndexRow {
                    id: c.id,
                    evaluator: name.clone(),
                    key: key.clone(),
                    embedding: v.unwrap_or_default(),
                }));
            }
            shards::write_index(&path, &rows)?;
            rows.into_iter().map(|r| (r.id, r.embedding)).collect()
        };
        let clips = meta
            .into_iter()
            .map(|row| {
                let embedding = by_id.remove(&row.id).ok_or_else(|| {
                    SearchError::Invalid(format!(
                        "{}: no embedding of clip {} (remove the file to rebuild it)",
                        path.display(),
                        row.id
                    ))
                })?;
                Ok(Clip {
                    id: row.id,
                    texts: row.texts,
                    skeleton: row.skeleton,
                    species: row.species,
                    split: row.split,
                    embedding,
                })
            })
            .collect::<Result<Vec<_>, SearchError>>()?;
        Ok(Index {
            clips,
            built: !fresh,
        })
    }

    /// The `k` clips nearest `query` (an evaluator embedding), of `species` when given.
    #[must_use]
    pub fn nearest(&self, query: &[f32], k: usize, species: Option<&str>) -> Vec<Hit> {
        let mut scored: Vec<(f32, &Clip)> = self
            .clips
            .iter()
            .filter(|c| species.is_none_or(|s| c.species == s))
            .map(|c| (cosine(query, &c.embedding), c))
            .collect();
        scored.sort_by(|a, b| b.0.total_cmp(&a.0).then_with(|| a.1.id.cmp(&b.1.id)));
        scored
            .into_iter()
            .take(k)
            .map(|(score, c)| Hit {
                id: c.id.clone(),
                score,
                texts: c.texts.clone(),
                skeleton: c.skeleton.clone(),
                species: c.species.clone(),
            })
            .collect()
    }

    /// The embedding of clip `id`, if the index has it.
    #[must_use]
    pub fn embedding(&self, id: &str) -> Option<&[f32]> {
        self.clips
            .iter()
            .find(|c| c.id == id)
            .map(|c| c.embedding.as_slice())
    }
}

/// Cosine similarity (0 where either is zero).
fn cosine(a: &[f32], b: &[f32]) -> f32 {
    let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let norm = |v: &[f32]| v.iter().map(|x| x * x).sum::<f32>().sqrt();
    let n = norm(a) * norm(b);
    if n > 0.0 { dot / n } else { 0.0 }
}

/// The evaluator embedding of a caption.
pub fn text_query(
    evaluator: &mut Evaluator,
    text: &mut TextEncoder,
    caption: &str,
) -> Result<Vec<f32>, SearchError> {
    let minilm = text.encode(&[caption])?;
    Ok(evaluator.embed_texts(&minilm)?.remove(0))
}

/// The evaluator embedding of a motion file (its first take, or `take`), cleaned by the
/// built-in pipeline as `uvu tokenize` cleans it.
pub fn file_query(
    evaluator: &mut Evaluator,
    text: &mut TextEncoder,
    path: &Path,
    take: Option<&str>,
) -> Result<Vec<f32>, SearchError> {
    let p = tokenize::prepare(path, take, text)?;
    let v = evaluator.embed_motions(&[&p.theta.values], p.theta.frames, &p.input)?;
    Ok(v.into_iter().next().unwrap_or_default())
}

/// Text -> motion recall over the clips of `split` (`all`: every clip): each caption of
/// each clip queries those clips; a hit at rank <= k is its own clip (`own`) or any clip
/// with that caption among its texts (`caption`, which counts windows of one file and
/// clips that share a label alike).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Recall {
    pub split: String,
    pub clips: usize,
    pub queries: usize,
    /// R@1, R@5, R@10, own clip.
    pub own: [f64; 3],
    /// R@1, R@5, R@10, any clip with the caption.
    pub caption: [f64; 3],
    /// Mean seconds per query: the text tower and the scan of every clip of the split.
    pub seconds_per_query: f64,
}

/// Measures [`Recall`] (see there) of `index` on `split`.
pub fn recall(
    index: &Index,
    evaluator: &mut Evaluator,
    text: &mut TextEncoder,
    split: &str,
) -> Result<Recall, SearchError> {
    let subset = Index {
        clips: index
            .clips
            .iter()
            .filter(|c| split == "all" || c.split == split)
            .cloned()
            .collect(),
        built: false,
    };
    let mut r = Recall {
        split: split.to_string(),
        clips: subset.clips.len(),
        ..Recall::default()
    };
    let started = std::time::Instant::now();
    for clip in &subset.clips {
        for caption in &clip.texts {
            let hits = subset.nearest(&text_query(evaluator, text, caption)?, 10, None);
            let own = hits.iter().position(|h| h.id == clip.id);
            let any = hits.iter().position(|h| h.texts.contains(caption));
            for (i, k) in [1, 5, 10].into_iter().enumerate() {
                r.own[i] += f64::from(u8::from(own.is_some_and(|p| p < k)));
                r.caption[i] += f64::from(u8::from(any.is_some_and(|p| p < k)));
            }
            r.queries += 1;
        }
    }
    if r.queries == 0 {
        return Err(SearchError::Invalid(format!(
            "no clip of split {split:?} has a caption to query with"
        )));
    }
    let n = r.queries as f64;
    r.seconds_per_query = started.elapsed().as_secs_f64() / n;
    r.own = r.own.map(|x| x / n);
    r.caption = r.caption.map(|x| x / n);
    Ok(r)
}

impl From<BuildError> for SearchError {
    fn from(e: BuildError) -> SearchError {
        SearchError::Eval(e.into())
    }
}
