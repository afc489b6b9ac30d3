//! Band storage and an LU factorization without pivoting.
//!
//! Row `i` stores columns `i - b ..= i + b` contiguously (width `2b + 1`), so a
//! matrix-vector product walks memory in order. The Newmark effective
//! stiffness `K + a0 M + a1 C` is dominated by the positive-definite `a0 M`
//! term at the solver's time steps, which makes elimination without pivoting
//! stable; the factorization still checks each pivot.

use super::Dense;

/// A square band matrix with equal lower and upper half-bandwidth `b`.
#[derive(Clone, Debug)]
pub struct BandMatrix {
    n: usize,
    b: usize,
    w: usize,
    data: Vec<f64>,
}

impl BandMatrix {
    /// Copies the band of `a` (entries outside it must be zero).
    pub fn from_dense(a: &Dense, b: usize) -> Self {
        let n = a.n();
        let w = 2 * b + 1;
        let mut data = vec![0.0; n * w];
        for i in 0..n {
            for j in i.saturating_sub(b)..(i + b + 1).min(n) {
                data[i * w + (j + b - i)] = a.get(i, j);
            }
        }
        Self { n, b, w, data }
    }

    /// Order.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Half-bandwidth.
    pub fn half_bandwidth(&self) -> usize {
        self.b
    }

    /// `sum s_i A_i` over band matrices of one shape.
    pub fn combine(terms: &[(f64, &BandMatrix)]) -> BandMatrix {
        let first = terms[0].1;
        let mut data = vec![0.0; first.data.len()];
        for &(s, m) in terms {
            assert_eq!(m.data.len(), data.len(), "band shapes differ");
            for (d, v) in data.iter_mut().zip(&m.data) {
                *d += s * v;
            }
        }
        BandMatrix {
            n: first.n,
            b: first.b,
            w: first.w,
            data,
        }
    }

    /// `y = self * x`.
    #[inline]
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        let (n, b, w) = (self.n, self.b, self.w);
        for i in 0..n {
            let j0 = i.saturating_sub(b);
            let j1 = (i + b + 1).min(n);
            let row = &self.data[i * w + (j0 + b - i)..i * w + (j1 + b - i)];
            let xs = &x[j0..j1];
            let mut s = 0.0;
            for (a, v) in row.iter().zip(xs) {
                s += a * v;
            }
            y[i] = s;
        }
    }

    /// `y = A x + B z` for two band matrices of the same shape, in one pass.
    #[inline]
    pub fn mul_vec2(a: &Self, x: &[f64], bm: &Self, z: &[f64], y: &mut [f64]) {
        debug_assert_eq!(a.b, bm.b);
        let (n, b, w) = (a.n, a.b, a.w);
        for i in 0..n {
            let j0 = i.saturating_sub(b);
            let j1 = (i + b + 1).min(n);
            let r0 = i * w + (j0 + b - i);
            let r1 = i * w + (j1 + b - i);
            let ra = &a.data[r0..r1];
            let rb = &bm.data[r0..r1];
            let xs = &x[j0..j1];
            let zs = &z[j0..j1];
            let mut s = 0.0;
            for k in 0..ra.len() {
                s += ra[k] * xs[k] + rb[k] * zs[k];
            }
            y[i] = s;
        }
    }
}

/// LU factors of a band matrix (unit lower `L`, upper `U`, same band).
#[derive(Clone, Debug)]
pub struct BandLu {
    n: usize,
    b: usize,
    w: usize,
    data: Vec<f64>,
}

impl BandLu {
    /// Factorizes `a` in place of a copy. Returns `None` when a pivot is zero
    /// or tiny relative to its row (the matrix needs pivoting or is singular).
    pub fn factor(a: &BandMatrix) -> Option<Self> {
        let (n, b, w) = (a.n, a.b, a.w);
        let mut d = a.data.clone();
        for k in 0..n {
            let piv = d[k * w + b];
            let row_max = d[k * w..(k + 1) * w]
                .iter()
                .fold(0.0f64, |m, v| m.max(v.abs()));
            if !(piv.abs() > 1e-13 * row_max) {
                return None;
            }
            let iend = (k + b + 1).min(n);
            let jend = (k + b + 1).min(n);
            for i in k + 1..iend {
                // entry (i, k) sits at column offset k + b - i in row i
                let ik = i * w + (k + b - i);
                let f = d[ik] / piv;
                d[ik] = f;
                if f != 0.0 {
                    for j in k + 1..jend {
                        let ij = i * w + (j + b - i);
                        let kj = k * w + (j + b - k);
                        d[ij] -= f * d[kj];
                    }
                }
            }
        }
        Some(Self { n, b, w, data: d })
    }

    /// Solves `A x = rhs` in place.
    #[inline]
    pub fn solve_in_place(&self, x: &mut [f64]) {
        let (n, b, w) = (self.n, self.b, self.w);
        // forward: L y = rhs (unit diagonal)
        for i in 0..n {
            let j0 = i.saturating_sub(b);
            let row = &self.data[i * w + (j0 + b - i)..i * w + b];
            let mut s = x[i];
            for (a, v) in row.iter().zip(&x[j0..i]) {
                s -= a * v;
            }
            x[i] = s;
        }
        // backward: U x = y
        for i in (0..n).rev() {
            let j1 = (i + b + 1).min(n);
            let row = &self.data[i * w + b + 1..i * w + (j1 + b - i)];
            let mut s = x[i];
            for (a, v) in row.iter().zip(&x[i + 1..j1]) {
                s -= a * v;
            }
            x[i] = s / self.data[i * w + b];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn test_matrix(n: usize, b: usize) -> Dense {
        let mut a = Dense::zeros(n);
        for i in 0..n {
            for j in i.saturating_sub(b)..(i + b + 1).min(n) {
                let v = ((i * 7 + j * 13) % 11) as f64 - 5.0;
                *a.at(i, j) = if i == j { 40.0 + v } else { v };
            }
        }
        a
    }

    #[test]
    fn band_solve_matches_dense() {
        let (n, b) = (23, 4);
        let a = test_matrix(n, b);
        let rhs: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        let x_dense = a.solve(&rhs).unwrap();
        let lu = BandLu::factor(&BandMatrix::from_dense(&a, b)).unwrap();
        let mut x = rhs.clone();
        lu.solve_in_place(&mut x);
        for i in 0..n {
            assert!((x[i] - x_dense[i]).abs() < 1e-13, "{i}");
        }
    }

    #[test]
    fn band_matvec_matches_dense() {
        let (n, b) = (17, 3);
        let a = test_matrix(n, b);
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.3).cos()).collect();
        let mut y1 = vec![0.0; n];
        let mut y2 = vec![0.0; n];
        a.mul_vec(&x, &mut y1);
        BandMatrix::from_dense(&a, b).mul_vec(&x, &mut y2);
        for i in 0..n {
            assert!((y1[i] - y2[i]).abs() < 1e-12);
        }
    }
}
