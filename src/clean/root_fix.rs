use super::{Clip, Pass, PassReport, Rejected};
use crate::pipeline::{Pipeline, matches};

/// Folds dummy roots into the body.
pub struct RootFix;

impl Pass for RootFix {
    fn name(&self) -> &'static str {
        "root_fix"
    }

    fn doc(&self) -> &'static str {
        "Moves the root onto the body: a root named by the pipeline's `dummy_roots` \
         patterns (Bandai's `joint_Root`, 3ds Max's `Bip01`, `Armature`, ...) that has one \
         child is folded into that child, which becomes the root and carries the dummy's \
         motion (world positions unchanged: `t' = t_r + R_r t_c`, `R' = R_r R_c`).\n\
         Why: a dummy root far outside the body makes the root trajectory, the diameter and \
         the tokenizer's virtual joint meaningless.\n\
         Example: Bandai `joint_Root (at about -452) -> Hips -> ...` becomes `Hips -> ...`.\n\
         A root that is not a dummy but not the pelvis either (the 3-joint CMU arm rooted at \
         its shoulder) is kept and reported: re-rooting a rotating chain cannot keep both \
         constant offsets and world positions without inserting joints."
    }

    fn run(&self, clip: &mut Clip, pipeline: &Pipeline) -> Result<PassReport, Rejected> {
        let mut report = PassReport::unchanged();
        loop {
            let children = clip.parents.iter().filter(|p| **p == Some(0)).count();
            let dummy = pipeline
                .dummy_roots
                .iter()
                .any(|p| matches(p, &clip.names[0]));
            if !(dummy && children == 1 && clip.joints() > 1) {
                break;
            }
            report.notes.push(format!(
                "folded the dummy root {:?} into {:?}",
                clip.names[0], clip.names[1]
            ));
            report.changed = true;
            clip.remove_joint(0);
        }
        let root = clip.names[0].to_ascii_lowercase();
        if !["hip", "pelvis"].iter().any(|w| root.contains(w)) {
            report.notes.push(format!(
                "the root {:?} is not a pelvis; kept",
                clip.names[0]
            ));
        }
        Ok(report)
    }
}
