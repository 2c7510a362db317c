//! FBX and glTF / GLB ingest (issue 4): every raw file read or rejected with its reason,
//! .gltf == .glb, converted clips keep the scene's world positions, and one animation
//! exported by Blender as FBX, glTF and BVH gives one world-space motion.

mod common;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use glam::{DMat4, DVec3};
use uvu::Motion;
use uvu::ingest::{self, Take};

fn uvu() -> Command {
    Command::new(env!("CARGO_BIN_EXE_uvu"))
}

fn raw(dir: &Path, rel: &str) -> PathBuf {
    dir.join("raw").join(rel)
}

/// Every .fbx / .gltf / .glb file under `dir`, sorted.
fn scene_files(dir: &Path) -> Vec<PathBuf> {
    common::files_where(dir, |p| {
        ingest::Format::of(p).is_some_and(|f| f != ingest::Format::Bvh)
    })
}

/// What each raw scene file must give: `Ok(n)` at least n takes (exactly n where
/// `exact`), `Err(text)` a rejection whose reason contains text.
fn expected(rel: &str) -> Option<(Result<usize, &'static str>, bool)> {
    let name = rel.rsplit('/').next().unwrap();
    Some(match name {
        "Fox.gltf" | "Fox.glb" => (Ok(3), true),
        "CesiumMan.glb" => (Ok(1), true),
        "animation_with_skeleton.fbx" | "huesitos.fbx" | "template.fbx" => (Ok(1), false),
        "simple_skin.gltf" => (Ok(1), false),
        "Geno.fbx" | "Geno_bind.fbx" => (Err("no animation"), true),
        // A box: the pull-parse filter finds no skeleton before the full parse would stop
        // at its 'c' array (see the test below).
        "boxWithCompressedCTypeArray.FBX" => (Err("no skeleton"), true),
        "quad_skin.glb" => (Err("no animation"), true),
        "example.glb" | "example-embedded.gltf" => (Err("no skin"), true),
        "example.fbx" => (Err("no skeleton"), true),
        _ => return None,
    })
}

#[test]
fn every_raw_fbx_and_gltf_file_is_read_or_rejected_with_its_reason() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let mut seen = 0;
    for dir in ["fbx", "gltf"] {
        for path in scene_files(&raw(&data, dir)) {
            let rel = path.strip_prefix(&data).unwrap().display().to_string();
            let started = std::time::Instant::now();
            let got = ingest::read_path(&path, Some(30.0));
            eprintln!(
                "{rel}: {:.1} ms, {}",
                started.elapsed().as_secs_f64() * 1e3,
                match &got {
                    Ok(t) => format!("{} takes", t.len()),
                    Err(e) => format!("rejected: {}", e.reason()),
                }
            );
            let (want, exact) = expected(&rel).unwrap_or_else(|| panic!("{rel}: not in the table"));
            match (want, &got) {
                (Ok(n), Ok(takes)) => {
                    assert!(
                        if exact {
                            takes.len() == n
                        } else {
                            takes.len() >= n
                        },
                        "{rel}: {} takes, want {n}",
                        takes.len()
                    );
                    for t in takes {
                        assert!(t.name.is_some(), "{rel}: a take without a name");
                        assert!(t.motion.frames >= 2, "{rel}: {} frames", t.motion.frames);
                        assert!(t.motion.skeleton.len() >= 2);
                        assert!(t.motion.values.iter().all(|v| v.is_finite()), "{rel}");
                    }
                }
                (Err(text), Err(e)) => {
                    if text == "no skeleton" && rel.to_lowercase().ends_with(".fbx") {
                        // The filter's "no skeleton" is the full parse's verdict too.
                        let full =
                            uvu::ingest::fbx::world_matrices(&std::fs::read(&path).unwrap(), None);
                        let full = full.map(|_| ()).unwrap_err();
                        assert!(
                            full.contains("no skeleton") || full.contains("attribute type 'c'"),
                            "{rel}: the full parse says {full:?}"
                        );
                    }
                    assert!(
                        e.reason().contains(text),
                        "{rel}: {:?} lacks {text:?}",
                        e.reason()
                    );
                    assert!(
                        e.to_string()
                            .contains(path.file_name().unwrap().to_str().unwrap())
                    );
                }
                (want, got) => panic!(
                    "{rel}: want {want:?}, got {:?}",
                    got.as_ref().map(Vec::len).map_err(|e| e.reason())
                ),
            }
            seen += 1;
        }
    }
    assert!(seen >= 12, "{seen} files");
}

#[test]
fn fox_gltf_and_glb_give_identical_clips() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let fox = raw(&data, "gltf/fox_khronos/store/Fox");
    let a = ingest::read_path(&fox.join("glTF/Fox.gltf"), Some(30.0)).unwrap();
    let b = ingest::read_path(&fox.join("glTF-Binary/Fox.glb"), Some(30.0)).unwrap();
    let names: Vec<_> = a.iter().map(|t| t.name.clone().unwrap()).collect();
    assert_eq!(names, ["Survey", "Walk", "Run"]);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.name, y.name);
        assert_eq!(x.motion, y.motion);
    }
    assert_eq!(a[0].motion.skeleton.len(), 24);
}

/// The largest distance between `motion`'s joint world positions and `world`'s
/// translations, over frames and joints, in units of the skeleton's diameter.
fn max_error(motion: &Motion, world: &[DMat4]) -> f64 {
    let (_, pos) = motion.world();
    assert_eq!(pos.len(), world.len());
    let d = motion.skeleton.diameter();
    pos.iter()
        .zip(world)
        .map(|(p, g)| p.distance(g.w_axis.truncate()) / d)
        .fold(0.0, f64::max)
}

/// `uvu convert IN -o OUT.bvh` then the BVH read back.
fn convert(input: &Path, take: &str, fps: &str) -> Motion {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.bvh");
    let st = uvu()
        .arg("convert")
        .arg(input)
        .arg("-o")
        .arg(&out)
        .args(["--take", take, "--fps", fps])
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    uvu::ingest::bvh::read_file(&out).unwrap().motion
}

#[test]
fn converted_clips_keep_the_scene_graphs_world_positions() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let glb = raw(&data, "gltf/fox_khronos/store/Fox/glTF-Binary/Fox.glb");
    for (name, world) in uvu::ingest::gltf::world_matrices(&glb, 30.0).unwrap() {
        let m = convert(&glb, &name, "30");
        let e = max_error(&m, &world);
        assert!(e < 1e-4, "Fox {name}: {e} diameters");
    }
    let cesium = raw(&data, "gltf/cesiumman_khronos/assets/CesiumMan.glb");
    let (name, world) = uvu::ingest::gltf::world_matrices(&cesium, 30.0)
        .unwrap()
        .remove(0);
    let e = max_error(&convert(&cesium, &name, "30"), &world);
    assert!(e < 1e-4, "CesiumMan: {e} diameters");
    for rel in [
        "fbx/assimp/test/models/FBX/huesitos.fbx",
        "fbx/assimp/test/models/FBX/animation_with_skeleton.fbx",
        "fbx/bvh_toolbox_template/tests/example_files/source/template.fbx",
    ] {
        let path = raw(&data, rel);
        let bytes = std::fs::read(&path).unwrap();
        for (name, world) in uvu::ingest::fbx::world_matrices(&bytes, Some(24.0)).unwrap() {
            let e = max_error(&convert(&path, &name, "24"), &world);
            assert!(e < 1e-4, "{rel} {name}: {e} diameters");
        }
    }
}

/// Joint world positions by name, frame-major, each mapped by `f`.
fn positions_by_name(m: &Motion, f: impl Fn(DVec3) -> DVec3) -> HashMap<String, Vec<DVec3>> {
    let (_, pos) = m.world();
    let n = m.skeleton.len();
    m.skeleton
        .names
        .iter()
        .enumerate()
        .map(|(j, name)| {
            (
                name.clone(),
                (0..m.frames).map(|t| f(pos[t * n + j])).collect(),
            )
        })
        .collect()
}

fn only_take(path: &Path, fps: f64) -> Take {
    let mut takes = ingest::read_path(path, Some(fps)).unwrap();
    assert_eq!(takes.len(), 1, "{}", path.display());
    takes.remove(0)
}

/// The Hips-to-Head distance at frame 0.
fn spine(p: &HashMap<String, Vec<DVec3>>) -> f64 {
    p["Hips"][0].distance(p["Head"][0])
}

/// One animation exported by Blender 3.4 three ways (scripts/blender_export_sample.py):
/// every joint of the source BVH must be at the same world position in each export.
/// Blender writes FBX in its own unit (one scale factor, fitted on the Hips-Head
/// distance of frame 0) and BVH in its Z-up world (mapped back to Y up: (x, y, z) ->
/// (x, z, -y)); glTF is compared as it is.
#[test]
fn one_animation_exported_by_blender_as_fbx_gltf_and_bvh_gives_one_world_motion() {
    let sample = |ext: &str| common::sample(&format!("blender_cmu_02_01.{ext}"));
    let source = uvu::ingest::bvh::read_file(&sample("source.bvh"))
        .unwrap()
        .motion;
    let d = source.skeleton.diameter();
    let src = positions_by_name(&source, |p| p / d);
    let fps = source.fps();
    let exports = [
        ("fbx", only_take(&sample("fbx"), fps).motion, false),
        ("glb", only_take(&sample("glb"), fps).motion, false),
        (
            "bvh",
            uvu::ingest::bvh::read_file(&sample("bvh")).unwrap().motion,
            true,
        ),
    ];
    for (what, m, z_up) in &exports {
        let raw = positions_by_name(m, |p| if *z_up { DVec3::new(p.x, p.z, -p.y) } else { p });
        let scale = spine(&src) / spine(&raw);
        let got = positions_by_name(m, |p| {
            let p = if *z_up { DVec3::new(p.x, p.z, -p.y) } else { p };
            p * scale
        });
        if *what != "fbx" {
            // glTF and BVH keep the source's units: the fitted scale is 1 / diameter.
            assert!(
                (scale * d - 1.0).abs() < 1e-4,
                "{what}: scale {}",
                scale * d
            );
        }
        let frames = source.frames.min(m.frames);
        assert!(frames >= 30, "{what}: {frames} frames");
        let mut worst: f64 = 0.0;
        for (name, xs) in &src {
            let ys = got
                .get(name)
                .unwrap_or_else(|| panic!("{what}: no joint {name}"));
            for t in 0..frames {
                worst = worst.max(xs[t].distance(ys[t]));
            }
        }
        assert!(worst < 1e-4, "{what} vs the source BVH: {worst} diameters");
    }
}

#[test]
fn info_lists_the_takes_and_refuses_ascii_fbx() {
    let dir = tempfile::tempdir().unwrap();
    let ascii = dir.path().join("ascii.fbx");
    std::fs::write(
        &ascii,
        "; FBX 7.4.0 project file\nFBXHeaderExtension:  {\n}\n",
    )
    .unwrap();
    let out = uvu().arg("info").arg(&ascii).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("ascii.fbx")
            && err.contains("ASCII FBX is not supported; save it as binary FBX"),
        "{err}"
    );
    let Some(data) = common::data_dir() else {
        return;
    };
    let fox = raw(&data, "gltf/fox_khronos/store/Fox/glTF-Binary/Fox.glb");
    let out = uvu()
        .arg("info")
        .arg(&fox)
        .args(["--json", "--take", "Walk"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["format"], "gltf");
    assert_eq!(v["take"], "Walk");
    assert_eq!(v["takes"], serde_json::json!(["Survey", "Walk", "Run"]));
    assert_eq!(v["joints"], 24);
    assert_eq!(v["fps"], 30.0);
    let geno = raw(&data, "fbx/geno_lafan1/Geno.fbx");
    let out = uvu().arg("info").arg(&geno).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no animation"));
}

/// `uvu build --source SOURCE` with pipelines/SOURCE.toml; its JSON summary.
fn build(source: &str, input: &Path, out: &Path) -> serde_json::Value {
    let pipeline = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("pipelines/{source}.toml"));
    let st = common::uvu(&[
        "build",
        "--source",
        source,
        "--json",
        "--pipeline",
        pipeline.to_str().unwrap(),
        "--input",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    serde_json::from_slice(&st.stdout).unwrap()
}

#[test]
fn build_objaverse_accounts_for_every_scene_file() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let input = data.join("raw");
    let out = tempfile::tempdir().unwrap();
    build("objaverse", &input, out.path());
    let motions: Vec<_> = std::fs::read_dir(out.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_str()
                .unwrap()
                .starts_with("motions-")
        })
        .flat_map(|p| uvu::dataset::shards::read_motions(&p).unwrap())
        .collect();
    let rejects = uvu::dataset::shards::read_rejects(&out.path().join("rejects.parquet")).unwrap();
    let inputs = uvu::dataset::build::discover_with(
        &input,
        uvu::dataset::build::source_extensions("objaverse"),
    )
    .unwrap();
    for rel in &inputs {
        let clips = motions.iter().filter(|m| &m.raw_path == rel).count();
        let rejected = rejects.iter().filter(|r| &r.raw_path == rel).count();
        assert!(clips + rejected > 0, "{rel} is not accounted for");
    }
    let fox: Vec<&str> = motions
        .iter()
        .filter(|m| m.raw_path.ends_with("Fox.glb") || m.raw_path.ends_with("Fox.gltf"))
        .map(|m| m.id.as_str())
        .collect();
    assert!(fox.iter().any(|id| id.ends_with("Fox:Survey#0")), "{fox:?}");
    let geno = rejects
        .iter()
        .find(|r| r.raw_path.ends_with("geno_lafan1/Geno.fbx"))
        .unwrap();
    assert_eq!(
        (geno.stage.as_str(), geno.reason.as_str()),
        ("read", "no animation")
    );
}

#[test]
fn build_truebones_takes_the_species_from_the_folder() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let dog = common::bvh_files(&data.join("nonhuman/labrador"))
        .into_iter()
        .next()
        .expect("a Labrador BVH");
    let fbx = raw(
        &data,
        "fbx/assimp/test/models/FBX/animation_with_skeleton.fbx",
    );
    let input = tempfile::tempdir().unwrap();
    for (from, to) in [
        (dog.as_path(), "Dog/walk.bvh"),
        (fbx.as_path(), "Raptor/run.fbx"),
        (fbx.as_path(), "Raptor/notes.txt"),
    ] {
        let to = input.path().join(to);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(from, to).unwrap();
    }
    let out = tempfile::tempdir().unwrap();
    let summary = build("truebones", input.path(), out.path());
    assert_eq!(summary["inputs"], 2, "the .txt is not an input: {summary}");
    let motions = common::motions(out.path());
    let species = |prefix: &str| -> Vec<(String, String)> {
        motions
            .iter()
            .filter(|m| m.raw_path.starts_with(prefix))
            .map(|m| (m.species.clone(), m.subset.clone()))
            .collect()
    };
    let dogs = species("Dog/");
    assert!(!dogs.is_empty() && dogs.iter().all(|(s, sub)| s == "Dog" && sub == "quadruped"));
    let raptors = species("Raptor/");
    assert!(!raptors.is_empty() && raptors.iter().all(|(s, _)| s == "Raptor"));
    assert!(
        motions
            .iter()
            .filter(|m| m.raw_path == "Raptor/run.fbx")
            .all(|m| m.id.starts_with("truebones/Raptor/run:")),
        "FBX ids carry the take"
    );
}
