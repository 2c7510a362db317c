//! `uvu export --format humanml3d`: a dataset built with `--source humanml3d` as the folder
//! HumanML3D's scripts make, so that MoMask, T2M-GPT and MDM load it unchanged:
//! `new_joint_vecs/NAME.npy` ((T - 1) x 263, [`crate::features::humanml3d`]),
//! `new_joints/NAME.npy` ((T - 1) x 22 x 3, the positions the features hold), `Mean.npy`
//! and `Std.npy` (263, over the train split by default), `texts/NAME.txt`, `train.txt`,
//! `val.txt`, `test.txt`, `train_val.txt`, `all.txt` and `manifest.json` (what was made and
//! how). All arrays float32, as HumanML3D's.
//!
//! A clip's windows (`humanml3d/NAME#0`, `#1`, ...) are joined back into NAME. Captions are
//! copied from `INPUT/texts/NAME.txt` (the build's `--input`, or `--input`), a mirrored
//! `MNAME` without its own file taking NAME's with left and right swapped as the build does;
//! without the input folder they are the dataset's texts, tagged `word/OTHER`.
//!
//! Frame rate: the build keeps every `int(fps / 20)`-th frame and calls it 20 fps, as
//! HumanML3D does, so a 50 fps file becomes 25 fps played as 20. `fix_stride` instead
//! samples such clips at exactly 20 fps from the raw AMASS file (joint positions
//! interpolated linearly between raw frames, over the raw frames the cut covers) and lists
//! them in the manifest.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use glam::DVec3;
use serde::Serialize;

use super::build::{BuildError, io_err, read_json};
use super::shards::{self, MotionRow, SkeletonRow};
use super::{clip_motion, motion_shards};
use crate::features::humanml3d::{self as h3d, DIM, JOINTS, MeanStd};
use crate::ingest::amass;
use crate::ingest::humanml3d::{parse_captions, swap_sides};
use crate::progress::Progress;

/// How `Mean.npy` and `Std.npy` are computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StatsOver {
    /// The train split's clips (what a model trained on it may see).
    Train,
    /// Every clip exported (what cal_mean_variance.ipynb does over its folder).
    All,
}

/// Options of [`export`].
#[derive(Clone, Debug)]
pub struct Options {
    /// The HumanML3D folder the dataset was built from (default: the build's `--input`).
    pub input: Option<PathBuf>,
    pub fix_stride: bool,
    pub stats_over: StatsOver,
    /// Replace what the output folder holds.
    pub force: bool,
}

/// Where the captions of the clips came from.
#[derive(Clone, Debug, Default, Serialize)]
pub struct TextCounts {
    pub from_input: usize,
    pub from_dataset: usize,
    pub none: usize,
}

/// A clip of the dataset not exported, and why.
#[derive(Clone, Debug, Serialize)]
pub struct Skipped {
    pub id: String,
    pub reason: String,
}

/// `manifest.json` of the export (and its `--json` summary).
#[derive(Clone, Debug, Serialize)]
pub struct Manifest {
    pub format: &'static str,
    pub uvu_version: &'static str,
    pub dataset: String,
    pub input: Option<String>,
    pub clips: usize,
    pub frames: u64,
    pub splits: BTreeMap<String, usize>,
    /// `reference` (every int(fps / 20)-th frame, labelled 20 fps) or `exact`.
    pub stride: &'static str,
    /// The clips sampled at exactly 20 fps from their raw file (`exact` only).
    pub resampled: Vec<String>,
    pub mean_std_over: &'static str,
    pub mean_std_rows: u64,
    pub texts: TextCounts,
    /// Clips of other sources and augmented clips, by source.
    pub not_humanml3d: BTreeMap<String, usize>,
    pub skipped: Vec<Skipped>,
    pub reference: &'static str,
    pub seconds: f64,
}

/// The files an export folder is made of (what `force` replaces).
fn is_export_file(name: &str) -> bool {
    matches!(
        name,
        "new_joint_vecs"
            | "new_joints"
            | "texts"
            | "Mean.npy"
            | "Std.npy"
            | "train.txt"
            | "val.txt"
            | "test.txt"
            | "train_val.txt"
            | "all.txt"
            | "manifest.json"
    )
}

/// `NAME` of a clip id `humanml3d/NAME#W`, and `W`.
fn name_of(id: &str) -> Option<(&str, usize)> {
    let (name, w) = id.strip_prefix("humanml3d/")?.rsplit_once('#')?;
    Some((name, w.parse().ok()?)).filter(|_| !name.contains(['#', '+']))
}

/// An `.npy` file (version 1.0, little-endian float32, C order) of `values` in `shape`.
#[must_use]
pub fn npy_f32(shape: &[usize], values: impl Iterator<Item = f64>) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
    let dims = if dims.len() == 1 {
        format!("{},", dims[0])
    } else {
        dims.join(", ")
    };
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({dims}), }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend((header.len() as u16).to_le_bytes());
    out.extend(header.as_bytes());
    for v in values {
        out.extend((v as f32).to_le_bytes());
    }
    out
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), BuildError> {
    std::fs::write(path, bytes).map_err(io_err(path))
}

/// The build's `--input`, from the dataset's build.json where it has one.
fn build_input(data: &Path) -> Option<PathBuf> {
    #[derive(serde::Deserialize)]
    struct Input {
        input: String,
    }
    read_json::<Input>(&data.join("build.json"))
        .ok()
        .map(|b| PathBuf::from(b.input))
        .filter(|p| !p.as_os_str().is_empty())
}

/// The raw AMASS file of a clip, read at its own rate (positions `T * 22`, Y up), cached.
struct RawCache {
    path: String,
    fps: f64,
    positions: Vec<DVec3>,
}

/// Joint positions `frames * 22` of the clip `rows` (its windows in order), SMPL order.
fn dataset_positions(
    rows: &[MotionRow],
    skeletons: &HashMap<String, SkeletonRow>,
) -> Result<Vec<DVec3>, String> {
    let mut out = Vec::new();
    for row in rows {
        let s = skeletons
            .get(&row.skeleton)
            .ok_or_else(|| format!("skeleton {} is not in skeletons.parquet", row.skeleton))?;
        let order: Vec<usize> = amass::SMPL_BODY
            .iter()
            .map(|(name, ..)| s.names.iter().position(|n| n == name))
            .collect::<Option<_>>()
            .filter(|_| s.names.len() == JOINTS)
            .ok_or("not the 22-joint SMPL body of --source humanml3d")?;
        let (_, positions) = clip_motion(row, s, false).world();
        for f in positions.chunks_exact(JOINTS) {
            out.extend(order.iter().map(|&j| f[j]));
        }
    }
    Ok(out)
}

/// The clip `rows` sampled at exactly 20 fps from its raw AMASS file under `input`, or
/// None when the file's rate is a multiple of 20 (the dataset's frames are exact then).
fn exact_positions(
    input: &Path,
    rows: &[MotionRow],
    mirrored: bool,
    cache: &mut Option<RawCache>,
) -> Result<Option<Vec<DVec3>>, String> {
    let rel = &rows[0].raw_path;
    if cache.as_ref().is_none_or(|c| &c.path != rel) {
        let path = input.join(rel);
        let bytes = crate::fsio::read_file(&path, crate::fsio::MAX_FILE_BYTES)
            .map_err(|e| e.to_string())?;
        let file = amass::parse(&bytes, &path.display().to_string()).map_err(|e| e.to_string())?;
        let (motion, _) = amass::to_motion(&file, None, rel).map_err(|e| e.to_string())?;
        *cache = Some(RawCache {
            path: rel.clone(),
            fps: file.fps,
            positions: motion.world().1,
        });
    }
    let raw = cache.as_ref().expect("just read");
    let ratio = raw.fps / 20.0;
    if (ratio - ratio.round()).abs() < 1e-9 {
        return Ok(None);
    }
    let step = ratio.floor();
    let frames: i64 = rows.iter().map(|r| r.frames).sum();
    let raw_frames = raw.positions.len() / JOINTS;
    let first = rows[0].raw_start_frame as f64;
    let last = (first + frames as f64 * step - 1.0).min(raw_frames as f64 - 1.0);
    let n = ((last - first) / ratio + 1e-9).floor() as usize + 1;
    let mut out = Vec::with_capacity(n * JOINTS);
    for i in 0..n {
        let x = first + i as f64 * ratio;
        let (a, w) = (x.floor() as usize, x - x.floor());
        let b = (a + 1).min(raw_frames - 1);
        for j in 0..JOINTS {
            let (pa, pb) = (raw.positions[a * JOINTS + j], raw.positions[b * JOINTS + j]);
            out.push(pa + (pb - pa) * w);
        }
    }
    Ok(Some(if mirrored {
        h3d::swap_left_right(&out)
    } else {
        out
    }))
}

/// The caption file of clip `name`: from the input's texts (a mirrored clip without its
/// own file: its source's, sides swapped), else the dataset's texts; None when it has none.
fn caption_file(
    input: Option<&Path>,
    name: &str,
    rows: &[MotionRow],
    counts: &mut TextCounts,
) -> Option<String> {
    if let Some(texts) = input.map(|i| i.join("texts")) {
        if let Ok(text) = std::fs::read_to_string(texts.join(format!("{name}.txt"))) {
            counts.from_input += 1;
            return Some(text);
        }
        let source = name
            .strip_prefix('M')
            .and_then(|n| std::fs::read_to_string(texts.join(format!("{n}.txt"))).ok());
        if let Some(captions) = source.and_then(|t| parse_captions(&t, name).ok()) {
            counts.from_input += 1;
            return Some(
                captions
                    .iter()
                    .map(|c| {
                        let (text, tokens) = (swap_sides(&c.text), swap_sides(&c.tokens));
                        format!("{text}#{tokens}#{:?}#{:?}\n", c.from_s, c.to_s)
                    })
                    .collect(),
            );
        }
    }
    // Every window holds the whole-clip captions: each text once, in order.
    let mut texts: Vec<&String> = Vec::new();
    for t in rows.iter().flat_map(|r| &r.texts) {
        if !texts.contains(&t) {
            texts.push(t);
        }
    }
    if texts.is_empty() {
        counts.none += 1;
        return None;
    }
    counts.from_dataset += 1;
    Some(
        texts
            .iter()
            .map(|t| {
                let tokens: Vec<String> = t
                    .split(|c: char| !c.is_alphanumeric())
                    .filter(|w| !w.is_empty())
                    .map(|w| format!("{}/OTHER", w.to_lowercase()))
                    .collect();
                format!("{t}#{}#0.0#0.0\n", tokens.join(" "))
            })
            .collect(),
    )
}

/// Exports the humanml3d clips of dataset `data` into the folder `out` (see the module doc).
pub fn export(
    data: &Path,
    out: &Path,
    opts: &Options,
    progress: &dyn Progress,
) -> Result<Manifest, BuildError> {
    let started = std::time::Instant::now();
    let shard_paths = motion_shards(data)?;
    let skeletons: HashMap<String, SkeletonRow> =
        shards::read_skeletons(&data.join("skeletons.parquet"))?
            .into_iter()
            .map(|s| (s.skeleton.clone(), s))
            .collect();
    if let Some(i) = opts.input.as_ref().filter(|i| !i.is_dir()) {
        return Err(BuildError::Invalid(format!(
            "--input {}: not a folder",
            i.display()
        )));
    }
    let input = opts
        .input
        .clone()
        .or_else(|| build_input(data).filter(|i| i.is_dir()));
    if opts.fix_stride && input.is_none() {
        return Err(BuildError::Invalid(format!(
            "--fix-stride reads the raw AMASS files: {} records no build --input that exists \
             here; give --input DIR (the HumanML3D folder it was built from)",
            data.display()
        )));
    }
    // Windows per clip, so that a clip is exported as soon as all of its rows are read.
    let mut windows: HashMap<String, usize> = HashMap::new();
    for path in &shard_paths {
        let ids = shards::read_parquet(path, Some(&["id"]))?;
        let ids = ids.column("id").and_then(|c| c.str().cloned());
        let ids = ids.map_err(|e| BuildError::Invalid(format!("{}: {e}", path.display())))?;
        for (name, _) in ids.iter().flatten().filter_map(name_of) {
            *windows.entry(name.to_string()).or_default() += 1;
        }
    }
    if windows.is_empty() {
        return Err(BuildError::Invalid(format!(
            "{}: no clip of --source humanml3d (ids humanml3d/NAME#W) to export",
            data.display()
        )));
    }
    super::prepare_out_with(out, &[data], opts.force, is_export_file)?;
    for dir in ["new_joint_vecs", "new_joints", "texts"] {
        std::fs::create_dir_all(out.join(dir)).map_err(io_err(&out.join(dir)))?;
    }
    progress.set_total(windows.len() as u64);
    let mut m = Manifest {
        format: "humanml3d",
        uvu_version: env!("CARGO_PKG_VERSION"),
        dataset: data.display().to_string(),
        input: input.as_ref().map(|i| i.display().to_string()),
        clips: 0,
        frames: 0,
        splits: BTreeMap::new(),
        stride: if opts.fix_stride {
            "exact"
        } else {
            "reference"
        },
        resampled: Vec::new(),
        mean_std_over: match opts.stats_over {
            StatsOver::Train => "train",
            StatsOver::All => "all",
        },
        mean_std_rows: 0,
        texts: TextCounts::default(),
        not_humanml3d: BTreeMap::new(),
        skipped: Vec::new(),
        reference: "EricGuo5513/HumanML3D 9176e8f: motion_representation.ipynb process_file \
                    (feet_thre 0.002), recover_from_ric; cal_mean_variance.ipynb",
        seconds: 0.0,
    };
    let mut names: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut stats = MeanStd::default();
    let mut all_stats = MeanStd::default();
    let mut pending: HashMap<String, Vec<MotionRow>> = HashMap::new();
    let mut cache = None;
    for path in &shard_paths {
        for row in shards::read_motions(path)? {
            let Some((name, _)) = name_of(&row.id).filter(|_| row.augmented_from.is_none()) else {
                *m.not_humanml3d.entry(row.source.clone()).or_default() += 1;
                continue;
            };
            let name = name.to_string();
            let rows = pending.entry(name.clone()).or_default();
            rows.push(row);
            if rows.len() < windows[&name] {
                continue;
            }
            let mut rows = pending.remove(&name).expect("present");
            rows.sort_by_key(|r| name_of(&r.id).map(|(_, w)| w));
            progress.advance(1);
            let mirrored = name.starts_with('M');
            let exact = match (&input, opts.fix_stride) {
                (Some(input), true) => exact_positions(input, &rows, mirrored, &mut cache),
                _ => Ok(None),
            };
            let positions = match exact {
                Ok(Some(p)) => {
                    m.resampled.push(name.clone());
                    Ok(p)
                }
                Ok(None) => dataset_positions(&rows, &skeletons),
                Err(e) => Err(format!("--fix-stride: {e}")),
            };
            let features = positions.and_then(|p| h3d::features(&p).map_err(|e| e.0));
            let features = features.and_then(|f| {
                if f.iter().all(|v| v.is_finite()) {
                    Ok(f)
                } else {
                    Err("the features are not finite (a degenerate pose)".into())
                }
            });
            let features = match features {
                Ok(f) => f,
                Err(reason) => {
                    m.skipped.push(Skipped { id: name, reason });
                    continue;
                }
            };
            let n = features.len() / DIM;
            let file = format!("{name}.npy");
            write(
                &out.join("new_joint_vecs").join(&file),
                &npy_f32(&[n, DIM], features.iter().copied()),
            )?;
            let joints = h3d::recover_from_ric(&features);
            let flat = joints.iter().flat_map(|p| p.to_array());
            write(
                &out.join("new_joints").join(&file),
                &npy_f32(&[n, JOINTS, 3], flat),
            )?;
            if let Some(text) = caption_file(input.as_deref(), &name, &rows, &mut m.texts) {
                write(
                    &out.join("texts").join(format!("{name}.txt")),
                    text.as_bytes(),
                )?;
            }
            let split = rows[0].split.clone();
            if split == "train" {
                stats.add(&features);
            }
            all_stats.add(&features);
            m.clips += 1;
            m.frames += n as u64;
            *m.splits.entry(split.clone()).or_default() += 1;
            names.entry(split).or_default().push(name);
        }
    }
    let stats = match opts.stats_over {
        StatsOver::Train if stats.rows() > 0 => stats,
        StatsOver::Train => {
            m.mean_std_over = "all (the export has no train clip)";
            all_stats
        }
        StatsOver::All => all_stats,
    };
    m.mean_std_rows = stats.rows();
    let (mean, std) = stats.finish();
    write(&out.join("Mean.npy"), &npy_f32(&[DIM], mean.into_iter()))?;
    write(&out.join("Std.npy"), &npy_f32(&[DIM], std.into_iter()))?;
    let list = |splits: &[&str]| -> String {
        let mut all: Vec<&String> = splits
            .iter()
            .flat_map(|s| names.get(*s).into_iter().flatten())
            .collect();
        all.sort();
        all.iter().map(|n| format!("{n}\n")).collect()
    };
    for (file, splits) in [
        ("train.txt", &["train"][..]),
        ("val.txt", &["val"]),
        ("test.txt", &["test"]),
        ("train_val.txt", &["train", "val"]),
        ("all.txt", &["train", "val", "test"]),
    ] {
        write(&out.join(file), list(splits).as_bytes())?;
    }
    m.skipped.sort_by(|a, b| a.id.cmp(&b.id));
    m.seconds = started.elapsed().as_secs_f64();
    super::build::write_json(&out.join("manifest.json"), &m)?;
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_headers_align_to_64_bytes_and_say_the_shape() {
        let bytes = npy_f32(&[2, 3], (0..6).map(f64::from));
        let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + header_len) % 64, 0);
        let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
        assert!(header.contains("'shape': (2, 3)") && header.ends_with('\n'));
        assert_eq!(bytes.len(), 10 + header_len + 24);
        assert!(String::from_utf8_lossy(&npy_f32(&[263], std::iter::empty())).contains("(263,)"));
    }

    #[test]
    fn ids_give_names_and_windows() {
        assert_eq!(name_of("humanml3d/M000012#1"), Some(("M000012", 1)));
        assert_eq!(name_of("bvh/cmu/02_01#0"), None);
        assert_eq!(name_of("humanml3d/000012#0+mirror#0"), None);
    }
}
