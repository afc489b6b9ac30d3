//! Seeded, portable noise: ChaCha8 streams, Box-Muller Gaussians and a
//! Voss-McCartney 1/f generator.
//!
//! Every channel owns two streams of the run seed's ChaCha8 generator
//! (`seed_from_u64(seed)`, then `set_stream`), one for its sensor noise and
//! one for its device noise, numbered by an FNV-1a hash of the channel name
//! and role: adding, removing or reordering channels leaves the noise of the
//! others unchanged, and the same config and seed give the same codes.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{RngCore, SeedableRng};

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

/// Standard normal deviates from one ChaCha8 stream (Box-Muller, both
/// deviates of each pair used).
#[derive(Clone, Debug)]
pub struct Gauss {
    rng: ChaCha8Rng,
    spare: Option<f64>,
}

impl Gauss {
    /// Stream `stream` of the generator seeded with `seed`.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self { rng, spare: None }
    }

    /// Uniform in [0, 1) with 53 random bits.
    fn uniform(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// One N(0, 1) deviate.
    #[inline]
    pub fn sample(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let u1 = 1.0 - self.uniform(); // (0, 1]: ln is finite
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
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

    #[test]
    fn gaussian_moments_and_determinism() {
        let mut g = Gauss::new(7, 3);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| g.sample()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let kurt = xs.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n as f64 / (var * var);
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.01 && (kurt - 3.0).abs() < 0.05);
        let mut h = Gauss::new(7, 3);
        assert!(xs.iter().take(100).all(|&x| x == h.sample()));
        let mut other = Gauss::new(7, 4);
        assert!(xs.iter().take(100).all(|&x| x != other.sample()));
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
