use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

use super::names::NameRules;
use super::{Clip, Context, Pass, PassReport, Rejected};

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

    fn run(&self, clip: &mut Clip, cx: &Context) -> Result<PassReport, Rejected> {
        let min = cx.pipeline.names.nearest_min_similarity;
        // Without the fallback (none given, or its text encoder cannot be loaded) the rules
        // alone map; the drivers report why with `NearestNames::available`.
        let out = NameRules::builtin().standardize_with(&clip.names, &clip.parents, &mut |raw| {
            cx.nearest?
                .nearest(raw)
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

/// A text embedder for the nearest-neighbour fallback: unit vectors, one per text. The
/// model layer implements it with the MiniLM text encoder; the passes only see this trait.
pub trait TextEmbedder: Send {
    /// The embeddings of `texts`, in order.
    fn embed(&mut self, texts: &[&str]) -> Result<Vec<Vec<f32>>, String>;
}

/// Loads a [`TextEmbedder`] on first use.
type Loader = Box<dyn Fn() -> Result<Box<dyn TextEmbedder>, String> + Send + Sync>;

/// The embeddings of the vocabulary's phrases, and the answers so far.
struct Space {
    phrases: Vec<Vec<f32>>,
    answers: HashMap<String, Option<Nearest>>,
}

/// The names pass's nearest-neighbour fallback: the embedder is loaded on the first name
/// the rules cannot map (never, where the rules map every name), then shared by the
/// threads of a build; answers are cached.
pub struct NearestNames {
    load: Loader,
    embedder: OnceLock<Result<Mutex<Box<dyn TextEmbedder>>, String>>,
    space: OnceLock<Result<Mutex<Space>, String>>,
}

impl NearestNames {
    /// A fallback whose embedder `load` makes on first use.
    #[must_use]
    pub fn new(
        load: impl Fn() -> Result<Box<dyn TextEmbedder>, String> + Send + Sync + 'static,
    ) -> NearestNames {
        NearestNames {
            load: Box::new(load),
            embedder: OnceLock::new(),
            space: OnceLock::new(),
        }
    }

    /// The embeddings of `texts` by the fallback's embedder (loaded once, on first use, for
    /// both this and [`NearestNames::nearest`]).
    pub fn embed(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>, String> {
        let embedder = self
            .embedder
            .get_or_init(|| (self.load)().map(Mutex::new))
            .as_ref()
            .map_err(Clone::clone)?;
        embedder.lock().map_err(|e| e.to_string())?.embed(texts)
    }

    fn space(&self) -> Result<&Mutex<Space>, String> {
        self.space
            .get_or_init(|| {
                let texts: Vec<&str> = NameRules::builtin()
                    .phrases()
                    .iter()
                    .map(|(_, p, _)| p.as_str())
                    .collect();
                Ok(Mutex::new(Space {
                    phrases: self.embed(&texts)?,
                    answers: HashMap::new(),
                }))
            })
            .as_ref()
            .map_err(Clone::clone)
    }

    /// Whether the fallback can run: why not where the embedder cannot be loaded.
    pub fn available(&self) -> Result<(), String> {
        self.space().map(|_| ())
    }

    /// The nearest vocabulary phrase of `raw` (a name the rules cannot map) among those
    /// whose side fits (a sided name: sided parts; a name without a side: any), with the
    /// canonical name it would give; `None` when nothing fits. Deterministic and cached; an
    /// error when the embedder cannot be loaded.
    pub fn nearest(&self, raw: &str) -> Result<Option<Nearest>, String> {
        let mut space = self.space()?.lock().map_err(|e| e.to_string())?;
        if let Some(answer) = space.answers.get(raw) {
            return Ok(answer.clone());
        }
        let rules = NameRules::builtin();
        let answer = match rules.unread(raw) {
            None => None,
            Some(unread) => {
                let query = self.embed(&[unread.phrase.as_str()])?.remove(0);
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
}
