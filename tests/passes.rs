//! Each pass on synthetic skeletons that exercise its edge cases, and on real files: its
//! report, and world positions kept (up to the scale of `scale`).

mod common;

use uvu::clean::config::LoadedPipeline;
use uvu::clean::{self, Clip, window};
use uvu::ingest::bvh;

/// Root -> A -> B (leaf), root -> Helper (leaf); every joint rotates over 6 frames.
fn text(a_channels: &str, a_row: &str, frames: usize, frame_time: f64) -> String {
    let mut s = format!(
        "HIERARCHY\nROOT joint_Root\n{{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n JOINT Hips\n {{\n  OFFSET 0 10 0\n  CHANNELS {a_channels}\n  JOINT Spine\n  {{\n   OFFSET 0 4 0\n   CHANNELS 3 Zrotation Xrotation Yrotation\n   End Site\n   {{\n    OFFSET 0 3 0\n   }}\n  }}\n  JOINT LeftUpLeg\n  {{\n   OFFSET 2 -1 0\n   CHANNELS 3 Zrotation Xrotation Yrotation\n   End Site\n   {{\n    OFFSET 0 -5 0\n   }}\n  }}\n }}\n JOINT Helper_Footsteps\n {{\n  OFFSET 0 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {{\n   OFFSET 1 0 0\n  }}\n }}\n}}\nMOTION\nFrames: {frames}\nFrame Time: {frame_time}\n"
    );
    for t in 0..frames {
        let t = t as f64;
        s += &format!(
            "{t} 0 {} {} 0 0 {a_row} {} 1 2 3 {} 5 {t} 0 0\n",
            -t,
            2.0 * t,
            3.0 * t,
            -t
        );
    }
    s
}

fn clip_of(text: &str) -> Clip {
    Clip::from_motion(&bvh::read(text.as_bytes()).unwrap().motion)
}

fn pipeline() -> uvu::clean::config::Pipeline {
    LoadedPipeline::builtin().pipeline
}

fn run(name: &str, clip: &mut Clip) -> Result<clean::PassReport, clean::Rejected> {
    clean::pass(name)
        .unwrap()
        .run(clip, &clean::Context::new(&pipeline()))
}

/// The largest distance between the world positions of joints kept by `after`, matched by
/// raw name (joints `after` added, such as pivots, are skipped), with `after`'s lengths
/// multiplied by `scale`.
fn world_error(before: &Clip, after: &Clip, scale: f64) -> f64 {
    let (wb, wa) = (before.world_positions(), after.world_positions());
    let (nb, na) = (before.joints(), after.joints());
    let mut err: f64 = 0.0;
    for (j, name) in after.names.iter().enumerate() {
        let Some(k) = before.names.iter().position(|n| n == name) else {
            continue;
        };
        for t in 0..after.frames {
            err = err.max((wa[t * na + j] * scale).distance(wb[t * nb + k]));
        }
    }
    err
}

#[test]
fn drop_joints_removes_helpers_and_keeps_the_world() {
    let before = clip_of(&text(
        "3 Zrotation Xrotation Yrotation",
        "4 5 6",
        6,
        1.0 / 30.0,
    ));
    let mut c = before.clone();
    let report = run("drop_joints", &mut c).unwrap();
    assert_eq!(report.notes, ["dropped \"Helper_Footsteps\""]);
    assert_eq!(c.names, ["joint_Root", "Hips", "Spine", "LeftUpLeg"]);
    // The dropped leaf is an End Site of its parent now.
    assert!(c.end_sites.iter().any(|e| e.parent == 0));
    assert!(world_error(&before, &c, 1.0) < 1e-12);
}

#[test]
fn root_fix_folds_a_dummy_root_into_its_one_child() {
    let mut c = clip_of(&text(
        "3 Zrotation Xrotation Yrotation",
        "4 5 6",
        6,
        1.0 / 30.0,
    ));
    run("drop_joints", &mut c).unwrap();
    let before = c.clone();
    let report = run("root_fix", &mut c).unwrap();
    assert_eq!(
        report.notes,
        ["folded the dummy root \"joint_Root\" into \"Hips\""]
    );
    assert_eq!(c.names[0], "Hips");
    assert_eq!(c.parents[0], None);
    assert!(c.moving[0]);
    assert!(world_error(&before, &c, 1.0) < 1e-12);
    // Not a dummy (and not a pelvis): kept, with a note.
    let mut arm = c.clone();
    arm.names[0] = "Shoulder".into();
    let report = run("root_fix", &mut arm).unwrap();
    assert_eq!(
        report.notes,
        ["the root \"Shoulder\" is not a pelvis and there is none; kept"]
    );
}

#[test]
fn root_fix_moves_a_chest_root_to_the_pelvis() {
    let mut text = String::from(
        "HIERARCHY\nROOT Chest\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n JOINT Hips\n {\n  OFFSET 0 -5 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  JOINT LeftUpLeg\n  {\n   OFFSET 2 -1 0\n   CHANNELS 3 Zrotation Xrotation Yrotation\n   End Site\n   {\n    OFFSET 0 -5 0\n   }\n  }\n }\n JOINT Head\n {\n  OFFSET 0 4 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 2 0\n  }\n }\n}\nMOTION\nFrames: 8\nFrame Time: 0.0333333\n",
    );
    for t in 0..8 {
        let t = t as f64;
        text += &format!(
            "{t} 90 0 {} 3 0 {} {} 7 -20 {t} 0 5 {t} 1\n",
            5.0 * t,
            10.0 * t,
            -t
        );
    }
    let mut c = clip_of(&text);
    let before = c.clone();
    let report = run("root_fix", &mut c).unwrap();
    assert_eq!(
        report.notes,
        ["moved the root from \"Chest\" to the pelvis \"Hips\" (1 pivot joint(s) added)"]
    );
    assert_eq!(c.names[0], "Hips");
    assert!(world_error(&before, &c, 1.0) < 1e-9);
    // Afterwards the clip goes through the rest of the pipeline like any other.
    assert!(clean::run(&mut c, &clean::Context::new(&pipeline())).is_ok());
}

#[test]
fn translation_folds_small_variation_and_rejects_large() {
    // Hips has position channels equal to its offset, give or take 1e-5 of the diameter.
    let small = text(
        "6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
        "0.00001 10 0 4 5 6",
        6,
        1.0 / 30.0,
    );
    let mut c = clip_of(&small);
    run("drop_joints", &mut c).unwrap();
    let report = run("translation", &mut c).unwrap();
    assert!(
        report.notes[0].contains("became constant offsets"),
        "{report:?}"
    );
    assert!(c.moving.iter().skip(1).all(|m| !m));
    // Hips moving 1 unit per frame, but under a dummy root with one child: it carries the
    // body, so the dummy is folded into it.
    let carried = text(
        "6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
        "{t} 10 0 4 5 6",
        6,
        1.0 / 30.0,
    );
    let rows: Vec<String> = carried
        .lines()
        .enumerate()
        .map(|(i, l)| l.replace("{t}", &(i % 7).to_string()))
        .collect();
    let mut c = clip_of(&(rows.join("\n") + "\n"));
    run("drop_joints", &mut c).unwrap();
    let before = c.clone();
    let report = run("translation", &mut c).unwrap();
    assert!(report.notes[0].contains("carries the body"), "{report:?}");
    assert_eq!(c.names[0], "Hips");
    assert!(world_error(&before, &c, 1.0) < 1e-12);
    // A leg that slides: rejected, with the share of the diameter.
    let mut c = clip_of(&text(
        "3 Zrotation Xrotation Yrotation",
        "4 5 6",
        6,
        1.0 / 30.0,
    ));
    run("drop_joints", &mut c).unwrap();
    let n = c.joints();
    c.moving[3] = true;
    for t in 0..c.frames {
        c.translations[t * n + 3].x += t as f64;
    }
    let err = run("translation", &mut c).unwrap_err();
    assert_eq!(
        err.0,
        "joint \"LeftUpLeg\" translates by 17.86% of the diameter"
    );
}

#[test]
fn bone_length_rejects_a_bone_across_the_body() {
    let mut c = clip_of(&text(
        "3 Zrotation Xrotation Yrotation",
        "4 5 6",
        6,
        1.0 / 30.0,
    ));
    run("drop_joints", &mut c).unwrap();
    run("root_fix", &mut c).unwrap();
    // Hips -> Spine (4), Hips -> LeftUpLeg (2.24): one bone is the whole diameter.
    let err = run("bone_length", &mut c).unwrap_err();
    assert_eq!(err.0, "bone \"Spine\" is 100% of the diameter (limit 60%)");
    let mut lenient = pipeline();
    lenient.max_bone = 1.0;
    assert!(
        clean::pass("bone_length")
            .unwrap()
            .run(&mut c, &clean::Context::new(&lenient))
            .is_ok()
    );
}

#[test]
fn scale_makes_the_diameter_one() {
    let mut c = clip_of(&text(
        "3 Zrotation Xrotation Yrotation",
        "4 5 6",
        6,
        1.0 / 30.0,
    ));
    let before = c.clone();
    run("scale", &mut c).unwrap();
    assert!((c.diameter() - 1.0).abs() < 1e-12);
    assert_eq!(c.diameter_raw, before.diameter());
    assert!(world_error(&before, &c, c.diameter_raw) < 1e-9);
    let mut flat = c.clone();
    flat.offsets.iter_mut().for_each(|o| *o = glam::DVec3::ZERO);
    assert!(run("scale", &mut flat).unwrap_err().0.contains("no extent"));
}

#[test]
fn resample_takes_every_mth_frame_or_interpolates() {
    let mut c = clip_of(&text(
        "3 Zrotation Xrotation Yrotation",
        "4 5 6",
        13,
        1.0 / 120.0,
    ));
    let before = c.clone();
    run("resample", &mut c).unwrap();
    assert_eq!((c.frames, c.raw_step, c.fps()), (4, 4.0, 30.0));
    let n = c.joints();
    assert_eq!(c.translations[2 * n], before.translations[8 * n]);
    // 25 fps -> 30 fps: interpolated over the same span (12 raw frames = 0.48 s).
    let mut c = clip_of(&text(
        "3 Zrotation Xrotation Yrotation",
        "4 5 6",
        13,
        1.0 / 25.0,
    ));
    let report = run("resample", &mut c).unwrap();
    assert!(report.notes[0].contains("interpolated"));
    assert_eq!(c.frames, 15);
    // 30 fps stays.
    let mut c = clip_of(&text(
        "3 Zrotation Xrotation Yrotation",
        "4 5 6",
        5,
        0.0333333,
    ));
    assert!(!run("resample", &mut c).unwrap().changed);
    assert_eq!(c.frames, 5);
}

/// The CMU walk of samples/ (120 fps) through the built-in pipeline, from the clip
/// `clean::clip_of` gives (every 4th frame) and from the whole clip: the same clip, and
/// `resample` says what it took.
#[test]
fn the_frames_resample_keeps_are_taken_before_the_passes() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/samples/cmu_02_01_walk.bvh");
    let motion = bvh::read_file(path.as_ref()).unwrap().motion;
    let p = pipeline();
    let mut early = clean::clip_of(&motion, &p);
    assert_eq!((early.frames, early.raw_step), (86, 4.0));
    let mut whole = Clip::from_motion(&motion);
    let reports = clean::run(&mut early, &clean::Context::new(&p)).unwrap();
    clean::run(&mut whole, &clean::Context::new(&p)).unwrap();
    assert_eq!(early.frames, whole.frames);
    assert_eq!(early.rotations, whole.rotations);
    assert_eq!(early.translations, whole.translations);
    assert_eq!((early.raw_step, early.fps()), (whole.raw_step, whole.fps()));
    let (_, resample) = reports.iter().find(|(n, _)| *n == "resample").unwrap();
    assert!(resample.changed && resample.notes[0].contains("every 4th raw frame"));
}

#[test]
fn windows_cut_without_overlap_and_short_clips_are_rejected() {
    let c = clip_of(&text(
        "3 Zrotation Xrotation Yrotation",
        "4 5 6",
        490,
        1.0 / 30.0,
    ));
    let (windows, dropped) = window::cut(&c, 240, 16).unwrap();
    assert_eq!(
        windows.iter().map(|w| w.frames).collect::<Vec<_>>(),
        [240, 240]
    );
    assert_eq!(windows[1].raw_start_frame, 240);
    assert_eq!(dropped, 10);
    let short = clip_of(&text(
        "3 Zrotation Xrotation Yrotation",
        "4 5 6",
        10,
        1.0 / 30.0,
    ));
    assert_eq!(
        window::cut(&short, 240, 16).unwrap_err().0,
        "too short: 10 frames"
    );
}

#[test]
fn the_labrador_sample_through_every_pass() {
    let path = common::sample("labrador_walkrun_007_first120.bvh");
    let m = bvh::read_file(&path).unwrap().motion;
    let mut c = Clip::from_motion(&m);
    let before = c.clone();
    let reports = clean::run(&mut c, &clean::Context::new(&pipeline())).unwrap();
    let text: Vec<String> = reports
        .iter()
        .map(|(name, r)| format!("{name}: changed={} {}", r.changed, r.notes.join("; ")))
        .collect();
    insta::assert_snapshot!(text.join("\n"));
    assert_eq!(c.names[0], "b_Hips");
    assert_eq!((c.frames, c.fps()), (30, 30.0));
    // Positions at the kept raw frames (every 4th) are unchanged up to the scale.
    let mut at_raw = before.clone();
    let n = before.joints();
    let keep: Vec<usize> = (0..before.frames).step_by(4).collect();
    at_raw.rotations = keep
        .iter()
        .flat_map(|&t| before.rotations[t * n..(t + 1) * n].to_vec())
        .collect();
    at_raw.translations = keep
        .iter()
        .flat_map(|&t| before.translations[t * n..(t + 1) * n].to_vec())
        .collect();
    at_raw.frames = keep.len();
    // Every joint has position channels here: folded to their means, within the
    // translation tolerance of the diameter.
    let err = world_error(&at_raw, &c, c.diameter_raw) / c.diameter_raw;
    assert!(err < pipeline().translation_tolerance, "{err:e}");
}

/// A file cleaned by the dev pipeline's passes up to `names`, then `canonical_rest` if asked.
fn cleaned(path: &std::path::Path, canonical: bool) -> Clip {
    let mut p = LoadedPipeline::load("pipelines/dev.toml".as_ref())
        .unwrap()
        .pipeline;
    p.passes = [
        "drop_joints",
        "root_fix",
        "translation",
        "bone_length",
        "names",
    ]
    .map(String::from)
    .to_vec();
    if canonical {
        p.passes.push("canonical_rest".into());
    }
    let mut c = Clip::from_motion(&bvh::read_file(path).unwrap().motion);
    clean::run(&mut c, &clean::Context::new(&p)).unwrap();
    c
}

/// The share of frames of `src`'s rotations, put on `dst`'s skeleton joint by canonical
/// name (identity where `dst` has a joint `src` lacks), whose hips-to-head points within
/// 45 degrees of +Y.
fn upright_on(src: &Clip, dst: &Clip) -> f64 {
    let (n, m) = (dst.joints(), src.joints());
    let find = |c: &Clip, name: &str| c.canonical.iter().position(|x| x == name).unwrap();
    let mut moved = dst.clone();
    moved.frames = src.frames;
    moved.rotations = (0..src.frames)
        .flat_map(|t| {
            dst.canonical.iter().map(move |name| {
                src.canonical
                    .iter()
                    .position(|x| x == name)
                    .map_or(glam::DQuat::IDENTITY, |k| src.rotations[t * m + k])
            })
        })
        .collect();
    moved.translations = (0..src.frames).flat_map(|_| dst.offsets.clone()).collect();
    let (hips, head) = (find(dst, "Hips"), find(dst, "Head"));
    common::upright_share(&moved.world_positions(), n, hips, head)
}

#[test]
fn canonical_rest_gives_bandai_motion_the_cmu_rig_standing() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let bandai = data.join(
        "human/bandai/dataset/Bandai-Namco-Research-Motiondataset-1/data/dataset-1_walk_normal_001.bvh",
    );
    let cmu = common::sample("cmu_02_01_walk.bvh");
    // Each rig's own rotations stand it up.
    for canonical in [false, true] {
        let b = cleaned(&bandai, canonical);
        assert_eq!(upright_on(&b, &b), 1.0);
    }
    // Bandai's rotations lay the CMU rig down, unless both rest poses are canonical.
    let raw = upright_on(&cleaned(&bandai, false), &cleaned(&cmu, false));
    assert!(raw < 0.1, "{raw}");
    let canonical = upright_on(&cleaned(&bandai, true), &cleaned(&cmu, true));
    assert!(canonical == 1.0, "{canonical}");
}

#[test]
fn canonical_rest_stands_the_opencollar_rig_up_level() {
    let Some(data) = common::data_dir() else {
        return;
    };
    // Its pelvis-to-thigh bones are longer than its pelvis-to-spine bone: the rest pose is
    // fitted to all three, not to the longest alone.
    let path = data
        .join("human/opencollar/_history/res/anims/poses/alternate_anims_high-heel/naduwide.bvh");
    let c = cleaned(&path, true);
    let find = |name: &str| c.canonical.iter().position(|x| x == name).unwrap();
    let mut rest = vec![glam::DVec3::ZERO; c.joints()];
    for j in 1..c.joints() {
        rest[j] = rest[c.parents[j].unwrap()] + c.offsets[j];
    }
    let up = rest[find("Head")] - rest[find("Hips")];
    assert!(up.angle_between(glam::DVec3::Y).to_degrees() < 5.0, "{up}");
    let (l, r) = (rest[find("LeftThigh")], rest[find("RightThigh")]);
    assert!((l.y - r.y).abs() < 0.02 * c.diameter(), "{l} {r}");
    assert!(l.x > 0.0 && r.x < 0.0, "{l} {r}");
}

/// The share of frames x joints whose local rotation turns more than 30 degrees from the
/// frame before.
fn jumps(c: &Clip) -> f64 {
    let n = c.joints();
    let turned = (n..c.rotations.len())
        .filter(|&i| uvu::rotation::geodesic_deg(c.rotations[i - n], c.rotations[i]) > 30.0)
        .count();
    turned as f64 / c.rotations.len().saturating_sub(n).max(1) as f64
}

#[test]
fn canonical_rest_does_not_make_rotations_jump() {
    let Some(data) = common::data_dir() else {
        return;
    };
    // MANN's dog: its spine starts at a zero-length child of the hips, its tail at the hips
    // (a hips fitted to both pointed the tail forward); OpenCollar: helper spine bones fold
    // back on the bone before them. Either turned a joint near a half turn, where the
    // smallest turn flips axis from frame to frame.
    let files = [
        "nonhuman/mann_dog/MotionCapture/D1_001_KAN01_001.bvh",
        "nonhuman/mann_dog/MotionCapture/D1_007_KAN01_001.bvh",
        "human/opencollar/res/anims/poses/Kneel 1.bvh",
        "human/opencollar/res/anims/poses/Display.bvh",
    ];
    for file in files {
        let path = data.join(file);
        let (raw, canonical) = (jumps(&cleaned(&path, false)), jumps(&cleaned(&path, true)));
        assert!(canonical <= raw * 1.1 + 1e-4, "{file}: {canonical} > {raw}");
    }
}

/// The share of frames in which joint `name`'s local rotation turns more than 90 degrees.
fn turned_share(c: &Clip, name: &str) -> f64 {
    let (n, j) = (
        c.joints(),
        c.canonical.iter().position(|x| x == name).unwrap(),
    );
    let turned = (0..c.frames)
        .filter(|t| {
            c.rotations[t * n + j].angle_between(glam::DQuat::IDENTITY) > 90f64.to_radians()
        })
        .count();
    turned as f64 / c.frames as f64
}

#[test]
fn canonical_rest_takes_the_turn_a_free_bone_holds_into_the_rest_pose() {
    // The Labrador's thighs (3ds Max: every bone along X in the file's rest pose, its turn
    // about the bone arbitrary) hold a half turn about the thigh bone in every frame; only
    // the thigh bone is named below them, so the canonical pose leaves that turn free.
    let path = common::sample("labrador_walkrun_007_first120.bvh");
    let c = cleaned(&path, true);
    for side in ["Left", "Right"] {
        let share = turned_share(&c, &format!("{side}Thigh"));
        assert!(share < 0.05, "{side}Thigh: {share}");
    }
    // World positions are kept.
    let raw = cleaned(&path, false);
    let err = world_error(&raw, &c, 1.0) / raw.diameter();
    assert!(err < 1e-9, "{err:e}");
    let report = clean::pass("canonical_rest")
        .unwrap()
        .run(
            &mut cleaned(&path, false),
            &clean::Context::new(&pipeline()),
        )
        .unwrap();
    assert!(
        report.notes.iter().any(|n| n.contains("b_LeftLegUpper")),
        "{report:?}"
    );
}

#[test]
fn canonical_rest_leaves_the_turn_a_root_holds_to_its_frames() {
    // The root's one named bone is the spine; it faces 150 degrees about it in every frame:
    // where the clip faces, not a rest convention, so the rest pose keeps the file's.
    let mut text = String::from(
        "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n JOINT Spine\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  JOINT Neck\n  {\n   OFFSET 0 5 0\n   CHANNELS 3 Zrotation Xrotation Yrotation\n   JOINT Head\n   {\n    OFFSET 0 3 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n    End Site\n    {\n     OFFSET 0 2 0\n    }\n   }\n  }\n }\n JOINT Prop\n {\n  OFFSET 5 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {\n   OFFSET 1 0 0\n  }\n }\n}\nMOTION\nFrames: 4\nFrame Time: 0.0333333\n",
    );
    for t in 0..4 {
        text += &format!("{t} 0 0 0 0 150 0 {t} 0 0 0 0 0 0 0 0 0 0\n");
    }
    let mut c = clip_of(&text);
    run("names", &mut c).unwrap();
    let report = run("canonical_rest", &mut c).unwrap();
    assert!(
        !report.notes.iter().any(|n| n.contains("turned about")),
        "{report:?}"
    );
    let prop = c.names.iter().position(|n| n == "Prop").unwrap();
    assert!(c.offsets[prop].x > 4.9, "{}", c.offsets[prop]);
}
