//! Band storage and an LU factorization without pivoting.
//!
//! Row `i` stores columns `i - b ..= i + b` contiguously (width `2b + 1`), so a
//! matrix-vector product walks memory in order. The Newmark effective
//! stiffness `K + a0 M + a1 C` is dominated by the positive-definite `a0 M`
//! term at the solver's time steps, which makes elimination without pivoting
//! stable; the factorization still checks each pivot.

use super::Dense;

/// Which storage of a band matrix [`accumulate`] sums: its rows or its
/// diagonals.
type Part = fn(&BandMatrix) -> &[f64];

/// `d = base + sum_k s_k part(m_k)` (no base: `0.0 + s_0 part(m_0) + ...`)
/// entry by entry, the terms added in order (so the same bits as copying
/// `base` and adding one term at a time), in one pass (the AVX2 build of the
/// same loop when the CPU has it).
fn accumulate(d: &mut [f64], base: Option<&[f64]>, terms: &[(f64, &BandMatrix)], part: Part) {
    assert!(
        terms.iter().all(|(_, m)| part(m).len() == d.len())
            && base.is_none_or(|b| b.len() == d.len()),
        "band shapes differ"
    );
    #[cfg(target_arch = "x86_64")]
    if simd::avx2() {
        // SAFETY: the CPU supports AVX2 (checked at run time).
        unsafe { simd::accumulate_avx2(d, base, terms, part) };
        return;
    }
    accumulate_impl(d, base, terms, part)
}

#[inline(always)]
fn accumulate_impl(d: &mut [f64], base: Option<&[f64]>, terms: &[(f64, &BandMatrix)], part: Part) {
    match (base, terms) {
        (Some(b), &[(s1, m1), (s2, m2)]) => {
            for (((d, b), v1), v2) in d.iter_mut().zip(b).zip(part(m1)).zip(part(m2)) {
                *d = b + s1 * v1 + s2 * v2;
            }
        }
        (None, &[(s0, m0), (s1, m1), (s2, m2)]) => {
            let (v0, v1, v2) = (part(m0), part(m1), part(m2));
            for (((d, v0), v1), v2) in d.iter_mut().zip(v0).zip(v1).zip(v2) {
                *d = 0.0 + s0 * v0 + s1 * v1 + s2 * v2;
            }
        }
        _ => {
            let mut rest = terms;
            match base {
                Some(b) => d.copy_from_slice(b),
                None => {
                    let (s0, m0) = terms[0];
                    for (d, v) in d.iter_mut().zip(part(m0)) {
                        *d = 0.0 + s0 * v;
                    }
                    rest = &terms[1..];
                }
            }
            for &(s, m) in rest {
                for (d, v) in d.iter_mut().zip(part(m)) {
                    *d += s * v;
                }
            }
        }
    }
}

/// Whether `piv` is usable without pivoting: above `1e-13` of its row's
/// largest entry (false for NaN).
#[inline(always)]
fn pivot_ok(piv: f64, row: &[f64]) -> bool {
    piv.abs() > 1e-13 * max_abs(row)
}

/// `max |r_i|` (0 for an empty row; NaNs ignored, as `f64::max` does) in four
/// lanes: max is exact, so any grouping gives the same value.
#[inline(always)]
fn max_abs(r: &[f64]) -> f64 {
    let mut m = [0.0f64; 4];
    let chunks = r.chunks_exact(4);
    for (l, v) in chunks.remainder().iter().enumerate() {
        m[l] = m[l].max(v.abs());
    }
    for c in chunks {
        for l in 0..4 {
            m[l] = m[l].max(c[l].abs());
        }
    }
    m[0].max(m[1]).max(m[2].max(m[3]))
}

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

    /// `self = base + sum_k s_k m_k` in place ([`Self::plus_scaled`]'s
    /// operations, so the same bits): the rows and the diagonals are each
    /// summed entry by entry (the diagonals are a permutation of the rows, so
    /// summing them equals transposing the summed rows), without allocation.
    pub fn set_plus_scaled(&mut self, base: &BandMatrix, terms: &[(f64, &BandMatrix)]) {
        accumulate(&mut self.data, Some(&base.data), terms, |m| &m.data);
        accumulate(&mut self.diag, Some(&base.diag), terms, |m| &m.diag);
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
/// Besides the row layout, the factors are copied column by column, as the
/// padded solve reads them, with reciprocal pivots: as the AVX2 solve's
/// register windows (`lwin`, `uwin`), or, without AVX2 or for `b > 15`, as
/// columns (`lcol[k b + j] = L[k + 1 + j, k]`, `ucol[i b + j] = U[i - b + j,
/// i]`) for column sweeps whose inner loops are independent multiply-adds.
/// Only one of the two copies is kept (the other is empty).
#[derive(Clone, Debug)]
pub struct BandLu {
    n: usize,
    b: usize,
    w: usize,
    data: Vec<f64>,
    lcol: Vec<f64>,
    ucol: Vec<f64>,
    dinv: Vec<f64>,
    /// The columns again as the lanes 1..=b of `4 nv` lanes, `nv = (b + 4) /
    /// 4` (lane 0 and the rest zero; `lwin[k 4nv + t] = L[k + t, k]`,
    /// `uwin[i 4nv + t] = U[i - t, i]`), for the AVX2 solve that keeps the
    /// next `b + 1` unknowns in registers; empty when `b > 15` or without
    /// AVX2.
    lwin: Vec<Quad>,
    uwin: Vec<Quad>,
}

/// Four lanes aligned to 32 bytes, so that no vector load of a window
/// straddles a cache line (with `Vec<f64>`'s 16-byte alignment, half of
/// the windows' 32-byte loads could).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
struct Quad([f64; 4]);

/// The lanes of `q`, in order.
#[cfg(test)]
fn lanes(q: &[Quad]) -> &[f64] {
    // SAFETY: `Quad` is `repr(C)` over `[f64; 4]` with size 32 (no padding),
    // so `q` is `4 q.len()` contiguous f64.
    unsafe { std::slice::from_raw_parts(q.as_ptr().cast(), 4 * q.len()) }
}

impl BandLu {
    /// Factorizes `a` in place of a copy. Returns `None` when a pivot is zero
    /// or tiny relative to its row (the matrix needs pivoting or is singular).
    pub fn factor(a: &BandMatrix) -> Option<Self> {
        let mut lu = Self::empty(a.n, a.b);
        lu.data.copy_from_slice(&a.data);
        lu.eliminate().then_some(lu)
    }

    /// The factors of `sum_k s_k A_k`: the same bits as
    /// `factor(&BandMatrix::combine(terms))`, without the intermediate matrix.
    pub fn combination(terms: &[(f64, &BandMatrix)]) -> Option<Self> {
        let (_, first) = terms[0];
        let mut lu = Self::empty(first.n, first.b);
        lu.refactor_combination(terms).then_some(lu)
    }

    /// [`Self::combination`] into this factorization's storage (same shape),
    /// reusing it: a speed ramp refactorizes every few steps. Returns false
    /// when a pivot fails; the factors are then unusable.
    pub fn refactor_combination(&mut self, terms: &[(f64, &BandMatrix)]) -> bool {
        assert!(!terms.is_empty(), "no terms");
        // BandMatrix::combine's operations: 0.0 + s0 v, then += s v per term
        accumulate(&mut self.data, None, terms, |m| &m.data);
        self.eliminate()
    }

    /// Zeroed storage in the layout the padded solve of this machine reads.
    fn empty(n: usize, b: usize) -> Self {
        Self::with_layout(n, b, avx2() && Self::window_lanes(b) > 0)
    }

    /// Zeroed storage with the factors' copies as register windows
    /// (`windowed`, needs AVX2 and `b <= 15`) or as columns.
    fn with_layout(n: usize, b: usize, windowed: bool) -> Self {
        let w = 2 * b + 1;
        let nw = if windowed { Self::window_lanes(b) } else { 0 };
        let cols = if nw > 0 { 0 } else { n * b };
        Self {
            n,
            b,
            w,
            data: vec![0.0; n * w],
            lcol: vec![0.0; cols],
            ucol: vec![0.0; cols],
            dinv: vec![0.0; n],
            lwin: vec![Quad::default(); n * nw / 4],
            uwin: vec![Quad::default(); n * nw / 4],
        }
    }

    /// Lanes of the AVX2 solve's register window (`b + 1` rounded up to
    /// whole vectors; 0 when `b > 15`, which takes the column sweeps).
    fn window_lanes(b: usize) -> usize {
        if b <= 15 { 4 * ((b + 4) / 4) } else { 0 }
    }

    /// Elimination of `self.data` in place, with the reciprocal pivots and
    /// the copies of the factors the padded solve reads.
    fn eliminate(&mut self) -> bool {
        #[cfg(target_arch = "x86_64")]
        if simd::avx2() {
            // SAFETY: the CPU supports AVX2 (checked at run time).
            return unsafe { simd::eliminate_avx2(self) };
        }
        self.eliminate_rows() && {
            self.copy_columns();
            true
        }
    }

    /// Gaussian elimination without pivoting on the rows, in place, with
    /// the reciprocal pivots; false when a pivot is not above `1e-13` of its
    /// row's largest entry. Each row update is a product, then a
    /// difference, element by element (the AVX2 build does the same
    /// operations: the same bits).
    fn eliminate_rows(&mut self) -> bool {
        let (n, b, w) = (self.n, self.b, self.w);
        let d = &mut self.data[..n * w];
        for k in 0..n {
            let piv = d[k * w + b];
            if !pivot_ok(piv, &d[k * w..(k + 1) * w]) {
                return false;
            }
            self.dinv[k] = 1.0 / piv;
            let iend = (k + b + 1).min(n);
            let len = iend - (k + 1);
            for i in k + 1..iend {
                // entry (i, k) sits at column offset k + b - i in row i
                let ik = i * w + (k + b - i);
                let f = d[ik] / piv;
                d[ik] = f;
                if f != 0.0 {
                    // row i, columns k+1..iend -= f * row k, same columns
                    let (head, tail) = d.split_at_mut(i * w);
                    let src = &head[k * w + b + 1..][..len];
                    let dst = &mut tail[k + 1 + b - i..][..len];
                    for (x, y) in dst.iter_mut().zip(src) {
                        *x -= f * y;
                    }
                }
            }
        }
        true
    }

    /// The factors' columns (`lcol`, `ucol`) from the eliminated rows, for
    /// the column sweeps; every entry is written (storage is reused). The
    /// AVX2 elimination writes the register windows itself, as it goes.
    #[inline(always)]
    fn copy_columns(&mut self) {
        let (n, b, w) = (self.n, self.b, self.w);
        debug_assert!(
            !self.windowed(),
            "windows are written by the AVX2 elimination"
        );
        let d = &self.data[..n * w];
        for k in 0..n {
            let (lcol, ucol) = (&mut self.lcol[k * b..][..b], &mut self.ucol[k * b..][..b]);
            // L[k + 1 + j, k] sits in row k + 1 + j at offset b - 1 - j
            let jl = b.min(n - 1 - k);
            for (j, l) in lcol.iter_mut().enumerate() {
                *l = if j < jl {
                    d[(k + 1 + j) * w + (b - 1 - j)]
                } else {
                    0.0
                };
            }
            // U[k + j - b, k] sits in row k + j - b at offset 2 b - j
            let ju = b - b.min(k);
            for (j, u) in ucol.iter_mut().enumerate() {
                *u = if j >= ju {
                    d[(k + j - b) * w + (2 * b - j)]
                } else {
                    0.0
                };
            }
        }
    }

    /// Whether the padded solve is the AVX2 register window (which reads
    /// `lwin`, `uwin`) rather than the column sweeps (`lcol`, `ucol`); set
    /// when the storage is made ([`Self::with_layout`]).
    fn windowed(&self) -> bool {
        !self.lwin.is_empty()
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

    /// [`Self::solve_padded`], column sweeps of multiply-subtracts.
    fn solve_padded_impl(&self, xp: &mut [f64]) {
        let (n, b) = (self.n, self.b);
        assert!(xp.len() >= n + 2 * b, "padded vector shorter than n + 2 b");
        // forward, column sweep: x[k+1..k+b] -= L[.., k] x[k]
        for k in 0..n {
            let xk = xp[b + k];
            let col = &self.lcol[k * b..][..b];
            for (x, l) in xp[b + k + 1..][..b].iter_mut().zip(col) {
                *x -= l * xk;
            }
        }
        // backward, column sweep: x[i] /= U[i, i]; x[i-b..i] -= U[.., i] x[i]
        for i in (0..n).rev() {
            let xi = xp[b + i] * self.dinv[i];
            xp[b + i] = xi;
            let col = &self.ucol[i * b..][..b];
            for (x, u) in xp[i..][..b].iter_mut().zip(col) {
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
    pub unsafe fn accumulate_avx2(
        d: &mut [f64],
        base: Option<&[f64]>,
        terms: &[(f64, &BandMatrix)],
        part: super::Part,
    ) {
        super::accumulate_impl(d, base, terms, part)
    }

    /// [`BandLu::eliminate_rows`] with each row update split into whole
    /// vectors and a rest (a pair, a single), on raw pointers (bounds
    /// checked once), writing the solve's register windows as each factor
    /// becomes final (or, for the column sweeps, the column copies after).
    /// The same operations, so the same bits.
    #[target_feature(enable = "avx2")]
    pub unsafe fn eliminate_avx2(lu: &mut BandLu) -> bool {
        use std::arch::x86_64::*;
        let (n, b, w) = (lu.n, lu.b, lu.w);
        assert!(lu.data.len() >= n * w && lu.dinv.len() >= n);
        let windowed = lu.windowed();
        let nw = BandLu::window_lanes(b);
        assert!(!windowed || (4 * lu.lwin.len() >= n * nw && 4 * lu.uwin.len() >= n * nw));
        let d = lu.data.as_mut_ptr();
        let (lw, uw, dinv) = (
            lu.lwin.as_mut_ptr().cast::<f64>(),
            lu.uwin.as_mut_ptr().cast::<f64>(),
            lu.dinv.as_mut_ptr(),
        );
        for k in 0..n {
            // SAFETY: row k lies within data (asserted above).
            let (piv, ok) = unsafe {
                let row = std::slice::from_raw_parts(d.add(k * w), w);
                (row[b], super::pivot_ok(row[b], row))
            };
            if !ok {
                return false;
            }
            let iend = (k + b + 1).min(n);
            let len = iend - (k + 1);
            let (nv, r) = (len / 4, len % 4);
            // SAFETY: rows k..iend lie within data; the source (row k,
            // columns k+1..iend) and each destination (row i > k, the same
            // columns) are disjoint; window entries (k' < n, lane <= b < nw)
            // lie within lwin / uwin (asserted above).
            unsafe {
                *dinv.add(k) = 1.0 / piv;
                if windowed {
                    // row k is final: U[k, k + t] is lane t of window k + t
                    for t in 1..=len {
                        *uw.add((k + t) * nw + t) = *d.add(k * w + b + t);
                    }
                }
                let src = d.add(k * w + b + 1);
                for i in k + 1..iend {
                    // entry (i, k) sits at column offset k + b - i in row i
                    let ik = d.add(i * w + (k + b - i));
                    let f = *ik / piv;
                    *ik = f;
                    if windowed {
                        // L[i, k] is lane i - k of window k
                        *lw.add(k * nw + i - k) = f;
                    }
                    if f != 0.0 {
                        let (dst, vs) = (ik.add(1), _mm256_set1_pd(f));
                        for q in 0..nv {
                            let (x, y) = (dst.add(4 * q), src.add(4 * q));
                            let p = _mm256_mul_pd(_mm256_loadu_pd(y), vs);
                            _mm256_storeu_pd(x, _mm256_sub_pd(_mm256_loadu_pd(x), p));
                        }
                        // the rest as a pair and a single (masked moves are
                        // slow on AMD cores)
                        let (mut x, mut y) = (dst.add(4 * nv), src.add(4 * nv));
                        if r >= 2 {
                            let p = _mm_mul_pd(_mm_loadu_pd(y), _mm256_castpd256_pd128(vs));
                            _mm_storeu_pd(x, _mm_sub_pd(_mm_loadu_pd(x), p));
                            (x, y) = (x.add(2), y.add(2));
                        }
                        if r % 2 == 1 {
                            *x -= f * *y;
                        }
                    }
                }
            }
        }
        // the windows were written as the factors became final (their other
        // lanes are never written: zero since the storage was made)
        if !windowed {
            lu.copy_columns();
        }
        true
    }

    #[target_feature(enable = "avx2")]
    pub unsafe fn mul_vec2_padded_avx2(
        a: &BandMatrix,
        xp: &[f64],
        bm: &BandMatrix,
        zp: &[f64],
        y: &mut [f64],
    ) {
        use std::arch::x86_64::*;
        debug_assert_eq!(a.b, bm.b);
        let (n, w) = (a.n, a.w);
        assert!(xp.len() >= n + 2 * a.b && zp.len() >= n + 2 * a.b && y.len() >= n);
        assert!(a.diag.len() >= n * w && bm.diag.len() >= n * w && a.diag.len() == bm.diag.len());
        // Rows in blocks of 16 (four vectors of accumulators held in
        // registers across all the diagonals, instead of a load and a store
        // of y per diagonal); each y[i] still gets 0 + (a x + b z) for the
        // diagonals in order, as in the baseline: the same bits.
        let (ad, bd, x, z) = (a.diag.as_ptr(), bm.diag.as_ptr(), xp.as_ptr(), zp.as_ptr());
        // a_j[i..i+4] x[j+i..] + b_j[i..i+4] z[j+i..], for rows i..i+4 <= n
        // (so every diagonal entry, j n + i < w n, and every padded entry,
        // j + i < n + 2 b, read is in bounds)
        let term = |j: usize, i: usize| unsafe {
            let p = _mm256_mul_pd(
                _mm256_loadu_pd(ad.add(j * n + i)),
                _mm256_loadu_pd(x.add(j + i)),
            );
            let r = _mm256_mul_pd(
                _mm256_loadu_pd(bd.add(j * n + i)),
                _mm256_loadu_pd(z.add(j + i)),
            );
            _mm256_add_pd(p, r)
        };
        let mut i0 = 0;
        // SAFETY: the stores are to rows i0..i0 + 16 (or + 4) <= n of y.
        unsafe {
            while i0 + 16 <= n {
                let mut acc = [_mm256_setzero_pd(); 4];
                for j in 0..w {
                    for (q, acc) in acc.iter_mut().enumerate() {
                        *acc = _mm256_add_pd(*acc, term(j, i0 + 4 * q));
                    }
                }
                for (q, acc) in acc.iter().enumerate() {
                    _mm256_storeu_pd(y.as_mut_ptr().add(i0 + 4 * q), *acc);
                }
                i0 += 16;
            }
            while i0 + 4 <= n {
                let mut acc = _mm256_setzero_pd();
                for j in 0..w {
                    acc = _mm256_add_pd(acc, term(j, i0));
                }
                _mm256_storeu_pd(y.as_mut_ptr().add(i0), acc);
                i0 += 4;
            }
        }
        for (i, y) in y.iter_mut().enumerate().take(n).skip(i0) {
            let mut s = 0.0;
            for j in 0..w {
                s += a.diag[j * n + i] * xp[j + i] + bm.diag[j * n + i] * zp[j + i];
            }
            *y = s;
        }
    }

    /// [`BandLu::solve_padded`] with the next `b + 1` unknowns of each sweep
    /// held in `NV` registers (a window that slides one lane per column)
    /// instead of memory: the column sweeps' chain of store, reload and
    /// update becomes broadcast, multiply, subtract, shift. Each unknown
    /// receives the same products in the same order as in the column sweeps
    /// (lanes outside a column are blended back unchanged), so the bits are
    /// the baseline's. Half-bandwidths above 15 take the baseline.
    #[target_feature(enable = "avx2")]
    pub unsafe fn solve_padded_avx2(lu: &BandLu, xp: &mut [f64]) {
        // SAFETY (all arms): this build has AVX2; the sweeps check bounds.
        unsafe {
            let nv = if lu.windowed() {
                BandLu::window_lanes(lu.b) / 4
            } else {
                0
            };
            match nv {
                1 => solve_window::<1>(lu, xp),
                2 => solve_window::<2>(lu, xp),
                3 => solve_window::<3>(lu, xp),
                4 => solve_window::<4>(lu, xp),
                _ => lu.solve_padded_impl(xp),
            }
        }
    }

    #[target_feature(enable = "avx2")]
    unsafe fn solve_window<const NV: usize>(lu: &BandLu, xp: &mut [f64]) {
        let (n, b) = (lu.n, lu.b);
        assert!(xp.len() >= n + 2 * b, "padded vector shorter than n + 2 b");
        if n == 0 {
            return;
        }
        assert!(lu.lwin.len() >= n * NV && lu.uwin.len() >= n * NV && lu.dinv.len() >= n);
        // SAFETY: AVX2 in this build; the windows' loads and stores are
        // bounds-checked in `sweep`, the columns lie within lwin / uwin.
        unsafe {
            // forward: unknown k at b + k, L's column k
            sweep::<NV>(xp, b, 1, n, b, lu.lwin.as_ptr().cast(), None);
            // backward: unknown i at b + i, from i = n - 1 down, U's column i
            sweep::<NV>(
                xp,
                b + n - 1,
                -1,
                n,
                b,
                lu.uwin.as_ptr().cast::<f64>().add((n - 1) * 4 * NV),
                Some(lu.dinv.as_ptr().add(n - 1)),
            );
        }
    }

    /// One sweep over `n` unknowns starting at `x[start]` and moving by
    /// `step` (+1 or -1): unknown k is final when it reaches lane 0 (times
    /// its reciprocal pivot when `dinv` is given: the backward sweep), is
    /// stored, and its column `cols[k 4NV + 1 ..= b]` (moving by `step`
    /// columns) updates lanes 1..=b; then the window shifts by one lane and
    /// reads the next entry (0 outside `x`: the padding's zeros).
    #[target_feature(enable = "avx2")]
    unsafe fn sweep<const NV: usize>(
        x: &mut [f64],
        start: usize,
        step: isize,
        n: usize,
        b: usize,
        cols: *const f64,
        dinv: Option<*const f64>,
    ) {
        use std::arch::x86_64::*;
        let len = x.len() as isize;
        let xp = x.as_mut_ptr();
        let at = |i: isize| {
            if (0..len).contains(&i) {
                unsafe { *xp.offset(i) }
            } else {
                0.0
            }
        };
        let lanes = 4 * NV as isize;
        // SAFETY: every pointer access below is to an index checked against
        // len (at, the store of a position inside the sweep), or within the
        // n columns of 4 NV lanes.
        unsafe {
            let mut w = [_mm256_setzero_pd(); NV];
            let mut keep = [_mm256_setzero_pd(); NV];
            for r in 0..NV {
                let mut v = [0.0f64; 4];
                let mut m = [0.0f64; 4];
                for l in 0..4 {
                    let t = 4 * r + l;
                    v[l] = at(start as isize + step * t as isize);
                    // lanes beyond b keep their value (lane 0 is shifted out)
                    m[l] = if t > b { f64::from_bits(u64::MAX) } else { 0.0 };
                }
                w[r] = _mm256_loadu_pd(v.as_ptr());
                keep[r] = _mm256_loadu_pd(m.as_ptr());
            }
            let tail = 4 * NV - 1 > b;
            let mut pos = start as isize;
            let mut col = cols;
            let mut dv = dinv;
            // lane 0 of the window, as the scalar the previous column left
            let mut raw = _mm256_cvtsd_f64(w[0]);
            for _ in 0..n {
                let mut s = raw;
                if let Some(d) = dv {
                    s *= *d;
                    dv = Some(d.wrapping_offset(-1));
                }
                debug_assert!((0..len).contains(&pos));
                *xp.offset(pos) = s;
                // The next unknown (lane 1, which becomes lane 0) in scalar:
                // the same product and difference as its lane below, but on
                // a shorter dependency chain than through the shift.
                raw = _mm256_cvtsd_f64(_mm256_unpackhi_pd(w[0], w[0])) - *col.add(1) * s;
                let vs = _mm256_set1_pd(s);
                for r in 0..NV {
                    let p = _mm256_mul_pd(_mm256_loadu_pd(col.add(4 * r)), vs);
                    let u = _mm256_sub_pd(w[r], p);
                    // only the last vector can hold lanes beyond b
                    w[r] = if r + 1 == NV && tail {
                        _mm256_blendv_pd(u, w[r], keep[r])
                    } else {
                        u
                    };
                }
                let inc = _mm256_set1_pd(at(pos + step * lanes));
                for r in 0..NV {
                    let next = if r + 1 < NV { w[r + 1] } else { inc };
                    // [w1, w2, w3, next0]
                    let t = _mm256_permute2f128_pd(w[r], next, 0x21);
                    w[r] = _mm256_shuffle_pd(w[r], t, 0b0101);
                }
                pos += step;
                col = col.wrapping_offset(step * lanes);
            }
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
            assert_eq!(band_bits(&got), band_bits(&want), "w = ({w1}, {w2})");
            let mut zeros = vec![0.0; b1.data.len()];
            for (z, v) in zeros.iter_mut().zip(&b1.data) {
                *z += w2 * v;
            }
            let comb = BandMatrix::combine(&[(w2, &b1)]);
            assert_eq!(
                band_bits(&comb),
                band_bits(&BandMatrix::from_rows(n, b, zeros)),
                "combine, s = {w2}"
            );
        }
    }

    /// The bits of a band matrix's rows and diagonals.
    fn band_bits(m: &BandMatrix) -> Vec<u64> {
        m.data.iter().chain(&m.diag).map(|v| v.to_bits()).collect()
    }

    fn lu_bits(lu: &BandLu) -> Vec<u64> {
        lu.data
            .iter()
            .chain(&lu.lcol)
            .chain(&lu.ucol)
            .chain(lanes(&lu.lwin))
            .chain(lanes(&lu.uwin))
            .chain(&lu.dinv)
            .map(|v| v.to_bits())
            .collect()
    }

    /// A speed ramp refactorizes in the storage of stale factors and sums
    /// the damping in place: both give the bits of the allocating forms
    /// (`factor(&combine(..))`, `plus_scaled`), whatever the storage held.
    #[test]
    fn in_place_refactorization_and_damping_sum_equal_the_allocating_forms() {
        for (n, b) in [(17, 3), (23, 11), (9, 8), (40, 13)] {
            let k = BandMatrix::from_dense(&test_matrix(n, b), b);
            let mut g = test_matrix(n, b);
            *g.at(1, 0) = -0.0;
            let g = BandMatrix::from_dense(&g.scaled(0.37), b);
            let m = BandMatrix::from_dense(&test_matrix(n, b).scaled(1e-3), b);
            let terms = [(1.0, &k), (4e4, &m), (-2e2, &g)];
            let want = BandLu::factor(&BandMatrix::combine(&terms)).expect("factors");
            let mut reused = BandLu::factor(&k).expect("factors of k");
            assert!(reused.refactor_combination(&terms));
            assert_eq!(lu_bits(&reused), lu_bits(&want), "n {n} b {b}");
            let fresh = BandLu::combination(&terms).expect("factors");
            assert_eq!(lu_bits(&fresh), lu_bits(&want), "n {n} b {b}");

            let mut c = BandMatrix::from_dense(&test_matrix(n, b).scaled(-5.0), b);
            c.set_plus_scaled(&k, &[(314.159, &g), (-27.5, &m)]);
            let sum = BandMatrix::plus_scaled(&k, &[(314.159, &g), (-27.5, &m)]);
            assert_eq!(band_bits(&c), band_bits(&sum), "n {n} b {b}");
        }
    }

    /// The AVX2 elimination (whole vectors, then a pair and a single) and
    /// solve (a register window) give the baseline's bits for
    /// half-bandwidths of every residue mod 4; the windows hold the
    /// baseline's columns, lane by lane; the solve leaves the padding zero.
    #[test]
    fn vector_kernels_equal_the_baseline() {
        for (n, b) in [
            (9, 1),
            (17, 2),
            (21, 3),
            (30, 4),
            (23, 11),
            (40, 13),
            (12, 11),
            (6, 9),
            (40, 17),
        ] {
            let a = BandMatrix::from_dense(&test_matrix(n, b), b);
            let mut base = BandLu::with_layout(n, b, false);
            base.data.copy_from_slice(&a.data);
            assert!(base.eliminate_rows());
            base.copy_columns();
            let rhs: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin()).collect();
            let mut xb = vec![0.0; n + 2 * b];
            xb[b..b + n].copy_from_slice(&rhs);
            let mut xv = xb.clone();
            base.solve_padded_impl(&mut xb);
            if avx2() {
                let lu = BandLu::factor(&a).expect("factors");
                let rows = |lu: &BandLu| {
                    let v = lu.data.iter().chain(&lu.dinv);
                    v.map(|x| x.to_bits()).collect::<Vec<_>>()
                };
                assert_eq!(rows(&lu), rows(&base), "n {n} b {b}");
                // lane t of window k: L[k + t, k] = lcol[k b + t - 1] and
                // U[k - t, k] = ucol[k b + b - t]; lane 0 and the rest zero
                let nw = BandLu::window_lanes(b);
                for k in 0..n {
                    for t in 0..nw {
                        let (l, u) = if (1..=b).contains(&t) {
                            (base.lcol[k * b + t - 1], base.ucol[k * b + b - t])
                        } else {
                            (0.0, 0.0)
                        };
                        let (lw, uw) = (lanes(&lu.lwin), lanes(&lu.uwin));
                        assert_eq!(lw[k * nw + t].to_bits(), l.to_bits(), "L n {n} b {b}");
                        assert_eq!(uw[k * nw + t].to_bits(), u.to_bits(), "U n {n} b {b}");
                    }
                }
                lu.solve_padded(&mut xv);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&xv), bits(&xb), "n {n} b {b}");
            }
            assert!(xb[..b].iter().chain(&xb[b + n..]).all(|&v| v == 0.0));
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
