//! `uvu augment` on the shards built from ../shared/data (the augment issue's acceptance):
//! K = 2 rest-pose variants with the same world motion (1e-5 diameter units) and the rest
//! pose of frame t0, mirrored copies that reflect the world and undo themselves (1e-6),
//! topology pairs equal on their shared joints, every clip accounted for; determinism on the
//! bundled samples; a property test over real cleaned clips.

mod common;

use std::collections::HashMap;
use std::path::Path;
use std::process::Command;
use std::sync::OnceLock;

use glam::{DQuat, DVec3};
use proptest::prelude::*;
use rayon::prelude::*;
use uvu::augment::{self, AugmentOptions};
use uvu::clean::config::LoadedPipeline;
use uvu::clean::{self, Clip};
use uvu::dataset::clip_of;
use uvu::ingest::bvh;
use uvu::kinematics::forward_kinematics;

/// `uvu ARGS --json`'s summary.
fn uvu(args: &[&str]) -> serde_json::Value {
    serde_json::from_slice(&common::uvu(args).stdout).unwrap()
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn max_distance(a: &[DVec3], b: &[DVec3]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| x.distance(*y))
        .fold(0.0, f64::max)
}

fn reflect(v: DVec3, axis: usize) -> DVec3 {
    let mut a = v.to_array();
    a[axis] = -a[axis];
    DVec3::from_array(a)
}

#[test]
fn the_dev_corpus_augments_exactly() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (built, augmented) = (dir.path().join("built"), dir.path().join("augmented"));
    let pipeline = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/dev.toml");
    uvu(&[
        "build",
        "--source",
        "bvh",
        "--input",
        path(&data),
        "--pipeline",
        path(&pipeline),
        "--out",
        path(&built),
        "--json",
    ]);
    let summary = uvu(&[
        "augment",
        "--data",
        path(&built),
        "--out",
        path(&augmented),
        "--rest-pose",
        "2",
        "--mirror",
        "--topology",
        "2",
        "--seed",
        "0",
        "--json",
    ]);
    let sources = common::motions(&built);
    let source_skeletons = common::skeletons(&built);
    let rows = common::motions(&augmented);
    let skeletons = common::skeletons(&augmented);
    let rejects = uvu::dataset::shards::read_rejects(&augmented.join("rejects.parquet")).unwrap();
    assert_eq!(summary["inputs"], sources.len());
    assert_eq!(summary["clips"], rows.len());
    assert_eq!(summary["rejects"], rejects.len());

    // Every source clip: 2 rest-pose variants, a mirrored copy or a reject saying why, 2
    // topology variants or rejects.
    let mut made: HashMap<&str, HashMap<String, usize>> = HashMap::new();
    for r in &rows {
        let kind = r.id.rsplit_once('+').unwrap().1.split('#').next().unwrap();
        *made
            .entry(r.augmented_from.as_deref().unwrap())
            .or_default()
            .entry(kind.to_string())
            .or_default() += 1;
    }
    for r in &rejects {
        let id = r.reason.split(": ").next().unwrap();
        *made
            .entry(id)
            .or_default()
            .entry(r.stage.clone())
            .or_default() += 1;
    }
    for s in &sources {
        let m = &made[s.id.as_str()];
        assert_eq!(m.get("rest_pose"), Some(&2), "{}", s.id);
        assert_eq!(m.get("mirror"), Some(&1), "{}", s.id);
        assert_eq!(m.get("topology"), Some(&2), "{}", s.id);
    }
    assert!(
        rejects.len() * 50 < sources.len(),
        "{} rejects: {rejects:?}",
        rejects.len()
    );

    // Each source clip and its world positions once, then each of its variants.
    let mut variants: HashMap<&str, Vec<&uvu::dataset::shards::MotionRow>> = HashMap::new();
    for r in &rows {
        variants
            .entry(r.augmented_from.as_deref().unwrap())
            .or_default()
            .push(r);
    }
    let check = |r: &uvu::dataset::shards::MotionRow, source: &Clip, before: &[DVec3]| {
        let clip = clip_of(r, &skeletons[&r.skeleton]);
        assert_eq!(clip.frames, source.frames);
        let meta: serde_json::Value =
            serde_json::from_str(r.augmentation.as_deref().unwrap()).unwrap();
        let after = clip.world_positions();
        let (n, m) = (source.joints(), clip.joints());
        let error = match meta["kind"].as_str().unwrap() {
            "rest_pose" => {
                let t0 = meta["t0"].as_u64().unwrap() as usize;
                rest_pose_checks(source, &clip, t0);
                max_distance(before, &after)
            }
            "mirror" => {
                let axis = "xyz".find(meta["axis"].as_str().unwrap()).unwrap();
                let s: Vec<usize> = serde_json::from_value(meta["counterparts"].clone()).unwrap();
                for (j, &k) in s.iter().enumerate() {
                    let name = &source.canonical[j];
                    let opposite = augment::mirror::opposite_name(name).filter(|_| k != j);
                    assert_eq!(&source.canonical[k], opposite.as_ref().unwrap_or(name));
                }
                let want: Vec<DVec3> = (0..source.frames * n)
                    .map(|i| reflect(before[i - i % n + s[i % n]], axis))
                    .collect();
                max_distance(&want, &after)
            }
            "topology" => {
                let map: Vec<Option<usize>> =
                    serde_json::from_value(meta["source_joints"].clone()).unwrap();
                assert_eq!(map.len(), m);
                let mut worst: f64 = 0.0;
                for t in 0..source.frames {
                    for (i, k) in map.iter().enumerate() {
                        if let Some(k) = k {
                            worst = worst.max(after[t * m + i].distance(before[t * n + k]));
                        }
                    }
                }
                worst
            }
            other => panic!("{other}"),
        };
        (r.id.clone(), error)
    };
    let worst: Vec<(String, f64)> = sources
        .par_iter()
        .flat_map_iter(|source_row| {
            let source = clip_of(source_row, &source_skeletons[&source_row.skeleton]);
            let before = source.world_positions();
            let mine = variants.get(source_row.id.as_str()).into_iter().flatten();
            mine.map(|r| check(r, &source, &before)).collect::<Vec<_>>()
        })
        .collect();
    for (id, error) in &worst {
        assert!(*error <= 1e-5, "{id}: world positions differ by {error:e}");
    }
    let max = worst.iter().map(|w| w.1).fold(0.0, f64::max);
    eprintln!("{} augmented clips, max world error {max:e}", rows.len());
}

/// The rest pose of the variant is the source's pose at t0 (relative to the root), and its
/// Theta differs from the source's unless the pose at t0 is the rest pose already.
fn rest_pose_checks(source: &Clip, clip: &Clip, t0: usize) {
    let n = source.joints();
    let rest = forward_kinematics(&clip.parents, &vec![DQuat::IDENTITY; n], &clip.offsets).1;
    let world = source.world_positions();
    for j in 0..n {
        let want = world[t0 * n + j] - world[t0 * n];
        assert!((rest[j] - rest[0]).distance(want) < 1e-5, "joint {j}");
    }
    let at_rest = source.rotations[t0 * n..(t0 + 1) * n]
        .iter()
        .all(|q| uvu::rotation::geodesic_deg(*q, DQuat::IDENTITY) < 1e-4);
    let differs = clip
        .rotations
        .iter()
        .zip(&source.rotations)
        .any(|(a, b)| uvu::rotation::geodesic_deg(*a, *b) > 1e-3);
    assert!(
        differs || at_rest,
        "Theta unchanged though frame {t0} is not the rest pose"
    );
    assert!((clip.diameter() - source.diameter()).abs() < 1e-5);
}

#[test]
fn augmenting_is_deterministic_and_follows_the_seed() {
    let dir = tempfile::tempdir().unwrap();
    let samples = Path::new(env!("CARGO_MANIFEST_DIR")).join("samples");
    let pipeline = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/samples.toml");
    let built = dir.path().join("built");
    uvu(&[
        "build",
        "--source",
        "bvh",
        "--input",
        path(&samples),
        "--pipeline",
        path(&pipeline),
        "--out",
        path(&built),
        "--json",
    ]);
    let run = |name: &str, seed: &str, jobs: &str| {
        let out = dir.path().join(name);
        uvu(&[
            "augment",
            "--data",
            path(&built),
            "--out",
            path(&out),
            "--rest-pose",
            "3",
            "--mirror",
            "--topology",
            "3",
            "--seed",
            seed,
            "--jobs",
            jobs,
            "--json",
        ]);
        std::fs::read(out.join("motions-00000.parquet")).unwrap()
    };
    let a = run("a", "7", "1");
    assert_eq!(a, run("b", "7", "2"), "same seed, other thread count");
    assert_ne!(a, run("c", "8", "2"), "another seed");
    // The output is a dataset folder like a build's: stats reads it.
    let out = Command::new(env!("CARGO_BIN_EXE_uvu"))
        .args(["stats", "--data", path(&dir.path().join("a"))])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn nothing_to_do_is_an_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_uvu"))
        .args(["augment", "--data", "x", "--out", "y"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nothing to do"));
}

/// Cleaned clips of every 12th corpus file (the generic pipeline), at most 240 frames.
fn real_clips() -> &'static [Clip] {
    static CLIPS: OnceLock<Vec<Clip>> = OnceLock::new();
    CLIPS.get_or_init(|| {
        let Some(data) = common::data_dir() else {
            return Vec::new();
        };
        let pipeline = LoadedPipeline::builtin().pipeline;
        common::bvh_files(&data)
            .iter()
            .step_by(12)
            .filter_map(|p| {
                let mut clip = Clip::from_motion(&bvh::read_file(p).ok()?.motion);
                clean::run(&mut clip, &clean::Context::new(&pipeline)).ok()?;
                Some(clip.slice(0, clip.frames.min(240)))
            })
            .collect()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn variants_of_real_clips_keep_the_world(pick in 0usize..1000, seed in 0u64..1000) {
        let clips = real_clips();
        if clips.is_empty() {
            return Ok(());
        }
        let clip = &clips[pick % clips.len()];
        let opts = AugmentOptions { rest_pose: 1, mirror: true, topology: 3, seed };
        let (variants, _) = augment::variants(clip, "clip", &opts);
        let before = clip.world_positions();
        let n = clip.joints();
        for v in variants {
            let after = v.clip.world_positions();
            match v.kind {
                "rest_pose" => {
                    prop_assert!(max_distance(&before, &after) <= 1e-5);
                    let t0 = v.augmentation["t0"].as_u64().unwrap() as usize;
                    rest_pose_checks(clip, &v.clip, t0);
                }
                "mirror" => {
                    let twice = augment::mirror(&v.clip).unwrap().clip;
                    prop_assert!(max_distance(&before, &twice.world_positions()) <= 1e-6);
                }
                _ => {
                    let map: Vec<Option<usize>> =
                        serde_json::from_value(v.augmentation["source_joints"].clone()).unwrap();
                    let m = v.clip.joints();
                    for t in 0..clip.frames {
                        for (i, k) in map.iter().enumerate() {
                            if let Some(k) = k {
                                prop_assert!(after[t * m + i].distance(before[t * n + k]) <= 1e-5);
                            }
                        }
                    }
                }
            }
        }
    }
}
