//! The dataset commands: `uvu build`, `merge`, `stats`, `export`, `augment`, `passes`.

use std::path::PathBuf;

use anyhow::{Result, bail};
use uvu::augment::AugmentOptions;
use uvu::clean::config::LoadedPipeline;
use uvu::dataset::build::{self, BuildOptions, Summary};
use uvu::dataset::{Cell, Table};

use super::{Bar, motion_output, write_motion};

/// The raw sources `uvu build` reads (the first part of every clip id).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Source {
    Bvh,
    Humanml3d,
    Objaverse,
    Truebones,
}

impl Source {
    /// The name in clip ids and pipeline files.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Source::Bvh => "bvh",
            Source::Humanml3d => "humanml3d",
            Source::Objaverse => "objaverse",
            Source::Truebones => "truebones",
        }
    }
}

#[derive(clap::Args)]
pub struct BuildArgs {
    /// The source kind, the first part of every clip id. It picks the files read:
    /// bvh: every .bvh under --input; objaverse: .glb, .gltf, .fbx, .bvh; truebones:
    /// .fbx, .bvh, the species from each file's first folder (FBX and glTF give one clip
    /// per take, with ids SOURCE/RELPATH:TAKE#WINDOW). humanml3d: --input holds
    /// index.csv, amass/**.npz (the AMASS root: the index's ./pose_data/X.npy is
    /// amass/X.npz), texts/NAME.txt (captions, optional) and train.txt / val.txt /
    /// test.txt (HumanML3D's split).
    #[arg(long, value_enum)]
    pub source: Source,
    /// The raw folder (searched recursively; see --source for its layout).
    #[arg(long)]
    pub input: PathBuf,
    /// The dataset folder to write.
    #[arg(long)]
    pub out: PathBuf,
    /// The pipeline file (pipelines/*.toml); default: the source's own, built in
    /// (pipelines/SOURCE.toml; pipelines/bvh.toml for bvh).
    #[arg(long)]
    pub pipeline: Option<PathBuf>,
    /// Worker threads, 1 to 1024 (default: all cores).
    #[arg(long, value_parser = super::jobs, allow_hyphen_values = true)]
    pub jobs: Option<usize>,
    /// Build only part I of N (0-based, N up to 100000), for N machines; join them with
    /// `uvu merge`.
    #[arg(long, value_name = "I/N", value_parser = parse_shard, allow_hyphen_values = true)]
    pub shard: Option<(usize, usize)>,
    /// Files per chunk (the unit of resuming and of --shard).
    #[arg(long, default_value_t = 256, hide = true, value_parser = super::chunk_files, allow_hyphen_values = true)]
    pub chunk_files: usize,
    /// Replace what --out holds. Without it a rerun of the same build (same --source,
    /// --input, pipeline) resumes, and any other content of --out is refused.
    #[arg(long)]
    pub force: bool,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

impl TryFrom<&BuildArgs> for BuildOptions {
    type Error = anyhow::Error;

    fn try_from(a: &BuildArgs) -> Result<BuildOptions> {
        let source = a.source.name();
        let pipeline = match &a.pipeline {
            Some(p) => LoadedPipeline::load(p)?,
            None => LoadedPipeline::builtin_for(source),
        };
        Ok(BuildOptions {
            source: source.to_string(),
            input: a.input.clone(),
            out: a.out.clone(),
            pipeline,
            shard: a.shard,
            chunk_files: a.chunk_files,
            force: a.force,
        })
    }
}

/// `uvu build`.
pub fn build(a: &BuildArgs) -> Result<()> {
    let opts = BuildOptions::try_from(a)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.jobs.unwrap_or(0))
        .build()?;
    let bar = Bar::new(a.json, "files");
    let summary = pool.install(|| build::build(&opts, &bar))?;
    bar.0.finish_and_clear();
    if let (Some((i, n)), false) = (a.shard, a.json) {
        outln!(
            "shard {i}/{n}: {} inputs built into {} (not a dataset yet: when every worker is \
             done, `uvu merge --data DIR ...` over all {n} folders makes the dataset)",
            summary.inputs,
            a.out.display()
        );
        if summary.resumed_inputs > 0 {
            outln!(
                "  {} inputs were already done and skipped (a resumed worker)",
                summary.resumed_inputs
            );
        }
        return Ok(());
    }
    print_summary(&summary, a.json)
}

#[derive(clap::Args)]
pub struct MergeArgs {
    /// A worker's output folder, or a dataset folder (repeat for each).
    #[arg(long = "data", required = true)]
    pub data: Vec<PathBuf>,
    /// The dataset folder to write (none of the --data folders).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace what --out holds.
    #[arg(long)]
    pub force: bool,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `uvu merge`.
pub fn merge(a: &MergeArgs) -> Result<()> {
    let summary = build::merge(&a.data, &a.out, a.force)?;
    print_summary(&summary, a.json)
}

#[derive(clap::Args)]
pub struct StatsArgs {
    /// The dataset folder.
    #[arg(long)]
    pub data: PathBuf,
    /// Print the tables as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args)]
pub struct ExportArgs {
    /// The dataset folder.
    #[arg(long)]
    pub data: PathBuf,
    /// The clip id, e.g. `bvh/cmu/02_01#0`.
    #[arg(long, required_unless_present = "format")]
    pub clip: Option<String>,
    /// The file to write: .bvh, or .glb (glTF binary: a skinned node hierarchy and one
    /// animation); - for BVH on stdout.
    #[arg(short = 'o', long = "output", required_unless_present = "format")]
    pub output: Option<PathBuf>,
    /// Replace the output file (or folder, with --format) if it exists.
    #[arg(long)]
    pub force: bool,
    /// Joint names: raw (as in the source file), canonical (the names pass's), or safe
    /// (raw, with every character but letters, digits, `_` and `-` made `_`: three.js
    /// splits names at `:` and `.`, so `mixamorig:Hips` would stay still there).
    #[arg(long, value_enum, default_value_t = Names::Raw)]
    pub names: Names,
    /// The same as --names canonical.
    #[arg(long, conflicts_with = "names")]
    pub canonical_names: bool,
    /// Export the whole dataset as a folder in this format instead of one clip: humanml3d
    /// (a dataset built with --source humanml3d as HumanML3D's own folder: new_joint_vecs
    /// (T-1 x 263 features), new_joints, Mean.npy, Std.npy, texts, split files; what
    /// MoMask, T2M-GPT and MDM load).
    #[arg(long, value_enum, requires = "out", conflicts_with_all = ["clip", "output"])]
    pub format: Option<ExportFormat>,
    /// The folder --format writes.
    #[arg(long, requires = "format")]
    pub out: Option<PathBuf>,
    /// The HumanML3D folder the dataset was built from (captions, and the raw AMASS files
    /// for --fix-stride); default: the build's --input, where it still exists.
    #[arg(long, requires = "format")]
    pub input: Option<PathBuf>,
    /// Sample clips whose AMASS rate is not a multiple of 20 fps at exactly 20 fps from
    /// their raw file (HumanML3D keeps every int(fps / 20)-th frame: 50 fps plays 1.25x
    /// fast); the manifest lists them. Default: HumanML3D's frames.
    #[arg(long, requires = "format")]
    pub fix_stride: bool,
    /// Mean.npy and Std.npy over the train split, or over every clip exported (what
    /// HumanML3D's cal_mean_variance.ipynb does over its folder).
    #[arg(long, value_enum, default_value_t = StatsOver::Train, requires = "format")]
    pub stats_over: StatsOver,
    /// Print the export's manifest as JSON on stdout (--format).
    #[arg(long, requires = "format")]
    pub json: bool,
}

/// The folder formats of `uvu export --format`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    Humanml3d,
}

/// The clips Mean.npy and Std.npy are computed over.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum StatsOver {
    Train,
    All,
}

/// The joint names `uvu export` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Names {
    Raw,
    Canonical,
    Safe,
}

/// `uvu export`: the clip in diameter units, its root's OFFSET components zero where its
/// position channels replace them (so BVH readers that add the two read it alike).
pub fn export(a: &ExportArgs) -> Result<()> {
    if let (Some(ExportFormat::Humanml3d), Some(out)) = (a.format, &a.out) {
        return export_humanml3d(a, out);
    }
    let (Some(clip), Some(output)) = (&a.clip, &a.output) else {
        bail!("give --clip ID -o FILE, or --format humanml3d --out DIR");
    };
    let output = motion_output(output, a.force)?;
    let names = if a.canonical_names {
        Names::Canonical
    } else {
        a.names
    };
    let mut motion = uvu::dataset::export_clip(&a.data, clip, names == Names::Canonical)?;
    if names == Names::Safe {
        motion.skeleton.names = uvu::skeleton::safe_names(&motion.skeleton.names);
    }
    motion.skeleton.zero_replaced_offsets();
    write_motion(&motion, Some(clip), &output)
}

/// `uvu export --format humanml3d`.
fn export_humanml3d(a: &ExportArgs, out: &std::path::Path) -> Result<()> {
    use uvu::dataset::humanml3d_export as h3d;
    let opts = h3d::Options {
        input: a.input.clone(),
        fix_stride: a.fix_stride,
        stats_over: match a.stats_over {
            StatsOver::Train => h3d::StatsOver::Train,
            StatsOver::All => h3d::StatsOver::All,
        },
        force: a.force,
    };
    let bar = Bar::new(a.json, "clips");
    let m = h3d::export(&a.data, out, &opts, &bar)?;
    bar.0.finish_and_clear();
    if a.json {
        outln!("{}", serde_json::to_string(&m)?);
        return Ok(());
    }
    let splits: Vec<String> = m.splits.iter().map(|(s, n)| format!("{s} {n}")).collect();
    outln!(
        "{}: {} clips, {} frames ({}), Mean/Std over {} ({} rows), stride {}",
        out.display(),
        m.clips,
        m.frames,
        splits.join(", "),
        m.mean_std_over,
        m.mean_std_rows,
        m.stride
    );
    if !m.resampled.is_empty() {
        outln!(
            "  {} clips sampled at exactly 20 fps (manifest.json `resampled`)",
            m.resampled.len()
        );
    }
    outln!(
        "  captions: {} from the input folder, {} from the dataset, {} clips without",
        m.texts.from_input,
        m.texts.from_dataset,
        m.texts.none
    );
    for (source, n) in &m.not_humanml3d {
        outln!("  not exported: {n} clips of source {source} (or augmented)");
    }
    for s in &m.skipped {
        outln!("  skipped {}: {}", s.id, s.reason);
    }
    Ok(())
}

#[derive(clap::Args)]
pub struct AugmentArgs {
    /// The dataset folder to read (from `uvu build` or `uvu merge`).
    #[arg(long)]
    pub data: PathBuf,
    /// The dataset folder to write (not --data, not inside it).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace what --out holds.
    #[arg(long)]
    pub force: bool,
    /// Rest-pose variants per clip, 0 to 1000 (frames drawn from the seed).
    #[arg(long, value_name = "K", default_value_t = 0, value_parser = super::count, allow_hyphen_values = true)]
    pub rest_pose: usize,
    /// A mirrored copy of every clip.
    #[arg(long)]
    pub mirror: bool,
    /// Topology variants per clip, 0 to 1000.
    #[arg(long, value_name = "K", default_value_t = 0, value_parser = super::count, allow_hyphen_values = true)]
    pub topology: usize,
    /// The seed of every random choice.
    #[arg(long, default_value_t = 0, allow_hyphen_values = true)]
    pub seed: u64,
    /// Worker threads, 1 to 1024 (default: all cores).
    #[arg(long, value_parser = super::jobs, allow_hyphen_values = true)]
    pub jobs: Option<usize>,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

impl TryFrom<&AugmentArgs> for AugmentOptions {
    type Error = anyhow::Error;

    fn try_from(a: &AugmentArgs) -> Result<AugmentOptions> {
        if a.rest_pose == 0 && !a.mirror && a.topology == 0 {
            bail!("nothing to do: give --rest-pose K, --mirror and/or --topology K");
        }
        Ok(AugmentOptions {
            rest_pose: a.rest_pose,
            mirror: a.mirror,
            topology: a.topology,
            seed: a.seed,
        })
    }
}

/// `uvu augment`.
pub fn augment(a: &AugmentArgs) -> Result<()> {
    let opts = AugmentOptions::try_from(a)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.jobs.unwrap_or(0))
        .build()?;
    let bar = Bar::new(a.json, "clips");
    let summary =
        pool.install(|| uvu::dataset::augment::augment(&a.data, &a.out, &opts, a.force, &bar))?;
    bar.0.finish_and_clear();
    print_summary(&summary, a.json)
}

#[derive(clap::Args)]
pub struct PassesArgs {
    /// The pass to explain.
    #[arg(long, value_name = "NAME")]
    pub explain: Option<String>,
}

/// `I/N` with I < N <= 100000.
fn parse_shard(text: &str) -> Result<(usize, usize), String> {
    let parsed = text
        .split_once('/')
        .and_then(|(i, n)| Some((i.parse().ok()?, n.parse().ok()?)));
    match parsed {
        Some((i, n)) if i < n && n <= 100_000 => Ok((i, n)),
        _ => Err(format!(
            "{text:?}: want I/N with 0 <= I < N <= 100000 (e.g. 0/4)"
        )),
    }
}

fn print_summary(summary: &Summary, json: bool) -> Result<()> {
    for w in &summary.warnings {
        eprintln!("warning: {w}");
    }
    if json {
        outln!("{}", serde_json::to_string(summary)?);
        return Ok(());
    }
    outln!(
        "{} inputs -> {} clips ({} frames, {:.2} hours), {} skeletons, {} rejects in {:.1} s",
        summary.inputs,
        summary.clips,
        summary.frames,
        summary.hours,
        summary.skeletons,
        summary.rejects,
        summary.seconds
    );
    if summary.resumed_inputs > 0 {
        outln!(
            "  {} inputs were already done and skipped",
            summary.resumed_inputs
        );
    }
    for (stage, reasons) in &summary.rejects_by_reason {
        if stage == "dedupe" {
            let n: usize = reasons.values().sum();
            outln!("  rejected at dedupe: {n} duplicates of earlier clips (see rejects.parquet)");
            continue;
        }
        for (reason, n) in reasons {
            outln!("  rejected at {stage}: {n} x {reason}");
        }
    }
    if !summary.unmapped_names.is_empty() {
        let n: usize = summary.unmapped_names.values().sum();
        outln!(
            "  {} distinct joint names unmapped ({n} occurrences); see manifest.json",
            summary.unmapped_names.len()
        );
    }
    if !summary.nearest_names.is_empty() {
        outln!(
            "  {} distinct joint names mapped by their nearest vocabulary phrase; see manifest.json",
            summary.nearest_names.len()
        );
    }
    Ok(())
}

/// `uvu stats`.
pub fn stats(a: &StatsArgs) -> Result<()> {
    let (s, as_json) = (uvu::dataset::stats(&a.data)?, a.json);
    let tables = [
        ("per subset", &s.by_subset),
        ("per source, subset and split", &s.by_source_subset_split),
        ("rejects by stage and reason", &s.rejects),
    ];
    if as_json {
        let mut out = serde_json::Map::new();
        for (name, df) in tables {
            out.insert(
                name.replace([' ', ','], "_").replace("__", "_"),
                table_json(df),
            );
        }
        outln!("{}", serde_json::Value::Object(out));
        return Ok(());
    }
    // Plain tables that are easy to read and to diff.
    for (name, df) in tables {
        outln!("{name}");
        outln!("{}", table_text(df));
    }
    Ok(())
}

/// A table as a list of JSON objects, one per row.
fn table_json(t: &Table) -> serde_json::Value {
    let rows: Vec<serde_json::Value> = t
        .rows
        .iter()
        .map(|row| {
            let mut out = serde_json::Map::new();
            for (name, cell) in t.columns.iter().zip(row) {
                let v = match cell {
                    Cell::Text(s) => s.clone().into(),
                    Cell::Int(x) => (*x).into(),
                    Cell::Float(x) => (*x).into(),
                };
                out.insert((*name).to_string(), v);
            }
            serde_json::Value::Object(out)
        })
        .collect();
    serde_json::Value::Array(rows)
}

/// A table as aligned text columns.
fn table_text(t: &Table) -> String {
    let cells: Vec<Vec<String>> = t
        .rows
        .iter()
        .map(|row| {
            row.iter()
                .map(|cell| match cell {
                    Cell::Text(s) => s.clone(),
                    Cell::Int(x) => x.to_string(),
                    Cell::Float(x) => format!("{x:.3}"),
                })
                .collect()
        })
        .collect();
    let widths: Vec<usize> = (0..t.columns.len())
        .map(|c| {
            cells
                .iter()
                .map(|row| row[c].len())
                .chain([t.columns[c].len()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    let mut line = |row: &[&str]| {
        let parts: Vec<String> = row
            .iter()
            .zip(&widths)
            .map(|(v, w)| format!("{v:>w$}"))
            .collect();
        out.push_str("  ");
        out.push_str(&parts.join("  "));
        out.push('\n');
    };
    line(&t.columns);
    for row in &cells {
        line(&row.iter().map(String::as_str).collect::<Vec<_>>());
    }
    out
}

/// `uvu passes`.
pub fn passes(a: &PassesArgs) -> Result<()> {
    match a.explain.as_deref() {
        Some(name) => {
            let Some(p) = uvu::clean::pass(name) else {
                let names: Vec<&str> = uvu::clean::PASSES.iter().map(|p| p.name()).collect();
                bail!("no pass {name:?}; the passes are {}", names.join(", "));
            };
            outln!("{}\n\n{}", p.name(), p.doc());
        }
        None => {
            outln!("The cleaning passes, in their default order (`uvu passes --explain NAME`):");
            for p in uvu::clean::PASSES.iter() {
                let first = p.doc().lines().next().unwrap_or_default();
                let first = first.split(": ").next().unwrap_or(first);
                outln!("  {:<12} {first}", p.name());
            }
            outln!("Then: windows (`window`, `min_frames`), too-short clips rejected, dedupe.");
        }
    }
    Ok(())
}
