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
