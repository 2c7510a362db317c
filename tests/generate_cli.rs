//! `uvu generate` and `uvu inbetween` (issue 20) on the shipped generator and the bundled
//! samples' skeletons, and `uvu eval --generate`'s refusals (its figures on the dev corpus
//! are checked by scripts/ci-eval.sh against metrics/dev-generate.json).

mod common;

use std::path::Path;

use common::{sample, uvu, uvu_fails};
use serde_json::Value;
use uvu::model::{TextEncoder, text};

const WALK: &str = "cmu_02_01_walk.bvh";
const BRISK: &str = "cmu_07_12_brisk_walk.bvh";
const DOG: &str = "labrador_walkrun_007_first120.bvh";

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn info(path: &Path) -> Value {
    serde_json::from_slice(&uvu(&["info", s(path), "--json"]).stdout).unwrap()
}

/// The joints of a sample's cleaned skeleton and its cleaned frames.
fn cleaned(name: &str) -> (usize, usize) {
    let mut text = TextEncoder::load(&text::default_dir(), 1).unwrap();
    let clip = uvu::tokenize::prepare(&sample(name), None, &mut text)
        .unwrap()
        .clip;
    (clip.joints(), clip.frames)
}

#[test]
fn generate_on_a_human_and_the_labrador_is_deterministic_per_seed() {
    let dir = tempfile::tempdir().unwrap();
    for (skeleton, caption) in [(WALK, "a person walks forward"), (DOG, "a dog runs")] {
        let run = |seed: &str, name: &str| {
            let out = dir.path().join(format!("{name}-{skeleton}"));
            let skeleton = sample(skeleton);
            uvu(&[
                "generate",
                caption,
                "--skeleton",
                s(&skeleton),
                "--seconds",
                "2",
                "--seed",
                seed,
                "-o",
                s(&out),
            ]);
            out
        };
        let (a, b, c) = (run("1", "a"), run("1", "b"), run("2", "c"));
        let bytes = |p: &Path| std::fs::read(p).unwrap();
        assert_eq!(bytes(&a), bytes(&b), "{skeleton}: seed 1 twice");
        assert_ne!(bytes(&a), bytes(&c), "{skeleton}: seeds 1 and 2");
        let got = info(&a);
        let (joints, _) = cleaned(skeleton);
        assert_eq!(got["frames"], 60, "{skeleton}: 2 s at 30 fps");
        assert_eq!(got["fps"], 30.0);
        assert_eq!(got["joints"], joints, "{skeleton}: its cleaned skeleton");
    }
}

/// The world positions of every joint at every frame of a BVH file.
fn positions(path: &Path) -> Vec<Vec<glam::DVec3>> {
    let m = uvu::ingest::bvh::read_file(path).unwrap().motion;
    let (_, world) = m.world();
    world.chunks(m.skeleton.len()).map(<[_]>::to_vec).collect()
}

#[test]
fn inbetween_keeps_the_ends_and_its_seams_are_continuous() {
    let dir = tempfile::tempdir().unwrap();
    let ((_, walk), (_, brisk)) = (cleaned(WALK), cleaned(BRISK));
    let out = dir.path().join("between.bvh");
    let (start, end) = (sample(WALK), sample(BRISK));
    let args = [
        "inbetween",
        s(&start),
        s(&end),
        "--frames",
        "30",
        "--text",
        "a person walks",
        "-o",
        s(&out),
    ];
    uvu(&args);
    assert_eq!(info(&out)["frames"], walk + 30 + brisk);
    // At each seam the pose moves no more than the most it moves between two frames
    // anywhere else (mean joint displacement, the root's included).
    let p = positions(&out);
    let steps: Vec<f64> = p
        .windows(2)
        .map(|w| {
            w[0].iter()
                .zip(&w[1])
                .map(|(a, b)| a.distance(*b))
                .sum::<f64>()
                / w[0].len() as f64
        })
        .collect();
    let seams = [walk - 1, walk + 30 - 1];
    let inside = steps
        .iter()
        .enumerate()
        .filter(|(i, _)| !seams.contains(i))
        .map(|(_, &d)| d)
        .fold(0.0, f64::max);
    for seam in seams {
        assert!(
            steps[seam] <= inside,
            "seam at {seam}: {} > {inside}",
            steps[seam]
        );
    }
    // The same seed gives the same bytes.
    let first = std::fs::read(&out).unwrap();
    let again: Vec<&str> = args
        .iter()
        .map(|a| if *a == s(&out) { "-" } else { a })
        .collect();
    assert_eq!(uvu(&again).stdout, first);
}

#[test]
fn eval_generate_refuses_what_it_cannot_measure() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("m.json");
    let generator = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/generator");
    let data = dir.path().join("ds");
    uvu(&[
        "build",
        "--source",
        "bvh",
        "--input",
        s(&Path::new(env!("CARGO_MANIFEST_DIR")).join("samples")),
        "--out",
        s(&data),
        "--json",
    ]);
    let base = [
        "eval",
        "--data",
        s(&data),
        "--generate",
        s(&generator),
        "-o",
        s(&out),
    ];
    let with = |extra: &[&'static str]| -> Vec<&str> {
        base.iter().copied().chain(extra.iter().copied()).collect()
    };
    let err = uvu_fails(&with(&["--split", "train"]));
    assert!(err.contains("--generate evaluates the test split"), "{err}");
    let err = uvu_fails(&with(&["--model", "models/nec-rvq6"]));
    assert!(err.contains("cannot be used with"), "{err}");
    let err = uvu_fails(&["eval", "--data", s(&data), "--guidance", "2", "-o", s(&out)]);
    assert!(err.contains("--generate"), "{err}");
    assert!(!out.exists());
}
