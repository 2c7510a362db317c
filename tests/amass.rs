//! AMASS npz reading and the HumanML3D build, on synthetic npz files that NumPy writes in
//! the test (tests/amass_npz.py: AMASS's keys, shapes and dtypes; AMASS itself may not be
//! redistributed), checked against an independent NumPy/SciPy forward kinematics.
//! Python with numpy and scipy comes from the project's venv (`.venv`, made by .ci/run)
//! or `UVU_PYTHON`.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use uvu::ingest::amass;

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/amass_npz.py")
}

fn run_ok(cmd: &mut Command) -> Output {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The synthetic files of tests/amass_npz.py in a temp folder.
fn synthetic() -> Option<(tempfile::TempDir, PathBuf)> {
    let python = common::python(&["numpy", "scipy"])?;
    let dir = tempfile::tempdir().unwrap();
    run_ok(
        Command::new(&python)
            .arg(script())
            .arg("write")
            .arg(dir.path()),
    );
    Some((dir, python))
}

fn uvu() -> Command {
    Command::new(env!("CARGO_BIN_EXE_uvu"))
}

#[test]
fn both_gender_encodings_smplx_and_float32_read() {
    let Some((dir, _)) = synthetic() else {
        return;
    };
    let read = |name: &str| {
        let path = dir.path().join(name);
        amass::parse(&std::fs::read(&path).unwrap(), name).unwrap()
    };
    let u6 = read("smplh_u6.npz");
    assert_eq!(
        (u6.gender.as_str(), u6.pose_dim, u6.frames()),
        ("male", 156, 600)
    );
    assert_eq!((u6.fps, u6.betas.len()), (120.0, 16));
    let s6 = read("smplh_s6.npz");
    assert_eq!(s6.gender, "female");
    assert_eq!(
        s6.poses, u6.poses,
        "stored and deflated members read the same"
    );
    let x = read("smplx.npz");
    assert_eq!((x.pose_dim, x.fps, x.model()), (165, 60.0, "SMPL-X"));
    assert_eq!(x.gender, "neutral");
    let f32s = read("float32.npz");
    let widest = f32s
        .poses
        .iter()
        .zip(&u6.poses)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(widest > 0.0 && widest < 1e-6, "{widest}");
}

#[test]
fn bad_files_are_errors_that_name_the_file_and_the_key() {
    let Some((dir, _)) = synthetic() else {
        return;
    };
    for (name, key, what) in [
        ("missing_trans.npz", "trans", "missing"),
        ("wrong_shape.npz", "poses", "shape [600, 100]"),
        (
            "nan.npz",
            "poses",
            "non-finite value NaN at row 7, column 5",
        ),
    ] {
        let out = uvu()
            .arg("info")
            .arg(dir.path().join(name))
            .output()
            .unwrap();
        assert!(!out.status.success(), "{name}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(name) && err.contains(&format!("key `{key}`")) && err.contains(what),
            "{name}: {err}"
        );
    }
    let text = dir.path().join("not_a_zip.npz");
    std::fs::write(&text, "hello").unwrap();
    let out = uvu().arg("info").arg(&text).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("not an npz (zip) archive"));
}

#[test]
fn info_and_convert_read_npz() {
    let Some((dir, _)) = synthetic() else {
        return;
    };
    let npz = dir.path().join("smplh_u6.npz");
    let out = run_ok(uvu().arg("info").arg(&npz).arg("--json"));
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["format"], "npz");
    assert_eq!(info["joints"], 22);
    assert_eq!(info["frames"], 600);
    assert_eq!(info["fps"], 120.0);
    assert_eq!(info["parents"][0], -1);
    let bvh = dir.path().join("out.bvh");
    run_ok(uvu().arg("convert").arg(&npz).arg("-o").arg(&bvh));
    let back = uvu::ingest::bvh::read_file(&bvh).unwrap().motion;
    assert_eq!((back.frames, back.fps_nominal()), (600, 120.0));
    run_ok(
        uvu()
            .arg("convert")
            .arg(&npz)
            .arg("-o")
            .arg(&bvh)
            .args(["--fps", "20", "--force"]),
    );
    let back = uvu::ingest::bvh::read_file(&bvh).unwrap().motion;
    assert_eq!((back.frames, back.fps_nominal()), (100, 20.0));
    // The written BVH has the same world positions as the npz read directly.
    let (direct, _) = amass::read_file(&npz, Some(20.0)).unwrap();
    let by_name = |m: &uvu::Motion, t: usize, name: &str| {
        let j = m.skeleton.names.iter().position(|n| n == name).unwrap();
        m.world().1[t * m.skeleton.len() + j]
    };
    for name in ["LeftHand", "RightToe", "Head"] {
        let d = by_name(&direct, 57, name).distance(by_name(&back, 57, name));
        assert!(d < 1e-9, "{name}: {d}");
    }
}

/// A HumanML3D folder: index.csv, amass/, texts/, split files, written by the test.
struct Folder {
    dir: tempfile::TempDir,
    python: PathBuf,
}

fn humanml3d_folder() -> Option<Folder> {
    let (npz, python) = synthetic()?;
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let amass = root.join("amass");
    for (from, to) in [
        ("smplh_u6.npz", "KIT/3/walk_poses.npz"),
        ("smplx.npz", "MPI_HDM05/dg/jump_poses.npz"),
        ("float32.npz", "CMU/01/unlisted_poses.npz"),
        ("nan.npz", "CMU/01/broken_poses.npz"),
    ] {
        std::fs::create_dir_all(amass.join(to).parent().unwrap()).unwrap();
        std::fs::copy(npz.path().join(from), amass.join(to)).unwrap();
    }
    // walk: 600 frames at 120 fps = 100 at 20 fps; jump: 300 at 60 fps = 100 at 20 fps,
    // of which MPI_HDM05 drops the first 60.
    std::fs::write(
        root.join("index.csv"),
        "source_path,start_frame,end_frame,new_name\n\
         ./pose_data/KIT/3/walk_poses.npy,10,80,000000.npy\n\
         ./pose_data/KIT/3/walk_poses.npy,0,-1,000001.npy\n\
         ./pose_data/MPI_HDM05/dg/jump_poses.npy,5,200,000002.npy\n\
         ./pose_data/humanact12/humanact12/P01G01R01F0001T0064A0101.npy,0,-1,000003.npy\n\
         ./pose_data/KIT/9/absent_poses.npy,0,50,000004.npy\n\
         ./pose_data/KIT/3/walk_poses.npy,95,300,000005.npy\n\
         ./pose_data/KIT/3/walk_poses.npy,120,200,000006.npy\n\
         ./pose_data/KIT/3/walk_poses.npy,0,40,000007.npy\n\
         ./pose_data/CMU/01/broken_poses.npy,0,40,000008.npy\n",
    )
    .unwrap();
    std::fs::write(
        root.join("train.txt"),
        "000000\nM000000\n000002\nM000002\n000003\nM000003\n000004\nM000004\n",
    )
    .unwrap();
    std::fs::write(root.join("val.txt"), "000005\nM000005\n000006\nM000006\n").unwrap();
    std::fs::write(root.join("test.txt"), "000001\nM000001\n000008\nM000008\n").unwrap();
    let texts = root.join("texts");
    std::fs::create_dir_all(&texts).unwrap();
    std::fs::write(
        texts.join("000001.txt"),
        "a person walks forward.#a/DET person/NOUN walk/VERB forward/ADV#0.0#0.0\n\
         the person raises the left hand.#the/DET person/NOUN raise/VERB#0.5#1.5\n\
         then turns right.#then/ADV turn/VERB right/ADV#3.0#4.5\n",
    )
    .unwrap();
    // A small window, so that one clip has several and the sub-range captions matter.
    std::fs::write(
        root.join("pipeline.toml"),
        uvu::clean::config::BUILTIN_HUMANML3D.replace("window = 200", "window = 40"),
    )
    .unwrap();
    Some(Folder { dir, python })
}

fn build(folder: &Folder, out: &Path) -> serde_json::Value {
    let root = folder.dir.path();
    let built = run_ok(
        uvu()
            .args(["build", "--source", "humanml3d", "--input"])
            .arg(root)
            .arg("--pipeline")
            .arg(root.join("pipeline.toml"))
            .arg("--out")
            .arg(out)
            .arg("--json"),
    );
    serde_json::from_slice(&built.stdout).unwrap()
}

fn motions(out: &Path) -> Vec<uvu::dataset::shards::MotionRow> {
    let mut rows = Vec::new();
    for shard in uvu::dataset::motion_shards(out).unwrap() {
        rows.extend(uvu::dataset::shards::read_motions(&shard).unwrap());
    }
    rows
}

#[test]
fn a_synthetic_amass_clip_matches_scipy_forward_kinematics() {
    let Some(folder) = humanml3d_folder() else {
        return;
    };
    let out = tempfile::tempdir().unwrap();
    build(&folder, out.path());
    let rows = motions(out.path());
    let root = folder.dir.path();
    // 000000: walk frames 10..80 at 20 fps (every 6th of 120 fps), windows of 40: 40 + 30.
    // 000002: jump, after HDM05's 60-frame trim 40 frames are left, 5.. gives 35.
    for (id, npz, step, first, frames) in [
        (
            "humanml3d/000000#0",
            "amass/KIT/3/walk_poses.npz",
            6,
            10,
            40,
        ),
        (
            "humanml3d/000000#1",
            "amass/KIT/3/walk_poses.npz",
            6,
            50,
            30,
        ),
        (
            "humanml3d/000002#0",
            "amass/MPI_HDM05/dg/jump_poses.npz",
            3,
            65,
            35,
        ),
        (
            "humanml3d/M000000#1",
            "amass/KIT/3/walk_poses.npz",
            6,
            50,
            30,
        ),
    ] {
        let row = rows
            .iter()
            .find(|r| r.id == id)
            .unwrap_or_else(|| panic!("{id}"));
        assert_eq!(
            (row.frames, row.joints, row.fps),
            (frames, 22, 20.0),
            "{id}"
        );
        assert_eq!(row.raw_start_frame, first * step, "{id}");
        assert_eq!(row.raw_path, npz);
        let motion = uvu::dataset::export_clip(out.path(), id, false).unwrap();
        let positions: Vec<Vec<[f64; 3]>> = motion
            .world()
            .1
            .chunks(22)
            .map(|f| f.iter().map(|p| p.to_array()).collect())
            .collect();
        let check = serde_json::json!({
            "npz": root.join(npz),
            "step": step,
            "first": first,
            "frames": frames,
            "names": motion.skeleton.names,
            "positions": positions,
            "tolerance": 1e-5,
            "mirrored": id.contains("/M"),
        });
        let path = out.path().join("check.json");
        std::fs::write(&path, check.to_string()).unwrap();
        let fk = run_ok(
            Command::new(&folder.python)
                .arg(script())
                .arg("fk")
                .arg(&path),
        );
        eprintln!("{id}: {}", String::from_utf8_lossy(&fk.stdout).trim());
    }
}

#[test]
fn every_index_row_and_npz_is_accounted_for() {
    let Some(folder) = humanml3d_folder() else {
        return;
    };
    let out = tempfile::tempdir().unwrap();
    let summary = build(&folder, out.path());
    let rows = motions(out.path());
    let rejects = uvu::dataset::shards::read_rejects(&out.path().join("rejects.parquet")).unwrap();
    let rejected = |name: &str| -> Vec<String> {
        rejects
            .iter()
            .filter(|r| r.reason.starts_with(&format!("{name}: ")))
            .map(|r| format!("{} {}", r.stage, r.reason))
            .collect()
    };
    let clip_ids = |name: &str| -> Vec<&str> {
        rows.iter()
            .filter(|r| r.id.starts_with(&format!("humanml3d/{name}#")))
            .map(|r| r.id.as_str())
            .collect()
    };
    for (name, clips, reject) in [
        ("000000", 2, ""),
        ("000001", 3, ""),
        ("000002", 1, ""),
        ("000003", 0, "read 000003: not an AMASS file"),
        ("000004", 0, "read 000004: amass/KIT/9/absent_poses.npz:"),
        ("000005", 0, "window 000005: too short: 5 frames"),
        (
            "000006",
            0,
            "index 000006: frames 120..200 select nothing of 100 frames",
        ),
        ("000007", 0, "split 000007: not in HumanML3D's split files"),
        (
            "000008",
            0,
            "read 000008: amass/CMU/01/broken_poses.npz: key `poses`: non-finite",
        ),
    ] {
        assert_eq!(clip_ids(name).len(), clips, "{name}: {:?}", clip_ids(name));
        let why = rejected(name);
        if reject.is_empty() {
            assert!(why.is_empty(), "{name}: {why:?}");
        } else {
            assert!(
                why.len() == 1 && why[0].starts_with(reject),
                "{name}: {why:?}"
            );
        }
    }
    let unlisted: Vec<&uvu::dataset::shards::RejectRow> = rejects
        .iter()
        .filter(|r| r.raw_path == "amass/CMU/01/unlisted_poses.npz")
        .collect();
    assert_eq!(unlisted.len(), 1);
    assert_eq!(
        (unlisted[0].stage.as_str(), unlisted[0].reason.as_str()),
        ("index", "not in index.csv")
    );
    // Inputs: 4 npz found + the absent one + the HumanAct12 row's path.
    assert_eq!(summary["inputs"], 6);
    let split = |id: &str| rows.iter().find(|r| r.id == id).unwrap().split.clone();
    assert_eq!(split("humanml3d/000000#0"), "train");
    assert_eq!(split("humanml3d/000001#2"), "test");
    // Captions: the whole-clip one on every window, sub-ranges where they overlap
    // (0.5..1.5 s = frames 10..30: window 0; 3.0..4.5 s = frames 60..90: window 1 and 2).
    let texts = |id: &str| rows.iter().find(|r| r.id == id).unwrap().texts.clone();
    assert_eq!(
        texts("humanml3d/000001#0"),
        [
            "a person walks forward.",
            "the person raises the left hand."
        ]
    );
    assert_eq!(
        texts("humanml3d/000001#1"),
        ["a person walks forward.", "then turns right."]
    );
    assert_eq!(
        texts("humanml3d/000001#2"),
        ["a person walks forward.", "then turns right."]
    );
    assert!(texts("humanml3d/000000#0").is_empty());
    // Mirrored copies: every clip has one, in the split the split files give it, with
    // the captions' sides swapped (no M caption file here).
    for name in ["000000", "000001", "000002"] {
        assert_eq!(
            clip_ids(&format!("M{name}")).len(),
            clip_ids(name).len(),
            "M{name}"
        );
    }
    assert_eq!(clip_ids("M000007").len(), 0);
    assert_eq!(split("humanml3d/M000000#0"), "train");
    assert_eq!(split("humanml3d/M000001#0"), "test");
    assert_eq!(
        texts("humanml3d/M000001#0"),
        [
            "a person walks forward.",
            "the person raises the right hand."
        ]
    );
    assert_eq!(
        texts("humanml3d/M000001#1"),
        ["a person walks forward.", "then turns left."]
    );
}

/// `uvu export --format humanml3d` of a build of `folder` (`window` frames per window)
/// into a new temp folder, with `args`; the manifest.
fn export_humanml3d(
    folder: &Path,
    window: usize,
    args: &[&str],
) -> (tempfile::TempDir, serde_json::Value) {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = dir.path().join("pipeline.toml");
    std::fs::write(
        &pipeline,
        uvu::clean::config::BUILTIN_HUMANML3D
            .replace("window = 200", &format!("window = {window}")),
    )
    .unwrap();
    run_ok(
        uvu()
            .args(["build", "--source", "humanml3d", "--input"])
            .arg(folder)
            .arg("--pipeline")
            .arg(&pipeline)
            .arg("--out")
            .arg(dir.path().join("ds")),
    );
    let out = run_ok(
        uvu()
            .args(["export", "--format", "humanml3d", "--json", "--data"])
            .arg(dir.path().join("ds"))
            .arg("--out")
            .arg(dir.path().join("h3d"))
            .args(args),
    );
    let manifest = serde_json::from_slice(&out.stdout).unwrap();
    (dir, manifest)
}

/// tests/humanml3d_reference.py compare: the export in `dir` against the fixture.
fn compare_with_reference(python: &Path, dir: &Path, extra: &[&str]) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = run_ok(
        Command::new(python)
            .arg(root.join("tests/humanml3d_reference.py"))
            .arg("compare")
            .arg(dir.join("h3d"))
            .arg(root.join("tests/fixtures/humanml3d_reference.npz"))
            .arg("1e-6")
            .args(extra),
    );
    eprintln!("{}", String::from_utf8_lossy(&out.stdout));
}

#[test]
fn humanml3d_export_equals_humanml3d_own_notebooks() {
    let Some(python) = common::python(&["numpy", "scipy"]) else {
        return;
    };
    let input = tempfile::tempdir().unwrap();
    run_ok(
        Command::new(&python)
            .arg(script())
            .arg("formulas")
            .arg(input.path()),
    );
    // The fixture: HumanML3D's motion_representation.ipynb and cal_mean_variance.ipynb run
    // on this folder (tests/humanml3d_reference.py make; see its doc for the command).
    let (dir, m) = export_humanml3d(input.path(), 200, &[]);
    assert_eq!(m["clips"], 6, "{m}");
    assert_eq!(m["splits"], serde_json::json!({"test": 2, "train": 4}));
    assert_eq!(m["mean_std_over"], "train");
    assert_eq!(m["mean_std_rows"], 2 * (59 + 29));
    assert_eq!(
        m["texts"],
        serde_json::json!({"from_input": 2, "from_dataset": 0, "none": 4})
    );
    compare_with_reference(&python, dir.path(), &[]);
    let h3d = dir.path().join("h3d");
    let read = |f: &str| std::fs::read_to_string(h3d.join(f)).unwrap();
    assert_eq!(read("train.txt"), "000000\n000001\nM000000\nM000001\n");
    assert_eq!(read("test.txt"), "000002\nM000002\n");
    assert_eq!(read("val.txt"), "");
    let mirrored = read("texts/M000000.txt");
    assert!(
        mirrored.starts_with("a person walks forward and turns right.#")
            && mirrored.contains("swings the left arm.#someone/PRON swing/VERB the/DET left/ADJ"),
        "{mirrored}"
    );
    // The same folder again: refused without --force, replaced with it.
    let again = |force: bool| {
        uvu()
            .args(["export", "--format", "humanml3d", "--data"])
            .arg(dir.path().join("ds"))
            .arg("--out")
            .arg(&h3d)
            .args(if force { &["--force"][..] } else { &[] })
            .output()
            .unwrap()
    };
    let refused = again(false);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--force"));
    assert!(again(true).status.success());
    // Without the input folder's texts, the dataset's: each caption once, tagged word/OTHER.
    let empty = tempfile::tempdir().unwrap();
    let (bare, m) = export_humanml3d(
        input.path(),
        30,
        &["--input", empty.path().to_str().unwrap()],
    );
    assert_eq!(
        m["texts"],
        serde_json::json!({"from_input": 0, "from_dataset": 2, "none": 4})
    );
    let text = std::fs::read_to_string(bare.path().join("h3d/texts/000000.txt")).unwrap();
    assert_eq!(text.lines().count(), 2, "{text}");
    assert!(
        text.starts_with("a person walks forward and turns left.#a/OTHER person/OTHER"),
        "{text}"
    );
    // Windows are joined back: a build cut into 30-frame windows exports 000000 (60
    // frames: two windows) and 000001 (30: one) as the whole-clip build does.
    let (windowed, _) = export_humanml3d(input.path(), 30, &[]);
    compare_with_reference(&python, windowed.path(), &["000000", "M000000", "000001"]);
    // --fix-stride: the 50 fps file at exactly 20 fps from the raw file, as the
    // reference computes the features of positions interpolated at those times.
    let (exact, m) = export_humanml3d(input.path(), 200, &["--fix-stride"]);
    assert_eq!(m["stride"], "exact");
    assert_eq!(m["resampled"], serde_json::json!(["000002", "M000002"]));
    compare_with_reference(&python, exact.path(), &["--fix-stride"]);
}
