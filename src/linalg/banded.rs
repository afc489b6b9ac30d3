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
    /// The band by diagonals: `diag[j n + i] = A[i, i - b + j]` (zero outside
    /// the matrix), for products that sweep whole diagonals.
    diag: Vec<f64>,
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
        Self::from_rows(n, b, data)
    }

    fn from_rows(n: usize, b: usize, data: Vec<f64>) -> Self {
        let w = 2 * b + 1;
        assert_eq!(data.len(), n * w, "band storage is n rows of 2 b + 1");
        let mut diag = Vec::with_capacity(n * w);
        for j in 0..w {
            diag.extend(data[j..].iter().step_by(w));
        }
        Self {
            n,
            b,
            w,
            data,
            diag,
        }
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
        let (s0, first) = terms[0];
        // 0.0 + s v, as accumulating into zeros would (a -0.0 product
        // becomes +0.0)
        let data = first.data.iter().map(|v| 0.0 + s0 * v).collect();
        Self::accumulated(first, data, &terms[1..])
    }

    /// `base + sum_k s_k m_k`, entry by entry in the order of the terms
    /// (the same operations as `Dense::axpy` on the full matrices, so the
    /// band of the dense sum, bit for bit).
    pub fn plus_scaled(base: &BandMatrix, terms: &[(f64, &BandMatrix)]) -> BandMatrix {
        Self::accumulated(base, base.data.clone(), terms)
    }

    /// The band of `shape`'s shape with rows `data + sum_k s_k m_k`.
    fn accumulated(shape: &BandMatrix, mut data: Vec<f64>, terms: &[(f64, &BandMatrix)]) -> Self {
        for &(s, m) in terms {
            assert_eq!(m.data.len(), data.len(), "band shapes differ");
            for (d, v) in data.iter_mut().zip(&m.data) {
                *d += s * v;
            }
        }
        BandMatrix::from_rows(shape.n, shape.b, data)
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

    /// `y = A x + B z` with `x` and `z` padded: `n + 2b` long, the vector at
    /// offset `b` and zeros around it, so every row is a full-width dot
    /// product without bounds arithmetic. `y` is not padded.
    #[inline]
    pub fn mul_vec2_padded(a: &Self, xp: &[f64], bm: &Self, zp: &[f64], y: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if simd::avx2() {
            // SAFETY: the CPU supports AVX2 (checked at run time).
            unsafe { simd::mul_vec2_padded_avx2(a, xp, bm, zp, y) };
            return;
        }
        Self::mul_vec2_padded_impl(a, xp, bm, zp, y)
    }

    /// Diagonal sweeps: `y[i] += A_j[i] x[i + j] + B_j[i] z[i + j]` for each
    /// diagonal j in turn; every inner loop is a plain vectorizable stream
    /// (no horizontal sums), and the summation order is fixed.
    #[inline(always)]
    fn mul_vec2_padded_impl(a: &Self, xp: &[f64], bm: &Self, zp: &[f64], y: &mut [f64]) {
        debug_assert_eq!(a.b, bm.b);
        let (n, w) = (a.n, a.w);
        debug_assert!(xp.len() >= n + 2 * a.b && zp.len() >= n + 2 * a.b);
        let y = &mut y[..n];
        y.fill(0.0);
        for j in 0..w {
            let ad = &a.diag[j * n..(j + 1) * n];
            let bd = &bm.diag[j * n..(j + 1) * n];
            let xs = &xp[j..j + n];
            let zs = &zp[j..j + n];
            for i in 0..n {
                y[i] += ad[i] * xs[i] + bd[i] * zs[i];
            }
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
///
/// Besides the row layout, the factors are kept column by column
/// (`lcol[k b + j] = L[k + 1 + j, k]`, `ucol[i b + j] = U[i - b + j, i]`) with
/// reciprocal pivots, so that the padded solve runs as column sweeps whose
/// inner loops are independent multiply-adds.
#[derive(Clone, Debug)]
pub struct BandLu {
    n: usize,
    b: usize,
    w: usize,
    data: Vec<f64>,
    lcol: Vec<f64>,
    ucol: Vec<f64>,
    dinv: Vec<f64>,
}

impl BandLu {
    /// Factorizes `a` in place of a copy. Returns `None` when a pivot is zero
    /// or tiny relative to its row (the matrix needs pivoting or is singular).
    pub fn factor(a: &BandMatrix) -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        if simd::avx2() {
            // SAFETY: the CPU supports AVX2 (checked at run time).
            return unsafe { simd::factor_avx2(a) };
        }
        Self::factor_impl(a)
    }

    /// [`Self::factor`]; its row updates (a product, then a difference,
    /// element by element) give the same bits in any vector width.
    #[inline(always)]
    fn factor_impl(a: &BandMatrix) -> Option<Self> {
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
                    // row i, columns k+1..jend -= f * row k, same columns
                    let len = jend - (k + 1);
                    let (head, tail) = d.split_at_mut(i * w);
                    let src = &head[k * w + b + 1..k * w + b + 1 + len];
                    let dst = &mut tail[k + 1 + b - i..k + 1 + b - i + len];
                    for (x, y) in dst.iter_mut().zip(src) {
                        *x -= f * y;
                    }
                }
            }
        }
        let mut lcol = vec![0.0; n * b];
        let mut ucol = vec![0.0; n * b];
        let mut dinv = vec![0.0; n];
        for k in 0..n {
            dinv[k] = 1.0 / d[k * w + b];
            for j in 0..b {
                let i = k + 1 + j;
                if i < n {
                    lcol[k * b + j] = d[i * w + (k + b - i)];
                }
                if k + j >= b {
                    let r = k + j - b; // row of U in column k
                    ucol[k * b + j] = d[r * w + (k + b - r)];
                }
            }
        }
        Some(Self {
            n,
            b,
            w,
            data: d,
            lcol,
            ucol,
            dinv,
        })
    }

    /// Solves `A x = rhs` in place on a padded vector (`n + 2b` long, the
    /// right-hand side at offset `b`, zeros around it that stay zero).
    #[inline]
    pub fn solve_padded(&self, xp: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if simd::avx2() {
            // SAFETY: the CPU supports AVX2 (checked at run time).
            unsafe { simd::solve_padded_avx2(self, xp) };
            return;
        }
        self.solve_padded_impl(xp)
    }

    #[inline(always)]
    fn solve_padded_impl(&self, xp: &mut [f64]) {
        let (n, b) = (self.n, self.b);
        debug_assert!(xp.len() >= n + 2 * b);
        // forward, column sweep: x[k+1..k+b] -= L[.., k] x[k]
        for k in 0..n {
            let xk = xp[b + k];
            let col = &self.lcol[k * b..(k + 1) * b];
            for (x, l) in xp[b + k + 1..b + k + 1 + b].iter_mut().zip(col) {
                *x -= l * xk;
            }
        }
        // backward, column sweep: x[i] /= U[i, i]; x[i-b..i] -= U[.., i] x[i]
        for i in (0..n).rev() {
            let xi = xp[b + i] * self.dinv[i];
            xp[b + i] = xi;
            let col = &self.ucol[i * b..(i + 1) * b];
            for (x, u) in xp[i..i + b].iter_mut().zip(col) {
                *x -= u * xi;
            }
        }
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

/// AVX2 builds of the two hot kernels. They run the same operations in the
/// same order as the baseline (no FMA contraction: Rust never fuses a
/// multiply and an add on its own), so results are bit-identical with and
/// without AVX2 and files stay reproducible across machines.
/// `ROTORDAQ_NO_SIMD=1` forces the baseline.
/// Whether the AVX2 builds of the hot kernels run (x86-64 with AVX2 and no
/// `ROTORDAQ_NO_SIMD`).
pub fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        simd::avx2()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(target_arch = "x86_64")]
mod simd {
    use super::{BandLu, BandMatrix};
    use std::sync::OnceLock;

    pub fn avx2() -> bool {
        static ON: OnceLock<bool> = OnceLock::new();
        *ON.get_or_init(|| {
            std::env::var_os("ROTORDAQ_NO_SIMD").is_none() && is_x86_feature_detected!("avx2")
        })
    }

    #[target_feature(enable = "avx2")]
    pub unsafe fn factor_avx2(a: &BandMatrix) -> Option<BandLu> {
        BandLu::factor_impl(a)
    }

    #[target_feature(enable = "avx2")]
    pub unsafe fn mul_vec2_padded_avx2(
        a: &BandMatrix,
        xp: &[f64],
        bm: &BandMatrix,
        zp: &[f64],
        y: &mut [f64],
    ) {
        BandMatrix::mul_vec2_padded_impl(a, xp, bm, zp, y)
    }

    #[target_feature(enable = "avx2")]
    pub unsafe fn solve_padded_avx2(lu: &BandLu, xp: &mut [f64]) {
        lu.solve_padded_impl(xp)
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

    /// The gyroscopic update of a speed ramp: the band of the dense sum
    /// `C0 + w1 G1 + w2 G2` equals the sum of the bands, bit for bit
    /// (negative speeds and signed zeros included), and `combine` starts
    /// from `0.0 + s v` as an accumulation into zeros does.
    #[test]
    fn band_sums_equal_the_band_of_the_dense_sum() {
        let (n, b) = (17, 3);
        let c0 = test_matrix(n, b);
        let mut g1 = test_matrix(n, b);
        let g2 = c0.scaled(-1e-3);
        *g1.at(2, 3) = -0.0;
        for (w1, w2) in [(314.159, -27.5), (-1.0e-3, 0.0), (0.0, 1.0)] {
            let mut dense = c0.clone();
            dense.axpy(w1, &g1);
            dense.axpy(w2, &g2);
            let want = BandMatrix::from_dense(&dense, b);
            let (bc, b1, b2) = (
                BandMatrix::from_dense(&c0, b),
                BandMatrix::from_dense(&g1, b),
                BandMatrix::from_dense(&g2, b),
            );
            let got = BandMatrix::plus_scaled(&bc, &[(w1, &b1), (w2, &b2)]);
            let bits = |m: &BandMatrix| {
                m.data
                    .iter()
                    .chain(&m.diag)
                    .map(|v| v.to_bits())
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(&got), bits(&want), "w = ({w1}, {w2})");
            let mut zeros = vec![0.0; b1.data.len()];
            for (z, v) in zeros.iter_mut().zip(&b1.data) {
                *z += w2 * v;
            }
            let comb = BandMatrix::combine(&[(w2, &b1)]);
            assert_eq!(
                bits(&comb),
                bits(&BandMatrix::from_rows(n, b, zeros)),
                "combine, s = {w2}"
            );
        }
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
    fn padded_kernels_match_plain_ones() {
        let (n, b) = (19, 5);
        let a = test_matrix(n, b);
        let bm = BandMatrix::from_dense(&a, b);
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin()).collect();
        let mut xp = vec![0.0; n + 2 * b];
        xp[b..b + n].copy_from_slice(&x);
        let mut y1 = vec![0.0; n];
        let mut y2 = vec![0.0; n];
        BandMatrix::mul_vec2(&bm, &x, &bm, &x, &mut y1);
        BandMatrix::mul_vec2_padded(&bm, &xp, &bm, &xp, &mut y2);
        for i in 0..n {
            assert!((y1[i] - y2[i]).abs() < 1e-12);
        }
        let lu = BandLu::factor(&bm).unwrap();
        let mut x1 = x.clone();
        lu.solve_in_place(&mut x1);
        lu.solve_padded(&mut xp);
        for i in 0..n {
            assert!((x1[i] - xp[b + i]).abs() < 1e-13);
        }
        assert!(xp[..b].iter().chain(&xp[b + n..]).all(|&v| v == 0.0));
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
