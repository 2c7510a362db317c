//! Metrics over evaluator embeddings (DESIGN.md "Metrics"): FID, R-Precision@1/2/3 and
//! the matching score in shuffled batches of 32, diversity over random pairs, and the 95%
//! interval of repeated runs.

use super::linalg::{Matrix, covariance, mean, sqrt_psd};

/// A small deterministic generator (SplitMix64) for the shuffles and pairs.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    #[must_use]
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n`.
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    /// A Fisher-Yates shuffle.
    pub fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            v.swap(i, self.below(i + 1));
        }
    }
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Fréchet distance between Gaussians fitted to two sets of embeddings (rows):
/// `|mu_r - mu_g|^2 + Tr(S_r + S_g - 2 (S_r S_g)^1/2)`, where
/// `Tr (S_r S_g)^1/2 = Tr (S_r^1/2 S_g S_r^1/2)^1/2`, both square roots by a symmetric
/// eigendecomposition (clamped at 0 against rounding).
#[must_use]
pub fn fid(real: &Matrix, generated: &Matrix) -> f64 {
    let (mr, mg) = (mean(real), mean(generated));
    let (sr, sg) = (covariance(real), covariance(generated));
    let root = sqrt_psd(&sr);
    let cross = sqrt_psd(&root.mul(&sg).mul(&root)).trace();
    let d2: f64 = mr.iter().zip(&mg).map(|(a, b)| (a - b).powi(2)).sum();
    // Non-negative in exact arithmetic; rounding can leave -1e-16 for equal sets.
    (d2 + sr.trace() + sg.trace() - 2.0 * cross).max(0.0)
}

/// R-Precision and matching score of one shuffled pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Retrieval {
    /// Top-1, 2, 3 accuracy of each text finding its own motion among the batch's.
    pub r_precision: [f64; 3],
    /// Mean distance between each text and its motion.
    pub matching_score: f64,
}

/// R-Precision@1/2/3 and the matching score: row i of `text` belongs to row i of `motion`;
/// the pairs are shuffled and cut into batches of `batch` (a last partial batch is
/// dropped, as the text-to-motion protocol does); in each batch every text ranks the
/// batch's motions by Euclidean distance. `None` when there are fewer than `batch` pairs.
#[must_use]
pub fn retrieval(text: &Matrix, motion: &Matrix, batch: usize, rng: &mut Rng) -> Option<Retrieval> {
    assert_eq!(text.rows, motion.rows);
    let mut order: Vec<usize> = (0..text.rows).collect();
    rng.shuffle(&mut order);
    retrieval_in_order(text, motion, batch, &order)
}

/// [`retrieval`] over the pairs in the given order (no shuffle).
#[must_use]
pub fn retrieval_in_order(
    text: &Matrix,
    motion: &Matrix,
    batch: usize,
    order: &[usize],
) -> Option<Retrieval> {
    let n = order.len() / batch * batch;
    if n == 0 {
        return None;
    }
    let mut hits = [0usize; 3];
    let mut matching = 0.0;
    for chunk in order[..n].chunks_exact(batch) {
        for &i in chunk {
            let own = distance(text.row(i), motion.row(i));
            matching += own;
            let closer = chunk
                .iter()
                .filter(|&&k| k != i && distance(text.row(i), motion.row(k)) < own)
                .count();
            for (k, h) in hits.iter_mut().enumerate() {
                if closer <= k {
                    *h += 1;
                }
            }
        }
    }
    Some(Retrieval {
        r_precision: hits.map(|h| h as f64 / n as f64),
        matching_score: matching / n as f64,
    })
}

/// Mean distance between `pairs` random pairs of rows (with replacement; a row is never
/// paired with itself). `None` with fewer than two rows.
#[must_use]
pub fn diversity(x: &Matrix, pairs: usize, rng: &mut Rng) -> Option<f64> {
    if x.rows < 2 || pairs == 0 {
        return None;
    }
    let mut total = 0.0;
    for _ in 0..pairs {
        let a = rng.below(x.rows);
        let b = (a + 1 + rng.below(x.rows - 1)) % x.rows;
        total += distance(x.row(a), x.row(b));
    }
    Some(total / pairs as f64)
}

/// The mean of repeated measurements and the half-width of its 95% interval,
/// `1.96 * std / sqrt(n)` (std with n - 1; 0 for one run).
#[must_use]
pub fn mean_ci95(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let m = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (m, 0.0);
    }
    let var = values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, 1.96 * var.sqrt() / n.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn matrix(rows: &[&[f64]]) -> Matrix {
        Matrix {
            rows: rows.len(),
            cols: rows[0].len(),
            data: rows.iter().flat_map(|r| r.iter().copied()).collect(),
        }
    }

    #[test]
    fn fid_of_shifted_sets_is_the_squared_shift() {
        let a = matrix(&[&[0.0, 0.0], &[1.0, 0.0], &[0.0, 1.0], &[1.0, 1.0]]);
        let mut b = a.clone();
        b.data.iter_mut().for_each(|v| *v += 2.0);
        assert!(fid(&a, &a).abs() < 1e-12);
        assert!((fid(&a, &b) - 8.0).abs() < 1e-12);
        // Scaling by 2: covariances S = I/3 and 4S, Tr(S + 4S - 2 * 2S) = Tr S = 2/3; the
        // means (0.5, 0.5) and (1, 1) add 0.5.
        let mut c = a.clone();
        c.data.iter_mut().for_each(|v| *v *= 2.0);
        assert!((fid(&a, &c) - (2.0 / 3.0 + 0.5)).abs() < 1e-12);
    }

    #[test]
    fn perfect_and_hopeless_retrieval() {
        let text = matrix(&[&[0.0], &[10.0], &[20.0], &[30.0]]);
        let r = retrieval(&text, &text, 4, &mut Rng::new(1)).unwrap();
        assert_eq!(r.r_precision, [1.0, 1.0, 1.0]);
        assert_eq!(r.matching_score, 0.0);
        // Motions shifted by one: texts 0, 10, 20 are 10 from their own motion with one
        // motion closer (ties do not count); text 30 is 30 from its own with 3 closer.
        let motion = matrix(&[&[10.0], &[20.0], &[30.0], &[0.0]]);
        let r = retrieval(&text, &motion, 4, &mut Rng::new(1)).unwrap();
        assert_eq!(r.matching_score, 15.0);
        assert_eq!(r.r_precision, [0.0, 0.75, 0.75]);
        assert!(retrieval(&text, &motion, 5, &mut Rng::new(1)).is_none());
    }

    #[test]
    fn diversity_and_intervals() {
        let x = matrix(&[&[0.0], &[3.0]]);
        assert_eq!(diversity(&x, 10, &mut Rng::new(0)), Some(3.0));
        assert_eq!(mean_ci95(&[1.0, 1.0, 1.0]), (1.0, 0.0));
        let (m, h) = mean_ci95(&[1.0, 3.0]);
        assert_eq!(m, 2.0);
        assert!((h - 1.96 * 2f64.sqrt() / 2f64.sqrt()).abs() < 1e-12);
    }
}
