//! `uvu generate` and `uvu inbetween` (issue 20): codes sampled by a masked generator over
//! a tokenizer's codes (train/necro/generator.py), then decoded on any skeleton.
//!
//! The first RVQ layer by iterative parallel decoding (MaskGIT / MoMask): every free step
//! starts masked; each iteration samples every masked step, keeps the most confident and
//! masks the rest again, as many as the cosine schedule `cos(pi/2 * i/K)` leaves after
//! iteration i of K (none after the last). The layers 2..R are then drawn one by one from
//! the residual transformer. Classifier-free guidance mixes the two runs of a model,
//! `uncond + g (cond - uncond)`: g = 0 is the unconditional model, 1 the conditional one.

pub mod eval;

use std::f64::consts::FRAC_PI_2;

use crate::features::Theta;
use crate::metrics::embedding::Rng;
use crate::model::generator::{CodeModel, Generator};
use crate::model::tokenizer::Codes;
use crate::model::{ModelError, ModelInfo, Tokenizer};
use crate::tokenize::{CodesFile, Prepared, TokenizeError, decode, keep_parts, tokenize};

/// How codes are drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sampling {
    /// Iterations of the first layer's decoding (at least 1).
    pub iterations: usize,
    /// Classifier-free guidance g.
    pub guidance: f32,
    /// Softmax temperature; 0 takes the most likely code.
    pub temperature: f32,
    /// Draw among the k most likely codes only (0: all).
    pub top_k: usize,
    pub seed: u64,
}

impl Default for Sampling {
    fn default() -> Sampling {
        Sampling {
            iterations: 10,
            // The best FID and R-Precision of 1, 2, 4 and 8 on the dev test split
            // (models/generator/card.md).
            guidance: 2.0,
            temperature: 1.0,
            top_k: 0,
            seed: 0,
        }
    }
}

/// `uncond + g (cond - uncond)`, each model run only where its weight is not 0.
fn guided<M: CodeModel>(
    model: &mut M,
    g: f32,
    mut run: impl FnMut(&mut M, bool) -> Result<Vec<f32>, ModelError>,
) -> Result<Vec<f32>, ModelError> {
    if g == 0.0 {
        return run(model, false);
    }
    let cond = run(model, true)?;
    if g == 1.0 {
        return Ok(cond);
    }
    let uncond = run(model, false)?;
    Ok(uncond
        .iter()
        .zip(&cond)
        .map(|(u, c)| u + g * (c - u))
        .collect())
}

/// A code drawn from `softmax(logits / temperature)` over the top k, and its probability
/// (the confidence); temperature 0 takes the most likely (the lowest code on a tie).
fn draw(logits: &[f32], s: &Sampling, rng: &mut Rng) -> (i64, f32) {
    let mut order: Vec<usize> = (0..logits.len()).collect();
    order.sort_by(|&a, &b| logits[b].total_cmp(&logits[a]).then(a.cmp(&b)));
    if s.top_k > 0 {
        order.truncate(s.top_k);
    }
    let top = logits[order[0]];
    let t = if s.temperature > 0.0 {
        s.temperature
    } else {
        1.0
    };
    let weights: Vec<f64> = order
        .iter()
        .map(|&c| f64::from((logits[c] - top) / t).exp())
        .collect();
    let total: f64 = weights.iter().sum();
    let pick = if s.temperature > 0.0 {
        let u = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * total;
        let mut acc = 0.0;
        weights
            .iter()
            .position(|w| {
                acc += w;
                u < acc
            })
            .unwrap_or(order.len() - 1)
    } else {
        0
    };
    (order[pick] as i64, (weights[pick] / total) as f32)
}

/// Codes of `fixed.len()` steps: a step with `Some(row)` keeps its R given codes (the
/// ends of `uvu inbetween`), the others are generated.
pub fn sample(
    model: &mut impl CodeModel,
    fixed: &[Option<Vec<i64>>],
    s: &Sampling,
) -> Result<Codes, ModelError> {
    let (k, depth, steps) = (model.codebook(), model.depth(), fixed.len());
    let mask = k as i64;
    let mut rng = Rng::new(s.seed);
    let mut tokens: Vec<i64> = fixed
        .iter()
        .map(|f| f.as_ref().map_or(mask, |row| row[0]))
        .collect();
    let free: Vec<usize> = (0..steps).filter(|&t| fixed[t].is_none()).collect();
    let iterations = s.iterations.max(1);
    for i in 0..iterations {
        let masked: Vec<usize> = free
            .iter()
            .copied()
            .filter(|&t| tokens[t] == mask)
            .collect();
        if masked.is_empty() {
            break;
        }
        let logits = guided(model, s.guidance, |m, c| m.masked(&tokens, c))?;
        let mut drawn: Vec<(usize, i64, f32)> = masked
            .iter()
            .map(|&t| {
                let (code, p) = draw(&logits[t * k..(t + 1) * k], s, &mut rng);
                (t, code, p)
            })
            .collect();
        // Left masked after this iteration: the schedule's share, and at least one fewer
        // than now, so that every iteration commits a step.
        let left = if i + 1 == iterations {
            0
        } else {
            let share = (FRAC_PI_2 * (i + 1) as f64 / iterations as f64).cos();
            ((free.len() as f64 * share).floor() as usize).min(masked.len() - 1)
        };
        drawn.sort_by(|a, b| a.2.total_cmp(&b.2).then(a.0.cmp(&b.0)));
        for &(t, code, _) in &drawn[left..] {
            tokens[t] = code;
        }
    }
    let mut codes = vec![0i64; steps * depth];
    for t in 0..steps {
        match &fixed[t] {
            Some(row) => codes[t * depth..(t + 1) * depth].copy_from_slice(row),
            None => codes[t * depth] = tokens[t],
        }
    }
    for layer in 1..depth {
        let logits = guided(model, s.guidance, |m, c| m.residual(&codes, layer, c))?;
        for &t in &free {
            codes[t * depth + layer] = draw(&logits[t * k..(t + 1) * k], s, &mut rng).0;
        }
    }
    Ok(Codes {
        steps,
        depth,
        values: codes,
    })
}

/// The code steps of a motion: `seconds` at `fps` (rounded, at least one step), or one
/// of the generator's training lengths drawn by `seed`; never more than it was trained on.
pub fn steps_for(
    info: &ModelInfo,
    seconds: Option<f64>,
    fps: f64,
    r: usize,
    seed: u64,
) -> Result<usize, String> {
    let max = info.max_steps.unwrap_or(usize::MAX);
    let steps = match seconds {
        Some(s) => ((s * fps / r as f64).round() as usize).max(1),
        None => match info.lengths.as_deref() {
            Some(l) if !l.is_empty() => l[Rng::new(seed).below(l.len())],
            _ => {
                return Err(format!(
                    "{}: model.json lists no lengths: give --seconds",
                    info.name
                ));
            }
        },
    };
    if steps > max {
        return Err(format!(
            "{} steps of {r} frames ({:.1} s at {fps} fps) is longer than the generator's {max}",
            steps,
            (steps * r) as f64 / fps
        ));
    }
    Ok(steps)
}

/// A motion of `steps` code steps generated for the generator's caption and decoded by its
/// tokenizer on `target`'s skeleton, starting where the target's root stands.
pub fn generate(
    generator: &mut Generator,
    tokenizer: &mut Tokenizer,
    target: &Prepared,
    steps: usize,
    s: &Sampling,
) -> Result<Theta, TokenizeError> {
    let codes = sample(generator, &vec![None; steps], s)?;
    decode_codes(tokenizer, &codes, steps * tokenizer.downsample(), target)
}

/// `start` then `frames` generated frames then `end`, on `target`'s skeleton: the ends'
/// codes (each on its own skeleton) fixed, the middle's steps masked and generated around
/// them. The frames are `start`'s + `frames` + `end`'s (the padding of each dropped).
pub fn inbetween(
    generator: &mut Generator,
    tokenizer: &mut Tokenizer,
    [start, end]: [&Prepared; 2],
    frames: usize,
    target: &Prepared,
    s: &Sampling,
) -> Result<Theta, TokenizeError> {
    let r = tokenizer.downsample();
    let (a, b) = (tokenize(tokenizer, start)?, tokenize(tokenizer, end)?);
    let middle = frames.div_ceil(r).max(1);
    let rows = a.codes.iter().map(|c| Some(c.clone()));
    let fixed: Vec<Option<Vec<i64>>> = rows
        .chain(std::iter::repeat_n(None, middle))
        .chain(b.codes.iter().map(|c| Some(c.clone())))
        .collect();
    if let Some(max) = generator.info.max_steps
        && fixed.len() > max
    {
        return Err(TokenizeError::Invalid(format!(
            "{} + {middle} + {} steps is longer than the generator's {max}",
            a.codes.len(),
            b.codes.len()
        )));
    }
    let codes = sample(generator, &fixed, s)?;
    let mut all = decode_codes(tokenizer, &codes, codes.steps * r, target)?;
    // The middle's decoded steps are all generated motion: dropping their surplus frames
    // would cut it short before the end's first frame, so they are resampled to `frames`.
    let at = a.codes.len() * r;
    retime(&mut all, at..at + middle * r, frames);
    let parts = [
        (a.frames, a.codes.len() * r),
        (frames, frames),
        (b.frames, b.codes.len() * r),
    ];
    Ok(keep_parts(&all, &parts))
}

/// Frames `range` of `theta` replaced by `frames` frames over the same span (linear in time;
/// the root's displacements scaled so its path is kept).
fn retime(theta: &mut Theta, range: std::ops::Range<usize>, frames: usize) {
    let row = theta.joints * crate::features::FEATURES_PER_JOINT;
    let from = range.len();
    let source = &theta.values[range.start * row..range.end * row];
    let step = if frames > 1 {
        (from - 1) as f64 / (frames - 1) as f64
    } else {
        0.0
    };
    let mut out = Vec::with_capacity(frames * row);
    for i in 0..frames {
        let x = i as f64 * step;
        let lo = (x.floor() as usize).min(from - 1);
        let (hi, w) = ((lo + 1).min(from - 1), (x - lo as f64) as f32);
        let at = out.len();
        out.extend((0..row).map(|c| source[lo * row + c] * (1.0 - w) + source[hi * row + c] * w));
        for d in &mut out[at..at + 3] {
            *d *= from as f32 / frames as f32;
        }
    }
    theta.values.splice(range.start * row..range.end * row, out);
    theta.frames = theta.frames - from + frames;
}

/// `codes` decoded by the tokenizer on `target`, `frames` kept, from the target's root.
fn decode_codes(
    tokenizer: &mut Tokenizer,
    codes: &Codes,
    frames: usize,
    target: &Prepared,
) -> Result<Theta, TokenizeError> {
    let file = CodesFile {
        model: tokenizer.info.name.clone(),
        fps: target.clip.fps(),
        frames,
        downsample: tokenizer.downsample(),
        start_position: target.theta.start_position.to_array(),
        codes: codes.rows(),
    };
    decode(tokenizer, &file, target)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn retime_keeps_the_ends_and_the_root_path() {
        let row = 2 * crate::features::FEATURES_PER_JOINT;
        let mut theta = Theta {
            frames: 10,
            joints: 2,
            values: (0..10 * row)
                .map(|i| (i / row) as f32 + 0.01 * (i % row) as f32)
                .collect(),
            start_position: glam::DVec3::ZERO,
        };
        let before = theta.clone();
        retime(&mut theta, 2..10, 6);
        assert_eq!(theta.frames, 8);
        assert_eq!(theta.values.len(), 8 * row);
        assert_eq!(theta.values[..2 * row], before.values[..2 * row]);
        // The span's first and last frames stay (the root's displacement scaled by 8 / 6).
        let (first, last) = (&theta.values[2 * row..3 * row], &theta.values[7 * row..]);
        assert_eq!(first[3..], before.values[2 * row + 3..3 * row]);
        assert_eq!(last[3..], before.values[9 * row + 3..]);
        let path = |t: &Theta, frames: std::ops::Range<usize>| -> f32 {
            frames.map(|f| t.values[f * row]).sum()
        };
        assert!((path(&theta, 2..8) - path(&before, 2..10)).abs() < 1e-3);
    }

    /// Logits that favour code `t % K` with the caption and `K - 1 - t % K` without, and
    /// count the runs of each.
    struct Stand {
        k: usize,
        depth: usize,
        runs: [usize; 2],
    }

    impl Stand {
        fn logits(&mut self, steps: usize, conditioned: bool) -> Vec<f32> {
            self.runs[usize::from(conditioned)] += 1;
            let mut out = vec![0.0; steps * self.k];
            for t in 0..steps {
                let best = if conditioned {
                    t % self.k
                } else {
                    self.k - 1 - t % self.k
                };
                out[t * self.k + best] = 5.0;
            }
            out
        }
    }

    impl CodeModel for Stand {
        fn codebook(&self) -> usize {
            self.k
        }
        fn depth(&self) -> usize {
            self.depth
        }
        fn masked(&mut self, tokens: &[i64], c: bool) -> Result<Vec<f32>, ModelError> {
            Ok(self.logits(tokens.len(), c))
        }
        fn residual(&mut self, codes: &[i64], _: usize, c: bool) -> Result<Vec<f32>, ModelError> {
            Ok(self.logits(codes.len() / self.depth, c))
        }
    }

    fn stand() -> Stand {
        Stand {
            k: 7,
            depth: 3,
            runs: [0, 0],
        }
    }

    #[test]
    fn no_step_stays_masked_after_the_last_iteration() {
        for iterations in [1, 2, 5, 40] {
            for steps in [1, 3, 17] {
                let s = Sampling {
                    iterations,
                    seed: steps as u64,
                    ..Sampling::default()
                };
                let codes = sample(&mut stand(), &vec![None; steps], &s).unwrap();
                assert_eq!((codes.steps, codes.depth), (steps, 3));
                assert!(
                    codes.values.iter().all(|&c| (0..7).contains(&c)),
                    "{codes:?}"
                );
            }
        }
    }

    #[test]
    fn fixed_steps_keep_their_codes() {
        let mut fixed = vec![None; 9];
        fixed[0] = Some(vec![6, 5, 4]);
        fixed[1] = Some(vec![0, 1, 2]);
        fixed[8] = Some(vec![3, 3, 3]);
        let codes = sample(&mut stand(), &fixed, &Sampling::default()).unwrap();
        let rows = codes.rows();
        assert_eq!(rows[0], vec![6, 5, 4]);
        assert_eq!(rows[1], vec![0, 1, 2]);
        assert_eq!(rows[8], vec![3, 3, 3]);
    }

    #[test]
    fn guidance_0_is_the_unconditional_model_and_1_the_conditional() {
        let greedy = |guidance| Sampling {
            guidance,
            temperature: 0.0,
            ..Sampling::default()
        };
        let mut m = stand();
        let codes = sample(&mut m, &vec![None; 10], &greedy(0.0)).unwrap();
        assert_eq!(m.runs[1], 0, "the caption's run is never made");
        for (t, row) in codes.rows().iter().enumerate() {
            assert!(row.iter().all(|&c| c == (6 - t % 7) as i64), "{t}: {row:?}");
        }
        let mut m = stand();
        let codes = sample(&mut m, &vec![None; 10], &greedy(1.0)).unwrap();
        assert_eq!(m.runs[0], 0);
        for (t, row) in codes.rows().iter().enumerate() {
            assert!(row.iter().all(|&c| c == (t % 7) as i64), "{t}: {row:?}");
        }
        // Beyond 1 the caption's side wins by more; both runs are made.
        let mut m = stand();
        let codes = sample(&mut m, &vec![None; 4], &greedy(3.0)).unwrap();
        assert!(m.runs[0] > 0 && m.runs[1] > 0);
        assert_eq!(codes.rows()[2], vec![2, 2, 2]);
    }

    #[test]
    fn the_same_seed_gives_the_same_codes() {
        let s = |seed| Sampling {
            seed,
            temperature: 2.0,
            ..Sampling::default()
        };
        let a = sample(&mut stand(), &vec![None; 30], &s(1)).unwrap();
        assert_eq!(a, sample(&mut stand(), &vec![None; 30], &s(1)).unwrap());
        assert_ne!(a, sample(&mut stand(), &vec![None; 30], &s(2)).unwrap());
    }

    #[test]
    fn top_k_1_is_the_most_likely_code() {
        let mut rng = Rng::new(3);
        let s = Sampling {
            top_k: 1,
            temperature: 5.0,
            ..Sampling::default()
        };
        for _ in 0..20 {
            assert_eq!(draw(&[0.1, 2.0, 1.9, -1.0], &s, &mut rng), (1, 1.0));
        }
    }
}
