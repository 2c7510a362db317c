//! The model commands of the CLI: tokenize, decode, transfer, reconstruct, eval.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};
use uvu::metrics::eval::{EvalOptions, EvalSet, EvaluatorSpace};
use uvu::model::tokenizer::default_model;
use uvu::model::{Evaluator, TextEncoder, Tokenizer, text};
use uvu::progress::Progress;
use uvu::tokenize::{self, CodesFile, Prepared};

use crate::{Bar, write_bvh};

/// The tokenizer to run and its threads.
#[derive(clap::Args)]
pub struct ModelArgs {
    /// The tokenizer folder (default: the shipped default NEC tokenizer, models/*/model.json
    /// with "default": true).
    #[arg(long, value_name = "DIR")]
    model: Option<PathBuf>,
    /// ONNX Runtime intra-op threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
}

impl ModelArgs {
    fn load(&self) -> Result<Tokenizer> {
        let dir = match &self.model {
            Some(d) => d.clone(),
            None => default_model("nec")?.dir,
        };
        Ok(Tokenizer::load(&dir, self.threads)?)
    }
}

fn text_encoder(threads: usize) -> Result<TextEncoder> {
    Ok(TextEncoder::load(&text::default_dir(), threads)?)
}

fn prepare(path: &Path, text: &mut TextEncoder) -> Result<Prepared> {
    Ok(tokenize::prepare(path, None, text)?)
}

pub fn tokenize(input: &Path, output: &Path, args: &ModelArgs) -> Result<()> {
    let mut model = args.load()?;
    let p = prepare(input, &mut text_encoder(args.threads)?)?;
    Ok(uvu::dataset::build::write_json(
        output,
        &tokenize::tokenize(&mut model, &p)?,
    )?)
}

pub fn decode(codes: &Path, skeleton: &Path, output: &Path, args: &ModelArgs) -> Result<()> {
    let codes = CodesFile::load(codes)?;
    let mut model = args.load()?;
    if codes.downsample != model.downsample() {
        bail!(
            "the codes have downsample {}, the model {} has {}",
            codes.downsample,
            model.info.name,
            model.downsample()
        );
    }
    let target = prepare(skeleton, &mut text_encoder(args.threads)?)?;
    let theta = tokenize::decode(&mut model, &codes, &target)?;
    write_bvh(&tokenize::motion_on(&target, &theta, codes.fps), output)
}

pub fn transfer(src: &Path, to: &Path, output: &Path, args: &ModelArgs) -> Result<()> {
    let mut model = args.load()?;
    let mut text = text_encoder(args.threads)?;
    let source = prepare(src, &mut text)?;
    let target = prepare(to, &mut text)?;
    let codes = tokenize::tokenize(&mut model, &source)?;
    let theta = tokenize::decode(&mut model, &codes, &target)?;
    write_bvh(&tokenize::motion_on(&target, &theta, codes.fps), output)
}

pub fn reconstruct(input: &Path, output: &Path, args: &ModelArgs, as_json: bool) -> Result<()> {
    let mut model = args.load()?;
    let p = prepare(input, &mut text_encoder(args.threads)?)?;
    let (theta, e) = tokenize::reconstruct(&mut model, &p)?;
    write_bvh(&tokenize::motion_on(&p, &theta, p.clip.fps()), output)?;
    if as_json {
        let v = json!({"model": model.info.name, "frames": p.theta.frames,
            "mpjpe": e.mpjpe, "mpjpe_nt": e.mpjpe_nt, "geodist_deg": e.geodist_deg});
        println!("{v}");
    } else {
        println!(
            "{}: MPJPE {:.4}  MPJPE-NT {:.4} (diameter units)  GeoDist {:.2} deg  ({} frames, model {})",
            input.display(),
            e.mpjpe,
            e.mpjpe_nt,
            e.geodist_deg,
            p.theta.frames,
            model.info.name
        );
    }
    Ok(())
}

pub struct EvalArgs {
    pub data: PathBuf,
    pub models: Vec<PathBuf>,
    pub evaluator: Option<PathBuf>,
    pub split: String,
    pub output: PathBuf,
    pub table: String,
    pub transfer: Option<PathBuf>,
    pub repeats: usize,
    pub threads: usize,
}

pub fn eval(a: &EvalArgs) -> Result<()> {
    let models = if a.models.is_empty() {
        vec![default_model("nec")?.dir]
    } else {
        a.models.clone()
    };
    let evaluator_dir = match &a.evaluator {
        Some(d) => d.clone(),
        None => default_model("evaluator")?.dir,
    };
    let mut text = text_encoder(a.threads)?;
    let set = EvalSet::load(&a.data, &a.split, &mut text)?;
    let aug = match &a.transfer {
        Some(dir) => Some(EvalSet::load(dir, "all", &mut text)?),
        None => None,
    };
    let mut evaluator = Evaluator::load(&evaluator_dir, a.threads)?;
    let mut space = Some(EvaluatorSpace::new(&mut evaluator, &mut text, &set)?);
    let opts = EvalOptions {
        repeats: a.repeats,
        ..EvalOptions::default()
    };
    let bar = Bar::new(false, "clips");
    bar.set_total((set.clips.len() * models.len()) as u64);
    let mut entries = Vec::new();
    for dir in &models {
        let mut workers = Tokenizer::workers(dir, a.threads)?;
        let advance = |n: usize| bar.advance(n as u64);
        let mut entry =
            uvu::metrics::eval::model_metrics(&mut workers, &set, &mut space, &opts, &advance)?;
        if let Some(aug) = &aug {
            entry["transfer"] = uvu::metrics::eval::transfer_metrics(&mut workers[0], &set, aug)?;
        }
        entries.push(entry);
    }
    bar.0.finish_and_clear();
    let truth = space
        .as_ref()
        .map(|s| uvu::metrics::eval::ground_truth_metrics(&set, s, &opts));
    let metrics = json!({
        "models": entries,
        "ground_truth": truth,
        "data": a.data.display().to_string(),
        "split": a.split,
        "evaluator": space.as_ref().map(|s| s.evaluator.info.name.clone()),
    });
    uvu::dataset::build::write_json(&a.output, &metrics)?;
    print!("{}", uvu::metrics::eval::table(&metrics, &a.table));
    if aug.is_some() {
        for m in metrics["models"].as_array().into_iter().flatten() {
            let t = &m["transfer"];
            println!(
                "transfer {}: {} pairs, MPJPE on shared joints {} (+-{}), token-distance Pearson r {} ({} pairs)",
                m["id"].as_str().unwrap_or("?"),
                t["pairs"],
                t["mpjpe_shared"],
                t["ci95"]["mpjpe_shared"],
                t["distance_pearson_r"],
                t["distance_pairs"]
            );
        }
    }
    Ok(())
}

fn read_metrics(path: &Path) -> Result<Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not a metrics.json", path.display()))
}

pub fn check(baseline: &Path, against: &Path, tolerance: f64) -> Result<()> {
    let worse =
        uvu::metrics::eval::check(&read_metrics(baseline)?, &read_metrics(against)?, tolerance);
    if worse.is_empty() {
        println!(
            "{}: no metric worse than {} by more than {:.1}%",
            against.display(),
            baseline.display(),
            100.0 * tolerance
        );
        return Ok(());
    }
    for w in &worse {
        eprintln!("worse: {w}");
    }
    bail!(
        "{} metric(s) of {} are worse than {} by more than {:.1}%",
        worse.len(),
        against.display(),
        baseline.display(),
        100.0 * tolerance
    )
}
