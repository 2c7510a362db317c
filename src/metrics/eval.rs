//! `uvu eval`: tokenizers reconstruct every clip of a dataset split on its own skeleton,
//! and the metrics of DESIGN.md "Metrics" go into metrics.json (CONTRACTS.md), per model
//! and subset, with a table in the shape of the paper's Table 1.
//!
//! Per subset: MPJPE, MPJPE-NT and GeoDist are means over all frames and joints of its
//! clips (diameter units, degrees), their `ci95` the 95% half-width over clips. In the
//! evaluator's space: FID between the embeddings of the true and the reconstructed clips,
//! diversity of the reconstructions (300 pairs), and over the clips with text R-Precision
//! @1/2/3 and the matching score (batches of 32, one caption drawn per clip), each repeated
//! `repeats` times with seeded shuffles (mean and 95% half-width). Text metrics are null,
//! with a note, for a subset with fewer than 32 clips with text; FID and diversity for one
//! with fewer than 32 clips. Each model's `timing` gives the frames it encoded and decoded
//! and the wall time of that (batches of one skeleton and length, up to 32 clips).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use glam::DVec3;
use serde_json::Value;

use super::report::{
    Ci95, Common, Coverage, GroundTruth, ModelMetrics, Refused, SubsetMetrics, Timing,
    TransferCi95, TransferMetrics,
};
use crate::dataset::build::BuildError;
use crate::dataset::motion_shards;
use crate::dataset::shards::{self, SkeletonRow};
use crate::features::Theta;
use crate::metrics::{self, Matrix, MotionErrors, Rng, mean_ci95};
use crate::model::text::{self, DIM};
use crate::model::tokenizer::pad_frames;
use crate::model::{Codes, Evaluator, ModelError, SkeletonInput, TextEncoder, Tokenizer};

/// R-Precision batch size and the least number of clips for the embedding metrics.
pub const BATCH: usize = 32;
/// Random pairs for diversity.
pub const DIVERSITY_PAIRS: usize = 300;

/// Why an evaluation could not run.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Data(#[from] BuildError),
    #[error(transparent)]
    Shard(#[from] shards::ShardError),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("{0}")]
    Invalid(String),
}

/// One clip to evaluate.
pub struct EvalClip {
    pub id: String,
    pub subset: String,
    /// `SOURCE` or `SOURCE/CORPUS` (the `source` and `corpus` columns).
    pub source: String,
    /// Index into [`EvalSet::skeletons`].
    pub skeleton: usize,
    pub theta: Theta,
    pub texts: Vec<String>,
    /// `uvu augment`'s source clip id and augmentation JSON (null in builds).
    pub augmented_from: Option<String>,
    pub augmentation: Option<String>,
}

/// The clips of a split and their skeletons (with the models' inputs).
pub struct EvalSet {
    pub clips: Vec<EvalClip>,
    pub skeletons: Vec<SkeletonRow>,
    pub inputs: Vec<SkeletonInput>,
}

impl EvalSet {
    /// The clips of `split` (`all`: every clip) of the dataset in `data`, sorted by id.
    pub fn load(data: &Path, split: &str, text: &mut TextEncoder) -> Result<EvalSet, EvalError> {
        let mut set = EvalSet::skeletons(data, text)?;
        for path in motion_shards(data)? {
            set.read_clips(&path, split)?;
        }
        if set.clips.is_empty() {
            return Err(EvalError::Invalid(format!(
                "{}: no clips in split {split:?}",
                data.display()
            )));
        }
        set.clips.sort_by(|a, b| a.id.cmp(&b.id));
        Ok(set)
    }

    /// The skeletons of the dataset in `data` and the models' inputs for them, no clips:
    /// [`EvalSet::read_clips`] adds them a shard at a time.
    pub fn skeletons(data: &Path, text: &mut TextEncoder) -> Result<EvalSet, EvalError> {
        let mut skeletons = shards::read_skeletons(&data.join("skeletons.parquet"))?;
        // The build's name embeddings where it wrote them (moved into the inputs: the
        // rows keep none), else the text encoder's now.
        let has = |s: &SkeletonRow| s.name_embeddings.len() == s.canonical_names.len() * DIM;
        let names = skeletons
            .iter()
            .filter(|s| !has(s))
            .flat_map(|s| s.canonical_names.clone());
        let embed = text::embed_all(text, names)?;
        let inputs = skeletons
            .iter_mut()
            .map(|s| {
                if has(s) {
                    SkeletonInput {
                        name_embeddings: std::mem::take(&mut s.name_embeddings),
                        ..s.input(&HashMap::new())
                    }
                } else {
                    s.input(&embed)
                }
            })
            .collect();
        Ok(EvalSet {
            clips: Vec::new(),
            skeletons,
            inputs,
        })
    }

    /// Appends the clips of `split` (`all`: every clip) in the motion shard `path`.
    pub fn read_clips(&mut self, path: &Path, split: &str) -> Result<(), EvalError> {
        let index: HashMap<&str, usize> = self
            .skeletons
            .iter()
            .enumerate()
            .map(|(i, s)| (s.skeleton.as_str(), i))
            .collect();
        for row in shards::read_motions(path)? {
            if split != "all" && row.split != split {
                continue;
            }
            let skeleton = *index.get(row.skeleton.as_str()).ok_or_else(|| {
                EvalError::Invalid(format!(
                    "{}: clip {}: skeleton {} is not in skeletons.parquet",
                    path.display(),
                    row.id,
                    row.skeleton
                ))
            })?;
            let joints = self.skeletons[skeleton].parents.len();
            self.clips.push(EvalClip {
                theta: Theta {
                    frames: row.frames as usize,
                    joints,
                    values: row.theta,
                    start_position: DVec3::from_array(row.start_position),
                },
                source: match row.corpus {
                    Some(c) => format!("{}/{c}", row.source),
                    None => row.source,
                },
                id: row.id,
                subset: row.subset,
                skeleton,
                texts: row.texts,
                augmented_from: row.augmented_from,
                augmentation: row.augmentation,
            });
        }
        Ok(())
    }

    /// Each subset's name and clip indices, by name.
    #[must_use]
    pub fn subsets(&self) -> BTreeMap<String, Vec<usize>> {
        self.group_by(|c| c.subset.clone())
    }

    /// Clip indices grouped by `key`, by key.
    fn group_by(&self, key: impl Fn(&EvalClip) -> String) -> BTreeMap<String, Vec<usize>> {
        let mut out: BTreeMap<String, Vec<usize>> = BTreeMap::new();
        for (i, c) in self.clips.iter().enumerate() {
            out.entry(key(c)).or_default().push(i);
        }
        out
    }

    /// The subsets, and where `seen` lists skeleton hashes, each subset's clips on those
    /// skeletons (`SUBSET/seen`) and on the others (`SUBSET/unseen`).
    #[must_use]
    pub fn subsets_seen(&self, seen: Option<&[String]>) -> BTreeMap<String, Vec<usize>> {
        let mut out = self.subsets();
        if let Some(seen) = seen {
            let seen: std::collections::HashSet<&str> = seen.iter().map(String::as_str).collect();
            out.extend(self.group_by(|c| {
                let hash = self.skeletons[c.skeleton].skeleton.as_str();
                let which = if seen.contains(hash) {
                    "seen"
                } else {
                    "unseen"
                };
                format!("{}/{which}", c.subset)
            }));
        }
        out
    }

    /// Groups of clip indices that share a skeleton and a length, at most `BATCH` each.
    fn batches(&self, frames: impl Fn(&EvalClip) -> usize) -> Vec<Vec<usize>> {
        let mut groups: BTreeMap<(usize, usize), Vec<usize>> = BTreeMap::new();
        for (i, c) in self.clips.iter().enumerate() {
            groups.entry((c.skeleton, frames(c))).or_default().push(i);
        }
        groups
            .into_values()
            .flat_map(|g| g.chunks(BATCH).map(<[usize]>::to_vec).collect::<Vec<_>>())
            .collect()
    }
}

/// Each clip encoded and decoded on its own skeleton (cropped to its frames), or None
/// where the model cannot take the skeleton. The batches are shared out among `workers`
/// (copies of one tokenizer, see [`Tokenizer::workers`]), each on its own thread;
/// `progress` is called with clips done.
pub fn reconstruct_all(
    workers: &mut [Tokenizer],
    set: &EvalSet,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<Option<Theta>>, ModelError> {
    let r = workers.first().map_or(1, Tokenizer::downsample);
    let batches = set.batches(|c| c.theta.frames.div_ceil(r) * r);
    let next = AtomicUsize::new(0);
    let done: Vec<Result<Vec<(usize, Theta)>, ModelError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = workers
            .iter_mut()
            .map(|model| {
                let (next, batches) = (&next, &batches);
                scope.spawn(move || {
                    let mut done = Vec::new();
                    while let Some(batch) = batches.get(next.fetch_add(1, Ordering::Relaxed)) {
                        done.extend(reconstruct_batch(model, set, batch)?);
                        progress(batch.len());
                    }
                    Ok(done)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a reconstruction worker panicked"))
            .collect()
    });
    let mut out: Vec<Option<Theta>> = (0..set.clips.len()).map(|_| None).collect();
    for (i, theta) in done
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .flatten()
    {
        out[i] = Some(theta);
    }
    Ok(out)
}

/// One batch of clips (one skeleton, one padded length) encoded and decoded; nothing
/// when the model cannot take the skeleton.
fn reconstruct_batch(
    model: &mut Tokenizer,
    set: &EvalSet,
    batch: &[usize],
) -> Result<Vec<(usize, Theta)>, ModelError> {
    let r = model.downsample();
    let skeleton = &set.inputs[set.clips[batch[0]].skeleton];
    if model.check_joints(skeleton.joints()).is_err() {
        return Ok(Vec::new());
    }
    let padded: Vec<Theta> = batch
        .iter()
        .map(|&i| pad_frames(&set.clips[i].theta, r))
        .collect();
    let codes = model.encode(&padded.iter().collect::<Vec<_>>(), skeleton)?;
    let decoded = model.decode(&codes.iter().collect::<Vec<_>>(), skeleton)?;
    Ok(batch
        .iter()
        .zip(decoded)
        .map(|(&i, mut values)| {
            let truth = &set.clips[i].theta;
            values.truncate(truth.frames * truth.joints * 9);
            let theta = Theta {
                values,
                ..truth.clone()
            };
            (i, theta)
        })
        .collect())
}

/// Evaluator embeddings of each clip's Theta (`thetas[i]` for clip i; None: skipped);
/// `progress` is called with the clips of each batch done.
pub fn embed_motions(
    evaluator: &mut Evaluator,
    set: &EvalSet,
    thetas: &[Option<&Theta>],
    progress: &dyn Fn(usize),
) -> Result<Vec<Option<Vec<f32>>>, ModelError> {
    let mut out: Vec<Option<Vec<f32>>> = vec![None; set.clips.len()];
    for batch in set.batches(|c| c.theta.frames) {
        let batch: Vec<usize> = batch.into_iter().filter(|&i| thetas[i].is_some()).collect();
        let Some(&first) = batch.first() else {
            continue;
        };
        let values: Vec<&[f32]> = batch
            .iter()
            .map(|&i| thetas[i].map_or(&[][..], |t| &t.values[..]))
            .collect();
        let skeleton = &set.inputs[set.clips[first].skeleton];
        let frames = set.clips[first].theta.frames;
        let vectors = evaluator.embed_motions(&values, frames, skeleton)?;
        for (&i, v) in batch.iter().zip(vectors) {
            out[i] = Some(v);
        }
        progress(batch.len());
    }
    Ok(out)
}

/// What the evaluator gives for a split: the true clips' embeddings and the evaluator
/// embeddings of every clip's captions.
pub struct EvaluatorSpace<'a> {
    pub evaluator: &'a mut Evaluator,
    pub real: Vec<Option<Vec<f32>>>,
    /// Per clip, one embedding per caption.
    pub texts: Vec<Vec<Vec<f32>>>,
}

impl EvaluatorSpace<'_> {
    /// Embeds the true clips and the captions of `set`.
    pub fn new<'a>(
        evaluator: &'a mut Evaluator,
        text: &mut TextEncoder,
        set: &EvalSet,
    ) -> Result<EvaluatorSpace<'a>, ModelError> {
        let truths: Vec<Option<&Theta>> = set.clips.iter().map(|c| Some(&c.theta)).collect();
        let real = embed_motions(evaluator, set, &truths, &|_| {})?;
        let minilm = text::embed_all(text, set.clips.iter().flat_map(|c| c.texts.clone()))?;
        let mut texts = Vec::with_capacity(set.clips.len());
        for c in &set.clips {
            let m: Vec<Vec<f32>> = c.texts.iter().map(|t| minilm[t].clone()).collect();
            texts.push(evaluator.embed_texts(&m)?);
        }
        Ok(EvaluatorSpace {
            evaluator,
            real,
            texts,
        })
    }
}

/// Options of an evaluation.
#[derive(Clone, Debug)]
pub struct EvalOptions {
    pub repeats: usize,
    pub seed: u64,
    /// Per clip of the set, whether every model evaluated beside this one takes it (empty:
    /// all do). A model that took clips others refused also reports its figures on the
    /// clips all took (`common`), the like-for-like comparison.
    pub taken_by_all: Vec<bool>,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            repeats: 20,
            seed: 0,
            taken_by_all: Vec::new(),
        }
    }
}

/// One model's entry of metrics.json (`id`, `variant`, `subsets`).
pub fn model_metrics(
    workers: &mut [Tokenizer],
    set: &EvalSet,
    space: &mut Option<EvaluatorSpace>,
    opts: &EvalOptions,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<ModelMetrics, EvalError> {
    let started = std::time::Instant::now();
    let recon = reconstruct_all(workers, set, progress)?;
    let model = &workers[0];
    let seconds = started.elapsed().as_secs_f64();
    let frames: usize = (0..set.clips.len())
        .filter(|&i| recon[i].is_some())
        .map(|i| set.clips[i].theta.frames)
        .sum();
    let generated = match space {
        Some(s) => {
            let refs: Vec<Option<&Theta>> = recon.iter().map(Option::as_ref).collect();
            Some(embed_motions(s.evaluator, set, &refs, &|_| {})?)
        }
        None => None,
    };
    let refused = |i: usize| {
        let joints = set.skeletons[set.clips[i].skeleton].parents.len();
        let why = model.check_joints(joints).err();
        why.unwrap_or_else(|| "the model gave no reconstruction".into())
    };
    let errors: Vec<Option<MotionErrors>> = (0..set.clips.len())
        .map(|i| {
            let c = &set.clips[i];
            let (parents, offsets) = set.skeletons[c.skeleton].geometry();
            let pred = recon[i].as_ref()?;
            Some(metrics::motion_errors(&parents, &offsets, &c.theta, pred))
        })
        .collect();
    let of =
        |idx: &[usize]| -> Vec<MotionErrors> { idx.iter().filter_map(|&i| errors[i]).collect() };
    let entry = |members: &[usize]| {
        let (taken, left): (Vec<usize>, Vec<usize>) =
            members.iter().partition(|&&i| recon[i].is_some());
        let mut entry = SubsetMetrics {
            clips: taken.len(),
            frames: Some(taken.iter().map(|&i| set.clips[i].theta.frames).sum()),
            coverage: Some(Coverage {
                clips: taken.len(),
                of: members.len(),
            }),
            refused: left
                .iter()
                .map(|&i| Refused {
                    id: set.clips[i].id.clone(),
                    reason: refused(i),
                })
                .collect(),
            ..SubsetMetrics::default()
        };
        if taken.is_empty() {
            let why = entry.refused[0].reason.clone();
            null_metrics(&mut entry, &format!("took no clip of this subset: {why}"));
            return entry;
        }
        motion_entry(&mut entry, &of(&taken));
        let common: Vec<usize> = taken
            .iter()
            .copied()
            .filter(|&i| opts.taken_by_all.get(i).copied().unwrap_or(true))
            .collect();
        if !common.is_empty() && common.len() < taken.len() {
            let mut c = SubsetMetrics::default();
            motion_entry(&mut c, &of(&common));
            entry.common = Some(Common {
                clips: common.len(),
                mpjpe: c.mpjpe,
                mpjpe_per_clip: c.mpjpe_per_clip,
                mpjpe_w64: c.mpjpe_w64,
                mpjpe_nt: c.mpjpe_nt,
                geodist_deg: c.geodist_deg,
                accel_error: c.accel_error,
            });
        }
        match (space.as_ref(), generated.as_ref()) {
            (Some(s), Some(g)) => embedding_entry(&mut entry, &taken, s, g, opts),
            _ => text_null(&mut entry, "no evaluator"),
        }
        entry
    };
    let seen = model.info.train_skeletons.as_deref();
    let subsets = set
        .subsets_seen(seen)
        .into_iter()
        .map(|(k, members)| (k, entry(&members)))
        .collect();
    let sources = set
        .group_by(|c| c.source.clone())
        .into_iter()
        .map(|(k, members)| (k, entry(&members)))
        .collect();
    Ok(ModelMetrics {
        id: model.info.name.clone(),
        variant: model.info.variant.clone(),
        subsets,
        sources,
        timing: Some(Timing {
            frames,
            encode_decode_seconds: seconds,
            frames_per_second: frames as f64 / seconds.max(1e-9),
        }),
        transfer: None,
    })
}

/// The evaluator's figures on the true clips themselves (the "real motion" row of the
/// text-to-motion tables: R-Precision and matching score of the data, its diversity; FID
/// 0 by construction), per subset: how far the evaluator can be trusted.
#[must_use]
pub fn ground_truth_metrics(
    set: &EvalSet,
    space: &EvaluatorSpace,
    opts: &EvalOptions,
) -> GroundTruth {
    let mut subsets = BTreeMap::new();
    for (subset, members) in set.subsets() {
        let mut entry = SubsetMetrics {
            clips: members.len(),
            ..SubsetMetrics::default()
        };
        embedding_entry(&mut entry, &members, space, &space.real, opts);
        subsets.insert(subset, entry);
    }
    GroundTruth { subsets }
}

fn null_metrics(entry: &mut SubsetMetrics, note: &str) {
    (entry.mpjpe, entry.mpjpe_nt, entry.geodist_deg) = (None, None, None);
    (entry.mpjpe_per_clip, entry.mpjpe_w64, entry.accel_error) = (None, None, None);
    entry.ci95 = Ci95::default();
    entry.repeats = 0;
    text_null(entry, note);
}

fn text_null(entry: &mut SubsetMetrics, note: &str) {
    entry.r_precision = None;
    (entry.fid, entry.matching_score, entry.diversity) = (None, None, None);
    entry.note = Some(note.to_string());
}

/// How to read a motion metric.
type Metric = fn(&MotionErrors) -> f64;

fn motion_entry(entry: &mut SubsetMetrics, errors: &[MotionErrors]) {
    let total: usize = errors.iter().map(|e| e.count).sum();
    let weighted = |f: fn(&MotionErrors) -> f64| {
        errors.iter().map(|e| f(e) * e.count as f64).sum::<f64>() / total.max(1) as f64
    };
    let half = |f: fn(&MotionErrors) -> f64| {
        let v: Vec<f64> = errors.iter().map(f).collect();
        mean_ci95(&v).1
    };
    let metric: [Metric; 5] = [
        |e| e.mpjpe,
        |e| e.mpjpe_nt,
        |e| e.geodist_deg,
        |e| e.mpjpe_w64,
        |e| e.accel_error,
    ];
    let [mpjpe, mpjpe_nt, geodist, w64, accel] = metric.map(|f| (Some(weighted(f)), Some(half(f))));
    let per_clip: Vec<f64> = errors.iter().map(|e| e.mpjpe).collect();
    entry.mpjpe_per_clip = Some(mean_ci95(&per_clip).0);
    (entry.mpjpe_w64, entry.ci95.mpjpe_w64) = w64;
    (entry.mpjpe, entry.ci95.mpjpe) = mpjpe;
    (entry.mpjpe_nt, entry.ci95.mpjpe_nt) = mpjpe_nt;
    (entry.geodist_deg, entry.ci95.geodist_deg) = geodist;
    (entry.accel_error, entry.ci95.accel_error) = accel;
}

pub fn embedding_entry(
    entry: &mut SubsetMetrics,
    members: &[usize],
    space: &EvaluatorSpace,
    generated: &[Option<Vec<f32>>],
    opts: &EvalOptions,
) {
    let rows = |v: &[Option<Vec<f32>>], idx: &[usize]| -> Matrix {
        let r: Vec<Vec<f32>> = idx.iter().filter_map(|&i| v[i].clone()).collect();
        Matrix::from_rows(&r)
    };
    let mut notes = Vec::new();
    entry.repeats = opts.repeats;
    if members.len() < BATCH {
        (entry.fid, entry.diversity) = (None, None);
        notes.push(format!(
            "FID and diversity need at least {BATCH} clips, the subset has {}",
            members.len()
        ));
    } else {
        let real = rows(&space.real, members);
        let generated_m = rows(generated, members);
        entry.fid = Some(metrics::fid(&real, &generated_m));
        let mut rng = Rng::new(opts.seed);
        let d: Vec<f64> = (0..opts.repeats)
            .filter_map(|_| metrics::diversity(&generated_m, DIVERSITY_PAIRS, &mut rng))
            .collect();
        let (m, h) = mean_ci95(&d);
        (entry.diversity, entry.ci95.diversity) = (Some(m), Some(h));
    }
    let with_text: Vec<usize> = members
        .iter()
        .copied()
        .filter(|&i| !space.texts[i].is_empty())
        .collect();
    if with_text.len() < BATCH {
        (entry.r_precision, entry.matching_score) = (None, None);
        notes.push(format!(
            "text metrics need at least {BATCH} clips with text, the subset has {}",
            with_text.len()
        ));
    } else {
        let motion = rows(generated, &with_text);
        let mut rng = Rng::new(opts.seed ^ 0x9e37_79b9);
        let mut runs = Vec::new();
        for _ in 0..opts.repeats {
            let captions: Vec<Vec<f32>> = with_text
                .iter()
                .map(|&i| space.texts[i][rng.below(space.texts[i].len())].clone())
                .collect();
            let text = Matrix::from_rows(&captions);
            runs.extend(metrics::retrieval(&text, &motion, BATCH, &mut rng));
        }
        let stat = |f: &dyn Fn(&metrics::Retrieval) -> f64| {
            let v: Vec<f64> = runs.iter().map(f).collect();
            mean_ci95(&v)
        };
        let r: Vec<(f64, f64)> = (0..3).map(|k| stat(&|x| x.r_precision[k])).collect();
        let (ms, ms_h) = stat(&|x| x.matching_score);
        entry.r_precision = Some([r[0].0, r[1].0, r[2].0]);
        entry.ci95.r_precision = Some([r[0].1, r[1].1, r[2].1]);
        (entry.matching_score, entry.ci95.matching_score) = (Some(ms), Some(ms_h));
    }
    if !notes.is_empty() {
        entry.note = Some(notes.join("; "));
    }
}

/// The fraction of positions at which two code sequences of one shape differ.
fn code_distance(a: &Codes, b: &Codes) -> f64 {
    let differ = a
        .values
        .iter()
        .zip(&b.values)
        .filter(|(x, y)| x != y)
        .count();
    differ as f64 / a.values.len().max(1) as f64
}

fn pearson(x: &[f64], y: &[f64]) -> Option<f64> {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx).powi(2);
        syy += (b - my).powi(2);
    }
    (x.len() >= 3 && sxx > 0.0 && syy > 0.0).then(|| sxy / (sxx * syy).sqrt())
}

/// The transfer benchmark (beyond the paper): every topology variant of `aug` (from `uvu
/// augment --topology`) whose source clip is in `set` is the exact ground truth of that
/// clip's motion on the perturbed skeleton. Each source clip is encoded on its skeleton and
/// decoded onto the variant's; `mpjpe_shared` is the mean position error over frames and
/// the joints the two skeletons share (`source_joints` not null), diameter units, with
/// its 95% half-width over pairs. `distance_pearson_r`: the Pearson correlation, over
/// pairs of clips with codes of one length, between the fraction of differing codes of
/// the two source clips and that of the two transferred clips re-encoded on their
/// perturbed skeletons (how well transfer keeps the token-space geometry).
pub fn transfer_metrics(
    model: &mut Tokenizer,
    set: &EvalSet,
    aug: &EvalSet,
) -> Result<TransferMetrics, EvalError> {
    let by_id: HashMap<&str, usize> = set
        .clips
        .iter()
        .enumerate()
        .map(|(i, c)| (c.id.as_str(), i))
        .collect();
    let r = model.downsample();
    let (mut errors, mut accels) = (Vec::new(), Vec::new());
    let mut pairs = Vec::new();
    let mut skipped = 0;
    for v in &aug.clips {
        let Some(&src) = v.augmented_from.as_deref().and_then(|id| by_id.get(id)) else {
            continue;
        };
        let meta: Value = v
            .augmentation
            .as_deref()
            .and_then(|a| serde_json::from_str(a).ok())
            .unwrap_or(Value::Null);
        if meta["kind"] != "topology" {
            continue;
        }
        let source = &set.clips[src];
        let (s_in, t_in) = (&set.inputs[source.skeleton], &aug.inputs[v.skeleton]);
        if model
            .check_joints(s_in.joints().max(t_in.joints()))
            .is_err()
        {
            skipped += 1;
            continue;
        }
        let shared: Vec<usize> = meta["source_joints"]
            .as_array()
            .map(|a| (0..a.len()).filter(|&j| !a[j].is_null()).collect())
            .unwrap_or_default();
        let codes = model
            .encode(&[&pad_frames(&source.theta, r)], s_in)?
            .remove(0);
        let mut values = model.decode(&[&codes], t_in)?.remove(0);
        values.truncate(v.theta.frames * v.theta.joints * 9);
        let pred = Theta {
            values,
            ..v.theta.clone()
        };
        let sk = &aug.skeletons[v.skeleton];
        let (parents, offsets) = sk.geometry();
        let start = v.theta.start_position;
        let a = metrics::positions(&parents, &offsets, &v.theta, start, true);
        let b = metrics::positions(&parents, &offsets, &pred, start, true);
        let j = v.theta.joints;
        let on_shared = |p: &[DVec3]| -> Vec<DVec3> {
            (0..v.theta.frames)
                .flat_map(|t| shared.iter().map(move |&k| p[t * j + k]))
                .collect()
        };
        let (a, b) = (on_shared(&a), on_shared(&b));
        let distances: f64 = a.iter().zip(&b).map(|(x, y)| x.distance(*y)).sum();
        errors.push(distances / a.len().max(1) as f64);
        accels.push(metrics::motion::accel_error(&a, &b, shared.len()));
        let again = model.encode(&[&pad_frames(&pred, r)], t_in)?.remove(0);
        pairs.push((codes, again));
    }
    let (mean, half) = if errors.is_empty() {
        (f64::NAN, 0.0)
    } else {
        mean_ci95(&errors)
    };
    let (accel, accel_half) = mean_ci95(&accels);
    let (mut before, mut after) = (Vec::new(), Vec::new());
    for i in 0..pairs.len() {
        for k in i + 1..pairs.len() {
            let (a, b) = (&pairs[i], &pairs[k]);
            if a.0.values.len() == b.0.values.len() && a.1.values.len() == b.1.values.len() {
                before.push(code_distance(&a.0, &b.0));
                after.push(code_distance(&a.1, &b.1));
            }
        }
    }
    Ok(TransferMetrics {
        pairs: errors.len(),
        skipped,
        mpjpe_shared: (!errors.is_empty()).then_some(mean),
        accel_shared: (!errors.is_empty()).then_some(accel),
        ci95: TransferCi95 {
            mpjpe_shared: Some(half),
            accel_shared: (!errors.is_empty()).then_some(accel_half),
        },
        distance_pearson_r: pearson(&before, &after),
        distance_pairs: before.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pearson_of_lines_and_constants() {
        let x = [1.0, 2.0, 3.0, 4.0];
        let r = pearson(&x, &[3.0, 5.0, 7.0, 9.0]).unwrap();
        assert!((r - 1.0).abs() < 1e-12);
        let r = pearson(&x, &[1.0, 0.0, -1.0, -2.0]).unwrap();
        assert!((r + 1.0).abs() < 1e-12);
        assert_eq!(pearson(&x, &[2.0; 4]), None);
        assert_eq!(pearson(&x[..2], &x[..2]), None);
    }
}
