//! The cleaning passes (paper appendix B), each a small type with a name, a doc and a
//! report, listed in one registry ([`PASSES`]); a pipeline file gives their order.
//!
//! Passes work on a [`Clip`]: local rotations and translations per frame (quaternions,
//! f64), so that folding joints and moving roots is exact. Every pass except the filters
//! and the resampling keeps the world positions of the kept joints (up to the uniform
//! scale of `scale`).

mod bone_length;
mod canonical_rest;
pub(crate) mod clip;
pub mod config;
mod drop_joints;
pub mod names;
pub mod names_pass;
mod reroot;
mod resample;
mod root_fix;
mod scale;
mod translation;
pub mod window;

pub use clip::Clip;
pub use names_pass::{NearestNames, TextEmbedder};

use config::Pipeline;

/// What the passes read besides the clip.
#[derive(Clone, Copy)]
pub struct Context<'a> {
    pub pipeline: &'a Pipeline,
    /// The names pass's nearest-neighbour fallback; `None`: the name rules alone.
    pub nearest: Option<&'a NearestNames>,
}

impl<'a> Context<'a> {
    /// The pipeline's passes with the name rules alone.
    #[must_use]
    pub fn new(pipeline: &'a Pipeline) -> Context<'a> {
        Context {
            pipeline,
            nearest: None,
        }
    }

    /// The same, with the nearest-neighbour fallback for names.
    #[must_use]
    pub fn with_nearest(self, nearest: &'a NearestNames) -> Context<'a> {
        Context {
            nearest: Some(nearest),
            ..self
        }
    }
}

/// What a pass did to a clip, in a sentence or two.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PassReport {
    /// Whether the clip changed.
    pub changed: bool,
    /// What changed, for people.
    pub notes: Vec<String>,
}

impl PassReport {
    /// A report of no change.
    #[must_use]
    pub fn unchanged() -> PassReport {
        PassReport::default()
    }

    /// A report of a change.
    #[must_use]
    pub fn changed(note: impl Into<String>) -> PassReport {
        PassReport {
            changed: true,
            notes: vec![note.into()],
        }
    }
}

/// Why a clip is not in the dataset: the reason, for people.
#[derive(Clone, Debug, PartialEq)]
pub struct Rejected(pub String);

/// One cleaning pass.
pub trait Pass: Sync {
    /// The name used in pipeline files and in `passes` of a clip.
    fn name(&self) -> &'static str;
    /// What it does, why, and an example (printed by `uvu passes --explain NAME`).
    fn doc(&self) -> &'static str;
    /// Runs the pass on a clip.
    fn run(&self, clip: &mut Clip, cx: &Context) -> Result<PassReport, Rejected>;
}

/// Every pass, in the default order (a pipeline without `passes` runs them all).
pub static PASSES: [&dyn Pass; 8] = [
    &drop_joints::DropJoints,
    &root_fix::RootFix,
    &translation::Translation,
    &bone_length::BoneLength,
    &names_pass::Names,
    &scale::Scale,
    &resample::Resample,
    &canonical_rest::CanonicalRest,
];

/// The pass called `name`.
#[must_use]
pub fn pass(name: &str) -> Option<&'static dyn Pass> {
    PASSES.iter().copied().find(|p| p.name() == name)
}

/// The clip the pipeline's passes start from: the whole motion, or, where the pipeline
/// resamples and the motion's nominal rate is a whole multiple m > 1 of its `fps`, every
/// m-th frame: the frames `resample` keeps, taken first so that no pass works on the others
/// (a pass that averages over frames, such as `translation`'s constant offsets, averages
/// over these).
#[must_use]
pub fn clip_of(motion: &crate::motion::Motion, pipeline: &Pipeline) -> Clip {
    match frame_step(motion.fps_nominal(), pipeline) {
        1 => Clip::from_motion(motion),
        m => clip_every(&motion.every(m), m),
    }
}

/// The raw frames per clip frame that [`clip_of`] takes at this nominal rate: m where the
/// pipeline resamples and the rate is a whole multiple m > 1 of its `fps`, else 1.
#[must_use]
pub fn frame_step(fps_nominal: f64, pipeline: &Pipeline) -> usize {
    let resamples = pipeline
        .passes
        .iter()
        .any(|p| p == resample::Resample.name());
    match resample::whole_multiple(fps_nominal, pipeline.fps) {
        Some(m) if m > 1 && resamples => m,
        _ => 1,
    }
}

/// The clip of a motion that holds every `step`-th raw frame ([`crate::motion::Motion::every`],
/// or the BVH reader's `read_every`).
#[must_use]
pub fn clip_every(motion: &crate::motion::Motion, step: usize) -> Clip {
    let mut clip = Clip::from_motion(motion);
    clip.raw_step = step as f64;
    clip
}

/// Runs the pipeline's passes in order; the first rejection stops, naming its pass.
pub fn run(
    clip: &mut Clip,
    cx: &Context,
) -> Result<Vec<(&'static str, PassReport)>, (&'static str, Rejected)> {
    let mut reports = Vec::new();
    for name in &cx.pipeline.passes {
        let p = pass(name).expect("pipeline passes are checked on load");
        let report = p.run(clip, cx).map_err(|r| (p.name(), r))?;
        clip.passes.push(p.name().to_string());
        reports.push((p.name(), report));
    }
    Ok(reports)
}
