use glam::DVec3;

use super::{Clip, Context, Pass, PassReport, Rejected};

/// Folds translation channels of non-root joints into offsets or into the root.
pub struct Translation;

impl Pass for Translation {
    fn name(&self) -> &'static str {
        "translation"
    }

    fn doc(&self) -> &'static str {
        "Translation reassignment: afterwards only the root translates and every bone has a \
         constant length. A non-root joint with position channels whose translation varies \
         by at most `translation_tolerance` of the diameter (default 1e-3) over the clip gets \
         its mean translation as a constant offset; when the joint carries the whole body \
         (every other joint is below it, above it there is only a chain of single-child \
         joints) the joints above it are folded into it and it becomes the moving root; any \
         other varying translation rejects the clip.\n\
         Why: Theta has displacement on the root only; per-joint translation would be lost \
         silently.\n\
         Example: Bandai files have 6 channels on every joint, with positions equal to the \
         offsets: they become plain rotation joints."
    }

    fn run(&self, clip: &mut Clip, cx: &Context) -> Result<PassReport, Rejected> {
        let pipeline = cx.pipeline;
        let mut report = PassReport::unchanged();
        let limit = pipeline.translation_tolerance * clip.diameter();
        let mut folded = 0;
        let mut j = 1;
        while j < clip.joints() {
            if !clip.moving[j] {
                j += 1;
                continue;
            }
            let n = clip.joints();
            let column = || (0..clip.frames).map(|t| clip.translations[t * n + j]);
            let mean = column().fold(DVec3::ZERO, |a, b| a + b) / clip.frames.max(1) as f64;
            let variation = column().map(|v| v.distance(mean)).fold(0.0, f64::max);
            if variation <= limit {
                for t in 0..clip.frames {
                    clip.translations[t * n + j] = mean;
                }
                clip.offsets[j] = mean;
                clip.moving[j] = false;
                folded += 1;
                j += 1;
            } else if carries_the_body(clip, j) {
                report.notes.push(format!(
                    "{:?} carries the body: the joints above it are folded into it",
                    clip.names[j]
                ));
                report.changed = true;
                while clip.parents[j].is_some() {
                    clip.remove_joint(0);
                    j -= 1;
                }
                j = 1;
            } else {
                let share = 100.0 * variation / clip.diameter().max(f64::MIN_POSITIVE);
                return Err(Rejected(format!(
                    "joint {:?} translates by {share:.2}% of the diameter",
                    clip.names[j]
                )));
            }
        }
        if folded > 0 {
            report.changed = true;
            report.notes.push(format!(
                "{folded} translation channel group(s) became constant offsets"
            ));
        }
        Ok(report)
    }
}

/// Whether every joint except `j`'s ancestors is below `j`, and each ancestor has only one
/// child (so folding them into `j` keeps every joint).
fn carries_the_body(clip: &Clip, j: usize) -> bool {
    let mut ancestors = Vec::new();
    let mut at = clip.parents[j];
    while let Some(a) = at {
        ancestors.push(a);
        at = clip.parents[a];
    }
    let children = clip.children();
    ancestors.iter().all(|a| children[*a].len() == 1)
}
