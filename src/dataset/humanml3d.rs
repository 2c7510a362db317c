//! `uvu build --source humanml3d`: AMASS files cut, named, captioned and split by
//! HumanML3D's index.
//!
//! Layout of `--input DIR`:
//! - `DIR/index.csv`: HumanML3D's index (`source_path,start_frame,end_frame,new_name`);
//! - `DIR/amass/**.npz`: the AMASS root (`./pose_data/X.npy` in the index is `amass/X.npz`);
//! - `DIR/texts/NAME.txt`: captions (optional; a clip without a file has no texts);
//! - `DIR/train.txt`, `DIR/val.txt`, `DIR/test.txt`: HumanML3D's split (at least one).
//!
//! The inputs are the AMASS files found plus those the index names (found or not), and,
//! for HumanAct12 rows, their `pose_data/...` path. Each index row becomes a clip
//! `humanml3d/NAME#W` and its mirrored copy `humanml3d/MNAME#W` (by canonical left/right
//! names, [`crate::augment::mirror()`]), or a reject whose reason starts with `NAME: `:
//! no such file, not AMASS (HumanAct12), an empty frame range, not in the split files,
//! too short. An AMASS file that no row names is rejected "not in
//! index.csv": HumanML3D's split and captions do not cover it.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use super::build::{BuildError, discover_with};
use super::file::{ClipMeta, FileResult, add_windows, sha256_hex};
use crate::clean::{self, Clip};
use crate::ingest::amass;
use crate::ingest::humanml3d::{self as h3d, Caption, IndexRow};

/// The AMASS root inside `--input`.
pub const AMASS_DIR: &str = "amass";

/// HumanML3D's side files, loaded once per build.
pub struct Context {
    /// Index rows by the input they cut (`amass/X.npz`, or `pose_data/...` for HumanAct12).
    rows: BTreeMap<String, Vec<IndexRow>>,
    splits: HashMap<String, &'static str>,
    texts: PathBuf,
    /// sha256 over the index, the split files and the caption files, hex.
    pub sha256: String,
}

fn read_text(path: &Path) -> Result<String, BuildError> {
    std::fs::read_to_string(path).map_err(|err| BuildError::Io {
        path: path.display().to_string(),
        err,
    })
}

/// Reads `DIR/index.csv`, the split files and the list of caption files.
pub fn load(input: &Path) -> Result<Context, BuildError> {
    let index_path = input.join("index.csv");
    let index_text = read_text(&index_path)?;
    let rows = h3d::parse_index(&index_text, &index_path.display().to_string())
        .map_err(|e| BuildError::Invalid(e.to_string()))?;
    let mut by_input: BTreeMap<String, Vec<IndexRow>> = BTreeMap::new();
    for row in rows {
        let rel = match h3d::amass_path(&row.source_path) {
            Some(p) => format!("{AMASS_DIR}/{p}"),
            None => row
                .source_path
                .strip_prefix("./")
                .unwrap_or(&row.source_path)
                .to_string(),
        };
        by_input.entry(rel).or_default().push(row);
    }
    let mut files = Vec::new();
    for split in ["train", "val", "test"] {
        let path = input.join(format!("{split}.txt"));
        if path.is_file() {
            files.push((split, path.display().to_string(), read_text(&path)?));
        }
    }
    if files.is_empty() {
        return Err(BuildError::Invalid(format!(
            "{}: no train.txt, val.txt or test.txt (HumanML3D's split files)",
            input.display()
        )));
    }
    let splits = h3d::parse_splits(&files).map_err(|e| BuildError::Invalid(e.to_string()))?;
    let mut hash = index_text.clone();
    for (split, _, text) in &files {
        hash.push_str(split);
        hash.push_str(text);
    }
    let texts = input.join("texts");
    let mut names: Vec<PathBuf> = match std::fs::read_dir(&texts) {
        Ok(d) => d.filter_map(|e| e.ok().map(|e| e.path())).collect(),
        Err(_) => Vec::new(),
    };
    names.sort();
    for p in names {
        if let Ok(bytes) = std::fs::read(&p) {
            hash.push_str(&p.display().to_string());
            hash.push_str(&sha256_hex(&bytes));
        }
    }
    Ok(Context {
        rows: by_input,
        splits,
        texts,
        sha256: sha256_hex(hash.as_bytes()),
    })
}

/// The inputs: every `.npz` under `DIR/amass` and every input the index names, sorted.
pub fn inputs(input: &Path, ctx: &Context) -> Result<Vec<String>, BuildError> {
    let amass = input.join(AMASS_DIR);
    let mut all: BTreeSet<String> = ctx.rows.keys().cloned().collect();
    if amass.is_dir() {
        for rel in discover_with(&amass, &["npz"])? {
            all.insert(format!("{AMASS_DIR}/{rel}"));
        }
    }
    Ok(all.into_iter().collect())
}

/// One input: its index rows, each cut, cleaned, mirrored and windowed.
#[must_use]
pub fn process(input: &Path, rel: &str, ctx: &Context, cx: &clean::Context) -> FileResult {
    let pipeline = cx.pipeline;
    let rows = ctx.rows.get(rel).map_or(&[][..], Vec::as_slice);
    let bytes = crate::fsio::read_file(&input.join(rel), pipeline.max_file_bytes);
    let mut result = FileResult::new(bytes.as_ref().map_or(String::new(), |b| sha256_hex(b)));
    if rows.is_empty() {
        result.reject(rel, "index", "not in index.csv".into());
        return result;
    }
    let reject_all = |result: &mut FileResult, stage: &str, why: &str| {
        for row in rows {
            result.reject(rel, stage, format!("{}: {why}", row.name));
        }
    };
    if !rel.starts_with(&format!("{AMASS_DIR}/")) {
        reject_all(
            &mut result,
            "read",
            "not an AMASS file (HumanML3D ships HumanAct12 as joint positions, without SMPL \
             parameters)",
        );
        return result;
    }
    let bytes = match bytes {
        Ok(b) => b,
        Err(e) => {
            reject_all(&mut result, "read", &format!("{rel}: {}", e.reason()));
            return result;
        }
    };
    let motion = amass::parse(&bytes, rel).and_then(|file| {
        let step = amass::frame_step(file.fps, pipeline.fps).unwrap_or(1);
        amass::to_motion(&file, Some(pipeline.fps), rel).map(|(m, _)| (m, step))
    });
    let (motion, step) = match motion {
        Ok(m) => m,
        Err(e) => {
            reject_all(&mut result, "read", &e.to_string());
            return result;
        }
    };
    let mut whole = Clip::from_motion(&motion);
    whole.raw_step = step as f64;
    for row in rows {
        add_row(&whole, row, rel, ctx, cx, &mut result);
    }
    result
}

/// One index row: the cut, its passes, its windows, then its mirrored copy.
fn add_row(
    whole: &Clip,
    row: &IndexRow,
    rel: &str,
    ctx: &Context,
    cx: &clean::Context,
    result: &mut FileResult,
) {
    let pipeline = cx.pipeline;
    let prefix = format!("{}: ", row.name);
    let Some(split) = ctx.splits.get(&row.name).copied() else {
        result.reject(
            rel,
            "split",
            format!("{prefix}not in HumanML3D's split files"),
        );
        return;
    };
    let trim = h3d::trim_frames(&row.source_path);
    let range = whole
        .frames
        .checked_sub(trim)
        .filter(|&n| n > 0)
        .ok_or_else(|| {
            format!(
                "{} frames at {} fps, no more than the {trim} HumanML3D trims first",
                whole.frames, pipeline.fps
            )
        })
        .and_then(|n| h3d::slice_range(n, row.start_frame, row.end_frame));
    let (start, end) = match range {
        Ok(r) => r,
        Err(why) => {
            result.reject(rel, "index", format!("{prefix}{why}"));
            return;
        }
    };
    let captions = match read_captions(ctx, &row.name) {
        Ok(c) => c,
        Err(why) => {
            result.reject(rel, "read", format!("{prefix}{why}"));
            return;
        }
    };
    let mut clip = whole.slice(trim + start, trim + end);
    if let Err((stage, why)) = clean::run(&mut clip, cx) {
        result.reject(rel, stage, format!("{prefix}{}", why.0));
        return;
    }
    let label = pipeline.label(rel);
    let texts = |s: usize, n: usize| h3d::window_texts(&captions, clip.frames, s, n);
    let meta = ClipMeta {
        source: "humanml3d",
        rel,
        name: &row.name,
        label: &label,
        split,
        reason_prefix: &prefix,
        texts: &texts,
    };
    add_windows(&clip, &meta, pipeline, result);
    // HumanML3D's mirrored copy `M` + name: its own split entry where listed (the real
    // split files list every one, in its source's split), its own caption file where
    // present, else the source's captions with left and right swapped.
    let name = format!("M{}", row.name);
    let prefix = format!("{name}: ");
    let mirrored = match crate::augment::mirror(&clip) {
        Ok(m) => m.clip,
        Err(why) => {
            result.reject(rel, "mirror", format!("{prefix}{why}"));
            return;
        }
    };
    let split = ctx.splits.get(&name).copied().unwrap_or(split);
    let captions = match read_captions(ctx, &name) {
        Ok(c) if !c.is_empty() => c,
        Ok(_) => captions
            .iter()
            .map(|c| Caption {
                text: h3d::swap_sides(&c.text),
                tokens: h3d::swap_sides(&c.tokens),
                ..c.clone()
            })
            .collect(),
        Err(why) => {
            result.reject(rel, "read", format!("{prefix}{why}"));
            return;
        }
    };
    let texts = |s: usize, n: usize| h3d::window_texts(&captions, mirrored.frames, s, n);
    let meta = ClipMeta {
        name: &name,
        split,
        reason_prefix: &prefix,
        texts: &texts,
        ..meta
    };
    add_windows(&mirrored, &meta, pipeline, result);
}

/// The captions of clip `name` (none when it has no caption file).
fn read_captions(ctx: &Context, name: &str) -> Result<Vec<Caption>, String> {
    let path = ctx.texts.join(format!("{name}.txt"));
    match std::fs::read_to_string(&path) {
        Ok(text) => {
            h3d::parse_captions(&text, &path.display().to_string()).map_err(|e| e.to_string())
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Vec::new()),
        Err(e) => Err(format!("{}: {e}", path.display())),
    }
}
