//! The model commands (issue 7) on the shipped models: tokenize / decode / transfer /
//! reconstruct on the bundled samples, eval and eval --check on a dataset built from them.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{uvu, uvu_fails};
use serde_json::Value;
use uvu::model::{ModelInfo, TextEncoder, Tokenizer, text};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn sample(name: &str) -> String {
    root().join("samples").join(name).display().to_string()
}

fn model(name: &str) -> PathBuf {
    root().join("models").join(name)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn json_of(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn info(path: &Path) -> Value {
    serde_json::from_slice(&uvu(&["info", s(path), "--json"]).stdout).unwrap()
}

const WALK: &str = "cmu_02_01_walk.bvh";
const DOG: &str = "labrador_walkrun_007_first120.bvh";

#[test]
fn tokenize_writes_codes_and_decode_puts_them_on_a_skeleton() {
    let dir = tempfile::tempdir().unwrap();
    let codes = dir.path().join("codes.json");
    // No --model: the shipped default NEC tokenizer.
    uvu(&["tokenize", &sample(WALK), "-o", s(&codes)]);
    let c = json_of(&codes);
    let nec = ModelInfo::load(&model("nec-rvq6")).unwrap();
    let q = nec.quantizer.as_ref().unwrap();
    let (frames, r) = (
        c["frames"].as_u64().unwrap() as usize,
        nec.downsample.unwrap(),
    );
    assert_eq!(c["model"], "nec-rvq6");
    assert_eq!(c["fps"], 30.0);
    assert_eq!(c["downsample"], r);
    assert_eq!(c["start_position"].as_array().unwrap().len(), 3);
    let rows = c["codes"].as_array().unwrap();
    assert_eq!(rows.len(), frames.div_ceil(r));
    for row in rows {
        let row = row.as_array().unwrap();
        assert_eq!(row.len(), q.depth);
        assert!(
            row.iter()
                .all(|v| (v.as_u64().unwrap() as usize) < q.codebook_size)
        );
    }
    // Decoded onto the dog: its names, frames and fps from the codes.
    let out = dir.path().join("dog.bvh");
    uvu(&[
        "decode",
        s(&codes),
        "--skeleton",
        &sample(DOG),
        "-o",
        s(&out),
    ]);
    let got = info(&out);
    let dog = info(Path::new(&sample(DOG)));
    assert_eq!(got["frames"], frames);
    assert_eq!(got["fps"], 30.0);
    let dog_names = dog["names"].as_array().unwrap();
    assert!(
        got["names"]
            .as_array()
            .unwrap()
            .iter()
            .all(|n| dog_names.contains(n))
    );
    // Its diameter is the dog's, within the cleaning's dropped joints.
    let ratio = got["diameter"].as_f64().unwrap() / dog["diameter"].as_f64().unwrap();
    assert!((0.5..=1.0 + 1e-9).contains(&ratio), "{ratio}");
}

/// `samples/blender_cmu_02_01.glb` without its animations: a rigged character at rest.
fn still_glb(path: &Path) {
    let glb = std::fs::read(root().join("samples/blender_cmu_02_01.glb")).unwrap();
    let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let mut json: Value = serde_json::from_slice(&glb[20..20 + json_len]).unwrap();
    json.as_object_mut().unwrap().remove("animations");
    let mut text = json.to_string().into_bytes();
    while !text.len().is_multiple_of(4) {
        text.push(b' ');
    }
    let bin = &glb[20 + json_len..];
    let mut out = Vec::new();
    out.extend_from_slice(&glb[..8]);
    out.extend_from_slice(&((12 + 8 + text.len() + bin.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&text);
    out.extend_from_slice(bin);
    std::fs::write(path, out).unwrap();
}

/// Issue 16: a target without animation (a glTF skin at rest, a BVH of 0 or 1 frames) is
/// a target of transfer and decode: its rest pose is used.
#[test]
fn targets_without_animation_take_their_rest_pose() {
    let dir = tempfile::tempdir().unwrap();
    let glb = dir.path().join("still.glb");
    still_glb(&glb);
    let err = Command::new(env!("CARGO_BIN_EXE_uvu"))
        .args(["info", s(&glb)])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&err.stderr).contains("no animation"));
    let walk = std::fs::read_to_string(sample(WALK)).unwrap();
    let head = walk.split("MOTION").next().unwrap();
    let zero = dir.path().join("zero.bvh");
    std::fs::write(
        &zero,
        format!("{head}MOTION\nFrames: 0\nFrame Time: 0.0333333\n"),
    )
    .unwrap();
    let frames = info(Path::new(&sample(DOG)))["frames"].as_u64().unwrap();
    for (i, target) in [&glb, &zero].into_iter().enumerate() {
        let out = dir.path().join(format!("t{i}.bvh"));
        uvu(&["transfer", &sample(DOG), "--to", s(target), "-o", s(&out)]);
        let got = info(&out);
        assert_eq!(got["names"][0], info(Path::new(&sample(WALK)))["names"][0]);
        // The dog's frames, resampled to the tokenizer's 30 fps.
        let want =
            (frames as f64 * 30.0 / info(Path::new(&sample(DOG)))["fps"].as_f64().unwrap()).round();
        assert!(
            (got["frames"].as_f64().unwrap() - want).abs() <= 4.0,
            "{got}"
        );
    }
}

/// Issue 16: decode refuses codes another model made, or of another depth or codebook.
#[test]
fn decode_refuses_codes_the_model_did_not_make() {
    let dir = tempfile::tempdir().unwrap();
    let codes = dir.path().join("codes.json");
    uvu(&["tokenize", &sample(WALK), "-o", s(&codes)]);
    let decode = |codes: &Path, model_dir: &str| {
        let out = Command::new(env!("CARGO_BIN_EXE_uvu"))
            .args([
                "decode",
                s(codes),
                "--skeleton",
                &sample(DOG),
                "--model",
                model_dir,
            ])
            .args(["-o", s(&dir.path().join("x.bvh"))])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1));
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let err = decode(&codes, s(&model("zeropad-rvq6")));
    assert!(err.contains("made by model \"nec-rvq6\""), "{err}");
    let mut c = json_of(&codes);
    let nec = s(&model("nec-rvq6")).to_string();
    for (edit, says) in [
        (serde_json::json!([[1, 2]]), "layers per step"),
        (
            serde_json::json!([[1_000_000, 0, 0, 0, 0, 0]]),
            "outside model nec-rvq6's codebook",
        ),
    ] {
        c["codes"] = edit;
        c["frames"] = 1.into();
        let bad = dir.path().join("bad.json");
        std::fs::write(&bad, c.to_string()).unwrap();
        let err = decode(&bad, &nec);
        assert!(err.contains(says) && err.contains("bad.json"), "{err}");
    }
}

#[test]
fn reconstruct_prints_what_the_library_computes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("walk.bvh");
    let printed = uvu(&[
        "reconstruct",
        &sample(WALK),
        "-o",
        s(&out),
        "--model",
        s(&model("nec-rvq6")),
        "--json",
    ]);
    let printed: Value = serde_json::from_slice(&printed.stdout).unwrap();
    let mut text = TextEncoder::load(&text::default_dir(), 1).unwrap();
    let p = uvu::tokenize::prepare(Path::new(&sample(WALK)), None, &mut text).unwrap();
    let mut tok = Tokenizer::load(&model("nec-rvq6"), 1).unwrap();
    let (theta, e) = uvu::tokenize::reconstruct(&mut tok, &p).unwrap();
    for (k, v) in [
        ("mpjpe", e.mpjpe),
        ("mpjpe_nt", e.mpjpe_nt),
        ("geodist_deg", e.geodist_deg),
    ] {
        let x = printed[k].as_f64().unwrap();
        assert!(
            v.is_finite() && (x - v).abs() <= 1e-6 * v.abs().max(1e-9),
            "{k}: {x} vs {v}"
        );
    }
    // The written file is that Theta on the input's skeleton, in the input's units.
    let back = uvu::ingest::bvh::read_file(&out).unwrap().motion;
    let want = uvu::tokenize::motion_on(&p, &theta, 30.0, false);
    assert_eq!(back.frames, p.theta.frames);
    assert!(uvu::features::max_position_error(&back, &want) < 1e-6 * p.clip.diameter_raw);
    // Its world positions over the input's diameter give back the errors' own positions.
    let pos = uvu::metrics::positions(
        &p.clip.parents,
        &p.clip.offsets,
        &theta,
        theta.start_position,
        true,
    );
    let (_, world) = back.world();
    let worst = pos
        .iter()
        .zip(&world)
        .map(|(a, b)| a.distance(*b / p.clip.diameter_raw))
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "{worst}");
}

#[test]
fn transfer_is_tokenize_then_decode_onto_the_target() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("walk_on_dog.bvh");
    uvu(&[
        "transfer",
        &sample(WALK),
        "--to",
        &sample(DOG),
        "-o",
        s(&out),
    ]);
    let codes = dir.path().join("codes.json");
    uvu(&["tokenize", &sample(WALK), "-o", s(&codes)]);
    let decoded = dir.path().join("decoded.bvh");
    uvu(&[
        "decode",
        s(&codes),
        "--skeleton",
        &sample(DOG),
        "-o",
        s(&decoded),
    ]);
    // The same motion (CODES.json's start position is parsed back to within an ulp).
    let a = uvu::ingest::bvh::read_file(&out).unwrap().motion;
    let b = uvu::ingest::bvh::read_file(&decoded).unwrap().motion;
    assert_eq!(a.skeleton, b.skeleton);
    let d = uvu::features::max_position_error(&a, &b);
    assert!(d < 1e-9 * a.skeleton.diameter(), "{d}");
    let got = info(&out);
    assert_eq!(got["frames"], json_of(&codes)["frames"]);
    assert!(
        got["joints"].as_u64().unwrap() > 20,
        "the dog's skeleton: {got}"
    );
}

/// The samples built into a dataset folder.
fn samples_dataset(dir: &Path) -> PathBuf {
    let ds = dir.join("ds");
    uvu(&[
        "build",
        "--source",
        "bvh",
        "--input",
        s(&root().join("samples")),
        "--out",
        s(&ds),
        "--json",
    ]);
    ds
}

/// `uvu eval` of both shipped tokenizers on every clip of `ds`, 3 repeats, `threads`
/// tokenizer copies side by side.
fn eval_both(ds: &Path, out: &Path, threads: &str) -> std::process::Output {
    let (nec, zeropad) = (model("nec-rvq6"), model("zeropad-rvq6"));
    uvu(&[
        "eval",
        "--data",
        s(ds),
        "--split",
        "all",
        "--model",
        s(&nec),
        "--model",
        s(&zeropad),
        "-o",
        s(out),
        "--repeats",
        "3",
        "--threads",
        threads,
    ])
}

#[test]
fn eval_writes_metrics_json_and_check_catches_a_regression() {
    let dir = tempfile::tempdir().unwrap();
    let ds = samples_dataset(dir.path());
    let metrics = dir.path().join("metrics.json");
    let out = eval_both(&ds, &metrics, "2");
    let table = String::from_utf8(out.stdout).unwrap();
    assert!(table.starts_with("| subset | model |"), "{table}");
    assert!(table.contains("| nec-rvq6 |") && table.contains("| zeropad-rvq6 |"));
    let m = json_of(&metrics);
    let models = m["models"].as_array().unwrap();
    assert_eq!(models.len(), 2);
    assert_eq!(models[0]["variant"], "nec-rvq");
    assert_eq!(models[1]["variant"], "zeropad-rvq");
    for entry in models[0]["subsets"].as_object().unwrap().values() {
        for k in ["mpjpe", "mpjpe_nt", "geodist_deg"] {
            assert!(entry[k].as_f64().unwrap() >= 0.0, "{k}: {entry}");
            assert!(entry["ci95"][k].as_f64().is_some());
        }
        assert!(entry["clips"].as_u64().unwrap() > 0);
        // The samples have no text and fewer than 32 clips.
        assert!(entry["r_precision"].is_null() && entry["fid"].is_null());
        assert!(entry["note"].as_str().unwrap().contains("32"));
    }
    // The same run again, with one tokenizer instead of two side by side, gives the same
    // figures, and checks clean against the first.
    let again = dir.path().join("again.json");
    eval_both(&ds, &again, "1");
    let untimed = |v: &Value| -> Vec<Value> {
        let mut models = v["models"].as_array().unwrap().clone();
        for m in &mut models {
            assert!(m["timing"]["frames_per_second"].as_f64().unwrap() > 0.0);
            m.as_object_mut().unwrap().remove("timing");
        }
        models
    };
    assert_eq!(untimed(&json_of(&again)), untimed(&m));
    uvu(&["eval", "--check", s(&metrics), "--against", s(&again)]);
    // A baseline 10% better on one MPJPE makes --check fail and name it.
    let mut better = m.clone();
    let subset = better["models"][0]["subsets"]
        .as_object()
        .unwrap()
        .keys()
        .next()
        .unwrap()
        .clone();
    let mpjpe = &mut better["models"][0]["subsets"][&subset]["mpjpe"];
    *mpjpe = Value::from(mpjpe.as_f64().unwrap() * 0.9);
    let baseline = dir.path().join("baseline.json");
    std::fs::write(&baseline, better.to_string()).unwrap();
    let st = Command::new(env!("CARGO_BIN_EXE_uvu"))
        .args(["eval", "--check", s(&baseline), "--against", s(&metrics)])
        .output()
        .unwrap();
    assert!(!st.status.success());
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(err.contains(&format!("nec-rvq6 {subset} mpjpe")), "{err}");
    // Within the tolerance it passes.
    uvu(&[
        "eval",
        "--check",
        s(&baseline),
        "--against",
        s(&metrics),
        "--tolerance",
        "0.2",
    ]);
}

#[test]
fn bad_models_and_codes_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let run = uvu_fails;
    let out = dir.path().join("x.json");
    let err = run(&[
        "tokenize",
        &sample(WALK),
        "-o",
        s(&out),
        "--model",
        s(dir.path()),
    ]);
    assert!(err.contains("model.json"), "{err}");
    let err = run(&[
        "tokenize",
        &sample(WALK),
        "-o",
        s(&out),
        "--model",
        s(&model("evaluator")),
    ]);
    assert!(err.contains("not a tokenizer"), "{err}");
    let codes = dir.path().join("codes.json");
    std::fs::write(
        &codes,
        "{\n  \"model\": \"x\",\n  \"fps\": 30\n  \"frames\": 3}",
    )
    .unwrap();
    let err = run(&[
        "decode",
        s(&codes),
        "--skeleton",
        &sample(DOG),
        "-o",
        s(&dir.path().join("x.bvh")),
    ]);
    assert!(
        err.contains("codes.json") && err.contains("line 4"),
        "{err}"
    );
}

#[test]
fn eval_transfer_scores_every_topology_variant() {
    let dir = tempfile::tempdir().unwrap();
    let ds = samples_dataset(dir.path());
    let aug = dir.path().join("aug");
    uvu(&[
        "augment",
        "--data",
        s(&ds),
        "--out",
        s(&aug),
        "--topology",
        "2",
    ]);
    let metrics = dir.path().join("metrics.json");
    uvu(&[
        "eval",
        "--data",
        s(&ds),
        "--split",
        "all",
        "--model",
        s(&model("nec-rvq6")),
        "--transfer",
        s(&aug),
        "-o",
        s(&metrics),
        "--repeats",
        "1",
    ]);
    let m = json_of(&metrics);
    let t = &m["models"][0]["transfer"];
    let clips = common::motions(&ds).len();
    let variants = common::motions(&aug)
        .iter()
        .filter(|c| {
            c.augmentation
                .as_deref()
                .is_some_and(|a| a.contains("topology"))
        })
        .count();
    assert!(variants >= clips, "{variants} variants of {clips} clips");
    assert_eq!(t["pairs"], variants, "{t}");
    for key in ["mpjpe_shared", "accel_shared"] {
        let e = t[key].as_f64().unwrap();
        assert!(e.is_finite() && e > 0.0, "{key}: {t}");
    }
    let r = &t["distance_pearson_r"];
    assert!(
        r.is_null() || r.as_f64().unwrap().abs() <= 1.0 + 1e-12,
        "{t}"
    );
}

#[test]
fn build_writes_the_name_embeddings_of_the_canonical_names() {
    let dir = tempfile::tempdir().unwrap();
    let ds = samples_dataset(dir.path());
    let manifest = json_of(&ds.join("manifest.json"));
    assert_eq!(manifest["schema_version"], 2);
    let mut text = TextEncoder::load(&text::default_dir(), 1).unwrap();
    let skeletons = common::skeletons(&ds);
    assert!(!skeletons.is_empty());
    for s in skeletons.values() {
        let names: Vec<&str> = s.canonical_names.iter().map(String::as_str).collect();
        let want: Vec<f32> = text.encode(&names).unwrap().concat();
        assert_eq!(
            s.name_embeddings.len(),
            names.len() * text::DIM,
            "{}",
            s.skeleton
        );
        let worst = want
            .iter()
            .zip(&s.name_embeddings)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f32::max);
        assert!(worst < 1e-5, "{}: {worst}", s.skeleton);
    }
}

#[test]
fn uvu_device_picks_cpu_here_and_refuses_what_it_cannot_do() {
    // The PyPI onnxruntime wheel has no CUDA execution provider: auto runs on the CPU.
    assert_eq!(uvu::model::device().unwrap(), "cpu");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.json");
    for (value, says) in [
        ("cuda", "no CUDA execution provider"),
        ("gpu", "expected cpu, cuda or auto"),
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_uvu"))
            .args(["tokenize", &sample(WALK), "-o", s(&out)])
            .env("UVU_DEVICE", value)
            .output()
            .unwrap();
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(says) && !err.contains("install it with"),
            "{err}"
        );
    }
}

#[test]
fn build_maps_what_the_rules_cannot_by_the_nearest_phrase() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in");
    std::fs::create_dir(&input).unwrap();
    let text = std::fs::read_to_string(sample(WALK)).unwrap();
    let renamed = text
        .replace("JOINT LeftHandIndex1", "JOINT LeftFingerTip")
        .replace("JOINT RThumb", "JOINT RightArmor");
    std::fs::write(input.join("walk.bvh"), renamed).unwrap();
    let ds = dir.path().join("ds");
    uvu(&[
        "build",
        "--source",
        "bvh",
        "--input",
        s(&input),
        "--out",
        s(&ds),
        "--json",
    ]);
    let manifest = json_of(&ds.join("manifest.json"));
    let tip = &manifest["nearest_names"]["LeftFingerTip"];
    assert_eq!(
        (&tip["name"], &tip["phrase"]),
        (&"LeftFinger".into(), &"finger".into()),
        "{manifest}"
    );
    assert!(tip["similarity"].as_f64().unwrap() >= 0.82);
    assert_eq!(
        manifest["unmapped_names"],
        serde_json::json!({"RightArmor": 1})
    );
    let skeletons = common::skeletons(&ds);
    let names = &skeletons.values().next().unwrap().canonical_names;
    assert!(names.iter().any(|n| n == "LeftFinger") && names.iter().any(|n| n == "RightArmor"));
}

/// Copies the shipped zero-pad baseline with its model.json changed by `edit`.
fn zeropad_copy(dir: &Path, edit: impl Fn(&mut Value)) -> PathBuf {
    let out = dir.join("zeropad");
    std::fs::create_dir_all(&out).unwrap();
    for f in ["encoder.onnx", "decoder.onnx"] {
        std::fs::copy(model("zeropad-rvq6").join(f), out.join(f)).unwrap();
    }
    let mut meta = json_of(&model("zeropad-rvq6").join("model.json"));
    edit(&mut meta);
    std::fs::write(out.join("model.json"), meta.to_string()).unwrap();
    out
}

#[test]
fn eval_splits_seen_and_unseen_and_sources_and_a_refused_clip_blanks_nothing() {
    // Two corpora: two CMU humans (31 and 43 joints) and the Labrador, held out whole.
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in");
    for (folder, file) in [
        ("cmu", WALK),
        ("cmu", "cmu_07_12_brisk_walk.bvh"),
        ("labrador", DOG),
    ] {
        std::fs::create_dir_all(input.join(folder)).unwrap();
        std::fs::copy(sample(file), input.join(folder).join(file)).unwrap();
    }
    let pipeline = dir.path().join("two.toml");
    std::fs::write(
        &pipeline,
        "[split]\ntest = 0.0\nholdout_sources = [\"labrador\"]\n\
         [[labels]]\nprefix = \"cmu/\"\nsubset = \"human\"\nspecies = \"human\"\ncorpus = \"cmu\"\n\
         [[labels]]\nprefix = \"labrador/\"\nsubset = \"quadruped\"\nspecies = \"dog\"\n\
         corpus = \"labrador\"\n",
    )
    .unwrap();
    let ds = dir.path().join("ds");
    let args = [
        "build",
        "--source",
        "bvh",
        "--input",
        s(&input),
        "--pipeline",
        s(&pipeline),
    ];
    uvu(&[&args[..], &["--out", s(&ds)]].concat());
    let rows = uvu::dataset::shards::read_motions(&ds.join("motions-00000.parquet")).unwrap();
    for r in &rows {
        let held = r.corpus.as_deref() == Some("labrador");
        assert_eq!(r.split, if held { "test" } else { "train" }, "{}", r.id);
    }
    for s in uvu::dataset::shards::read_skeletons(&ds.join("skeletons.parquet")).unwrap() {
        let dog = s.subset == "quadruped";
        assert_eq!(
            s.held_out.as_deref(),
            dog.then_some("corpus"),
            "{}",
            s.skeleton
        );
    }
    let walk = rows.iter().find(|r| r.raw_path.ends_with(WALK)).unwrap();
    let walks = rows.iter().filter(|r| r.skeleton == walk.skeleton).count();
    let humans = rows.iter().filter(|r| r.subset == "human").count();
    assert!(humans > walks, "both CMU skeletons are in the human subset");
    // The baseline, told it trained on the walk's skeleton only and that its layout holds
    // 35 joints: it refuses the 43-joint clips and the dog.
    let zeropad = zeropad_copy(dir.path(), |m| {
        m["max_joints"] = 35.into();
        m["train_skeletons"] = serde_json::json!([walk.skeleton]);
    });
    let metrics = dir.path().join("metrics.json");
    let out = uvu(&[
        "eval",
        "--data",
        s(&ds),
        "--split",
        "all",
        "--model",
        s(&model("nec-rvq6")),
        "--model",
        s(&zeropad),
        "-o",
        s(&metrics),
        "--repeats",
        "1",
    ]);
    let table = String::from_utf8(out.stdout).unwrap();
    assert!(table.starts_with("| subset | model | clips |"), "{table}");
    assert!(
        table.contains(&format!("| human | zeropad-rvq6 | {walks}/{humans} |")),
        "{table}"
    );
    let m = json_of(&metrics);
    let zp = &m["models"][1];
    let human = &zp["subsets"]["human"];
    assert_eq!(
        human["coverage"],
        serde_json::json!({"clips": walks, "of": humans})
    );
    let refused = human["refused"].as_array().unwrap();
    assert_eq!(refused.len(), humans - walks);
    assert!(
        refused[0]["reason"]
            .as_str()
            .unwrap()
            .contains("larger than its zero-pad layout")
    );
    for k in [
        "mpjpe",
        "mpjpe_per_clip",
        "mpjpe_w64",
        "mpjpe_nt",
        "geodist_deg",
        "accel_error",
    ] {
        assert!(human[k].as_f64().unwrap() > 0.0, "{k}: {human}");
    }
    assert_eq!(zp["subsets"]["human/seen"]["coverage"]["clips"], walks);
    let unseen = &zp["subsets"]["human/unseen"];
    assert!(unseen["mpjpe"].is_null() && unseen["note"].as_str().unwrap().contains("no clip"));
    assert!(zp["subsets"]["quadruped"]["mpjpe"].is_null());
    assert_eq!(zp["sources"]["bvh/cmu"]["coverage"]["of"], humans);
    assert_eq!(zp["sources"]["bvh/labrador"]["coverage"]["clips"], 0);
    // NEC takes every clip; its per-clip and windowed MPJPE are there beside the pooled one.
    let nec = &m["models"][0];
    for (group, entry) in nec["subsets"].as_object().unwrap() {
        assert_eq!(
            entry["coverage"]["clips"], entry["coverage"]["of"],
            "{group}"
        );
        assert!(entry["mpjpe_w64"].as_f64().is_some() && entry["mpjpe_per_clip"].is_f64());
    }
    assert!(nec["sources"]["bvh/labrador"]["mpjpe"].as_f64().is_some());
    // Beside its own figures, NEC's on the clips the baseline took too: like for like.
    let common = &nec["subsets"]["human"]["common"];
    assert_eq!(common["clips"], walks);
    assert!(common["mpjpe"].as_f64().unwrap() > 0.0);
    assert!(common["accel_error"].as_f64().unwrap() > 0.0);
    assert!(zp["subsets"]["human"].get("common").is_none());
}

#[test]
fn denoise_keeps_frames_skeleton_and_with_the_flag_the_trajectory() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = TextEncoder::load(&text::default_dir(), 1).unwrap();
    let p = uvu::tokenize::prepare(Path::new(&sample(WALK)), None, &mut text).unwrap();
    let input = uvu::tokenize::motion_on(&p, &p.theta, 30.0, false);
    let root = |m: &uvu::Motion| -> Vec<[f64; 3]> {
        let (_, world) = m.world();
        (0..m.frames)
            .map(|t| world[t * m.skeleton.len()].to_array())
            .collect()
    };
    for keep in [true, false] {
        let out = dir.path().join(format!("walk-{keep}.bvh"));
        let walk = sample(WALK);
        let mut args = vec!["denoise", &walk, "-o", s(&out)];
        if keep {
            args.push("--keep-trajectory");
        }
        uvu(&args);
        let back = uvu::ingest::bvh::read_file(&out).unwrap().motion;
        // The frames and the cleaned skeleton (names, parents, offsets) of the input.
        assert_eq!(back.frames, input.frames);
        assert_eq!(back.skeleton.names, input.skeleton.names);
        assert_eq!(back.skeleton.parents, input.skeleton.parents);
        assert_eq!(back.skeleton.offsets, input.skeleton.offsets);
        let (a, b) = (root(&back), root(&input));
        let worst = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (0..3).map(|k| (x[k] - y[k]).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max);
        if keep {
            // The BVH text round trip is exact; the trajectory is Theta's, summed in f64.
            assert!(worst < 1e-9 * p.clip.diameter_raw, "{worst}");
        } else {
            assert!(
                worst > 1e-6 * p.clip.diameter_raw,
                "the decoder's own path: {worst}"
            );
        }
        // The poses are the decoder's, not the input's.
        assert!(uvu::features::max_position_error(&back, &input) > 1e-3 * p.clip.diameter_raw);
    }
}

/// The root's world position at every frame of a BVH file.
fn root_path(path: &Path) -> Vec<glam::DVec3> {
    let m = uvu::ingest::bvh::read_file(path).unwrap().motion;
    let (_, world) = m.world();
    (0..m.frames).map(|t| world[t * m.skeleton.len()]).collect()
}

#[test]
fn compose_sums_the_frames_and_keeps_the_root_continuous_at_the_seam() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = TextEncoder::load(&text::default_dir(), 1).unwrap();
    let mut cleaned = |name: &str| {
        uvu::tokenize::prepare(Path::new(&sample(name)), None, &mut text)
            .unwrap()
            .clip
    };
    let (first, brisk, dog) = (
        cleaned(WALK),
        cleaned("cmu_07_12_brisk_walk.bvh").frames,
        cleaned(DOG).frames,
    );
    let walk = first.frames;
    for (second, want) in [
        ("cmu_07_12_brisk_walk.bvh", walk + brisk),
        (DOG, walk + dog),
    ] {
        for method in ["tokens", "concat", "crossfade"] {
            let out = dir.path().join(format!("{method}-{second}.bvh"));
            uvu(&[
                "compose",
                &sample(WALK),
                &sample(second),
                "-o",
                s(&out),
                "--method",
                method,
            ]);
            let got = info(&out);
            assert_eq!(got["frames"], want, "{method} {second}");
            // On the first part's (cleaned) skeleton, the dog transferred onto it.
            assert_eq!(got["joints"], first.joints());
            // The root goes on from where the first part ends: its step over the seam is
            // no longer than the longest step inside the parts (the second part's own
            // start is elsewhere: the walks start metres apart).
            let path = root_path(&out);
            let steps: Vec<f64> = path.windows(2).map(|w| w[1].distance(w[0])).collect();
            let seam = steps[walk - 1];
            let inside = steps
                .iter()
                .enumerate()
                .filter(|&(i, _)| i != walk - 1)
                .map(|(_, &d)| d)
                .fold(0.0, f64::max);
            assert!(seam <= inside, "{method} {second}: seam {seam} > {inside}");
        }
    }
    // The jump that placing the second walk at its own start would make, for scale.
    let own = root_path(Path::new(&sample("cmu_07_12_brisk_walk.bvh")))[0];
    let end = root_path(Path::new(&sample(WALK))).pop().unwrap();
    assert!(own.distance(end) > 10.0, "{}", own.distance(end));
}

#[test]
fn compose_refuses_what_it_cannot_join_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.bvh");
    let fails = uvu_fails;
    let (walk, dog) = (sample(WALK), sample(DOG));
    let why = fails(&["compose", &walk, "-o", s(&out)]);
    assert!(why.contains("2 values") || why.contains("INPUTS"), "{why}");
    let why = fails(&["compose", &walk, &dog, "-o", s(&out), "--blend", "4"]);
    assert!(why.contains("--method crossfade"), "{why}");
    // The dog has 30 frames at 30 fps after cleaning.
    let why = fails(&[
        "compose",
        &walk,
        &dog,
        "-o",
        s(&out),
        "--method",
        "crossfade",
        "--blend",
        "40",
    ]);
    assert!(
        why.contains(DOG) && why.contains("fewer than the crossfade's 40"),
        "{why}"
    );
    let missing = dir.path().join("missing.bvh");
    let why = fails(&["compose", &walk, s(&missing), "-o", s(&out)]);
    assert!(why.contains("missing.bvh"), "{why}");
    assert!(!out.exists());
}

#[test]
fn raw_skeleton_writes_every_joint_of_the_file_where_the_cleaned_ones_are() {
    // The Labrador's cleaning folds the dummy root Bip01 and drops Bip01_Footsteps and
    // the zero-length duplicates: 61 joints as read, fewer cleaned.
    let dir = tempfile::tempdir().unwrap();
    let dog = sample(DOG);
    let raw = uvu::ingest::bvh::read_file(Path::new(&dog)).unwrap().motion;
    let write = |flag: bool| {
        let out = dir.path().join(format!("dog-{flag}.bvh"));
        let mut args = vec!["denoise", dog.as_str(), "-o", s(&out)];
        if flag {
            args.push("--raw-skeleton");
        }
        uvu(&args);
        uvu::ingest::bvh::read_file(&out).unwrap().motion
    };
    let (on_raw, cleaned) = (write(true), write(false));
    assert_eq!(on_raw.skeleton.names, raw.skeleton.names);
    assert_eq!(on_raw.skeleton.parents, raw.skeleton.parents);
    assert_eq!(on_raw.skeleton.offsets, raw.skeleton.offsets);
    assert!(cleaned.skeleton.len() < raw.skeleton.len());
    assert_eq!(on_raw.frames, cleaned.frames);
    // Every cleaned joint is, in the raw skeleton, where the cleaned output has it (to the
    // BVH text's 6 decimals carried down the chain).
    let ((_, a), (_, b)) = (on_raw.world(), cleaned.world());
    let (n, m) = (on_raw.skeleton.len(), cleaned.skeleton.len());
    let mut text = TextEncoder::load(&text::default_dir(), 1).unwrap();
    let p = uvu::tokenize::prepare(Path::new(&dog), None, &mut text).unwrap();
    let diameter = p.clip.diameter_raw;
    for (j, name) in cleaned.skeleton.names.iter().enumerate() {
        let r = raw.skeleton.names.iter().position(|x| x == name).unwrap();
        for t in 0..cleaned.frames {
            let d = a[t * n + r].distance(b[t * m + j]);
            assert!(d < 1e-5 * diameter, "{name} frame {t}: {d}");
        }
    }
}

/// The share of frames of a BVH file whose Hips-to-Head vector is within 45 degrees of +Y.
fn upright(path: &Path) -> f64 {
    let m = uvu::ingest::bvh::read_file(path).unwrap().motion;
    let find = |name: &str| m.skeleton.names.iter().position(|n| n == name).unwrap();
    let (_, world) = m.world();
    common::upright_share(&world, m.skeleton.len(), find("Hips"), find("Head"))
}

#[test]
fn transfer_stands_bandai_motion_up_on_the_cmu_rig() {
    let Some(data) = common::data_dir() else {
        return;
    };
    // Test-split clips of a rig whose rest pose is no pose (each bone along its own X
    // axis): before `canonical_rest` their rotations laid the CMU rig down in every frame.
    let dir = tempfile::tempdir().unwrap();
    let bandai = data.join("human/bandai/dataset/Bandai-Namco-Research-Motiondataset-2/data");
    for clip in [
        "walk_normal_001",
        "run_active_001",
        "wave-both-hands_normal_001",
    ] {
        let input = bandai.join(format!("dataset-2_{clip}.bvh"));
        assert!(upright(&input) > 0.99, "{clip} as captured");
        let out = dir.path().join(format!("{clip}_on_cmu.bvh"));
        uvu(&["transfer", s(&input), "--to", &sample(WALK), "-o", s(&out)]);
        let share = upright(&out);
        assert!(
            share > 0.9,
            "{clip} on the CMU rig: upright in {share} of the frames"
        );
    }
}

/// How much a motion shakes: its acceleration error against a skeleton standing still.
fn shaking(path: &Path) -> f64 {
    let m = uvu::ingest::bvh::read_file(path).unwrap().motion;
    let (_, world) = m.world();
    let still = vec![glam::DVec3::ZERO; world.len()];
    uvu::metrics::motion::accel_error(&still, &world, m.skeleton.len())
}

#[test]
fn decode_smoothing_low_passes_the_decoded_motion() {
    let dir = tempfile::tempdir().unwrap();
    let copy = |name: &str, sigma: Option<f64>| {
        let at = dir.path().join(name);
        std::fs::create_dir_all(&at).unwrap();
        zeropad_copy(&at, |m| match sigma {
            Some(v) => m["decode_smoothing"] = v.into(),
            None => _ = m.as_object_mut().unwrap().remove("decode_smoothing"),
        })
    };
    let (raw, smooth, bad) = (
        copy("raw", None),
        copy("smooth", Some(2.0)),
        copy("bad", Some(-1.0)),
    );
    let (codes, walk) = (dir.path().join("codes.json"), sample(WALK));
    uvu(&["tokenize", &walk, "-o", s(&codes), "--model", s(&raw)]);
    let (a, b) = (dir.path().join("raw.bvh"), dir.path().join("smooth.bvh"));
    let decode = |model: &Path, out: &Path| {
        let args = [
            "decode",
            s(&codes),
            "--skeleton",
            &walk,
            "-o",
            s(out),
            "--model",
            s(model),
        ];
        args.map(str::to_string)
    };
    fn strs(args: &[String; 8]) -> [&str; 8] {
        args.each_ref().map(String::as_str)
    }
    uvu(&strs(&decode(&raw, &a)));
    uvu(&strs(&decode(&smooth, &b)));
    let (before, after) = (shaking(&a), shaking(&b));
    assert!(after < 0.8 * before, "{after} against {before}");
    let err = uvu_fails(&strs(&decode(&bad, &dir.path().join("bad.bvh"))));
    assert!(
        err.contains("decode_smoothing is -1") && err.contains("model.json"),
        "{err}"
    );
}
