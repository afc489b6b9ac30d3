//! `e^{z}` of many complex `z` at once: the modal method's exponentials.
//!
//! The piecewise-exact modal stepping evaluates `e^{lambda_k tau}` for
//! every mode at each Newton iterate of a contact event; libm's `exp` and
//! `sincos` one mode at a time were about a tenth of a run. These kernels
//! evaluate four modes per AVX2 instruction with FMA:
//!
//! - `exp(x)`: `x = n ln2 + r`, `|r| <= ln2 / 2` (Cody-Waite, two-part
//!   `ln2`), Taylor series to `r^13` (truncation below 4e-18 relative),
//!   then `2^n` set in the exponent bits;
//! - `sin, cos(y)`: `y = q pi/2 + r`, `|r| <= pi/4` (three-part `pi/2`),
//!   Taylor series to `r^17` and `r^18` (truncation below 1e-19), then the
//!   quadrant `q mod 4` by swapping and negating.
//!
//! Both are within 2 ulp of the correctly rounded values where used (tested
//! against libm). Arguments outside `|x| <= 700`, `|y| <= 1e5` or not
//! finite go to libm. The baseline (no AVX2 or FMA, or
//! `ROTORDAQ_NO_SIMD=1`) runs the same operations in the same order with
//! `f64::mul_add`, so both give the same bits on every machine.

/// Arguments of `exp` the polynomial path takes; beyond, libm.
const EXP_MAX: f64 = 700.0;
/// Arguments of `sin`/`cos` the polynomial path takes; beyond, libm.
const TRIG_MAX: f64 = 1e5;
const LOG2E: f64 = std::f64::consts::LOG2_E;
const LN2_HI: f64 = std::f64::consts::LN_2;
/// `ln 2 - LN2_HI`.
const LN2_LO: f64 = 2.319_046_813_846_299_6e-17;
const FRAC_2_PI: f64 = std::f64::consts::FRAC_2_PI;
/// `pi / 2` in three parts: `PIO2_1 + PIO2_2 + PIO2_3` to about 160 bits.
const PIO2_1: f64 = std::f64::consts::FRAC_PI_2;
const PIO2_2: f64 = 6.123_233_995_736_766e-17;
const PIO2_3: f64 = -1.497_384_904_859_169_8e-33;

/// `1 / k!` for the exp series, highest first (k = 13 down to 2).
const EXP_C: [f64; 12] = [
    1.0 / 6_227_020_800.0,
    1.0 / 479_001_600.0,
    1.0 / 39_916_800.0,
    1.0 / 3_628_800.0,
    1.0 / 362_880.0,
    1.0 / 40_320.0,
    1.0 / 5_040.0,
    1.0 / 720.0,
    1.0 / 120.0,
    1.0 / 24.0,
    1.0 / 6.0,
    0.5,
];
/// `(-1)^j / (2j + 1)!` for sin, j = 8 down to 1.
const SIN_C: [f64; 8] = [
    1.0 / 355_687_428_096_000.0,
    -1.0 / 1_307_674_368_000.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 39_916_800.0,
    1.0 / 362_880.0,
    -1.0 / 5_040.0,
    1.0 / 120.0,
    -1.0 / 6.0,
];
/// `(-1)^j / (2j)!` for cos, j = 9 down to 2.
const COS_C: [f64; 8] = [
    -1.0 / 6_402_373_705_728_000.0,
    1.0 / 20_922_789_888_000.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 479_001_600.0,
    -1.0 / 3_628_800.0,
    1.0 / 40_320.0,
    -1.0 / 720.0,
    1.0 / 24.0,
];

/// Whether `(x, y)` takes the polynomial path.
#[inline(always)]
fn in_range(x: f64, y: f64) -> bool {
    x.abs() <= EXP_MAX && y.abs() <= TRIG_MAX
}

/// `e^{x} (cos y, sin y)` on the polynomial path (`in_range(x, y)`).
#[inline(always)]
fn cexp_poly(x: f64, y: f64) -> (f64, f64) {
    // exp
    let n = (x * LOG2E).round_ties_even();
    let r = (-n).mul_add(LN2_HI, x);
    let r = (-n).mul_add(LN2_LO, r);
    let mut p = EXP_C[0];
    for &c in &EXP_C[1..] {
        p = p.mul_add(r, c);
    }
    let p = p.mul_add(r, 1.0).mul_add(r, 1.0);
    let scale = f64::from_bits(((n as i64 + 1023) as u64) << 52);
    let mag = p * scale;
    // sin, cos
    let q = (y * FRAC_2_PI).round_ties_even();
    let r = (-q).mul_add(PIO2_1, y);
    let r = (-q).mul_add(PIO2_2, r);
    let r = (-q).mul_add(PIO2_3, r);
    let r2 = r * r;
    let mut s = SIN_C[0];
    for &c in &SIN_C[1..] {
        s = s.mul_add(r2, c);
    }
    let s = (s * r2).mul_add(r, r);
    let mut c = COS_C[0];
    for &k in &COS_C[1..] {
        c = c.mul_add(r2, k);
    }
    let c = c.mul_add(r2, -0.5).mul_add(r2, 1.0);
    let j = q - 4.0 * (q * 0.25).floor();
    let (sn, cs) = if j == 0.0 {
        (s, c)
    } else if j == 1.0 {
        (c, -s)
    } else if j == 2.0 {
        (-s, -c)
    } else {
        (-c, s)
    };
    (mag * cs, mag * sn)
}

/// `e^{x} (cos y, sin y)`, libm outside the polynomial's range.
#[inline(always)]
fn cexp_one(x: f64, y: f64) -> (f64, f64) {
    if in_range(x, y) {
        cexp_poly(x, y)
    } else {
        let mag = x.exp();
        let (sn, cs) = y.sin_cos();
        (mag * cs, mag * sn)
    }
}

fn cexp_scale_base(a_re: &[f64], a_im: &[f64], tau: f64, re: &mut [f64], im: &mut [f64]) {
    for k in 0..re.len() {
        (re[k], im[k]) = cexp_one(a_re[k] * tau, a_im[k] * tau);
    }
}

/// Whether the AVX2 + FMA kernels run (x86-64 with both, and no
/// `ROTORDAQ_NO_SIMD`); the baseline gives the same bits.
pub fn avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        simd::on()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// `(re_k, im_k) = e^{(a_re_k + i a_im_k) tau}` for `k < re.len()`.
pub fn cexp_scaled(a_re: &[f64], a_im: &[f64], tau: f64, re: &mut [f64], im: &mut [f64]) {
    let n = re.len();
    let (a_re, a_im, im) = (&a_re[..n], &a_im[..n], &mut im[..n]);
    #[cfg(target_arch = "x86_64")]
    if avx2_fma() {
        // SAFETY: AVX2 and FMA are present (checked at run time).
        return unsafe { simd::cexp_scaled(a_re, a_im, tau, re, im) };
    }
    cexp_scale_base(a_re, a_im, tau, re, im)
}

#[cfg(target_arch = "x86_64")]
mod simd {
    use super::*;
    use std::arch::x86_64::*;
    use std::sync::OnceLock;

    pub fn on() -> bool {
        static ON: OnceLock<bool> = OnceLock::new();
        *ON.get_or_init(|| crate::linalg::avx2() && is_x86_feature_detected!("fma"))
    }

    /// Four lanes of `cexp_poly`, the same operations in the same order.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn poly4(x: __m256d, y: __m256d) -> (__m256d, __m256d) {
        const NEAREST: i32 = _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC;
        let sign = _mm256_set1_pd(-0.0);
        // exp
        let n = _mm256_round_pd::<NEAREST>(_mm256_mul_pd(x, _mm256_set1_pd(LOG2E)));
        let nn = _mm256_xor_pd(n, sign); // -n, as the baseline
        let r = _mm256_fmadd_pd(nn, _mm256_set1_pd(LN2_HI), x);
        let r = _mm256_fmadd_pd(nn, _mm256_set1_pd(LN2_LO), r);
        let mut p = _mm256_set1_pd(EXP_C[0]);
        for &c in &EXP_C[1..] {
            p = _mm256_fmadd_pd(p, r, _mm256_set1_pd(c));
        }
        let p = _mm256_fmadd_pd(
            _mm256_fmadd_pd(p, r, _mm256_set1_pd(1.0)),
            r,
            _mm256_set1_pd(1.0),
        );
        // 2^n: n + 1023 in the exponent field (|n| <= 1010 here)
        let ni = _mm256_cvtpd_epi32(n);
        let e = _mm256_slli_epi64::<52>(_mm256_add_epi64(
            _mm256_cvtepi32_epi64(ni),
            _mm256_set1_epi64x(1023),
        ));
        let mag = _mm256_mul_pd(p, _mm256_castsi256_pd(e));
        // sin, cos
        let q = _mm256_round_pd::<NEAREST>(_mm256_mul_pd(y, _mm256_set1_pd(FRAC_2_PI)));
        let nq = _mm256_xor_pd(q, sign);
        let r = _mm256_fmadd_pd(nq, _mm256_set1_pd(PIO2_1), y);
        let r = _mm256_fmadd_pd(nq, _mm256_set1_pd(PIO2_2), r);
        let r = _mm256_fmadd_pd(nq, _mm256_set1_pd(PIO2_3), r);
        let r2 = _mm256_mul_pd(r, r);
        let mut s = _mm256_set1_pd(SIN_C[0]);
        for &c in &SIN_C[1..] {
            s = _mm256_fmadd_pd(s, r2, _mm256_set1_pd(c));
        }
        let s = _mm256_fmadd_pd(_mm256_mul_pd(s, r2), r, r);
        let mut c = _mm256_set1_pd(COS_C[0]);
        for &k in &COS_C[1..] {
            c = _mm256_fmadd_pd(c, r2, _mm256_set1_pd(k));
        }
        let c = _mm256_fmadd_pd(
            _mm256_fmadd_pd(c, r2, _mm256_set1_pd(-0.5)),
            r2,
            _mm256_set1_pd(1.0),
        );
        let fl = _mm256_floor_pd(_mm256_mul_pd(q, _mm256_set1_pd(0.25)));
        let j = _mm256_sub_pd(q, _mm256_mul_pd(_mm256_set1_pd(4.0), fl));
        let odd = _mm256_or_pd(
            _mm256_cmp_pd::<_CMP_EQ_OQ>(j, _mm256_set1_pd(1.0)),
            _mm256_cmp_pd::<_CMP_EQ_OQ>(j, _mm256_set1_pd(3.0)),
        );
        let sin_neg = _mm256_cmp_pd::<_CMP_GE_OQ>(j, _mm256_set1_pd(2.0));
        let cos_neg = _mm256_or_pd(
            _mm256_cmp_pd::<_CMP_EQ_OQ>(j, _mm256_set1_pd(1.0)),
            _mm256_cmp_pd::<_CMP_EQ_OQ>(j, _mm256_set1_pd(2.0)),
        );
        let sn = _mm256_blendv_pd(s, c, odd);
        let cs = _mm256_blendv_pd(c, s, odd);
        let sn = _mm256_xor_pd(sn, _mm256_and_pd(sin_neg, sign));
        let cs = _mm256_xor_pd(cs, _mm256_and_pd(cos_neg, sign));
        (_mm256_mul_pd(mag, cs), _mm256_mul_pd(mag, sn))
    }

    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn cexp_scaled(
        a_re: &[f64],
        a_im: &[f64],
        tau: f64,
        re: &mut [f64],
        im: &mut [f64],
    ) {
        let n = re.len();
        assert!(a_re.len() >= n && a_im.len() >= n && im.len() >= n);
        let t = _mm256_set1_pd(tau);
        let emax = _mm256_set1_pd(EXP_MAX);
        let tmax = _mm256_set1_pd(TRIG_MAX);
        let abs = _mm256_castsi256_pd(_mm256_set1_epi64x(i64::MAX));
        let chunks = n / 4;
        for ch in 0..chunks {
            let k = 4 * ch;
            // SAFETY: k + 4 <= n <= every length (asserted above).
            unsafe {
                let x = _mm256_mul_pd(_mm256_loadu_pd(a_re.as_ptr().add(k)), t);
                let y = _mm256_mul_pd(_mm256_loadu_pd(a_im.as_ptr().add(k)), t);
                // NaN compares false: such lanes leave the fast path too
                let ok = _mm256_and_pd(
                    _mm256_cmp_pd::<_CMP_LE_OQ>(_mm256_and_pd(x, abs), emax),
                    _mm256_cmp_pd::<_CMP_LE_OQ>(_mm256_and_pd(y, abs), tmax),
                );
                if _mm256_movemask_pd(ok) == 0b1111 {
                    let (r, i) = poly4(x, y);
                    _mm256_storeu_pd(re.as_mut_ptr().add(k), r);
                    _mm256_storeu_pd(im.as_mut_ptr().add(k), i);
                } else {
                    for l in k..k + 4 {
                        (re[l], im[l]) = cexp_one(a_re[l] * tau, a_im[l] * tau);
                    }
                }
            }
        }
        for l in 4 * chunks..n {
            (re[l], im[l]) = cexp_one(a_re[l] * tau, a_im[l] * tau);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place (same sign, finite).
    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        let key = |x: f64| {
            let i = x.to_bits() as i64;
            if i < 0 { i64::MIN - i } else { i }
        };
        key(a).abs_diff(key(b))
    }

    /// Arguments spread over the ranges the modal method meets (|x| up to
    /// a few hundred, |y| up to a few tens) and beyond.
    fn args() -> Vec<(f64, f64)> {
        let mut v = Vec::new();
        let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..200_000 {
            let x = (next() - 0.9) * 20.0;
            let y = (next() - 0.5) * 100.0;
            v.push((x, y));
        }
        for _ in 0..20_000 {
            v.push(((next() - 0.5) * 1400.0, (next() - 0.5) * 2e5));
        }
        // multiples of pi/2 and small arguments
        for k in -40..40 {
            let y = k as f64 * std::f64::consts::FRAC_PI_2;
            v.extend([(0.0, y), (1e-300, y.next_up()), (-1e-3, y.next_down())]);
        }
        v.extend([
            (0.0, 0.0),
            (-0.0, -0.0),
            (1e-20, 1e-20),
            (-745.0, 3.0),
            (710.0, 1e6),
        ]);
        v.extend([
            (f64::NAN, 1.0),
            (1.0, f64::NAN),
            (f64::NEG_INFINITY, 0.5),
            (-3.0, f64::INFINITY),
        ]);
        v
    }

    #[test]
    fn exp_sin_cos_within_two_ulp_of_libm() {
        let (mut worst_e, mut worst_s, mut worst_c) = (0, 0, 0);
        for (x, y) in args() {
            if !in_range(x, y) {
                continue;
            }
            let mag = x.exp();
            let (re, im) = cexp_one(x, y);
            let (sn, cs) = y.sin_cos();
            // compare the parts through e^x alone and the unit phasor alone
            let (r1, _) = cexp_one(x, 0.0);
            worst_e = worst_e.max(ulps(r1, mag));
            let (c1, s1) = cexp_one(0.0, y);
            if s1.abs() > 1e-300 {
                worst_s = worst_s.max(ulps(s1, sn));
            }
            worst_c = worst_c.max(ulps(c1, cs));
            // the products: one more rounding each
            assert!(
                (re - mag * cs).abs() <= 4.0 * f64::EPSILON * mag,
                "re at ({x}, {y})"
            );
            assert!(
                (im - mag * sn).abs() <= 4.0 * f64::EPSILON * mag,
                "im at ({x}, {y})"
            );
        }
        eprintln!("worst: exp {worst_e}, sin {worst_s}, cos {worst_c} ulp");
        assert!(worst_e <= 2, "exp: {worst_e} ulp");
        assert!(worst_s <= 2, "sin: {worst_s} ulp");
        assert!(worst_c <= 2, "cos: {worst_c} ulp");
    }

    #[test]
    fn sin_near_multiples_of_pi_is_small_and_accurate() {
        // sin(k pi/2 + d) for small d: the three-part reduction keeps the
        // absolute error near ulp(d)
        for k in [-1000i64, -7, -2, -1, 1, 2, 3, 8, 999] {
            let y = k as f64 * std::f64::consts::FRAC_PI_2;
            let (cs, sn) = cexp_one(0.0, y);
            let (sl, cl) = y.sin_cos();
            assert!(
                (sn - sl).abs() < 1e-15 * (1.0 + y.abs() * 1e-3),
                "sin at {y}"
            );
            assert!(
                (cs - cl).abs() < 1e-15 * (1.0 + y.abs() * 1e-3),
                "cos at {y}"
            );
        }
    }

    #[test]
    fn vector_and_baseline_give_the_same_bits() {
        let a = args();
        // lengths that leave tails and mix fast and libm lanes
        for (len, tau) in [(a.len(), 1.0), (83, 1e-5), (7, 0.37), (1, 2.0), (0, 1.0)] {
            let (xr, xi): (Vec<f64>, Vec<f64>) = a[..len].iter().copied().unzip();
            let (mut r1, mut i1, mut r2, mut i2) = (
                vec![0.0; len],
                vec![0.0; len],
                vec![0.0; len],
                vec![0.0; len],
            );
            cexp_scaled(&xr, &xi, tau, &mut r1, &mut i1);
            cexp_scale_base(&xr, &xi, tau, &mut r2, &mut i2);
            for k in 0..len {
                assert_eq!(r1[k].to_bits(), r2[k].to_bits(), "re {k} of {len}");
                assert_eq!(i1[k].to_bits(), i2[k].to_bits(), "im {k} of {len}");
            }
        }
    }

    #[test]
    fn special_values_follow_libm() {
        let one = |x: f64, y: f64| {
            let (mut r, mut i) = ([0.0; 1], [0.0; 1]);
            cexp_scaled(&[x], &[y], 1.0, &mut r, &mut i);
            (r[0], i[0])
        };
        assert_eq!(one(0.0, 0.0), (1.0, 0.0));
        assert!(one(f64::NAN, 1.0).0.is_nan());
        assert_eq!(one(f64::NEG_INFINITY, 0.5), (0.0, 0.0));
        assert_eq!(one(-800.0, 0.5), (0.0, 0.0));
        assert!(one(800.0, 0.0).0.is_infinite());
    }

    #[test]
    #[ignore]
    fn cexp_speed() {
        let n = 84;
        let a_re: Vec<f64> = (0..n).map(|i| -(i as f64) * 30.0).collect();
        let a_im: Vec<f64> = (0..n).map(|i| i as f64 * 4000.0 + 300.0).collect();
        let (mut re, mut im) = (vec![0.0; n], vec![0.0; n]);
        let reps = 200_000;
        let t = std::time::Instant::now();
        for i in 0..reps {
            cexp_scaled(
                &a_re,
                &a_im,
                1e-5 * (i % 97) as f64 / 97.0,
                &mut re,
                &mut im,
            );
            std::hint::black_box(&re);
        }
        let fast = t.elapsed().as_nanos() as f64 / reps as f64;
        let t = std::time::Instant::now();
        for i in 0..reps {
            let tau = 1e-5 * (i % 97) as f64 / 97.0;
            for k in 0..n {
                let mag = (a_re[k] * tau).exp();
                let (s, c) = (a_im[k] * tau).sin_cos();
                re[k] = mag * c;
                im[k] = mag * s;
            }
            std::hint::black_box(&re);
        }
        let libm = t.elapsed().as_nanos() as f64 / reps as f64;
        eprintln!(
            "84 modes: {fast:.0} ns (libm {libm:.0} ns, {:.1}x)",
            libm / fast
        );
    }
}
