//! `uvu render` (pixels where the joints project, for a known pose; GIF frames) and
//! `uvu view` over HTTP (its API, and path traversal refused). The page in a real browser
//! is tests/view.py, run by `view_page_in_headless_chromium`.

mod common;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use glam::DVec3;
use uvu::look::render::{Camera, Layout, Options};

/// A T of five points: Hips at the origin, Spine 10 up, its End Site 10 higher, an Arm
/// 10 to the side of the spine with its End Site 5 further. Diameter 20 (Hips, Spine,
/// Arm; End Sites do not count). Frame 1 moves the root 5 along +x.
const T_POSE: &str = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition \
    Zposition Zrotation Xrotation Yrotation\n  JOINT Spine\n  {\n    OFFSET 0 10 0\n    CHANNELS 3 \
    Zrotation Xrotation Yrotation\n    JOINT Arm\n    {\n      OFFSET 10 0 0\n      CHANNELS 3 \
    Zrotation Xrotation Yrotation\n      End Site\n      {\n        OFFSET 5 0 0\n      }\n    }\n    \
    End Site\n    {\n      OFFSET 0 10 0\n    }\n  }\n}\nMOTION\nFrames: 2\nFrame Time: 0.1\n\
    0 0 0 0 0 0 0 0 0 0 0 0\n5 0 0 0 0 0 0 0 0 0 0 0\n";

const WALK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/samples/cmu_02_01_walk.bvh");

fn uvu() -> Command {
    Command::new(env!("CARGO_BIN_EXE_uvu"))
}

fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn t_pose(dir: &Path) -> PathBuf {
    let path = dir.join("t.bvh");
    std::fs::write(&path, T_POSE).unwrap();
    path
}

/// The colour `uvu render` gives the first figure's joints (its bone colour x 0.6).
const JOINT: [u8; 3] = [28, 66, 105];

#[test]
fn render_png_draws_the_joints_where_they_project() {
    let dir = tempfile::tempdir().unwrap();
    let bvh = t_pose(dir.path());
    let png = dir.path().join("t.png");
    run_ok(
        uvu()
            .arg("render")
            .arg(&bvh)
            .arg("-o")
            .arg(&png)
            .args(["--camera", "front", "--size", "200x200", "--frames", "0:1"]),
    );
    let image = tiny_skia::Pixmap::decode_png(&std::fs::read(&png).unwrap()).unwrap();
    assert_eq!((image.width(), image.height()), (200, 200));
    let figure = uvu::look::file_figure(&bvh, None).unwrap();
    let options = Options {
        width: 200,
        height: 200,
        camera: "front".parse::<Camera>().unwrap(),
        frames: 0..1,
        poses: 1,
        fps: None,
    };
    let layout = Layout::new(std::slice::from_ref(&figure), &options).unwrap();
    // Points in diameters: Hips (0, 0), Spine (0, 0.5), Arm (0.5, 0.5), Arm end (0.75,
    // 0.5), Spine end (0, 1); the box 0.75 x 1 fills 85% of the height: 170 px per
    // diameter, centred on (0.375, 0.5).
    let hips = layout.project(0, DVec3::ZERO);
    assert!(
        (hips.0 - 36.25).abs() < 1e-3 && (hips.1 - 185.0).abs() < 1e-3,
        "{hips:?}"
    );
    for p in figure.frame(0) {
        let (x, y) = layout.project(0, *p);
        let px = image.pixel(x.round() as u32, y.round() as u32).unwrap();
        assert_eq!(
            [px.red(), px.green(), px.blue()],
            JOINT,
            "joint at {p} ({x}, {y})"
        );
    }
    // Half way between the arm and the spine's end nothing is drawn but the background
    // (or a grid line).
    let (x, y) = layout.project(0, DVec3::new(0.375, 0.8, 0.0));
    let px = image.pixel(x as u32, y as u32).unwrap();
    assert!(
        px.red() > 200 && px.green() > 200 && px.blue() > 200,
        "{px:?}"
    );
}

#[test]
fn render_gif_has_a_frame_per_frame_and_compare_panels() {
    let dir = tempfile::tempdir().unwrap();
    let bvh = t_pose(dir.path());
    let gif_path = dir.path().join("t.gif");
    run_ok(
        uvu()
            .arg("render")
            .arg(&bvh)
            .arg("-o")
            .arg(&gif_path)
            .arg("--compare")
            .arg(&bvh)
            .args(["--errors", "--camera", "front", "--size", "400x200"]),
    );
    let mut decoder = gif::DecodeOptions::new();
    decoder.set_color_output(gif::ColorOutput::Indexed);
    let mut decoder = decoder
        .read_info(std::fs::File::open(&gif_path).unwrap())
        .unwrap();
    let palette = decoder.global_palette().unwrap().to_vec();
    let mut frames = Vec::new();
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        assert_eq!((frame.width, frame.height), (400, 200));
        frames.push(frame.buffer.to_vec());
    }
    // 2 frames at 10 fps, sampled at 10 fps.
    assert_eq!(frames.len(), 2);
    let figure = uvu::look::file_figure(&bvh, None).unwrap();
    let mut compared = figure.clone();
    assert!(compared.compare_with(&figure));
    let figures = [figure, compared];
    let options = Options {
        width: 400,
        height: 200,
        camera: "front".parse::<Camera>().unwrap(),
        frames: 0..usize::MAX,
        poses: 1,
        fps: None,
    };
    let layout = Layout::new(&figures, &options).unwrap();
    let rgb = |frame: &[u8], (x, y): (f32, f32)| {
        let i = usize::from(frame[y.round() as usize * 400 + x.round() as usize]) * 3;
        [palette[i], palette[i + 1], palette[i + 2]]
    };
    for (t, frame) in frames.iter().enumerate() {
        for (p, q) in figures[0].frame(t).iter().zip(figures[1].frame(t)) {
            // The palette's nearest to the joint colour, then to green (no error).
            assert_eq!(rgb(frame, layout.project(0, *p)), [51, 51, 102]);
            assert_eq!(rgb(frame, layout.project(1, *q)), [51, 153, 51]);
        }
    }
    // Frame 1 moved the root: its hips are a quarter diameter right of frame 0's.
    let (a, b) = (figures[0].frame(0)[0], figures[0].frame(1)[0]);
    assert!((b - a).abs_diff_eq(DVec3::new(0.25, 0.0, 0.0), 1e-12));
}

#[test]
fn render_refuses_bad_arguments_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let bvh = t_pose(dir.path());
    for (args, want) in [
        (vec!["-o", "x.jpg"], "writes .png, .gif"),
        (
            vec!["-o", "x.png", "--frames", "5:3"],
            "END must be after START",
        ),
        (vec!["-o", "x.png", "--frames", "9:"], "outside"),
        (
            vec!["-o", "x.png", "--camera", "up"],
            "front, side, back, top or AZ,EL",
        ),
        (vec!["-o", "x.png", "--size", "8x8"], "16x16 to 8192x8192"),
        (
            vec!["-o", "x.gif", "--poses", "3"],
            "--poses draws several poses in a PNG",
        ),
        (
            vec!["-o", "x.png", "--errors", "--compare", WALK],
            "is not on",
        ),
    ] {
        let out = uvu()
            .current_dir(dir.path())
            .arg("render")
            .arg(&bvh)
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(want),
            "{args:?}: {err}"
        );
    }
    let out = uvu()
        .args(["render", "no/such/clip#0", "-o"])
        .arg(dir.path().join("x.png"))
        .arg("--data")
        .arg(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("no/such/clip#0: neither a file nor a clip"),
        "{err}"
    );
}

/// `uvu view ARGS` running, and its URL.
struct Viewer {
    child: Child,
    addr: String,
}

impl Viewer {
    fn start(args: &[&std::ffi::OsStr]) -> Viewer {
        let mut child = uvu()
            .arg("view")
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let url = line
            .split_whitespace()
            .find(|w| w.starts_with("http://127.0.0.1:"))
            .unwrap_or_else(|| panic!("no URL in {line:?}"));
        let addr = url
            .trim_start_matches("http://")
            .trim_end_matches('/')
            .to_string();
        Viewer { child, addr }
    }

    /// The status code and body of `GET target` (sent as written, not normalised).
    fn get(&self, target: &str) -> (u16, String) {
        let mut stream = TcpStream::connect(&self.addr).unwrap();
        write!(
            stream,
            "GET {target} HTTP/1.1\r\nHost: {}\r\n\r\n",
            self.addr
        )
        .unwrap();
        let mut answer = String::new();
        stream.read_to_string(&mut answer).unwrap();
        let (head, body) = answer.split_once("\r\n\r\n").unwrap();
        let status = head.split_whitespace().nth(1).unwrap().parse().unwrap();
        (status, body.to_string())
    }

    fn json(&self, target: &str) -> serde_json::Value {
        let (status, body) = self.get(target);
        assert_eq!(status, 200, "{target}: {body}");
        serde_json::from_str(&body).unwrap()
    }
}

impl Drop for Viewer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn view_serves_a_file_and_nothing_outside_its_page() {
    let walk = common::sample("cmu_02_01_walk.bvh");
    let viewer = Viewer::start(&[walk.as_os_str()]);
    let info = viewer.json("/api/info");
    assert_eq!(info["kind"], "file");
    assert_eq!(info["clips"], 1);
    let clips = viewer.json("/api/clips");
    assert_eq!(clips["total"], 1);
    let id = clips["rows"][0]["id"].as_str().unwrap().replace(' ', "+");
    let raw = viewer.json(&format!("/api/figure?id={id}&show=raw"));
    let joints = info_joints(&walk);
    assert_eq!(
        raw["parents"].as_array().unwrap().len(),
        joints.0 + joints.1
    );
    let frames = raw["frames"].as_u64().unwrap() as usize;
    assert_eq!(
        raw["positions"].as_array().unwrap().len(),
        frames * (joints.0 + joints.1) * 3
    );
    let (page_status, page) = viewer.get("/");
    assert!(page_status == 200 && page.contains("<canvas id=\"canvas\">"));
    assert_eq!(viewer.get("/app.js").0, 200);
    for target in [
        "/../../../../etc/passwd",
        "/%2e%2e/%2e%2e/%2e%2e/etc/passwd",
        "/..%2f..%2f..%2fetc%2fpasswd",
        "//etc/passwd",
        "/etc/passwd",
        "/samples/cmu_02_01_walk.bvh",
        "/cmu_02_01_walk.bvh",
        "/api/../app.js",
        "/api/figure?id=../../../../etc/passwd",
        "/api/figure?id=%2Fetc%2Fpasswd&show=raw",
    ] {
        let (status, body) = viewer.get(target);
        assert_eq!(status, 404, "{target}: {body}");
        assert!(
            !body.contains("root:") && !body.contains("HIERARCHY"),
            "{target}: {body}"
        );
    }
    assert_eq!(viewer.get("http://example.com/").0, 404);
}

/// Joints and End Sites of a file, as `uvu info --json` counts them.
fn info_joints(path: &Path) -> (usize, usize) {
    let out = run_ok(uvu().arg("info").arg(path).arg("--json"));
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    (
        v["joints"].as_u64().unwrap() as usize,
        v["end_sites"].as_u64().unwrap() as usize,
    )
}

/// A dataset of the bundled samples, its augmentation, and the page over them.
#[test]
fn view_lists_filters_and_pages_a_dataset_with_its_augmented_clips() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let data = dir.path().join("dataset");
    let augmented = dir.path().join("augmented");
    run_ok(
        uvu()
            .arg("build")
            .args(["--source", "bvh", "--input"])
            .arg(root.join("samples"))
            .arg("--pipeline")
            .arg(root.join("pipelines/samples.toml"))
            .arg("--out")
            .arg(&data),
    );
    run_ok(
        uvu()
            .arg("augment")
            .arg("--data")
            .arg(&data)
            .arg("--out")
            .arg(&augmented)
            .args(["--mirror", "--rest-pose", "1"]),
    );
    let viewer = Viewer::start(&[
        data.as_os_str(),
        "--input".as_ref(),
        root.join("samples").as_os_str(),
    ]);
    let info = viewer.json("/api/info");
    assert_eq!(info["kind"], "dataset");
    assert_eq!(info["raw"], true);
    let all = viewer.json("/api/clips?limit=1000");
    let total = all["total"].as_u64().unwrap();
    assert_eq!(total as usize, common::motions(&data).len());
    assert_eq!(all["rows"].as_array().unwrap().len() as u64, total);
    // Pages: two at a time, in order.
    assert!(total >= 3, "{total} clips");
    let second = viewer.json("/api/clips?offset=1&limit=2");
    assert_eq!(second["rows"][0]["id"], all["rows"][1]["id"]);
    assert_eq!(second["rows"].as_array().unwrap().len(), 2);
    // A filter and a search.
    let dogs = viewer.json("/api/clips?subset=quadruped&limit=1000");
    let dog_rows = dogs["rows"].as_array().unwrap();
    assert!(!dog_rows.is_empty() && dog_rows.iter().all(|r| r["subset"] == "quadruped"));
    let walk = viewer.json("/api/clips?q=CMU_02+walk");
    assert!(
        walk["rows"]
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r["id"].as_str().unwrap().contains("cmu_02"))
    );
    let id = "bvh%2Fcmu_02_01_walk%230";
    let clip = viewer.json(&format!("/api/figure?id={id}&show=clip"));
    let raw = viewer.json(&format!("/api/figure?id={id}&show=raw"));
    // The raw file at its own rate (120 fps) over the clip's time (30 fps): 4x the frames.
    let (cf, rf) = (
        clip["frames"].as_f64().unwrap(),
        raw["frames"].as_f64().unwrap(),
    );
    assert!((rf / raw["fps"].as_f64().unwrap() - cf / clip["fps"].as_f64().unwrap()).abs() < 0.05);
    drop(viewer);
    // The augmented dataset shows each variant's source from the dataset it names.
    let viewer = Viewer::start(&[augmented.as_os_str()]);
    let mirrored = viewer.json("/api/clips?kind=augmented&q=mirror&limit=1");
    let row = &mirrored["rows"][0];
    let from = row["augmented_from"].as_str().unwrap().to_string();
    let id = row["id"]
        .as_str()
        .unwrap()
        .replace('/', "%2F")
        .replace('#', "%23")
        .replace('+', "%2B");
    let source = viewer.json(&format!("/api/figure?id={id}&show=source"));
    assert_eq!(source["label"], from.as_str());
    let (status, body) = viewer.get(&format!("/api/figure?id={id}&show=raw"));
    assert!(status == 404 && body.contains("--input"), "{body}");
    assert_eq!(
        viewer.json("/api/rejects")["total"].as_u64().unwrap() as usize,
        uvu::dataset::shards::read_rejects(&augmented.join("rejects.parquet"))
            .unwrap()
            .len()
    );
}

#[test]
fn view_page_in_headless_chromium() {
    let Some(python) = common::python(&["selenium"]) else {
        return;
    };
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/view.py");
    let out = Command::new(python)
        .arg(script)
        .arg(env!("CARGO_BIN_EXE_uvu"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "tests/view.py failed");
}
