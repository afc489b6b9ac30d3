//! Piecewise-exact modal stepping (`solver.method = "modal"`).
//!
//! Within one contact state, at constant shaft speeds, eq. (12) is linear
//! with constant coefficients and its load is gravity, the edges' constant
//! forces and the two shafts' unbalance harmonics. Its solution is then known
//! in closed form: `z(t) = z_p(t) + Re sum_k w_k c_k e^{lambda_k t} psi_k`,
//! with `z = [u; u']`, the particular part `z_p` (static deflection plus the
//! steady-state unbalance response of that state) and the complex modes
//! `(lambda_k, psi_k)` of the state matrix `A = [[0, I], [-M^-1 K, -M^-1 C]]`
//! (one of each conjugate pair, weight `w_k = 2`; real modes weight 1).
//! A step multiplies each `c_k` by `e^{lambda_k dt}`: no truncation error,
//! whatever the step, even for the seated pedestal's 10 to 26 kHz contact
//! modes. Events (an edge leaving its interval) are located on the exact
//! path; at an event the physical state is rebuilt, the regime switch or
//! impact (eqs. (13)-(18)) applied as in the Newmark path, and the state
//! projected on the next contact state's modes.
//!
//! Arrays are split into real and imaginary parts so that the hot loops
//! (the modal update, the lifts of the edges, expansion and projection)
//! are plain dot products and element-wise products the compiler vectorizes.

use super::SolverError;
use super::modal::{balance, state_matrix};
use super::newmark::{Bracket, EVENT_TOL};
use crate::model::{Model, Regime};
use faer::linalg::solvers::Solve;
use faer::{Mat, c64};

/// Largest `|W^-1 W - I|` accepted for the eigenvector matrix `W`.
const INVERSE_TOL: f64 = 1e-7;

/// The modes and the particular solution of one contact state.
pub(crate) struct ModalBasis {
    /// Number of DOFs n.
    n: usize,
    /// Number of kept modes m (conjugate pairs counted once).
    pub m: usize,
    pub lam_re: Vec<f64>,
    pub lam_im: Vec<f64>,
    /// Eigenvectors, `2n` rows of `m` (row-major): `V[j, k]` for `z_j`.
    v_re: Vec<f64>,
    v_im: Vec<f64>,
    /// Rows of `V^-1` for the kept modes, weighted by `w_k`: `m` rows of `2n`.
    w_re: Vec<f64>,
    w_im: Vec<f64>,
    /// The velocity columns `W[:, n + d]` of the DOFs an impact changes
    /// (`kick_dofs`: each pedestal's Zy and theta), contiguous: an impact
    /// adds them to the coefficients ([`Self::add_velocity_kick`]), and
    /// read from `w_re`, `w_im` they would take one cache line per mode.
    kick_dofs: Vec<usize>,
    kick_re: Vec<Vec<f64>>,
    kick_im: Vec<Vec<f64>>,
    /// `e^{lambda_k dt}` for the nominal step, and for its scan interval.
    pub edt_re: Vec<f64>,
    pub edt_im: Vec<f64>,
    e8_re: Vec<f64>,
    e8_im: Vec<f64>,
    /// Static deflection under gravity and the edges' constant forces.
    u_static: Vec<f64>,
    /// Unbalance response per shaft: `u = Re(U e^{i angle})`.
    u_harm: Vec<Vec<(f64, f64)>>,
    omegas: Vec<f64>,
    /// Per edge: `g . psi_k` (m complex, split), `g . u_static`, `g . U_s`.
    pub lift_re: Vec<Vec<f64>>,
    pub lift_im: Vec<Vec<f64>>,
    lift_static: Vec<f64>,
    lift_harm: Vec<Vec<(f64, f64)>>,
    /// Per edge, for the bounds on the lift's second and fourth time
    /// derivatives inside a step (see [`LiftBounds`]):
    /// `|lambda_k|^p |g . psi_k| max(1, |e^{lambda_k dt}|)` for p = 2, 4,
    /// and `sum_s Omega_s^p |g . U_s|` of the unbalance response.
    lift_a2: Vec<Vec<f64>>,
    lift_a4: Vec<Vec<f64>>,
    lift_h2: Vec<f64>,
    lift_h4: Vec<f64>,
    /// Whether a mode grows (`Re lambda > 0`): the bounds then hold for one
    /// step only.
    growing: bool,
}

/// `e^{i angle}` of each shaft at time t.
pub(crate) fn phasors(speeds: &super::SpeedProfile, t: f64, out: &mut [(f64, f64)]) {
    for (o, s) in out.iter_mut().zip(&speeds.shafts) {
        let (_, _, ang) = s.at(t);
        let (sn, cs) = ang.sin_cos();
        *o = (cs, sn);
    }
}

// The kernels below keep eight independent accumulators in a fixed order
// and fuse every multiply with its add (FMA, one rounding), the AVX2 build
// with `vfmadd` (four lanes, two vectors), the baseline with
// `f64::mul_add`: they give bit-identical results.

#[inline(always)]
fn lanes(x: &[f64]) -> &[f64; 8] {
    x.try_into().expect("chunks_exact(8) gives 8")
}

#[inline(always)]
fn re_dot_impl(ar: &[f64], ai: &[f64], br: &[f64], bi: &[f64]) -> f64 {
    let n = ar.len();
    let (ai, br, bi) = (&ai[..n], &br[..n], &bi[..n]);
    let mut acc = [0.0f64; 8];
    let it = ar
        .chunks_exact(8)
        .zip(ai.chunks_exact(8))
        .zip(br.chunks_exact(8).zip(bi.chunks_exact(8)));
    for ((a, b), (c, d)) in it {
        let (a, b, c, d) = (lanes(a), lanes(b), lanes(c), lanes(d));
        for l in 0..8 {
            acc[l] = (-b[l]).mul_add(d[l], a[l].mul_add(c[l], acc[l]));
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for k in n / 8 * 8..n {
        s = (-ai[k]).mul_add(bi[k], ar[k].mul_add(br[k], s));
    }
    s
}

#[inline(always)]
fn real_dot_impl(a: &[f64], x: &[f64]) -> f64 {
    let n = a.len();
    let x = &x[..n];
    let mut acc = [0.0f64; 8];
    for (p, q) in a.chunks_exact(8).zip(x.chunks_exact(8)) {
        let (p, q) = (lanes(p), lanes(q));
        for l in 0..8 {
            acc[l] = p[l].mul_add(q[l], acc[l]);
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for k in n / 8 * 8..n {
        s = a[k].mul_add(x[k], s);
    }
    s
}

#[inline(always)]
fn cmul_impl(cr: &[f64], ci: &[f64], er: &[f64], ei: &[f64], or: &mut [f64], oi: &mut [f64]) {
    let n = cr.len();
    let (ci, er, ei, or, oi) = (&ci[..n], &er[..n], &ei[..n], &mut or[..n], &mut oi[..n]);
    for k in 0..n {
        let (a, b) = (cr[k], ci[k]);
        or[k] = a.mul_add(er[k], -(b * ei[k]));
        oi[k] = a.mul_add(ei[k], b * er[k]);
    }
}

/// AVX2 + FMA kernels with explicit intrinsics: lanes 0-3 and 4-7 of the
/// eight accumulators in two vectors, reduced in the baseline's order, the
/// same fused operations: bit-identical to the `_impl` functions.
#[cfg(target_arch = "x86_64")]
mod simd {
    use std::arch::x86_64::*;

    #[target_feature(enable = "avx2,fma")]
    unsafe fn reduce(a: __m256d, b: __m256d) -> f64 {
        let c = _mm256_add_pd(a, b); // acc[l] + acc[l + 4]
        let mut v = [0.0f64; 4];
        // SAFETY: v holds four f64.
        unsafe { _mm256_storeu_pd(v.as_mut_ptr(), c) };
        (v[0] + v[1]) + (v[2] + v[3])
    }

    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn re_dot(ar: &[f64], ai: &[f64], br: &[f64], bi: &[f64]) -> f64 {
        let n = ar.len();
        assert!(ai.len() >= n && br.len() >= n && bi.len() >= n);
        let (mut a0, mut a1) = (_mm256_setzero_pd(), _mm256_setzero_pd());
        let chunks = n / 8;
        for c in 0..chunks {
            let k = 8 * c;
            // SAFETY: k + 8 <= n <= every length (asserted above).
            unsafe {
                let (pa, pb) = (ar.as_ptr().add(k), ai.as_ptr().add(k));
                let (pc, pd) = (br.as_ptr().add(k), bi.as_ptr().add(k));
                a0 = _mm256_fmadd_pd(_mm256_loadu_pd(pa), _mm256_loadu_pd(pc), a0);
                a0 = _mm256_fnmadd_pd(_mm256_loadu_pd(pb), _mm256_loadu_pd(pd), a0);
                a1 = _mm256_fmadd_pd(_mm256_loadu_pd(pa.add(4)), _mm256_loadu_pd(pc.add(4)), a1);
                a1 = _mm256_fnmadd_pd(_mm256_loadu_pd(pb.add(4)), _mm256_loadu_pd(pd.add(4)), a1);
            }
        }
        // SAFETY: AVX2 is enabled in this function.
        let mut s = unsafe { reduce(a0, a1) };
        for k in 8 * chunks..n {
            // SAFETY: k < n <= every length (asserted above).
            let (a, b, c, d) = unsafe {
                (
                    *ar.get_unchecked(k),
                    *ai.get_unchecked(k),
                    *br.get_unchecked(k),
                    *bi.get_unchecked(k),
                )
            };
            s = (-b).mul_add(d, a.mul_add(c, s));
        }
        s
    }

    /// `R` `re_dot`s of the rows `(ar[r], ai[r])` with one `(br, bi)`, each
    /// row with its own accumulators as in `re_dot` (the rows' chains run
    /// side by side instead of one after the other).
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn re_dots<const R: usize>(
        ar: [&[f64]; R],
        ai: [&[f64]; R],
        br: &[f64],
        bi: &[f64],
    ) -> [f64; R] {
        let n = br.len();
        assert!(bi.len() >= n);
        for r in 0..R {
            assert!(ar[r].len() >= n && ai[r].len() >= n);
        }
        // SAFETY: every row holds n values (asserted above).
        unsafe { re_dots_ptr(ar.map(|a| a.as_ptr()), ai.map(|a| a.as_ptr()), br, bi) }
    }

    /// `re_dots` of rows `rows` of the row-major `(vr, vi)` with `m`
    /// columns, without building the row slices.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn re_dots_rows<const R: usize>(
        (vr, vi): (&[f64], &[f64]),
        m: usize,
        rows: [usize; R],
        br: &[f64],
        bi: &[f64],
    ) -> [f64; R] {
        let n = br.len();
        assert!(bi.len() >= n && n <= m);
        let end = rows.iter().max().map_or(0, |&j| (j + 1) * m);
        assert!(vr.len() >= end && vi.len() >= end);
        // SAFETY: row j spans j m .. j m + n <= (j + 1) m <= end <= len.
        unsafe {
            re_dots_ptr(
                rows.map(|j| vr.as_ptr().add(j * m)),
                rows.map(|j| vi.as_ptr().add(j * m)),
                br,
                bi,
            )
        }
    }

    /// The kernel of `re_dots`: rows at `pa[r]`, `pb[r]`, each `br.len()`
    /// long; `bi` at least as long as `br`.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn re_dots_ptr<const R: usize>(
        pa: [*const f64; R],
        pb: [*const f64; R],
        br: &[f64],
        bi: &[f64],
    ) -> [f64; R] {
        let n = br.len();
        let z = _mm256_setzero_pd();
        let mut acc = [[z, z]; R];
        let chunks = n / 8;
        for c in 0..chunks {
            let k = 8 * c;
            // SAFETY: k + 8 <= n <= every length (the callers' contract).
            unsafe {
                let c0 = _mm256_loadu_pd(br.as_ptr().add(k));
                let d0 = _mm256_loadu_pd(bi.as_ptr().add(k));
                let c1 = _mm256_loadu_pd(br.as_ptr().add(k + 4));
                let d1 = _mm256_loadu_pd(bi.as_ptr().add(k + 4));
                for r in 0..R {
                    let (pa, pb) = (pa[r].add(k), pb[r].add(k));
                    let a0 = _mm256_fmadd_pd(_mm256_loadu_pd(pa), c0, acc[r][0]);
                    acc[r][0] = _mm256_fnmadd_pd(_mm256_loadu_pd(pb), d0, a0);
                    let a1 = _mm256_fmadd_pd(_mm256_loadu_pd(pa.add(4)), c1, acc[r][1]);
                    acc[r][1] = _mm256_fnmadd_pd(_mm256_loadu_pd(pb.add(4)), d1, a1);
                }
            }
        }
        // SAFETY: AVX2 is enabled in this function.
        let mut out = acc.map(|a| unsafe { reduce(a[0], a[1]) });
        // the rows' tails side by side: each row's chain of fused
        // multiply-adds is the one `re_dot` takes, but the R chains overlap
        // instead of waiting on each other's latency
        for k in 8 * chunks..n {
            // SAFETY: k < n <= every length (the callers' contract).
            let (c, d) = unsafe { (*br.get_unchecked(k), *bi.get_unchecked(k)) };
            for r in 0..R {
                // SAFETY: as above.
                let (a, b) = unsafe { (*pa[r].add(k), *pb[r].add(k)) };
                out[r] = (-b).mul_add(d, a.mul_add(c, out[r]));
            }
        }
        out
    }

    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn real_dot(a: &[f64], x: &[f64]) -> f64 {
        let n = a.len();
        assert!(x.len() >= n);
        let (mut a0, mut a1) = (_mm256_setzero_pd(), _mm256_setzero_pd());
        let chunks = n / 8;
        for c in 0..chunks {
            let k = 8 * c;
            // SAFETY: k + 8 <= n <= both lengths.
            unsafe {
                a0 = _mm256_fmadd_pd(
                    _mm256_loadu_pd(a.as_ptr().add(k)),
                    _mm256_loadu_pd(x.as_ptr().add(k)),
                    a0,
                );
                a1 = _mm256_fmadd_pd(
                    _mm256_loadu_pd(a.as_ptr().add(k + 4)),
                    _mm256_loadu_pd(x.as_ptr().add(k + 4)),
                    a1,
                );
            }
        }
        // SAFETY: AVX2 is enabled in this function.
        let mut s = unsafe { reduce(a0, a1) };
        for k in 8 * chunks..n {
            s = a[k].mul_add(x[k], s);
        }
        s
    }

    /// Four `real_dot`s of consecutive rows (`rows` = 4 rows of length n)
    /// with `x`, each row with its own accumulators as in `real_dot`.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn real_dot4(rows: &[f64], n: usize, x: &[f64]) -> [f64; 4] {
        assert!(rows.len() >= 4 * n && x.len() >= n);
        let z = _mm256_setzero_pd();
        let mut acc = [[z, z]; 4];
        let chunks = n / 8;
        for c in 0..chunks {
            let k = 8 * c;
            // SAFETY: r n + k + 8 <= 4 n <= rows.len() and k + 8 <= n <= x.len().
            unsafe {
                let x0 = _mm256_loadu_pd(x.as_ptr().add(k));
                let x1 = _mm256_loadu_pd(x.as_ptr().add(k + 4));
                for (r, a) in acc.iter_mut().enumerate() {
                    let p = rows.as_ptr().add(r * n + k);
                    a[0] = _mm256_fmadd_pd(_mm256_loadu_pd(p), x0, a[0]);
                    a[1] = _mm256_fmadd_pd(_mm256_loadu_pd(p.add(4)), x1, a[1]);
                }
            }
        }
        // SAFETY: AVX2 is enabled in this function.
        let mut out = acc.map(|a| unsafe { reduce(a[0], a[1]) });
        // the four tails side by side (each row's chain as in `real_dot`)
        for k in 8 * chunks..n {
            // SAFETY: k < n <= x.len().
            let b = unsafe { *x.get_unchecked(k) };
            for (r, s) in out.iter_mut().enumerate() {
                // SAFETY: r n + k < 4 n <= rows.len().
                let a = unsafe { *rows.get_unchecked(r * n + k) };
                *s = a.mul_add(b, *s);
            }
        }
        out
    }

    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn cmul(
        cr: &[f64],
        ci: &[f64],
        er: &[f64],
        ei: &[f64],
        or: &mut [f64],
        oi: &mut [f64],
    ) {
        let n = cr.len();
        assert!(ci.len() >= n && er.len() >= n && ei.len() >= n && or.len() >= n && oi.len() >= n);
        let chunks = n / 4;
        for c in 0..chunks {
            let k = 4 * c;
            // SAFETY: k + 4 <= n <= every length.
            unsafe {
                let a = _mm256_loadu_pd(cr.as_ptr().add(k));
                let b = _mm256_loadu_pd(ci.as_ptr().add(k));
                let x = _mm256_loadu_pd(er.as_ptr().add(k));
                let y = _mm256_loadu_pd(ei.as_ptr().add(k));
                _mm256_storeu_pd(
                    or.as_mut_ptr().add(k),
                    _mm256_fmsub_pd(a, x, _mm256_mul_pd(b, y)),
                );
                _mm256_storeu_pd(
                    oi.as_mut_ptr().add(k),
                    _mm256_fmadd_pd(a, y, _mm256_mul_pd(b, x)),
                );
            }
        }
        for k in 4 * chunks..n {
            let (a, b) = (cr[k], ci[k]);
            or[k] = a.mul_add(er[k], -(b * ei[k]));
            oi[k] = a.mul_add(ei[k], b * er[k]);
        }
    }
}

/// `sum_k Re(a_k b_k)` over split complex vectors.
#[inline]
pub(crate) fn re_dot(ar: &[f64], ai: &[f64], br: &[f64], bi: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if crate::linalg::avx2_fma() {
        // SAFETY: AVX2 and FMA are present (checked at run time).
        return unsafe { simd::re_dot(ar, ai, br, bi) };
    }
    re_dot_impl(ar, ai, br, bi)
}

/// [`re_dots`] of rows `rows` of the row-major `(vr, vi)` with `m` columns.
#[inline]
fn re_dots_rows<const R: usize>(
    v: (&[f64], &[f64]),
    m: usize,
    rows: [usize; R],
    br: &[f64],
    bi: &[f64],
) -> [f64; R] {
    #[cfg(target_arch = "x86_64")]
    if crate::linalg::avx2_fma() {
        // SAFETY: AVX2 and FMA are present (checked at run time).
        return unsafe { simd::re_dots_rows(v, m, rows, br, bi) };
    }
    let n = br.len();
    std::array::from_fn(|r| {
        let j = rows[r] * m;
        re_dot_impl(&v.0[j..j + n], &v.1[j..j + n], br, bi)
    })
}

/// [`re_dot`] of `R` rows with one `(br, bi)`: the same bits, row by row.
#[inline]
fn re_dots<const R: usize>(ar: [&[f64]; R], ai: [&[f64]; R], br: &[f64], bi: &[f64]) -> [f64; R] {
    #[cfg(target_arch = "x86_64")]
    if crate::linalg::avx2_fma() {
        // SAFETY: AVX2 and FMA are present (checked at run time).
        return unsafe { simd::re_dots(ar, ai, br, bi) };
    }
    std::array::from_fn(|r| re_dot_impl(&ar[r][..br.len()], ai[r], br, bi))
}

/// `sum_j a_j x_j`.
#[inline]
fn real_dot(a: &[f64], x: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if crate::linalg::avx2_fma() {
        // SAFETY: AVX2 and FMA are present (checked at run time).
        return unsafe { simd::real_dot(a, x) };
    }
    real_dot_impl(a, x)
}

/// `y_i = real_dot(row i of a, x)` for the `y.len()` rows of `a`
/// (row-major, rows of `x.len()`).
fn mat_vec(a: &[f64], x: &[f64], y: &mut [f64]) {
    let n = x.len();
    let rows = y.len();
    let mut i = 0;
    #[cfg(target_arch = "x86_64")]
    if crate::linalg::avx2_fma() {
        while i + 4 <= rows {
            // SAFETY: AVX2 and FMA are present (checked at run time).
            let r = unsafe { simd::real_dot4(&a[i * n..(i + 4) * n], n, x) };
            y[i..i + 4].copy_from_slice(&r);
            i += 4;
        }
    }
    for (k, yk) in y.iter_mut().enumerate().skip(i) {
        *yk = real_dot(&a[k * n..(k + 1) * n], x);
    }
}

/// Element-wise complex product `out = c * e` over split vectors.
#[inline]
fn cmul(cr: &[f64], ci: &[f64], er: &[f64], ei: &[f64], or: &mut [f64], oi: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if crate::linalg::avx2_fma() {
        // SAFETY: AVX2 and FMA are present (checked at run time).
        return unsafe { simd::cmul(cr, ci, er, ei, or, oi) };
    }
    cmul_impl(cr, ci, er, ei, or, oi)
}

impl ModalBasis {
    /// Modes and particular solution of `model` in contact state `regimes`
    /// at the constant shaft speeds `omegas` (rad/s), for steps of `dt`.
    pub fn build(
        model: &Model,
        regimes: &[Regime],
        omegas: &[f64],
        dt: f64,
    ) -> Result<Self, SolverError> {
        let n = model.ndof;
        let k = model.stiffness_in(regimes);
        let c = model.damping_at(omegas);
        let mut a = state_matrix(&model.mass, &c, &k)?;
        let d = balance(&mut a);
        let eig = a
            .as_ref()
            .eigen()
            .map_err(|e| SolverError::Modal(super::modal::ModalError::Eigen(format!("{e:?}"))))?;
        let s = eig.S().column_vector();
        let u = eig.U();
        let nn = 2 * n;
        // kept: im > 0 (one of a pair) and real eigenvalues
        let mut kept = Vec::new();
        let (mut pos, mut neg) = (0, 0);
        for j in 0..nn {
            let im = s[j].im;
            if !s[j].re.is_finite() || !im.is_finite() {
                return Err(modal_error("a non-finite eigenvalue"));
            }
            if im > 0.0 {
                pos += 1;
                kept.push((j, 2.0));
            } else if im < 0.0 {
                neg += 1;
            } else {
                kept.push((j, 1.0));
            }
        }
        if pos != neg {
            return Err(modal_error(&format!(
                "{pos} eigenvalues above the real axis but {neg} below: not conjugate pairs"
            )));
        }
        // inverse of the eigenvector matrix of the balanced matrix
        let mut wmat = Mat::<c64>::zeros(nn, nn);
        for i in 0..nn {
            for j in 0..nn {
                wmat[(i, j)] = u[(i, j)];
            }
        }
        let lu = wmat.as_ref().partial_piv_lu();
        let mut inv = Mat::<c64>::identity(nn, nn);
        lu.solve_in_place(inv.as_mut());
        let prod = &inv * &wmat;
        let mut err = 0.0f64;
        for i in 0..nn {
            for j in 0..nn {
                let e = prod[(i, j)]
                    - if i == j {
                        c64::new(1.0, 0.0)
                    } else {
                        c64::new(0.0, 0.0)
                    };
                err = err.max(e.re.abs().max(e.im.abs()));
            }
        }
        if !err.is_finite() || err > INVERSE_TOL {
            return Err(modal_error(&format!(
                "the eigenvector matrix is ill-conditioned (|W^-1 W - I| = {err:.1e}): a nearly defective contact state"
            )));
        }
        let m = kept.len();
        let mut b = ModalBasis {
            n,
            m,
            lam_re: kept.iter().map(|&(j, _)| s[j].re).collect(),
            lam_im: kept.iter().map(|&(j, _)| s[j].im).collect(),
            v_re: vec![0.0; nn * m],
            v_im: vec![0.0; nn * m],
            w_re: vec![0.0; m * nn],
            w_im: vec![0.0; m * nn],
            kick_dofs: Vec::new(),
            kick_re: Vec::new(),
            kick_im: Vec::new(),
            edt_re: vec![0.0; m],
            edt_im: vec![0.0; m],
            e8_re: vec![0.0; m],
            e8_im: vec![0.0; m],
            u_static: Vec::new(),
            u_harm: Vec::new(),
            omegas: omegas.to_vec(),
            lift_re: Vec::new(),
            lift_im: Vec::new(),
            lift_static: Vec::new(),
            lift_harm: Vec::new(),
            lift_a2: Vec::new(),
            lift_a4: Vec::new(),
            lift_h2: Vec::new(),
            lift_h4: Vec::new(),
            growing: kept.iter().any(|&(j, _)| s[j].re > 0.0),
        };
        // V = D W, V^-1 = W^-1 D^-1
        for (kk, &(j, w)) in kept.iter().enumerate() {
            for i in 0..nn {
                let z = u[(i, j)];
                b.v_re[i * m + kk] = z.re * d[i];
                b.v_im[i * m + kk] = z.im * d[i];
                let y = inv[(j, i)];
                b.w_re[kk * nn + i] = w * y.re / d[i];
                b.w_im[kk * nn + i] = w * y.im / d[i];
            }
        }
        b.kick_dofs = model
            .pedestals
            .iter()
            .flat_map(|p| p.geometry.dof + 1..p.geometry.dof + 3)
            .collect();
        let column = |w: &[f64], d: usize| (0..m).map(|k| w[k * nn + n + d]).collect();
        b.kick_re = b.kick_dofs.iter().map(|&d| column(&b.w_re, d)).collect();
        b.kick_im = b.kick_dofs.iter().map(|&d| column(&b.w_im, d)).collect();
        let (mut er, mut ei) = (vec![0.0; m], vec![0.0; m]);
        b.exps(dt, &mut er, &mut ei);
        b.edt_re = er;
        b.edt_im = ei;
        let (mut er, mut ei) = (vec![0.0; m], vec![0.0; m]);
        b.exps(dt / SCAN as f64, &mut er, &mut ei);
        b.e8_re = er;
        b.e8_im = ei;
        // particular solution
        let f: Vec<f64> = model
            .gravity
            .iter()
            .zip(model.edge_constant_force(regimes))
            .map(|(g, c)| g + c)
            .collect();
        b.u_static = k
            .solve(&f)
            .ok_or_else(|| SolverError::Singular("stiffness of a contact state".into()))?;
        b.u_harm = super::unbalance_response(model, &k, omegas)?;
        for edge in &model.edges {
            let (mut lr, mut li) = (vec![0.0; m], vec![0.0; m]);
            for &(j, g) in &edge.lift {
                for kk in 0..m {
                    lr[kk] += g * b.v_re[j * m + kk];
                    li[kk] += g * b.v_im[j * m + kk];
                }
            }
            let (mut a2, mut a4) = (vec![0.0; m], vec![0.0; m]);
            for kk in 0..m {
                let l2 = b.lam_re[kk].powi(2) + b.lam_im[kk].powi(2);
                let grow = (b.lam_re[kk] * dt).exp().max(1.0);
                let g = lr[kk].hypot(li[kk]) * grow;
                a2[kk] = l2 * g;
                a4[kk] = l2 * l2 * g;
            }
            b.lift_a2.push(a2);
            b.lift_a4.push(a4);
            b.lift_re.push(lr);
            b.lift_im.push(li);
            b.lift_static
                .push(edge.lift.iter().map(|&(j, g)| g * b.u_static[j]).sum());
            b.lift_harm.push(
                b.u_harm
                    .iter()
                    .map(|uh| {
                        edge.lift.iter().fold((0.0, 0.0), |(r, i), &(j, g)| {
                            (r + g * uh[j].0, i + g * uh[j].1)
                        })
                    })
                    .collect(),
            );
            let harm = b.lift_harm.last().expect("pushed");
            let hp = |p: i32| {
                harm.iter()
                    .zip(omegas)
                    .map(|(&(r, i), w)| w.abs().powi(p) * r.hypot(i))
                    .sum::<f64>()
            };
            b.lift_h2.push(hp(2));
            b.lift_h4.push(hp(4));
        }
        Ok(b)
    }

    /// `e^{lambda_k tau}` into (re, im), four modes at a time
    /// ([`crate::linalg::cexp_scaled`], within 2 ulp of libm).
    pub fn exps(&self, tau: f64, re: &mut [f64], im: &mut [f64]) {
        let m = self.m;
        crate::linalg::cexp_scaled(&self.lam_re, &self.lam_im, tau, &mut re[..m], &mut im[..m]);
    }

    /// Particular solution of DOF row `j` of `z` (`j < n`: displacement,
    /// else velocity) with the shafts' phasors `ph`.
    fn particular(&self, j: usize, ph: &[(f64, f64)]) -> f64 {
        if j < self.n {
            let mut x = self.u_static[j];
            for (uh, &(c, s)) in self.u_harm.iter().zip(ph) {
                x += uh[j].0 * c - uh[j].1 * s;
            }
            x
        } else {
            let d = j - self.n;
            let mut x = 0.0;
            for ((uh, &(c, s)), w) in self.u_harm.iter().zip(ph).zip(&self.omegas) {
                x -= w * (uh[d].0 * s + uh[d].1 * c);
            }
            x
        }
    }

    /// Particular acceleration of DOF `d`.
    fn particular_acc(&self, d: usize, ph: &[(f64, f64)]) -> f64 {
        let mut x = 0.0;
        for ((uh, &(c, s)), w) in self.u_harm.iter().zip(ph).zip(&self.omegas) {
            x -= w * w * (uh[d].0 * c - uh[d].1 * s);
        }
        x
    }

    /// Lift of edge `e` and its rate for modal coefficients `c` (weighted)
    /// and `lc = lambda c`, with phasors `ph`.
    pub fn lift(&self, e: usize, c: (&[f64], &[f64]), ph: &[(f64, f64)]) -> f64 {
        let mut d = self.lift_static[e];
        for (&(hr, hi), &(cs, sn)) in self.lift_harm[e].iter().zip(ph) {
            d += hr * cs - hi * sn;
        }
        d + re_dot(&self.lift_re[e], &self.lift_im[e], c.0, c.1)
    }

    /// Rate of the lift of edge `e`; `lc` holds `lambda_k c_k`.
    pub fn lift_rate(&self, e: usize, lc: (&[f64], &[f64]), ph: &[(f64, f64)]) -> f64 {
        let mut d = 0.0;
        for ((&(hr, hi), &(cs, sn)), w) in self.lift_harm[e].iter().zip(ph).zip(&self.omegas) {
            d -= w * (hr * sn + hi * cs);
        }
        d + re_dot(&self.lift_re[e], &self.lift_im[e], lc.0, lc.1)
    }

    /// Lift rate of every edge into `out` for coefficients `c`; `lc`
    /// receives `lambda c`.
    fn lift_rates(
        &self,
        c: (&[f64], &[f64]),
        lc: (&mut [f64], &mut [f64]),
        ph: &[(f64, f64)],
        out: &mut [f64],
    ) {
        cmul(c.0, c.1, &self.lam_re, &self.lam_im, lc.0, lc.1);
        for (e, r) in out.iter_mut().enumerate() {
            *r = self.lift_rate(e, (&*lc.0, &*lc.1), ph);
        }
    }

    /// Displacement of DOF `d` for coefficients `c`.
    pub fn displacement(&self, d: usize, c: (&[f64], &[f64]), ph: &[(f64, f64)]) -> f64 {
        let r = d * self.m..(d + 1) * self.m;
        self.particular(d, ph) + re_dot(&self.v_re[r.clone()], &self.v_im[r], c.0, c.1)
    }

    /// Velocity of DOF `d` for coefficients `c`.
    pub fn velocity(&self, d: usize, c: (&[f64], &[f64]), ph: &[(f64, f64)]) -> f64 {
        let j = self.n + d;
        let r = j * self.m..(j + 1) * self.m;
        self.particular(j, ph) + re_dot(&self.v_re[r.clone()], &self.v_im[r], c.0, c.1)
    }

    /// Acceleration of DOF `d`, with `lc = lambda c`.
    pub fn acceleration(&self, d: usize, lc: (&[f64], &[f64]), ph: &[(f64, f64)]) -> f64 {
        let j = self.n + d;
        let r = j * self.m..(j + 1) * self.m;
        self.particular_acc(d, ph) + re_dot(&self.v_re[r.clone()], &self.v_im[r], lc.0, lc.1)
    }

    /// `out[d] = p(d) + Re(V[off + d, :] . c)` for each DOF `d` of `dofs`
    /// (`off` 0: displacements, `n`: velocities), four rows at a time:
    /// the values of [`Self::displacement`], [`Self::velocity`] and
    /// [`Self::acceleration`], bit for bit.
    fn expand_rows(
        &self,
        dofs: &[usize],
        off: usize,
        c: (&[f64], &[f64]),
        p: impl Fn(usize) -> f64,
        out: &mut [f64],
    ) {
        let m = self.m;
        let (vr, vi) = (&self.v_re, &self.v_im);
        // the last quad repeats its last row where `dofs` runs out: four
        // independent chains cost about what one does
        for q in dofs.chunks(4) {
            let pick = |i: usize| off + q[i.min(q.len() - 1)];
            let rows = [pick(0), pick(1), pick(2), pick(3)];
            let s = re_dots_rows((vr, vi), m, rows, c.0, c.1);
            for (&d, x) in q.iter().zip(s) {
                out[d] = p(d) + x;
            }
        }
    }

    /// Displacements of `du` into `u` and velocities of `dv` into `v`, the
    /// rows of both in one sequence of quads (each row's value is that of
    /// [`Self::displacement`] or [`Self::velocity`], bit for bit: a row's
    /// dot product does not depend on its neighbours).
    fn displacements_velocities(
        &self,
        (du, dv): (&[usize], &[usize]),
        c: (&[f64], &[f64]),
        ph: &[(f64, f64)],
        u: &mut [f64],
        v: &mut [f64],
    ) {
        let (n, m) = (self.n, self.m);
        let total = du.len() + dv.len();
        let row_of = |i: usize| {
            if i < du.len() {
                du[i]
            } else {
                n + dv[i - du.len()]
            }
        };
        let (vr, vi) = (&self.v_re, &self.v_im);
        let mut put = |j: usize, x: f64| {
            let val = self.particular(j, ph) + x;
            if j < n {
                u[j] = val;
            } else {
                v[j - n] = val;
            }
        };
        let mut i = 0;
        while i + 4 <= total {
            let q = [row_of(i), row_of(i + 1), row_of(i + 2), row_of(i + 3)];
            let s = re_dots_rows((vr, vi), m, q, c.0, c.1);
            q.iter().zip(s).for_each(|(&j, x)| put(j, x));
            i += 4;
        }
        // one or two pairs for the last rows
        while i < total {
            let q = [row_of(i), row_of((i + 1).min(total - 1))];
            let s = re_dots_rows((vr, vi), m, q, c.0, c.1);
            q.iter()
                .zip(s)
                .take(total - i)
                .for_each(|(&j, x)| put(j, x));
            i += 2;
        }
    }

    /// One plain step of the coefficients: `out = c e^{lambda dt}`, the
    /// product the step itself takes.
    pub(crate) fn advance(&self, c: (&[f64], &[f64]), out: (&mut [f64], &mut [f64])) {
        let m = self.m;
        cmul(
            &c.0[..m],
            &c.1[..m],
            &self.edt_re,
            &self.edt_im,
            &mut out.0[..m],
            &mut out.1[..m],
        );
    }

    /// The DOFs of `w` into `u`, `v`, `a` (`out`) for coefficients `c`
    /// and phasors `ph`; `lc` is scratch for `lambda c` (used only when `w`
    /// watches accelerations).
    pub(crate) fn expand_watched(
        &self,
        w: &Watch,
        c: (&[f64], &[f64]),
        ph: &[(f64, f64)],
        lc: (&mut [f64], &mut [f64]),
        out: (&mut [f64], &mut [f64], &mut [f64]),
    ) {
        let (u, v, a) = out;
        self.displacements_velocities((&w.u, &w.v), c, ph, u, v);
        if !w.a.is_empty() {
            let m = self.m;
            let (lr, li) = (&mut lc.0[..m], &mut lc.1[..m]);
            cmul(c.0, c.1, &self.lam_re, &self.lam_im, lr, li);
            self.accelerations(&w.a, (lr, li), ph, a);
        }
    }

    /// Accelerations of `dofs` into `a`, with `lc = lambda c`.
    fn accelerations(
        &self,
        dofs: &[usize],
        lc: (&[f64], &[f64]),
        ph: &[(f64, f64)],
        a: &mut [f64],
    ) {
        self.expand_rows(dofs, self.n, lc, |d| self.particular_acc(d, ph), a);
    }

    /// [`Self::lift`] of every edge into `out`, two edges at a time.
    fn lifts_into(&self, c: (&[f64], &[f64]), ph: &[(f64, f64)], out: &mut [f64]) {
        let base = |e: usize| {
            let mut d = self.lift_static[e];
            for (&(hr, hi), &(cs, sn)) in self.lift_harm[e].iter().zip(ph) {
                d += hr * cs - hi * sn;
            }
            d
        };
        let ne = out.len();
        let mut e = 0;
        while e + 2 <= ne {
            let s = re_dots(
                [&self.lift_re[e][..], &self.lift_re[e + 1][..]],
                [&self.lift_im[e][..], &self.lift_im[e + 1][..]],
                c.0,
                c.1,
            );
            out[e] = base(e) + s[0];
            out[e + 1] = base(e + 1) + s[1];
            e += 2;
        }
        if e < ne {
            out[e] = self.lift(e, c, ph);
        }
    }

    /// `c += W[:, n + d] dv`: a jump `dv` of the velocity of DOF `d`.
    pub fn add_velocity_kick(&self, d: usize, dv: f64, c_re: &mut [f64], c_im: &mut [f64]) {
        if let Some(i) = self.kick_dofs.iter().position(|&p| p == d) {
            let (wr, wi) = (&self.kick_re[i], &self.kick_im[i]);
            for (((cr, ci), &xr), &xi) in c_re.iter_mut().zip(c_im.iter_mut()).zip(wr).zip(wi) {
                *cr += xr * dv;
                *ci += xi * dv;
            }
            return;
        }
        let nn = 2 * self.n;
        let j = self.n + d;
        for k in 0..self.m {
            c_re[k] += self.w_re[k * nn + j] * dv;
            c_im[k] += self.w_im[k * nn + j] * dv;
        }
    }

    /// Projects the physical state (u, v) on the modes: `c = w V^-1 (z - z_p)`.
    pub fn project(
        &self,
        u: &[f64],
        v: &[f64],
        ph: &[(f64, f64)],
        zh: &mut Vec<f64>,
        c_re: &mut [f64],
        c_im: &mut [f64],
    ) {
        let n = self.n;
        zh.clear();
        zh.extend((0..n).map(|j| u[j] - self.particular(j, ph)));
        zh.extend((0..n).map(|j| v[j] - self.particular(n + j, ph)));
        mat_vec(&self.w_re, zh, &mut c_re[..self.m]);
        mat_vec(&self.w_im, zh, &mut c_im[..self.m]);
    }
}

fn modal_error(what: &str) -> SolverError {
    SolverError::Unsupported(format!(
        "solver.method = \"modal\": {what}; use solver.method = \"newmark\""
    ))
}

/// Scan points per step when locating a crossing on the exact path.
/// Bisections of a step allowed when looking for a crossing inside it
/// (down to `dt / 2^12`, 2.4 ns at the default step).
const INTERIOR_DEPTH: u32 = 12;

/// Bounds on the magnitude of an edge lift's second (`m2`, m/s^2) and
/// fourth (`m4`, m/s^4) time derivatives over one step: each mode adds
/// `|lambda_k|^p |g . psi_k| |c_k| max(1, |e^{lambda_k dt}|)` (with
/// `|c_k| <= |Re c_k| + |Im c_k|`), each unbalance harmonic
/// `Omega^p |g . U|`.
struct LiftBounds {
    m2: f64,
    m4: f64,
}

/// Minimum over `t` in [0, 1] of the cubic Hermite interpolant with values
/// `p0`, `p1` and (scaled) slopes `m0`, `m1` at the ends, and where it is.
fn hermite_min(p0: f64, m0: f64, p1: f64, m1: f64) -> (f64, f64) {
    let (a1, a2, a3) = (
        m0,
        -3.0 * p0 - 2.0 * m0 + 3.0 * p1 - m1,
        2.0 * p0 + m0 - 2.0 * p1 + m1,
    );
    let at = |t: f64| p0 + t * (a1 + t * (a2 + t * a3));
    let mut best = if p0 <= p1 { (p0, 0.0) } else { (p1, 1.0) };
    // roots of 3 a3 t^2 + 2 a2 t + a1
    let (qa, qb, qc) = (3.0 * a3, 2.0 * a2, a1);
    let mut roots = [f64::NAN; 2];
    if qa.abs() > 1e-300 {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc >= 0.0 {
            let sq = disc.sqrt();
            roots = [(-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa)];
        }
    } else if qb.abs() > 1e-300 {
        roots[0] = -qc / qb;
    }
    for t in roots {
        if t > 0.0 && t < 1.0 {
            let v = at(t);
            if v < best.0 {
                best = (v, t);
            }
        }
    }
    best
}

/// Longest time over which a margin `g >= 0` with rate `r` and
/// `|g''| <= m2` surely stays positive: the positive root of
/// `g + r s - m2 s^2 / 2`.
fn safe_time(g: f64, r: f64, m2: f64) -> f64 {
    if g < 0.0 {
        return 0.0;
    }
    if m2 <= 0.0 {
        return if r >= 0.0 { f64::INFINITY } else { g / -r };
    }
    (r + (r * r + 2.0 * m2 * g).sqrt()) / m2
}

const SCAN: usize = 8;

/// The DOFs an observer reads between events, by quantity.
#[derive(Clone, Debug, Default)]
pub struct Watch {
    /// DOFs whose displacement is read.
    pub u: Vec<usize>,
    /// DOFs whose velocity is read.
    pub v: Vec<usize>,
    /// DOFs whose acceleration is read.
    pub a: Vec<usize>,
    /// The observer never calls [`super::Integrator::lifts`] (it reads the
    /// edge lifts from DOFs it lists, or expands them itself from
    /// [`super::Integrator::modal_state`]): the displacements the edge
    /// lifts read are then followed only if listed.
    pub without_edge_lifts: bool,
}

impl Watch {
    /// These DOFs and the displacements the edge lifts of `model` read,
    /// each list sorted, without repeats or DOFs beyond the model's.
    pub fn with_edge_lifts(mut self, model: &Model) -> Self {
        for e in &model.edges {
            self.u.extend(e.lift.iter().map(|&(j, _)| j));
        }
        self.normalized(model)
    }

    /// These DOFs, each list sorted, without repeats or DOFs beyond the
    /// model's.
    fn normalized(mut self, model: &Model) -> Self {
        for d in [&mut self.u, &mut self.v, &mut self.a] {
            d.sort_unstable();
            d.dedup();
            d.retain(|&j| j < model.ndof);
        }
        self
    }
}

/// The modal method's state at one instant
/// ([`super::Integrator::modal_state`]):
/// what an observer needs to expand the DOFs it reads itself.
#[derive(Clone, Copy)]
pub struct ModalState<'a> {
    /// The contact state's modes and particular solution (shared: an
    /// observer on another thread may keep it).
    pub(crate) basis: &'a std::sync::Arc<ModalBasis>,
    /// Real parts of the weighted modal coefficients (`m`).
    pub c_re: &'a [f64],
    /// Imaginary parts of the coefficients.
    pub c_im: &'a [f64],
    /// `e^{i angle}` of each shaft at the instant.
    pub ph: &'a [(f64, f64)],
    /// Steps taken so far ([`super::Stats::steps`]).
    pub step: u64,
    /// Whether the last step was plain: the coefficients are those of the
    /// step before times `e^{lambda dt}` ([`ModalBasis::advance`]), same
    /// basis, no event; so an observer that holds them can advance them
    /// itself, bit for bit.
    pub plain: bool,
}

/// Change of basis between two contact states at an event (the state `z`
/// is continuous; its particular part changes).
struct Transfer {
    /// `[c_re; c_im]_to = T [c_re; c_im]_from`, `2 m_to x 2 m_from`, row-major.
    t: Vec<f64>,
    /// `W_to (z_p,from - z_p,to)`: static part, then per shaft the parts
    /// multiplying `cos angle` and `-sin angle` (m_to complex each, split).
    stat: (Vec<f64>, Vec<f64>),
    harm: Vec<[Vec<f64>; 4]>,
}

impl Transfer {
    fn build(from: &ModalBasis, to: &ModalBasis) -> Self {
        let nn = 2 * from.n;
        let (mf, mt) = (from.m, to.m);
        // R = [Re V, -Im V] (nn x 2 mf), then T = [W_re; W_im] R
        let mut r = vec![0.0; nn * 2 * mf];
        for j in 0..nn {
            for k in 0..mf {
                r[j * 2 * mf + k] = from.v_re[j * mf + k];
                r[j * 2 * mf + mf + k] = -from.v_im[j * mf + k];
            }
        }
        let mut t = vec![0.0; 2 * mt * 2 * mf];
        for (half, w) in [&to.w_re, &to.w_im].into_iter().enumerate() {
            for k in 0..mt {
                let row = &mut t[(half * mt + k) * 2 * mf..(half * mt + k + 1) * 2 * mf];
                for j in 0..nn {
                    let wkj = w[k * nn + j];
                    if wkj != 0.0 {
                        for (x, rr) in row.iter_mut().zip(&r[j * 2 * mf..(j + 1) * 2 * mf]) {
                            *x += wkj * rr;
                        }
                    }
                }
            }
        }
        let apply = |x: &[f64]| -> (Vec<f64>, Vec<f64>) {
            let re = (0..mt)
                .map(|k| real_dot(&to.w_re[k * nn..(k + 1) * nn], x))
                .collect();
            let im = (0..mt)
                .map(|k| real_dot(&to.w_im[k * nn..(k + 1) * nn], x))
                .collect();
            (re, im)
        };
        let n = from.n;
        let mut ds = vec![0.0; nn];
        for j in 0..n {
            ds[j] = from.u_static[j] - to.u_static[j];
        }
        let stat = apply(&ds);
        let mut harm = Vec::new();
        for (s, w) in from.omegas.iter().enumerate() {
            // dZ = [dU; i w dU]: real and imaginary parts
            let (mut zr, mut zi) = (vec![0.0; nn], vec![0.0; nn]);
            for j in 0..n {
                let (ur, ui) = (
                    from.u_harm[s][j].0 - to.u_harm[s][j].0,
                    from.u_harm[s][j].1 - to.u_harm[s][j].1,
                );
                zr[j] = ur;
                zi[j] = ui;
                zr[n + j] = -w * ui;
                zi[n + j] = w * ur;
            }
            let (a, b) = apply(&zr);
            let (c, d) = apply(&zi);
            harm.push([a, b, c, d]);
        }
        Transfer { t, stat, harm }
    }
}

/// `e^{i angle}` of each shaft, cached for the last time asked.
struct Phasors {
    t: f64,
    v: Vec<(f64, f64)>,
}

impl Phasors {
    fn at(&mut self, speeds: &super::SpeedProfile, t: f64) {
        if t != self.t {
            phasors(speeds, t, &mut self.v);
            self.t = t;
        }
    }
}

/// Most bases [`Prebuilt`] builds ahead: every state of two loose edges.
const PREBUILT_MAX: usize = 3;

/// A basis built on the helper thread, with its contact state.
type BuiltBasis = (Vec<Regime>, Result<ModalBasis, SolverError>);

/// Modal bases of contact states the run has not reached yet, built on a
/// helper thread while the solver runs ([`NewmarkParams::prebuild_bases`]).
///
/// A loose pedestal visits its edges' lifted states within the first
/// milliseconds of the run-in, and a basis (a 166 x 166 eigenproblem for
/// the reference rig) takes as long as some 30 000 modal steps: building
/// the likely ones beside the first saves most of that wait. A basis is
/// a pure function of the model, the regimes, the speeds and the step, so
/// one built here is the same bits as one built on the solver thread.
pub(super) struct Prebuilt {
    /// States queued on the helper, in its order, not received yet.
    queued: Vec<Vec<Regime>>,
    /// Bases received before they were wanted.
    ready: Vec<BuiltBasis>,
    rx: std::sync::mpsc::Receiver<BuiltBasis>,
}

impl Prebuilt {
    /// The states to build ahead of `first`: those whose edges are each in
    /// contact or lifted (the states a loose pedestal lives in; capped
    /// ones are rare), nearest first (fewest edges changed), at most
    /// [`PREBUILT_MAX`].
    fn candidates(first: &[Regime]) -> Vec<Vec<Regime>> {
        let ne = first.len();
        if ne == 0 || ne > 16 {
            return Vec::new();
        }
        let mut all: Vec<Vec<Regime>> = (0..1u32 << ne)
            .map(|bits| {
                (0..ne)
                    .map(|e| {
                        if bits >> e & 1 == 1 {
                            Regime::Lifted
                        } else {
                            Regime::Contact
                        }
                    })
                    .collect()
            })
            .filter(|r: &Vec<Regime>| r.as_slice() != first)
            .collect();
        let changed = |r: &Vec<Regime>| r.iter().zip(first).filter(|(a, b)| a != b).count();
        all.sort_by_key(changed);
        all.truncate(PREBUILT_MAX);
        all
    }

    /// Starts the helper on `list` (`None` if no thread can be had: the
    /// solver then builds every basis itself).
    fn start(model: Model, list: Vec<Vec<Regime>>, omegas: Vec<f64>, dt: f64) -> Option<Self> {
        let (tx, rx) = std::sync::mpsc::channel();
        let queued = list.clone();
        std::thread::Builder::new()
            .name("rotordaq-bases".into())
            .spawn(move || {
                for r in list {
                    let b = ModalBasis::build(&model, &r, &omegas, dt);
                    // the run ended (or no longer wants bases): stop
                    if tx.send((r, b)).is_err() {
                        break;
                    }
                }
            })
            .ok()?;
        Some(Self {
            queued,
            ready: Vec::new(),
            rx,
        })
    }

    /// The basis of `regimes` if the helper builds it, waiting for it if
    /// need be; `None` if it is not among the helper's (or the helper is
    /// gone).
    fn take(&mut self, regimes: &[Regime]) -> Option<Result<ModalBasis, SolverError>> {
        loop {
            if let Some(i) = self.ready.iter().position(|(r, _)| r.as_slice() == regimes) {
                return Some(self.ready.swap_remove(i).1);
            }
            if !self.queued.iter().any(|r| r.as_slice() == regimes) {
                return None;
            }
            let got = self.rx.recv().ok()?;
            self.queued.retain(|r| *r != got.0);
            self.ready.push(got);
        }
    }
}

/// Working state of a modal run.
pub(crate) struct ModalRun {
    /// Weighted modal coefficients in the current contact state's basis.
    c_re: Vec<f64>,
    c_im: Vec<f64>,
    /// Scratch: trial coefficients, exponentials, `lambda c`, products.
    t_re: Vec<f64>,
    t_im: Vec<f64>,
    e_re: Vec<f64>,
    e_im: Vec<f64>,
    l_re: Vec<f64>,
    l_im: Vec<f64>,
    s_re: Vec<f64>,
    s_im: Vec<f64>,
    zh: Vec<f64>,
    ph: Phasors,
    /// Edge lifts at the end of the last trial.
    lifts: Vec<f64>,
    /// Edge lifts and rates at `t` (valid while `start_ok`), and rates at
    /// the end of the last trial.
    start_lift: Vec<f64>,
    start_rate: Vec<f64>,
    end_rate: Vec<f64>,
    start_ok: bool,
    /// `start_rate` valid (with `start_ok`); `end_rate` computed this step.
    rates_ok: bool,
    end_rates_ok: bool,
    /// Bounds M2, M4 per edge from the coefficients after the last event:
    /// every `|c_k|` only decays between events (no growing mode), so they
    /// hold until the next one.
    m2: Vec<f64>,
    m4: Vec<f64>,
    bound_ok: bool,
    /// Scratch for the interior check: `|c_re| + |c_im|`, `c(tau)` and
    /// `lambda c(tau)`.
    cabs: Vec<f64>,
    q_re: Vec<f64>,
    q_im: Vec<f64>,
    ql_re: Vec<f64>,
    ql_im: Vec<f64>,
    /// DOFs kept up to date in `u`, `v`, `a` between events (None: all).
    watch: Option<Watch>,
    /// The DOFs an event expands: those the edge lifts read and the
    /// pedestals' Zy and theta, which an impact changes
    /// ([`Integrator::apply_event`]).
    event_dofs: Vec<usize>,
    /// Whether `u`, `v`, `a` hold the state at `t` (for the watched DOFs).
    expanded: bool,
    /// Whether the last step was one plain step: `c` multiplied by
    /// `e^{lambda dt}` of the same basis, nothing else (no event).
    plain: bool,
    transfers: std::collections::HashMap<(usize, usize), Transfer>,
}

impl ModalRun {
    /// Trial coefficients `t = c e^{lambda tau}` (the exponentials left in `e`).
    fn trial(&mut self, b: &ModalBasis, tau: f64) {
        let m = b.m;
        b.exps(tau, &mut self.e_re[..m], &mut self.e_im[..m]);
        cmul(
            &self.c_re[..m],
            &self.c_im[..m],
            &self.e_re[..m],
            &self.e_im[..m],
            &mut self.t_re[..m],
            &mut self.t_im[..m],
        );
    }
}

impl super::Integrator<'_> {
    /// Switches this integrator to modal stepping from its current state.
    pub(super) fn start_modal(&mut self) -> Result<(), SolverError> {
        if !self.speeds.is_constant() {
            return Err(SolverError::Unsupported(
                "solver.method = \"modal\" needs constant shaft speeds (the run has a speed ramp); use solver.method = \"newmark\"".into(),
            ));
        }
        let m_max = 2 * self.model.ndof;
        let z = || vec![0.0; m_max];
        // what the impact law reads and changes: the edge lifts' DOFs and
        // each pedestal's Zy and theta (not Zx)
        let mut event_dofs: Vec<usize> = self
            .model
            .pedestals
            .iter()
            .flat_map(|p| p.geometry.dof + 1..p.geometry.dof + 3)
            .collect();
        for e in &self.model.edges {
            event_dofs.extend(e.lift.iter().map(|&(j, _)| j));
        }
        event_dofs.sort_unstable();
        event_dofs.dedup();
        let mut mr = ModalRun {
            c_re: z(),
            c_im: z(),
            t_re: z(),
            t_im: z(),
            e_re: z(),
            e_im: z(),
            l_re: z(),
            l_im: z(),
            s_re: z(),
            s_im: z(),
            zh: Vec::with_capacity(m_max),
            ph: Phasors {
                t: f64::NAN,
                v: vec![(1.0, 0.0); self.speeds.shafts.len()],
            },
            lifts: vec![0.0; self.model.edges.len()],
            start_lift: vec![0.0; self.model.edges.len()],
            start_rate: vec![0.0; self.model.edges.len()],
            end_rate: vec![0.0; self.model.edges.len()],
            start_ok: false,
            rates_ok: false,
            end_rates_ok: false,
            m2: vec![0.0; self.model.edges.len()],
            m4: vec![0.0; self.model.edges.len()],
            bound_ok: false,
            cabs: z(),
            q_re: z(),
            q_im: z(),
            ql_re: z(),
            ql_im: z(),
            watch: None,
            event_dofs,
            expanded: true,
            plain: false,
            transfers: Default::default(),
        };
        if self.p.prebuild_bases {
            self.start_prebuild();
        }
        self.ensure_basis()?;
        self.project(&mut mr);
        self.modal = Some(Box::new(mr));
        Ok(())
    }

    /// Builds the current contact state's modal basis unless cached (or
    /// takes it from the helper thread, [`Prebuilt`]).
    fn ensure_basis(&mut self) -> Result<(), SolverError> {
        if self.states[self.cur].modal.is_none() {
            let regimes = &self.states[self.cur].regimes;
            let b = match self.prebuilt.as_mut().and_then(|p| p.take(regimes)) {
                Some(b) => b?,
                None => {
                    let omegas = self.speeds.omegas(self.t0);
                    ModalBasis::build(self.model, regimes, &omegas, self.p.dt)?
                }
            };
            self.stats.factorizations += 1;
            self.states[self.cur].modal = Some(std::sync::Arc::new(b));
        }
        Ok(())
    }

    /// Starts the helper thread of [`NewmarkParams::prebuild_bases`] on
    /// the contact states next to the current one.
    fn start_prebuild(&mut self) {
        let list = Prebuilt::candidates(&self.states[self.cur].regimes);
        if list.is_empty() {
            return;
        }
        let omegas = self.speeds.omegas(self.t0);
        self.prebuilt = Prebuilt::start(self.model.clone(), list, omegas, self.p.dt);
    }

    fn basis(&self) -> &ModalBasis {
        self.states[self.cur]
            .modal
            .as_deref()
            .expect("ensure_basis runs on every change of contact state")
    }

    /// `c` from the physical (u, v) at t.
    fn project(&self, mr: &mut ModalRun) {
        mr.start_ok = false;
        mr.bound_ok = false;
        let b = self.basis();
        mr.ph.at(&self.speeds, self.t);
        let m = b.m;
        b.project(
            &self.u,
            &self.v,
            &mr.ph.v,
            &mut mr.zh,
            &mut mr.c_re[..m],
            &mut mr.c_im[..m],
        );
    }

    /// Restricts the DOFs that `u`, `v` and `a` follow between events
    /// (`None`: all of them). Only the modal method uses this: expanding
    /// the modal state is its main cost when every DOF is observed. The
    /// displacements the edge lifts read are followed too, unless the
    /// observer says it never calls [`Self::lifts`]
    /// ([`Watch::without_edge_lifts`]).
    pub fn watch(&mut self, dofs: Option<Watch>) {
        let model = self.model;
        if let Some(mr) = self.modal.as_mut() {
            mr.watch = dofs.map(|w| {
                if w.without_edge_lifts {
                    w.normalized(model)
                } else {
                    w.with_edge_lifts(model)
                }
            });
        }
    }

    /// Brings `u`, `v` and `a` up to date at `t` (modal method: the watched
    /// DOFs; Newmark: always up to date).
    pub fn expand(&mut self) {
        let Some(mut mr) = self.modal.take() else {
            return;
        };
        if !mr.expanded {
            self.expand_into(&mut mr, false);
            mr.expanded = true;
        }
        self.modal = Some(mr);
    }

    /// Brings every DOF of `u`, `v` and `a` up to date at `t` (what an
    /// observer sees at its first step, whatever it watches).
    pub fn expand_all(&mut self) {
        let Some(mut mr) = self.modal.take() else {
            return;
        };
        self.expand_into(&mut mr, true);
        mr.expanded = true;
        self.modal = Some(mr);
    }

    /// Expands the watched DOFs (`all`: every DOF) into `u`, `v`, `a`.
    fn expand_into(&mut self, mr: &mut ModalRun, all: bool) {
        let b = self.states[self.cur]
            .modal
            .as_deref()
            .expect("basis of the current state");
        let m = b.m;
        mr.ph.at(&self.speeds, self.t);
        let c = (&mr.c_re[..m], &mr.c_im[..m]);
        let lc = (&mut mr.l_re[..m], &mut mr.l_im[..m]);
        match (&mr.watch, all) {
            (Some(w), false) => {
                let out = (&mut self.u[..], &mut self.v[..], &mut self.a[..]);
                b.expand_watched(w, c, &mr.ph.v, lc, out);
            }
            _ => {
                cmul(c.0, c.1, &b.lam_re, &b.lam_im, lc.0, lc.1);
                let lc = (&*lc.0, &*lc.1);
                for d in 0..self.model.ndof {
                    self.u[d] = b.displacement(d, c, &mr.ph.v);
                    self.v[d] = b.velocity(d, c, &mr.ph.v);
                    self.a[d] = b.acceleration(d, lc, &mr.ph.v);
                }
            }
        }
    }

    /// The modal method's state at `t` (`None` under Newmark, whose `u`,
    /// `v`, `a` are always current): the contact state's basis, the
    /// coefficients and the shaft phasors, from which an observer can
    /// expand DOFs it does not watch ([`Self::watch`]) exactly as
    /// [`Self::expand`] would, bit for bit. Call [`Self::expand`] after
    /// the step first (it brings the phasors to `t`).
    pub fn modal_state(&self) -> Option<ModalState<'_>> {
        let mr = self.modal.as_deref()?;
        let basis = self.states[self.cur]
            .modal
            .as_ref()
            .expect("ensure_basis runs on every change of contact state");
        debug_assert!(mr.ph.t == self.t, "phasors at t: call expand first");
        let m = basis.m;
        Some(ModalState {
            basis,
            c_re: &mr.c_re[..m],
            c_im: &mr.c_im[..m],
            ph: &mr.ph.v,
            step: self.stats.steps,
            plain: mr.plain,
        })
    }

    /// Violation beyond the boundary minus half the tolerance of edge `e`
    /// for coefficients `c` at time `t`, and (with `lc = lambda c`) its rate.
    fn crossing_value(
        &self,
        e: usize,
        upper: bool,
        c: (&[f64], &[f64]),
        lc: Option<(&[f64], &[f64])>,
        ph: &[(f64, f64)],
    ) -> (f64, f64) {
        let b = self.basis();
        let d = b.lift(e, c, ph);
        let r = lc.map_or(0.0, |lc| b.lift_rate(e, lc, ph));
        let (lo, hi) = self.model.edges[e]
            .law
            .bounds(self.states[self.cur].regimes[e]);
        if upper {
            (d - hi - 0.5 * EVENT_TOL, r)
        } else {
            (lo - d - 0.5 * EVENT_TOL, -r)
        }
    }

    /// `crossing_value` on the exact path at `tau` after `t`.
    fn crossing_at(&self, mr: &mut ModalRun, e: usize, upper: bool, tau: f64) -> (f64, f64) {
        let b = self.basis();
        let m = b.m;
        mr.trial(b, tau);
        cmul(
            &mr.t_re[..m],
            &mr.t_im[..m],
            &b.lam_re,
            &b.lam_im,
            &mut mr.l_re[..m],
            &mut mr.l_im[..m],
        );
        mr.ph.at(&self.speeds, self.t + tau);
        self.crossing_value(
            e,
            upper,
            (&mr.t_re[..m], &mr.t_im[..m]),
            Some((&mr.l_re[..m], &mr.l_im[..m])),
            &mr.ph.v,
        )
    }

    /// Lift of every edge at `t` into `start_lift` (unless still valid
    /// from the last step's end); the rates follow on demand
    /// (`start_rates`).
    fn start_lifts(&self, mr: &mut ModalRun) {
        if mr.start_ok {
            return;
        }
        let b = self.basis();
        let m = b.m;
        mr.ph.at(&self.speeds, self.t);
        b.lifts_into((&mr.c_re[..m], &mr.c_im[..m]), &mr.ph.v, &mut mr.start_lift);
        mr.start_ok = true;
        mr.rates_ok = false;
    }

    /// Lift rates of every edge at `t` into `start_rate`.
    fn start_rates(&self, mr: &mut ModalRun) {
        let b = self.basis();
        let m = b.m;
        mr.ph.at(&self.speeds, self.t);
        b.lift_rates(
            (&mr.c_re[..m], &mr.c_im[..m]),
            (&mut mr.ql_re[..m], &mut mr.ql_im[..m]),
            &mr.ph.v,
            &mut mr.start_rate,
        );
        mr.rates_ok = true;
    }

    /// Exact lift and lift rate of edge `e` at `tau` after `t` (leaves the
    /// trial coefficients `t_re`, `t_im` alone).
    fn lift_at(&self, mr: &mut ModalRun, e: usize, tau: f64) -> (f64, f64) {
        let b = self.basis();
        let m = b.m;
        b.exps(tau, &mut mr.e_re[..m], &mut mr.e_im[..m]);
        cmul(
            &mr.c_re[..m],
            &mr.c_im[..m],
            &mr.e_re[..m],
            &mr.e_im[..m],
            &mut mr.q_re[..m],
            &mut mr.q_im[..m],
        );
        cmul(
            &mr.q_re[..m],
            &mr.q_im[..m],
            &b.lam_re,
            &b.lam_im,
            &mut mr.ql_re[..m],
            &mut mr.ql_im[..m],
        );
        mr.ph.at(&self.speeds, self.t + tau);
        (
            b.lift(e, (&mr.q_re[..m], &mr.q_im[..m]), &mr.ph.v),
            b.lift_rate(e, (&mr.ql_re[..m], &mr.ql_im[..m]), &mr.ph.v),
        )
    }

    /// An edge that leaves its regime's interval inside `[0, h]` and is
    /// back in it at `h` (so that the end-of-step check does not see it):
    /// the edge, the side, and a time at which it is out. The lift's path
    /// inside the step is bounded without evaluating it: its cubic Hermite
    /// interpolant from the values and rates at both ends is within
    /// `M4 h^4 / 384` of it, and from each end it cannot move by more than
    /// `r s + M2 s^2 / 2` in time `s` (M2, M4: bounds on the second and
    /// fourth derivatives, [`LiftBounds`]). Only where these bounds admit
    /// a crossing is the exact path evaluated, with the step bisected at
    /// the interpolant's extremum; so a bounce and a landing inside one
    /// step are both found.
    fn interior_crossing(&mut self, mr: &mut ModalRun, h: f64) -> Option<(usize, bool, f64)> {
        self.start_lifts(mr);
        let m = self.basis().m;
        let ne = self.model.edges.len();
        if !mr.bound_ok {
            let b = self.basis();
            for k in 0..m {
                mr.cabs[k] = mr.c_re[k].abs() + mr.c_im[k].abs();
            }
            for e in 0..ne {
                mr.m2[e] = real_dot(&b.lift_a2[e][..m], &mr.cabs[..m]) + b.lift_h2[e];
                mr.m4[e] = real_dot(&b.lift_a4[e][..m], &mr.cabs[..m]) + b.lift_h4[e];
            }
            mr.bound_ok = !b.growing;
        }
        // from the values alone: a margin g with |g''| <= M2 stays above
        // min(g(0), g(h)) - M2 h^2 / 8 (linear interpolation's error)
        let quick = (0..ne).all(|e| {
            let (lo, hi) = self.model.edges[e]
                .law
                .bounds(self.states[self.cur].regimes[e]);
            let sag = mr.m2[e] * h * h / 8.0;
            let (d0, d1) = (mr.start_lift[e], mr.lifts[e]);
            (!lo.is_finite() || d0.min(d1) - lo + EVENT_TOL > sag)
                && (!hi.is_finite() || hi - d0.max(d1) + EVENT_TOL > sag)
        });
        mr.end_rates_ok = false;
        if quick {
            return None;
        }
        if !mr.rates_ok {
            self.start_rates(mr);
        }
        mr.ph.at(&self.speeds, self.t + h);
        self.basis().lift_rates(
            (&mr.t_re[..m], &mr.t_im[..m]),
            (&mut mr.ql_re[..m], &mut mr.ql_im[..m]),
            &mr.ph.v,
            &mut mr.end_rate,
        );
        mr.end_rates_ok = true;
        let mut found: Option<(usize, bool, f64)> = None;
        for e in 0..self.model.edges.len() {
            let bounds = LiftBounds {
                m2: mr.m2[e],
                m4: mr.m4[e],
            };
            let (lo, hi) = self.model.edges[e]
                .law
                .bounds(self.states[self.cur].regimes[e]);
            let (d0, r0, d1, r1) = (
                mr.start_lift[e],
                mr.start_rate[e],
                mr.lifts[e],
                mr.end_rate[e],
            );
            for upper in [false, true] {
                let bound = if upper { hi } else { lo };
                if !bound.is_finite() {
                    continue;
                }
                // margin g >= 0 inside (with the event tolerance), rate g'
                let sg = if upper { -1.0 } else { 1.0 };
                let g = |d: f64| sg * (d - bound) + EVENT_TOL;
                let ends = ((0.0, g(d0), sg * r0), (h, g(d1), sg * r1));
                let limit = found.map_or(h, |f| f.2);
                if let Some(s) = self.search_interior(mr, e, upper, bound, ends, &bounds, limit, 0)
                    && found.is_none_or(|f| s < f.2)
                {
                    found = Some((e, upper, s));
                }
            }
        }
        found
    }

    /// A point of `[a, b]` (given as `(time, margin, margin rate)` at both
    /// ends) where the margin of edge `e` to `bound` is negative, if the
    /// bounds admit one; recursive bisection (see `interior_crossing`).
    #[allow(clippy::too_many_arguments)]
    fn search_interior(
        &mut self,
        mr: &mut ModalRun,
        e: usize,
        upper: bool,
        bound: f64,
        ends: ((f64, f64, f64), (f64, f64, f64)),
        lb: &LiftBounds,
        limit: f64,
        depth: u32,
    ) -> Option<f64> {
        let ((a, ga, ra), (b, gb, rb)) = ends;
        let len = b - a;
        if len <= 0.0 || a >= limit {
            return None;
        }
        let (hmin, tmin) = hermite_min(ga, ra * len, gb, rb * len);
        if hmin - lb.m4 * len.powi(4) / 384.0 >= 0.0 {
            return None;
        }
        if safe_time(ga, ra, lb.m2) + safe_time(gb, -rb, lb.m2) >= len {
            return None;
        }
        if depth >= INTERIOR_DEPTH {
            self.stats.locate_fallbacks += 1;
            return None;
        }
        let s = a + tmin.clamp(0.05, 0.95) * len;
        let (d, r) = self.lift_at(mr, e, s);
        self.stats.event_solves += 1;
        let sg = if upper { -1.0 } else { 1.0 };
        let (g, rg) = (sg * (d - bound) + EVENT_TOL, sg * r);
        if g < 0.0 {
            return Some(s);
        }
        let mid = (s, g, rg);
        self.search_interior(
            mr,
            e,
            upper,
            bound,
            ((a, ga, ra), mid),
            lb,
            limit,
            depth + 1,
        )
        .or_else(|| {
            self.search_interior(
                mr,
                e,
                upper,
                bound,
                (mid, (b, gb, rb)),
                lb,
                limit,
                depth + 1,
            )
        })
    }

    /// Edges out of their interval for the trial coefficients (t_re, t_im)
    /// at time t1; the lifts go to `mr.lifts`.
    fn violations(&self, mr: &mut ModalRun, t1: f64, out: &mut Vec<(usize, bool)>) {
        out.clear();
        let b = self.basis();
        let m = b.m;
        mr.ph.at(&self.speeds, t1);
        b.lifts_into((&mr.t_re[..m], &mr.t_im[..m]), &mr.ph.v, &mut mr.lifts);
        for (e, edge) in self.model.edges.iter().enumerate() {
            let d = mr.lifts[e];
            let (lo, hi) = edge.law.bounds(self.states[self.cur].regimes[e]);
            if d - hi > EVENT_TOL {
                out.push((e, true));
            } else if lo - d > EVENT_TOL {
                out.push((e, false));
            }
        }
    }

    /// The earliest crossing in [0, h] of the violated edges `cands`: a scan
    /// on a grid of h / SCAN (by repeated multiplication with
    /// `e^{lambda h / SCAN}`), then Newton on the exact path inside the
    /// first bracket (regula falsi, Illinois, when Newton would leave it).
    fn locate_exact(
        &mut self,
        mr: &mut ModalRun,
        cands: &[(usize, bool)],
        h: f64,
    ) -> (usize, bool, f64, bool) {
        let m = self.basis().m;
        let step = h / SCAN as f64;
        let mut last_eval = f64::NAN;
        // f at 0
        mr.ph.at(&self.speeds, self.t);
        let mut fprev: Vec<f64> = cands
            .iter()
            .map(|&(e, up)| {
                self.crossing_value(e, up, (&mr.c_re[..m], &mr.c_im[..m]), None, &mr.ph.v)
                    .0
            })
            .collect();
        if let Some(i) = fprev.iter().position(|&f| f > 0.0) {
            return (cands[i].0, cands[i].1, 0.0, false);
        }
        {
            let b = self.basis();
            if (h - self.p.dt).abs() <= 1e-9 * self.p.dt {
                mr.e_re[..m].copy_from_slice(&b.e8_re);
                mr.e_im[..m].copy_from_slice(&b.e8_im);
            } else {
                b.exps(step, &mut mr.e_re[..m], &mut mr.e_im[..m]);
            }
        }
        mr.s_re[..m].copy_from_slice(&mr.c_re[..m]);
        mr.s_im[..m].copy_from_slice(&mr.c_im[..m]);
        let mut brackets: Vec<(usize, f64, f64, f64, f64)> = Vec::new();
        for j in 1..=SCAN {
            cmul(
                &mr.s_re[..m],
                &mr.s_im[..m],
                &mr.e_re[..m],
                &mr.e_im[..m],
                &mut mr.t_re[..m],
                &mut mr.t_im[..m],
            );
            std::mem::swap(&mut mr.s_re, &mut mr.t_re);
            std::mem::swap(&mut mr.s_im, &mut mr.t_im);
            let tb = if j == SCAN { h } else { j as f64 * step };
            let ta = (j - 1) as f64 * step;
            mr.ph.at(&self.speeds, self.t + tb);
            self.stats.event_solves += 1;
            for (i, &(e, up)) in cands.iter().enumerate() {
                let fb = self
                    .crossing_value(e, up, (&mr.s_re[..m], &mr.s_im[..m]), None, &mr.ph.v)
                    .0;
                if fb > 0.0 {
                    brackets.push((i, ta, fprev[i], tb, fb));
                }
                fprev[i] = fb;
            }
            if !brackets.is_empty() {
                break;
            }
        }
        let mut best: Option<(usize, bool, f64)> = None;
        for &(i, ta0, fa0, tb0, fb0) in &brackets {
            let (e, upper) = cands[i];
            let mut br = Bracket::new(ta0, fa0, tb0, fb0);
            let mut tau = ta0 - fa0 * (tb0 - ta0) / (fb0 - fa0);
            let mut found = None;
            let mut closest = (tb0, fb0);
            for _ in 0..60 {
                let (ft, slope) = self.crossing_at(mr, e, upper, tau);
                last_eval = tau;
                self.stats.event_solves += 1;
                if ft.abs() < 0.4 * EVENT_TOL {
                    found = Some(tau);
                    break;
                }
                if ft.abs() < closest.1.abs() {
                    closest = (tau, ft);
                }
                br.narrow(tau, ft);
                if br.tb - br.ta < 1e-15 * self.p.dt {
                    break;
                }
                tau = br.next(tau, ft, slope);
            }
            let tau = found.unwrap_or_else(|| {
                self.stats.locate_fallbacks += 1;
                if closest.1 <= 0.5 * EVENT_TOL {
                    closest.0
                } else {
                    br.ta
                }
            });
            if best.is_none_or(|b| tau < b.2) {
                best = Some((e, upper, tau));
            }
        }
        // no bracket: the scan missed the crossing between grid points
        // (not possible when the end is violated, kept for safety)
        match best {
            // t_re, t_im hold c(tau) when tau was the last point evaluated
            Some((e, up, tau)) => (e, up, tau, tau == last_eval),
            None => (cands[0].0, cands[0].1, h, false),
        }
    }

    /// One step of the modal method, with every event inside it.
    pub(super) fn step_modal(&mut self) -> Result<(), SolverError> {
        let mut mr = self.modal.take().expect("modal run");
        let r = self.step_modal_with(&mut mr);
        self.modal = Some(mr);
        r
    }

    /// Applies the event of edge `e` at `t`: the impact law or regime switch
    /// on the pedestal DOFs, then the change of basis.
    fn modal_event(&mut self, mr: &mut ModalRun, e: usize, upper: bool) -> Result<(), SolverError> {
        mr.start_ok = false;
        mr.bound_ok = false;
        {
            let b = self.states[self.cur].modal.as_deref().expect("basis");
            let m = b.m;
            mr.ph.at(&self.speeds, self.t);
            let c = (&mr.c_re[..m], &mr.c_im[..m]);
            let pd = &mr.event_dofs;
            b.displacements_velocities((pd, pd), c, &mr.ph.v, &mut self.u, &mut self.v);
        }
        let before: Vec<f64> = mr.event_dofs.iter().map(|&d| self.v[d]).collect();
        let old = self.cur;
        self.apply_event(e, upper);
        // an impact changes pedestal velocities: c += W[:, n + d] dv
        {
            let b = self.states[old].modal.as_deref().expect("basis");
            for (&d, v0) in mr.event_dofs.iter().zip(&before) {
                let dv = self.v[d] - v0;
                if dv != 0.0 {
                    b.add_velocity_kick(d, dv, &mut mr.c_re, &mut mr.c_im);
                }
            }
        }
        if self.cur != old {
            self.ensure_basis()?;
            let new = self.cur;
            let from = self.states[old].modal.as_deref().expect("basis");
            let to = self.states[new].modal.as_deref().expect("basis");
            let tr = mr
                .transfers
                .entry((old, new))
                .or_insert_with(|| Transfer::build(from, to));
            let (mf, mt) = (from.m, to.m);
            mr.zh.clear();
            mr.zh.extend_from_slice(&mr.c_re[..mf]);
            mr.zh.extend_from_slice(&mr.c_im[..mf]);
            mr.s_re.resize(2 * mt.max(mf), 0.0);
            mat_vec(&tr.t, &mr.zh, &mut mr.s_re[..2 * mt]);
            mr.c_re[..mt].copy_from_slice(&mr.s_re[..mt]);
            mr.c_im[..mt].copy_from_slice(&mr.s_re[mt..2 * mt]);
            for k in 0..mt {
                mr.c_re[k] += tr.stat.0[k];
                mr.c_im[k] += tr.stat.1[k];
            }
            for (hs, &(cs, sn)) in tr.harm.iter().zip(&mr.ph.v) {
                // W Re(dZ e^{i angle}) = W Re(dZ) cos - W Im(dZ) sin
                for k in 0..mt {
                    mr.c_re[k] += hs[0][k] * cs - hs[2][k] * sn;
                    mr.c_im[k] += hs[1][k] * cs - hs[3][k] * sn;
                }
            }
        }
        Ok(())
    }

    fn step_modal_with(&mut self, mr: &mut ModalRun) -> Result<(), SolverError> {
        let dt = self.p.dt;
        let t_end = self.t0 + (self.stats.steps + 1) as f64 * dt;
        let mut events = 0;
        let mut cands = Vec::new();
        let mut lifts_fresh = false;
        let tiny = super::time_floor(dt, t_end);
        let mut whole;
        mr.plain = false;
        loop {
            let h = t_end - self.t;
            if h <= tiny {
                break;
            }
            {
                let b = self.basis();
                let m = b.m;
                whole = (h - dt).abs() <= 1e-9 * dt;
                if whole {
                    cmul(
                        &mr.c_re[..m],
                        &mr.c_im[..m],
                        &b.edt_re,
                        &b.edt_im,
                        &mut mr.t_re[..m],
                        &mut mr.t_im[..m],
                    );
                } else {
                    mr.trial(b, h);
                }
            }
            self.violations(mr, t_end, &mut cands);
            let mut h_loc = h;
            if cands.is_empty() {
                match self.interior_crossing(mr, h) {
                    None => {
                        std::mem::swap(&mut mr.c_re, &mut mr.t_re);
                        std::mem::swap(&mut mr.c_im, &mut mr.t_im);
                        mr.plain = whole && events == 0;
                        self.t = t_end;
                        lifts_fresh = true;
                        mr.start_lift.copy_from_slice(&mr.lifts);
                        if mr.end_rates_ok {
                            mr.start_rate.copy_from_slice(&mr.end_rate);
                        }
                        mr.rates_ok = mr.end_rates_ok;
                        mr.start_ok = true;
                        break;
                    }
                    // the edge left its interval and came back inside the
                    // step: locate the first crossing before `s`
                    Some((e, up, s)) => {
                        self.stats.interior_events += 1;
                        cands.push((e, up));
                        h_loc = s;
                    }
                }
            }
            let (e, upper, tau, held) = self.locate_exact(mr, &cands, h_loc);
            // advance to the crossing
            if !held {
                mr.trial(self.basis(), tau);
            }
            std::mem::swap(&mut mr.c_re, &mut mr.t_re);
            std::mem::swap(&mut mr.c_im, &mut mr.t_im);
            self.t += tau;
            self.modal_event(mr, e, upper)?;
            events += 1;
            if events > 200 {
                return Err(SolverError::Chatter { t: self.t });
            }
        }
        self.t = t_end;
        self.stats.steps += 1;
        mr.expanded = false;
        if !lifts_fresh {
            let b = self.basis();
            let m = b.m;
            mr.ph.at(&self.speeds, self.t);
            b.lifts_into((&mr.c_re[..m], &mr.c_im[..m]), &mr.ph.v, &mut mr.lifts);
        }
        let mut finite = true;
        for (e, &d) in mr.lifts.iter().enumerate() {
            finite &= d.is_finite();
            if d > self.max_lift[e] {
                self.max_lift[e] = d;
            }
        }
        if !finite || self.stats.steps.is_multiple_of(1024) {
            self.expand_into(mr, true);
            mr.expanded = true;
            self.check_finite()?;
        }
        Ok(())
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    /// The cached change of basis between two contact states equals
    /// expanding the state in the first and projecting it on the second.
    #[test]
    fn transfer_equals_expand_and_project() {
        let loaded = crate::config::LoadedRun::embedded("paper_case1_loose.toml").unwrap();
        let model = Model::build(&loaded.rig, loaded.run.fault.as_ref()).unwrap();
        let contact: Vec<Regime> = model.edges.iter().map(|e| e.law.regime_of(0.0)).collect();
        let mut lifted = contact.clone();
        let e = lifted.len() - 1;
        lifted[e] = Regime::Lifted;
        assert_ne!(contact, lifted);
        let speeds = crate::solver::SpeedProfile::from_run(&loaded.run, &model);
        let w = speeds.omegas(0.0);
        let from = ModalBasis::build(&model, &contact, &w, 1e-5).unwrap();
        let to = ModalBasis::build(&model, &lifted, &w, 1e-5).unwrap();
        let tr = Transfer::build(&from, &to);
        // a physical state: static + harmonic + some free motion
        let n = model.ndof;
        let ph = [(0.3f64.cos(), 0.3f64.sin()), (1.1f64.cos(), 1.1f64.sin())];
        let u: Vec<f64> = (0..n)
            .map(|j| from.particular(j, &ph) + 1e-6 * (j as f64 * 0.7).sin())
            .collect();
        let v: Vec<f64> = (0..n)
            .map(|j| from.particular(n + j, &ph) + 1e-3 * (j as f64 * 1.3).cos())
            .collect();
        let (mut cr, mut ci) = (vec![0.0; from.m], vec![0.0; from.m]);
        let mut zh = Vec::new();
        from.project(&u, &v, &ph, &mut zh, &mut cr, &mut ci);
        // the projection reproduces the state
        for j in 0..n {
            let x = from.displacement(j, (&cr, &ci), &ph);
            assert!(
                (x - u[j]).abs() < 1e-9 * 1e-6 + 1e-12 * u[j].abs().max(1e-6),
                "dof {j}: {x:e} vs {:e}",
                u[j]
            );
        }
        let (mut dr, mut di) = (vec![0.0; to.m], vec![0.0; to.m]);
        to.project(&u, &v, &ph, &mut zh, &mut dr, &mut di);
        let x: Vec<f64> = cr.iter().chain(&ci).copied().collect();
        let mut y = vec![0.0; 2 * to.m];
        mat_vec(&tr.t, &x, &mut y);
        let scale = dr.iter().chain(&di).fold(0.0f64, |m, c| m.max(c.abs()));
        for k in 0..to.m {
            let mut re = y[k] + tr.stat.0[k];
            let mut im = y[to.m + k] + tr.stat.1[k];
            for (hs, &(cs, sn)) in tr.harm.iter().zip(&ph) {
                re += hs[0][k] * cs - hs[2][k] * sn;
                im += hs[1][k] * cs - hs[3][k] * sn;
            }
            assert!(
                (re - dr[k]).abs() < 1e-8 * scale,
                "mode {k}: {re:e} vs {:e}",
                dr[k]
            );
            assert!(
                (im - di[k]).abs() < 1e-8 * scale,
                "mode {k}: {im:e} vs {:e}",
                di[k]
            );
        }
    }
}

#[cfg(test)]
mod relay_contract {
    use super::*;
    use crate::config::Method;
    use crate::solver::{Integrator, NewmarkParams, SpeedProfile};

    /// What the recording thread relies on (`src/pipeline/relay.rs`): after
    /// a plain step the coefficients are the previous ones advanced by
    /// `ModalBasis::advance`, bit for bit, in the same basis; and expanding
    /// DOFs from `modal_state` gives what `expand` gives, bit for bit.
    #[test]
    fn plain_steps_advance_and_modal_state_expands_bit_for_bit() {
        let l = crate::config::LoadedRun::embedded("paper_case1_loose.toml").unwrap();
        let model = Model::build(&l.rig, l.run.fault.as_ref()).unwrap();
        let speeds = SpeedProfile::from_run(&l.run, &model);
        let (u, v, regimes) =
            crate::solver::transient::initial_state(&model, &speeds, l.run.solver.start, 0.0)
                .unwrap();
        let p = NewmarkParams {
            method: Method::Modal,
            dt: 1e-5,
            ..NewmarkParams::default()
        };
        let mut it = Integrator::new(&model, speeds, p, 0.0, u, v, regimes).unwrap();
        // the integrator follows the edge lifts only; DOFs 64 (node 13 x)
        // and 73 (pedestal Zy) and the velocity of 73 come from modal_state
        it.watch(Some(Watch::default()));
        let w = Watch {
            u: vec![64, 73],
            v: vec![73],
            ..Watch::default()
        };
        let (mut plain, mut other) = (0, 0);
        it.expand();
        let prev = |ms: &ModalState| {
            let b: &ModalBasis = ms.basis;
            (ms.c_re.to_vec(), ms.c_im.to_vec(), b as *const ModalBasis)
        };
        let mut last = prev(&it.modal_state().expect("modal method"));
        for _ in 0..20_000 {
            it.step().unwrap();
            it.expand();
            let ms = it.modal_state().expect("modal method");
            let basis: &ModalBasis = ms.basis;
            if ms.plain {
                let (pr, pi, pb) = &last;
                assert!(std::ptr::eq(*pb, basis), "a plain step keeps the basis");
                let m = basis.m;
                let (mut ar, mut ai) = (vec![0.0; m], vec![0.0; m]);
                basis.advance((pr, pi), (&mut ar, &mut ai));
                assert!(ar == ms.c_re && ai == ms.c_im, "step {}", ms.step);
                plain += 1;
            } else {
                other += 1;
            }
            let n = model.ndof;
            let (mut uu, mut vv, mut aa) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            let (mut lr, mut li) = (vec![0.0; basis.m], vec![0.0; basis.m]);
            let out = (&mut uu[..], &mut vv[..], &mut aa[..]);
            basis.expand_watched(&w, (ms.c_re, ms.c_im), ms.ph, (&mut lr, &mut li), out);
            let (x, y, z) = (uu[64], uu[73], vv[73]);
            last = prev(&ms);
            // what `expand_all` computes, and the integrator's own lift row
            let c = (ms.c_re, ms.c_im);
            let full = (
                basis.displacement(64, c, ms.ph),
                basis.displacement(73, c, ms.ph),
                basis.velocity(73, c, ms.ph),
            );
            assert_eq!((x, y, z), full, "step {}", ms.step);
            assert_eq!(y, it.u[73], "step {}", ms.step);
        }
        // the loose pedestal bounces: both kinds occur, plain ones most
        assert!(
            other > 20 && plain > 10 * other,
            "{plain} plain, {other} other"
        );
    }
}

#[cfg(test)]
mod prebuild {
    use super::*;
    use crate::config::Method;
    use crate::solver::{Integrator, NewmarkParams, SpeedProfile};

    /// Two loose edges starting (contact, lifted): the two states one edge
    /// away first, then the one both edges away.
    #[test]
    fn candidates_are_the_nearest_contact_lifted_states() {
        use Regime::{Capped, Contact, Lifted};
        assert_eq!(
            Prebuilt::candidates(&[Contact, Lifted]),
            vec![
                vec![Contact, Contact],
                vec![Lifted, Lifted],
                vec![Lifted, Contact]
            ]
        );
        // from a capped edge: its lifted and contact states, nearest first
        let c = Prebuilt::candidates(&[Capped]);
        assert_eq!(c, vec![vec![Contact], vec![Lifted]]);
        // four edges: three of the four single changes
        let c = Prebuilt::candidates(&[Contact; 4]);
        assert_eq!(c.len(), PREBUILT_MAX);
        assert!(
            c.iter()
                .all(|r| r.iter().filter(|&&x| x == Lifted).count() == 1)
        );
        assert!(Prebuilt::candidates(&[]).is_empty());
    }

    /// The loose pedestal of paper case 1 visits all four states of its two
    /// edges in the first 0.25 s of its run-in: with the bases built on the helper thread
    /// the run is the same bit for bit, and counts the same builds.
    #[test]
    fn prebuilt_bases_give_the_same_run_bit_for_bit() {
        let l = crate::config::LoadedRun::embedded("paper_case1_loose.toml").unwrap();
        let model = Model::build(&l.rig, l.run.fault.as_ref()).unwrap();
        let run = |prebuild_bases: bool| {
            let speeds = SpeedProfile::from_run(&l.run, &model);
            let (u, v, regimes) =
                crate::solver::transient::initial_state(&model, &speeds, l.run.solver.start, -1.0)
                    .unwrap();
            let p = NewmarkParams {
                method: Method::Modal,
                dt: 1e-5,
                prebuild_bases,
                ..NewmarkParams::default()
            };
            let mut it = Integrator::new(&model, speeds, p, -1.0, u, v, regimes).unwrap();
            assert_eq!(it.prebuilt.is_some(), prebuild_bases);
            let mut trace = Vec::new();
            for _ in 0..25_000 {
                it.step().unwrap();
                trace.push(it.u[73].to_bits());
            }
            it.expand();
            trace.extend(it.u.iter().map(|x| x.to_bits()));
            (trace, it.stats.factorizations, it.states.len())
        };
        let (plain, ahead) = (run(false), run(true));
        assert_eq!(plain.2, 4, "the run visits every state of two edges");
        assert_eq!(plain.1, 4);
        assert_eq!(plain, ahead);
    }
}

#[cfg(test)]
mod kernels {
    #[test]
    fn kernels_match_baseline_bitwise() {
        let n = 91;
        let v = |k: f64| -> Vec<f64> {
            (0..n)
                .map(|i| ((i as f64 + k) * 0.731).sin() * 1e-3)
                .collect()
        };
        let (a, b, c, d) = (v(0.1), v(1.7), v(2.3), v(3.9));
        for len in [0, 3, 8, 17, 84, 91] {
            let x = super::re_dot(&a[..len], &b, &c, &d);
            let y = super::re_dot_impl(&a[..len], &b, &c, &d);
            assert_eq!(x.to_bits(), y.to_bits(), "re_dot, length {len}");
            let x = super::real_dot(&a[..len], &c);
            let y = super::real_dot_impl(&a[..len], &c);
            assert_eq!(x.to_bits(), y.to_bits(), "real_dot, length {len}");
            let rows: Vec<f64> = (0..7 * len).map(|i| (i as f64 * 0.37).cos()).collect();
            let mut y = vec![0.0; 7];
            super::mat_vec(&rows, &c[..len], &mut y);
            for (r, yr) in y.iter().enumerate() {
                let z = super::real_dot_impl(&rows[r * len..(r + 1) * len], &c[..len]);
                assert_eq!(yr.to_bits(), z.to_bits(), "mat_vec row {r}, length {len}");
            }
            let (mut o1, mut o2, mut o3, mut o4) = (
                vec![0.0; len],
                vec![0.0; len],
                vec![0.0; len],
                vec![0.0; len],
            );
            super::cmul(&a[..len], &b, &c, &d, &mut o1, &mut o2);
            super::cmul_impl(&a[..len], &b, &c, &d, &mut o3, &mut o4);
            assert_eq!(o1, o3);
            assert_eq!(o2, o4);
        }
    }

    #[test]
    #[ignore]
    fn re_dot_speed() {
        let n = 84;
        let a: Vec<f64> = (0..n).map(|i| i as f64 * 0.1).collect();
        let b: Vec<f64> = (0..n).map(|i| 1.0 / (1.0 + i as f64)).collect();
        let t = std::time::Instant::now();
        let mut s = 0.0;
        for i in 0..1_000_000 {
            let a = std::hint::black_box(&a);
            s += super::re_dot(a, &b, &b, a) * (i as f64);
        }
        eprintln!(
            "re_dot: {:.1} ns per call ({s})",
            t.elapsed().as_nanos() as f64 / 1e6
        );
        let t = std::time::Instant::now();
        for i in 0..1_000_000 {
            let a = std::hint::black_box(&a);
            s += super::re_dot_impl(a, &b, &b, a) * (i as f64);
        }
        eprintln!(
            "re_dot_impl: {:.1} ns per call ({s})",
            t.elapsed().as_nanos() as f64 / 1e6
        );
    }
}
