use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

use super::names::NameRules;
use super::{Clip, Pass, PassReport, Rejected};
use crate::model::TextEncoder;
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
         numbered chains). A name the rules cannot map goes to the nearest phrase of the \
         vocabulary in the MiniLM text-embedding space (models/text-encoder) when their \
         cosine similarity reaches the pipeline's `[names] nearest_min_similarity` \
         (default 0.82) and the sides agree (a sided word keeps its side; a centre part \
         such as Tail takes none). Raw names are kept beside the canonical ones; names \
         neither can map keep their stripped raw form and are counted as unmapped; \
         manifest.json lists both.\n\
         Why: the tokenizer's joint embeddings and cross-skeleton transfer need one word \
         for one body part.\n\
         Example: `mixamorig:LeftUpLeg`, `lThigh` and `Bip01_L_Thigh` all become `LeftThigh` \
         by the rules; `LeftFingerTip` becomes `LeftFinger` by its nearest phrase \
         (`finger`, 0.83); `Dog_LeftArmor001` stays unmapped (a sided name, so sided parts only: best `shoulder`, 0.41)."
    }

    fn run(&self, clip: &mut Clip, pipeline: &Pipeline) -> Result<PassReport, Rejected> {
        let min = pipeline.names.nearest_min_similarity;
        let out = NameRules::builtin().standardize_with(&clip.names, &clip.parents, &mut |raw| {
            nearest(raw)
                .ok()
                .flatten()
                .filter(|n| n.similarity >= min)
                .map(|n| n.name)
        });
        let unmapped = out.unmapped.len();
        clip.canonical = out.canonical;
        clip.unmapped = out.unmapped;
        Ok(PassReport {
            changed: true,
            notes: vec![format!("{unmapped} of {} names unmapped", clip.joints())],
        })
    }
}

/// The vocabulary phrase nearest to a name the rules cannot map.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Nearest {
    /// The canonical name it would get (side, part, number).
    pub name: String,
    /// The phrase of pipelines/names.toml it matched.
    pub phrase: String,
    /// Cosine similarity of the two MiniLM embeddings.
    pub similarity: f64,
}

/// The text encoder with the embeddings of the vocabulary's phrases, and the answers so far.
struct Space {
    encoder: TextEncoder,
    phrases: Vec<Vec<f32>>,
    answers: HashMap<String, Option<Nearest>>,
}

/// The process's [`Space`], loaded on first use; why not where the text encoder cannot be
/// loaded (see `bash scripts/setup-python.sh`).
fn space() -> Result<&'static Mutex<Space>, String> {
    static SPACE: OnceLock<Result<Mutex<Space>, String>> = OnceLock::new();
    SPACE
        .get_or_init(|| {
            let load = || -> Result<Space, crate::model::ModelError> {
                let mut encoder = TextEncoder::load(&crate::model::text::default_dir(), 1)?;
                let texts: Vec<&str> = NameRules::builtin()
                    .phrases()
                    .iter()
                    .map(|(_, p, _)| p.as_str())
                    .collect();
                let phrases = encoder.encode(&texts)?;
                Ok(Space {
                    encoder,
                    phrases,
                    answers: HashMap::new(),
                })
            };
            load().map(Mutex::new).map_err(|e| e.to_string())
        })
        .as_ref()
        .map_err(Clone::clone)
}

/// Whether the fallback can run: why not where the text encoder cannot be loaded.
pub fn available() -> Result<(), String> {
    space().map(|_| ())
}

/// The nearest vocabulary phrase of `raw` (a name the rules cannot map) among those whose
/// side fits (a sided name: sided parts; a name without a side: any), with the canonical
/// name it would give; `None` when nothing fits. Deterministic and cached per process; an
/// error when the text encoder cannot be loaded.
pub fn nearest(raw: &str) -> Result<Option<Nearest>, String> {
    let mut space = space()?.lock().map_err(|e| e.to_string())?;
    if let Some(answer) = space.answers.get(raw) {
        return Ok(answer.clone());
    }
    let rules = NameRules::builtin();
    let answer = match rules.unread(raw) {
        None => None,
        Some(unread) => {
            let query = space
                .encoder
                .encode(&[unread.phrase.as_str()])
                .map_err(|e| e.to_string())?
                .remove(0);
            rules
                .phrases()
                .iter()
                .zip(&space.phrases)
                .filter(|((_, _, sided), _)| *sided || unread.side.is_none())
                .filter_map(|((part, phrase, _), v)| {
                    let similarity = v.iter().zip(&query).map(|(a, b)| f64::from(a * b)).sum();
                    let name = unread.name(part)?;
                    Some(Nearest {
                        name,
                        phrase: phrase.clone(),
                        similarity,
                    })
                })
                .max_by(|a, b| a.similarity.total_cmp(&b.similarity))
        }
    };
    space.answers.insert(raw.to_string(), answer.clone());
    Ok(answer)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Skips (with a note) where the text encoder has not been exported.
    fn encoder_present() -> bool {
        let ok = available().is_ok();
        if !ok {
            eprintln!("skipped: no text encoder (bash scripts/setup-python.sh)");
        }
        ok
    }

    #[test]
    fn nearest_phrases_keep_sides_and_numbers() {
        if !encoder_present() {
            return;
        }
        let n = nearest("mixamorig:LeftFingerTip2").unwrap().unwrap();
        assert_eq!(
            (n.name.as_str(), n.phrase.as_str()),
            ("LeftFinger2", "finger")
        );
        assert!(n.similarity > 0.82, "{n:?}");
        // A tail takes no side: the Labrador's side strap finds only sided parts, far off.
        let strap = nearest("Dog_LeftTail001").unwrap().unwrap();
        assert!(
            strap.name.starts_with("Left") && strap.similarity < 0.6,
            "{strap:?}"
        );
        let armor = nearest("Dog_LeftArmor001").unwrap().unwrap();
        assert!(armor.similarity < 0.82, "{armor:?}");
        assert_eq!(nearest("LeftRight").unwrap(), None); // both sides: nothing to read
    }

    #[test]
    fn the_pass_maps_by_the_nearest_phrase_from_the_pipelines_similarity() {
        if !encoder_present() {
            return;
        }
        let mut clip = crate::clean::clip::tests::moving_clip();
        clip.names = ["Hips", "Spine", "FingerTip", "Dog_LeftArmor001"]
            .map(String::from)
            .to_vec();
        let mut pipeline = crate::pipeline::LoadedPipeline::builtin().pipeline;
        Names.run(&mut clip, &pipeline).unwrap();
        assert_eq!(clip.canonical, ["Hips", "Spine", "Finger", "LeftArmor001"]);
        assert_eq!(clip.unmapped, [3]);
        pipeline.names.nearest_min_similarity = 1.5; // off
        Names.run(&mut clip, &pipeline).unwrap();
        assert_eq!(
            clip.canonical,
            ["Hips", "Spine", "FingerTip", "LeftArmor001"]
        );
        assert_eq!(clip.unmapped, [2, 3]);
    }
}
