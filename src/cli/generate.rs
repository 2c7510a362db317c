//! `uvu generate` and `uvu inbetween`: motions from the text-to-motion generator, decoded
//! by its tokenizer on any skeleton.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use uvu::generate::{self, Sampling};
use uvu::model::Tokenizer;
use uvu::model::generator::Generator;
use uvu::model::tokenizer::{default_model, models_dir};
use uvu::tokenize;

use super::model::{Input, OutputArgs, SkeletonArgs, text_encoder};
use super::{motion_output, write_motion};

/// How codes are drawn and which generator draws them.
#[derive(clap::Args)]
pub struct SamplingArgs {
    /// The seed: the same seed, caption and skeleton give the same bytes.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Classifier-free guidance g, 0 to 20: 0 ignores the caption, 1 is the conditional
    /// model, more follows the caption harder.
    #[arg(long, default_value_t = Sampling::default().guidance, value_parser = guidance, allow_hyphen_values = true)]
    guidance: f32,
    /// Iterations of the first layer's parallel decoding, 1 to 1000.
    #[arg(long, default_value_t = 10, value_parser = super::positive, allow_hyphen_values = true)]
    steps: usize,
    /// Softmax temperature, 0 to 10 (0: always the most likely code).
    #[arg(long, default_value_t = 1.0, value_parser = temperature, allow_hyphen_values = true)]
    temperature: f32,
    /// Draw among the K most likely codes only, 0 to 1000 (0: all).
    #[arg(long, default_value_t = 0, value_parser = super::count, allow_hyphen_values = true)]
    top_k: usize,
    /// The generator folder (default: the shipped default generator).
    #[arg(long, value_name = "DIR")]
    model: Option<PathBuf>,
    /// ONNX Runtime intra-op threads, 0 to 1024 (0: one per core).
    #[arg(long, default_value_t = 0, value_parser = super::threads, allow_hyphen_values = true)]
    threads: usize,
}

pub(super) fn guidance(text: &str) -> Result<f32, String> {
    super::number(text, (0.0, true), (20.0, true))
}

pub(super) fn temperature(text: &str) -> Result<f32, String> {
    super::number(text, (0.0, true), (10.0, true))
}

#[derive(clap::Args)]
pub struct GenerateArgs {
    /// The caption, e.g. "a person walks forward and turns left".
    pub text: String,
    /// The file whose skeleton performs it (any readable format; its rest pose).
    #[arg(long, value_name = "FILE")]
    pub skeleton: PathBuf,
    /// The take of --skeleton to read; default: the first.
    #[arg(long, value_name = "NAME")]
    pub take: Option<String>,
    /// The length in seconds (default: one of the generator's training lengths, by --seed).
    #[arg(long, value_parser = super::fps, allow_hyphen_values = true)]
    pub seconds: Option<f64>,
    /// The file to write: .bvh, or .glb (glTF binary); - for BVH on stdout.
    #[command(flatten)]
    pub output: OutputArgs,
    #[command(flatten)]
    pub skeleton_args: SkeletonArgs,
    #[command(flatten)]
    pub sampling: SamplingArgs,
}

#[derive(clap::Args)]
pub struct InbetweenArgs {
    /// The motion it starts with (any readable format, its first take).
    pub start: PathBuf,
    /// The motion it ends with.
    pub end: PathBuf,
    /// Frames generated between them, 1 to 1000 (at the cleaned clips' rate, 30 fps).
    #[arg(long, value_parser = super::positive, allow_hyphen_values = true)]
    pub frames: usize,
    /// The file whose skeleton performs it all (default: START's).
    #[arg(long, value_name = "FILE")]
    pub skeleton: Option<PathBuf>,
    /// A caption for the middle (without one the generator runs unconditioned).
    #[arg(long)]
    pub text: Option<String>,
    /// The file to write: .bvh, or .glb (glTF binary); - for BVH on stdout.
    #[command(flatten)]
    pub output: OutputArgs,
    #[command(flatten)]
    pub skeleton_args: SkeletonArgs,
    #[command(flatten)]
    pub sampling: SamplingArgs,
}

impl SamplingArgs {
    /// The generator, its tokenizer and the sampling.
    fn load(&self, conditioned: bool) -> Result<(Generator, Tokenizer, Sampling)> {
        let (generator, tokenizer) = load(self.model.as_deref(), self.threads)?;
        let sampling = Sampling {
            iterations: self.steps,
            guidance: if conditioned { self.guidance } else { 0.0 },
            temperature: self.temperature,
            top_k: self.top_k,
            seed: self.seed,
        };
        Ok((generator, tokenizer, sampling))
    }
}

/// The generator in `dir` (default: the shipped default one) and its tokenizer, models/NAME
/// of its model.json's `tokenizer`.
pub(super) fn load(dir: Option<&Path>, threads: usize) -> Result<(Generator, Tokenizer)> {
    let dir = match dir {
        Some(d) => d.to_path_buf(),
        None => default_model("generator")?.dir,
    };
    let generator = Generator::load(&dir, threads)?;
    let name = generator
        .info
        .tokenizer
        .clone()
        .with_context(|| format!("{}: model.json names no tokenizer", dir.display()))?;
    let tokenizer = Tokenizer::load(&models_dir().join(name), threads)?;
    Ok((generator, tokenizer))
}

fn caption(generator: &mut Generator, text: &str, threads: usize) -> Result<()> {
    let mut encoder = text_encoder(threads)?;
    generator.caption = encoder.encode(&[text])?.remove(0);
    Ok(())
}

/// `uvu generate`.
pub fn generate(a: &GenerateArgs) -> Result<()> {
    let output = motion_output(&a.output.output, a.output.force)?;
    let target = Input::target(&a.skeleton, a.take.as_deref())?;
    let (mut generator, mut tokenizer, sampling) = a.sampling.load(true)?;
    caption(&mut generator, &a.text, a.sampling.threads)?;
    let target = target.prepare(&mut text_encoder(a.sampling.threads)?)?;
    let fps = target.clip.fps();
    let steps = generate::steps_for(
        &generator.info,
        a.seconds,
        fps,
        tokenizer.downsample(),
        a.sampling.seed,
    )
    .map_err(anyhow::Error::msg)?;
    let theta = generate::generate(&mut generator, &mut tokenizer, &target, steps, &sampling)?;
    let motion = tokenize::motion_on(&target, &theta, fps, a.skeleton_args.raw_skeleton);
    write_motion(&motion, None, &output)
}

/// `uvu inbetween`.
pub fn inbetween(a: &InbetweenArgs) -> Result<()> {
    let output = motion_output(&a.output.output, a.output.force)?;
    let (start, end) = (Input::read(&a.start, None)?, Input::read(&a.end, None)?);
    let target_path: &Path = a.skeleton.as_deref().unwrap_or(&a.start);
    let target = Input::target(target_path, None)?;
    let (mut generator, mut tokenizer, sampling) = a.sampling.load(a.text.is_some())?;
    if let Some(text) = &a.text {
        caption(&mut generator, text, a.sampling.threads)?;
    }
    let mut text = text_encoder(a.sampling.threads)?;
    let (start, end) = (start.prepare(&mut text)?, end.prepare(&mut text)?);
    let target = target.prepare(&mut text)?;
    let theta = generate::inbetween(
        &mut generator,
        &mut tokenizer,
        [&start, &end],
        a.frames,
        &target,
        &sampling,
    )?;
    let motion = tokenize::motion_on(
        &target,
        &theta,
        target.clip.fps(),
        a.skeleton_args.raw_skeleton,
    );
    write_motion(&motion, None, &output)
}
