//! Parse and FK throughput of uvu and of the Rust crate `bvh_anim` on a list of files,
//! single-threaded, as one JSON object (read by `bench/peers.py`).
//!
//! `cargo run --release --example bench_parse -- --list bench/files.txt [--repeat N] [--uvu-only | --parallel]`
//!
//! Parse time runs from reading the file to a finished motion (all values parsed), over
//! whole-file bytes. FK time is local rotations + translations -> world positions of every
//! joint and frame, into buffers allocated beforehand.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use glam::{DQuat, DVec3};
use serde_json::json;
use uvu::ingest::bvh;
use uvu::kinematics::forward_kinematics_into;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
    };
    let list = arg("--list").map_or("bench/files.txt", String::as_str);
    let repeat: u32 = arg("--repeat").and_then(|r| r.parse().ok()).unwrap_or(3);
    let text = std::fs::read_to_string(list).unwrap_or_else(|e| panic!("{list}: {e}"));
    let files: Vec<PathBuf> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(PathBuf::from)
        .collect();
    let report = if args.iter().any(|a| a == "--parallel") {
        json!({ "uvu_parallel": parallel(&files) })
    } else if args.iter().any(|a| a == "--uvu-only") {
        json!({ "uvu": uvu_side(&files, repeat) })
    } else {
        json!({
            "uvu": uvu_side(&files, repeat),
            "bvh_anim": bvh_anim_side(&files, repeat),
        })
    };
    println!("{report}");
}

fn uvu_side(files: &[PathBuf], repeat: u32) -> serde_json::Value {
    let (mut ok, mut failed, mut bytes, mut frames) = (0, 0, 0u64, 0u64);
    let mut parse = Duration::ZERO;
    let mut motions = Vec::new();
    for r in 0..repeat {
        for path in files {
            let start = Instant::now();
            let result = std::fs::read(path).map(|b| (b.len(), bvh::read(&b)));
            parse += start.elapsed();
            if r > 0 {
                continue;
            }
            match result {
                Ok((len, Ok(file))) => {
                    ok += 1;
                    bytes += len as u64;
                    frames += file.motion.frames as u64;
                    motions.push(file.motion);
                }
                _ => failed += 1,
            }
        }
    }
    let (mut fk_joint_frames, mut fk, mut fk_euler) = (0u64, Duration::ZERO, Duration::ZERO);
    for m in &motions {
        let start = Instant::now();
        let (rot, trans) = (m.local_rotations(), m.local_translations());
        fk_euler += start.elapsed();
        let mut world_rot = vec![DQuat::IDENTITY; rot.len()];
        let mut world_pos = vec![DVec3::ZERO; rot.len()];
        let start = Instant::now();
        for _ in 0..repeat {
            forward_kinematics_into(
                &m.skeleton.parents,
                &rot,
                &trans,
                &mut world_rot,
                &mut world_pos,
            );
        }
        fk += start.elapsed();
        fk_euler += start.elapsed() / repeat;
        std::hint::black_box(&world_pos);
        fk_joint_frames += rot.len() as u64;
    }
    json!({
        "files_ok": ok, "files_failed": failed, "bytes": bytes, "frames": frames,
        "seconds": parse.as_secs_f64() / f64::from(repeat),
        "fk_joint_frames": fk_joint_frames,
        "fk_seconds": fk.as_secs_f64() / f64::from(repeat),
        // FK including the Euler -> quaternion conversion of the channels, as the Python
        // peers' FK timings include it.
        "fk_with_euler_seconds": fk_euler.as_secs_f64(),
    })
}

/// Wall time to read every file on all cores (rayon), as `uvu build` will.
fn parallel(files: &[PathBuf]) -> serde_json::Value {
    use rayon::prelude::*;
    let start = Instant::now();
    let (ok, bytes) = files
        .par_iter()
        .map(
            |p| match std::fs::read(p).map(|b| (b.len(), bvh::read(&b).is_ok())) {
                Ok((len, true)) => (1, len as u64),
                _ => (0, 0),
            },
        )
        .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    json!({
        "files": files.len(), "files_ok": ok, "bytes": bytes,
        "threads": rayon::current_num_threads(),
        "wall_seconds": start.elapsed().as_secs_f64(),
    })
}

fn bvh_anim_side(files: &[PathBuf], repeat: u32) -> serde_json::Value {
    let (mut ok, mut failed, mut bytes, mut frames) = (0, 0, 0u64, 0u64);
    let mut parse = Duration::ZERO;
    for r in 0..repeat {
        for path in files {
            let start = Instant::now();
            let result = std::fs::read(path).map(|b| {
                let len = b.len();
                let parsed = std::panic::catch_unwind(|| bvh_anim::from_bytes(&b));
                (len, parsed)
            });
            // Only files that parse count, as only their bytes do.
            if matches!(result, Ok((_, Ok(Ok(_))))) {
                parse += start.elapsed();
            }
            if r > 0 {
                continue;
            }
            match result {
                Ok((len, Ok(Ok(b)))) => {
                    ok += 1;
                    bytes += len as u64;
                    frames += b.frames().count() as u64;
                }
                _ => failed += 1,
            }
        }
    }
    json!({
        "files_ok": ok, "files_failed": failed, "bytes": bytes, "frames": frames,
        "seconds": parse.as_secs_f64() / f64::from(repeat),
    })
}
