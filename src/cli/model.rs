//! The model commands: `uvu tokenize`, `decode`, `transfer`, `reconstruct`, `eval`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde_json::json;
use uvu::metrics::eval::{self, EvalOptions, EvalSet, EvaluatorSpace};
use uvu::metrics::report::{self, MetricsFile};
use uvu::model::tokenizer::default_model;
use uvu::model::{Evaluator, TextEncoder, Tokenizer, text};
use uvu::progress::Progress;
use uvu::tokenize::{self, CodesFile, Prepared};

use super::{Bar, write_bvh};

/// The clips `uvu eval` takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Split {
    Test,
    Train,
    All,
}

impl Split {
    /// The name in the shards' `split` column (`all`: every clip).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Split::Test => "test",
            Split::Train => "train",
            Split::All => "all",
        }
    }
}

/// The table `uvu eval` prints.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TableFormat {
    Md,
    Csv,
}

impl TableFormat {
    /// The name `metrics::eval::table` takes.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            TableFormat::Md => "md",
            TableFormat::Csv => "csv",
        }
    }
}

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

#[derive(clap::Args)]
pub struct TokenizeArgs {
    /// The motion file (any format `uvu info` reads).
    pub input: PathBuf,
    /// The CODES.json to write.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    #[command(flatten)]
    pub model: ModelArgs,
}

#[derive(clap::Args)]
pub struct DecodeArgs {
    /// A CODES.json from `uvu tokenize`.
    pub codes: PathBuf,
    /// The file whose skeleton the motion is decoded onto (any readable format).
    #[arg(long, value_name = "FILE")]
    pub skeleton: PathBuf,
    /// The BVH file to write.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    #[command(flatten)]
    pub model: ModelArgs,
}

#[derive(clap::Args)]
pub struct TransferArgs {
    /// The file whose motion is transferred.
    pub src: PathBuf,
    /// The file whose skeleton receives it (any readable format).
    #[arg(long = "to", value_name = "TARGET")]
    pub to: PathBuf,
    /// The BVH file to write.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    #[command(flatten)]
    pub model: ModelArgs,
}

#[derive(clap::Args)]
pub struct ReconstructArgs {
    /// The motion file.
    pub input: PathBuf,
    /// The BVH file to write.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    #[command(flatten)]
    pub model: ModelArgs,
    /// Print the metrics as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args)]
pub struct EvalArgs {
    /// The dataset folder.
    #[arg(long, required_unless_present = "check")]
    pub data: Option<PathBuf>,
    /// A tokenizer folder; repeat for several (default: the shipped default NEC one).
    #[arg(long = "model", value_name = "DIR")]
    pub models: Vec<PathBuf>,
    /// The evaluator folder (default: the shipped default evaluator).
    #[arg(long, value_name = "DIR")]
    pub evaluator: Option<PathBuf>,
    /// The split to evaluate.
    #[arg(long, value_enum, default_value_t = Split::Test)]
    pub split: Split,
    /// The metrics.json to write.
    #[arg(short = 'o', long = "output", required_unless_present = "check")]
    pub output: Option<PathBuf>,
    /// The table printed: md or csv.
    #[arg(long, value_enum, default_value_t = TableFormat::Md)]
    pub table: TableFormat,
    /// A dataset from `uvu augment --topology K` of --data: also run the transfer
    /// benchmark (each clip decoded onto its perturbed skeletons, MPJPE on the shared
    /// joints against the exact ground truth, and the token-distance correlation).
    #[arg(long, value_name = "DIR")]
    pub transfer: Option<PathBuf>,
    /// Repeats of the shuffled text metrics and diversity.
    #[arg(long, default_value_t = 20)]
    pub repeats: usize,
    /// Compare BASELINE.json against --against: non-zero exit when a metric is worse by
    /// more than --tolerance (relative), in its own direction.
    #[arg(long, value_name = "BASELINE.json", requires = "against")]
    pub check: Option<PathBuf>,
    /// The metrics.json checked against the baseline.
    #[arg(long, value_name = "metrics.json")]
    pub against: Option<PathBuf>,
    /// Relative tolerance of --check.
    #[arg(long, default_value_t = 0.02)]
    pub tolerance: f64,
    /// Cores to use (0: all): that many tokenizer copies run batches side by side,
    /// each single-threaded; the text encoder and evaluator take as many intra-op
    /// threads.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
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

/// `uvu tokenize`.
pub fn tokenize(a: &TokenizeArgs) -> Result<()> {
    let args = &a.model;
    let mut model = args.load()?;
    let p = prepare(&a.input, &mut text_encoder(args.threads)?)?;
    Ok(uvu::dataset::build::write_json(
        &a.output,
        &tokenize::tokenize(&mut model, &p)?,
    )?)
}

/// `uvu decode`.
pub fn decode(a: &DecodeArgs) -> Result<()> {
    let (args, output) = (&a.model, &a.output);
    let codes = CodesFile::load(&a.codes)?;
    let mut model = args.load()?;
    if codes.downsample != model.downsample() {
        bail!(
            "the codes have downsample {}, the model {} has {}",
            codes.downsample,
            model.info.name,
            model.downsample()
        );
    }
    let target = prepare(&a.skeleton, &mut text_encoder(args.threads)?)?;
    let theta = tokenize::decode(&mut model, &codes, &target)?;
    write_bvh(&tokenize::motion_on(&target, &theta, codes.fps), output)
}

/// `uvu transfer`.
pub fn transfer(a: &TransferArgs) -> Result<()> {
    let (args, output) = (&a.model, &a.output);
    let mut model = args.load()?;
    let mut text = text_encoder(args.threads)?;
    let source = prepare(&a.src, &mut text)?;
    let target = prepare(&a.to, &mut text)?;
    let codes = tokenize::tokenize(&mut model, &source)?;
    let theta = tokenize::decode(&mut model, &codes, &target)?;
    write_bvh(&tokenize::motion_on(&target, &theta, codes.fps), output)
}

/// `uvu reconstruct`.
pub fn reconstruct(a: &ReconstructArgs) -> Result<()> {
    let (input, output, args, as_json) = (&a.input, &a.output, &a.model, a.json);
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

/// `uvu eval`, or with --check the comparison of two metrics files.
pub fn eval(a: &EvalArgs) -> Result<()> {
    if let (Some(baseline), Some(against)) = (&a.check, &a.against) {
        return check(baseline, against, a.tolerance);
    }
    let data = a.data.as_ref().context("--data is required")?;
    let output = a.output.as_ref().context("-o is required")?;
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
    let set = EvalSet::load(data, a.split.name(), &mut text)?;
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
        let mut entry = eval::model_metrics(&mut workers, &set, &mut space, &opts, &advance)?;
        if let Some(aug) = &aug {
            entry.transfer = Some(eval::transfer_metrics(&mut workers[0], &set, aug)?);
        }
        entries.push(entry);
    }
    bar.0.finish_and_clear();
    let metrics = MetricsFile {
        models: entries,
        ground_truth: space
            .as_ref()
            .map(|s| eval::ground_truth_metrics(&set, s, &opts)),
        data: data.display().to_string(),
        split: a.split.name().to_string(),
        evaluator: space.as_ref().map(|s| s.evaluator.info.name.clone()),
    };
    uvu::dataset::build::write_json(output, &metrics)?;
    print!("{}", report::table(&metrics, a.table.name()));
    let shown = |x: Option<f64>| x.map_or("null".to_string(), |x| x.to_string());
    for m in &metrics.models {
        if let Some(t) = &m.transfer {
            println!(
                "transfer {}: {} pairs, MPJPE on shared joints {} (+-{}), token-distance Pearson r {} ({} pairs)",
                m.id,
                t.pairs,
                shown(t.mpjpe_shared),
                shown(t.ci95.mpjpe_shared),
                shown(t.distance_pearson_r),
                t.distance_pairs
            );
        }
    }
    Ok(())
}

fn read_metrics(path: &Path) -> Result<MetricsFile> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not a metrics.json", path.display()))
}

fn check(baseline: &Path, against: &Path, tolerance: f64) -> Result<()> {
    let worse = report::check(&read_metrics(baseline)?, &read_metrics(against)?, tolerance);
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
