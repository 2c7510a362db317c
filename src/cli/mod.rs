//! The command line, one file per group of commands; main.rs parses and dispatches. Each
//! command has its `Args` (clap) and a function that runs it: the library does the work,
//! these files turn arguments into its options and its results into text or JSON.

pub mod dataset;
pub mod file;
pub mod model;

use std::path::Path;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use uvu::ingest::bvh;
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

/// Writes `motion` as BVH to `output` (a temporary file, then a rename).
pub fn write_bvh(motion: &uvu::Motion, output: &Path) -> Result<()> {
    let text = bvh::to_string(motion);
    let tmp = output.with_extension("bvh.tmp");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, output).with_context(|| format!("writing {}", output.display()))
}
