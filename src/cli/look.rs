//! `uvu render` and `uvu view`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use uvu::fsio::Output;
use uvu::look::render::{self, Camera, Options};
use uvu::look::{self, Figure, view};

#[derive(clap::Args)]
pub struct RenderArgs {
    /// The motion: a file (.bvh, .fbx, .gltf, .glb, AMASS .npz), or a clip id of --data
    /// (e.g. "bvh/cmu_02_01_walk#0").
    pub input: String,
    /// The picture to write: .png (poses of the motion) or .gif (the motion, looping).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// Replace the output file if it exists.
    #[arg(long)]
    pub force: bool,
    /// The dataset folder the clip ids (INPUT and --compare) are read from.
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// More motions, each in its own panel on the same timeline, at the same scale (files
    /// or clip ids of --data).
    #[arg(long, value_name = "FILE|ID", num_args = 1..)]
    pub compare: Vec<String>,
    /// Colour the joints of each --compare motion on INPUT's skeleton (a reconstruction)
    /// by their distance to INPUT's, in diameters: green none, red a quarter or more.
    #[arg(long)]
    pub errors: bool,
    /// The frames shown, START:END of INPUT's (END excluded; either may be left out).
    #[arg(long, value_name = "A:B", value_parser = frame_range)]
    pub frames: Option<std::ops::Range<usize>>,
    /// The image size in pixels, all panels together (default 360 wide per motion, 360
    /// high).
    #[arg(long, value_name = "WxH", value_parser = size)]
    pub size: Option<(u32, u32)>,
    /// Where the camera looks from: front, side, back, top, or AZ,EL in degrees (azimuth
    /// about +Y from +Z, elevation above the floor). Orthographic, Y up.
    #[arg(long, default_value = "35,15", allow_hyphen_values = true)]
    pub camera: Camera,
    /// PNG: how many poses, evenly spaced over the frames (1: the middle frame), earlier
    /// ones fainter.
    #[arg(long, default_value_t = 1, value_parser = super::positive)]
    pub poses: usize,
    /// GIF: frames per second, (0, 100] (default: the motion's own, at most 25).
    #[arg(long, value_parser = super::fps)]
    pub fps: Option<f64>,
    /// The take of a file with several (an FBX stack or glTF animation name).
    #[arg(long, value_name = "NAME")]
    pub take: Option<String>,
}

fn frame_range(text: &str) -> Result<std::ops::Range<usize>, String> {
    let bad = || format!("{text:?}: give START:END frame numbers, e.g. 0:120 or 30:");
    let (a, b) = text.split_once(':').ok_or_else(bad)?;
    let start = if a.trim().is_empty() {
        0
    } else {
        a.trim().parse().map_err(|_| bad())?
    };
    let end = if b.trim().is_empty() {
        usize::MAX
    } else {
        b.trim().parse().map_err(|_| bad())?
    };
    if end <= start {
        return Err(format!("{text:?}: END must be after START"));
    }
    Ok(start..end)
}

fn size(text: &str) -> Result<(u32, u32), String> {
    let bad = || format!("{text:?}: give WIDTHxHEIGHT in pixels, e.g. 720x360");
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    Ok((
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    ))
}

/// A file if one exists at `name`, else a clip id of `data`.
fn figure(name: &str, data: Option<&Path>, take: Option<&str>) -> Result<Figure> {
    let path = Path::new(name);
    match data {
        Some(data) if !path.exists() => look::clip_figure(data, name)
            .with_context(|| format!("{name}: neither a file nor a clip")),
        _ => Ok(look::file_figure(path, take)?),
    }
}

/// `uvu render`.
pub fn render(a: &RenderArgs) -> Result<()> {
    let output = Output::check(&a.output, &["png", "gif"], a.force)?;
    let gif = a
        .output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gif"));
    if gif && a.poses != 1 {
        bail!("--poses draws several poses in a PNG; a GIF shows every frame");
    }
    let data = a.data.as_deref();
    let mut figures = vec![figure(&a.input, data, a.take.as_deref())?];
    for name in &a.compare {
        let mut f = figure(name, data, None)?;
        if a.errors && !f.compare_with(&figures[0]) {
            bail!("--errors: {name} is not on {}'s skeleton", a.input);
        }
        figures.push(f);
    }
    let (width, height) = a.size.unwrap_or((360 * figures.len() as u32, 360));
    let o = Options {
        width,
        height,
        camera: a.camera,
        frames: a.frames.clone().unwrap_or(0..usize::MAX),
        poses: a.poses,
        fps: a.fps,
    };
    let bytes = if gif {
        render::animation(&figures, &o)?
    } else {
        render::picture(&figures, &o)?
    };
    Ok(output.write(&bytes)?)
}

#[derive(clap::Args)]
pub struct ViewArgs {
    /// A dataset folder, or a motion file (.bvh, .fbx, .gltf, .glb, AMASS .npz).
    pub path: PathBuf,
    /// The port on 127.0.0.1 (default: a free one).
    #[arg(long, default_value_t = 0)]
    pub port: u16,
    /// A tokenizer folder whose reconstructions and transfers the page can show; repeat
    /// for several.
    #[arg(long = "model", value_name = "DIR")]
    pub models: Vec<PathBuf>,
    /// The raw folder the dataset was built from, to show each clip's raw file beside it.
    #[arg(long, value_name = "DIR")]
    pub input: Option<PathBuf>,
    /// Open the page in the default browser (xdg-open, open or start).
    #[arg(long)]
    pub open: bool,
}

/// `uvu view`: serves until Ctrl-C.
pub fn view(a: &ViewArgs) -> Result<()> {
    let source = view::Source::open(&a.path, a.input.as_deref(), &a.models)
        .with_context(|| format!("{}: cannot be shown", a.path.display()))?;
    let listener = view::bind(a.port).with_context(|| format!("127.0.0.1:{}", a.port))?;
    let url = format!("http://{}/", listener.local_addr()?);
    outln!("uvu view: {url} (Ctrl-C stops it)");
    if a.open {
        let opener = if cfg!(target_os = "macos") {
            "open"
        } else if cfg!(windows) {
            "explorer"
        } else {
            "xdg-open"
        };
        if let Err(e) = std::process::Command::new(opener).arg(&url).spawn() {
            eprintln!("warning: {opener} {url}: {e}; open it by hand");
        }
    }
    view::serve(&listener, source);
    Ok(())
}
