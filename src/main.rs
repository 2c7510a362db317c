//! `uvu`: the command line. Parses arguments, runs the library, prints, maps errors to
//! the exit code.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use serde_json::json;

use uvu::ingest::bvh;

/// UvU: build, clean and evaluate the Unified BVH Universe of motion data.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Describe a motion file: joints, hierarchy, channels, frames, fps, diameter and
    /// anything the reader tolerated.
    Info {
        /// The file to read (.bvh).
        file: PathBuf,
        /// Print one JSON object (keys as in CONTRACTS.md) instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Convert a motion file to BVH. BVH in gives the same hierarchy, names, channel
    /// layout and values out.
    Convert {
        /// The file to read (.bvh).
        input: PathBuf,
        /// The BVH file to write.
        #[arg(short = 'o', long = "output")]
        output: PathBuf,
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
        Command::Info { file, json } => info(&file, json),
        Command::Convert { input, output } => convert(&input, &output),
    }
}

/// Reads any supported motion file.
fn read(path: &Path) -> Result<bvh::BvhFile> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("bvh") => Ok(bvh::read_file(path)?),
        Some(other) => bail!(
            "{}: .{other} files are not supported yet (this version reads .bvh)",
            path.display()
        ),
        None => bail!(
            "{}: no file extension to tell the format by",
            path.display()
        ),
    }
}

fn info(path: &Path, as_json: bool) -> Result<()> {
    let file = read(path)?;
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
            "format": "bvh",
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
        "  format     BVH\n  joints     {} (+{} end sites), {} channels per frame",
        s.len(),
        s.end_sites.len(),
        s.channel_count()
    )?;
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

fn convert(input: &Path, output: &Path) -> Result<()> {
    let file = read(input)?;
    let text = bvh::to_string(&file.motion);
    let tmp = output.with_extension("bvh.tmp");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, output).with_context(|| format!("writing {}", output.display()))?;
    for w in &file.warnings {
        eprintln!("warning: {}: {w}", input.display());
    }
    Ok(())
}
