use super::{Clip, Context, Pass, PassReport, Rejected};
use crate::clean::config::matches;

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
         A root on the spine or a shoulder is moved to the pelvis (the joint the name rules \
         call `Hips`): the path between them is reversed, and each reversed edge gets a \
         zero-length pivot joint (`NAME_pivot`), because one joint cannot keep a constant \
         offset to its old parent while that parent turns with it; world positions and \
         rotations of every joint are unchanged. A skeleton with no pelvis (the 3-joint \
         CMU arm rooted at its shoulder) keeps its root, reported."
    }

    fn run(&self, clip: &mut Clip, cx: &Context) -> Result<PassReport, Rejected> {
        let pipeline = cx.pipeline;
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
        // A root on the spine or a shoulder: move it to the pelvis (the joint the name
        // rules call Hips), with pivots on the reversed path.
        let canonical = super::names::standardize(&clip.names, &clip.parents).canonical;
        match canonical.iter().position(|n| n == "Hips") {
            Some(0) => {}
            Some(h) => {
                let (from, to) = (clip.names[0].clone(), clip.names[h].clone());
                match clip.reroot(h) {
                    Some(pivots) => {
                        report.changed = true;
                        report.notes.push(format!(
                            "moved the root from {from:?} to the pelvis {to:?} ({pivots} pivot joint(s) added)"
                        ));
                    }
                    None => report.notes.push(format!(
                        "the root {from:?} is not the pelvis, but a joint between them translates; kept"
                    )),
                }
            }
            None => report.notes.push(format!(
                "the root {:?} is not a pelvis and there is none; kept",
                clip.names[0]
            )),
        }
        Ok(report)
    }
}
