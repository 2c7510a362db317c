//! The command line, one file per group of commands; main.rs parses and dispatches. Each
//! command has its `Args` (clap) and a function that runs it: the library does the work,
//! these files turn arguments into its options and its results into text or JSON.
//! Outputs go through [`uvu::fsio::Output`] (checked before any work), stdout through
//! [`outln!`] (a closed pipe is an error that main ends quietly, not a panic), and every
//! number through a parser here that says its range.

/// `println!` that returns the write error (a closed pipe) from the calling function.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*)?;
    }};
}

pub mod dataset;
pub mod file;
pub mod generate;
pub mod look;
pub mod model;
pub mod search;

use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use uvu::fsio::Output;
use uvu::progress::Progress;

/// An indicatif bar on stderr (hidden when stderr is not a terminal, or with --json).
pub struct Bar(pub ProgressBar);

impl Bar {
    /// A bar counting `unit` (files, clips).
    pub fn new(hidden: bool, unit: &str) -> Bar {
        let bar = if hidden {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(0)
        };
        bar.set_style(
            ProgressStyle::with_template(&format!(
                "{{bar:40}} {{pos}}/{{len}} {unit}  {{per_sec}}  ETA {{eta}}  {{elapsed}}"
            ))
            .expect("a valid template"),
        );
        Bar(bar)
    }
}

impl Progress for Bar {
    fn set_total(&self, total: u64) {
        self.0.set_length(total);
    }
    fn advance(&self, n: u64) {
        self.0.inc(n);
    }
}

/// `-o FILE` of a command that writes a motion (BVH or GLB), checked ([`Output::check`]).
pub fn motion_output(path: &std::path::Path, force: bool) -> Result<Output> {
    Ok(Output::check(path, &["bvh", "glb"], force)?)
}

/// `-o FILE` of a command that writes JSON, checked ([`Output::check`]).
pub fn json_output(path: &std::path::Path, force: bool) -> Result<Output> {
    Ok(Output::check(path, &["json"], force)?)
}

/// Writes `motion` in the format of the output's extension: GLB for `.glb` (its animation
/// named `take`), else BVH.
pub fn write_motion(motion: &uvu::Motion, take: Option<&str>, output: &Output) -> Result<()> {
    let path = match output {
        Output::File(p) => p.as_path(),
        Output::Stdout => std::path::Path::new("-"),
    };
    let bytes = uvu::ingest::encode(motion, take, path)
        .map_err(|e| anyhow::anyhow!("{}: {e}", output.shown()))?;
    Ok(output.write(&bytes)?)
}

/// Writes `value` as pretty JSON.
pub fn write_json(value: &impl serde::Serialize, output: &Output) -> Result<()> {
    let text = serde_json::to_string_pretty(value)? + "\n";
    Ok(output.write(text.as_bytes())?)
}

/// A number parsed from a flag and checked against `low..=high` (each end open or closed).
pub(super) fn number<T>(text: &str, low: (T, bool), high: (T, bool)) -> Result<T, String>
where
    T: std::str::FromStr + PartialOrd + std::fmt::Display + Copy,
{
    let x: T = text
        .trim()
        .parse()
        .map_err(|_| format!("{text:?} is not a number"))?;
    let (lo, lo_in) = low;
    let (hi, hi_in) = high;
    let above = if lo_in { x >= lo } else { x > lo };
    let below = if hi_in { x <= hi } else { x < hi };
    if above && below {
        return Ok(x);
    }
    Err(format!(
        "{x} is out of range: it must be in {}{lo}, {hi}{}",
        if lo_in { '[' } else { '(' },
        if hi_in { ']' } else { ')' }
    ))
}

/// A frame rate: (0, 1000] frames per second.
pub fn fps(text: &str) -> Result<f64, String> {
    number(text, (0.0, false), (1000.0, true))
}

/// Worker threads: 1 to 1024.
pub fn jobs(text: &str) -> Result<usize, String> {
    number(text, (1, true), (1024, true))
}

/// Threads, 0 for one per core: 0 to 1024.
pub fn threads(text: &str) -> Result<usize, String> {
    number(text, (0, true), (1024, true))
}

/// A count of variants or repeats: 0 to 1000.
pub fn count(text: &str) -> Result<usize, String> {
    number(text, (0, true), (1000, true))
}

/// A count that must be at least 1: 1 to 1000.
pub fn positive(text: &str) -> Result<usize, String> {
    number(text, (1, true), (1000, true))
}

/// A relative tolerance: [0, 10].
pub fn tolerance(text: &str) -> Result<f64, String> {
    number(text, (0.0, true), (10.0, true))
}

/// Files per chunk: 1 to 1,000,000.
pub fn chunk_files(text: &str) -> Result<usize, String> {
    number(text, (1, true), (1_000_000, true))
}

/// Whether `err` comes from writing to a closed pipe (`uvu stats | head`).
pub fn is_broken_pipe(err: &anyhow::Error) -> bool {
    let pipe = |e: &std::io::Error| e.kind() == std::io::ErrorKind::BrokenPipe;
    err.chain().any(|e| {
        e.downcast_ref::<std::io::Error>().is_some_and(pipe)
            || matches!(e.downcast_ref(), Some(uvu::fsio::FileError::Io { err, .. }) if pipe(err))
    })
}
