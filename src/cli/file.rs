//! The file commands: `uvu info` and `uvu convert`.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use serde_json::json;
use uvu::ingest::{self, Format, Take};

use super::{motion_output, write_motion};

#[derive(clap::Args)]
pub struct InfoArgs {
    /// The file to read (.bvh, .fbx, .gltf, .glb, or an AMASS .npz).
    pub file: PathBuf,
    /// The take to describe (an FBX stack or glTF animation name); default: the first.
    #[arg(long, value_name = "NAME")]
    pub take: Option<String>,
    /// Print one JSON object (keys as in CONTRACTS.md) instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args)]
pub struct ConvertArgs {
    /// The file to read (.bvh, .fbx, .gltf, .glb, or an AMASS .npz).
    pub input: PathBuf,
    /// The file to write: .bvh, or .glb (glTF binary: a skinned node hierarchy and one
    /// animation); - for BVH on stdout.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// Replace the output file if it exists.
    #[arg(long)]
    pub force: bool,
    /// Frame rate to sample FBX and glTF at, or an npz at (every int(rate / F)-th
    /// frame, as HumanML3D does), in (0, 1000]; default: the file's own rate. A BVH
    /// keeps its frames.
    #[arg(long, value_name = "F", value_parser = super::fps, allow_hyphen_values = true)]
    pub fps: Option<f64>,
    /// The take to convert (an FBX stack or glTF animation name); default: the first.
    #[arg(long, value_name = "NAME")]
    pub take: Option<String>,
}

/// Reads any supported motion file: every take, and the index of the one `take` names
/// (default the first).
fn read(path: &Path, fps: Option<f64>, take: Option<&str>) -> Result<(Vec<Take>, usize)> {
    if fps.is_some() && Format::of(path) == Some(Format::Bvh) {
        bail!(
            "{}: --fps samples FBX, glTF and npz files; a BVH keeps its frames",
            path.display()
        );
    }
    let takes = ingest::read_path(path, fps)?;
    let chosen = ingest::choose_take(path, &takes, take).map_err(anyhow::Error::msg)?;
    Ok((takes, chosen))
}

/// `uvu info`.
pub fn info(a: &InfoArgs) -> Result<()> {
    let (path, take, as_json) = (a.file.as_path(), a.take.as_deref(), a.json);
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

/// `uvu convert`.
pub fn convert(a: &ConvertArgs) -> Result<()> {
    let input = a.input.as_path();
    let output = motion_output(&a.output, a.force)?;
    let (takes, chosen) = read(input, a.fps, a.take.as_deref())?;
    let file = &takes[chosen];
    write_motion(&file.motion, file.name.as_deref(), &output)?;
    for w in &file.warnings {
        eprintln!("warning: {}: {w}", input.display());
    }
    Ok(())
}
