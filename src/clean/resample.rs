use super::{Clip, Context, Pass, PassReport, Rejected};
use crate::motion::nominal_fps;

/// Brings a clip to the pipeline's frame rate.
pub struct Resample;

impl Pass for Resample {
    fn name(&self) -> &'static str {
        "resample"
    }

    fn doc(&self) -> &'static str {
        "Resamples to the pipeline's `fps` (30 by default), working from the nominal fps \
         (1 / Frame Time rounded to an integer when within 0.1%). When the nominal fps is a \
         whole multiple m of the target, the clip takes every m-th raw frame exactly, no \
         interpolation (clip frame k is raw frame k*m); those frames are taken as the clip \
         is read, so the passes before this one work on them alone. Otherwise rotations are \
         slerped and translations interpolated linearly at the target's frame times.\n\
         Why: one frame rate across datasets, so that windows and token rates mean the same \
         thing everywhere.\n\
         Example: a 120 fps CMU clip of 1000 frames becomes 250 frames at 30 fps (raw \
         frames 0, 4, 8, ...)."
    }

    fn run(&self, clip: &mut Clip, cx: &Context) -> Result<PassReport, Rejected> {
        let pipeline = cx.pipeline;
        let raw = nominal_fps(clip.fps());
        let target = pipeline.fps;
        if (raw - target).abs() < 1e-9 * target {
            clip.frame_time_s = 1.0 / target;
            if clip.raw_step > 1.0 {
                // Every m-th frame taken before the other passes (`clean::clip_of`).
                return Ok(PassReport::changed(format!(
                    "every {}th raw frame, taken as the clip was read",
                    clip.raw_step
                )));
            }
            return Ok(PassReport::unchanged());
        }
        let n = clip.joints();
        let ratio = raw / target;
        if let Some(m) = whole_multiple(raw, target) {
            let keep: Vec<usize> = (0..clip.frames).step_by(m).collect();
            clip.rotations = gather(&clip.rotations, n, &keep);
            clip.translations = gather(&clip.translations, n, &keep);
            clip.frames = keep.len();
            clip.raw_step *= m as f64;
            clip.frame_time_s = 1.0 / target;
            return Ok(PassReport::changed(format!(
                "{raw} fps -> {target} fps: every {m}th frame"
            )));
        }
        // Interpolate at times k / target over the raw clip's span.
        let span = (clip.frames.max(1) - 1) as f64 / raw;
        let frames = (span * target + 1e-9).floor() as usize + 1;
        let (mut rot, mut trans) = (
            Vec::with_capacity(frames * n),
            Vec::with_capacity(frames * n),
        );
        for k in 0..frames {
            let x = k as f64 * ratio;
            let i = (x.floor() as usize).min(clip.frames - 1);
            let next = (i + 1).min(clip.frames - 1);
            let w = x - i as f64;
            for j in 0..n {
                let (a, b) = (i * n + j, next * n + j);
                rot.push(clip.rotations[a].slerp(clip.rotations[b], w));
                trans.push(clip.translations[a].lerp(clip.translations[b], w));
            }
        }
        clip.rotations = rot;
        clip.translations = trans;
        clip.frames = frames;
        clip.raw_step *= ratio;
        clip.frame_time_s = 1.0 / target;
        Ok(PassReport::changed(format!(
            "{raw} fps -> {target} fps: interpolated"
        )))
    }
}

/// `m` where `raw` fps is `m` times `target` (to 1e-9), `m` >= 1.
#[must_use]
pub fn whole_multiple(raw: f64, target: f64) -> Option<usize> {
    let ratio = raw / target;
    let m = ratio.round();
    (m >= 1.0 && (ratio - m).abs() < 1e-9).then_some(m as usize)
}

fn gather<T: Copy>(v: &[T], n: usize, frames: &[usize]) -> Vec<T> {
    frames
        .iter()
        .flat_map(|&t| v[t * n..(t + 1) * n].iter().copied())
        .collect()
}
