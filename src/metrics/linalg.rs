//! The little linear algebra the metrics need: means, covariances, and the eigen-
//! decomposition of a symmetric matrix (cyclic Jacobi: slow for large matrices but the
//! most accurate method for symmetric ones; embedding sizes here are a few hundred).

/// A dense row-major matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct Matrix {
    pub rows: usize,
    pub cols: usize,
    pub data: Vec<f64>,
}

impl Matrix {
    #[must_use]
    pub fn zeros(rows: usize, cols: usize) -> Matrix {
        Matrix {
            rows,
            cols,
            data: vec![0.0; rows * cols],
        }
    }

    /// A matrix of equally long rows.
    #[must_use]
    pub fn from_rows(rows: &[Vec<f32>]) -> Matrix {
        let cols = rows.first().map_or(0, Vec::len);
        Matrix {
            rows: rows.len(),
            cols,
            data: rows.iter().flatten().map(|&v| f64::from(v)).collect(),
        }
    }

    #[must_use]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.cols + j]
    }

    pub fn set(&mut self, i: usize, j: usize, v: f64) {
        self.data[i * self.cols + j] = v;
    }

    #[must_use]
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    #[must_use]
    pub fn mul(&self, other: &Matrix) -> Matrix {
        assert_eq!(self.cols, other.rows);
        let mut out = Matrix::zeros(self.rows, other.cols);
        for i in 0..self.rows {
            for k in 0..self.cols {
                let a = self.get(i, k);
                if a == 0.0 {
                    continue;
                }
                for j in 0..other.cols {
                    out.data[i * other.cols + j] += a * other.get(k, j);
                }
            }
        }
        out
    }

    #[must_use]
    pub fn trace(&self) -> f64 {
        (0..self.rows.min(self.cols)).map(|i| self.get(i, i)).sum()
    }
}

/// The column means of `x`.
#[must_use]
pub fn mean(x: &Matrix) -> Vec<f64> {
    let mut m = vec![0.0; x.cols];
    for i in 0..x.rows {
        for (a, v) in m.iter_mut().zip(x.row(i)) {
            *a += v;
        }
    }
    m.iter_mut().for_each(|a| *a /= x.rows as f64);
    m
}

/// The sample covariance of the rows of `x` (divided by n - 1, as NumPy's `np.cov`).
#[must_use]
pub fn covariance(x: &Matrix) -> Matrix {
    let m = mean(x);
    let d = x.cols;
    let mut c = Matrix::zeros(d, d);
    for i in 0..x.rows {
        let r: Vec<f64> = x.row(i).iter().zip(&m).map(|(v, m)| v - m).collect();
        for a in 0..d {
            for b in a..d {
                c.data[a * d + b] += r[a] * r[b];
            }
        }
    }
    let n = (x.rows as f64 - 1.0).max(1.0);
    for a in 0..d {
        for b in a..d {
            let v = c.get(a, b) / n;
            c.set(a, b, v);
            c.set(b, a, v);
        }
    }
    c
}

/// Eigenvalues and eigenvectors (the columns of the returned matrix) of a symmetric
/// matrix, by cyclic Jacobi rotations until the off-diagonal part is below 1e-15 of the
/// whole.
#[must_use]
pub fn symmetric_eigen(a: &Matrix) -> (Vec<f64>, Matrix) {
    let n = a.rows;
    let mut a = a.clone();
    let mut v = Matrix::zeros(n, n);
    for i in 0..n {
        v.set(i, i, 1.0);
    }
    let norm: f64 = a
        .data
        .iter()
        .map(|x| x * x)
        .sum::<f64>()
        .max(f64::MIN_POSITIVE);
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a.get(i, j).powi(2))
            .sum();
        if off <= 1e-30 * norm {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a.get(p, q);
                if apq == 0.0 {
                    continue;
                }
                // The rotation that zeroes a[p][q] (Golub & Van Loan, the symmetric Schur step).
                let theta = (a.get(q, q) - a.get(p, p)) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a.get(k, p), a.get(k, q));
                    a.set(k, p, c * akp - s * akq);
                    a.set(k, q, s * akp + c * akq);
                }
                for k in 0..n {
                    let (apk, aqk) = (a.get(p, k), a.get(q, k));
                    a.set(p, k, c * apk - s * aqk);
                    a.set(q, k, s * apk + c * aqk);
                }
                for k in 0..n {
                    let (vkp, vkq) = (v.get(k, p), v.get(k, q));
                    v.set(k, p, c * vkp - s * vkq);
                    v.set(k, q, s * vkp + c * vkq);
                }
            }
        }
    }
    ((0..n).map(|i| a.get(i, i)).collect(), v)
}

/// The square root of a symmetric positive semi-definite matrix (negative eigenvalues from
/// rounding are taken as zero).
#[must_use]
pub fn sqrt_psd(a: &Matrix) -> Matrix {
    let (values, v) = symmetric_eigen(a);
    let n = a.rows;
    let mut out = Matrix::zeros(n, n);
    for i in 0..n {
        for j in 0..n {
            let s: f64 = (0..n)
                .map(|k| v.get(i, k) * values[k].max(0.0).sqrt() * v.get(j, k))
                .sum();
            out.set(i, j, s);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigen_of_a_known_matrix() {
        // [[2, 1], [1, 2]] has eigenvalues 1 and 3.
        let a = Matrix {
            rows: 2,
            cols: 2,
            data: vec![2.0, 1.0, 1.0, 2.0],
        };
        let (mut values, _) = symmetric_eigen(&a);
        values.sort_by(f64::total_cmp);
        assert!((values[0] - 1.0).abs() < 1e-14 && (values[1] - 3.0).abs() < 1e-14);
        let r = sqrt_psd(&a);
        let back = r.mul(&r);
        for (x, y) in back.data.iter().zip(&a.data) {
            assert!((x - y).abs() < 1e-13);
        }
    }

    #[test]
    fn eigenvectors_diagonalize() {
        let n = 7;
        let mut a = Matrix::zeros(n, n);
        for i in 0..n {
            for j in 0..=i {
                let v = ((i * 31 + j * 17) % 11) as f64 - 5.0;
                a.set(i, j, v);
                a.set(j, i, v);
            }
        }
        let (values, v) = symmetric_eigen(&a);
        for (k, value) in values.iter().enumerate() {
            for i in 0..n {
                let av: f64 = (0..n).map(|j| a.get(i, j) * v.get(j, k)).sum();
                assert!((av - value * v.get(i, k)).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn covariance_matches_the_definition() {
        let x = Matrix::from_rows(&[vec![1.0, 2.0], vec![3.0, 6.0], vec![5.0, 7.0]]);
        assert_eq!(mean(&x), [3.0, 5.0]);
        let c = covariance(&x);
        // var(1,3,5) = 4; var(2,6,7) = 7; cov = ((-2)(-3) + 0 + 2*2) / 2 = 5.
        assert_eq!(c.data, [4.0, 5.0, 5.0, 7.0]);
    }
}
