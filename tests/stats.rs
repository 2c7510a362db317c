//! `uvu build`, `uvu stats` and `uvu export` through the real binary on the bundled
//! samples (no ../shared/data needed); the stats tables are a snapshot.

mod common;

use std::path::Path;
use std::process::Command;

use common::uvu;

fn build_samples(out: &Path) -> serde_json::Value {
    let samples = common::sample("");
    let o = uvu(&[
        "build",
        "--source",
        "bvh",
        "--input",
        samples.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn build_stats_and_export_on_the_samples() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    let summary = build_samples(&ds);
    for key in [
        "inputs",
        "clips",
        "rejects",
        "skeletons",
        "frames",
        "hours",
        "seconds",
    ] {
        assert!(summary.get(key).is_some(), "summary lacks {key}: {summary}");
    }
    assert_eq!(summary["inputs"], 5);
    let stats = uvu(&["stats", "--data", ds.to_str().unwrap()]);
    insta::assert_snapshot!(String::from_utf8(stats.stdout).unwrap());
    let json = uvu(&["stats", "--data", ds.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert!(v.as_object().unwrap().len() == 3, "{v}");

    // Export a clip: uvu info reads it; diameter 1; only the root has position channels.
    let out = dir.path().join("clip.bvh");
    uvu(&[
        "export",
        "--data",
        ds.to_str().unwrap(),
        "--clip",
        "bvh/labrador_walkrun_007_first120#0",
        "-o",
        out.to_str().unwrap(),
        "--canonical-names",
    ]);
    let info: serde_json::Value =
        serde_json::from_slice(&uvu(&["info", out.to_str().unwrap(), "--json"]).stdout).unwrap();
    assert!(
        (info["diameter"].as_f64().unwrap() - 1.0).abs() < 1e-5,
        "{info}"
    );
    assert_eq!(info["frames"], 30);
    assert_eq!(info["names"][0], "Hips");
    let channels = info["channels"].as_array().unwrap();
    assert_eq!(channels[0].as_array().unwrap().len(), 6);
    assert!(
        channels[1..]
            .iter()
            .all(|c| c.as_array().unwrap().len() == 3)
    );

    // An unknown clip names the folder and the id.
    let bad = Command::new(env!("CARGO_BIN_EXE_uvu"))
        .args([
            "export",
            "--data",
            ds.to_str().unwrap(),
            "--clip",
            "nope",
            "-o",
            out.to_str().unwrap(),
            "--force",
        ])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("no clip \"nope\""));
}

/// Issue 21: exports every reader reads alike. `-o OUT.glb` is glTF binary (uvu reads it
/// back to the same world positions); the exported root's OFFSET is 0 0 0 (its position
/// channels carry it, so readers that add them to the OFFSET, as three.js's BVHLoader does,
/// agree); `--names safe` leaves no separator character in a name.
#[test]
fn exports_as_glb_with_a_zero_root_offset_and_safe_names() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    build_samples(&ds);
    let ds = ds.to_str().unwrap();
    let clip = "bvh/cmu_02_01_walk#0";
    let (bvh, glb) = (dir.path().join("c.bvh"), dir.path().join("c.glb"));
    for out in [&bvh, &glb] {
        uvu(&[
            "export",
            "--data",
            ds,
            "--clip",
            clip,
            "-o",
            out.to_str().unwrap(),
        ]);
    }
    let text = std::fs::read_to_string(&bvh).unwrap();
    let root = text
        .lines()
        .find(|l| l.trim_start().starts_with("OFFSET"))
        .unwrap();
    assert_eq!(root.trim(), "OFFSET 0 0 0");
    assert_eq!(&std::fs::read(&glb).unwrap()[..4], b"glTF");
    let read = |p: &Path| uvu::ingest::read_path(p, None).unwrap().remove(0).motion;
    let (a, b) = (read(&bvh), read(&glb));
    assert_eq!((a.frames, &a.skeleton.names), (b.frames, &b.skeleton.names));
    let worst = a
        .world()
        .1
        .iter()
        .zip(&b.world().1)
        .map(|(p, q)| p.distance(*q))
        .fold(0.0, f64::max);
    assert!(worst < 1e-5, "{worst}");
    assert_eq!(
        uvu::ingest::read_path(&glb, None).unwrap()[0]
            .name
            .as_deref(),
        Some(clip)
    );

    let names = ["mixamorig:Hips", "a.b", "a_b", "Left Arm[1]/x"].map(String::from);
    assert_eq!(
        uvu::skeleton::safe_names(&names),
        ["mixamorig_Hips", "a_b", "a_b_2", "Left_Arm_1__x"]
    );
    let safe = dir.path().join("safe.bvh");
    let args = [
        "export", "--data", ds, "--clip", clip, "--names", "safe", "-o",
    ];
    uvu(&[&args[..], &[safe.to_str().unwrap()]].concat());
    assert_eq!(read(&safe).skeleton.names, a.skeleton.names); // CMU's names are safe already
}

#[test]
fn a_rerun_resumes_and_gives_the_same_files() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    build_samples(&ds);
    let first = std::fs::read(ds.join("motions-00000.parquet")).unwrap();
    let again = build_samples(&ds);
    assert_eq!(again["resumed_inputs"], 5);
    assert_eq!(
        std::fs::read(ds.join("motions-00000.parquet")).unwrap(),
        first
    );
}

#[test]
fn passes_lists_and_explains() {
    let list = String::from_utf8(uvu(&["passes"]).stdout).unwrap();
    for name in [
        "drop_joints",
        "root_fix",
        "translation",
        "bone_length",
        "names",
        "canonical_rest",
        "scale",
        "resample",
    ] {
        assert!(list.contains(name), "{list}");
    }
    let doc = String::from_utf8(uvu(&["passes", "--explain", "translation"]).stdout).unwrap();
    assert!(doc.contains("Why:") && doc.contains("Example:"), "{doc}");
    let bad = Command::new(env!("CARGO_BIN_EXE_uvu"))
        .args(["passes", "--explain", "nope"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
}
