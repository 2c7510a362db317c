//! `uvu build` and `uvu merge`: a raw folder to a dataset folder (CONTRACTS.md "Shards").
//!
//! Inputs are sorted by relative path and cut into chunks of `chunk_files` files. Each
//! chunk is processed in parallel (rayon), its clips that copy an earlier clip of the build
//! are left out, and it is written to `OUT/.chunks/chunk-NNNNN/` (its motion shards, one per
//! split, in the dataset's own format; skeletons; rejects; then `done.json` listing its
//! inputs with their sha256 and the copies) by a writer thread while the next chunk is
//! processed (two at a time): memory stays bounded by three chunks, a rerun skips
//! chunks whose inputs are unchanged, and `--shard I/N` gives worker I the chunks k with
//! k mod N = I. Merging reads the chunks' clip metadata in order (not Theta), dedupes
//! identical clips across all of them (the first wins; later ones become rejects "duplicate
//! of ID"), links each chunk shard into the dataset as `motions-NNNNN.parquet` (a copy where
//! no hard link can be made; rewritten only where the merge dropped a copy from it: a
//! worker's copy of another worker's clip), then writes `skeletons.parquet`,
//! `rejects.parquet` and `manifest.json`. A build without `--shard` merges itself, so one
//! build and N merged workers give the same bytes.

use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet};
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::manifest::{Counts, Manifest, PipelineRef};
use crate::clean::config::LoadedPipeline;
use crate::clean::{self, NearestNames};
use crate::dataset::shards::{self, MotionRow, RejectRow, ShardError, SkeletonRow};
use crate::model::text::nearest_names;
use crate::progress::Progress;

pub use super::file::{FileResult, process_file, skeleton_row, theta_row};
use super::{captions, humanml3d};

/// Chunks written at the same time (each by its own thread) while the next is processed.
const WRITERS: usize = 2;

/// What a build reads and writes.
#[derive(Clone, Debug)]
pub struct BuildOptions {
    /// The source kind (`bvh`, `objaverse`, `truebones`), the first part of every clip id;
    /// it picks the files read ([`source_extensions`]).
    pub source: String,
    pub input: PathBuf,
    pub out: PathBuf,
    pub pipeline: LoadedPipeline,
    /// `(i, n)`: this worker builds chunks k with k mod n == i and does not merge.
    pub shard: Option<(usize, usize)>,
    /// Files per chunk.
    pub chunk_files: usize,
    /// Replace what `out` holds, this build's own chunks too (without it the same build
    /// resumes, and anything else in `out` is refused).
    pub force: bool,
}

/// Why a build or merge failed (a rejected input is not a failure).
#[derive(Debug, Error)]
pub enum BuildError {
    #[error("{path}: {err}")]
    Io { path: String, err: std::io::Error },
    #[error(transparent)]
    Shard(#[from] ShardError),
    #[error(transparent)]
    File(#[from] crate::fsio::FileError),
    #[error("{0}")]
    Invalid(String),
}

pub(crate) fn io_err(path: &Path) -> impl Fn(std::io::Error) -> BuildError + '_ {
    move |err| BuildError::Io {
        path: path.display().to_string(),
        err,
    }
}

/// What a build or merge produced (`--json` prints it).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Summary {
    pub inputs: usize,
    pub clips: usize,
    pub rejects: usize,
    pub skeletons: usize,
    pub frames: u64,
    pub hours: f64,
    pub seconds: f64,
    /// Inputs of chunks that were already done and skipped.
    pub resumed_inputs: usize,
    /// Frames of window tails shorter than `min_frames`, dropped.
    pub tail_frames_dropped: u64,
    /// Rejects by stage, then reason.
    pub rejects_by_reason: BTreeMap<String, BTreeMap<String, usize>>,
    /// Raw names neither the name rules nor the nearest-neighbour fallback could map,
    /// with their counts over clips' skeletons.
    pub unmapped_names: BTreeMap<String, usize>,
    /// Raw names the rules could not map that took their nearest vocabulary phrase.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub nearest_names: BTreeMap<String, crate::clean::names_pass::Nearest>,
    /// What the build could not do but did not stop for (no text encoder for the name
    /// embeddings).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

/// The MiniLM embedding of every name (models/text-encoder through ONNX Runtime, as
/// `train/` computes them) by the encoder that `text` holds (the names pass's fallback: one
/// load per build, none where its cache has every name); a name gets the same bytes
/// wherever it is embedded. Without the text encoder, the error says how to get it.
pub fn name_table(
    names: &BTreeSet<String>,
    text: &NearestNames,
) -> Result<HashMap<String, Vec<f32>>, String> {
    if names.is_empty() {
        return Ok(HashMap::new());
    }
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    Ok(names.iter().cloned().zip(text.embed(&refs)?).collect())
}

/// The canonical names of `rows`.
fn canonical_names(rows: &[SkeletonRow]) -> BTreeSet<String> {
    rows.iter()
        .flat_map(|r| r.canonical_names.iter().cloned())
        .collect()
}

/// Names embedded ahead of the merge ([`name_table`]): the names, and their table.
pub(crate) type Embedded = (BTreeSet<String>, Result<HashMap<String, Vec<f32>>, String>);

/// Fills every row's `name_embeddings` with the embeddings of its canonical names (those of
/// `ahead` where it has exactly these names, else [`name_table`]); without the text encoder
/// the rows keep none and `summary` gets a warning that says why.
pub(crate) fn embed_names_or_warn(
    rows: &mut [SkeletonRow],
    text: &NearestNames,
    ahead: Option<Embedded>,
    summary: &mut Summary,
) {
    let names = canonical_names(rows);
    let table = match ahead {
        Some((ahead, table)) if ahead == names => table,
        _ => name_table(&names, text),
    };
    match table {
        Ok(table) => {
            for r in rows {
                r.name_embeddings = r
                    .canonical_names
                    .iter()
                    .flat_map(|n| table[n].iter().copied())
                    .collect();
            }
        }
        Err(e) => summary
            .warnings
            .push(format!("skeletons.parquet has no name_embeddings: {e}")),
    }
}

impl Summary {
    /// Sets `rejects` and `rejects_by_reason` from the reject rows.
    pub fn count_rejects(&mut self, rejects: &[RejectRow]) {
        self.rejects = rejects.len();
        for r in rejects {
            *self
                .rejects_by_reason
                .entry(r.stage.clone())
                .or_default()
                .entry(r.reason.clone())
                .or_default() += 1;
        }
    }
}

/// Removes the `motions-*.parquet` files of `out` not in `written`: shards of an earlier
/// run with more shards would be read as part of this one.
pub(crate) fn remove_stale_shards(out: &Path, written: &[String]) -> Result<(), BuildError> {
    for entry in std::fs::read_dir(out).map_err(io_err(out))? {
        let name = entry
            .map_err(io_err(out))?
            .file_name()
            .to_string_lossy()
            .into_owned();
        if name.starts_with("motions-") && name.ends_with(".parquet") && !written.contains(&name) {
            let stale = out.join(&name);
            std::fs::remove_file(&stale).map_err(io_err(&stale))?;
        }
    }
    Ok(())
}

/// The reject of a clip at `raw_path` whose motion clip `original` has.
fn duplicate(raw_path: String, original: &str) -> RejectRow {
    RejectRow {
        raw_path,
        stage: "dedupe".into(),
        reason: format!("duplicate of {original}"),
    }
}

/// The clips kept across the shards of a merge: the first of each motion (content hash)
/// wins, a later one becomes a reject "duplicate of ID".
#[derive(Default)]
pub(crate) struct Dedupe {
    seen: HashMap<String, String>,
    pub counts: Counts,
}

impl Dedupe {
    /// `rows` without the duplicates of earlier rows (those go to `rejects`); the kept ones
    /// are counted in `summary` and `self.counts`.
    pub(crate) fn keep(
        &mut self,
        rows: Vec<MotionRow>,
        summary: &mut Summary,
        rejects: &mut Vec<RejectRow>,
    ) -> Vec<MotionRow> {
        let mut kept = Vec::new();
        for row in rows {
            if let Some(original) = self.seen.get(&row.content_hash) {
                rejects.push(duplicate(row.raw_path, original));
                continue;
            }
            self.seen.insert(row.content_hash.clone(), row.id.clone());
            self.counts.add(&row);
            summary.frames += row.frames as u64;
            summary.hours += row.frames as f64 / row.fps / 3600.0;
            kept.push(row);
        }
        summary.clips += kept.len();
        kept
    }

    /// [`Dedupe::keep`] over the motion shard `file` (one split), read without Theta: where
    /// every clip is kept it becomes the next shard of `out` as it is (a hard link, or a
    /// copy), where some are it is rewritten without the others, where none is it is left
    /// out. Returns the kept clips' metadata.
    pub(crate) fn shard(
        &mut self,
        file: &Path,
        out: &Path,
        written: &mut Vec<String>,
        summary: &mut Summary,
        rejects: &mut Vec<RejectRow>,
    ) -> Result<Vec<MotionRow>, BuildError> {
        let rows = shards::read_motion_metadata(file)?;
        let all = rows.len();
        let kept = self.keep(rows, summary, rejects);
        if kept.is_empty() {
            return Ok(kept);
        }
        let name = format!("motions-{:05}.parquet", written.len());
        let to = out.join(&name);
        if kept.len() == all {
            link_or_copy(file, &to)?;
        } else {
            let ids: HashSet<&str> = kept.iter().map(|r| r.id.as_str()).collect();
            let mut rows = shards::read_motions(file)?;
            rows.retain(|r| ids.contains(r.id.as_str()));
            shards::write_motions(&to, rows)?;
        }
        written.push(name);
        Ok(kept)
    }
}

/// `to` as a hard link to `from` (the same bytes, no copy), or a copy where the folders'
/// file system cannot link; through a temporary name and a rename, as every shard.
fn link_or_copy(from: &Path, to: &Path) -> Result<(), BuildError> {
    let tmp = to.with_extension("parquet.tmp");
    let _ = std::fs::remove_file(&tmp);
    if std::fs::hard_link(from, &tmp).is_err() {
        std::fs::copy(from, &tmp).map_err(io_err(from))?;
    }
    std::fs::rename(&tmp, to).map_err(io_err(to))?;
    // Where `to` was already that file (a resumed build), the rename did nothing.
    let _ = std::fs::remove_file(&tmp);
    Ok(())
}

/// `done.json` of a chunk: its inputs, their hashes, and what it produced.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
struct ChunkDone {
    chunk: usize,
    inputs: Vec<(String, String)>,
    tail_frames_dropped: u64,
    unmapped_names: BTreeMap<String, usize>,
    #[serde(default)]
    nearest_names: BTreeMap<String, usize>,
    /// sha256 of the side files the chunk read (HumanML3D's index, splits and captions).
    #[serde(default)]
    side_sha256: String,
    /// Its motion shards, one per split in shard order (empty in chunks of an older uvu,
    /// which are built again).
    #[serde(default)]
    shards: Vec<String>,
    /// The clips left out of its shards as copies of an earlier clip of the build (each
    /// becomes a reject "duplicate of ID" in the merge).
    #[serde(default)]
    duplicates: Vec<ClipCopy>,
}

/// A clip whose content hash an earlier clip has.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
struct ClipCopy {
    id: String,
    raw_path: String,
    content_hash: String,
}

/// The clips of `results` whose content hash `known` (the clips of this build's earlier
/// chunks) or an earlier clip of theirs has; the others' hashes are added to `known`.
/// Leaving them out of the chunk's shards is what lets the merge link the shards as they
/// are; copies of other workers' chunks are dropped by the merge.
fn copies(results: &[FileResult], known: &mut HashSet<String>) -> Vec<ClipCopy> {
    results
        .iter()
        .flat_map(|r| &r.motions)
        .filter(|m| !known.insert(m.content_hash.clone()))
        .map(|m| ClipCopy {
            id: m.id.clone(),
            raw_path: m.raw_path.clone(),
            content_hash: m.content_hash.clone(),
        })
        .collect()
}

/// `build.json` of a build folder: what every chunk of it was built with.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
struct BuildInfo {
    source: String,
    /// The real path of `--input` (a rerun with the same one resumes).
    #[serde(default)]
    input: String,
    pipeline_file: String,
    pipeline_sha256: String,
    inputs: usize,
    chunks: usize,
    chunk_files: usize,
    shard: Option<(usize, usize)>,
    /// The pipeline labels' licenses (the manifest and dataset card carry them).
    #[serde(default)]
    licenses: std::collections::BTreeMap<String, String>,
    /// How the clips' content hashes were made ([`super::file::CONTENT_HASH`]; empty: by
    /// an older uvu): only chunks with the same one dedupe against each other.
    #[serde(default)]
    content_hash: String,
}

/// The file extensions a source kind reads (ASCII case-insensitive).
#[must_use]
pub fn source_extensions(source: &str) -> &'static [&'static str] {
    match source {
        "objaverse" => &["glb", "gltf", "fbx", "bvh"],
        "truebones" => &["fbx", "bvh"],
        _ => &["bvh"],
    }
}

/// Every `.bvh` file under `input`, as `/`-separated paths relative to it, sorted.
pub fn discover(input: &Path) -> Result<Vec<String>, BuildError> {
    discover_with(input, &["bvh"])
}

/// Every file under `input` with one of these extensions (ASCII case ignored), as
/// `/`-separated paths relative to it, sorted ([`crate::fsio::walk`]).
pub fn discover_with(input: &Path, extensions: &[&str]) -> Result<Vec<String>, BuildError> {
    Ok(crate::fsio::walk(input, extensions)?.files)
}

fn chunk_dir(out: &Path, chunk: usize) -> PathBuf {
    out.join(".chunks").join(format!("chunk-{chunk:05}"))
}

/// Builds (or resumes) a dataset; merges it unless `shard` is set.
pub fn build(opts: &BuildOptions, progress: &dyn Progress) -> Result<Summary, BuildError> {
    let started = std::time::Instant::now();
    let input = std::fs::canonicalize(&opts.input)
        .map_err(io_err(&opts.input))?
        .display()
        .to_string();
    // `--force` starts over: a resumed build keeps the chunks an older uvu wrote, where it
    // hashed clips the same way.
    let begun = read_json::<BuildInfo>(&opts.out.join("build.json"))
        .ok()
        .filter(|b| {
            (
                &b.source,
                &b.input,
                &b.pipeline_sha256,
                b.chunk_files,
                b.shard,
            ) == (
                &opts.source,
                &input,
                &opts.pipeline.sha256,
                opts.chunk_files,
                opts.shard,
            )
        });
    let resumes = match begun {
        Some(b) if !opts.force && b.content_hash != super::file::CONTENT_HASH => {
            return Err(BuildError::Invalid(format!(
                "{}: begun by a uvu that hashed clips otherwise; it cannot resume: give --force \
                 to start over",
                opts.out.display()
            )));
        }
        Some(_) => !opts.force,
        None => false,
    };
    crate::fsio::check_out_dir(&opts.out, &[&opts.input])?;
    let side = match opts.source.as_str() {
        "humanml3d" => Some(humanml3d::load(&opts.input)?),
        _ => None,
    };
    let files = match &side {
        Some(ctx) => humanml3d::inputs(&opts.input, ctx)?,
        None => discover_with(&opts.input, source_extensions(&opts.source))?,
    };
    if files.is_empty() {
        let wanted: Vec<String> = source_extensions(&opts.source)
            .iter()
            .map(|x| format!(".{x}"))
            .collect();
        return Err(BuildError::Invalid(format!(
            "{}: no input file (--source {} reads {})",
            opts.input.display(),
            opts.source,
            wanted.join(", ")
        )));
    }
    if !resumes {
        super::prepare_out(&opts.out, &[&opts.input], opts.force)?;
    }
    let captions = captions::Captions::load(&opts.pipeline.pipeline.captions, &opts.input)?;
    let nearest = nearest_names();
    let size = opts.chunk_files.max(1);
    let chunks = files.len().div_ceil(size);
    let mine: Vec<usize> = (0..chunks)
        .filter(|k| opts.shard.is_none_or(|(i, n)| k % n == i))
        .collect();
    std::fs::create_dir_all(opts.out.join(".chunks")).map_err(io_err(&opts.out))?;
    let info = BuildInfo {
        source: opts.source.clone(),
        input,
        pipeline_file: opts.pipeline.file.clone(),
        pipeline_sha256: opts.pipeline.sha256.clone(),
        inputs: files.len(),
        chunks,
        chunk_files: size,
        shard: opts.shard,
        licenses: opts.pipeline.pipeline.licenses(),
        content_hash: super::file::CONTENT_HASH.into(),
    };
    write_json(&opts.out.join("build.json"), &info)?;
    progress.set_total(
        mine.iter()
            .map(|&k| chunk_len(files.len(), size, k) as u64)
            .sum(),
    );
    let side = Side {
        humanml3d: side.as_ref(),
        captions: &captions,
        nearest: &nearest,
    };
    let mut resumed = 0;
    let mut known = HashSet::new();
    // The canonical names of the skeletons of every chunk processed here.
    let mut names = BTreeSet::new();
    let ahead = std::thread::scope(|scope| {
        // The text encoder loads while the first chunk is processed (the names pass's
        // fallback and the name table need it), so no worker idles a core waiting for it.
        scope.spawn(|| nearest.available());
        // A chunk's write (one thread: encoding and compressing its shards) takes about as
        // long as processing the next on every core, so two chunks are written at a time
        // while a third is processed.
        let mut writing = std::collections::VecDeque::new();
        let wait = |w: std::thread::ScopedJoinHandle<Result<(), BuildError>>| {
            w.join().unwrap_or_else(|p| std::panic::resume_unwind(p))
        };
        for &k in &mine {
            let inputs = &files[k * size..((k + 1) * size).min(files.len())];
            if chunk_is_done(opts, k, inputs, &side, &mut known)? {
                resumed += inputs.len();
                continue;
            }
            let results = process_chunk(opts, inputs, &side, progress);
            let skeletons = results.iter().flat_map(|r| &r.skeletons);
            names.extend(skeletons.flat_map(|s| s.canonical_names.iter().cloned()));
            let copies = copies(&results, &mut known);
            while writing.len() >= WRITERS {
                wait(writing.pop_front().expect("not empty"))?;
            }
            let side_sha256 = side_sha256(&side);
            writing.push_back(
                scope.spawn(move || write_chunk(opts, k, inputs, results, side_sha256, copies)),
            );
        }
        // The merge's name embeddings, made while the last chunks are written (where every
        // chunk was processed here: the merge has these skeletons).
        let ahead = (opts.shard.is_none() && resumed == 0)
            .then(|| scope.spawn(|| (names.clone(), name_table(&names, &nearest))));
        writing.into_iter().try_for_each(wait)?;
        Ok::<_, BuildError>(
            ahead.map(|a| a.join().unwrap_or_else(|p| std::panic::resume_unwind(p))),
        )
    })?;
    let mut summary = if opts.shard.is_none() {
        merge_with(
            std::slice::from_ref(&opts.out),
            &opts.out,
            &nearest,
            None,
            ahead,
        )?
    } else {
        Summary {
            inputs: mine.iter().map(|&k| chunk_len(files.len(), size, k)).sum(),
            ..Summary::default()
        }
    };
    summary.resumed_inputs = resumed;
    summary.seconds = started.elapsed().as_secs_f64();
    Ok(summary)
}

fn chunk_len(total: usize, size: usize, k: usize) -> usize {
    ((k + 1) * size).min(total) - k * size
}

/// Whether chunk `k` was built from exactly these inputs (relative paths and sha256) and
/// the clips it left out as copies are still copies of `known` (the clips of this build's
/// earlier chunks) or of its own; if so its clips are added to `known`.
fn chunk_is_done(
    opts: &BuildOptions,
    k: usize,
    inputs: &[String],
    side: &Side,
    known: &mut HashSet<String>,
) -> Result<bool, BuildError> {
    let dir = chunk_dir(&opts.out, k);
    let Ok(text) = std::fs::read_to_string(dir.join("done.json")) else {
        return Ok(false);
    };
    let Ok(done) = serde_json::from_str::<ChunkDone>(&text) else {
        return Ok(false);
    };
    if done.inputs.len() != inputs.len()
        || done.side_sha256 != side_sha256(side)
        || done.shards.is_empty()
    {
        return Ok(false);
    }
    let cap = opts.pipeline.pipeline.max_file_bytes;
    let same = inputs
        .par_iter()
        .zip(&done.inputs)
        .all(|(rel, (path, sha))| {
            // A missing input (an index row's absent file) is done when it was missing then.
            rel == path
                && crate::fsio::read_file(&opts.input.join(rel), cap)
                    .map_or(sha.is_empty(), |b| &super::file::sha256_hex(&b) == sha)
        });
    if !same {
        return Ok(false);
    }
    let mut mine = HashSet::new();
    for shard in &done.shards {
        let Ok(rows) = shards::read_motion_metadata(&dir.join(shard)) else {
            return Ok(false);
        };
        mine.extend(rows.into_iter().map(|r| r.content_hash));
    }
    let copies_hold = done
        .duplicates
        .iter()
        .all(|c| known.contains(&c.content_hash) || mine.contains(&c.content_hash));
    if copies_hold {
        known.extend(mine);
    }
    Ok(copies_hold)
}

/// What a chunk reads besides its inputs: HumanML3D's side files, the caption rules.
struct Side<'a> {
    humanml3d: Option<&'a humanml3d::Context>,
    captions: &'a captions::Captions,
    nearest: &'a NearestNames,
}

fn side_sha256(side: &Side) -> String {
    let h = side.humanml3d.map_or("", |c| c.sha256.as_str());
    format!("{h}{}", side.captions.sha256)
}

/// Every input of a chunk through [`process_file`] (or HumanML3D's), in parallel.
fn process_chunk(
    opts: &BuildOptions,
    inputs: &[String],
    side: &Side,
    progress: &dyn Progress,
) -> Vec<FileResult> {
    let cx = clean::Context::new(&opts.pipeline.pipeline).with_nearest(side.nearest);
    // One file per piece of work: rayon's default pieces of consecutive files left one core
    // working through a run of them while the other had none left to take.
    inputs
        .par_iter()
        .with_max_len(1)
        .map(|rel| {
            let r = match side.humanml3d {
                Some(ctx) => humanml3d::process(&opts.input, rel, ctx, &cx),
                None => process_file(&opts.input, rel, &opts.source, &cx, side.captions),
            };
            progress.advance(1);
            r
        })
        .collect()
}

/// Writes chunk `k` (its motion shards, skeletons, rejects, then `done.json`).
fn write_chunk(
    opts: &BuildOptions,
    k: usize,
    inputs: &[String],
    results: Vec<FileResult>,
    side_sha256: String,
    copies: Vec<ClipCopy>,
) -> Result<(), BuildError> {
    let dir = chunk_dir(&opts.out, k);
    let _ = std::fs::remove_file(dir.join("done.json"));
    std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
    let mut motions = Vec::new();
    let mut skeletons: BTreeMap<String, SkeletonRow> = BTreeMap::new();
    let mut rejects = Vec::new();
    let mut done = ChunkDone {
        chunk: k,
        inputs: Vec::new(),
        tail_frames_dropped: 0,
        unmapped_names: BTreeMap::new(),
        nearest_names: BTreeMap::new(),
        side_sha256,
        shards: Vec::new(),
        duplicates: Vec::new(),
    };
    for (rel, r) in inputs.iter().zip(results) {
        done.inputs.push((rel.clone(), r.sha256));
        done.tail_frames_dropped += r.tail_frames_dropped;
        if !r.motions.is_empty() {
            for name in r.unmapped {
                *done.unmapped_names.entry(name).or_default() += 1;
            }
            for name in r.nearest {
                *done.nearest_names.entry(name).or_default() += 1;
            }
        }
        motions.extend(r.motions);
        for s in r.skeletons {
            skeletons.entry(s.skeleton.clone()).or_insert(s);
        }
        rejects.extend(r.rejects);
    }
    {
        let dropped: HashSet<&str> = copies.iter().map(|c| c.id.as_str()).collect();
        motions.retain(|r| !dropped.contains(r.id.as_str()));
    }
    done.duplicates = copies;
    for (i, rows) in super::split_groups(motions).into_iter().enumerate() {
        let name = format!("motions-{i}.parquet");
        shards::write_motions(&dir.join(&name), rows)?;
        done.shards.push(name);
    }
    let skeletons: Vec<SkeletonRow> = skeletons.into_values().collect();
    shards::write_skeletons(&dir.join("skeletons.parquet"), &skeletons)?;
    shards::write_rejects(&dir.join("rejects.parquet"), &rejects)?;
    write_json(&dir.join("done.json"), &done)
}

/// Writes `value` as pretty JSON to `path` atomically ([`crate::fsio::write_atomic`]).
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<(), BuildError> {
    let text = serde_json::to_string_pretty(value).expect("serializable") + "\n";
    Ok(crate::fsio::write_atomic(path, text.as_bytes())?)
}

pub(crate) fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, BuildError> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    serde_json::from_str(&text).map_err(|e| BuildError::Invalid(format!("{}: {e}", path.display())))
}

/// Unions the chunks of build folders (one build, or the workers of a `--shard` build),
/// dedupes clips across them and writes one dataset to `out`.
/// `out` must not be one of them; what it holds is replaced only with `force`.
/// Folders that are all complete datasets (manifest.json: builds of any source,
/// `uvu augment` outputs) are joined instead ([`super::join::join`]).
pub fn merge(data: &[PathBuf], out: &Path, force: bool) -> Result<Summary, BuildError> {
    let inputs: Vec<&Path> = data.iter().map(PathBuf::as_path).collect();
    crate::fsio::check_out_dir(out, &inputs)?;
    if data.iter().all(|d| d.join("manifest.json").is_file()) {
        return super::join::join(data, out, force);
    }
    merge_with(data, out, &nearest_names(), Some(force), None)
}

/// [`merge`] with the build's name fallback (for the `nearest_names` of the manifest) and
/// the names it embedded `ahead`.
/// Once the chunks are all found, `out` is readied ([`super::prepare_out`] with `force`),
/// or with `None` (a build merging its own folder) just created.
fn merge_with(
    data: &[PathBuf],
    out: &Path,
    nearest: &NearestNames,
    force: Option<bool>,
    ahead: Option<Embedded>,
) -> Result<Summary, BuildError> {
    let started = std::time::Instant::now();
    let infos: Vec<BuildInfo> = data
        .iter()
        .map(|d| read_json(&d.join("build.json")))
        .collect::<Result<_, _>>()?;
    let first = infos
        .first()
        .ok_or_else(|| BuildError::Invalid("merge needs at least one --data folder".into()))?;
    for (d, i) in data.iter().zip(&infos) {
        let same = (
            &i.source,
            &i.pipeline_sha256,
            i.inputs,
            i.chunks,
            i.chunk_files,
            &i.content_hash,
        ) == (
            &first.source,
            &first.pipeline_sha256,
            first.inputs,
            first.chunks,
            first.chunk_files,
            &first.content_hash,
        );
        if !same {
            let hashes = if i.content_hash == first.content_hash {
                String::new()
            } else {
                let name = |h: &str| {
                    if h.is_empty() {
                        "sha256".to_string()
                    } else {
                        h.to_string()
                    }
                };
                format!(
                    " (its clips' content hashes are {}, those of {} {}: build both with one uvu)",
                    name(&i.content_hash),
                    data[0].display(),
                    name(&first.content_hash)
                )
            };
            return Err(BuildError::Invalid(format!(
                "{} was built from other inputs or another pipeline than {}{hashes}",
                d.display(),
                data[0].display()
            )));
        }
    }
    // Each chunk from the first folder that has it done.
    let mut sources: Vec<Option<PathBuf>> = vec![None; first.chunks];
    for d in data {
        for (k, slot) in sources.iter_mut().enumerate() {
            if slot.is_none() && chunk_dir(d, k).join("done.json").is_file() {
                *slot = Some(chunk_dir(d, k));
            }
        }
    }
    let missing: Vec<String> = (0..first.chunks)
        .filter(|k| sources[*k].is_none())
        .map(|k| k.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(BuildError::Invalid(format!(
            "chunks {} are missing: build them (every --shard worker) before merging",
            missing.join(", ")
        )));
    }
    match force {
        Some(force) => super::prepare_out(
            out,
            &data.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
            force,
        )?,
        None => std::fs::create_dir_all(out).map_err(io_err(out))?,
    }
    let mut dedupe = Dedupe::default();
    let mut skeletons: BTreeMap<String, SkeletonRow> = BTreeMap::new();
    let mut rejects: Vec<RejectRow> = Vec::new();
    let mut summary = Summary {
        inputs: first.inputs,
        ..Summary::default()
    };
    let mut written = Vec::new();
    for dir in &sources {
        let dir = dir.as_ref().expect("checked above");
        let done: ChunkDone = read_json(&dir.join("done.json"))?;
        if done.shards.is_empty() {
            return Err(BuildError::Invalid(format!(
                "{}: a chunk written by an older uvu (one motions.parquet): run its build \
                 again, which rewrites it",
                dir.display()
            )));
        }
        summary.tail_frames_dropped += done.tail_frames_dropped;
        for (name, n) in done.unmapped_names {
            *summary.unmapped_names.entry(name).or_default() += n;
        }
        for name in done.nearest_names.into_keys() {
            if let Ok(Some(n)) = nearest.nearest(&name) {
                summary.nearest_names.insert(name, n);
            }
        }
        let before = written.len();
        for shard in &done.shards {
            let file = dir.join(shard);
            dedupe.shard(&file, out, &mut written, &mut summary, &mut rejects)?;
        }
        for c in done.duplicates {
            let original = dedupe.seen.get(&c.content_hash).ok_or_else(|| {
                BuildError::Invalid(format!(
                    "{}: clip {} copies a clip no earlier chunk has: run the build again",
                    dir.display(),
                    c.id
                ))
            })?;
            rejects.push(duplicate(c.raw_path, original));
        }
        if written.len() == before {
            // Every clip of the chunk was a duplicate (or it had none): one empty shard.
            super::write_split_shards(out, Vec::new(), &mut written)?;
        }
        for s in shards::read_skeletons(&dir.join("skeletons.parquet"))? {
            skeletons.entry(s.skeleton.clone()).or_insert(s);
        }
        rejects.extend(shards::read_rejects(&dir.join("rejects.parquet"))?);
    }
    remove_stale_shards(out, &written)?;
    rejects.sort();
    summary.count_rejects(&rejects);
    summary.skeletons = skeletons.len();
    let mut skeletons: Vec<SkeletonRow> = skeletons.into_values().collect();
    embed_names_or_warn(&mut skeletons, nearest, ahead, &mut summary);
    if !summary.unmapped_names.is_empty()
        && let Err(e) = nearest.available()
    {
        summary.warnings.push(format!(
            "names: no nearest-neighbour fallback for unmapped names: {e}"
        ));
    }
    shards::write_skeletons(&out.join("skeletons.parquet"), &skeletons)?;
    shards::write_rejects(&out.join("rejects.parquet"), &rejects)?;
    let pipeline = PipelineRef {
        file: first.pipeline_file.clone(),
        sha256: first.pipeline_sha256.clone(),
    };
    let manifest = Manifest {
        tail_frames_dropped: Some(summary.tail_frames_dropped),
        unmapped_names: Some(summary.unmapped_names.clone()),
        nearest_names: Some(summary.nearest_names.clone()),
        licenses: Some(first.licenses.clone()).filter(|l| !l.is_empty()),
        ..Manifest::of(
            &summary,
            first.source.clone(),
            pipeline,
            written,
            dedupe.counts,
        )
    };
    write_json(&out.join("manifest.json"), &manifest)?;
    super::card::write(out, &manifest)?;
    summary.seconds = started.elapsed().as_secs_f64();
    Ok(summary)
}
