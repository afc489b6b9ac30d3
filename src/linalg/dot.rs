//! The real dot product of the FIR filters (the truth decimator, the ideal
//! delta-sigma anti-alias filter) and of the sensors' gradients.
//!
//! Its order of operations is fixed, so that every build gives the same
//! bits: four accumulators, `acc[k % 4] += a[k] b[k]` (a product, then a
//! sum: no fused multiply-add) over the whole chunks of four, then
//! `(acc[0] + acc[1]) + (acc[2] + acc[3]) + tail`, the tail being the
//! products of the last `len % 4` pairs summed in order. The AVX build
//! keeps the four accumulators in one vector: the same operations.

/// `a . b` over `a.len()` terms (`b` at least as long), in the fixed order
/// of the module documentation.
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if super::avx2() {
        // SAFETY: AVX2 (hence AVX) is present, checked at run time.
        return unsafe { simd::dot(a, b) };
    }
    dot_impl(a, b)
}

/// [`dot`] of `a` with each of `R` windows `b[r]`: the same bits, window by
/// window, with the windows' chains side by side.
#[inline]
pub fn dots<const R: usize>(a: &[f64], b: [&[f64]; R]) -> [f64; R] {
    #[cfg(target_arch = "x86_64")]
    if super::avx2() {
        // SAFETY: AVX2 (hence AVX) is present, checked at run time.
        return unsafe { simd::dots(a, b) };
    }
    b.map(|w| dot_impl(a, w))
}

/// The baseline (and reference) order.
#[inline(always)]
fn dot_impl(a: &[f64], b: &[f64]) -> f64 {
    let b = &b[..a.len()];
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail = tail_sum(ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// The products of the last pairs, summed in order (as `Iterator::sum`).
#[inline(always)]
fn tail_sum(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(target_arch = "x86_64")]
mod simd {
    use super::tail_sum;
    use std::arch::x86_64::*;

    #[target_feature(enable = "avx2")]
    unsafe fn finish(acc: __m256d, tail: f64) -> f64 {
        let mut v = [0.0f64; 4];
        // SAFETY: v holds four f64.
        unsafe { _mm256_storeu_pd(v.as_mut_ptr(), acc) };
        (v[0] + v[1]) + (v[2] + v[3]) + tail
    }

    #[target_feature(enable = "avx2")]
    pub unsafe fn dot(a: &[f64], b: &[f64]) -> f64 {
        let n = a.len();
        assert!(b.len() >= n);
        let chunks = n / 4;
        let tail = tail_sum(&a[4 * chunks..], &b[4 * chunks..n]);
        let mut acc = _mm256_setzero_pd();
        for c in 0..chunks {
            // SAFETY: 4 c + 4 <= n <= both lengths (asserted above).
            unsafe {
                let x = _mm256_loadu_pd(a.as_ptr().add(4 * c));
                let y = _mm256_loadu_pd(b.as_ptr().add(4 * c));
                acc = _mm256_add_pd(acc, _mm256_mul_pd(x, y));
            }
        }
        // SAFETY: AVX2 is enabled in this function.
        unsafe { finish(acc, tail) }
    }

    #[target_feature(enable = "avx2")]
    pub unsafe fn dots<const R: usize>(a: &[f64], b: [&[f64]; R]) -> [f64; R] {
        let n = a.len();
        for w in &b {
            assert!(w.len() >= n);
        }
        let chunks = n / 4;
        let mut acc = [_mm256_setzero_pd(); R];
        for c in 0..chunks {
            // SAFETY: 4 c + 4 <= n <= every length (asserted above).
            unsafe {
                let x = _mm256_loadu_pd(a.as_ptr().add(4 * c));
                for r in 0..R {
                    let y = _mm256_loadu_pd(b[r].as_ptr().add(4 * c));
                    acc[r] = _mm256_add_pd(acc[r], _mm256_mul_pd(x, y));
                }
            }
        }
        let mut out = [0.0; R];
        for r in 0..R {
            let tail = tail_sum(&a[4 * chunks..], &b[r][4 * chunks..n]);
            // SAFETY: AVX2 is enabled in this function.
            out[r] = unsafe { finish(acc[r], tail) };
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic values spanning many magnitudes and both signs, so
    /// that any change of the order of operations shows in the bits.
    fn values(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let m = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                m * 10f64.powi(((s >> 3) % 9) as i32 - 4)
            })
            .collect()
    }

    #[test]
    fn simd_and_baseline_give_the_same_bits() {
        for n in [0, 1, 3, 4, 5, 8, 67, 133, 200] {
            let a = values(n, 1 + n as u64);
            let w: Vec<Vec<f64>> = (0..3).map(|r| values(n + r, 99 + r as u64)).collect();
            for b in &w {
                assert_eq!(dot(&a, b).to_bits(), dot_impl(&a, b).to_bits(), "n = {n}");
            }
            let d = dots(&a, [&w[0][..], &w[1][..], &w[2][..]]);
            for (r, b) in w.iter().enumerate() {
                assert_eq!(
                    d[r].to_bits(),
                    dot_impl(&a, b).to_bits(),
                    "n = {n}, row {r}"
                );
            }
        }
    }

    #[test]
    fn matches_the_exact_sum_of_integers() {
        // integer terms below 2^53 sum exactly in any order
        let a: Vec<f64> = (1..=67).map(|k| k as f64).collect();
        let b: Vec<f64> = (1..=67).map(|k| (2 * k + 1) as f64).collect();
        let exact: i64 = (1..=67i64).map(|k| k * (2 * k + 1)).sum();
        assert_eq!(dot(&a, &b), exact as f64);
        assert_eq!(dots(&a, [&b[..]])[0], exact as f64);
    }
}
