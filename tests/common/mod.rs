//! Shared helpers for the integration tests.
#![allow(dead_code)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use uvu::dataset::shards::{self, MotionRow, SkeletonRow};

/// The development corpus, `../shared/data` beside the repository, when it is there.
/// Tests that need it call this and return early (with a message) when it is absent.
pub fn data_dir() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("SKIPPED: ../shared/data is absent; this test needs the development corpus");
        None
    }
}

/// Every `.bvh` file under `dir`, sorted.
pub fn bvh_files(dir: &Path) -> Vec<PathBuf> {
    files_where(dir, |p| {
        p.extension().is_some_and(|e| e.eq_ignore_ascii_case("bvh"))
    })
}

/// Every file under `dir` that `keep` accepts, sorted.
pub fn files_where(dir: &Path, keep: impl Fn(&Path) -> bool) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if keep(&path) {
                out.push(path);
            }
        }
    }
    out.sort();
    out
}

/// The bundled samples.
pub fn sample(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("samples")
        .join(name)
}

/// The skeletons of a dataset folder by hash.
pub fn skeletons(dir: &Path) -> HashMap<String, SkeletonRow> {
    shards::read_skeletons(&dir.join("skeletons.parquet"))
        .unwrap()
        .into_iter()
        .map(|s| (s.skeleton.clone(), s))
        .collect()
}

/// Every clip of a dataset folder, in shard order.
pub fn motions(dir: &Path) -> Vec<MotionRow> {
    uvu::dataset::motion_shards(dir)
        .unwrap()
        .iter()
        .flat_map(|p| shards::read_motions(p).unwrap())
        .collect()
}

/// Whether a part a test needs is here (`found`). Absent, the caller skips, saying so,
/// except under CI (`CI` set), where it fails: CI installs every part (`how`).
pub fn needed(found: bool, what: &str, how: &str) -> bool {
    if !found {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must have {what} ({how})"
        );
        eprintln!("SKIPPED: no {what} ({how})");
    }
    found
}

/// The project's Python (`.venv/bin/python`, made by .ci/run, or `UVU_PYTHON`) when it can
/// import every module of `modules`; else None, as [`needed`] says.
pub fn python(modules: &[&str]) -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let candidate = std::env::var_os("UVU_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join(".venv/bin/python"));
    let import = format!("import {}", modules.join(", "));
    let ok = std::process::Command::new(&candidate)
        .args(["-c", &import])
        .output()
        .is_ok_and(|o| o.status.success());
    let what = format!("Python with {modules:?} at {}", candidate.display());
    needed(ok, &what, ".ci/run installs it").then_some(candidate)
}

/// Runs the `uvu` binary, asserting that it succeeds.
pub fn uvu(args: &[&str]) -> std::process::Output {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_uvu"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "uvu {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs the `uvu` binary, asserting that it fails; its stderr.
pub fn uvu_fails(args: &[&str]) -> String {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_uvu"))
        .args(args)
        .output()
        .unwrap();
    assert!(!out.status.success(), "uvu {args:?} succeeded");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The share of frames (of frame-major world positions of `n` joints) whose `hips`-to-`head`
/// vector points within 45 degrees of +Y: how much of a motion stands upright.
pub fn upright_share(world: &[glam::DVec3], n: usize, hips: usize, head: usize) -> f64 {
    let frames = world.len() / n;
    let up = (0..frames)
        .filter(|t| {
            let v = world[t * n + head] - world[t * n + hips];
            v.angle_between(glam::DVec3::Y).to_degrees() < 45.0
        })
        .count();
    up as f64 / frames as f64
}
