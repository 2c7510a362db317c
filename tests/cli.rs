//! The real `uvu` binary on real files.

mod common;

use std::process::{Command, Output};

use serde_json::Value;

fn uvu(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_uvu"))
        .args(args)
        .output()
        .expect("the uvu binary runs")
}

fn info_json(path: &str) -> Value {
    let out = uvu(&["info", path, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

#[test]
fn info_json_has_the_contract_keys() {
    let path = common::sample("cmu_02_01_walk.bvh");
    let v = info_json(path.to_str().unwrap());
    for key in [
        "format",
        "joints",
        "end_sites",
        "frames",
        "frames_declared",
        "fps",
        "fps_nominal",
        "frame_time",
        "names",
        "parents",
        "channels",
        "rotation_orders",
        "diameter",
        "warnings",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["format"], "bvh");
    let joints = v["joints"].as_u64().unwrap() as usize;
    assert_eq!(v["names"].as_array().unwrap().len(), joints);
    assert_eq!(v["parents"][0], -1);
    assert_eq!(v["channels"].as_array().unwrap().len(), joints);
    assert_eq!(v["frames"], v["frames_declared"]);
    assert_eq!(v["fps_nominal"], 120.0);
    assert!(v["diameter"].as_f64().unwrap() > 0.0);
}

#[test]
fn info_json_on_the_corpus_oddities() {
    let Some(dir) = common::data_dir() else {
        return;
    };
    let boxing = dir.join("human/cmu/assimp_testmodels/test/models/BVH/Boxing_Toes.bvh");
    let v = info_json(boxing.to_str().unwrap());
    assert_eq!(
        (v["frames"].as_u64(), v["frames_declared"].as_u64()),
        (Some(3070), Some(3069))
    );
    assert_eq!(v["warnings"].as_array().unwrap().len(), 1);
    let two_channels = dir.join("human/fixtures/perl_mocap_bvh/sample_del_1.bvh");
    let v = info_json(two_channels.to_str().unwrap());
    let orders: Vec<&str> = v["rotation_orders"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o.as_str().unwrap())
        .collect();
    assert!(orders.contains(&"XY"), "{orders:?}");
}

#[test]
fn info_text_describes_the_file() {
    let path = common::sample("labrador_walkrun_007_first120.bvh");
    let out = uvu(&["info", path.to_str().unwrap()]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("frames     120"), "{text}");
    assert!(text.contains("Bip01_Footsteps"), "{text}");
}

#[test]
fn convert_writes_the_same_motion() {
    let dir = tempfile::tempdir().unwrap();
    for name in [
        "cmu_07_12_brisk_walk.bvh",
        "labrador_walkrun_007_first120.bvh",
    ] {
        let input = common::sample(name);
        let output = dir.path().join(name);
        let out = uvu(&[
            "convert",
            input.to_str().unwrap(),
            "-o",
            output.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let a = uvu::ingest::bvh::read_file(&input).unwrap().motion;
        let b = uvu::ingest::bvh::read_file(&output).unwrap().motion;
        assert_eq!(a, b);
    }
}

#[test]
fn unreadable_input_fails_with_the_file_and_line_on_stderr() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.bvh");
    std::fs::write(&bad, "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 zero\n}\n").unwrap();
    let out = uvu(&["info", bad.to_str().unwrap(), "--json"]);
    assert!(!out.status.success());
    assert!(out.stdout.is_empty());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("bad.bvh: line 4, column 14: "), "{err}");

    let missing = uvu(&["info", "no/such/file.bvh"]);
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no/such/file.bvh"));

    let fbx = dir.path().join("x.fbx");
    std::fs::write(&fbx, "Kaydara").unwrap();
    let out = uvu(&["convert", fbx.to_str().unwrap(), "-o", "out.bvh"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains(".fbx"));
}

#[test]
fn every_command_explains_itself() {
    for args in [&["--help"][..], &["info", "--help"], &["convert", "--help"]] {
        let out = uvu(args);
        assert!(out.status.success());
        let text = String::from_utf8(out.stdout).unwrap();
        assert!(text.contains("Usage:"), "{args:?}: {text}");
    }
}

#[test]
fn the_binary_converts_every_corpus_file_losslessly() {
    use rayon::prelude::*;
    let Some(dir) = common::data_dir() else {
        return;
    };
    let out = tempfile::tempdir().unwrap();
    let files = common::bvh_files(&dir);
    let failures: Vec<String> = files
        .par_iter()
        .enumerate()
        .filter_map(|(i, path)| {
            let target = out.path().join(format!("{i}.bvh"));
            let run = uvu(&["convert", path.to_str()?, "-o", target.to_str()?]);
            if !run.status.success() {
                return Some(format!(
                    "{}: {}",
                    path.display(),
                    String::from_utf8_lossy(&run.stderr)
                ));
            }
            let a = uvu::ingest::bvh::read_file(path).unwrap().motion;
            let b = uvu::ingest::bvh::read_file(&target).unwrap().motion;
            (a != b).then(|| format!("{}: differs after uvu convert", path.display()))
        })
        .collect();
    assert!(
        files.len() >= 663 && failures.is_empty(),
        "{}",
        failures.join("\n")
    );
}
