//! Mutation tests: real files truncated and corrupted in many ways. Each mutant must read
//! to either an error that names a line and column inside the file, or a motion whose
//! row counts that disagree with `Frames:` carry a warning. Never a panic or a hang.

mod common;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

use uvu::ingest::bvh;

/// A small deterministic generator (SplitMix64), so every run tests the same mutants.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Files under 200 KB: every parser fixture and every 8th of the rest.
fn files() -> Vec<PathBuf> {
    let Some(dir) = common::data_dir() else {
        return Vec::new();
    };
    common::bvh_files(&dir)
        .into_iter()
        .filter(|p| std::fs::metadata(p).unwrap().len() < 200_000)
        .enumerate()
        .filter(|(i, p)| p.to_string_lossy().contains("fixtures") || i % 8 == 0)
        .map(|(_, p)| p)
        .collect()
}

/// The number of lines as the reader counts them (`\n`, `\r\n` and a lone `\r` end one).
fn line_count(bytes: &[u8]) -> usize {
    let mut n = 1;
    for (i, b) in bytes.iter().enumerate() {
        if *b == b'\n' || (*b == b'\r' && bytes.get(i + 1) != Some(&b'\n')) {
            n += 1;
        }
    }
    n
}

/// Reads a mutant and checks the contract; returns the error message or None.
fn check(name: &str, bytes: &[u8]) -> Option<String> {
    let result = catch_unwind(AssertUnwindSafe(|| bvh::read(bytes)))
        .unwrap_or_else(|_| panic!("{name}: the reader panicked"));
    match result {
        Err(e) => {
            assert!(
                e.line >= 1 && e.line <= line_count(bytes) && e.column >= 1,
                "{name}: error outside the file: {e}"
            );
            Some(e.to_string())
        }
        Ok(f) => {
            if f.frames_declared.is_some_and(|d| d != f.motion.frames) {
                assert!(
                    f.warnings.iter().any(|w| w.contains("Frames:")),
                    "{name}: row count differs from Frames: without a warning"
                );
            }
            let again = bvh::read(bvh::to_string(&f.motion).as_bytes()).unwrap();
            assert_eq!(again.motion, f.motion, "{name}: no lossless round trip");
            None
        }
    }
}

fn lines(bytes: &[u8]) -> Vec<&[u8]> {
    bytes.split(|b| *b == b'\n').collect()
}

/// The index of the first data row (the line after `Frame Time`), when there is one.
fn first_row(lines: &[&[u8]]) -> Option<usize> {
    lines
        .iter()
        .position(|l| l.trim_ascii_start().starts_with(b"Frame Time"))
        .map(|i| i + 1)
        .filter(|i| *i < lines.len())
}

#[test]
fn truncations_at_many_offsets() {
    let mut mutants = 0;
    for path in files() {
        let bytes = std::fs::read(&path).unwrap();
        let mut rng = Rng(bytes.len() as u64);
        // Dense over the hierarchy, sparse over the frames.
        let cuts = (0..bytes.len().min(3000))
            .step_by(7)
            .chain((0..40).map(|_| rng.below(bytes.len())));
        for cut in cuts {
            check(&format!("{} cut at {cut}", path.display()), &bytes[..cut]);
            mutants += 1;
        }
    }
    eprintln!("{mutants} truncated mutants");
}

#[test]
fn corrupted_tokens_lines_and_bytes() {
    let replacements: [&[u8]; 14] = [
        b"nan",
        b"inf",
        b"-inf",
        b"1e999",
        b"abc",
        b"",
        b"{",
        b"}",
        b"JOINT",
        b"0x1F",
        b"1.2.3",
        b"End",
        b"CHANNELS",
        b"\xff\xfe",
    ];
    let mut mutants = 0;
    for path in files() {
        let bytes = std::fs::read(&path).unwrap();
        let mut rng = Rng(7 + bytes.len() as u64);
        let name = path.display().to_string();
        for _ in 0..60 {
            let mut m = bytes.clone();
            match rng.below(4) {
                0 => {
                    // Replace one whitespace-separated token.
                    let start = rng.below(m.len());
                    let s = (start..m.len())
                        .find(|&i| !m[i].is_ascii_whitespace())
                        .unwrap_or(start);
                    let e = (s..m.len())
                        .find(|&i| m[i].is_ascii_whitespace())
                        .unwrap_or(m.len());
                    let r = replacements[rng.below(replacements.len())];
                    m.splice(s..e, r.iter().copied());
                }
                1 => {
                    // Overwrite one byte with anything.
                    let at = rng.below(m.len());
                    m[at] = (rng.next() & 0xff) as u8;
                }
                2 => {
                    // Delete a line.
                    let ls = lines(&bytes);
                    let drop = rng.below(ls.len());
                    m = ls
                        .iter()
                        .enumerate()
                        .filter(|(i, _)| *i != drop)
                        .map(|(_, l)| *l)
                        .collect::<Vec<_>>()
                        .join(&b'\n');
                }
                _ => {
                    // Duplicate a line.
                    let ls = lines(&bytes);
                    let dup = rng.below(ls.len());
                    let mut out = ls.clone();
                    out.insert(dup, ls[dup]);
                    m = out.join(&b'\n');
                }
            }
            check(&name, &m);
            mutants += 1;
        }
    }
    eprintln!("{mutants} corrupted mutants");
}

#[test]
fn a_short_row_between_frames_is_an_error_at_its_line() {
    let mut checked = 0;
    for path in files() {
        let bytes = std::fs::read(&path).unwrap();
        let file = bvh::read(&bytes).unwrap();
        let ls = lines(&bytes);
        let Some(first) = first_row(&ls) else {
            continue;
        };
        if file.motion.frames < 2 || line_count(&bytes) != ls.len() {
            continue; // needs two frames and `\n` line ends to place the row
        }
        let mut out = ls.clone();
        out.insert(first + 1, b"1 2 3");
        let err = check(&path.display().to_string(), &out.join(&b'\n')).unwrap();
        let expected = format!("line {}, column 6: 3 values where a frame has", first + 2);
        assert!(err.starts_with(&expected), "{}: {err}", path.display());
        checked += 1;
    }
    assert!(
        files().is_empty() || checked > 20,
        "only {checked} files checked"
    );
}

#[test]
fn a_non_finite_value_anywhere_in_the_frames_is_an_error_at_its_line() {
    for path in files() {
        let bytes = std::fs::read(&path).unwrap();
        let ls = lines(&bytes);
        let Some(first) = first_row(&ls) else {
            continue;
        };
        if line_count(&bytes) != ls.len() || first >= ls.len() - 1 {
            continue;
        }
        let mut rng = Rng(bytes.len() as u64);
        let row = first + rng.below(ls.len() - 1 - first);
        let tokens: Vec<&[u8]> = ls[row].split(|b| b.is_ascii_whitespace()).collect();
        if tokens.iter().all(|t| t.is_empty()) {
            continue;
        }
        let mut replaced: Vec<&[u8]> = tokens.clone();
        let k = replaced.iter().position(|t| !t.is_empty()).unwrap();
        replaced[k] = b"1e999";
        let mut out = ls.clone();
        let new_row = replaced.join(&b' ');
        out[row] = &new_row;
        let err = check(&path.display().to_string(), &out.join(&b'\n')).unwrap();
        assert!(
            err.starts_with(&format!("line {}, column ", row + 1)) && err.contains("non-finite"),
            "{}: {err}",
            path.display()
        );
    }
}
