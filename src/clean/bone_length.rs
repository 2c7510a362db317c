use super::{Clip, Context, Pass, PassReport, Rejected};

/// Rejects clips with implausibly long bones.
pub struct BoneLength;

impl Pass for BoneLength {
    fn name(&self) -> &'static str {
        "bone_length"
    }

    fn doc(&self) -> &'static str {
        "Bone-length filter: rejects a clip when one bone (a non-root joint's offset) is \
         longer than `max_bone` of the diameter (default 0.6), and checks that no non-root \
         joint still translates (bone lengths constant within the clip).\n\
         Why: a bone that spans most of the body is a broken rig or a world-space offset \
         (a dummy root's child placed in world coordinates), not anatomy.\n\
         Example: a root at the origin with its pelvis 4.5 m away in a 1.8 m body is \
         rejected: \"bone \\\"Hips\\\" is 250% of the diameter (limit 60%)\"."
    }

    fn run(&self, clip: &mut Clip, cx: &Context) -> Result<PassReport, Rejected> {
        let pipeline = cx.pipeline;
        let d = clip.diameter();
        for j in 1..clip.joints() {
            if clip.moving[j] {
                return Err(Rejected(format!(
                    "joint {:?} still translates (run the translation pass first)",
                    clip.names[j]
                )));
            }
            let share = clip.offsets[j].length() / d;
            if share > pipeline.max_bone {
                return Err(Rejected(format!(
                    "bone {:?} is {:.0}% of the diameter (limit {:.0}%)",
                    clip.names[j],
                    100.0 * share,
                    100.0 * pipeline.max_bone
                )));
            }
        }
        Ok(PassReport::unchanged())
    }
}
