//! Row-major dense square matrix.

/// A dense square matrix stored row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Dense {
    n: usize,
    data: Vec<f64>,
}

impl Dense {
    /// An `n x n` zero matrix.
    pub fn zeros(n: usize) -> Self {
        Self {
            n,
            data: vec![0.0; n * n],
        }
    }

    /// Order of the matrix.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Entry (i, j).
    #[inline]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.n + j]
    }

    /// Mutable entry (i, j).
    #[inline]
    pub fn at(&mut self, i: usize, j: usize) -> &mut f64 {
        &mut self.data[i * self.n + j]
    }

    /// Adds `a` to entry (i, j).
    #[inline]
    pub fn add(&mut self, i: usize, j: usize, a: f64) {
        self.data[i * self.n + j] += a;
    }

    /// Row-major storage.
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    /// `self + s * other`.
    pub fn axpy(&mut self, s: f64, other: &Dense) {
        assert_eq!(self.n, other.n, "matrix orders differ");
        for (a, b) in self.data.iter_mut().zip(&other.data) {
            *a += s * b;
        }
    }

    /// Scaled copy `s * self`.
    pub fn scaled(&self, s: f64) -> Dense {
        Dense {
            n: self.n,
            data: self.data.iter().map(|a| a * s).collect(),
        }
    }

    /// `y = self * x`.
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        for (i, yi) in y.iter_mut().enumerate().take(self.n) {
            let row = &self.data[i * self.n..(i + 1) * self.n];
            *yi = row.iter().zip(x).map(|(a, b)| a * b).sum();
        }
    }

    /// Adds `k * g g^T` for a sparse vector `g` given as (index, value) pairs:
    /// the stiffness of a scalar spring whose elongation is `g . q`.
    pub fn add_rank_one(&mut self, k: f64, g: &[(usize, f64)]) {
        for &(i, gi) in g {
            for &(j, gj) in g {
                self.add(i, j, k * gi * gj);
            }
        }
    }

    /// Largest |i - j| over nonzero entries.
    pub fn half_bandwidth(&self) -> usize {
        let mut b = 0;
        for i in 0..self.n {
            for j in 0..self.n {
                if self.get(i, j) != 0.0 {
                    b = b.max(i.abs_diff(j));
                }
            }
        }
        b
    }

    /// Solves `self x = b` by Gaussian elimination with partial pivoting.
    /// Returns `None` for a singular matrix.
    pub fn solve(&self, b: &[f64]) -> Option<Vec<f64>> {
        let n = self.n;
        let mut a = self.data.clone();
        let mut x = b.to_vec();
        for k in 0..n {
            let p = (k..n).max_by(|&i, &j| a[i * n + k].abs().total_cmp(&a[j * n + k].abs()))?;
            if a[p * n + k] == 0.0 {
                return None;
            }
            if p != k {
                for j in 0..n {
                    a.swap(k * n + j, p * n + j);
                }
                x.swap(k, p);
            }
            let piv = a[k * n + k];
            for i in k + 1..n {
                let f = a[i * n + k] / piv;
                if f != 0.0 {
                    for j in k..n {
                        a[i * n + j] -= f * a[k * n + j];
                    }
                    x[i] -= f * x[k];
                }
            }
        }
        for k in (0..n).rev() {
            let s: f64 = (k + 1..n).map(|j| a[k * n + j] * x[j]).sum();
            x[k] = (x[k] - s) / a[k * n + k];
        }
        Some(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solve_matches_known_solution() {
        let mut a = Dense::zeros(3);
        let v = [[0.0, 2.0, 1.0], [1.0, -1.0, 0.5], [3.0, 0.0, 4.0]];
        for i in 0..3 {
            for j in 0..3 {
                *a.at(i, j) = v[i][j];
            }
        }
        let x_true = [1.0, -2.0, 0.5];
        let mut b = [0.0; 3];
        a.mul_vec(&x_true, &mut b);
        let x = a.solve(&b).unwrap();
        for i in 0..3 {
            assert!((x[i] - x_true[i]).abs() < 1e-14);
        }
    }
}
