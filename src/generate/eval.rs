//! `uvu eval --generate`: the text-to-motion benchmark (issue 20) in the evaluator's space.
//!
//! Each captioned clip of the split gets one of its captions (drawn by the seed), and the
//! generator draws `samples` motions for it, decoded by its tokenizer on the clip's own
//! skeleton at the clip's length (at most the generator's longest). Four references are
//! judged on the same captions: `reconstruction`, the clip encoded and decoded by the
//! generator's tokenizer (what a generator of its codes can at best reach); `retrieval`,
//! the train clips of the clip's subset nearest to the caption in the evaluator's space (a
//! strong copy baseline); `random`, random train clips of that subset; and the ground
//! truth, the clip itself. Per subset (and, by the
//! tokenizer's `train_skeletons`, `SUBSET/seen` and `SUBSET/unseen`) each row has FID
//! against the subset's true clips, R-Precision@1/2/3 and the matching score of the drawn
//! captions (batches of 32, `repeats` shuffles), diversity, and multimodality: the mean
//! distance between the `samples` motions of one caption, over the captions (the nearest
//! `samples` clips for `retrieval`; null for the ground truth, which has one motion per
//! caption). Cross-species, the generated row also has `A on B`: subset A's generated codes
//! decoded on the train skeleton of subset B with the most train clips, judged against A's
//! captions and true clips.

use std::collections::BTreeMap;

use super::{Sampling, sample};
use crate::metrics::eval::{
    EvalError, EvalOptions, EvalSet, EvaluatorSpace, embed_motions, embedding_entry,
};
use crate::metrics::report::{GroundTruth, ModelMetrics, SubsetMetrics};
use crate::metrics::{Rng, mean_ci95};
use crate::model::generator::Generator;
use crate::model::tokenizer::pad_frames;
use crate::model::{Codes, Evaluator, ModelError, SkeletonInput, TextEncoder, Tokenizer, text};

/// How the benchmark draws.
#[derive(Clone, Debug)]
pub struct GenerationOptions {
    /// The sampling of every motion; each motion's seed is this seed plus its number.
    pub sampling: Sampling,
    /// Motions per caption, at least 1 (multimodality needs 2).
    pub samples: usize,
    pub eval: EvalOptions,
}

/// The rows of the benchmark: the generator's, `reconstruction`'s, `retrieval`'s and
/// `random`'s figures, and the ground truth's.
pub struct GenerationMetrics {
    pub rows: Vec<ModelMetrics>,
    pub ground_truth: GroundTruth,
    /// Motions generated and decoded, and the seconds that took.
    pub motions: usize,
    pub seconds: f64,
}

/// Per sample, per clip of the set: an embedding (None where the clip has none).
type Rows = Vec<Vec<Option<Vec<f32>>>>;

/// The benchmark on `test`'s captioned clips, the references drawn from `train`;
/// `progress` is called once per caption generated.
pub fn generation_metrics(
    generator: &mut Generator,
    tokenizer: &mut Tokenizer,
    evaluator: &mut Evaluator,
    text: &mut TextEncoder,
    [test, train]: [&EvalSet; 2],
    opts: &GenerationOptions,
    progress: &dyn Fn(usize),
) -> Result<GenerationMetrics, EvalError> {
    let n = test.clips.len();
    let samples = opts.samples.max(1);
    let mut rng = Rng::new(opts.eval.seed);
    let caption: Vec<Option<&String>> = test
        .clips
        .iter()
        .map(|c| (!c.texts.is_empty()).then(|| &c.texts[rng.below(c.texts.len())]))
        .collect();
    let captioned: Vec<usize> = (0..n).filter(|&i| caption[i].is_some()).collect();
    if captioned.is_empty() {
        return Err(EvalError::Invalid(
            "no clip of the split has a caption".into(),
        ));
    }
    let minilm = text::embed_all(text, captioned.iter().map(|&i| caption[i].unwrap().clone()))?;
    let drawn: Vec<Vec<f32>> = captioned
        .iter()
        .map(|&i| minilm[caption[i].unwrap()].clone())
        .collect();
    let mut texts: Vec<Vec<Vec<f32>>> = vec![Vec::new(); n];
    for (&i, e) in captioned.iter().zip(evaluator.embed_texts(&drawn)?) {
        texts[i] = vec![e];
    }
    let real = embed_motions(evaluator, test, &every(test), &|_| {})?;
    let train_real = embed_motions(evaluator, train, &every(train), &|_| {})?;

    let started = std::time::Instant::now();
    let (r, max) = (
        tokenizer.downsample(),
        generator.info.max_steps.unwrap_or(usize::MAX),
    );
    let mut codes: Vec<Vec<Codes>> = vec![Vec::new(); n];
    let mut generated: Rows = vec![vec![None; n]; samples];
    for (&i, caption) in captioned.iter().zip(&drawn) {
        generator.caption.clone_from(caption);
        let clip = &test.clips[i];
        let steps = clip.theta.frames.div_ceil(r).min(max);
        let frames = clip.theta.frames.min(steps * r);
        for (s, row) in generated.iter_mut().enumerate() {
            let sampling = Sampling {
                seed: opts.sampling.seed.wrapping_add((i * samples + s) as u64),
                ..opts.sampling
            };
            let c = sample(generator, &vec![None; steps], &sampling)?;
            let skeleton = &test.inputs[clip.skeleton];
            row[i] = Some(judge(tokenizer, evaluator, &c, frames, skeleton)?);
            codes[i].push(c);
        }
        progress(1);
    }
    let seconds = started.elapsed().as_secs_f64();
    // The tokenizer's own reconstruction of each clip: what a generator of its codes at
    // best gives.
    let mut reconstruction: Rows = vec![vec![None; n]];
    for &i in &captioned {
        let clip = &test.clips[i];
        let skeleton = &test.inputs[clip.skeleton];
        let c = tokenizer
            .encode(&[&pad_frames(&clip.theta, r)], skeleton)?
            .remove(0);
        let e = judge(tokenizer, evaluator, &c, clip.theta.frames, skeleton)?;
        reconstruction[0][i] = Some(e);
    }
    let (retrieval, random) = references(
        [test, train],
        &train_real,
        &texts,
        &captioned,
        samples,
        &mut rng,
    );

    let mut space = EvaluatorSpace {
        evaluator,
        real,
        texts,
    };
    let seen = tokenizer.info.train_skeletons.as_deref();
    let groups: BTreeMap<String, Vec<usize>> = test
        .subsets_seen(seen)
        .into_iter()
        .map(|(k, m)| (k, m.into_iter().filter(|&i| caption[i].is_some()).collect()))
        .filter(|(_, m): &(String, Vec<usize>)| !m.is_empty())
        .collect();
    let entries = |rows: &Rows, space: &EvaluatorSpace| -> BTreeMap<String, SubsetMetrics> {
        groups
            .iter()
            .map(|(k, members)| (k.clone(), entry(members, space, rows, &opts.eval)))
            .collect()
    };
    let mut generator_subsets = entries(&generated, &space);
    generator_subsets.extend(cross_species(
        tokenizer,
        &mut space,
        [test, train],
        &codes,
        opts,
    )?);
    let row = |id: &str, variant: &str, subsets| ModelMetrics {
        id: id.to_string(),
        variant: variant.to_string(),
        subsets,
        ..ModelMetrics::default()
    };
    let rows = vec![
        row(&generator.info.name, "generator", generator_subsets),
        row(
            "reconstruction",
            "baseline",
            entries(&reconstruction, &space),
        ),
        row("retrieval", "baseline", entries(&retrieval, &space)),
        row("random", "baseline", entries(&random, &space)),
    ];
    let truth = vec![space.real.clone()];
    let ground_truth = GroundTruth {
        subsets: entries(&truth, &space),
    };
    Ok(GenerationMetrics {
        rows,
        ground_truth,
        motions: captioned.len() * samples,
        seconds,
    })
}

/// The `retrieval` and `random` rows: per captioned test clip, the `samples` train clips
/// of its subset nearest to its caption (`texts`) and `samples` random ones (`train_real`:
/// the train clips' embeddings).
fn references(
    [test, train]: [&EvalSet; 2],
    train_real: &[Option<Vec<f32>>],
    texts: &[Vec<Vec<f32>>],
    captioned: &[usize],
    samples: usize,
    rng: &mut Rng,
) -> (Rows, Rows) {
    let n = test.clips.len();
    let mut retrieval: Rows = vec![vec![None; n]; samples];
    let mut random: Rows = vec![vec![None; n]; samples];
    for &i in captioned {
        let mut pool: Vec<usize> = (0..train.clips.len())
            .filter(|&j| train.clips[j].subset == test.clips[i].subset && train_real[j].is_some())
            .collect();
        if pool.is_empty() {
            continue;
        }
        for row in &mut random {
            row[i].clone_from(&train_real[pool[rng.below(pool.len())]]);
        }
        let d = |j: &usize| distance(&texts[i][0], train_real[*j].as_deref().unwrap_or(&[]));
        pool.sort_by(|a, b| d(a).total_cmp(&d(b)).then(a.cmp(b)));
        for (row, j) in retrieval.iter_mut().zip(pool.iter().cycle()) {
            row[i].clone_from(&train_real[*j]);
        }
    }
    (retrieval, random)
}

/// The generated row's `A on B` groups: each test subset A's first generated codes
/// (`codes`, per clip) decoded on the train skeleton of subset B with the most train clips.
fn cross_species(
    tokenizer: &mut Tokenizer,
    space: &mut EvaluatorSpace,
    [test, train]: [&EvalSet; 2],
    codes: &[Vec<Codes>],
    opts: &GenerationOptions,
) -> Result<BTreeMap<String, SubsetMetrics>, EvalError> {
    let r = tokenizer.downsample();
    let mut out = BTreeMap::new();
    let targets = most_used_skeletons(train);
    for (a, members) in test.subsets() {
        let members: Vec<usize> = members
            .into_iter()
            .filter(|&i| !codes[i].is_empty())
            .collect();
        for (b, &target) in targets.iter().filter(|(b, _)| **b != a) {
            let skeleton = &train.inputs[target];
            let mut rows: Rows = vec![vec![None; test.clips.len()]];
            for &i in &members {
                let frames = test.clips[i].theta.frames.min(codes[i][0].steps * r);
                rows[0][i] = Some(judge(
                    tokenizer,
                    space.evaluator,
                    &codes[i][0],
                    frames,
                    skeleton,
                )?);
            }
            let mut e = entry(&members, space, &rows, &opts.eval);
            let hash = &train.skeletons[target].skeleton;
            let on = format!("decoded on the {b} skeleton {hash} (the most used in train)");
            e.note = Some(e.note.map_or(on.clone(), |n| format!("{on}; {n}")));
            out.insert(format!("{a} on {b}"), e);
        }
    }
    Ok(out)
}

/// One row's figures on a group: those of [`embedding_entry`] on the first sample, and
/// the multimodality of all samples.
fn entry(
    members: &[usize],
    space: &EvaluatorSpace,
    rows: &Rows,
    opts: &EvalOptions,
) -> SubsetMetrics {
    let mut e = SubsetMetrics {
        clips: members.len(),
        ..SubsetMetrics::default()
    };
    embedding_entry(&mut e, members, space, &rows[0], opts);
    if let Some((m, h)) = multimodality(members, rows) {
        (e.multimodality, e.ci95.multimodality) = (Some(m), Some(h));
    }
    e
}

/// The mean over `members` of the mean distance between each member's samples (the rows),
/// and its 95% half-width over members; None with fewer than two samples.
fn multimodality(members: &[usize], rows: &Rows) -> Option<(f64, f64)> {
    let per_member: Vec<f64> = members
        .iter()
        .filter_map(|&i| {
            let s: Vec<&[f32]> = rows
                .iter()
                .map(|r| r[i].as_deref())
                .collect::<Option<_>>()?;
            let pairs: Vec<f64> = (0..s.len())
                .flat_map(|a| (a + 1..s.len()).map(move |b| (a, b)))
                .map(|(a, b)| distance(s[a], s[b]))
                .collect();
            (!pairs.is_empty()).then(|| pairs.iter().sum::<f64>() / pairs.len() as f64)
        })
        .collect();
    (!per_member.is_empty()).then(|| mean_ci95(&per_member))
}

/// Every clip's Theta.
fn every(set: &EvalSet) -> Vec<Option<&crate::features::Theta>> {
    set.clips.iter().map(|c| Some(&c.theta)).collect()
}

/// `codes` decoded on `skeleton`, `frames` kept, embedded by the evaluator.
fn judge(
    tokenizer: &mut Tokenizer,
    evaluator: &mut Evaluator,
    codes: &Codes,
    frames: usize,
    skeleton: &SkeletonInput,
) -> Result<Vec<f32>, ModelError> {
    let mut values = tokenizer.decode(&[codes], skeleton)?.remove(0);
    values.truncate(frames * skeleton.joints() * 9);
    Ok(evaluator
        .embed_motions(&[&values], frames, skeleton)?
        .remove(0))
}

/// Per subset of `set`, the skeleton (index) with the most clips (the first hash on a tie).
fn most_used_skeletons(set: &EvalSet) -> BTreeMap<String, usize> {
    let mut counts: BTreeMap<(String, usize), usize> = BTreeMap::new();
    for c in &set.clips {
        *counts.entry((c.subset.clone(), c.skeleton)).or_default() += 1;
    }
    let mut best: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    for ((subset, skeleton), count) in counts {
        let hash = |k: usize| &set.skeletons[k].skeleton;
        let b = best.entry(subset).or_insert((skeleton, count));
        if count > b.1 || (count == b.1 && hash(skeleton) < hash(b.0)) {
            *b = (skeleton, count);
        }
    }
    best.into_iter().map(|(k, (s, _))| (k, s)).collect()
}

fn distance(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| f64::from(x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn multimodality_is_the_mean_distance_between_the_samples_of_a_caption() {
        let v = |x: f32| Some(vec![x, 0.0]);
        // Clip 0: samples at 0, 3, 6 (pairs 3, 6, 3: mean 4); clip 1: 1 and 1 and 1 (0);
        // clip 2 lacks a sample and is left out.
        let rows: Rows = vec![
            vec![v(0.0), v(1.0), v(5.0)],
            vec![v(3.0), v(1.0), None],
            vec![v(6.0), v(1.0), v(5.0)],
        ];
        let (m, _) = multimodality(&[0, 1, 2], &rows).unwrap();
        assert!((m - 2.0).abs() < 1e-12, "{m}");
        assert_eq!(multimodality(&[0], &rows).unwrap().0, 4.0);
        assert_eq!(multimodality(&[0, 1], &rows[..1].to_vec()), None);
        assert_eq!(multimodality(&[2], &rows), None);
    }
}
