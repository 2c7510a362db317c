//! Issue 16: nothing a user types destroys data, hangs, aborts, or silently does something
//! else. Each test runs the real binary on temp trees (FIFOs, symlink loops, devices,
//! closed pipes) and checks the exit code, the message and what is left on disk.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use common::uvu;

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_uvu"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("the uvu binary runs")
}

/// Asserts that `uvu args` exits with `code` and that stderr holds every one of `needles`.
fn fails(args: &[&str], code: i32, needles: &[&str]) -> String {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "uvu {args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "uvu {args:?}: {n:?} not in: {err}");
    }
    assert!(!err.contains("panicked"), "uvu {args:?}: {err}");
    err
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn sample(name: &str) -> String {
    common::sample(name).display().to_string()
}

const WALK: &str = "cmu_02_01_walk.bvh";
const DOG: &str = "labrador_walkrun_007_first120.bvh";

fn mkfifo(path: &Path) {
    let ok = Command::new("mkfifo").arg(path).status().unwrap().success();
    assert!(ok, "mkfifo {}", path.display());
}

/// A character device node like /dev/zero at `path` (mknod, where permitted: root).
fn mknod_zero(path: &Path) -> bool {
    let made = Command::new("mknod")
        .arg(path)
        .args(["c", "1", "5"])
        .status()
        .is_ok_and(|s| s.success());
    if !made {
        eprintln!(
            "SKIPPED: mknod {} not permitted here (needs root)",
            path.display()
        );
    }
    made
}

fn is_fifo(path: &Path) -> bool {
    use std::os::unix::fs::FileTypeExt;
    std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_fifo())
}

/// A raw folder with the two bundled BVH samples.
fn raw_folder(dir: &Path) -> PathBuf {
    let raw = dir.join("raw");
    std::fs::create_dir_all(&raw).unwrap();
    for name in [WALK, DOG] {
        std::fs::copy(common::sample(name), raw.join(name)).unwrap();
    }
    raw
}

fn build(raw: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "build",
        "--source",
        "bvh",
        "--input",
        s(raw),
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    run(&args)
}

#[test]
fn outputs_never_replace_special_files_or_symlinks() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("out.bvh");
    mkfifo(&fifo);
    let walk = sample(WALK);
    fails(&["convert", &walk, "-o", s(&fifo)], 1, &["a FIFO is there"]);
    assert!(is_fifo(&fifo), "the FIFO was replaced");
    fails(&["convert", &walk, "-o", "/dev/null"], 1, &["/dev/null"]);
    let node = dir.path().join("node.bvh");
    if mknod_zero(&node) {
        fails(
            &["convert", &walk, "-o", s(&node), "--force"],
            1,
            &["a character device is there"],
        );
        assert!(
            !std::fs::symlink_metadata(&node).unwrap().is_file(),
            "the node was replaced"
        );
    }
    let target = dir.path().join("target.bvh");
    std::fs::write(&target, "keep").unwrap();
    let link = dir.path().join("link.bvh");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    fails(
        &["convert", &walk, "-o", s(&link), "--force"],
        1,
        &["a symlink is there"],
    );
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep");
    assert!(std::fs::symlink_metadata(&link).unwrap().is_symlink());
}

#[test]
fn dash_is_stdout_and_existing_outputs_need_force() {
    let dir = tempfile::tempdir().unwrap();
    let walk = sample(WALK);
    let out = uvu(&["convert", &walk, "-o", "-"]);
    assert!(out.stdout.starts_with(b"HIERARCHY"), "BVH on stdout");
    assert!(!Path::new("-").exists(), "no file named -");
    let file = dir.path().join("a.bvh");
    uvu(&["convert", &walk, "-o", s(&file)]);
    let first = std::fs::read(&file).unwrap();
    fails(
        &["convert", &sample(DOG), "-o", s(&file)],
        1,
        &["exists; give --force"],
    );
    assert_eq!(std::fs::read(&file).unwrap(), first, "not overwritten");
    uvu(&["convert", &sample(DOG), "-o", s(&file), "--force"]);
    assert_ne!(std::fs::read(&file).unwrap(), first);
    let leftovers: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(leftovers.len(), 1, "no temporary file left");
}

#[test]
fn an_extension_the_command_cannot_write_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let walk = sample(WALK);
    for ext in ["fbx", "gltf", "txt"] {
        let out = dir.path().join(format!("x.{ext}"));
        fails(
            &["convert", &walk, "-o", s(&out)],
            1,
            &["writes .bvh, .glb"],
        );
        assert!(!out.exists());
    }
    let missing = dir.path().join("no/such/x.bvh");
    fails(
        &["convert", &walk, "-o", s(&missing)],
        1,
        &["does not exist", "no/such"],
    );
    // Checked before the work: a model command fails on its output without loading a model.
    fails(
        &["tokenize", &walk, "-o", s(&dir.path().join("codes.bvh"))],
        1,
        &["writes .json"],
    );
    fails(
        &["reconstruct", &walk, "-o", s(&missing)],
        1,
        &["does not exist"],
    );
}

#[test]
fn dataset_outputs_keep_their_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let raw = raw_folder(dir.path());
    let ds = dir.path().join("ds");
    assert!(build(&raw, &ds, &["--json"]).status.success());
    let before = common::motions(&ds).len();
    // augment into its own data folder, or inside it, or around it: refused.
    for out in [ds.clone(), ds.join("aug"), dir.path().to_path_buf()] {
        fails(
            &["augment", "--data", s(&ds), "--out", s(&out), "--mirror"],
            1,
            &["input folder"],
        );
    }
    assert_eq!(common::motions(&ds).len(), before, "the source is intact");
    // build into its own input folder: refused.
    fails(
        &[
            "build",
            "--source",
            "bvh",
            "--input",
            s(&raw),
            "--out",
            s(&raw.join("ds")),
        ],
        1,
        &["inside the input folder"],
    );
    // merge into one of its inputs: refused.
    fails(
        &["merge", "--data", s(&ds), "--out", s(&ds)],
        1,
        &["is the input folder"],
    );
}

#[test]
fn a_build_resumes_itself_and_replaces_another_only_with_force() {
    let dir = tempfile::tempdir().unwrap();
    let raw = raw_folder(dir.path());
    let ds = dir.path().join("ds");
    assert!(build(&raw, &ds, &[]).status.success());
    let again = build(&raw, &ds, &[]);
    assert!(again.status.success(), "the same build resumes");
    assert!(String::from_utf8_lossy(&again.stdout).contains("already done"));
    let forced = build(&raw, &ds, &["--force"]);
    assert!(forced.status.success(), "--force builds it again");
    assert!(!String::from_utf8_lossy(&forced.stdout).contains("already done"));
    // Another input folder (or source, or pipeline) into the same --out.
    let other = dir.path().join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::copy(common::sample(WALK), other.join("w.bvh")).unwrap();
    let out = build(&other, &ds, &[]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("holds a dataset; give --force"));
    assert_eq!(
        common::motions(&ds)
            .iter()
            .filter(|m| m.raw_path == DOG)
            .count(),
        1
    );
    assert!(build(&other, &ds, &["--force"]).status.success());
    let rows = common::motions(&ds);
    assert!(rows.iter().all(|m| m.raw_path == "w.bvh"), "replaced");
    // A folder with other files in it is not a dataset to replace silently either.
    let busy = dir.path().join("busy");
    std::fs::create_dir(&busy).unwrap();
    std::fs::write(busy.join("notes.txt"), "mine").unwrap();
    assert_eq!(build(&raw, &busy, &[]).status.code(), Some(1));
    assert!(build(&raw, &busy, &["--force"]).status.success());
    assert_eq!(
        std::fs::read_to_string(busy.join("notes.txt")).unwrap(),
        "mine"
    );
}

#[test]
fn fifos_devices_and_symlink_loops_under_input_are_accounted_for() {
    let dir = tempfile::tempdir().unwrap();
    let raw = raw_folder(dir.path());
    mkfifo(&raw.join("pipe.bvh"));
    std::os::unix::fs::symlink("/dev/zero", raw.join("zero.bvh")).unwrap();
    let node = mknod_zero(&raw.join("node.bvh"));
    std::fs::create_dir(raw.join("sub")).unwrap();
    std::os::unix::fs::symlink("..", raw.join("sub/loop")).unwrap();
    let ds = dir.path().join("ds");
    let out = build(&raw, &ds, &["--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // 2 samples + the FIFO + the device (+ the node); the loop adds nothing.
    assert_eq!(summary["inputs"], 4 + usize::from(node), "{summary}");
    let rejects = std::fs::read(ds.join("rejects.parquet")).unwrap();
    assert!(!rejects.is_empty());
    let stats = uvu(&["stats", "--data", s(&ds), "--json"]);
    let text = String::from_utf8_lossy(&stats.stdout);
    assert!(text.contains("a FIFO, not a regular file"), "{text}");
    assert!(
        text.contains("a character device, not a regular file"),
        "{text}"
    );
    // info and convert refuse special files up front.
    fails(&["info", "/dev/zero"], 1, &["a character device"]);
    fails(&["info", s(&raw.join("pipe.bvh"))], 1, &["a FIFO"]);
}

#[test]
fn numbers_are_checked_with_their_range() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f.bvh");
    let glb = sample("blender_cmu_02_01.glb");
    fails(
        &["convert", &glb, "--fps", "1e9", "-o", s(&out)],
        2,
        &["--fps", "(0, 1000]"],
    );
    let err = fails(
        &["convert", &glb, "--fps", "-5", "-o", s(&out)],
        2,
        &["--fps"],
    );
    assert!(!err.contains("-- -5"), "{err}");
    fails(
        &["convert", &glb, "--fps", "nan", "-o", s(&out)],
        2,
        &["--fps"],
    );
    let raw = raw_folder(dir.path());
    let ds = s(&dir.path().join("ds")).to_string();
    for (flag, value) in [
        ("--jobs", "0"),
        ("--jobs", "-1"),
        ("--shard", "2/2"),
        ("--shard", "0/0"),
    ] {
        fails(
            &[
                "build",
                "--source",
                "bvh",
                "--input",
                s(&raw),
                "--out",
                &ds,
                flag,
                value,
            ],
            2,
            &[flag],
        );
    }
    assert!(!Path::new(&ds).exists(), "nothing written");
}

#[test]
fn a_closed_pipe_ends_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let raw = raw_folder(dir.path());
    let ds = dir.path().join("ds");
    assert!(build(&raw, &ds, &[]).status.success());
    let commands: [&[&str]; 5] = [
        &["passes"],
        &["stats", "--data", s(&ds)],
        &["stats", "--data", s(&ds), "--json"],
        &["info", &sample(WALK)],
        &["convert", &sample(WALK), "-o", "-"],
    ];
    for args in commands {
        let mut child = Command::new(env!("CARGO_BIN_EXE_uvu"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take()); // the reader closes before anything is written
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "uvu {args:?}: {err}");
        assert!(!err.contains("panicked"), "uvu {args:?}: {err}");
    }
}

#[test]
fn sources_use_their_own_pipeline_and_shards_say_what_they_are() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("zoo");
    std::fs::create_dir_all(raw.join("Dog")).unwrap();
    std::fs::copy(common::sample(DOG), raw.join("Dog/walk.bvh")).unwrap();
    let ds = dir.path().join("ds");
    let out = run(&[
        "build",
        "--source",
        "truebones",
        "--input",
        s(&raw),
        "--out",
        s(&ds),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows = common::motions(&ds);
    assert!(!rows.is_empty());
    assert!(
        rows.iter()
            .all(|m| m.subset == "quadruped" && m.species == "Dog")
    );
    // An empty input folder is an error.
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    fails(
        &[
            "build",
            "--source",
            "bvh",
            "--input",
            s(&empty),
            "--out",
            s(&dir.path().join("e")),
        ],
        1,
        &["no input file", ".bvh"],
    );
    // A shard worker says it is one, and stats on its folder too.
    let raw = raw_folder(dir.path());
    let w = dir.path().join("w0");
    let out = run(&[
        "build",
        "--source",
        "bvh",
        "--input",
        s(&raw),
        "--out",
        s(&w),
        "--shard",
        "0/2",
        "--chunk-files",
        "1",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("uvu merge"), "{text}");
    fails(&["stats", "--data", s(&w)], 1, &["--shard", "uvu merge"]);
}

fn metrics(models: serde_json::Value, split: &str, clips: usize) -> String {
    serde_json::json!({"models": models, "data": "out/dev", "split": split,
        "evaluator": "evaluator", "clips": clips})
    .to_string()
}

fn subsets(human: serde_json::Value) -> serde_json::Value {
    serde_json::json!([{"id": "nec", "subsets": {"human": human}}])
}

#[test]
fn the_metric_gate_refuses_a_baseline_it_could_never_fail() {
    let dir = tempfile::tempdir().unwrap();
    let good = subsets(serde_json::json!({"clips": 40, "mpjpe": 0.2, "repeats": 20}));
    let file = |name: &str, text: String| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let against = file("m.json", metrics(good.clone(), "test", 40));
    let ok = file("ok.json", metrics(good.clone(), "test", 40));
    uvu(&["eval", "--check", &ok, "--against", &against]);
    let cases = [
        ("empty.json", "{}".to_string(), "not a metrics.json"),
        (
            "none.json",
            metrics(serde_json::json!([]), "test", 40),
            "no metric",
        ),
        (
            "nulls.json",
            metrics(subsets(serde_json::json!({"clips": 40})), "test", 40),
            "no metric",
        ),
        (
            "repeats.json",
            metrics(
                subsets(serde_json::json!({"clips": 40, "mpjpe": 0.2, "repeats": 5})),
                "test",
                40,
            ),
            "the repeat count differs",
        ),
        (
            "split.json",
            metrics(good.clone(), "all", 40),
            "the split differs",
        ),
        (
            "data.json",
            metrics(good.clone(), "test", 40).replace("out/dev", "out/samples"),
            "the data folder differs",
        ),
        (
            "clips.json",
            metrics(good.clone(), "test", 41),
            "the clip count differs",
        ),
    ];
    for (name, text, needle) in cases {
        let baseline = file(name, text);
        fails(
            &["eval", "--check", &baseline, "--against", &against],
            1,
            &[needle],
        );
    }
}

/// Values no numeric flag takes (some are in range for one flag and not another).
const BAD_VALUES: &[&str] = &[
    "0",
    "-1",
    "-5",
    "1e9",
    "nan",
    "inf",
    "-inf",
    "x",
    "",
    "99999999999999999999",
    "1/0",
    "0.5",
];

/// Every subcommand with every numeric flag set to every bad value, and with its file
/// arguments replaced by bad files: no panic, no abort, exit 2 (a usage error naming the
/// flag) or 1 (an input error naming a file or the flag), never a success that writes.
#[test]
fn every_subcommand_refuses_bad_values_and_bad_files_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).display().to_string();
    let missing = d("missing");
    let fifo = dir.path().join("fifo.bvh");
    mkfifo(&fifo);
    let empty = d("empty.bvh");
    std::fs::write(&empty, "").unwrap();
    let (out_bvh, out_json, out_dir) = (d("o.bvh"), d("o.json"), d("odir"));
    let walk = sample(WALK);
    // Each command with its numeric flags; `missing` makes a valid number end fast in an
    // input error.
    let numeric: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (vec!["convert", &missing, "-o", &out_bvh], vec!["--fps"]),
        (
            vec![
                "build", "--source", "bvh", "--input", &missing, "--out", &out_dir,
            ],
            vec!["--jobs", "--shard", "--chunk-files"],
        ),
        (
            vec!["augment", "--data", &missing, "--out", &out_dir, "--mirror"],
            vec!["--rest-pose", "--topology", "--seed", "--jobs"],
        ),
        (
            vec!["tokenize", &missing, "-o", &out_json],
            vec!["--threads"],
        ),
        (
            vec!["decode", &missing, "--skeleton", &walk, "-o", &out_bvh],
            vec!["--threads"],
        ),
        (
            vec!["transfer", &missing, "--to", &walk, "-o", &out_bvh],
            vec!["--threads"],
        ),
        (
            vec!["reconstruct", &missing, "-o", &out_bvh],
            vec!["--threads"],
        ),
        (
            vec!["eval", "--data", &missing, "-o", &out_json],
            vec!["--repeats", "--tolerance", "--threads"],
        ),
        (
            vec!["eval", "--check", &missing, "--against", &missing],
            vec!["--tolerance"],
        ),
    ];
    let mut runs = 0;
    for (base, flags) in &numeric {
        for flag in flags {
            for value in BAD_VALUES {
                let mut args = base.clone();
                args.extend([flag, value]);
                check_clean_failure(&args, &[flag, &missing]);
                runs += 1;
            }
        }
    }
    // Each command with each of its file arguments bad.
    let bad_files = [missing.as_str(), s(&fifo), empty.as_str(), "/dev/zero", "/"];
    for bad in bad_files {
        let commands: Vec<Vec<&str>> = vec![
            vec!["info", bad],
            vec!["convert", bad, "-o", &out_bvh],
            vec![
                "build", "--source", "bvh", "--input", bad, "--out", &out_dir,
            ],
            vec!["merge", "--data", bad, "--out", &out_dir],
            vec!["stats", "--data", bad],
            vec!["export", "--data", bad, "--clip", "x", "-o", &out_bvh],
            vec!["augment", "--data", bad, "--out", &out_dir, "--mirror"],
            vec!["tokenize", bad, "-o", &out_json],
            vec!["decode", bad, "--skeleton", &walk, "-o", &out_bvh],
            vec!["transfer", &walk, "--to", bad, "-o", &out_bvh],
            vec!["reconstruct", bad, "-o", &out_bvh],
            vec!["eval", "--data", bad, "-o", &out_json],
            vec!["eval", "--check", bad, "--against", bad],
            vec!["convert", &walk, "-o", bad],
            vec!["passes", "--explain", bad],
        ];
        for args in &commands {
            check_clean_failure(args, &[bad]);
            runs += 1;
        }
    }
    assert!(runs > 250, "{runs} runs");
    assert!(!Path::new(&out_dir).exists() && !Path::new(&out_bvh).exists());
}

/// `uvu args` fails with exit 2 naming the flag, or exit 1 naming one of `named`.
fn check_clean_failure(args: &[&str], named: &[&str]) {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr);
    let code = out.status.code();
    assert!(
        matches!(code, Some(1 | 2)),
        "uvu {args:?}: exit {code:?} (a signal when None): {err}"
    );
    assert!(!err.contains("panicked"), "uvu {args:?}: {err}");
    let flag = args.iter().rev().nth(1).copied().unwrap_or_default();
    let names = if code == Some(2) {
        err.contains(flag) || named.iter().any(|n| err.contains(n))
    } else {
        named.iter().any(|n| !n.is_empty() && err.contains(n)) || err.contains(flag)
    };
    assert!(
        names,
        "uvu {args:?}: the error names neither the flag nor the file: {err}"
    );
}

#[test]
fn merge_joins_datasets_of_other_sources_and_their_augmentations() {
    let dir = tempfile::tempdir().unwrap();
    let raw = raw_folder(dir.path());
    let ds = dir.path().join("ds");
    assert!(build(&raw, &ds, &[]).status.success());
    let aug = dir.path().join("aug");
    uvu(&[
        "augment",
        "--data",
        s(&ds),
        "--out",
        s(&aug),
        "--mirror",
        "--json",
    ]);
    let zoo = dir.path().join("zoo");
    std::fs::create_dir_all(zoo.join("Human")).unwrap();
    std::fs::copy(
        common::sample("cmu_07_12_brisk_walk.bvh"),
        zoo.join("Human/brisk.bvh"),
    )
    .unwrap();
    let tb = dir.path().join("tb");
    uvu(&[
        "build",
        "--source",
        "truebones",
        "--input",
        s(&zoo),
        "--out",
        s(&tb),
    ]);
    let all = dir.path().join("all");
    let out = uvu(&[
        "merge",
        "--data",
        s(&ds),
        "--data",
        s(&aug),
        "--data",
        s(&tb),
        "--out",
        s(&all),
        "--json",
    ]);
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let parts = [&ds, &aug, &tb].map(|d| common::motions(d).len());
    assert_eq!(summary["clips"], parts.iter().sum::<usize>(), "{summary}");
    let rows = common::motions(&all);
    assert_eq!(rows.len(), parts.iter().sum::<usize>());
    assert!(rows.iter().any(|r| r.augmented_from.is_some()));
    assert!(rows.iter().any(|r| r.source == "truebones"));
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(all.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["joined"].as_array().unwrap().len(), 3);
    assert_eq!(manifest["source"], "bvh+truebones");
    uvu(&["stats", "--data", s(&all)]);
    // The same dataset twice: every clip of the second is a duplicate of the first.
    let twice = dir.path().join("twice");
    let out = uvu(&[
        "merge",
        "--data",
        s(&ds),
        "--data",
        s(&ds),
        "--out",
        s(&twice),
        "--json",
    ]);
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["clips"], parts[0]);
    let dedupe = &summary["rejects_by_reason"]["dedupe"];
    assert_eq!(
        dedupe
            .as_object()
            .unwrap()
            .values()
            .map(|v| v.as_u64().unwrap())
            .sum::<u64>(),
        parts[0] as u64
    );
}
