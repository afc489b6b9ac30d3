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
//!    1/2) f0)` for `k = 1..=HARMONICS`, `w_k = k^-WEIGHT_EXPONENT`. Decreasing
//!    weights make the true fundamental beat its subharmonic `f0/2` (which
//!    collects the same lines only at even, lighter weights); the
//!    half-order penalty makes it beat `2 f0` (whose half orders are the
//!    true odd harmonics). A steady line without harmonics (e.g. a motor
//!    or belt line that is not the shaft) scores only its `k = 1` term.
//! 4. Candidates: the best [`CANDIDATES`] local maxima of that comb score,
//!    their sub-multiples `f0 / m` (`m = 2..=SUBMULTIPLES`) and the
//!    spacings of the [`LINE_PAIRS`] strongest lines, each snapped to the
//!    best comb score within 1 %. The comb alone is fooled by a strong
//!    non-synchronous family (a bearing defect's BPFI with its harmonics),
//!    so each candidate is ranked by its line-spacing score
//!    `R(f0) = sum L(f) L(f + f0) / sum L(f)^2` over a fixed band (11 x the
//!    top of the range): the shaft's harmonics and the +-1X sidebands
//!    around every other family all lie 1X apart.
//! 5. Checks on the winner `w`: if it carries sidebands at `w -+ c` for a
//!    lower candidate `c` that has its own 1X, 2X and 3X and of which `w`
//!    is no integer multiple, `w` is a tone modulated by the shaft and `c`
//!    is taken (repeated). Then a sub-multiple `w / m` within
//!    [`SUBMULTIPLE_RATIO`] of its `R`, with its 2X found and its 1X
//!    [`PRESENT_OVER_FLOOR`] over the floor, is taken (the lowest).
//! 6. The result is refined on a 0.001 Hz comb grid (+-0.02 Hz), then the
//!    peaks nearest its first three harmonics are located by interpolation
//!    ([`super::find_peaks`], Gaussian) on the combined salience spectrum,
//!    and the estimate is the salience-weighted mean of `f_k / k`. Its
//!    confidence combines the margin of `R` over the runner-up, the
//!    harmonics found and the agreement across channels (see
//!    [`SpeedEstimate::confidence`]).

use super::peaks::{Interpolation, Peak, PeakOptions, find_peaks};
use super::spectrum::{Detrend, Scaling, Spectrum, amplitude_spectrum};
use super::window::Window;

/// Spectrum sample spacing aimed at, Hz (after zero padding).
pub const FINE_SPACING_HZ: f64 = 0.05;
/// Longest zero-padded record of the salience spectrum and longest comb,
/// points (2^22): the fine spacing is `fs / 2^22` above 210 kHz, and a
/// sample rate read from a file cannot make the search allocate more.
pub const MAX_FINE_POINTS: usize = 1 << 22;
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
    /// Family (comb) score of the estimate (sum of weighted log saliences).
    pub score: f64,
    /// Line-spacing score `R(f0)` of the estimate (see the module docs).
    pub spacing: f64,
    /// `1 - R(runner-up) / R(estimate)`, clamped to 0..1: how much better
    /// the estimate explains the line spacings than the best candidate more
    /// than 2 % away that is neither a harmonic (2..=6) nor a sub-multiple
    /// of it (a tone set aside as modulated excluded).
    pub margin: f64,
    /// That runner-up, Hz.
    pub runner_up_hz: Option<f64>,
    /// A better-spaced tone set aside because it carries sidebands at
    /// +-1X of the estimate and is no harmonic of it (a non-synchronous
    /// family such as a bearing defect), Hz.
    pub set_aside_hz: Option<f64>,
    /// Channels whose own salience picks the same 1X (within 1 %).
    pub channels_agreeing: usize,
    /// Channels used.
    pub channels: usize,
    /// `agreement * harmonics * margin`, 0..1: agreement =
    /// `channels_agreeing / channels`, harmonics = found among 1X..4X / 4,
    /// margin = `min(1, margin / MARGIN_FULL)`.
    pub confidence: f64,
}

/// Candidates taken from the comb score's local maxima (before their
/// sub-multiples are added).
pub const CANDIDATES: usize = 8;
/// Sub-multiples `f0 / m`, `m = 2..=SUBMULTIPLES`, of every candidate are
/// candidates too.
pub const SUBMULTIPLES: usize = 6;
/// A sub-multiple's own 1X need only stand this multiple of the floor (a
/// 1X weaker than its 2X is common: misalignment, accelerometers).
pub const PRESENT_OVER_FLOOR: f64 = 3.0;
/// A sub-multiple `f0 / m` scoring at least this fraction of the spacing
/// score of `f0` is preferred to it: a shaft's 2X or 3X explains most of its
/// line pairs too, and scores within a few % of the 1X when the harmonics
/// alternate in strength or coincide with mains lines.
pub const SUBMULTIPLE_RATIO: f64 = 0.9;
/// The strongest lines whose pairwise spacings are candidates too.
pub const LINE_PAIRS: usize = 16;
/// A spacing margin of this size counts as full confidence: a shaft's own
/// 2X or 3X explains most of its line pairs too and scores 10-15 % below
/// its 1X on clean records, so a runner-up 10 % down is no better placed
/// than a harmonic.
pub const MARGIN_FULL: f64 = 0.1;

/// Salience spectrum `max(0, ln(A / floor))` of one channel, sampled on a
/// grid of spacing about `FINE_SPACING_HZ` (None if the record is too short).
fn salience(x: &[f64], fs: f64, f_max: f64) -> Option<Spectrum> {
    if x.len() < 16 || !(fs > 0.0) {
        return None;
    }
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let win = Window::Hann.periodic(x.len());
    let want = ((fs / FINE_SPACING_HZ).ceil() as usize).min(MAX_FINE_POINTS);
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
        // (no neighbour when the bins are wider than the floor window, at
        // sample rates of a few Hz: the bin itself)
        floors.push(w.get(w.len() / 2).copied().unwrap_or(s.values[k]));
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
    estimate_speed(channels, range_hz, None).global
}

/// The estimate over the whole range and, when a nominal 1X is given, the
/// one within `nominal * (1 -+ window)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SpeedSearch {
    pub global: Option<SpeedEstimate>,
    /// Within the window around the nominal; None without a nominal or
    /// when no family there has at least 2 of its first 4 harmonics.
    pub near: Option<SpeedEstimate>,
}

/// One search for both [`SpeedSearch`] results: `nominal` is `(Hz,
/// relative half width)`, e.g. `(28.8, 0.05)`.
pub fn estimate_speed(
    channels: &[(&[f64], f64)],
    range_hz: (f64, f64),
    nominal: Option<(f64, f64)>,
) -> SpeedSearch {
    estimate_speed_on(channels, range_hz, nominal, 1)
}

/// [`estimate_speed`] with the channels' salience spectra computed on up
/// to `threads` threads (the result does not depend on it).
pub fn estimate_speed_on(
    channels: &[(&[f64], f64)],
    range_hz: (f64, f64),
    nominal: Option<(f64, f64)>,
    threads: usize,
) -> SpeedSearch {
    let (lo, hi) = range_hz;
    if !(lo > 0.0) || !(hi > lo) {
        return SpeedSearch::default();
    }
    let window = nominal
        .filter(|(f, w)| *f > 0.0 && f.is_finite() && *w > 0.0 && *w < 1.0)
        .map(|(f, w)| (f * (1.0 - w), f * (1.0 + w)));
    let top_hz = window.map_or(hi, |(_, b)| b.max(hi));
    // Spacings are scored over a fixed band so that all candidates (and
    // both searches) are compared on the same lines.
    let band = (HARMONICS as f64 - 1.0) * hi;
    let f_max = (top_hz * (HARMONICS as f64 + 0.5)).max(band + top_hz + 1.0);
    let Some(p) = Prepared::new(channels, f_max, band, threads) else {
        return SpeedSearch::default();
    };
    let global = p.candidates(lo, hi).and_then(|c| p.pick(&c, true));
    let near = window.and_then(|(a, b)| {
        let c = p.candidates(a, b)?;
        let e = p.pick(&c, false)?;
        (p.found_low(e.frequency_hz) >= 2).then_some(e)
    });
    SpeedSearch { global, near }
}

/// The salience spectra of one search.
struct Prepared {
    /// Channel saliences summed on the finest grid.
    comb: Spectrum,
    per: Vec<Spectrum>,
    /// Spacing band: `R` sums over lines below this, Hz.
    band: f64,
    /// The lines of `comb` standing [`FOUND_OVER_FLOOR`] over the floor
    /// (found once: the candidate spacings and the refinement use them).
    lines: Vec<Peak>,
}

impl Prepared {
    fn new(channels: &[(&[f64], f64)], f_max: f64, band: f64, threads: usize) -> Option<Self> {
        let per: Vec<Spectrum> =
            super::par_map(channels, threads, |&(x, fs)| salience(x, fs, f_max))
                .into_iter()
                .flatten()
                .collect();
        if per.is_empty() {
            return None;
        }
        let df = per
            .iter()
            .map(Spectrum::df)
            .fold(f64::INFINITY, f64::min)
            .max(1e-6)
            .max(f_max / MAX_FINE_POINTS as f64);
        let len = (f_max / df).ceil() as usize + 2;
        let freqs: Vec<f64> = (0..len).map(|i| i as f64 * df).collect();
        let values: Vec<f64> = freqs
            .iter()
            .map(|&f| per.iter().map(|s| at(s, f)).sum())
            .collect();
        let comb = Spectrum {
            freqs,
            values,
            unit_suffix: "",
            window: Window::Hann,
        };
        let lines = find_peaks(
            &comb,
            &PeakOptions {
                min_abs: Some(FOUND_OVER_FLOOR.ln()),
                min_rel_to_max: None,
                min_over_median: None,
                max_peaks: None,
                interpolation: Interpolation::Gaussian,
            },
        );
        Some(Prepared {
            comb,
            per,
            band,
            lines,
        })
    }

    /// Whether `f` stands [`FOUND_OVER_FLOOR`] over the floor in a channel.
    fn found(&self, f: f64) -> bool {
        self.per.iter().any(|s| at(s, f) >= FOUND_OVER_FLOOR.ln())
    }

    /// Harmonics 1X..4X of `f0` found.
    fn found_low(&self, f0: f64) -> usize {
        (1..=4).filter(|&k| self.found(k as f64 * f0)).count()
    }

    /// Comb local maxima in `[a, b]` on a 0.01 Hz grid (the best
    /// [`CANDIDATES`]) and their sub-multiples, each snapped to the best
    /// comb score within 1 %; sorted, duplicates within 0.5 % merged.
    fn candidates(&self, a: f64, b: f64) -> Option<Vec<f64>> {
        let n = ((b - a) / 0.01).floor() as usize;
        if n < 2 {
            return None;
        }
        let grid: Vec<(f64, f64)> = (0..=n)
            .map(|i| {
                let f = a + i as f64 * 0.01;
                (f, family_score(&self.comb, f))
            })
            .collect();
        let mut maxima: Vec<(f64, f64)> = (1..n)
            .filter(|&i| grid[i].1 > 0.0 && grid[i].1 > grid[i - 1].1 && grid[i].1 >= grid[i + 1].1)
            .map(|i| grid[i])
            .collect();
        maxima.sort_by(|x, y| y.1.total_cmp(&x.1).then(x.0.total_cmp(&y.0)));
        maxima.truncate(CANDIDATES);
        if maxima.is_empty() {
            return None;
        }
        let snap = |f: f64| {
            grid.iter()
                .filter(|(g, _)| (g / f - 1.0).abs() <= 0.01)
                .max_by(|x, y| x.1.total_cmp(&y.1))
                .map(|x| x.0)
        };
        let mut out: Vec<f64> = maxima.iter().map(|x| x.0).collect();
        // Spacings of the strongest lines: a shaft's sidebands around a
        // non-synchronous tone are 1X apart even when its own harmonics are
        // weak.
        let mut lines = self.lines.clone();
        lines.retain(|p| p.frequency_hz <= self.band);
        lines.sort_by(|x, y| y.amplitude.total_cmp(&x.amplitude));
        lines.truncate(LINE_PAIRS);
        for (i, p) in lines.iter().enumerate() {
            for q in &lines[i + 1..] {
                let d = (p.frequency_hz - q.frequency_hz).abs();
                if (a..=b).contains(&d)
                    && let Some(s) = snap(d)
                {
                    out.push(s);
                }
            }
        }
        for &(f, _) in &maxima {
            for m in 2..=SUBMULTIPLES {
                if let Some(s) = snap(f / m as f64) {
                    out.push(s);
                }
            }
        }
        out.sort_by(f64::total_cmp);
        let mut merged: Vec<f64> = Vec::new();
        for f in out {
            match merged.last() {
                Some(&l) if f <= l * 1.005 => {}
                _ => merged.push(f),
            }
        }
        Some(merged)
    }

    /// Spacing score of `s`: `sum L(f) L(f + f0) / sum L(f)^2` over `f` below
    /// the band.
    fn spacing(&self, s: &Spectrum, f0: f64) -> f64 {
        let (mut num, mut den) = (0.0, 0.0);
        for (f, v) in s.freqs.iter().zip(&s.values) {
            if *f > self.band {
                break;
            }
            if *v > 0.0 {
                num += v * at(s, f + f0);
                den += v * v;
            }
        }
        if den > 0.0 { num / den } else { 0.0 }
    }

    /// The candidate of best spacing score, then, while that one is
    /// a tone `w` with sidebands at `w -+ c` for a lower candidate `c` that
    /// has its own 1X, 2X and 3X and is no integer fraction of `w`, that
    /// `c` instead. Returns (chosen, the last tone set aside).
    fn choose(
        &self,
        cands: &[f64],
        scores: &[f64],
        found: &dyn Fn(f64, f64) -> bool,
    ) -> (usize, Option<usize>) {
        let mut best = 0;
        for i in 1..cands.len() {
            if scores[i] > scores[best] {
                best = i;
            }
        }
        let mut aside = None;
        for _ in 0..4 {
            let w = cands[best];
            let next = (0..cands.len())
                .filter(|&i| {
                    let c = cands[i];
                    let r = w / c;
                    c < 0.98 * w
                        && (r - r.round()).abs() > 0.05
                        && [c, 2.0 * c, 3.0 * c, w - c, w + c]
                            .iter()
                            .all(|&f| found(f, FOUND_OVER_FLOOR))
                })
                .max_by(|&i, &j| scores[i].total_cmp(&scores[j]));
            match next {
                Some(i) => {
                    aside = Some(best);
                    best = i;
                }
                None => break,
            }
        }
        // A sub-multiple w / m that explains the line spacings nearly as
        // well (within SUBMULTIPLE_RATIO) and has its own 1X and 2X is the
        // shaft, w its harmonic: the lowest such one.
        let w = cands[best];
        if let Some(i) = (0..cands.len())
            .filter(|&i| {
                let r = w / cands[i];
                r.round() >= 2.0
                    && r.round() <= SUBMULTIPLES as f64
                    && (r / r.round() - 1.0).abs() <= 0.01
                    && scores[i] >= SUBMULTIPLE_RATIO * scores[best]
                    && found(2.0 * cands[i], FOUND_OVER_FLOOR)
                    && found(cands[i], PRESENT_OVER_FLOOR)
            })
            .min_by(|&i, &j| cands[i].total_cmp(&cands[j]))
        {
            best = i;
        }
        (best, aside)
    }

    /// The estimate among `cands`; `agreement` also runs the choice on each
    /// channel alone.
    fn pick(&self, cands: &[f64], agreement: bool) -> Option<SpeedEstimate> {
        let scores: Vec<f64> = cands.iter().map(|&c| self.spacing(&self.comb, c)).collect();
        // A tone counts as found when it is in any channel.
        let (best, aside) = self.choose(cands, &scores, &|f, l| {
            self.per.iter().any(|s| at(s, f) >= l.ln())
        });
        let f_pick = cands[best];
        let runner = (0..cands.len())
            .filter(|&i| {
                let r = cands[i].max(f_pick) / cands[i].min(f_pick);
                let harmonic =
                    r.round() <= SUBMULTIPLES as f64 && (r / r.round() - 1.0).abs() <= 0.01;
                !harmonic && (cands[i] / f_pick - 1.0).abs() > 0.02 && Some(i) != aside
            })
            .max_by(|&i, &j| scores[i].total_cmp(&scores[j]));
        let margin = match runner {
            Some(i) if scores[best] > 0.0 => (1.0 - scores[i] / scores[best]).clamp(0.0, 1.0),
            Some(_) => 0.0,
            None => 1.0,
        };
        let agreeing = if agreement {
            self.per
                .iter()
                .filter(|s| {
                    let sc: Vec<f64> = cands.iter().map(|&c| self.spacing(s, c)).collect();
                    let (b, _) = self.choose(cands, &sc, &|f, l| at(s, f) >= l.ln());
                    (cands[b] / f_pick - 1.0).abs() <= 0.01
                })
                .count()
        } else {
            self.per.len()
        };
        let f = self.refine(f_pick);
        let found = (1..=HARMONICS)
            .filter(|&k| self.found(k as f64 * f))
            .count();
        let low = self.found_low(f);
        let n = self.per.len();
        let confidence =
            agreeing as f64 / n as f64 * low as f64 / 4.0 * (margin / MARGIN_FULL).min(1.0);
        Some(SpeedEstimate {
            frequency_hz: f,
            rpm: 60.0 * f,
            harmonics_found: found,
            score: family_score(&self.comb, f),
            spacing: self.spacing(&self.comb, f),
            margin,
            runner_up_hz: runner.map(|i| cands[i]),
            set_aside_hz: aside.map(|i| cands[i]),
            channels_agreeing: agreeing,
            channels: n,
            confidence,
        })
    }

    /// Comb maximum within +-0.02 Hz of `f0` on a 0.001 Hz grid, then the
    /// salience-weighted mean of `f_k / k` over the peaks (Gaussian
    /// interpolation) nearest to the first three harmonics.
    fn refine(&self, f0: f64) -> f64 {
        let mut best = (f64::NEG_INFINITY, f0);
        for i in 0..=40 {
            let f = f0 - 0.02 + i as f64 * 0.001;
            let sc = family_score(&self.comb, f);
            if sc > best.0 {
                best = (sc, f);
            }
        }
        let f0 = best.1;
        let peaks = &self.lines;
        let (mut num, mut den) = (0.0, 0.0);
        for k in 1..=3 {
            let fk = k as f64 * f0;
            let tol = 0.25 + 0.005 * fk;
            if let Some(p) = peaks
                .iter()
                .filter(|p| (p.frequency_hz - fk).abs() <= tol)
                .min_by(|a, b| {
                    (a.frequency_hz - fk)
                        .abs()
                        .total_cmp(&(b.frequency_hz - fk).abs())
                })
            {
                num += p.amplitude * p.frequency_hz / k as f64;
                den += p.amplitude;
            }
        }
        if den > 0.0 { num / den } else { f0 }
    }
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
