use super::{Clip, Context, Pass, PassReport, Rejected};
use crate::clean::config::matches;

/// Drops helper joints and zero-length duplicates.
pub struct DropJoints;

/// A rotation that varies less than this (degrees) over a clip counts as constant.
const STILL_DEG: f64 = 1e-6;

impl Pass for DropJoints {
    fn name(&self) -> &'static str {
        "drop_joints"
    }

    fn doc(&self) -> &'static str {
        "Drops meaningless joints: helpers named by the pipeline's `drop_joints` patterns \
         (3ds Max's `Bip01_Footsteps`, `*Nub` end effectors) and zero-length joints that \
         duplicate their parent (offset 0, no position channels, a rotation that never \
         changes). Each is folded into its children, or becomes an End Site when it has \
         none, so every other joint keeps its world position.\n\
         Why: helpers carry no body part, and duplicates add joints without geometry; both \
         would skew joint counts, name statistics and the graph the tokenizer sees.\n\
         Example: Labrador `Bip01 -> {Bip01_Footsteps, b_Hips}` becomes `Bip01 -> b_Hips`.\n\
         A matching joint that has children and rotates is kept (folding it would make its \
         children's offsets vary) and reported."
    }

    fn run(&self, clip: &mut Clip, cx: &Context) -> Result<PassReport, Rejected> {
        let pipeline = cx.pipeline;
        let mut report = PassReport::unchanged();
        let mut j = clip.joints();
        while j > 1 {
            j -= 1;
            let named = pipeline
                .drop_joints
                .iter()
                .any(|p| matches(p, &clip.names[j]));
            let duplicate = clip.offsets[j].length() == 0.0 && !clip.moving[j];
            if !(named || duplicate) {
                continue;
            }
            let has_children = clip.parents.contains(&Some(j));
            let still = clip.rotation_is_constant(j, STILL_DEG);
            if has_children && !still {
                if named {
                    report.notes.push(format!(
                        "kept {:?}: it has children and rotates",
                        clip.names[j]
                    ));
                }
                continue;
            }
            if duplicate && !named && !still {
                continue;
            }
            report.notes.push(format!("dropped {:?}", clip.names[j]));
            report.changed = true;
            clip.remove_joint(j);
        }
        Ok(report)
    }
}
