//! The reader and writer on every real file of the development corpus.

mod common;

use rayon::prelude::*;
use uvu::features::{max_position_error, motion_to_theta, theta_to_motion};
use uvu::ingest::bvh;

#[test]
fn every_corpus_file_parses() {
    let Some(dir) = common::data_dir() else {
        return;
    };
    let files = common::bvh_files(&dir);
    assert!(
        files.len() >= 663,
        "expected the 663 corpus files, found {}",
        files.len()
    );
    let failures: Vec<String> = files
        .par_iter()
        .filter_map(|f| bvh::read_file(f).err().map(|e| e.to_string()))
        .collect();
    assert!(
        failures.is_empty(),
        "{} files failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn every_corpus_file_round_trips_losslessly() {
    let Some(dir) = common::data_dir() else {
        return;
    };
    let failures: Vec<String> = common::bvh_files(&dir)
        .par_iter()
        .filter_map(|path| {
            let first = bvh::read_file(path).unwrap().motion;
            let text = bvh::to_string(&first);
            let again = match bvh::read(text.as_bytes()) {
                Ok(f) => f,
                Err(e) => return Some(format!("{}: rewritten file: {e}", path.display())),
            };
            // Bit-exact: names, hierarchy, offsets, channel layout, end sites, frame time
            // and every value. Writing an exact file gives no warnings.
            (again.motion != first || !again.warnings.is_empty())
                .then(|| format!("{}: differs after write + read", path.display()))
        })
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn more_rows_than_frames_are_kept_with_a_warning() {
    let Some(dir) = common::data_dir() else {
        return;
    };
    let path = dir.join("human/cmu/assimp_testmodels/test/models/BVH/Boxing_Toes.bvh");
    let file = bvh::read_file(&path).unwrap();
    assert_eq!(file.frames_declared, Some(3069));
    assert_eq!(file.motion.frames, 3070);
    assert_eq!(file.warnings.len(), 1);
    assert!(file.warnings[0].contains("3070") && file.warnings[0].contains("3069"));
}

#[test]
fn trailing_lines_that_are_not_frames_are_dropped_with_a_warning() {
    let Some(dir) = common::data_dir() else {
        return;
    };
    for (rel, reason) in [
        (
            "human/opencollar/res/anims/poses/table.bvh",
            "2 values where a frame has 60",
        ),
        (
            "human/opencollar/res/anims/scalars/~-00.bvh",
            "not a number",
        ),
    ] {
        let file = bvh::read_file(&dir.join(rel)).unwrap();
        assert_eq!(Some(file.motion.frames), file.frames_declared, "{rel}");
        assert_eq!(file.warnings.len(), 1, "{rel}");
        assert!(
            file.warnings[0].contains(reason),
            "{rel}: {}",
            file.warnings[0]
        );
    }
}

#[test]
fn files_without_a_final_newline_keep_their_last_frame() {
    let Some(dir) = common::data_dir() else {
        return;
    };
    let mut checked = 0;
    for path in common::bvh_files(&dir) {
        let bytes = std::fs::read(&path).unwrap();
        if bytes.ends_with(b"\n") || bytes.ends_with(b"\r") {
            continue;
        }
        let file = bvh::read(&bytes).unwrap();
        let last_line = bytes.rsplit(|b| *b == b'\n').next().unwrap();
        let last_value: f64 = std::str::from_utf8(last_line)
            .unwrap()
            .split_whitespace()
            .last()
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(
            file.motion.values.last(),
            Some(&last_value),
            "{}",
            path.display()
        );
        checked += 1;
    }
    assert!(
        checked >= 30,
        "expected the ~34 files without a final newline, found {checked}"
    );
}

#[test]
fn theta_round_trips_on_every_file_where_only_the_root_translates() {
    let Some(dir) = common::data_dir() else {
        return;
    };
    let results: Vec<Result<(), String>> = common::bvh_files(&dir)
        .par_iter()
        .map(|path| {
            let m = bvh::read_file(path).unwrap().motion;
            let theta = match motion_to_theta(&m) {
                Ok(t) => t,
                Err(e) if !m.translating_joints().is_empty() => {
                    assert!(e.to_string().contains("translation reassignment"));
                    return Err(String::new());
                }
                Err(e) => return Err(format!("{}: {e}", path.display())),
            };
            let back = theta_to_motion(&theta, &m.skeleton, m.frame_time_s).unwrap();
            // float32 features: the error is relative to the size of the body and the
            // distance travelled.
            let scale = m.skeleton.diameter().max(1.0) + root_extent(&m);
            let err = max_position_error(&m, &back) / scale;
            (err < 1e-5)
                .then_some(())
                .ok_or_else(|| format!("{}: relative FK error {err:e}", path.display()))
        })
        .collect();
    let failures: Vec<&String> = results.iter().filter_map(|r| r.as_ref().err()).collect();
    let real: Vec<&&String> = failures.iter().filter(|f| !f.is_empty()).collect();
    assert!(real.is_empty(), "{real:?}");
    let checked = results.iter().filter(|r| r.is_ok()).count();
    assert!(
        checked > 100,
        "only {checked} files have root-only translation"
    );
}

fn root_extent(m: &uvu::Motion) -> f64 {
    let t = m.local_translations();
    t.iter()
        .step_by(m.skeleton.len())
        .map(|p| p.abs().max_element())
        .fold(0.0, f64::max)
}
