//! `uvu`: the command line. Parses arguments, runs the library, prints, maps errors to
//! the exit code.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use serde_json::json;

use indicatif::{ProgressBar, ProgressStyle};
use uvu::clean::config::LoadedPipeline;
use uvu::dataset::build::{self, BuildOptions};
use uvu::dataset::{Cell, Table};
use uvu::ingest::{self, Format, Take, bvh};
use uvu::progress::Progress;

/// UvU: build, clean and evaluate the Unified BVH Universe of motion data.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

mod cli;

use cli::model::{self as cli_model, ModelArgs};

#[derive(Subcommand)]
enum Command {
    /// Describe a motion file: joints, hierarchy, channels, frames, fps, diameter and
    /// anything the reader tolerated. FBX and glTF files hold takes (FBX animation
    /// stacks, glTF animations): all are listed (`takes`), one is described (`take`: the
    /// first, or the one --take names). Scene formats are sampled at their own frame rate
    /// (glTF has none: 30 fps).
    Info {
        /// The file to read (.bvh, .fbx, .gltf, .glb, or an AMASS .npz).
        file: PathBuf,
        /// The take to describe (an FBX stack or glTF animation name); default: the first.
        #[arg(long, value_name = "NAME")]
        take: Option<String>,
        /// Print one JSON object (keys as in CONTRACTS.md) instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Convert a motion file to BVH. BVH in gives the same hierarchy, names, channel
    /// layout and values out. FBX and glTF are sampled at --fps (default: the file's own
    /// frame rate; glTF has none: 30) and give one take: the first, or the one --take
    /// names (`uvu info` lists them). Joints whose translation is animated get position
    /// channels; rotations are written as Zrotation Xrotation Yrotation.
    Convert {
        /// The file to read (.bvh, .fbx, .gltf, .glb, or an AMASS .npz).
        input: PathBuf,
        /// The BVH file to write.
        #[arg(short = 'o', long = "output")]
        output: PathBuf,
        /// Frame rate to sample FBX and glTF at, or an npz at (every int(rate / F)-th
        /// frame, as HumanML3D does); default: the file's own rate. A BVH keeps its frames.
        #[arg(long, value_name = "F")]
        fps: Option<f64>,
        /// The take to convert (an FBX stack or glTF animation name); default: the first.
        #[arg(long, value_name = "NAME")]
        take: Option<String>,
    },
    /// Build a dataset from a raw folder: read every file, run the pipeline's passes, cut
    /// windows, dedupe, and write Parquet shards (motions-NNNNN, skeletons, rejects) and
    /// manifest.json. Every input ends up in the clips or in the rejects, with a reason.
    /// Resumable: a rerun skips the chunks of files already done (same paths, same
    /// sha256). Exits 0 when the build ran, even if inputs were rejected.
    Build {
        /// The source kind, the first part of every clip id. It picks the files read:
        /// bvh: every .bvh under --input; objaverse: .glb, .gltf, .fbx, .bvh; truebones:
        /// .fbx, .bvh, the species from each file's first folder (FBX and glTF give one clip
        /// per take, with ids SOURCE/RELPATH:TAKE#WINDOW). humanml3d: --input holds
        /// index.csv, amass/**.npz (the AMASS root: the index's ./pose_data/X.npy is
        /// amass/X.npz), texts/NAME.txt (captions, optional) and train.txt / val.txt /
        /// test.txt (HumanML3D's split).
        #[arg(long, value_parser = ["bvh", "humanml3d", "objaverse", "truebones"])]
        source: String,
        /// The raw folder (searched recursively; see --source for its layout).
        #[arg(long)]
        input: PathBuf,
        /// The dataset folder to write.
        #[arg(long)]
        out: PathBuf,
        /// The pipeline file (pipelines/*.toml); default: the source's built-in one
        /// (pipelines/bvh.toml or pipelines/humanml3d.toml).
        #[arg(long)]
        pipeline: Option<PathBuf>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Build only part I of N (0-based), for N machines; join them with `uvu merge`.
        #[arg(long, value_name = "I/N")]
        shard: Option<String>,
        /// Files per chunk (the unit of resuming and of --shard).
        #[arg(long, default_value_t = 256, hide = true)]
        chunk_files: usize,
        /// Print the summary as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Join the folders of `uvu build --shard I/N` workers into one dataset, deduping
    /// clips across them.
    Merge {
        /// A worker's output folder (repeat for each).
        #[arg(long = "data", required = true)]
        data: Vec<PathBuf>,
        /// The dataset folder to write.
        #[arg(long)]
        out: PathBuf,
        /// Print the summary as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Tables of a dataset: clips, frames, hours, skeletons and joints per subset; per
    /// source, subset and split; rejects by stage and reason.
    Stats {
        /// The dataset folder.
        #[arg(long)]
        data: PathBuf,
        /// Print the tables as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Write one clip of a dataset as BVH, in diameter units (the skeleton's diameter is
    /// 1), with only the root translating.
    Export {
        /// The dataset folder.
        #[arg(long)]
        data: PathBuf,
        /// The clip id, e.g. `bvh/cmu/02_01#0`.
        #[arg(long)]
        clip: String,
        /// The BVH file to write.
        #[arg(short = 'o', long = "output")]
        output: PathBuf,
        /// Use the canonical joint names instead of the raw ones.
        #[arg(long)]
        canonical_names: bool,
    },
    /// Augment a built dataset: rest-pose variants (the pose at a drawn frame becomes the
    /// rest pose; paper eqs. 1-4), mirrored copies (by canonical left/right names) and
    /// topology variants (a leaf chain dropped, a bone split, siblings reordered). Every
    /// variant keeps the source's world-space motion exactly (topology: on the joints both
    /// skeletons share). Writes a dataset folder of the augmented clips only, each with
    /// `augmented_from` and `augmentation` (JSON); variants that cannot be made (a
    /// skeleton without left/right pairs) are listed in rejects.parquet with the reason.
    /// The same seed gives the same output.
    Augment {
        /// The dataset folder to read (from `uvu build` or `uvu merge`).
        #[arg(long)]
        data: PathBuf,
        /// The dataset folder to write.
        #[arg(long)]
        out: PathBuf,
        /// Rest-pose variants per clip (frames drawn from the seed).
        #[arg(long, value_name = "K", default_value_t = 0)]
        rest_pose: usize,
        /// A mirrored copy of every clip.
        #[arg(long)]
        mirror: bool,
        /// Topology variants per clip.
        #[arg(long, value_name = "K", default_value_t = 0)]
        topology: usize,
        /// The seed of every random choice.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Worker threads (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Print the summary as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Tokenize a motion file: it is cleaned by the built-in BVH pipeline (diameter
    /// units, canonical names, 30 fps) and encoded; CODES.json holds `model`, `fps`,
    /// `frames` (T), `downsample` (r), `start_position` and `codes` (T/r lists of R ints,
    /// T rounded up to a multiple of r by repeating the last frame).
    Tokenize {
        /// The motion file (any format `uvu info` reads).
        input: PathBuf,
        /// The CODES.json to write.
        #[arg(short = 'o', long = "output")]
        output: PathBuf,
        #[command(flatten)]
        model: ModelArgs,
    },
    /// Decode CODES.json onto a skeleton: FILE's cleaned rest pose, raw joint names and
    /// units; frames and fps from CODES.json.
    Decode {
        /// A CODES.json from `uvu tokenize`.
        codes: PathBuf,
        /// The file whose skeleton the motion is decoded onto (any readable format).
        #[arg(long, value_name = "FILE")]
        skeleton: PathBuf,
        /// The BVH file to write.
        #[arg(short = 'o', long = "output")]
        output: PathBuf,
        #[command(flatten)]
        model: ModelArgs,
    },
    /// Motion transfer: SRC's motion encoded and decoded onto TARGET's skeleton (its
    /// cleaned rest pose, names and units).
    Transfer {
        /// The file whose motion is transferred.
        src: PathBuf,
        /// The file whose skeleton receives it (any readable format).
        #[arg(long = "to", value_name = "TARGET")]
        to: PathBuf,
        /// The BVH file to write.
        #[arg(short = 'o', long = "output")]
        output: PathBuf,
        #[command(flatten)]
        model: ModelArgs,
    },
    /// Encode and decode a file on its own skeleton; write the result and print MPJPE,
    /// MPJPE-NT (diameter units) and GeoDist (degrees) against the cleaned input.
    Reconstruct {
        /// The motion file.
        input: PathBuf,
        /// The BVH file to write.
        #[arg(short = 'o', long = "output")]
        output: PathBuf,
        #[command(flatten)]
        model: ModelArgs,
        /// Print the metrics as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Evaluate tokenizers on a dataset split: every clip reconstructed on its skeleton,
    /// MPJPE / MPJPE-NT / GeoDist per subset, and in the evaluator's space FID, diversity,
    /// R-Precision@1/2/3 and the matching score (batches of 32, repeated with a 95%
    /// interval). Writes metrics.json and prints a table (rows: models; columns: subset x
    /// metric). With --check, compares two metrics files instead.
    Eval {
        /// The dataset folder.
        #[arg(long, required_unless_present = "check")]
        data: Option<PathBuf>,
        /// A tokenizer folder; repeat for several (default: the shipped default NEC one).
        #[arg(long = "model", value_name = "DIR")]
        models: Vec<PathBuf>,
        /// The evaluator folder (default: the shipped default evaluator).
        #[arg(long, value_name = "DIR")]
        evaluator: Option<PathBuf>,
        /// The split to evaluate.
        #[arg(long, default_value = "test", value_parser = ["test", "train", "all"])]
        split: String,
        /// The metrics.json to write.
        #[arg(short = 'o', long = "output", required_unless_present = "check")]
        output: Option<PathBuf>,
        /// The table printed: md or csv.
        #[arg(long, default_value = "md", value_parser = ["md", "csv"])]
        table: String,
        /// A dataset from `uvu augment --topology K` of --data: also run the transfer
        /// benchmark (each clip decoded onto its perturbed skeletons, MPJPE on the shared
        /// joints against the exact ground truth, and the token-distance correlation).
        #[arg(long, value_name = "DIR")]
        transfer: Option<PathBuf>,
        /// Repeats of the shuffled text metrics and diversity.
        #[arg(long, default_value_t = 20)]
        repeats: usize,
        /// Compare BASELINE.json against --against: non-zero exit when a metric is worse by
        /// more than --tolerance (relative), in its own direction.
        #[arg(long, value_name = "BASELINE.json", requires = "against")]
        check: Option<PathBuf>,
        /// The metrics.json checked against the baseline.
        #[arg(long, value_name = "metrics.json")]
        against: Option<PathBuf>,
        /// Relative tolerance of --check.
        #[arg(long, default_value_t = 0.02)]
        tolerance: f64,
        /// Cores to use (0: all): that many tokenizer copies run batches side by side,
        /// each single-threaded; the text encoder and evaluator take as many intra-op
        /// threads.
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// List the cleaning passes, or print one's documentation.
    Passes {
        /// The pass to explain.
        #[arg(long, value_name = "NAME")]
        explain: Option<String>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Info { file, take, json } => info(&file, take.as_deref(), json),
        Command::Convert {
            input,
            output,
            fps,
            take,
        } => convert(&input, &output, fps, take.as_deref()),
        Command::Build {
            source,
            input,
            out,
            pipeline,
            jobs,
            shard,
            chunk_files,
            json,
        } => {
            let pipeline = match pipeline {
                Some(p) => LoadedPipeline::load(&p)?,
                None => LoadedPipeline::builtin_for(&source),
            };
            let shard = shard.as_deref().map(parse_shard).transpose()?;
            let opts = BuildOptions {
                source,
                input,
                out,
                pipeline,
                shard,
                chunk_files,
            };
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(jobs.unwrap_or(0))
                .build()?;
            let bar = Bar::new(json, "files");
            let summary = pool.install(|| build::build(&opts, &bar))?;
            bar.0.finish_and_clear();
            print_summary(&summary, json)
        }
        Command::Merge { data, out, json } => {
            let summary = build::merge(&data, &out)?;
            print_summary(&summary, json)
        }
        Command::Stats { data, json } => stats(&data, json),
        Command::Export {
            data,
            clip,
            output,
            canonical_names,
        } => {
            let motion = uvu::dataset::export_clip(&data, &clip, canonical_names)?;
            write_bvh(&motion, &output)
        }
        Command::Augment {
            data,
            out,
            rest_pose,
            mirror,
            topology,
            seed,
            jobs,
            json,
        } => {
            if rest_pose == 0 && !mirror && topology == 0 {
                bail!("nothing to do: give --rest-pose K, --mirror and/or --topology K");
            }
            let opts = uvu::augment::AugmentOptions {
                rest_pose,
                mirror,
                topology,
                seed,
            };
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(jobs.unwrap_or(0))
                .build()?;
            let bar = Bar::new(json, "clips");
            let summary =
                pool.install(|| uvu::dataset::augment::augment(&data, &out, &opts, &bar))?;
            bar.0.finish_and_clear();
            print_summary(&summary, json)
        }
        Command::Tokenize {
            input,
            output,
            model,
        } => cli_model::tokenize(&input, &output, &model),
        Command::Decode {
            codes,
            skeleton,
            output,
            model,
        } => cli_model::decode(&codes, &skeleton, &output, &model),
        Command::Transfer {
            src,
            to,
            output,
            model,
        } => cli_model::transfer(&src, &to, &output, &model),
        Command::Reconstruct {
            input,
            output,
            model,
            json,
        } => cli_model::reconstruct(&input, &output, &model, json),
        Command::Eval {
            data,
            models,
            evaluator,
            split,
            output,
            table,
            transfer,
            repeats,
            check,
            against,
            tolerance,
            threads,
        } => match (check, against) {
            (Some(baseline), Some(against)) => cli_model::check(&baseline, &against, tolerance),
            _ => cli_model::eval(&cli_model::EvalArgs {
                data: data.context("--data is required")?,
                models,
                evaluator,
                split,
                output: output.context("-o is required")?,
                table,
                transfer,
                repeats,
                threads,
            }),
        },
        Command::Passes { explain } => passes(explain.as_deref()),
    }
}

/// `I/N` with I < N.
fn parse_shard(text: &str) -> Result<(usize, usize)> {
    let parsed = text
        .split_once('/')
        .and_then(|(i, n)| Some((i.parse().ok()?, n.parse().ok()?)));
    match parsed {
        Some((i, n)) if i < n => Ok((i, n)),
        _ => bail!("--shard wants I/N with 0 <= I < N (e.g. 0/4), found {text:?}"),
    }
}

/// An indicatif bar on stderr (hidden when stderr is not a terminal, or with --json).
pub(crate) struct Bar(pub(crate) ProgressBar);

impl Bar {
    /// A bar counting `unit` (files, clips).
    pub(crate) fn new(hidden: bool, unit: &str) -> Bar {
        let bar = if hidden {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(0)
        };
        bar.set_style(
            ProgressStyle::with_template(&format!(
                "{{bar:40}} {{pos}}/{{len}} {unit}  {{per_sec}}  ETA {{eta}}  {{elapsed}}"
            ))
            .expect("a valid template"),
        );
        Bar(bar)
    }
}

impl Progress for Bar {
    fn set_total(&self, total: u64) {
        self.0.set_length(total);
    }
    fn advance(&self, n: u64) {
        self.0.inc(n);
    }
}

fn print_summary(summary: &build::Summary, json: bool) -> Result<()> {
    for w in &summary.warnings {
        eprintln!("warning: {w}");
    }
    if json {
        println!("{}", serde_json::to_string(summary)?);
        return Ok(());
    }
    println!(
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
        println!(
            "  {} inputs were already done and skipped",
            summary.resumed_inputs
        );
    }
    for (stage, reasons) in &summary.rejects_by_reason {
        if stage == "dedupe" {
            let n: usize = reasons.values().sum();
            println!("  rejected at dedupe: {n} duplicates of earlier clips (see rejects.parquet)");
            continue;
        }
        for (reason, n) in reasons {
            println!("  rejected at {stage}: {n} x {reason}");
        }
    }
    if !summary.unmapped_names.is_empty() {
        let n: usize = summary.unmapped_names.values().sum();
        println!(
            "  {} distinct joint names unmapped ({n} occurrences); see manifest.json",
            summary.unmapped_names.len()
        );
    }
    if !summary.nearest_names.is_empty() {
        println!(
            "  {} distinct joint names mapped by their nearest vocabulary phrase; see manifest.json",
            summary.nearest_names.len()
        );
    }
    Ok(())
}

fn stats(data: &Path, as_json: bool) -> Result<()> {
    let s = uvu::dataset::stats(data)?;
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
        println!("{}", serde_json::Value::Object(out));
        return Ok(());
    }
    // Plain tables that are easy to read and to diff.
    for (name, df) in tables {
        println!("{name}");
        print!("{}", table_text(df));
        println!();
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

fn passes(explain: Option<&str>) -> Result<()> {
    match explain {
        Some(name) => {
            let Some(p) = uvu::clean::pass(name) else {
                let names: Vec<&str> = uvu::clean::PASSES.iter().map(|p| p.name()).collect();
                bail!("no pass {name:?}; the passes are {}", names.join(", "));
            };
            println!("{}\n\n{}", p.name(), p.doc());
        }
        None => {
            println!("The cleaning passes, in their default order (`uvu passes --explain NAME`):");
            for p in uvu::clean::PASSES.iter() {
                let first = p.doc().lines().next().unwrap_or_default();
                let first = first.split(": ").next().unwrap_or(first);
                println!("  {:<12} {first}", p.name());
            }
            println!("Then: windows (`window`, `min_frames`), too-short clips rejected, dedupe.");
        }
    }
    Ok(())
}

pub(crate) fn write_bvh(motion: &uvu::Motion, output: &Path) -> Result<()> {
    let text = bvh::to_string(motion);
    let tmp = output.with_extension("bvh.tmp");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, output).with_context(|| format!("writing {}", output.display()))
}

/// Reads any supported motion file: every take, and the index of the one `take` names
/// (default the first).
fn read(path: &Path, fps: Option<f64>, take: Option<&str>) -> Result<(Vec<Take>, usize)> {
    if let Some(f) = fps {
        if !(f.is_finite() && f > 0.0) {
            bail!("--fps wants a frame rate > 0, found {f}");
        }
        if Format::of(path) == Some(Format::Bvh) {
            bail!(
                "{}: --fps samples FBX, glTF and npz files; a BVH keeps its frames",
                path.display()
            );
        }
    }
    let takes = ingest::read_path(path, fps)?;
    let chosen = ingest::choose_take(path, &takes, take).map_err(anyhow::Error::msg)?;
    Ok((takes, chosen))
}

fn info(path: &Path, take: Option<&str>, as_json: bool) -> Result<()> {
    let (takes, chosen) = read(path, None, take)?;
    let file = &takes[chosen];
    let format = Format::of(path).map_or("bvh", Format::name);
    let take_names: Vec<Option<&str>> = takes.iter().map(|t| t.name.as_deref()).collect();
    let m = &file.motion;
    let s = &m.skeleton;
    let parents: Vec<i64> = s
        .parents
        .iter()
        .map(|p| p.map_or(-1, |p| p as i64))
        .collect();
    let channels: Vec<Vec<&str>> = s
        .channels
        .iter()
        .map(|c| c.iter().map(|c| c.name()).collect())
        .collect();
    let orders: Vec<String> = (0..s.len()).map(|j| s.rotation_order(j)).collect();
    let mut out = std::io::stdout().lock();
    if as_json {
        let value = json!({
            "format": format,
            "takes": take_names,
            "take": file.name,
            "joints": s.len(),
            "end_sites": s.end_sites.len(),
            "frames": m.frames,
            "frames_declared": file.frames_declared,
            "fps": m.fps(),
            "fps_nominal": m.fps_nominal(),
            "frame_time": m.frame_time_s,
            "names": s.names,
            "parents": parents,
            "channels": channels,
            "rotation_orders": orders,
            "diameter": s.diameter(),
            "warnings": file.warnings,
        });
        writeln!(out, "{value}")?;
        return Ok(());
    }
    writeln!(out, "{}", path.display())?;
    writeln!(
        out,
        "  format     {}\n  joints     {} (+{} end sites), {} channels per frame",
        format.to_ascii_uppercase(),
        s.len(),
        s.end_sites.len(),
        s.channel_count()
    )?;
    if let Some(name) = &file.name {
        let names: Vec<&str> = take_names.iter().flatten().copied().collect();
        writeln!(out, "  take       {name} (takes: {})", names.join(", "))?;
    }
    let declared = file
        .frames_declared
        .map_or("no Frames: line".to_string(), |d| {
            format!("Frames: says {d}")
        });
    writeln!(out, "  frames     {} ({declared})", m.frames)?;
    writeln!(
        out,
        "  fps        {} (nominal {}; frame time {} s), {:.2} s",
        m.fps(),
        m.fps_nominal(),
        m.frame_time_s,
        m.duration_s()
    )?;
    writeln!(out, "  diameter   {} (file units)", s.diameter())?;
    writeln!(out, "  hierarchy")?;
    let mut depth = vec![0usize; s.len()];
    for j in 0..s.len() {
        if let Some(p) = s.parents[j] {
            depth[j] = depth[p] + 1;
        }
        writeln!(
            out,
            "    {:indent$}{}  [{}]",
            "",
            s.names[j],
            channels[j].join(" "),
            indent = 2 * depth[j]
        )?;
    }
    for w in &file.warnings {
        writeln!(out, "  warning: {w}")?;
    }
    Ok(())
}

fn convert(input: &Path, output: &Path, fps: Option<f64>, take: Option<&str>) -> Result<()> {
    let (takes, chosen) = read(input, fps, take)?;
    let file = &takes[chosen];
    write_bvh(&file.motion, output)?;
    for w in &file.warnings {
        eprintln!("warning: {}: {w}", input.display());
    }
    Ok(())
}
