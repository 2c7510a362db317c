//! Joint-name standardization on every skeleton of the development corpus: canonical names
//! are unique, roots are `Hips` or a dummy `Root`, and what stays unmapped is printed and
//! bounded (run with `--nocapture` to see the table).

mod common;

use std::collections::{BTreeMap, HashSet};
use std::path::Path;

use rayon::prelude::*;
use uvu::clean::names::standardize;
use uvu::ingest::bvh;

/// Partial-body test skeletons whose root is a limb joint, by design of their source.
const LIMB_ROOTS: &[&str] = &[
    "human/cmu/tmoco_ik/bvh/arm.bvh", // Shoulder > Elbow > Wrist, an IK demo
];

/// Measured on the 663 files (see the printout): 143 of 18,594 joint occurrences (0.77%)
/// stay unmapped, 133 of 18,369 (0.72%) without the OpenCollar face and attachments; 22 of
/// the 525 distinct (folder, name) pairs (4.2%), 18 of 478 (3.8%) without them. Nearly
/// all are Labrador helpers (Footsteps, Armor, the side strap `Dog_LeftTail*`). The bounds
/// leave a little room, no more.
const MAX_UNMAPPED_OCCURRENCES: f64 = 0.01;
const MAX_UNMAPPED_DISTINCT: f64 = 0.05;

/// A Second Life face joint or attachment of OpenCollar, reported apart (most of the face
/// is mapped, so both shares are bounded).
fn opencollar_face_or_attachment(folder: &str, raw: &str) -> bool {
    folder == "human/opencollar" && (raw.starts_with("mFace") || raw.starts_with("cyl_"))
}

struct Skeleton {
    folder: String,
    file: String,
    raw: Vec<String>,
    canonical: Vec<String>,
    unmapped: Vec<usize>,
}

fn standardize_file(dir: &Path, path: &Path) -> Skeleton {
    let motion = bvh::read_file(path).unwrap().motion;
    let rel = path
        .strip_prefix(dir)
        .unwrap()
        .to_string_lossy()
        .replace('\\', "/");
    let folder = rel.split('/').take(2).collect::<Vec<_>>().join("/");
    let out = standardize(&motion.skeleton.names, &motion.skeleton.parents);
    Skeleton {
        folder,
        file: rel,
        raw: motion.skeleton.names,
        canonical: out.canonical,
        unmapped: out.unmapped,
    }
}

#[test]
fn corpus_names_standardize() {
    let Some(dir) = common::data_dir() else {
        return;
    };
    let files = common::bvh_files(&dir);
    let skeletons: Vec<Skeleton> = files
        .par_iter()
        .map(|f| standardize_file(&dir, f))
        .collect();

    let mut problems = Vec::new();
    let mut occurrences = 0usize;
    let mut unmapped_occurrences = 0usize;
    let mut occurrences_body = 0usize;
    let mut unmapped_body = 0usize;
    // (folder, raw) -> (occurrences, stripped name, unmapped)
    let mut distinct: BTreeMap<(String, String), (usize, String, bool)> = BTreeMap::new();
    for s in &skeletons {
        // (a) unique within the skeleton
        let unique: HashSet<&String> = s.canonical.iter().collect();
        if unique.len() != s.canonical.len() {
            problems.push(format!("{}: names repeat: {:?}", s.file, s.canonical));
        }
        // (b) the root is the pelvis or a dummy root
        let root = s.canonical.first().map(String::as_str);
        if !matches!(root, Some("Hips" | "Root")) && !LIMB_ROOTS.contains(&s.file.as_str()) {
            problems.push(format!("{}: root {:?} -> {root:?}", s.file, s.raw.first()));
        }
        let unmapped: HashSet<usize> = s.unmapped.iter().copied().collect();
        for (j, raw) in s.raw.iter().enumerate() {
            let missed = unmapped.contains(&j);
            occurrences += 1;
            unmapped_occurrences += usize::from(missed);
            if !opencollar_face_or_attachment(&s.folder, raw) {
                occurrences_body += 1;
                unmapped_body += usize::from(missed);
            }
            let entry = distinct.entry((s.folder.clone(), raw.clone())).or_insert((
                0,
                s.canonical[j].clone(),
                missed,
            ));
            entry.0 += 1;
        }
    }

    // (c) what stays unmapped
    let mut missed: Vec<_> = distinct.iter().filter(|(_, v)| v.2).collect();
    missed.sort_by(|a, b| b.1.0.cmp(&a.1.0).then(a.0.cmp(b.0)));
    eprintln!("unmapped joint names (occurrences, folder, raw name -> kept as):");
    for ((folder, raw), (count, kept, _)) in &missed {
        eprintln!("{count:6}  {folder:20} {raw} -> {kept}");
    }
    let share = unmapped_occurrences as f64 / occurrences as f64;
    let share_body = unmapped_body as f64 / occurrences_body as f64;
    let share_distinct = missed.len() as f64 / distinct.len() as f64;
    let body = |((folder, raw), _): &(&(String, String), &(usize, String, bool))| {
        !opencollar_face_or_attachment(folder, raw)
    };
    let distinct_body = distinct.iter().filter(body).count();
    let missed_body = missed.iter().copied().filter(body).count();
    let share_distinct_body = missed_body as f64 / distinct_body as f64;
    eprintln!(
        "{} files; joint occurrences: {unmapped_occurrences} of {occurrences} unmapped \
         ({:.2}%); without OpenCollar face/attachments: {unmapped_body} of \
         {occurrences_body} ({:.2}%); distinct (folder, name): {} of {} ({:.1}%), without \
         OpenCollar face/attachments: {missed_body} of {distinct_body} ({:.1}%)",
        skeletons.len(),
        100.0 * share,
        100.0 * share_body,
        missed.len(),
        distinct.len(),
        100.0 * share_distinct,
        100.0 * share_distinct_body,
    );

    assert!(problems.is_empty(), "{}", problems.join("\n"));
    assert!(
        share < MAX_UNMAPPED_OCCURRENCES,
        "unmapped share {share:.4}"
    );
    assert!(
        share_body < MAX_UNMAPPED_OCCURRENCES,
        "unmapped share {share_body:.4}"
    );
    assert!(
        share_distinct < MAX_UNMAPPED_DISTINCT,
        "distinct unmapped {share_distinct:.3}"
    );
    assert!(
        share_distinct_body < MAX_UNMAPPED_DISTINCT,
        "distinct unmapped {share_distinct_body:.3}"
    );
}
