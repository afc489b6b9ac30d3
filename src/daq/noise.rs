//! Seeded, portable noise: ChaCha8 streams, ziggurat Gaussians and a
//! Voss-McCartney 1/f generator.
//!
//! Every channel owns two streams of the run seed's ChaCha8 generator
//! (`seed_from_u64(seed)`, then `set_stream`), one for its sensor noise and
//! one for its device noise, numbered by an FNV-1a hash of the channel name
//! and role: adding, removing or reordering channels leaves the noise of the
//! others unchanged, and the same config and seed give the same codes.
//!
//! Normal deviates come from the 256-layer ziggurat of Marsaglia & Tsang
//! (2000), "The Ziggurat Method for Generating Random Variables", J. Stat.
//! Softw. 5(8): one 64-bit word per deviate in 98.5 % of draws (layer,
//! sign and a 52-bit magnitude, one multiplication and one comparison).
//! The tables are constants (`noise/tables.rs`, generated at 60 digits by
//! `scripts/ziggurat_tables.py`) and the rare wedge and tail paths use the
//! `exp` and `ln` written here in plain IEEE arithmetic (no FMA, no
//! libm), so the deviates are bit-identical on every platform.

mod tables;

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{RngCore, SeedableRng};
use tables::{ZIG_F, ZIG_R, ZIG_X};

/// FNV-1a, 64-bit: a portable hash of the stream's name.
pub(crate) fn fnv1a(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for &b in *p {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        h ^= 0xff;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// ln 2 split so that `k * LN2_HI` is exact for |k| < 2^20 (fdlibm's).
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000); // 0.6931471803691238
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76); // 1.9082149292705877e-10

/// e^y for |y| < 700, portable (only +, -, *, / and exact rounding to an
/// integer): y = k ln 2 + r with |r| <= ln 2 / 2, Taylor series of e^r to
/// r^13 (truncation < 4e-18), times 2^k. Within a few ulp of libm.
pub(crate) fn exp(y: f64) -> f64 {
    let k = (y * std::f64::consts::LOG2_E).round();
    let r = (y - k * LN2_HI) - k * LN2_LO;
    let mut p = 1.0;
    for n in (1..=13).rev() {
        p = 1.0 + p * r / n as f64;
    }
    p * f64::from_bits(((k as i64 + 1023) as u64) << 52)
}

/// Natural logarithm of a positive normal `x`, portable: x = m 2^e with
/// m in [sqrt(1/2), sqrt(2)), ln m = 2 atanh(s), s = (m - 1) / (m + 1),
/// |s| < 0.1716, series to s^23 (truncation < 1e-18). Within a few ulp of
/// libm.
pub(crate) fn ln(x: f64) -> f64 {
    let bits = x.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let mut p = 0.0;
    for k in (1..=11).rev() {
        p = s2 * (1.0 / (2 * k + 1) as f64 + p);
    }
    let lnm = 2.0 * s + 2.0 * s * p;
    e as f64 * LN2_HI + (lnm + e as f64 * LN2_LO)
}

/// Standard normal deviates from one ChaCha8 stream (256-layer ziggurat).
#[derive(Clone, Debug)]
pub struct Gauss {
    rng: ChaCha8Rng,
}

impl Gauss {
    /// Stream `stream` of the generator seeded with `seed`.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self { rng }
    }

    /// Uniform in (0, 1): 53 random bits, centred on their grid (never 0,
    /// so `ln` is finite).
    fn uniform_open(&mut self) -> f64 {
        ((self.rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
    }

    /// One N(0, 1) deviate. A 64-bit word gives the layer i (bits 0-7), the
    /// sign (bit 8) and a magnitude u in (0, 1) (bits 12-63); x = u x[i] is
    /// taken at once when inside the next layer's edge x[i + 1], else (1.5 %)
    /// [`Gauss::edge`] decides, and a rejection starts over with a new word.
    #[inline]
    pub fn sample(&mut self) -> f64 {
        loop {
            let bits = self.rng.next_u64();
            let i = (bits & 0xff) as usize;
            let u = ((bits >> 12) as f64 + 0.5) * (1.0 / (1u64 << 52) as f64);
            let x = u * ZIG_X[i];
            let x = if x < ZIG_X[i + 1] {
                x
            } else {
                match self.edge(i, x) {
                    Some(x) => x,
                    None => continue,
                }
            };
            return f64::from_bits(x.to_bits() | ((bits & 0x100) << 55));
        }
    }

    /// The rare paths: layer 0 beyond R draws from the tail (Marsaglia
    /// 1964: R + a with a = -ln(u1) / R, accepted when -2 ln(u2) > a^2);
    /// other layers accept x under the density, y uniform between f(x[i])
    /// and f(x[i + 1]) below exp(-x^2 / 2). Magnitudes; `None` rejects.
    #[cold]
    fn edge(&mut self, i: usize, x: f64) -> Option<f64> {
        if i == 0 {
            loop {
                let a = -ln(self.uniform_open()) / ZIG_R;
                let b = -ln(self.uniform_open());
                if 2.0 * b > a * a {
                    return Some(ZIG_R + a);
                }
            }
        }
        let y = ZIG_F[i] + (ZIG_F[i + 1] - ZIG_F[i]) * self.uniform_open();
        (y < exp(-0.5 * x * x)).then_some(x)
    }
}

/// Rows of the Voss-McCartney generator: 1/f from fs/2 down to about
/// fs / 2^16.
const PINK_ROWS: usize = 16;

/// Voss-McCartney pink noise: the sum of 16 Gaussian rows, row 0 renewed
/// every sample and row j >= 1 every 2^j samples (when the sample count has
/// j - 1 trailing zeros), scaled to the requested rms.
#[derive(Clone, Debug)]
pub struct Pink {
    rows: [f64; PINK_ROWS],
    sigma: f64,
    n: u64,
}

impl Pink {
    /// Pink noise of total rms `rms`, rows drawn from `g`.
    pub fn new(rms: f64, g: &mut Gauss) -> Self {
        let sigma = rms / (PINK_ROWS as f64).sqrt();
        let mut rows = [0.0; PINK_ROWS];
        rows.iter_mut().for_each(|r| *r = sigma * g.sample());
        Self { rows, sigma, n: 0 }
    }

    /// The next sample.
    #[inline]
    pub fn sample(&mut self, g: &mut Gauss) -> f64 {
        self.n += 1;
        self.rows[0] = self.sigma * g.sample();
        let j = self.n.trailing_zeros() as usize + 1;
        if j < PINK_ROWS {
            self.rows[j] = self.sigma * g.sample();
        }
        self.rows.iter().sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use tables::ZIG_V;

    /// erfc by the Maclaurin series of erf below 2.5 (alternating terms up
    /// to e^(z^2) < 520: about 1e-13 absolute) and the continued fraction
    /// erfc z = e^(-z^2) / sqrt(pi) / (z + 1/2 / (z + 1 / (z + 3/2 / ...)))
    /// from 2.5 (60 levels, bottom-up); checked against published values.
    fn erfc(z: f64) -> f64 {
        if z < 0.0 {
            return 2.0 - erfc(-z);
        }
        if z < 2.5 {
            let (mut term, mut sum, mut n) = (z, z, 0.0);
            while term.abs() > 1e-17 * sum.abs() {
                n += 1.0;
                term *= -z * z / n;
                sum += term / (2.0 * n + 1.0);
            }
            return 1.0 - 2.0 / std::f64::consts::PI.sqrt() * sum;
        }
        let mut cf = z;
        for k in (1..=60).rev() {
            cf = z + 0.5 * k as f64 / cf;
        }
        (-z * z).exp() / std::f64::consts::PI.sqrt() / cf
    }

    /// The standard normal CDF.
    fn phi(x: f64) -> f64 {
        0.5 * erfc(-x / std::f64::consts::SQRT_2)
    }

    fn draws(seed: u64, stream: u64, n: usize) -> Vec<f64> {
        let mut g = Gauss::new(seed, stream);
        (0..n).map(|_| g.sample()).collect()
    }

    #[test]
    fn erfc_helper_matches_published_values() {
        // Abramowitz & Stegun / mpmath: P(|x| > t) = erfc(t / sqrt 2)
        for (t, p) in [
            (0.5, 0.617_075_077_451_973_8),
            (2.0, 0.045_500_263_896_358_41),
            (3.0, 0.002_699_796_063_260_189),
            (4.0, 6.334_248_366_623_984e-5),
            (4.5, 6.795_346_249_460_121e-6),
        ] {
            let got = erfc(t / std::f64::consts::SQRT_2);
            assert!(((got - p) / p).abs() < 1e-11, "erfc at {t}: {got} vs {p}");
        }
    }

    #[test]
    fn ziggurat_tables_are_the_stated_ziggurat() {
        let f = |x: f64| (-0.5 * x * x).exp();
        assert_eq!(ZIG_X[1], ZIG_R);
        assert_eq!(ZIG_X[256], 0.0);
        assert_eq!(ZIG_F[256], 1.0);
        assert!(ZIG_X.windows(2).all(|w| w[0] > w[1]), "edges decrease");
        // f[i] is f of the exact edge: the edge's own rounding (half an ulp,
        // times x^2 in relative f) plus one rounding of f and libm's ulp
        for i in 1..=256 {
            let x = ZIG_X[i];
            let d = (ZIG_F[i] - f(x)).abs() / ZIG_F[i];
            assert!(
                d < (1.0 + 0.5 * x * x) * f64::EPSILON,
                "f[{i}] off by {d:e}"
            );
        }
        // base strip + tail, then every layer: area V
        let tail = (std::f64::consts::PI / 2.0).sqrt() * erfc(ZIG_R / std::f64::consts::SQRT_2);
        let v = ZIG_R * f(ZIG_R) + tail;
        assert!(((v - ZIG_V) / ZIG_V).abs() < 1e-12, "V {v} vs {ZIG_V}");
        assert!(((ZIG_X[0] * ZIG_F[1] - ZIG_V) / ZIG_V).abs() < 1e-15);
        for i in 1..256 {
            let area = ZIG_X[i] * (ZIG_F[i + 1] - ZIG_F[i]);
            assert!(
                ((area - ZIG_V) / ZIG_V).abs() < 1e-12,
                "layer {i}: area {area}"
            );
        }
        // the recursion in f64 from R and V reproduces the edges
        let mut x = ZIG_R;
        for i in 2..256 {
            x = (-2.0 * (f(x) + ZIG_V / x).ln()).sqrt();
            let d = ((x - ZIG_X[i]) / ZIG_X[i]).abs();
            assert!(d < 1e-9, "x[{i}] {x} vs {}", ZIG_X[i]);
        }
        // the top layer closes: 1 - f(x[255]) = V / x[255]
        assert!(((1.0 - f(ZIG_X[255])) * ZIG_X[255] / ZIG_V - 1.0).abs() < 1e-12);
    }

    #[test]
    fn portable_exp_and_ln_match_libm() {
        let mut g = Gauss::new(5, 5);
        let mut worst = (0.0f64, 0.0f64);
        for _ in 0..200_000 {
            let y = 1400.0 * (g.uniform_open() - 0.5);
            let (a, b) = (exp(y), y.exp());
            worst.0 = worst.0.max(((a - b) / b).abs());
            let x = g.uniform_open() * 2f64.powi((g.uniform_open() * 80.0) as i32 - 60);
            let (a, b) = (ln(x), x.ln());
            worst.1 = worst.1.max(((a - b) / b).abs());
        }
        for x in [
            1.0 - f64::EPSILON,
            1.0 + f64::EPSILON,
            0.5,
            2.0,
            f64::MIN_POSITIVE,
        ] {
            assert!(
                (ln(x) - x.ln()).abs() <= 2.0 * f64::EPSILON * x.ln().abs(),
                "ln {x}"
            );
        }
        assert_eq!((exp(0.0), ln(1.0)), (1.0, 0.0));
        println!(
            "worst relative error: exp {:.2e}, ln {:.2e}",
            worst.0, worst.1
        );
        // a few ulp (EPSILON is 2 ulp at 1)
        assert!(
            worst.0 < 2.0 * f64::EPSILON && worst.1 < 2.0 * f64::EPSILON,
            "{worst:?}"
        );
    }

    #[test]
    fn gaussian_moments() {
        let n = 4_000_000;
        let xs = draws(7, 3, n);
        let nf = n as f64;
        let m = |k: i32| xs.iter().map(|x| x.powi(k)).sum::<f64>() / nf;
        let (m1, m2, m3, m4) = (m(1), m(2), m(3), m(4));
        // standard errors of the sample moments of N(0, 1): sqrt(E[x^2k] - E[x^k]^2 / n)
        let se = |var: f64| (var / nf).sqrt();
        let kurt = m4 / (m2 * m2);
        println!("mean {m1:.2e} var {m2:.6} skew {m3:.2e} kurtosis {kurt:.5}");
        assert!(m1.abs() < 4.0 * se(1.0), "mean {m1}");
        assert!((m2 - 1.0).abs() < 4.0 * se(2.0), "variance {m2}");
        assert!(m3.abs() < 4.0 * se(15.0), "third moment {m3}");
        assert!((kurt - 3.0).abs() < 4.0 * se(24.0), "kurtosis {kurt}");
    }

    #[test]
    fn gaussian_tail_probabilities_match_erfc() {
        // the ziggurat's tail starts at R = 3.654: 4 and 4.5 are drawn by it
        let n = 10_000_000;
        let xs = draws(11, 1, n);
        for t in [2.0, 3.0, ZIG_R, 4.0, 4.5] {
            let p = erfc(t / std::f64::consts::SQRT_2);
            let count = xs.iter().filter(|x| x.abs() > t).count() as f64;
            let (want, se) = (n as f64 * p, (n as f64 * p * (1.0 - p)).sqrt());
            println!("P(|x| > {t:.3}): {count} of {n}, expected {want:.1} +- {se:.1}");
            assert!((count - want).abs() < 4.0 * se, "P(|x| > {t})");
        }
        let max = xs.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(max > 4.5 && max < 7.0, "largest |x| {max}");
    }

    #[test]
    fn gaussian_ks_and_chi_square() {
        let n = 1_000_000;
        let mut xs = draws(2026, 11, n);
        // chi-square over 100 bins equiprobable under N(0, 1)
        let mut bins = [0u32; 100];
        for &x in &xs {
            bins[((phi(x) * 100.0) as usize).min(99)] += 1;
        }
        let e = n as f64 / 100.0;
        let chi2: f64 = bins.iter().map(|&c| (c as f64 - e).powi(2) / e).sum();
        // Kolmogorov-Smirnov against the normal CDF
        xs.sort_by(f64::total_cmp);
        let d = xs
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                let c = phi(x);
                (c - i as f64 / n as f64).max((i + 1) as f64 / n as f64 - c)
            })
            .fold(0.0, f64::max);
        let d_crit = 1.6276 / (n as f64).sqrt(); // asymptotic 1 % critical value
        println!("chi2 {chi2:.2} (99 dof), KS D {d:.3e} (1 % critical {d_crit:.3e})");
        // 99 dof: 0.5 % and 99.5 % quantiles
        assert!(chi2 > 66.51 && chi2 < 138.99, "chi-square {chi2}");
        assert!(d < d_crit, "KS D {d}");
    }

    #[test]
    fn gaussian_determinism_and_independence() {
        let xs = draws(7, 3, 200_000);
        assert_eq!(xs[..1000], draws(7, 3, 1000)[..], "same seed and stream");
        let other = draws(7, 4, 1000);
        assert!(xs.iter().zip(&other).all(|(a, b)| a != b), "other stream");
        let reseeded = draws(8, 3, 1000);
        assert!(xs.iter().zip(&reseeded).all(|(a, b)| a != b), "other seed");
        // lag-1 autocorrelation of x and of x^2 (magnitudes): 0 +- 1/sqrt(n)
        let n = xs.len() as f64;
        let r1 = |v: &[f64]| {
            let m = v.iter().sum::<f64>() / n;
            let c0: f64 = v.iter().map(|x| (x - m).powi(2)).sum();
            v.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>() / c0
        };
        let sq: Vec<f64> = xs.iter().map(|x| x * x).collect();
        let (a, b) = (r1(&xs), r1(&sq));
        println!("lag-1 autocorrelation: x {a:.2e}, x^2 {b:.2e}");
        assert!(
            a.abs() < 4.0 / n.sqrt() && b.abs() < 4.0 / n.sqrt(),
            "{a} {b}"
        );
        // streams are uncorrelated with each other
        let ys = draws(7, 4, 200_000);
        let c = xs.iter().zip(&ys).map(|(a, b)| a * b).sum::<f64>() / n;
        assert!(c.abs() < 4.0 / n.sqrt(), "cross-correlation {c}");
    }

    #[test]
    fn pink_has_requested_rms_and_falling_spectrum() {
        let mut g = Gauss::new(1, 1);
        let mut p = Pink::new(2.0, &mut g);
        let n = 1 << 18;
        let xs: Vec<f64> = (0..n).map(|_| p.sample(&mut g)).collect();
        let rms = (xs.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt();
        assert!((rms - 2.0).abs() < 0.2, "rms {rms}");
        // power in an octave is about constant for 1/f: compare the power
        // of differences (high-pass) with the raw power
        let d: f64 = xs.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum::<f64>() / n as f64;
        assert!(d < 0.5 * rms * rms, "differenced power {d}");
    }
}
