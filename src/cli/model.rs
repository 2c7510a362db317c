//! The model commands: `uvu tokenize`, `decode`, `transfer`, `reconstruct`, `denoise`,
//! `compose`, `eval`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde_json::json;
use uvu::generate::Sampling;
use uvu::generate::eval::{GenerationOptions, generation_metrics};
use uvu::metrics::eval::{self, EvalOptions, EvalSet, EvaluatorSpace};
use uvu::metrics::report::{self, MetricsFile};
use uvu::model::tokenizer::default_model;
use uvu::model::{Evaluator, ModelInfo, TextEncoder, Tokenizer, text};
use uvu::progress::Progress;
use uvu::tokenize::{self, CodesFile, Prepared};

use super::{Bar, json_output, motion_output, write_json, write_motion};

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

fn samples(text: &str) -> Result<usize, String> {
    super::number(text, (1, true), (100, true))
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
    /// ONNX Runtime intra-op threads, 0 to 1024 (0: one per core).
    #[arg(long, default_value_t = 0, value_parser = super::threads, allow_hyphen_values = true)]
    threads: usize,
}

/// The output file of a model command.
#[derive(clap::Args)]
pub struct OutputArgs {
    /// The file to write (- for stdout).
    #[arg(short = 'o', long = "output")]
    pub(super) output: PathBuf,
    /// Replace the output file if it exists.
    #[arg(long)]
    pub(super) force: bool,
}

/// The skeleton a written motion is on.
#[derive(clap::Args)]
pub struct SkeletonArgs {
    /// Write on the file's own skeleton as read (every joint, with a dummy root or helper
    /// joints the cleaning dropped, which keep their first frame's pose) instead of the
    /// cleaned one.
    #[arg(long)]
    pub(super) raw_skeleton: bool,
}

#[derive(clap::Args)]
pub struct TokenizeArgs {
    /// The motion file (any format `uvu info` reads).
    pub input: PathBuf,
    /// The take to read (an FBX stack or glTF animation name); default: the first.
    #[arg(long, value_name = "NAME")]
    pub take: Option<String>,
    /// The CODES.json to write.
    #[command(flatten)]
    pub output: OutputArgs,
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
    /// The take of --skeleton to read; default: the first.
    #[arg(long, value_name = "NAME")]
    pub take: Option<String>,
    /// The file to write: .bvh, or .glb (glTF binary); - for BVH on stdout.
    #[command(flatten)]
    pub output: OutputArgs,
    #[command(flatten)]
    pub skeleton_args: SkeletonArgs,
    #[command(flatten)]
    pub model: ModelArgs,
}

#[derive(clap::Args)]
pub struct TransferArgs {
    /// The file whose motion is transferred.
    pub src: PathBuf,
    /// The take of SRC to read; default: the first.
    #[arg(long, value_name = "NAME")]
    pub take: Option<String>,
    /// The file whose skeleton receives it (any readable format).
    #[arg(long = "to", value_name = "TARGET")]
    pub to: PathBuf,
    /// The take of TARGET to read; default: the first.
    #[arg(long, value_name = "NAME")]
    pub to_take: Option<String>,
    /// The file to write: .bvh, or .glb (glTF binary); - for BVH on stdout.
    #[command(flatten)]
    pub output: OutputArgs,
    #[command(flatten)]
    pub skeleton_args: SkeletonArgs,
    #[command(flatten)]
    pub model: ModelArgs,
}

#[derive(clap::Args)]
pub struct DenoiseArgs {
    /// The motion file (any format `uvu info` reads).
    pub input: PathBuf,
    /// The take to read; default: the first.
    #[arg(long, value_name = "NAME")]
    pub take: Option<String>,
    /// The file to write: .bvh, or .glb (glTF binary); - for BVH on stdout.
    #[command(flatten)]
    pub output: OutputArgs,
    #[command(flatten)]
    pub skeleton_args: SkeletonArgs,
    /// Keep the input's root trajectory exactly (only the poses come from the codes).
    #[arg(long)]
    pub keep_trajectory: bool,
    #[command(flatten)]
    pub model: ModelArgs,
}

/// How `uvu compose` makes each seam.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum JoinMethod {
    /// The parts' codes one after the other, decoded together: the decoder makes it.
    Tokens,
    /// The motions one after the other (the root path goes on, the pose jumps).
    Concat,
    /// A linear blend over --blend frames centred on the seam.
    Crossfade,
}

#[derive(clap::Args)]
pub struct ComposeArgs {
    /// The motion files in order, two or more (any readable format, each its first take);
    /// the result is on the first one's skeleton, the others transferred onto it.
    #[arg(required = true, num_args = 2.., value_name = "FILE")]
    pub inputs: Vec<PathBuf>,
    /// The file to write: .bvh, or .glb (glTF binary); - for BVH on stdout.
    #[command(flatten)]
    pub output: OutputArgs,
    #[command(flatten)]
    pub skeleton_args: SkeletonArgs,
    /// How each seam is made (concat and crossfade are the baselines to compare with).
    #[arg(long, value_enum, default_value_t = JoinMethod::Tokens)]
    pub method: JoinMethod,
    /// The crossfade's length in frames, 1 to 1000 (with --method crossfade; default 8).
    #[arg(long, value_name = "FRAMES", value_parser = super::positive, allow_hyphen_values = true)]
    pub blend: Option<usize>,
    #[command(flatten)]
    pub model: ModelArgs,
}

#[derive(clap::Args)]
pub struct ReconstructArgs {
    /// The motion file.
    pub input: PathBuf,
    /// The take to read; default: the first.
    #[arg(long, value_name = "NAME")]
    pub take: Option<String>,
    /// The file to write: .bvh, or .glb (glTF binary); - for BVH on stdout.
    #[command(flatten)]
    pub output: OutputArgs,
    #[command(flatten)]
    pub skeleton_args: SkeletonArgs,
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
    /// The metrics.json to write (- for stdout).
    #[arg(short = 'o', long = "output", required_unless_present = "check")]
    pub output: Option<PathBuf>,
    /// Replace the metrics file if it exists.
    #[arg(long)]
    pub force: bool,
    /// The table printed: md or csv.
    #[arg(long, value_enum, default_value_t = TableFormat::Md)]
    pub table: TableFormat,
    /// A dataset from `uvu augment --topology K` of --data: also run the transfer
    /// benchmark (each clip decoded onto its perturbed skeletons, MPJPE on the shared
    /// joints against the exact ground truth, and the token-distance correlation).
    #[arg(long, value_name = "DIR")]
    pub transfer: Option<PathBuf>,
    /// A generator folder: benchmark text to motion instead of tokenizers. Each captioned
    /// clip of the split is generated for one of its captions on its own skeleton and
    /// length, beside the clip through the generator's tokenizer (`reconstruction`), the
    /// train clips nearest the caption (`retrieval`), random train clips (`random`) and
    /// the clip itself (ground truth): FID, R-Precision, matching score, diversity,
    /// multimodality; and each species' captions decoded on the other species' most used
    /// train skeleton (`human on quadruped`).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["models", "transfer"])]
    pub generate: Option<PathBuf>,
    /// With --generate: motions per caption, 1 to 100 (multimodality needs 2).
    #[arg(long, default_value_t = 3, value_parser = samples, allow_hyphen_values = true, requires = "generate")]
    pub samples: usize,
    /// With --generate: the classifier-free guidance, 0 to 20.
    #[arg(long, default_value_t = Sampling::default().guidance, value_parser = super::generate::guidance, allow_hyphen_values = true, requires = "generate")]
    pub guidance: f32,
    /// With --generate: the softmax temperature, 0 to 10.
    #[arg(long, default_value_t = Sampling::default().temperature, value_parser = super::generate::temperature, allow_hyphen_values = true, requires = "generate")]
    pub temperature: f32,
    /// Repeats of the shuffled text metrics and diversity, 1 to 1000.
    #[arg(long, default_value_t = 20, value_parser = super::positive, allow_hyphen_values = true)]
    pub repeats: usize,
    /// Compare BASELINE.json against --against: non-zero exit when a metric is worse by
    /// more than --tolerance (relative), in its own direction.
    #[arg(long, value_name = "BASELINE.json", requires = "against")]
    pub check: Option<PathBuf>,
    /// The metrics.json checked against the baseline.
    #[arg(long, value_name = "metrics.json")]
    pub against: Option<PathBuf>,
    /// Relative tolerance of --check, in [0, 10].
    #[arg(long, default_value_t = 0.02, value_parser = super::tolerance, allow_hyphen_values = true)]
    pub tolerance: f64,
    /// Cores to use, 0 to 1024 (0: all): that many tokenizer copies run batches side by
    /// side, each single-threaded; the text encoder and evaluator take as many intra-op
    /// threads.
    #[arg(long, default_value_t = 0, value_parser = super::threads, allow_hyphen_values = true)]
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

pub(super) fn text_encoder(threads: usize) -> Result<TextEncoder> {
    Ok(TextEncoder::load(&text::default_dir(), threads)?)
}

/// A motion file read before any model loads (a bad file fails fast), and its take.
pub(super) struct Input<'a> {
    path: &'a Path,
    takes: Vec<uvu::ingest::Take>,
    take: Option<&'a str>,
}

impl<'a> Input<'a> {
    /// Every take of `path`.
    pub(super) fn read(path: &'a Path, take: Option<&'a str>) -> Result<Input<'a>> {
        let takes = uvu::ingest::read_path(path, None)?;
        Ok(Input { path, takes, take })
    }

    /// Every take of a target file, at rest when it has no animation.
    pub(super) fn target(path: &'a Path, take: Option<&'a str>) -> Result<Input<'a>> {
        let takes = uvu::ingest::read_skeleton_path(path)?;
        Ok(Input { path, takes, take })
    }

    pub(super) fn prepare(self, text: &mut TextEncoder) -> Result<Prepared> {
        Ok(tokenize::prepare_takes(
            self.path, self.takes, self.take, text,
        )?)
    }
}

/// `uvu tokenize`.
pub fn tokenize(a: &TokenizeArgs) -> Result<()> {
    let args = &a.model;
    let output = json_output(&a.output.output, a.output.force)?;
    let input = Input::read(&a.input, a.take.as_deref())?;
    let mut model = args.load()?;
    let p = input.prepare(&mut text_encoder(args.threads)?)?;
    write_json(&tokenize::tokenize(&mut model, &p)?, &output)
}

/// `uvu decode`.
pub fn decode(a: &DecodeArgs) -> Result<()> {
    let args = &a.model;
    let output = motion_output(&a.output.output, a.output.force)?;
    let codes = CodesFile::load(&a.codes)?;
    let target = Input::target(&a.skeleton, a.take.as_deref())?;
    let mut model = args.load()?;
    tokenize::check_codes(&model, &codes).with_context(|| a.codes.display().to_string())?;
    let target = target.prepare(&mut text_encoder(args.threads)?)?;
    let theta = tokenize::decode(&mut model, &codes, &target)?;
    write_motion(
        &tokenize::motion_on(&target, &theta, codes.fps, a.skeleton_args.raw_skeleton),
        None,
        &output,
    )
}

/// `uvu transfer`.
pub fn transfer(a: &TransferArgs) -> Result<()> {
    let args = &a.model;
    let output = motion_output(&a.output.output, a.output.force)?;
    let source = Input::read(&a.src, a.take.as_deref())?;
    let target = Input::target(&a.to, a.to_take.as_deref())?;
    let mut model = args.load()?;
    let mut text = text_encoder(args.threads)?;
    let source = source.prepare(&mut text)?;
    let target = target.prepare(&mut text)?;
    let codes = tokenize::tokenize(&mut model, &source)?;
    let theta = tokenize::decode(&mut model, &codes, &target)?;
    write_motion(
        &tokenize::motion_on(&target, &theta, codes.fps, a.skeleton_args.raw_skeleton),
        None,
        &output,
    )
}

/// `uvu reconstruct`.
pub fn reconstruct(a: &ReconstructArgs) -> Result<()> {
    let (input, args, as_json) = (&a.input, &a.model, a.json);
    let output = motion_output(&a.output.output, a.output.force)?;
    if as_json && output == uvu::fsio::Output::Stdout {
        bail!("--json and -o - both print on stdout: give -o a file");
    }
    let read = Input::read(input, a.take.as_deref())?;
    let mut model = args.load()?;
    let p = read.prepare(&mut text_encoder(args.threads)?)?;
    let (theta, e) = tokenize::reconstruct(&mut model, &p)?;
    write_motion(
        &tokenize::motion_on(&p, &theta, p.clip.fps(), a.skeleton_args.raw_skeleton),
        None,
        &output,
    )?;
    if as_json {
        let v = json!({"model": model.info.name, "frames": p.theta.frames,
            "mpjpe": e.mpjpe, "mpjpe_nt": e.mpjpe_nt, "geodist_deg": e.geodist_deg});
        outln!("{v}");
    } else if output != uvu::fsio::Output::Stdout {
        outln!(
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

/// `uvu denoise`.
pub fn denoise(a: &DenoiseArgs) -> Result<()> {
    let output = motion_output(&a.output.output, a.output.force)?;
    let read = Input::read(&a.input, a.take.as_deref())?;
    let mut model = a.model.load()?;
    let p = read.prepare(&mut text_encoder(a.model.threads)?)?;
    let theta = tokenize::denoise(&mut model, &p, a.keep_trajectory)?;
    write_motion(
        &tokenize::motion_on(&p, &theta, p.clip.fps(), a.skeleton_args.raw_skeleton),
        None,
        &output,
    )
}

/// `uvu compose`.
pub fn compose(a: &ComposeArgs) -> Result<()> {
    let output = motion_output(&a.output.output, a.output.force)?;
    let join = match (a.method, a.blend) {
        (JoinMethod::Crossfade, blend) => tokenize::Join::Crossfade(blend.unwrap_or(8)),
        (_, Some(_)) => bail!("--blend is the crossfade's length: give --method crossfade"),
        (JoinMethod::Tokens, None) => tokenize::Join::Tokens,
        (JoinMethod::Concat, None) => tokenize::Join::Concat,
    };
    let inputs = a
        .inputs
        .iter()
        .map(|path| Input::read(path, None))
        .collect::<Result<Vec<_>>>()?;
    let mut model = a.model.load()?;
    let mut text = text_encoder(a.model.threads)?;
    let parts = inputs
        .into_iter()
        .map(|input| Ok((input.path, input.prepare(&mut text)?)))
        .collect::<Result<Vec<_>>>()?;
    let theta = tokenize::compose(&mut model, &parts, join)?;
    let first = &parts[0].1;
    write_motion(
        &tokenize::motion_on(
            first,
            &theta,
            first.clip.fps(),
            a.skeleton_args.raw_skeleton,
        ),
        None,
        &output,
    )
}

/// `uvu eval`, or with --check the comparison of two metrics files.
pub fn eval(a: &EvalArgs) -> Result<()> {
    if let (Some(baseline), Some(against)) = (&a.check, &a.against) {
        return check(baseline, against, a.tolerance);
    }
    let data = a.data.as_ref().context("--data is required")?;
    let output = json_output(a.output.as_ref().context("-o is required")?, a.force)?;
    // Not a dataset: say so before any model loads.
    for dir in std::iter::once(data).chain(&a.transfer) {
        uvu::dataset::motion_shards(dir)?;
    }
    let models = if a.models.is_empty() {
        vec![default_model("nec")?.dir]
    } else {
        a.models.clone()
    };
    let evaluator_dir = match &a.evaluator {
        Some(d) => d.clone(),
        None => default_model("evaluator")?.dir,
    };
    if let Some(generator) = &a.generate {
        return eval_generate(a, generator, data, &evaluator_dir, &output);
    }
    let mut text = text_encoder(a.threads)?;
    let set = EvalSet::load(data, a.split.name(), &mut text)?;
    let aug = match &a.transfer {
        Some(dir) => Some(EvalSet::load(dir, "all", &mut text)?),
        None => None,
    };
    let mut evaluator = Evaluator::load(&evaluator_dir, a.threads)?;
    let mut space = Some(EvaluatorSpace::new(&mut evaluator, &mut text, &set)?);
    let infos = models
        .iter()
        .map(|d| ModelInfo::load(d))
        .collect::<Result<Vec<_>, _>>()?;
    let opts = EvalOptions {
        repeats: a.repeats,
        taken_by_all: set
            .clips
            .iter()
            .map(|c| {
                let joints = set.skeletons[c.skeleton].parents.len();
                infos.iter().all(|m| m.check_joints(joints).is_ok())
            })
            .collect(),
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
        clips: Some(set.clips.len()),
    };
    write_json(&metrics, &output)?;
    if output == uvu::fsio::Output::Stdout {
        return Ok(());
    }
    outln!("{}", report::table(&metrics, a.table.name()).trim_end());
    let shown = |x: Option<f64>| x.map_or("null".to_string(), |x| x.to_string());
    for m in &metrics.models {
        if let Some(t) = &m.transfer {
            outln!(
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

/// `uvu eval --generate`: the text-to-motion benchmark on the split's captions, its
/// references drawn from the train split.
fn eval_generate(
    a: &EvalArgs,
    dir: &Path,
    data: &Path,
    evaluator_dir: &Path,
    output: &uvu::fsio::Output,
) -> Result<()> {
    if a.split != Split::Test {
        bail!("--generate evaluates the test split: its references are the train clips");
    }
    let (mut generator, mut tokenizer) = super::generate::load(Some(dir), a.threads)?;
    let mut text = text_encoder(a.threads)?;
    let test = EvalSet::load(data, "test", &mut text)?;
    let train = EvalSet::load(data, "train", &mut text)?;
    let mut evaluator = Evaluator::load(evaluator_dir, a.threads)?;
    let opts = GenerationOptions {
        sampling: Sampling {
            guidance: a.guidance,
            temperature: a.temperature,
            ..Sampling::default()
        },
        samples: a.samples,
        eval: EvalOptions {
            repeats: a.repeats,
            ..EvalOptions::default()
        },
    };
    let bar = Bar::new(false, "captions");
    bar.set_total(test.clips.iter().filter(|c| !c.texts.is_empty()).count() as u64);
    let result = generation_metrics(
        &mut generator,
        &mut tokenizer,
        &mut evaluator,
        &mut text,
        [&test, &train],
        &opts,
        &|n| bar.advance(n as u64),
    )?;
    bar.0.finish_and_clear();
    let metrics = MetricsFile {
        models: result.rows,
        ground_truth: Some(result.ground_truth),
        data: data.display().to_string(),
        split: "test".into(),
        evaluator: Some(evaluator.info.name.clone()),
        clips: Some(test.clips.len()),
    };
    write_json(&metrics, output)?;
    if *output == uvu::fsio::Output::Stdout {
        return Ok(());
    }
    outln!("{}", report::table(&metrics, a.table.name()).trim_end());
    outln!(
        "{} motions generated and decoded in {:.1} s ({} per caption)",
        result.motions,
        result.seconds,
        opts.samples
    );
    Ok(())
}

fn read_metrics(path: &Path) -> Result<MetricsFile> {
    let text = uvu::fsio::read_text(path)?;
    serde_json::from_str(&text).with_context(|| format!("{}: not a metrics.json", path.display()))
}

fn check(baseline: &Path, against: &Path, tolerance: f64) -> Result<()> {
    let (b, a) = (read_metrics(baseline)?, read_metrics(against)?);
    report::comparable(&b, &a).map_err(|why| {
        anyhow::anyhow!(
            "{} cannot be checked against {}: {why}",
            against.display(),
            baseline.display()
        )
    })?;
    let worse = report::check(&b, &a, tolerance);
    if worse.is_empty() {
        outln!(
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
