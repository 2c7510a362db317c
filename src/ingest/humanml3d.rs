//! HumanML3D's side files: `index.csv` (which AMASS frames become which clip),
//! `texts/NAME.txt` (captions) and the split files (`train.txt`, `val.txt`, `test.txt`).
//!
//! Facts from HumanML3D's raw_pose_processing.ipynb (EricGuo5513/HumanML3D) that this
//! module follows:
//! - `source_path` names the notebook's `./pose_data/DATASET/.../NAME.npy`, written from
//!   `./amass_data/DATASET/.../NAME.npz` by `path.replace('./amass_data', './pose_data')`
//!   with `.npz` -> `.npy`; so `./pose_data/X.npy` is the AMASS file `X.npz` (relative to
//!   the AMASS root). `./pose_data/humanact12/...` rows are HumanAct12, shipped by
//!   HumanML3D as joint positions without SMPL parameters: they have no AMASS file.
//! - `start_frame` / `end_frame` count frames at 20 fps (after AMASS is downsampled by
//!   `int(fps / 20)`), after a per-dataset trim of the first frames ([`trim_frames`]), and
//!   cut like a Python slice `data[start:end]` (a negative end counts from the end).
//! - Mirrored copies are named `M` + new_name, and the split files list them (in the same
//!   split as their source: checked on the real files, 14,614 of 14,614).

use std::collections::HashMap;

use thiserror::Error;

/// HumanML3D's frame rate.
pub const FPS: f64 = 20.0;

/// A malformed HumanML3D side file, with its line (1-based).
#[derive(Clone, Debug, Error, PartialEq)]
#[error("{path}: line {line}: {message}")]
pub struct SideFileError {
    pub path: String,
    pub line: usize,
    pub message: String,
}

/// One row of `index.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct IndexRow {
    /// The line in index.csv (1-based; the header is line 1).
    pub line: usize,
    /// As written, e.g. `./pose_data/KIT/3/kick_high_left02_poses.npy`.
    pub source_path: String,
    pub start_frame: i64,
    pub end_frame: i64,
    /// The clip's name without `.npy`, e.g. `000000`.
    pub name: String,
}

/// Parses `index.csv` (`source_path,start_frame,end_frame,new_name`).
pub fn parse_index(text: &str, path: &str) -> Result<Vec<IndexRow>, SideFileError> {
    let err = |line: usize, message: String| SideFileError {
        path: path.into(),
        line,
        message,
    };
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim() == "source_path,start_frame,end_frame,new_name" => {}
        _ => {
            return Err(err(
                1,
                "expected the header source_path,start_frame,end_frame,new_name".into(),
            ));
        }
    }
    let mut rows = Vec::new();
    for (i, l) in lines {
        let line = i + 1;
        if l.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = l.trim().split(',').collect();
        let [source, start, end, name] = fields[..] else {
            return Err(err(line, format!("{} fields, expected 4", fields.len())));
        };
        let int = |s: &str, what: &str| {
            s.parse::<i64>()
                .map_err(|_| err(line, format!("{what} {s:?} is not an integer")))
        };
        rows.push(IndexRow {
            line,
            source_path: source.to_string(),
            start_frame: int(start, "start_frame")?,
            end_frame: int(end, "end_frame")?,
            name: name.strip_suffix(".npy").unwrap_or(name).to_string(),
        });
    }
    Ok(rows)
}

/// The AMASS file of an index source path, relative to the AMASS root
/// (`./pose_data/KIT/3/x_poses.npy` -> `KIT/3/x_poses.npz`); None for HumanAct12 and for
/// paths outside `pose_data/`.
#[must_use]
pub fn amass_path(source_path: &str) -> Option<String> {
    let rel = source_path.strip_prefix("./").unwrap_or(source_path);
    let rel = rel.strip_prefix("pose_data/")?;
    if rel.starts_with("humanact12/") {
        return None;
    }
    Some(format!("{}.npz", rel.strip_suffix(".npy").unwrap_or(rel)))
}

/// Frames (at 20 fps) HumanML3D drops from the start of some datasets before cutting
/// (raw_pose_processing.ipynb: 3 s of Eyes_Japan_Dataset and MPI_HDM05, 1 s of
/// TotalCapture and MPI_Limits, `int(0.5 * 20)` of Transitions_mocap).
#[must_use]
pub fn trim_frames(source_path: &str) -> usize {
    let fps = FPS as usize;
    if source_path.contains("Eyes_Japan_Dataset") || source_path.contains("MPI_HDM05") {
        3 * fps
    } else if source_path.contains("TotalCapture") || source_path.contains("MPI_Limits") {
        fps
    } else if source_path.contains("Transitions_mocap") {
        fps / 2
    } else {
        0
    }
}

/// The frames `[start, end)` of a sequence of `frames` that the Python slice
/// `data[start:end]` selects (negative bounds count from the end, bounds are clamped),
/// or why it selects nothing.
pub fn slice_range(frames: usize, start: i64, end: i64) -> Result<(usize, usize), String> {
    let n = frames as i64;
    let clamp = |v: i64| if v < 0 { (v + n).max(0) } else { v.min(n) };
    let (s, e) = (clamp(start), clamp(end));
    if s >= e {
        return Err(format!(
            "frames {start}..{end} select nothing of {frames} frames (20 fps)"
        ));
    }
    Ok((s as usize, e as usize))
}

/// One caption line of `texts/NAME.txt`: `caption#tokens#from#to`.
#[derive(Clone, Debug, PartialEq)]
pub struct Caption {
    pub text: String,
    /// The POS-tagged tokens, as written (`a/DET man/NOUN ...`).
    pub tokens: String,
    /// Seconds from the clip's start; `from == to == 0` means the whole clip.
    pub from_s: f64,
    pub to_s: f64,
}

impl Caption {
    /// Whether the caption describes the whole clip (`0#0`; HumanML3D reads `nan` as 0).
    #[must_use]
    pub fn is_whole(&self) -> bool {
        self.from_s == 0.0 && self.to_s == 0.0
    }

    /// The clip frames `[from, to)` at 20 fps it describes, as HumanML3D's loader cuts
    /// them (`motion[int(from * 20):int(to * 20)]`); the whole clip for `0#0`.
    #[must_use]
    pub fn frames(&self, clip_frames: usize) -> (usize, usize) {
        if self.is_whole() {
            return (0, clip_frames);
        }
        let f = |s: f64| ((s * FPS) as usize).min(clip_frames);
        (f(self.from_s), f(self.to_s))
    }
}

/// Parses a caption file. The caption is everything before the last three `#`s (so a
/// caption holding `#` survives); `nan` times read as 0, as HumanML3D's loader does.
pub fn parse_captions(text: &str, path: &str) -> Result<Vec<Caption>, SideFileError> {
    let mut out = Vec::new();
    for (i, l) in text.lines().enumerate() {
        let l = l.trim();
        if l.is_empty() {
            continue;
        }
        let err = |message: String| SideFileError {
            path: path.into(),
            line: i + 1,
            message,
        };
        let parts: Vec<&str> = l.rsplitn(4, '#').collect();
        let [to, from, tokens, caption] = parts[..] else {
            return Err(err("expected caption#tokens#from#to".into()));
        };
        let time = |s: &str, what: &str| -> Result<f64, SideFileError> {
            let v: f64 = s
                .trim()
                .parse()
                .map_err(|_| err(format!("{what} {s:?} is not a number of seconds")))?;
            match v {
                v if v.is_nan() => Ok(0.0),
                v if v.is_finite() && v >= 0.0 => Ok(v),
                _ => Err(err(format!("{what} {s:?} is not a time >= 0"))),
            }
        };
        let (from_s, to_s) = (time(from, "from")?, time(to, "to")?);
        if !(from_s == 0.0 && to_s == 0.0) && to_s <= from_s {
            return Err(err(format!("sub-range {from_s}..{to_s} s is empty")));
        }
        out.push(Caption {
            text: caption.trim().to_string(),
            tokens: tokens.to_string(),
            from_s,
            to_s,
        });
    }
    Ok(out)
}

/// The captions of a window of `len` frames starting at clip frame `start` of a clip of
/// `clip_frames` frames: whole-clip captions on every window, sub-range captions on the
/// windows their frames overlap.
#[must_use]
pub fn window_texts(
    captions: &[Caption],
    clip_frames: usize,
    start: usize,
    len: usize,
) -> Vec<String> {
    captions
        .iter()
        .filter(|c| {
            let (a, b) = c.frames(clip_frames);
            a < start + len && start < b
        })
        .map(|c| c.text.clone())
        .collect()
}

/// A caption with `left` and `right` swapped (whole words, keeping case), for a mirrored
/// copy whose own caption file is absent: HumanML3D's `M` captions are the source's
/// with the sides swapped.
#[must_use]
pub fn swap_sides(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut word = String::new();
    let flush = |word: &mut String, out: &mut String| {
        let swapped = match word.as_str() {
            "left" => "right",
            "right" => "left",
            "Left" => "Right",
            "Right" => "Left",
            "LEFT" => "RIGHT",
            "RIGHT" => "LEFT",
            w => w,
        };
        out.push_str(swapped);
        word.clear();
    };
    for ch in text.chars() {
        if ch.is_alphanumeric() {
            word.push(ch);
        } else {
            flush(&mut word, &mut out);
            out.push(ch);
        }
    }
    flush(&mut word, &mut out);
    out
}

/// The split of every name listed in the split files, from `(split, file text)` pairs.
/// A name listed in two splits is an error.
pub fn parse_splits(
    files: &[(&'static str, String, String)],
) -> Result<HashMap<String, &'static str>, SideFileError> {
    let mut out: HashMap<String, &'static str> = HashMap::new();
    for (split, path, text) in files {
        for (i, l) in text.lines().enumerate() {
            let name = l.trim();
            if name.is_empty() {
                continue;
            }
            if let Some(other) = out.insert(name.to_string(), split)
                && other != *split
            {
                return Err(SideFileError {
                    path: path.clone(),
                    line: i + 1,
                    message: format!("{name} is in {other} and in {split}"),
                });
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_rows_parse_and_map_to_amass_files() {
        let text = "source_path,start_frame,end_frame,new_name\n\
                    ./pose_data/KIT/3/kick_high_left02_poses.npy,0,117,000000.npy\n\
                    ./pose_data/humanact12/humanact12/P11G01R02F1812T1847A0402.npy,0,-1,000001.npy\n";
        let rows = parse_index(text, "index.csv").unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!((rows[0].line, rows[0].name.as_str()), (2, "000000"));
        assert_eq!(
            amass_path(&rows[0].source_path).as_deref(),
            Some("KIT/3/kick_high_left02_poses.npz")
        );
        assert_eq!(amass_path(&rows[1].source_path), None);
        let bad = parse_index(
            "source_path,start_frame,end_frame,new_name\na,b,1,x.npy\n",
            "i.csv",
        );
        assert_eq!(
            bad.unwrap_err().to_string(),
            "i.csv: line 2: start_frame \"b\" is not an integer"
        );
    }

    #[test]
    fn slices_follow_python() {
        assert_eq!(slice_range(100, 0, 117), Ok((0, 100)));
        assert_eq!(slice_range(100, 10, -1), Ok((10, 99)));
        assert_eq!(slice_range(100, 5, 20), Ok((5, 20)));
        assert!(slice_range(100, 100, 120).is_err());
        assert!(slice_range(100, 30, 20).is_err());
        assert_eq!(trim_frames("./pose_data/MPI_HDM05/x.npy"), 60);
        assert_eq!(trim_frames("./pose_data/Transitions_mocap/x.npy"), 10);
        assert_eq!(trim_frames("./pose_data/KIT/x.npy"), 0);
    }

    #[test]
    fn captions_whole_and_sub_ranges() {
        let text = "a man kicks.#a/DET man/NOUN kick/VERB#0.0#0.0\n\
                    he waves # twice#he/PRON wave/VERB#1.5#3.0\n\
                    then sits#then/ADV sit/VERB#nan#nan\n";
        let c = parse_captions(text, "t.txt").unwrap();
        assert_eq!(c.len(), 3);
        assert_eq!(c[1].text, "he waves # twice");
        assert_eq!(c[1].frames(200), (30, 60));
        assert!(c[2].is_whole());
        assert_eq!(window_texts(&c, 300, 0, 20), ["a man kicks.", "then sits"]);
        assert_eq!(window_texts(&c, 300, 20, 20).len(), 3);
        assert_eq!(window_texts(&c, 300, 60, 20).len(), 2);
        assert!(parse_captions("no hashes here", "t.txt").is_err());
        assert!(parse_captions("x#y#3#1", "t.txt").is_err());
    }

    #[test]
    fn sides_swap_as_whole_words() {
        assert_eq!(
            swap_sides("Left foot, then right hand; leftover"),
            "Right foot, then left hand; leftover"
        );
    }

    #[test]
    fn splits_refuse_a_name_in_two_splits() {
        let s = parse_splits(&[
            ("train", "train.txt".into(), "000001\nM000001\n".into()),
            ("test", "test.txt".into(), "000002\n".into()),
        ])
        .unwrap();
        assert_eq!(s["M000001"], "train");
        let bad = parse_splits(&[
            ("train", "train.txt".into(), "000001\n".into()),
            ("test", "test.txt".into(), "000001\n".into()),
        ]);
        assert!(bad.is_err());
    }
}
