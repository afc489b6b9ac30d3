//! One-sided amplitude spectra and Welch power spectral densities.
//!
//! Bin `k` of an `N`-point record is at `k fs / N`, `k = 0 ..= N/2`
//! (`N/2 + 1` bins for even `N`, `(N+1)/2` for odd `N`). Windows are the
//! periodic forms of [`Window`]. FFTs come from RustFFT (unnormalised
//! forward transform `X_k = sum_n x_n e^{-2 pi i k n / N}`); plans are cached
//! per length in a thread-local planner and buffers are reused across
//! segments.

use super::{AnalysisError, Window, invalid};
use rustfft::{Fft, FftPlanner, num_complex::Complex};
use std::cell::RefCell;
use std::sync::Arc;

thread_local! {
    static PLANNER: RefCell<FftPlanner<f64>> = RefCell::new(FftPlanner::new());
}

/// Forward FFT plan of length `n` from the thread's cached planner.
pub(crate) fn plan(n: usize) -> Arc<dyn Fft<f64>> {
    PLANNER.with(|p| p.borrow_mut().plan_fft_forward(n))
}

/// Amplitude scaling of a one-sided spectrum. With `S = sum(w)`, a bin other
/// than DC and Nyquist holds `2 |X_k| / S` for `Peak`; DC and Nyquist hold
/// `|X_k| / S`. `Rms` and `PeakToPeak` multiply every bin by `1/sqrt(2)` and
/// `2` respectively (uniformly, DC included).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scaling {
    /// 0-peak amplitude `A` of `A cos(2 pi f t + p)` on a bin.
    Peak,
    /// RMS `A / sqrt(2)`.
    Rms,
    /// Peak-to-peak `2 A`.
    PeakToPeak,
}

impl Scaling {
    fn factor(self) -> f64 {
        match self {
            Scaling::Peak => 1.0,
            Scaling::Rms => std::f64::consts::FRAC_1_SQRT_2,
            Scaling::PeakToPeak => 2.0,
        }
    }

    fn suffix(self) -> &'static str {
        match self {
            Scaling::Peak => "0-pk",
            Scaling::Rms => "rms",
            Scaling::PeakToPeak => "pk-pk",
        }
    }
}

/// Trend removed from each record or segment before windowing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Detrend {
    /// Use the samples as they are.
    None,
    /// Subtract the record's (segment's) mean (scipy `detrend='constant'`).
    Constant,
}

/// How Welch segments are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Average {
    /// Arithmetic mean. For the PSD: mean of `|X|^2` (scipy `average='mean'`);
    /// for amplitudes: mean of magnitudes.
    Linear,
    /// Root-mean-square of magnitudes (for amplitudes; for the PSD identical
    /// to `Linear`, since the PSD already averages powers).
    Rms,
    /// Per-bin maximum over segments.
    PeakHold,
}

/// A one-sided spectrum: `values[k]` at `freqs[k]` Hz.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectrum {
    pub freqs: Vec<f64>,
    pub values: Vec<f64>,
    /// Appended to the signal's unit: `"0-pk"`, `"rms"`, `"pk-pk"` for
    /// amplitudes, `"^2/Hz"` for a PSD.
    pub unit_suffix: &'static str,
    /// Window used (needed by window-model peak interpolation).
    pub window: Window,
}

impl Spectrum {
    /// Bin spacing in Hz (0 for fewer than two bins).
    pub fn df(&self) -> f64 {
        if self.freqs.len() > 1 {
            self.freqs[1] - self.freqs[0]
        } else {
            0.0
        }
    }
}

/// Welch segmentation and averaging, mirroring `scipy.signal.welch`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WelchOptions {
    pub window: Window,
    /// Samples per segment (`nperseg`).
    pub segment_len: usize,
    /// Samples shared by consecutive segments (`noverlap`), `< segment_len`.
    pub overlap: usize,
    pub detrend: Detrend,
    pub average: Average,
}

impl Default for WelchOptions {
    /// Hann, 1024 samples, 50 % overlap, mean removed, linear averaging.
    fn default() -> Self {
        WelchOptions {
            window: Window::Hann,
            segment_len: 1024,
            overlap: 512,
            detrend: Detrend::Constant,
            average: Average::Linear,
        }
    }
}

/// Frequencies of the one-sided bins of an `n`-point DFT.
fn one_sided_freqs(n: usize, fs: f64) -> Vec<f64> {
    (0..n / 2 + 1).map(|k| k as f64 * fs / n as f64).collect()
}

/// True if bin `k` of an `n`-point DFT is doubled in a one-sided spectrum
/// (everything except DC and, for even `n`, Nyquist).
fn doubled(k: usize, n: usize) -> bool {
    k != 0 && !(n.is_multiple_of(2) && k == n / 2)
}

fn check_fs(fs: f64) -> Result<(), AnalysisError> {
    if fs.is_finite() && fs > 0.0 {
        Ok(())
    } else {
        invalid(format!("sampling rate must be positive, got {fs}"))
    }
}

/// Windowed one-sided magnitudes `|X_k|` of successive segments, handed to
/// `each` one segment at a time (buffers reused).
fn for_each_segment(
    x: &[f64],
    win: &[f64],
    step: usize,
    detrend: Detrend,
    mut each: impl FnMut(&[Complex<f64>]),
) {
    let n = win.len();
    let fft = plan(n);
    let mut buf = vec![Complex::new(0.0, 0.0); n];
    let mut scratch = vec![Complex::new(0.0, 0.0); fft.get_inplace_scratch_len()];
    let mut start = 0;
    while start + n <= x.len() {
        let seg = &x[start..start + n];
        let mean = match detrend {
            Detrend::None => 0.0,
            Detrend::Constant => seg.iter().sum::<f64>() / n as f64,
        };
        for ((b, &v), &w) in buf.iter_mut().zip(seg).zip(win) {
            *b = Complex::new((v - mean) * w, 0.0);
        }
        fft.process_with_scratch(&mut buf, &mut scratch);
        each(&buf[..n / 2 + 1]);
        start += step;
    }
}

/// One-sided amplitude spectrum of the whole record `x` (one FFT of length
/// `x.len()`, no zero padding), scaled per [`Scaling`]. `detrend` says
/// whether the mean is removed first (it then leaves bin 0 near zero).
/// An on-bin tone reads its exact amplitude with any window; off-bin it
/// reads low by the window's scalloping unless interpolated
/// ([`super::find_peaks`]) or using [`Window::FlatTop`].
pub fn amplitude_spectrum(
    x: &[f64],
    fs: f64,
    window: Window,
    scaling: Scaling,
    detrend: Detrend,
) -> Result<Spectrum, AnalysisError> {
    check_fs(fs)?;
    if x.len() < 2 {
        return Err(AnalysisError::TooShort {
            needed: 2,
            got: x.len(),
        });
    }
    let n = x.len();
    let win = window.periodic(n);
    let s: f64 = win.iter().sum();
    let mut values = Vec::with_capacity(n / 2 + 1);
    for_each_segment(x, &win, n, detrend, |bins| {
        values.extend(bins.iter().enumerate().map(|(k, c)| {
            let d = if doubled(k, n) { 2.0 } else { 1.0 };
            d * c.norm() / s * scaling.factor()
        }))
    });
    Ok(Spectrum {
        freqs: one_sided_freqs(n, fs),
        values,
        unit_suffix: scaling.suffix(),
        window,
    })
}

fn check_welch(x: &[f64], fs: f64, o: &WelchOptions) -> Result<(), AnalysisError> {
    check_fs(fs)?;
    check_options(o)?;
    if x.len() < o.segment_len {
        return Err(AnalysisError::TooShort {
            needed: o.segment_len,
            got: x.len(),
        });
    }
    Ok(())
}

fn check_options(o: &WelchOptions) -> Result<(), AnalysisError> {
    if o.segment_len < 2 {
        return invalid("segment_len must be at least 2");
    }
    if o.overlap >= o.segment_len {
        return invalid(format!(
            "overlap {} must be less than segment_len {}",
            o.overlap, o.segment_len
        ));
    }
    Ok(())
}

/// Combine per-segment bin values (`power` = squared quantity) per `average`.
struct Accumulator {
    acc: Vec<f64>,
    count: usize,
    average: Average,
}

impl Accumulator {
    fn new(len: usize, average: Average) -> Self {
        Accumulator {
            acc: vec![0.0; len],
            count: 0,
            average,
        }
    }

    /// Add one segment; `v` is the per-bin quantity, `sq` whether `Rms`
    /// should square it (amplitudes) or not (powers).
    fn add(&mut self, v: impl Iterator<Item = f64>, sq: bool) {
        if self.average == Average::Linear || (self.average == Average::Rms && !sq) {
            for (a, v) in self.acc.iter_mut().zip(v) {
                *a += v;
            }
            self.count += 1;
            return;
        }
        for (a, v) in self.acc.iter_mut().zip(v) {
            match self.average {
                Average::PeakHold => *a = a.max(v),
                Average::Rms if sq => *a += v * v,
                _ => *a += v,
            }
        }
        self.count += 1;
    }

    fn finish(mut self, sq: bool) -> Vec<f64> {
        let c = self.count.max(1) as f64;
        for a in &mut self.acc {
            match self.average {
                Average::PeakHold => {}
                Average::Rms if sq => *a = (*a / c).sqrt(),
                _ => *a /= c,
            }
        }
        self.acc
    }
}

/// What a [`WelchStream`] accumulates per segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WelchOutput {
    /// Power spectral density, unit^2/Hz (see [`welch_psd`]).
    Psd,
    /// Amplitude per [`Scaling`] (see [`welch_amplitude`]).
    Amplitude(Scaling),
}

/// Welch averaging fed in pieces of any size, so that an hour-long channel
/// is analysed without holding it: memory is two segments plus the
/// accumulator, whatever the record length. The segments are exactly those
/// of the batch functions (start at `0, step, 2 step, ...`, whole segments
/// only). Two consecutive real segments share one complex FFT
/// (`z = a + i b`, `A_k = (Z_k + conj Z_{N-k}) / 2`,
/// `B_k = (Z_k - conj Z_{N-k}) / 2i`), which halves the FFT work; the
/// results differ from one FFT per segment only by rounding.
pub struct WelchStream {
    n: usize,
    step: usize,
    win: Vec<f64>,
    detrend: Detrend,
    output: WelchOutput,
    fs: f64,
    window: Window,
    /// Bin scale: `1/(fs sum w^2)` (PSD) or `factor/sum w` (amplitude).
    scale: f64,
    fft: Arc<dyn Fft<f64>>,
    /// Samples not yet consumed; `pending[0]` is the next segment's start
    /// when `skip == 0`.
    pending: Vec<f64>,
    /// Samples still to drop before the next segment starts (step > n
    /// is not allowed, so this only happens transiently).
    skip: usize,
    /// Windowed, detrended segment waiting for its FFT partner.
    first: Option<Vec<f64>>,
    buf: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
    /// Per-bin values of the two segments of one FFT.
    va: Vec<f64>,
    vb: Vec<f64>,
    acc: Accumulator,
    samples: usize,
}

/// Sum in eight independent lanes (vectorizes; the order of a plain fold
/// would serialize on the add latency).
fn lane_sum(x: &[f64]) -> f64 {
    let mut l = [0.0f64; 8];
    let mut it = x.chunks_exact(8);
    for c in &mut it {
        for i in 0..8 {
            l[i] += c[i];
        }
    }
    let tail: f64 = it.remainder().iter().sum();
    l.iter().sum::<f64>() + tail
}

impl WelchStream {
    /// A stream with the segmentation of `o` for a signal sampled at `fs`.
    pub fn new(fs: f64, o: &WelchOptions, output: WelchOutput) -> Result<Self, AnalysisError> {
        check_fs(fs)?;
        check_options(o)?;
        let n = o.segment_len;
        let win = o.window.periodic(n);
        let scale = match output {
            WelchOutput::Psd => 1.0 / (fs * win.iter().map(|w| w * w).sum::<f64>()),
            WelchOutput::Amplitude(s) => s.factor() / win.iter().sum::<f64>(),
        };
        let fft = plan(n);
        let scratch = vec![Complex::new(0.0, 0.0); fft.get_inplace_scratch_len()];
        Ok(WelchStream {
            n,
            step: n - o.overlap,
            win,
            detrend: o.detrend,
            output,
            fs,
            window: o.window,
            scale,
            fft,
            pending: Vec::with_capacity(2 * n),
            skip: 0,
            first: None,
            buf: vec![Complex::new(0.0, 0.0); n],
            scratch,
            va: Vec::new(),
            vb: Vec::new(),
            acc: Accumulator::new(n / 2 + 1, o.average),
            samples: 0,
        })
    }

    /// Feeds the next samples.
    pub fn push(&mut self, mut x: &[f64]) {
        self.samples += x.len();
        while !x.is_empty() {
            if self.skip > 0 {
                let k = self.skip.min(x.len());
                self.skip -= k;
                x = &x[k..];
                continue;
            }
            let want = self.n - self.pending.len();
            let k = want.min(x.len());
            self.pending.extend_from_slice(&x[..k]);
            x = &x[k..];
            if self.pending.len() == self.n {
                self.segment();
                // Keep the overlap for the next segment.
                if self.step >= self.n {
                    self.skip = self.step - self.n;
                    self.pending.clear();
                } else {
                    self.pending.drain(..self.step);
                }
            }
        }
    }

    /// Samples fed so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Samples per segment.
    pub fn segment_len(&self) -> usize {
        self.n
    }

    /// Segments completed so far.
    pub fn segments(&self) -> usize {
        self.acc.count + usize::from(self.first.is_some())
    }

    fn prepared(&self) -> Vec<f64> {
        let seg = &self.pending;
        let mean = match self.detrend {
            Detrend::None => 0.0,
            Detrend::Constant => lane_sum(seg) / self.n as f64,
        };
        seg.iter()
            .zip(&self.win)
            .map(|(&v, &w)| (v - mean) * w)
            .collect()
    }

    fn segment(&mut self) {
        let seg = self.prepared();
        match self.first.take() {
            None => self.first = Some(seg),
            Some(a) => self.transform(&a, Some(&seg)),
        }
    }

    /// FFT of `a + i b` and the one-sided bins of each.
    fn transform(&mut self, a: &[f64], b: Option<&[f64]>) {
        let n = self.n;
        match b {
            Some(b) => {
                for ((z, &x), &y) in self.buf.iter_mut().zip(a).zip(b) {
                    *z = Complex::new(x, y);
                }
            }
            None => {
                for (z, &x) in self.buf.iter_mut().zip(a) {
                    *z = Complex::new(x, 0.0);
                }
            }
        }
        self.fft
            .process_with_scratch(&mut self.buf, &mut self.scratch);
        let half = n / 2 + 1;
        let psd = matches!(self.output, WelchOutput::Psd);
        // Per-bin value of the segment(s) into va / vb: |X|^2 scale (PSD)
        // or |X| scale (amplitude), doubled but for DC and Nyquist.
        let (va, vb) = (&mut self.va, &mut self.vb);
        va.resize(half, 0.0);
        vb.resize(half, 0.0);
        let z = &self.buf;
        let scale = self.scale;
        if b.is_none() {
            for k in 0..half {
                va[k] = z[k].norm_sqr();
            }
        } else {
            // A_k = (Z_k + conj Z_{N-k}) / 2, B_k = (Z_k - conj Z_{N-k}) / 2i:
            // |A_k|^2 = ((re_k + re_m)^2 + (im_k - im_m)^2) / 4 and
            // |B_k|^2 = ((im_k + im_m)^2 + (re_k - re_m)^2) / 4, m = N - k.
            for k in 0..half {
                let m = if k == 0 { 0 } else { n - k };
                let (p, q) = (z[k], z[m]);
                let (sr, dr) = (p.re + q.re, p.re - q.re);
                let (si, di) = (p.im + q.im, p.im - q.im);
                va[k] = 0.25 * (sr * sr + di * di);
                vb[k] = 0.25 * (si * si + dr * dr);
            }
        }
        let parts: &mut [&mut Vec<f64>] = if b.is_none() {
            &mut [va]
        } else {
            &mut [va, vb]
        };
        for v in parts.iter_mut() {
            if psd {
                v.iter_mut().for_each(|x| *x *= 2.0 * scale);
            } else {
                // sqrt of the square sum: hypot's overflow guard is not
                // needed for any real signal and costs 3x.
                v.iter_mut().for_each(|x| *x = 2.0 * scale * x.sqrt());
            }
            v[0] *= 0.5;
            if n.is_multiple_of(2) {
                v[half - 1] *= 0.5;
            }
            self.acc.add(v.iter().copied(), !psd);
        }
    }

    /// The averaged spectrum. Errors if not one whole segment was fed.
    pub fn finish(mut self) -> Result<Spectrum, AnalysisError> {
        if let Some(a) = self.first.take() {
            self.transform(&a, None);
        }
        if self.acc.count == 0 {
            return Err(AnalysisError::TooShort {
                needed: self.n,
                got: self.samples,
            });
        }
        let sq = matches!(self.output, WelchOutput::Amplitude(_));
        Ok(Spectrum {
            freqs: one_sided_freqs(self.n, self.fs),
            values: self.acc.finish(sq),
            unit_suffix: match self.output {
                WelchOutput::Psd => "^2/Hz",
                WelchOutput::Amplitude(s) => s.suffix(),
            },
            window: self.window,
        })
    }
}

/// Welch power spectral density in unit^2/Hz, exactly
/// `scipy.signal.welch(x, fs, window, nperseg=segment_len,
/// noverlap=overlap, detrend, scaling='density', average='mean')`:
/// segments start at `0, step, 2 step, ...` (`step = segment_len - overlap`)
/// and only whole segments are used (trailing samples are dropped); each is
/// detrended, windowed, and `|X_k|^2 / (fs sum(w^2))` is doubled for all bins
/// but DC and Nyquist. Summing the PSD times `df` gives the variance.
pub fn welch_psd(x: &[f64], fs: f64, o: &WelchOptions) -> Result<Spectrum, AnalysisError> {
    check_welch(x, fs, o)?;
    let mut w = WelchStream::new(fs, o, WelchOutput::Psd)?;
    w.push(x);
    w.finish()
}

/// Averaged one-sided amplitude spectrum with Welch segmentation: each
/// segment scaled as in [`amplitude_spectrum`], then combined per
/// `o.average` (linear mean of magnitudes, RMS of magnitudes, or peak hold).
/// For a steady tone all three agree; on noise, linear < RMS < peak hold.
pub fn welch_amplitude(
    x: &[f64],
    fs: f64,
    o: &WelchOptions,
    scaling: Scaling,
) -> Result<Spectrum, AnalysisError> {
    check_welch(x, fs, o)?;
    let mut w = WelchStream::new(fs, o, WelchOutput::Amplitude(scaling))?;
    w.push(x);
    w.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// One FFT per segment, the textbook way, against the paired stream
    /// fed in uneven pieces: equal to rounding, for odd and even segment
    /// counts and with gaps between segments (step > overlap).
    #[test]
    fn stream_in_pieces_equals_one_fft_per_segment() {
        let fs = 1000.0;
        let x: Vec<f64> = (0..5000)
            .map(|i| {
                let t = i as f64 / fs;
                3.0 * (2.0 * PI * 50.3 * t).sin() + 0.2 * ((i * 7919 % 1013) as f64 / 1013.0 - 0.5)
            })
            .collect();
        for (n, overlap, len) in [
            (256, 128, 5000),
            (256, 128, 4000),
            (300, 0, 5000),
            (512, 500, 3000),
        ] {
            let o = WelchOptions {
                segment_len: n,
                overlap,
                ..WelchOptions::default()
            };
            let win = o.window.periodic(n);
            let s: f64 = win.iter().sum();
            let mut acc = Accumulator::new(n / 2 + 1, o.average);
            for_each_segment(&x[..len], &win, n - overlap, o.detrend, |bins| {
                acc.add(
                    bins.iter()
                        .enumerate()
                        .map(|(k, c)| (if doubled(k, n) { 2.0 } else { 1.0 }) * c.norm() / s),
                    true,
                )
            });
            let want = acc.finish(true);
            let mut w = WelchStream::new(fs, &o, WelchOutput::Amplitude(Scaling::Peak)).unwrap();
            let mut at = 0;
            let mut piece = 1;
            while at < len {
                let e = (at + piece).min(len);
                w.push(&x[at..e]);
                at = e;
                piece = piece * 3 % 997 + 1;
            }
            let got = w.finish().unwrap();
            let top = want.iter().cloned().fold(0.0, f64::max);
            for (a, b) in got.values.iter().zip(&want) {
                assert!((a - b).abs() <= 1e-12 * top, "n {n}: {a} vs {b}");
            }
            assert!((top - 3.0).abs() < 0.5, "{top}");
        }
    }

    #[test]
    fn on_bin_tone_and_dc() {
        let (n, fs) = (256, 256.0);
        let x: Vec<f64> = (0..n)
            .map(|k| 0.25 + 1.5 * (2.0 * PI * 10.0 * k as f64 / fs).cos())
            .collect();
        for w in [Window::Rectangular, Window::Hann, Window::FlatTop] {
            let s = amplitude_spectrum(&x, fs, w, Scaling::Peak, Detrend::None).unwrap();
            assert!((s.values[10] - 1.5).abs() < 1e-12, "{w:?}");
            assert!((s.values[0] - 0.25).abs() < 1e-12, "{w:?}");
        }
        let s = amplitude_spectrum(&x, fs, Window::Hann, Scaling::Rms, Detrend::Constant).unwrap();
        assert!((s.values[10] - 1.5 / 2f64.sqrt()).abs() < 1e-12);
        assert!(s.values[0].abs() < 1e-12);
    }

    #[test]
    fn errors_on_short_input() {
        assert!(
            amplitude_spectrum(&[1.0], 1.0, Window::Hann, Scaling::Peak, Detrend::None).is_err()
        );
        let o = WelchOptions::default();
        assert!(welch_psd(&[0.0; 100], 1.0, &o).is_err());
        let bad = WelchOptions { overlap: 1024, ..o };
        assert!(welch_psd(&[0.0; 2048], 1.0, &bad).is_err());
    }

    #[test]
    fn welch_amplitude_averages() {
        let fs = 1024.0;
        let x: Vec<f64> = (0..8192)
            .map(|k| 2.0 * (2.0 * PI * 64.0 * k as f64 / fs).sin())
            .collect();
        for average in [Average::Linear, Average::Rms, Average::PeakHold] {
            let o = WelchOptions {
                average,
                ..WelchOptions::default()
            };
            let s = welch_amplitude(&x, fs, &o, Scaling::Peak).unwrap();
            assert!((s.values[64] - 2.0).abs() < 1e-9, "{average:?}");
        }
    }
}
