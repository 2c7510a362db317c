//! The BVH reader on small hand-written files: every oddity the corpus has, and the
//! errors for malformed input (their messages are snapshots).

use uvu::ingest::bvh::{self, BvhFile, ParseError};
use uvu::{Channel, Skeleton};

const TWO_JOINTS: &str = "HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT mixamorig:Spine
  {
    OFFSET 0 5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 2 0
    }
  }
}
MOTION
Frames: 2
Frame Time: .0083333
1 2 3 4 5 6 7 8 9
-1.5e1 2E-2 +3 4. -.5 6 7 8 9
";

fn read(text: &str) -> BvhFile {
    bvh::read(text.as_bytes()).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

fn error(text: &str) -> ParseError {
    bvh::read(text.as_bytes()).expect_err("a malformed file must not read")
}

fn skeleton(f: &BvhFile) -> &Skeleton {
    &f.motion.skeleton
}

#[test]
fn a_plain_file() {
    let f = read(TWO_JOINTS);
    let s = skeleton(&f);
    assert_eq!(s.names, ["Hips", "mixamorig:Spine"]);
    assert_eq!(s.parents, [None, Some(0)]);
    assert_eq!(s.end_sites.len(), 1);
    assert_eq!(f.motion.frames, 2);
    assert_eq!(f.motion.frame_time_s, 0.0083333);
    assert_eq!(
        f.motion.frame(1),
        [-15.0, 0.02, 3.0, 4.0, -0.5, 6.0, 7.0, 8.0, 9.0]
    );
    assert!(f.warnings.is_empty());
}

#[test]
fn line_ends_and_whitespace_do_not_matter() {
    let expected = read(TWO_JOINTS).motion;
    let crlf = TWO_JOINTS.replace('\n', "\r\n");
    let cr = TWO_JOINTS.replace('\n', "\r");
    let tabs = TWO_JOINTS.replace("  ", "\t").replace(' ', " \t  ");
    let no_final_newline = TWO_JOINTS.trim_end().to_string();
    let bom = format!("\u{feff}{TWO_JOINTS}");
    for text in [crlf, cr, tabs, no_final_newline, bom] {
        let f = read(&text);
        assert_eq!(f.motion, expected, "{text:?}");
        assert!(f.warnings.is_empty());
    }
}

#[test]
fn two_and_four_channel_joints_and_positions_after_rotations() {
    let text = TWO_JOINTS
        .replace(
            "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
            "CHANNELS 4 Zrotation Xrotation Xposition Yposition",
        )
        .replace(
            "CHANNELS 3 Zrotation Xrotation Yrotation",
            "CHANNELS 2 Xrotation Yrotation",
        )
        .replace(
            "1 2 3 4 5 6 7 8 9\n-1.5e1 2E-2 +3 4. -.5 6 7 8 9",
            "1 2 3 4 5 6",
        );
    let f = read(&text);
    let s = skeleton(&f);
    assert_eq!(s.rotation_order(0), "ZX");
    assert_eq!(s.rotation_order(1), "XY");
    assert_eq!(s.channels[0][2], Channel::Xposition);
    // Positions replace the offset's components; Z keeps the offset's 0.
    assert_eq!(f.motion.local_translations()[0].to_array(), [3.0, 4.0, 0.0]);
    assert_eq!(f.motion.frames, 1);
    assert_eq!(
        f.warnings,
        ["Frames: says 2 but 1 well-formed data rows follow; all 1 kept"]
    );
}

#[test]
fn names_with_spaces_and_braces_on_the_same_line() {
    let text = TWO_JOINTS
        .replace("ROOT Hips\n{", "ROOT Hips Root {")
        .replace("JOINT mixamorig:Spine\n  {", "JOINT Spine 01{");
    let f = read(&text);
    assert_eq!(skeleton(&f).names, ["Hips Root", "Spine 01"]);
}

#[test]
fn row_count_policy() {
    let more = TWO_JOINTS.replace("Frames: 2", "Frames: 1");
    let f = read(&more);
    assert_eq!(f.motion.frames, 2);
    insta::assert_snapshot!(f.warnings.join("\n"), @"Frames: says 1 but 2 well-formed data rows follow; all 2 kept");

    let fewer = TWO_JOINTS.replace("Frames: 2", "Frames: 4000000000");
    let f = read(&fewer);
    assert_eq!(
        (f.motion.frames, f.frames_declared),
        (2, Some(4_000_000_000))
    );
    assert_eq!(f.warnings.len(), 1);

    let trailing = format!("{TWO_JOINTS}1 1\n\nsome notes\n");
    let f = read(&trailing);
    assert_eq!(f.motion.frames, 2);
    insta::assert_snapshot!(f.warnings.join("\n"), @"dropped 2 line(s) after the last frame that are not frames (first at line 21, column 4: 2 values where a frame has 9)");
}

#[test]
fn malformed_files_are_errors_that_name_the_line_and_column() {
    let short_row = TWO_JOINTS.replace("1 2 3 4 5 6 7 8 9\n", "1 2 3 4 5 6 7 8 9\n1 2 3\n");
    let long_row = TWO_JOINTS.replace("1 2 3 4 5 6 7 8 9\n", "1 2 3 4 5 6 7 8 9 10\n");
    let cases = [
        ("truncated hierarchy", TWO_JOINTS[..120].to_string()),
        ("short row", short_row),
        ("long row", long_row),
        (
            "unknown channel",
            TWO_JOINTS.replace("Xrotation Yrotation\n", "Wrotation Yrotation\n"),
        ),
        ("nan", TWO_JOINTS.replace("4 5 6 7", "4 nan 6 7")),
        ("inf", TWO_JOINTS.replace("4 5 6 7", "4 -inf 6 7")),
        ("overflow", TWO_JOINTS.replace("4 5 6 7", "4 1e999 6 7")),
        (
            "not a number",
            TWO_JOINTS.replace("4 5 6 7", "4 5x 6 7\n1 2 3 4 5 6 7 8 9"),
        ),
        (
            "nan offset",
            TWO_JOINTS.replace("OFFSET 0 5 0", "OFFSET 0 NaN 0"),
        ),
        ("zero frame time", TWO_JOINTS.replace(".0083333", "0")),
        (
            "negative frame time",
            TWO_JOINTS.replace(".0083333", "-0.1"),
        ),
        (
            "frame count",
            TWO_JOINTS.replace("Frames: 2", "Frames: two"),
        ),
        (
            "no motion",
            TWO_JOINTS[..TWO_JOINTS.find("MOTION").unwrap()].to_string(),
        ),
        ("not bvh", "<html></html>".to_string()),
        ("empty", String::new()),
        (
            "channel count",
            TWO_JOINTS.replace("CHANNELS 3", "CHANNELS 9"),
        ),
        (
            "duplicate channel",
            TWO_JOINTS.replace(
                "Zrotation Xrotation Yrotation\n    End",
                "Zrotation Zrotation Yrotation\n    End",
            ),
        ),
        (
            "two roots",
            TWO_JOINTS.replace("MOTION", "ROOT Other\n{\n OFFSET 0 0 0\n}\nMOTION"),
        ),
        (
            "missing offset",
            TWO_JOINTS.replace("    OFFSET 0 5 0\n", ""),
        ),
        (
            "joint without name",
            TWO_JOINTS.replace("JOINT mixamorig:Spine", "JOINT"),
        ),
    ];
    let report: Vec<String> = cases
        .iter()
        .map(|(what, text)| format!("{what}: {}", error(text)))
        .collect();
    insta::assert_snapshot!(report.join("\n"));
}

#[test]
fn a_huge_declared_frame_count_allocates_nothing_up_front() {
    let text = TWO_JOINTS.replace("Frames: 2", &format!("Frames: {}", usize::MAX));
    let f = read(&text);
    assert_eq!(f.motion.frames, 2);
    assert!(f.motion.values.capacity() < 1000);
}

#[test]
fn a_leaf_joint_with_channels_stays_a_joint_when_written() {
    let text = TWO_JOINTS.replace("    End Site\n    {\n      OFFSET 0 2 0\n    }\n", "");
    let f = read(&text);
    assert!(skeleton(&f).end_sites.is_empty());
    let written = bvh::to_string(&f.motion);
    assert!(!written.contains("End Site"), "{written}");
    let again = read(&written);
    assert_eq!(again.motion, f.motion);
    assert_eq!(again.motion.frame(1)[6..], [7.0, 8.0, 9.0]);
}

#[test]
fn read_every_keeps_every_mth_frame_and_still_checks_the_rows_between() {
    let rows: Vec<String> = (0..7)
        .map(|t| (0..9).map(|c| format!("{}.25 ", t * 10 + c)).collect())
        .collect();
    let text = TWO_JOINTS.replace(
        "1 2 3 4 5 6 7 8 9\n-1.5e1 2E-2 +3 4. -.5 6 7 8 9\n",
        &(rows.join("\n") + "\n"),
    );
    let all = read(&text).motion;
    let (every, step) = bvh::read_every(text.as_bytes(), |frame_time| {
        assert_eq!(frame_time, 0.0083333);
        3
    })
    .unwrap();
    assert_eq!(step, 3);
    assert_eq!(every.motion, all.every(3));
    // Frames 0, 3, 6 kept (7 rows, not 2 as declared: the warning counts every row).
    assert_eq!(every.motion.frames, 3);
    assert!(
        every.warnings[0].contains("7 well-formed data rows"),
        "{:?}",
        every.warnings
    );
    // A row that is not kept is checked all the same.
    let bad = text.replace("11.25 ", "11.2.5 ");
    let err = bvh::read_every(bad.as_bytes(), |_| 3).unwrap_err();
    assert_eq!(err.line, line_of(&bad, "11.2.5"), "{err}");
}

/// The 1-based line of the first line that contains `needle`.
fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap() + 1
}
