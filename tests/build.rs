//! `uvu build` on the whole development corpus, and the acceptance checks of the build
//! issue: every input accounted for, only the root translates, constant bones, diameter 1,
//! and exported frames equal to the raw frames in world space.

mod common;

use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use glam::DVec3;
use rayon::prelude::*;
use uvu::clean::config::LoadedPipeline;
use uvu::dataset::build::{self, BuildOptions};
use uvu::dataset::clip_motion;
use uvu::dataset::shards;
use uvu::ingest::bvh;
use uvu::motion::nominal_fps;
use uvu::progress::NoProgress;

fn pipeline() -> LoadedPipeline {
    LoadedPipeline::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/dev.toml")).unwrap()
}

/// One build of ../shared/data shared by the tests of this file.
fn dev_build() -> Option<&'static (tempfile::TempDir, build::Summary)> {
    static BUILT: OnceLock<Option<(tempfile::TempDir, build::Summary)>> = OnceLock::new();
    BUILT
        .get_or_init(|| {
            let input = common::data_dir()?;
            let out = tempfile::tempdir().unwrap();
            let opts = BuildOptions {
                source: "bvh".into(),
                input,
                out: out.path().to_path_buf(),
                pipeline: pipeline(),
                shard: None,
                chunk_files: 256,
                force: false,
            };
            let summary = build::build(&opts, &NoProgress).unwrap();
            Some((out, summary))
        })
        .as_ref()
}

#[test]
fn every_input_is_accounted_for() {
    let Some((dir, summary)) = dev_build() else {
        return;
    };
    let inputs: BTreeSet<String> = build::discover(&common::data_dir().unwrap())
        .unwrap()
        .into_iter()
        .collect();
    assert_eq!(summary.inputs, inputs.len());
    let rejects = shards::read_rejects(&dir.path().join("rejects.parquet")).unwrap();
    let mut seen: BTreeSet<String> = common::motions(dir.path())
        .into_iter()
        .map(|m| m.raw_path)
        .collect();
    for r in &rejects {
        assert!(!r.reason.is_empty() && !r.stage.is_empty(), "{r:?}");
        seen.insert(r.raw_path.clone());
    }
    let lost: Vec<&String> = inputs.difference(&seen).collect();
    assert!(lost.is_empty(), "unaccounted inputs: {lost:?}");
    assert!(summary.clips > 700, "{summary:?}");
}

#[test]
fn clips_translate_at_the_root_only_with_constant_bones_and_diameter_one() {
    let Some((dir, _)) = dev_build() else { return };
    let skeletons = common::skeletons(dir.path());
    for s in skeletons.values() {
        let m = clip_motion(&dummy_row(s), s, false);
        assert!(
            (m.skeleton.diameter() - 1.0).abs() < 1e-5,
            "{}: {}",
            s.skeleton,
            m.skeleton.diameter()
        );
    }
    let rows = common::motions(dir.path());
    rows.par_iter().for_each(|row| {
        let m = clip_motion(row, &skeletons[&row.skeleton], false);
        assert!(m.translating_joints().is_empty(), "{}", row.id);
        let (_, pos) = m.world();
        let n = m.skeleton.len();
        for j in 1..n {
            let p = m.skeleton.parents[j].unwrap();
            let first = pos[j].distance(pos[p]);
            for t in 1..m.frames {
                let len = pos[t * n + j].distance(pos[t * n + p]);
                assert!(
                    (len - first).abs() < 1e-5,
                    "{}: bone {j} {first} -> {len}",
                    row.id
                );
            }
        }
    });
}

fn dummy_row(s: &shards::SkeletonRow) -> shards::MotionRow {
    let j = s.parents.len();
    let mut theta = vec![0f32; j * 9];
    for k in 0..j {
        theta[k * 9 + 3] = 1.0;
        theta[k * 9 + 7] = 1.0;
    }
    shards::MotionRow {
        id: String::new(),
        source: String::new(),
        corpus: None,
        subset: String::new(),
        species: String::new(),
        split: String::new(),
        skeleton: s.skeleton.clone(),
        fps: 30.0,
        frames: 1,
        joints: j as i64,
        theta,
        start_position: [0.0; 3],
        texts: Vec::new(),
        raw_path: String::new(),
        raw_start_frame: 0,
        raw_sha256: String::new(),
        passes: Vec::new(),
        duplicate_of: None,
        diameter_raw: 1.0,
        content_hash: String::new(),
        augmented_from: None,
        augmentation: None,
    }
}

#[test]
fn exported_frames_equal_the_raw_frames_in_world_space() {
    let Some((dir, _)) = dev_build() else { return };
    let data = common::data_dir().unwrap();
    let skeletons = common::skeletons(dir.path());
    let tolerance = pipeline().pipeline.translation_tolerance;
    let rows = common::motions(dir.path());
    let checked: Vec<(bool, f64)> = rows
        .par_iter()
        .filter_map(|row| {
            let raw = bvh::read_file(&data.join(&row.raw_path)).unwrap().motion;
            let m = (nominal_fps(raw.fps()) / row.fps).round() as usize;
            if (nominal_fps(raw.fps()) - m as f64 * row.fps).abs() > 1e-9 {
                return None; // interpolated: no raw frame to compare with
            }
            let s = &skeletons[&row.skeleton];
            let clip = clip_motion(row, s, false);
            let raw_index: HashMap<&str, usize> = raw
                .skeleton
                .names
                .iter()
                .enumerate()
                .map(|(i, n)| (n.as_str(), i))
                .collect();
            let kept: Vec<usize> = clip
                .skeleton
                .names
                .iter()
                .map(|n| raw_index[n.as_str()])
                .collect();
            let (_, raw_pos) = raw.world();
            let (_, pos) = clip.world();
            let (rn, n) = (raw.skeleton.len(), clip.skeleton.len());
            let folded = !raw.translating_joints().is_empty();
            let limit = if folded { tolerance } else { 1e-4 };
            let raw_frames: Vec<usize> = (0..clip.frames)
                .map(|k| row.raw_start_frame as usize + k * m)
                .collect();
            let mean = |points: Vec<DVec3>| {
                let c = points.iter().fold(DVec3::ZERO, |a, b| a + *b) / points.len() as f64;
                points.into_iter().map(move |p| p - c).collect::<Vec<_>>()
            };
            let ours = mean(
                (0..clip.frames)
                    .flat_map(|k| (0..n).map(move |j| (k, j)))
                    .map(|(k, j)| pos[k * n + j])
                    .collect(),
            );
            let theirs = mean(
                raw_frames
                    .iter()
                    .flat_map(|&t| kept.iter().map(move |&j| (t, j)))
                    .map(|(t, j)| raw_pos[t * rn + j] / row.diameter_raw)
                    .collect(),
            );
            let err = ours
                .iter()
                .zip(&theirs)
                .map(|(a, b)| a.distance(*b))
                .fold(0.0, f64::max);
            assert!(
                err < limit,
                "{}: max world error {err:e} (limit {limit:e})",
                row.id
            );
            Some((folded, err))
        })
        .collect();
    for folded in [false, true] {
        let errs: Vec<f64> = checked
            .iter()
            .filter(|c| c.0 == folded)
            .map(|c| c.1)
            .collect();
        let max = errs.iter().copied().fold(0.0, f64::max);
        eprintln!(
            "folded translations {folded}: {} clips, max world error {max:e}",
            errs.len()
        );
    }
    assert!(checked.len() > 600, "only {} clips compared", checked.len());
}

/// The build of the CMU files into `out`.
fn cmu_build(out: &Path, shard: Option<(usize, usize)>, chunk_files: usize) -> BuildOptions {
    BuildOptions {
        source: "bvh".into(),
        input: common::data_dir().unwrap().join("human/cmu"),
        out: out.to_path_buf(),
        pipeline: pipeline(),
        shard,
        chunk_files,
        force: false,
    }
}

fn build_into(out: &Path, shard: Option<(usize, usize)>, chunk_files: usize) -> build::Summary {
    build::build(&cmu_build(out, shard, chunk_files), &NoProgress).unwrap()
}

/// The dataset files of a folder (not the .chunks working area) and their bytes.
fn dataset_bytes(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .filter(|p| p.file_name().unwrap() != "build.json")
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    out.sort();
    out
}

#[test]
fn builds_are_deterministic_and_shards_merge_to_the_same_dataset() {
    if common::data_dir().is_none() {
        return;
    }
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    build_into(a.path(), None, 16);
    build_into(b.path(), None, 16);
    assert_eq!(dataset_bytes(a.path()), dataset_bytes(b.path()));
    // Four workers, then one merge.
    let workers: Vec<tempfile::TempDir> = (0..4).map(|_| tempfile::tempdir().unwrap()).collect();
    for (i, w) in workers.iter().enumerate() {
        build_into(w.path(), Some((i, 4)), 16);
    }
    let merged = tempfile::tempdir().unwrap();
    let data: Vec<PathBuf> = workers.iter().map(|w| w.path().to_path_buf()).collect();
    build::merge(&data, merged.path(), false).unwrap();
    assert_eq!(dataset_bytes(a.path()), dataset_bytes(merged.path()));
    // A merge with a worker missing names the missing chunks.
    let err = build::merge(&data[..3], merged.path(), true).unwrap_err();
    assert!(err.to_string().contains("missing"), "{err}");
    // A chunk as an older uvu wrote it (no shard list): the merge refuses it with the
    // reason, and the worker's build again rewrites it.
    let chunks = workers[0].path().join(".chunks");
    let chunk = std::fs::read_dir(&chunks)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let done = chunk.join("done.json");
    let mut json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&done).unwrap()).unwrap();
    json.as_object_mut().unwrap().remove("shards");
    std::fs::write(&done, serde_json::to_vec(&json).unwrap()).unwrap();
    let err = build::merge(&data, merged.path(), true).unwrap_err();
    assert!(err.to_string().contains("written by an older uvu"), "{err}");
    build_into(workers[0].path(), Some((0, 4)), 16);
    build::merge(&data, merged.path(), true).unwrap();
    assert_eq!(dataset_bytes(a.path()), dataset_bytes(merged.path()));
    // A worker begun by a uvu that hashed clips with sha256 (build.json without
    // `content_hash`) is neither merged with the others nor resumed, but rebuilt with --force.
    let info = workers[1].path().join("build.json");
    let mut json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&info).unwrap()).unwrap();
    json.as_object_mut().unwrap().remove("content_hash");
    std::fs::write(&info, serde_json::to_vec(&json).unwrap()).unwrap();
    let err = build::merge(&data, merged.path(), true).unwrap_err();
    assert!(
        err.to_string().contains("content hashes are sha256"),
        "{err}"
    );
    let mut opts = cmu_build(workers[1].path(), Some((1, 4)), 16);
    let err = build::build(&opts, &NoProgress).unwrap_err();
    assert!(err.to_string().contains("hashed clips otherwise"), "{err}");
    opts.force = true;
    build::build(&opts, &NoProgress).unwrap();
    build::merge(&data, merged.path(), true).unwrap();
    assert_eq!(dataset_bytes(a.path()), dataset_bytes(merged.path()));
}

#[test]
fn a_killed_build_resumes_to_the_same_shards() {
    if common::data_dir().is_none() {
        return;
    }
    let clean = tempfile::tempdir().unwrap();
    build_into(clean.path(), None, 8);
    let killed = tempfile::tempdir().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_uvu"))
        .args(["build", "--source", "bvh", "--chunk-files", "8", "--input"])
        .arg(common::data_dir().unwrap().join("human/cmu"))
        .arg("--out")
        .arg(killed.path())
        .arg("--pipeline")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/dev.toml"))
        .spawn()
        .unwrap();
    // Kill it once at least one chunk is done (or it finished).
    let started = std::time::Instant::now();
    while !killed.path().join(".chunks/chunk-00000/done.json").exists()
        && started.elapsed().as_secs() < 60
    {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let _ = child.kill();
    let _ = child.wait();
    let summary = build_into(killed.path(), None, 8);
    assert!(summary.resumed_inputs > 0 || summary.inputs > 0);
    assert_eq!(dataset_bytes(clean.path()), dataset_bytes(killed.path()));
}

#[test]
fn the_subset_rule_gives_every_labelled_skeleton_its_label() {
    let Some((dir, _)) = dev_build() else { return };
    // fairmotion's test skeletons (a sine wave on a toy chain) have no head and feet.
    let toys: BTreeSet<String> = common::motions(dir.path())
        .into_iter()
        .filter(|r| r.raw_path.contains("fairmotion/tests/data/sinusoidal"))
        .map(|r| r.skeleton)
        .collect();
    let skeletons = common::skeletons(dir.path());
    let (mut wrong, mut unknown) = (Vec::new(), Vec::new());
    for s in skeletons.values() {
        let (parents, offsets) = s.geometry();
        let got = uvu::dataset::infer_subset(&s.canonical_names, &parents, &offsets);
        let want = if toys.contains(&s.skeleton) {
            "other"
        } else {
            s.subset.as_str()
        };
        let line = format!("{} ({:?}): {got:?}, labelled {want}", s.skeleton, s.names);
        match got {
            Some((subset, _)) if subset != want => wrong.push(line),
            None if want != "other" => unknown.push(line),
            _ => {}
        }
    }
    let n = skeletons.len();
    assert!(
        wrong.is_empty(),
        "{} of {n} given another subset: {wrong:#?}",
        wrong.len()
    );
    // Partial rigs (OpenCollar's arm-only poses, a hips-and-legs skeleton) stay `other`:
    // the dev corpus has 7 of them.
    assert!(
        unknown.len() <= 7,
        "{} of {n} left other: {unknown:#?}",
        unknown.len()
    );
}

/// The npm modules of tests/glb_check.mjs (gltf-validator, three), installed once under
/// the cargo target folder; None (the caller skips, saying so) without node and npm,
/// except under CI, which has them.
fn glb_check_modules() -> Option<PathBuf> {
    let prefix = Path::new(env!("CARGO_TARGET_TMPDIR")).join("npm-glb");
    let has = |tool: &str| {
        Command::new(tool)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
    };
    let what = "node and npm: the Khronos validator and three.js checks";
    if !common::needed(
        has("node") && has("npm"),
        what,
        "apt-get install nodejs npm",
    ) {
        return None;
    }
    if !prefix.join("node_modules/three/package.json").exists() {
        let out = Command::new("npm")
            .args(["install", "--no-audit", "--no-fund", "--prefix"])
            .arg(&prefix)
            .args(["gltf-validator@2.0.0-dev.3.10", "three@0.187.0"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "npm install: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Some(prefix)
}

/// tests/glb_check.mjs MODE over `files`: one JSON object per file.
fn glb_check(modules: &Path, mode: &str, files: &[&Path]) -> Vec<serde_json::Value> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/glb_check.mjs");
    let out = Command::new("node")
        .arg(script)
        .arg(mode)
        .args(files)
        .env("UVU_NPM", modules)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    text.lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn worst_distance(a: &[DVec3], b: &[DVec3]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| p.distance(*q))
        .fold(0.0, f64::max)
}

/// GLB export: every test clip of the dev build as GLB reads back through uvu's glTF reader
/// to the same world positions (1e-5 diameter units); the Khronos glTF validator reports no
/// error on any; three.js's GLTFLoader, playing the animation, gives the same world
/// positions on every 25th.
#[test]
fn test_clips_as_glb_read_back_alike_in_uvu_the_khronos_validator_and_three_js() {
    let Some((dir, _)) = dev_build() else {
        return;
    };
    let skeletons = common::skeletons(dir.path());
    let out = tempfile::tempdir().unwrap();
    let mut exported = Vec::new();
    for row in common::motions(dir.path())
        .iter()
        .filter(|r| r.split == "test")
    {
        let m = clip_motion(row, &skeletons[&row.skeleton], false);
        let glb = uvu::ingest::glb::to_glb(&m, Some(&row.id)).unwrap();
        let path = out.path().join(format!("{}.glb", exported.len()));
        std::fs::write(&path, &glb).unwrap();
        let takes = uvu::ingest::read_bytes(&path, &glb, Some(m.fps())).unwrap();
        let back = &takes[0].motion;
        assert_eq!(
            (back.frames, &back.skeleton.names),
            (m.frames, &m.skeleton.names)
        );
        let worst = worst_distance(&back.world().1, &m.world().1);
        assert!(worst < 1e-5, "{}: {worst} diameters apart", row.id);
        exported.push((path, m));
    }
    assert!(exported.len() > 200, "{} test clips", exported.len());
    let Some(modules) = glb_check_modules() else {
        return;
    };
    let files: Vec<&Path> = exported.iter().map(|(p, _)| p.as_path()).collect();
    for report in glb_check(&modules, "validate", &files) {
        assert_eq!(
            (&report["errors"], &report["warnings"]),
            (&0.into(), &0.into()),
            "{report}"
        );
    }
    let some: Vec<&(PathBuf, uvu::Motion)> = exported.iter().step_by(25).collect();
    let files: Vec<&Path> = some.iter().map(|(p, _)| p.as_path()).collect();
    for (report, (path, m)) in glb_check(&modules, "three", &files).iter().zip(&some) {
        let frames = report["frames"].as_array().unwrap();
        assert_eq!(frames.len(), m.frames, "{}", path.display());
        let three: Vec<DVec3> = frames
            .iter()
            .flat_map(|f| f.as_array().unwrap().iter())
            .map(|p| {
                let v: Vec<f64> = p
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect();
                DVec3::new(v[0], v[1], v[2])
            })
            .collect();
        let worst = worst_distance(&three, &m.world().1);
        assert!(
            worst < 1e-5,
            "{}: three.js is {worst} diameters off",
            path.display()
        );
    }
}

/// A file whose clips another file of the build already has: in a later chunk its clips are
/// left out of the chunk's shards, so every shard of the dataset is the chunk's own file
/// (a hard link, not a rewrite), and its clips become rejects naming the first clip. One build,
/// two workers and a resume after the first file changed give the same dataset.
#[test]
fn copies_in_later_chunks_are_rejects_and_the_chunk_shards_are_linked() {
    use std::os::unix::fs::MetadataExt;
    let input = tempfile::tempdir().unwrap();
    let walk = std::fs::read_to_string(common::sample("cmu_02_01_walk.bvh")).unwrap();
    for name in ["a", "c", "d"] {
        std::fs::write(input.path().join(format!("{name}.bvh")), &walk).unwrap();
    }
    std::fs::copy(
        common::sample("cmu_07_12_brisk_walk.bvh"),
        input.path().join("b.bvh"),
    )
    .unwrap();
    let build_to = |out: &Path, shard| {
        let opts = BuildOptions {
            source: "bvh".into(),
            input: input.path().to_path_buf(),
            out: out.to_path_buf(),
            pipeline: LoadedPipeline::builtin(),
            shard,
            chunk_files: 1,
            force: false,
        };
        build::build(&opts, &NoProgress).unwrap()
    };
    let copies = |dir: &Path| -> Vec<(String, String)> {
        let rejects = shards::read_rejects(&dir.join("rejects.parquet")).unwrap();
        rejects
            .into_iter()
            .filter(|r| r.stage == "dedupe")
            .map(|r| (r.raw_path, r.reason))
            .collect()
    };
    let one = tempfile::tempdir().unwrap();
    let summary = build_to(one.path(), None);
    let windows = common::motions(one.path())
        .iter()
        .filter(|m| m.raw_path == "a.bvh")
        .count();
    assert!(windows > 0, "{summary:?}");
    let found = copies(one.path());
    assert_eq!(found.len(), 2 * windows, "{found:?}");
    for (path, why) in &found {
        assert!(path == "c.bvh" || path == "d.bvh", "{path}");
        assert!(why.starts_with("duplicate of bvh/a#"), "{why}");
    }
    // The chunks of c and d hold no clip: each gives an empty shard, written by the merge.
    for shard in uvu::dataset::motion_shards(one.path()).unwrap() {
        let rows = shards::read_motion_metadata(&shard).unwrap().len();
        let links = std::fs::metadata(&shard).unwrap().nlink();
        assert_eq!(links, if rows > 0 { 2 } else { 1 }, "{}", shard.display());
    }
    let workers: Vec<tempfile::TempDir> = (0..2).map(|_| tempfile::tempdir().unwrap()).collect();
    for (i, w) in workers.iter().enumerate() {
        build_to(w.path(), Some((i, 2)));
    }
    let merged = tempfile::tempdir().unwrap();
    let data: Vec<PathBuf> = workers.iter().map(|w| w.path().to_path_buf()).collect();
    build::merge(&data, merged.path(), false).unwrap();
    assert_eq!(dataset_bytes(one.path()), dataset_bytes(merged.path()));
    // a.bvh changes: c's clips, left out as copies of a's, are now the first of their kind.
    let frames = walk.find("Frame Time").unwrap();
    let rows = walk[frames..].split_once('\n').unwrap().1;
    let (x, rest) = rows.split_once(' ').unwrap();
    let moved = format!(
        "{}{}\n{} {rest}",
        &walk[..frames],
        walk[frames..].lines().next().unwrap(),
        x.parse::<f64>().unwrap() + 1.0
    );
    std::fs::write(input.path().join("a.bvh"), moved).unwrap();
    let resumed = build_to(one.path(), None);
    assert!(resumed.resumed_inputs > 0, "{resumed:?}");
    let fresh = tempfile::tempdir().unwrap();
    build_to(fresh.path(), None);
    let differ: Vec<String> = dataset_bytes(one.path())
        .into_iter()
        .zip(dataset_bytes(fresh.path()))
        .filter(|(a, b)| a != b)
        .map(|(a, _)| a.0)
        .collect();
    assert!(
        differ.is_empty(),
        "resumed and fresh builds differ in {differ:?}"
    );
    let found = copies(one.path());
    assert_eq!(found.len(), windows, "{found:?}");
    assert!(
        found
            .iter()
            .all(|(p, why)| p == "d.bvh" && why.starts_with("duplicate of bvh/c#"))
    );
}
