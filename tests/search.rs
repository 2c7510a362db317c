//! `uvu search` on the samples dataset: real captions (CMU trial descriptions), the
//! shipped evaluator, its index kept in the dataset folder and rebuilt for another one.

use std::path::Path;
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn uvu(args: &[&str]) -> (serde_json::Value, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_uvu"))
        .args(args)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{args:?}: {stderr}");
    let stdout = String::from_utf8(out.stdout).unwrap();
    (serde_json::from_str(&stdout).unwrap_or_default(), stderr)
}

fn ids(v: &serde_json::Value) -> Vec<String> {
    v["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["id"].as_str().unwrap().to_string())
        .collect()
}

fn samples_dataset(dir: &Path) -> String {
    let data = dir.join("dataset");
    let status = Command::new(env!("CARGO_BIN_EXE_uvu"))
        .args(["build", "--source", "bvh", "--input"])
        .arg(Path::new(ROOT).join("samples"))
        .arg("--pipeline")
        .arg(Path::new(ROOT).join("pipelines/samples.toml"))
        .arg("--out")
        .arg(&data)
        .output()
        .unwrap();
    assert!(status.status.success());
    data.to_str().unwrap().to_string()
}

#[test]
fn a_caption_finds_its_clip_and_like_finds_itself() {
    let dir = tempfile::tempdir().unwrap();
    let data = samples_dataset(dir.path());
    let (found, stderr) = uvu(&["search", "--data", &data, "walk", "--json"]);
    assert!(stderr.contains("indexed 3 clips"), "{stderr}");
    assert_eq!(ids(&found)[0], "bvh/cmu_02_01_walk#0");
    assert_eq!(found["results"][0]["texts"][0], "walk");
    let score = |v: &serde_json::Value, i: usize| v["results"][i]["score"].as_f64().unwrap();
    assert!(score(&found, 0) > score(&found, 1), "best first: {found}");
    // The second search reads the index.
    let (_, stderr) = uvu(&["search", "--data", &data, "walk", "--json"]);
    assert!(!stderr.contains("indexed"), "{stderr}");
    for id in [
        "bvh/cmu_02_01_walk#0",
        "bvh/cmu_07_12_brisk_walk#0",
        "bvh/labrador_walkrun_007_first120#0",
    ] {
        let (like, _) = uvu(&["search", "--data", &data, "--like", id, "--json"]);
        assert_eq!(ids(&like)[0], id);
        assert!((score(&like, 0) - 1.0).abs() < 1e-5);
    }
    // A file is cleaned as `uvu tokenize` cleans it, and finds its own clip.
    let dog = format!("{ROOT}/samples/labrador_walkrun_007_first120.bvh");
    let (like, _) = uvu(&[
        "search", "--data", &data, "--like", &dog, "-k", "1", "--json",
    ]);
    assert_eq!(ids(&like), ["bvh/labrador_walkrun_007_first120#0"]);
    let (dogs, _) = uvu(&[
        "search",
        "--data",
        &data,
        "walk",
        "--species",
        "dog",
        "--json",
    ]);
    assert_eq!(ids(&dogs), ["bvh/labrador_walkrun_007_first120#0"]);
}

#[test]
fn the_index_is_rebuilt_for_another_evaluator() {
    let dir = tempfile::tempdir().unwrap();
    let data = samples_dataset(dir.path());
    let (_, stderr) = uvu(&["search", "--data", &data, "walk"]);
    assert!(stderr.contains("indexed 3 clips"), "{stderr}");
    // The shipped evaluator under another name.
    let other = dir.path().join("evaluator-copy");
    std::fs::create_dir(&other).unwrap();
    for entry in std::fs::read_dir(Path::new(ROOT).join("models/evaluator")).unwrap() {
        let path = entry.unwrap().path();
        std::fs::copy(&path, other.join(path.file_name().unwrap())).unwrap();
    }
    let json = other.join("model.json");
    let text = std::fs::read_to_string(&json).unwrap();
    std::fs::write(
        &json,
        text.replacen("\"name\": \"evaluator\"", "\"name\": \"evaluator-copy\"", 1),
    )
    .unwrap();
    let other = other.to_str().unwrap();
    let (_, stderr) = uvu(&["search", "--data", &data, "walk", "--evaluator", other]);
    assert!(stderr.contains("indexed 3 clips"), "{stderr}");
    let rows =
        uvu::dataset::shards::read_index(&Path::new(&data).join("search-index.parquet")).unwrap();
    assert!(rows.iter().all(|r| r.evaluator == "evaluator-copy"));
    let (_, stderr) = uvu(&["search", "--data", &data, "walk", "--evaluator", other]);
    assert!(!stderr.contains("indexed"), "{stderr}");
    // Back to the shipped evaluator: indexed again.
    let (_, stderr) = uvu(&["search", "--data", &data, "walk"]);
    assert!(stderr.contains("indexed 3 clips"), "{stderr}");
}

#[test]
fn recall_counts_own_clips_and_captions() {
    let dir = tempfile::tempdir().unwrap();
    let data = samples_dataset(dir.path());
    let (r, _) = uvu(&["search", "--data", &data, "--recall", "all", "--json"]);
    // Two captioned clips among three: "walk" finds its own clip first, "brisk walk"
    // finds the walk first (the shipped evaluator tells them apart by one word only).
    assert_eq!(r["queries"], 2);
    assert_eq!(r["clips"], 3);
    let own: Vec<f64> = r["own"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(own[0] >= 0.5 && own[1] == 1.0 && own[2] == 1.0, "{r}");
}

/// Counts the clips reported done.
struct Counted(std::sync::atomic::AtomicU64);

impl uvu::progress::Progress for Counted {
    fn set_total(&self, _: u64) {}
    fn advance(&self, n: u64) {
        self.0.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
    }
}

#[test]
fn an_index_built_a_shard_at_a_time_is_the_index_built_at_once() {
    use uvu::model::text::{self, TextEncoder};
    use uvu::model::{Evaluator, tokenizer::default_model};
    use uvu::search::Index;
    // Two builds merged: a dataset of two motion shards.
    let dir = tempfile::tempdir().unwrap();
    let merged = dir.path().join("merged");
    let mut merge = Command::new(env!("CARGO_BIN_EXE_uvu"));
    merge.arg("merge");
    let parts: [&[&str]; 2] = [
        &["cmu_02_01_walk.bvh"],
        &[
            "cmu_07_12_brisk_walk.bvh",
            "labrador_walkrun_007_first120.bvh",
        ],
    ];
    for (i, files) in parts.into_iter().enumerate() {
        let input = dir.path().join(format!("input-{i}"));
        std::fs::create_dir(&input).unwrap();
        for f in files {
            std::fs::copy(Path::new(ROOT).join("samples").join(f), input.join(f)).unwrap();
        }
        let out = dir.path().join(format!("data-{i}"));
        let pipeline = format!("{ROOT}/pipelines/bvh.toml");
        uvu(&[
            "build",
            "--source",
            "bvh",
            "--input",
            input.to_str().unwrap(),
            "--pipeline",
            &pipeline,
            "--out",
            out.to_str().unwrap(),
        ]);
        merge.arg("--data").arg(out);
    }
    assert!(merge.arg("--out").arg(&merged).status().unwrap().success());
    assert_eq!(uvu::dataset::motion_shards(&merged).unwrap().len(), 2);
    let mut evaluator = Evaluator::load(&default_model("evaluator").unwrap().dir, 1).unwrap();
    let mut text = TextEncoder::load(&text::default_dir(), 1).unwrap();
    let mut open = |batch_bytes| {
        let _ = std::fs::remove_file(merged.join("search-index.parquet"));
        let done = Counted(0.into());
        let index =
            Index::open_batched(&merged, &mut evaluator, &mut text, &done, batch_bytes).unwrap();
        assert!(index.built);
        (index, done.0.into_inner())
    };
    let (at_once, counted) = open(usize::MAX);
    assert_eq!(counted, 3);
    // One byte: each shard is embedded on its own.
    let (by_shard, counted) = open(1);
    assert_eq!(counted, 3);
    assert_eq!(by_shard.clips.len(), 3);
    for clip in &at_once.clips {
        assert_eq!(
            by_shard.embedding(&clip.id),
            Some(&clip.embedding[..]),
            "{}",
            clip.id
        );
    }
}
