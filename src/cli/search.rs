//! `uvu search`.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use uvu::model::Evaluator;
use uvu::model::text::{self, TextEncoder};
use uvu::model::tokenizer::default_model;
use uvu::search::{self, Index};

use super::Bar;

#[derive(clap::Args)]
pub struct SearchArgs {
    /// The caption to find motions for, e.g. "a dog jumps".
    #[arg(required_unless_present_any = ["like", "recall"])]
    pub text: Option<String>,
    /// The dataset folder. Its clips' motion embeddings are computed on the first search
    /// and kept there (search-index.parquet), rebuilt when the clips or the evaluator
    /// change.
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// Find motions like this one instead: a clip id of --data, or a motion file (cleaned
    /// by the built-in pipeline, as `uvu tokenize` cleans it).
    #[arg(long, value_name = "ID|FILE", conflicts_with = "text")]
    pub like: Option<String>,
    /// How many results.
    #[arg(short = 'k', default_value_t = 10, value_parser = super::positive)]
    pub k: usize,
    /// Only clips of this species (the `species` column, e.g. human, dog).
    #[arg(long)]
    pub species: Option<String>,
    /// The evaluator folder (default: the shipped default evaluator).
    #[arg(long, value_name = "DIR")]
    pub evaluator: Option<PathBuf>,
    /// Measure instead of searching: every caption of every clip of this split (train,
    /// test, all) queries that split's clips; prints R@1, R@5 and R@10 (own clip, and any
    /// clip with that caption) and the time per query.
    #[arg(long, value_name = "SPLIT", conflicts_with_all = ["text", "like"])]
    pub recall: Option<String>,
    /// Print JSON: {"results": [{"id", "score", "texts", "skeleton", "species"}]}, best first
    /// (with --recall: the measurement).
    #[arg(long)]
    pub json: bool,
}

/// `uvu search`.
pub fn search(a: &SearchArgs) -> Result<()> {
    let dir = match &a.evaluator {
        Some(d) => d.clone(),
        None => default_model("evaluator")?.dir,
    };
    let mut evaluator = Evaluator::load(&dir, 0)?;
    let mut text = TextEncoder::load(&text::default_dir(), 0)?;
    let bar = Bar::new(a.json, "clips");
    let started = std::time::Instant::now();
    let index = Index::open(&a.data, &mut evaluator, &mut text, &bar)?;
    bar.0.finish_and_clear();
    if index.built {
        eprintln!(
            "indexed {} clips in {:.1} s ({}/search-index.parquet)",
            index.clips.len(),
            started.elapsed().as_secs_f64(),
            a.data.display()
        );
    }
    if let Some(split) = &a.recall {
        let r = search::recall(&index, &mut evaluator, &mut text, split)?;
        if a.json {
            outln!("{}", serde_json::to_string(&r)?);
        } else {
            outln!(
                "split {}: {} clips, {} caption queries, {:.1} ms per query",
                r.split,
                r.clips,
                r.queries,
                r.seconds_per_query * 1e3
            );
            outln!("| hit | R@1 | R@5 | R@10 |\n|---|---|---|---|");
            for (name, v) in [("own clip", r.own), ("a clip with the caption", r.caption)] {
                outln!("| {name} | {:.3} | {:.3} | {:.3} |", v[0], v[1], v[2]);
            }
        }
        return Ok(());
    }
    let query = match (&a.text, &a.like) {
        (Some(caption), _) => search::text_query(&mut evaluator, &mut text, caption)?,
        (None, Some(like)) => match index.embedding(like) {
            Some(v) => v.to_vec(),
            None if Path::new(like).is_file() => {
                search::file_query(&mut evaluator, &mut text, Path::new(like), None)?
            }
            None => bail!(
                "--like {like:?}: neither a clip of {} nor a file",
                a.data.display()
            ),
        },
        (None, None) => bail!("give TEXT or --like"),
    };
    let hits = index.nearest(&query, a.k, a.species.as_deref());
    if a.json {
        outln!(
            "{}",
            serde_json::to_string(&serde_json::json!({ "results": hits }))?
        );
        return Ok(());
    }
    for (rank, h) in hits.iter().enumerate() {
        outln!(
            "{:>3}  {:.3}  {}  [{} {}]  {}",
            rank + 1,
            h.score,
            h.id,
            h.species,
            &h.skeleton[..h.skeleton.len().min(8)],
            h.texts.join(" | ")
        );
    }
    Ok(())
}
