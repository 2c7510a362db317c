use super::{Clip, Pass, PassReport, Rejected};
use crate::pipeline::Pipeline;

/// Maps raw joint names to the canonical vocabulary.
pub struct Names;

impl Pass for Names {
    fn name(&self) -> &'static str {
        "names"
    }

    fn doc(&self) -> &'static str {
        "Joint-name standardization: maps raw names to the canonical vocabulary of \
         pipelines/names.toml by deterministic rules (rig prefixes and suffixes such as \
         `mixamorig:`, `Bip01_`, `b_`, `DEF-`, random `__xyz` suffixes; sides; synonyms; \
         numbered chains). Raw names are kept beside the canonical ones; names the rules \
         cannot map keep their stripped raw form and are counted as unmapped.\n\
         Why: the tokenizer's joint embeddings and cross-skeleton transfer need one word \
         for one body part.\n\
         Example: `mixamorig:LeftUpLeg`, `lThigh` and `Bip01_L_Thigh` all become `LeftThigh`."
    }

    fn run(&self, clip: &mut Clip, _: &Pipeline) -> Result<PassReport, Rejected> {
        let out = super::names::standardize(&clip.names, &clip.parents);
        let unmapped = out.unmapped.len();
        clip.canonical = out.canonical;
        clip.unmapped = out.unmapped;
        Ok(PassReport {
            changed: true,
            notes: vec![format!("{unmapped} of {} names unmapped", clip.joints())],
        })
    }
}
