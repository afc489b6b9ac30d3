//! Shaft running speed from vibration data alone (no keyphasor or
//! tachometer), by a harmonic-family search.
//!
//! # Method
//!
//! 1. Each channel's mean is removed, the record is multiplied by a Hann
//!    window and zero-padded so that the amplitude spectrum
//!    ([`super::amplitude_spectrum`], computed with a rectangular window on
//!    the already windowed, padded record) is sampled every
//!    [`FINE_SPACING_HZ`] at most. For a 1 s record the natural 1 Hz bins
//!    are thus interpolated about 20 times (the Hann main lobe, +-2 Hz,
//!    stays smooth).
//! 2. The spectrum is turned into a "salience" `L(f) = max(0, ln(A(f) /
//!    floor))`, where `floor` is the median of the spectrum up to
//!    `HARMONICS * range_hz.1` (a noise-floor estimate). The log compresses
//!    strong single lines, so a family of moderate harmonics outweighs one
//!    big line. Channels are combined by summing their saliences.
//! 3. For each candidate fundamental `f0` on a 0.01 Hz grid in `range_hz`
//!    the score is `sum_k w_k L(k f0) - HALF_PENALTY * sum_k w_k L((k -
//!    1/2) f0)` for `k = 1..=HARMONICS`, `w_k = 1 / sqrt(k)`. Decreasing
//!    weights make the true fundamental beat its subharmonic `f0/2` (which
//!    collects the same lines only at even, lighter weights); the
//!    half-order penalty makes it beat `2 f0` (whose half orders are the
//!    true odd harmonics). A steady line without harmonics (e.g. a motor
//!    or belt line that is not the shaft) scores only its `k = 1` term.
//! 4. The best candidate is refined on a 0.001 Hz grid, then each of the
//!    first three harmonics present is located by peak interpolation
//!    ([`super::find_peaks`], Gaussian) on the combined salience spectrum,
//!    and the estimate is the salience-weighted mean of `f_k / k`.

use super::peaks::{Interpolation, PeakOptions, find_peaks};
use super::spectrum::{Detrend, Scaling, Spectrum, amplitude_spectrum};
use super::window::Window;

/// Spectrum sample spacing aimed at, Hz (after zero padding).
pub const FINE_SPACING_HZ: f64 = 0.05;
/// Half width of the local noise-floor window, Hz.
pub const FLOOR_HALF_WIDTH_HZ: f64 = 10.0;
/// Harmonics scored per candidate.
pub const HARMONICS: usize = 12;
/// Harmonic `k` is weighted `k^-WEIGHT_EXPONENT`.
pub const WEIGHT_EXPONENT: f64 = 0.25;
/// Weight of the half-order (interharmonic) evidence against a candidate.
pub const HALF_PENALTY: f64 = 0.5;
/// A harmonic counts as found when its amplitude is this multiple of the
/// noise floor.
pub const FOUND_OVER_FLOOR: f64 = 10.0;

/// A running speed estimated from the data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedEstimate {
    /// Shaft 1X frequency, Hz.
    pub frequency_hz: f64,
    /// The same in rpm.
    pub rpm: f64,
    /// Harmonics `k = 1..=HARMONICS` of the estimate at least
    /// [`FOUND_OVER_FLOOR`] times the floor (in at least one channel).
    pub harmonics_found: usize,
    /// Family score of the winner (sum of weighted log saliences).
    pub score: f64,
}

/// Salience spectrum `max(0, ln(A / floor))` of one channel, sampled on a
/// grid of spacing about `FINE_SPACING_HZ` (None if the record is too short).
fn salience(x: &[f64], fs: f64, f_max: f64) -> Option<Spectrum> {
    if x.len() < 16 || !(fs > 0.0) {
        return None;
    }
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let win = Window::Hann.periodic(x.len());
    let want = (fs / FINE_SPACING_HZ).ceil() as usize;
    let n = want.max(x.len());
    let mut padded = vec![0.0; n];
    for (p, (v, w)) in padded.iter_mut().zip(x.iter().zip(&win)) {
        *p = (v - mean) * w;
    }
    let mut s = amplitude_spectrum(
        &padded,
        fs,
        Window::Rectangular,
        Scaling::Peak,
        Detrend::None,
    )
    .ok()?;
    // Local noise floor: median of the native-resolution values within
    // +-FLOOR_HALF_WIDTH_HZ, evaluated every 1 Hz and interpolated.
    let df = s.df();
    let top = s
        .freqs
        .partition_point(|&f| f <= f_max + FLOOR_HALF_WIDTH_HZ)
        .min(s.values.len());
    let stride = ((1.0 / df).round() as usize).max(1);
    let hw = (FLOOR_HALF_WIDTH_HZ / df).round() as usize;
    let mut floors = Vec::new();
    let mut k = 0;
    while k < top {
        let a = k.saturating_sub(hw).max(1);
        let b = (k + hw).min(s.values.len() - 1);
        let mut w: Vec<f64> = s.values[a..=b].iter().step_by(stride).copied().collect();
        w.sort_by(f64::total_cmp);
        floors.push(w[w.len() / 2]);
        k += stride;
    }
    if floors.is_empty() || !floors.iter().all(|f| *f > 0.0) {
        return None;
    }
    for (i, v) in s.values.iter_mut().enumerate() {
        let pos = i as f64 / stride as f64;
        let j = (pos.floor() as usize).min(floors.len() - 1);
        let t = (pos - j as f64).min(1.0);
        let fl = if j + 1 < floors.len() {
            floors[j] * (1.0 - t) + floors[j + 1] * t
        } else {
            floors[j]
        };
        *v = (*v / fl).ln().max(0.0);
    }
    Some(s)
}

/// Linear interpolation of `s` at `f` (0 outside).
fn at(s: &Spectrum, f: f64) -> f64 {
    let df = s.df();
    if !(df > 0.0) || !(f >= 0.0) {
        return 0.0;
    }
    let pos = f / df;
    let i = pos.floor() as usize;
    if i + 1 >= s.values.len() {
        return 0.0;
    }
    let t = pos - i as f64;
    s.values[i] * (1.0 - t) + s.values[i + 1] * t
}

fn family_score(s: &Spectrum, f0: f64) -> f64 {
    let mut sc = 0.0;
    for k in 1..=HARMONICS {
        let w = (k as f64).powf(-WEIGHT_EXPONENT);
        sc += w * at(s, k as f64 * f0);
        sc -= HALF_PENALTY * w * at(s, (k as f64 - 0.5) * f0);
    }
    sc
}

/// Estimates the shaft 1X of one channel; see [`estimate_shaft_speed_multi`].
pub fn estimate_shaft_speed(x: &[f64], fs: f64, range_hz: (f64, f64)) -> Option<SpeedEstimate> {
    estimate_shaft_speed_multi(&[(x, fs)], range_hz)
}

/// Estimates the shaft 1X, in `range_hz` (Hz), from several channels
/// `(samples, fs)` at once (their salience spectra are summed; sample rates
/// may differ). Returns None if no channel is usable, the range is empty or
/// nothing in it stands above the noise floor. See the module docs for the
/// method.
pub fn estimate_shaft_speed_multi(
    channels: &[(&[f64], f64)],
    range_hz: (f64, f64),
) -> Option<SpeedEstimate> {
    let (lo, hi) = range_hz;
    if !(lo > 0.0) || !(hi > lo) {
        return None;
    }
    let f_max = hi * (HARMONICS as f64 + 0.5);
    let sal: Vec<Spectrum> = channels
        .iter()
        .filter_map(|&(x, fs)| salience(x, fs, f_max))
        .collect();
    if sal.is_empty() {
        return None;
    }
    // Combined salience on the grid of the first channel (finest wins).
    let df = sal
        .iter()
        .map(Spectrum::df)
        .fold(f64::INFINITY, f64::min)
        .max(1e-6);
    let len = (f_max / df).ceil() as usize + 2;
    let freqs: Vec<f64> = (0..len).map(|i| i as f64 * df).collect();
    let values: Vec<f64> = freqs
        .iter()
        .map(|&f| sal.iter().map(|s| at(s, f)).sum())
        .collect();
    let comb = Spectrum {
        freqs,
        values,
        unit_suffix: "",
        window: Window::Hann,
    };
    let search = |a: f64, b: f64, step: f64| {
        let n = ((b - a) / step).floor() as usize;
        let mut best = (f64::NEG_INFINITY, a);
        for i in 0..=n {
            let f0 = a + i as f64 * step;
            let sc = family_score(&comb, f0);
            if sc > best.0 {
                best = (sc, f0);
            }
        }
        best
    };
    let (sc, f0) = search(lo, hi, 0.01);
    if !(sc > 0.0) {
        return None;
    }
    let (sc, f0) = search((f0 - 0.02).max(lo), (f0 + 0.02).min(hi), 0.001);
    // Peak interpolation of the first harmonics.
    let peaks = find_peaks(
        &comb,
        &PeakOptions {
            min_abs: Some(FOUND_OVER_FLOOR.ln()),
            min_rel_to_max: None,
            min_over_median: None,
            max_peaks: None,
            interpolation: Interpolation::Gaussian,
        },
    );
    let (mut num, mut den) = (0.0, 0.0);
    for k in 1..=3 {
        let fk = k as f64 * f0;
        let tol = 0.25 + 0.005 * fk;
        if let Some(p) = peaks
            .iter()
            .filter(|p| (p.frequency_hz - fk).abs() <= tol)
            .max_by(|a, b| a.amplitude.total_cmp(&b.amplitude))
        {
            num += p.amplitude * p.frequency_hz / k as f64;
            den += p.amplitude;
        }
    }
    let f = if den > 0.0 { num / den } else { f0 };
    let found = (1..=HARMONICS)
        .filter(|&k| {
            sal.iter()
                .any(|s| at(s, k as f64 * f) >= FOUND_OVER_FLOOR.ln())
        })
        .count();
    Some(SpeedEstimate {
        frequency_hz: f,
        rpm: 60.0 * f,
        harmonics_found: found,
        score: sc,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn family_beats_single_line() {
        let fs = 2000.0;
        // Xorshift noise (no periodicity of its own).
        let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
        let x: Vec<f64> = (0..2000)
            .map(|i| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let noise = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                let t = i as f64 / fs;
                let w = 2.0 * std::f64::consts::PI * t;
                0.2 * (w * 21.6).sin()
                    + 0.5 * (w * 43.2).sin()
                    + 0.1 * (w * 64.8).sin()
                    + 1.0 * (w * 29.2).sin()
                    + 1e-3 * noise
            })
            .collect();
        let e = estimate_shaft_speed(&x, fs, (5.0, 200.0)).unwrap();
        assert!((e.frequency_hz - 21.6).abs() < 0.05, "{e:?}");
        assert!(e.harmonics_found >= 3);
    }
}
