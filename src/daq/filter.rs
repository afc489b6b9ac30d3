//! Filters of the conditioning and anti-alias stages, all running at the
//! solver rate: first-order AC coupling, Butterworth low-pass (bilinear
//! transform with pre-warping, cascaded biquads) and the Kaiser-windowed
//! linear-phase FIR of the ideal delta-sigma converter.

use std::f64::consts::PI;

/// A second-order section `H(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 +
/// a2 z^-2)` in transposed direct form II (a first-order one has b2 = a2 = 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Biquad {
    /// Numerator b0, b1, b2.
    pub b: [f64; 3],
    /// Denominator a1, a2 (a0 = 1).
    pub a: [f64; 2],
    s1: f64,
    s2: f64,
}

impl Biquad {
    /// A section with zero state.
    pub fn new(b: [f64; 3], a: [f64; 2]) -> Self {
        Self {
            b,
            a,
            s1: 0.0,
            s2: 0.0,
        }
    }

    /// Filters one sample.
    #[inline]
    pub fn process(&mut self, x: f64) -> f64 {
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        let y = b0 * x + self.s1;
        self.s1 = b1 * x - a1 * y + self.s2;
        self.s2 = b2 * x - a2 * y;
        y
    }

    /// The state `(s1, s2)`.
    pub(crate) fn state(&self) -> (f64, f64) {
        (self.s1, self.s2)
    }

    /// Sets the state to the steady state of a constant input `x` and
    /// returns the steady output (so the chain starts settled, with no
    /// switch-on transient).
    pub fn settle(&mut self, x: f64) -> f64 {
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        let y = x * (b0 + b1 + b2) / (1.0 + a1 + a2);
        self.s1 = y - b0 * x;
        self.s2 = b2 * x - a2 * y;
        y
    }

    /// Complex response at `w` rad/sample, as (re, im).
    pub fn response(&self, w: f64) -> (f64, f64) {
        let z1 = (w.cos(), -w.sin());
        let z2 = ((2.0 * w).cos(), -(2.0 * w).sin());
        let num = (
            self.b[0] + self.b[1] * z1.0 + self.b[2] * z2.0,
            self.b[1] * z1.1 + self.b[2] * z2.1,
        );
        let den = (
            1.0 + self.a[0] * z1.0 + self.a[1] * z2.0,
            self.a[0] * z1.1 + self.a[1] * z2.1,
        );
        cdiv(num, den)
    }
}

/// `a / b` for complex numbers as (re, im).
pub(crate) fn cdiv(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    let d = b.0 * b.0 + b.1 * b.1;
    ((a.0 * b.0 + a.1 * b.1) / d, (a.1 * b.0 - a.0 * b.1) / d)
}

/// `a b` for complex numbers as (re, im).
pub(crate) fn cmul(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0)
}

/// Pre-warped bilinear constant `K = tan(pi fc dt)`: the digital filter's
/// response at `f` equals the analog prototype's (corner 1 rad/s) at
/// `tan(pi f dt) / K`, so the corner lands exactly at `fc`.
fn prewarp(corner_hz: f64, dt: f64) -> f64 {
    (PI * corner_hz * dt).tan()
}

/// First-order high-pass `s / (s + wc)` (AC coupling).
pub fn highpass1(corner_hz: f64, dt: f64) -> Biquad {
    let k = prewarp(corner_hz, dt);
    let b0 = 1.0 / (1.0 + k);
    Biquad::new([b0, -b0, 0.0], [(k - 1.0) / (k + 1.0), 0.0])
}

/// Second-order low-pass `wc^2 / (s^2 + (wc / q) s + wc^2)` (a mounted
/// sensor resonance: gain `q` at `corner_hz`), bilinear with pre-warping at
/// the corner.
pub fn lowpass2(corner_hz: f64, q: f64, dt: f64) -> Biquad {
    let k = prewarp(corner_hz, dt);
    let norm = 1.0 / (1.0 + k / q + k * k);
    let b0 = k * k * norm;
    Biquad::new(
        [b0, 2.0 * b0, b0],
        [2.0 * (k * k - 1.0) * norm, (1.0 - k / q + k * k) * norm],
    )
}

/// Second-order high-pass `s^2 / (s^2 + (wc / q) s + wc^2)`, bilinear with
/// pre-warping at the corner.
pub fn highpass2(corner_hz: f64, q: f64, dt: f64) -> Biquad {
    let k = prewarp(corner_hz, dt);
    let norm = 1.0 / (1.0 + k / q + k * k);
    Biquad::new(
        [norm, -2.0 * norm, norm],
        [2.0 * (k * k - 1.0) * norm, (1.0 - k / q + k * k) * norm],
    )
}

/// Butterworth low-pass of `order` with its -3 dB corner at `corner_hz`,
/// sampled every `dt`: one section per conjugate pole pair
/// `s^2 + 2 sin((2i + 1) pi / 2n) s + 1`, plus `s + 1` for an odd order.
pub fn butterworth(order: u32, corner_hz: f64, dt: f64) -> Vec<Biquad> {
    let k = prewarp(corner_hz, dt);
    let n = order as usize;
    let mut out = Vec::with_capacity(n.div_ceil(2));
    for i in 0..n / 2 {
        let inv_q = 2.0 * (PI * (2 * i + 1) as f64 / (2 * n) as f64).sin();
        let norm = 1.0 / (1.0 + k * inv_q + k * k);
        let b0 = k * k * norm;
        out.push(Biquad::new(
            [b0, 2.0 * b0, b0],
            [2.0 * (k * k - 1.0) * norm, (1.0 - k * inv_q + k * k) * norm],
        ));
    }
    if n % 2 == 1 {
        let b0 = k / (1.0 + k);
        out.push(Biquad::new([b0, b0, 0.0], [(k - 1.0) / (k + 1.0), 0.0]));
    }
    out
}

/// Stopband attenuation the delta-sigma FIR guarantees from 0.55 fs, dB
/// (it is designed for 2 dB more, Kaiser's estimates being approximate).
pub const DELTA_SIGMA_ATTENUATION_DB: f64 = 100.0;

/// Taps of the ideal delta-sigma anti-alias FIR for sample rate `fs` at
/// solver step `dt`: a Kaiser-windowed sinc with its -6 dB point at fs/2 and
/// a transition band 0.45 fs .. 0.55 fs, designed by Kaiser's formulas for
/// 102 dB, normalized to unit DC gain. Odd length, symmetric (linear
/// phase, delay (len - 1) / 2 steps).
pub fn delta_sigma_taps(fs: f64, dt: f64) -> Vec<f64> {
    kaiser_lowpass(0.5 * fs * dt, 2.0 * PI * 0.1 * fs * dt)
}

/// Taps of a lowpass FIR with its -6 dB point at `(pass + stop) / 2` and the
/// transition band `pass .. stop` (Hz, at step `dt`), otherwise as
/// [`delta_sigma_taps`]: >= [`DELTA_SIGMA_ATTENUATION_DB`] down from `stop`,
/// passband ripple within 1e-5, odd length, unit DC gain.
pub fn lowpass_taps(pass: f64, stop: f64, dt: f64) -> Vec<f64> {
    kaiser_lowpass(0.5 * (pass + stop) * dt, 2.0 * PI * (stop - pass) * dt)
}

/// Kaiser-windowed sinc of cutoff `fc` (cycles per step) and transition
/// width `dw` (rad per step) for 102 dB, by Kaiser's formulas for the
/// window's beta and order (Oppenheim and Schafer, Discrete-Time Signal
/// Processing, the Kaiser window method); even order, unit DC gain.
fn kaiser_lowpass(fc: f64, dw: f64) -> Vec<f64> {
    let a = DELTA_SIGMA_ATTENUATION_DB + 2.0;
    let beta = 0.1102 * (a - 8.7);
    let mut m = ((a - 7.95) / (2.285 * dw)).ceil() as usize;
    m += m % 2;
    let i0b = bessel_i0(beta);
    let mut h: Vec<f64> = (0..=m)
        .map(|i| {
            let x = i as f64 - 0.5 * m as f64;
            let r = 2.0 * i as f64 / m as f64 - 1.0;
            let w = bessel_i0(beta * (1.0 - r * r).max(0.0).sqrt()) / i0b;
            2.0 * fc * sinc(2.0 * fc * x) * w
        })
        .collect();
    let sum: f64 = h.iter().sum();
    h.iter_mut().for_each(|v| *v /= sum);
    h
}

/// Response of a symmetric FIR at `w` rad/sample with its delay removed
/// (real: the zero-phase amplitude).
pub fn fir_zero_phase(taps: &[f64], w: f64) -> f64 {
    let c = 0.5 * (taps.len() - 1) as f64;
    taps.iter()
        .enumerate()
        .map(|(i, h)| h * ((i as f64 - c) * w).cos())
        .sum()
}

fn sinc(x: f64) -> f64 {
    if x == 0.0 {
        1.0
    } else {
        (PI * x).sin() / (PI * x)
    }
}

/// Modified Bessel function I0 by its power series.
fn bessel_i0(x: f64) -> f64 {
    let (mut sum, mut term) = (1.0, 1.0);
    let q = 0.25 * x * x;
    for k in 1..200 {
        term *= q / (k * k) as f64;
        sum += term;
        if term < 1e-17 * sum {
            break;
        }
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cascade(s: &[Biquad], w: f64) -> (f64, f64) {
        s.iter().fold((1.0, 0.0), |h, b| cmul(h, b.response(w)))
    }

    #[test]
    fn butterworth_matches_analog_prototype_at_warped_frequency() {
        let dt = 1e-5;
        for order in [1, 2, 5, 8] {
            let fc = 2560.0;
            let s = butterworth(order, fc, dt);
            for f in [10.0, 1000.0, 2560.0, 5000.0, 20000.0] {
                let w = 2.0 * PI * f * dt;
                let (re, im) = cascade(&s, w);
                let x = (PI * f * dt).tan() / (PI * fc * dt).tan();
                let mag = 1.0 / (1.0 + x.powi(2 * order as i32)).sqrt();
                assert!(((re * re + im * im).sqrt() / mag - 1.0).abs() < 1e-9);
            }
            let (re, im) = cascade(&s, 2.0 * PI * fc * dt);
            assert!(((re * re + im * im).sqrt() - 0.5f64.sqrt()).abs() < 1e-12);
        }
    }

    #[test]
    fn sensor_sections_match_their_prototypes() {
        let dt = 1e-5;
        let (fr, q, fh) = (25_000.0, 20.0, 10.0);
        let lp = lowpass2(fr, q, dt);
        let hp = highpass2(fh, std::f64::consts::FRAC_1_SQRT_2, dt);
        for f in [1.0, 10.0, 100.0, 5000.0, 25_000.0, 40_000.0] {
            let w = 2.0 * PI * f * dt;
            let (re, im) = lp.response(w);
            let x = (PI * f * dt).tan() / (PI * fr * dt).tan();
            let want = 1.0 / ((1.0 - x * x).powi(2) + (x / q).powi(2)).sqrt();
            assert!(
                ((re * re + im * im).sqrt() / want - 1.0).abs() < 1e-9,
                "{f}"
            );
            let (re, im) = hp.response(w);
            let x = (PI * f * dt).tan() / (PI * fh * dt).tan();
            let want = x * x / (1.0 + x.powi(4)).sqrt();
            // (1 - z^-1)^2 loses digits far below the corner
            assert!(
                ((re * re + im * im).sqrt() / want - 1.0).abs() < 1e-6,
                "{f}"
            );
        }
    }

    #[test]
    fn settle_gives_steady_state() {
        let mut s = butterworth(8, 1000.0, 1e-5);
        let mut hp = highpass1(0.1, 1e-5);
        assert_eq!(hp.settle(3.0), 0.0);
        assert!(hp.process(3.0).abs() < 1e-15);
        for b in &mut s {
            assert!((b.settle(2.0) - 2.0).abs() < 1e-12);
            assert!((b.process(2.0) - 2.0).abs() < 1e-12);
        }
    }

    #[test]
    fn delta_sigma_fir_is_flat_then_sharp() {
        let (fs, dt) = (10240.0, 1e-5);
        let h = delta_sigma_taps(fs, dt);
        assert_eq!(h.len() % 2, 1);
        let mut ripple: f64 = 0.0;
        let mut stop: f64 = 0.0;
        for i in 0..=2000 {
            let f = 0.45 * fs * i as f64 / 2000.0;
            ripple = ripple.max((fir_zero_phase(&h, 2.0 * PI * f * dt) - 1.0).abs());
        }
        for i in 0..=20000 {
            let f = 0.55 * fs + (0.5 / dt - 0.55 * fs) * i as f64 / 20000.0;
            stop = stop.max(fir_zero_phase(&h, 2.0 * PI * f * dt).abs());
        }
        println!(
            "delta-sigma FIR: {} taps, passband ripple {ripple:.2e}, stopband {:.1} dB",
            h.len(),
            20.0 * stop.log10()
        );
        assert!(ripple < 2e-5, "ripple {ripple}");
        assert!(
            20.0 * stop.log10() < -99.0,
            "stopband {}",
            20.0 * stop.log10()
        );
    }
}
