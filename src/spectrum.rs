//! Amplitude of a spectral line at a known frequency.
//!
//! Convention: for `x(t) = A cos(2 pi f t + p)` sampled at `fs`, [`line`]
//! returns the single-sided peak amplitude `A` (not RMS) by a Hann-windowed
//! direct DFT evaluated at `f` (no bin rounding), normalised by the window's
//! coherent gain. With a record of whole periods of every tone, leakage from
//! other lines vanishes at their bins' neighbours two or more bins away.

/// Peak amplitude of the component of `x` at frequency `f` (Hz).
pub fn line(x: &[f64], fs: f64, f: f64) -> f64 {
    let n = x.len();
    if n == 0 {
        return 0.0;
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let w = 2.0 * std::f64::consts::PI * f / fs;
    let (mut re, mut im, mut gain) = (0.0, 0.0, 0.0);
    for (k, &v) in x.iter().enumerate() {
        let win = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * k as f64 / n as f64).cos();
        let (s, c) = (w * k as f64).sin_cos();
        re += win * (v - mean) * c;
        im -= win * (v - mean) * s;
        gain += win;
    }
    2.0 * (re * re + im * im).sqrt() / gain
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_tone_amplitude() {
        let fs = 1000.0;
        let x: Vec<f64> = (0..1000)
            .map(|k| {
                let t = k as f64 / fs;
                1.5 * (2.0 * std::f64::consts::PI * 70.0 * t + 0.3).cos()
                    + 0.2 * (2.0 * std::f64::consts::PI * 90.0 * t).cos()
            })
            .collect();
        assert!((line(&x, fs, 70.0) - 1.5).abs() < 1e-9);
        assert!((line(&x, fs, 90.0) - 0.2).abs() < 1e-9);
        assert!(line(&x, fs, 80.0) < 1e-9);
    }
}
