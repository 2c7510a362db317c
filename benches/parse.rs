//! Criterion benches for the hot paths: BVH parsing (with the Rust crate `bvh_anim` as
//! the in-process baseline), forward kinematics, and the rejection of a static FBX (no
//! skeleton: the pull-parse filter against the full tree parse, on ../shared/data's
//! Objaverse-XL example, skipped without it). Run: `cargo bench --bench parse`.
//!
//! Inputs are the bundled samples, so the bench runs anywhere; `bench/peers.py` compares
//! against the Python peers on the 40-file list from ../shared/data.

use std::path::Path;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::{DQuat, DVec3};
use uvu::ingest::{bvh, fbx};
use uvu::kinematics::forward_kinematics_into;

const SAMPLES: [&str; 3] = [
    "cmu_02_01_walk.bvh",
    "cmu_07_12_brisk_walk.bvh",
    "labrador_walkrun_007_first120.bvh",
];

fn sample(name: &str) -> Vec<u8> {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("samples")
            .join(name),
    )
    .unwrap()
}

fn parse(c: &mut Criterion) {
    for name in SAMPLES {
        let bytes = sample(name);
        let mut group = c.benchmark_group(format!("parse/{name}"));
        group.throughput(Throughput::Bytes(bytes.len() as u64));
        group.bench_function("uvu", |b| b.iter(|| bvh::read(&bytes).unwrap()));
        group.bench_function("bvh_anim (baseline)", |b| {
            b.iter(|| bvh_anim::from_bytes(&bytes).unwrap())
        });
        group.finish();
    }
}

fn fk(c: &mut Criterion) {
    let mut group = c.benchmark_group("fk");
    for name in SAMPLES {
        let m = bvh::read(&sample(name)).unwrap().motion;
        let (rot, trans) = (m.local_rotations(), m.local_translations());
        let mut world_rot = vec![DQuat::IDENTITY; rot.len()];
        let mut world_pos = vec![DVec3::ZERO; rot.len()];
        group.throughput(Throughput::Elements(rot.len() as u64));
        group.bench_function(name, |b| {
            b.iter(|| {
                forward_kinematics_into(
                    &m.skeleton.parents,
                    &rot,
                    &trans,
                    &mut world_rot,
                    &mut world_pos,
                )
            })
        });
    }
    group.finish();
}

fn reject_static(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/raw/gltf/objaverse_static_examples/example.fbx");
    let Ok(bytes) = std::fs::read(&path) else {
        eprintln!("SKIPPED reject_static: no {}", path.display());
        return;
    };
    let mut group = c.benchmark_group("reject_static/example.fbx");
    group.throughput(Throughput::Bytes(bytes.len() as u64));
    group.bench_function("uvu read (pull-parse filter)", |b| {
        b.iter(|| fbx::read(&bytes, None).unwrap_err())
    });
    group.bench_function("full tree parse (baseline)", |b| {
        b.iter(|| fbx::world_matrices(&bytes, None).unwrap_err())
    });
    group.finish();
}

criterion_group!(benches, parse, fk, reject_static);
criterion_main!(benches);
