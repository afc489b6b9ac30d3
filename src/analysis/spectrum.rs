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
use std::collections::HashMap;
use std::sync::{Arc, LazyLock, Mutex};

thread_local! {
    static PLANNER: RefCell<FftPlanner<f64>> = RefCell::new(FftPlanner::new());
    static PLANNER32: RefCell<FftPlanner<f32>> = RefCell::new(FftPlanner::new());
}

/// Forward FFT plan of length `n` from the thread's cached planner.
pub(crate) fn plan(n: usize) -> Arc<dyn Fft<f64>> {
    PLANNER.with(|p| p.borrow_mut().plan_fft_forward(n))
}

/// Forward f32 FFT plan of length `n` (see [`FftPrecision::F32`]).
fn plan32(n: usize) -> Arc<dyn Fft<f32>> {
    PLANNER32.with(|p| p.borrow_mut().plan_fft_forward(n))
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

/// What a [`WelchStream`] accumulates per segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WelchOutput {
    /// Power spectral density, unit^2/Hz (see [`welch_psd`]).
    Psd,
    /// Amplitude per [`Scaling`] (see [`welch_amplitude`]).
    Amplitude(Scaling),
}

/// Floating-point type of the FFT inside a [`WelchStream`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FftPrecision {
    /// f64 throughout (what [`welch_psd`] and [`welch_amplitude`] use).
    #[default]
    F64,
    /// The detrended, windowed segment (computed in f64) is rounded to f32
    /// for the FFT and the per-bin magnitude; segment means, the window,
    /// the accumulation over segments and the scaling stay f64. About twice
    /// as fast. Each bin then carries an extra error of about
    /// `1e-7 sqrt(log2 N)` times the segment's RMS spectral level, so a
    /// peak moves by about 1e-7 relative and a noise floor 70 dB below it
    /// by about 1e-5 relative per segment (less after averaging; tested
    /// against f64 to 1e-4 in `tests/analyze_speed_paths.rs`).
    F32,
}

/// Float types the paired FFT runs in.
trait Real: rustfft::FftNum + rustfft::num_traits::Float {
    fn of(x: f64) -> Self;
    fn f64(self) -> f64;
    /// A 16-bit code, exactly.
    fn code(c: i16) -> Self;
    /// Runs `f` on the thread's FFT buffer (`n` points) and scratch (at
    /// least `scratch` points), grown as needed and reused by every stream.
    fn with_work<R>(
        n: usize,
        scratch: usize,
        f: impl FnOnce(&mut [Complex<Self>], &mut [Complex<Self>]) -> R,
    ) -> R;
    /// The window `w` (shape `kind`, `w.len()` points) in `Self`, one copy
    /// per shape and length for the whole process.
    fn window(kind: Window, w: &[f64]) -> Arc<[Self]>;
}

/// The thread's FFT buffer and scratch of one precision.
type Work<T> = RefCell<(Vec<Complex<T>>, Vec<Complex<T>>)>;

/// Windows converted to one precision, by shape and length.
type Windows<T> = Mutex<HashMap<(Window, usize), Arc<[T]>>>;

thread_local! {
    static WORK64: Work<f64> = const { RefCell::new((Vec::new(), Vec::new())) };
    static WORK32: Work<f32> = const { RefCell::new((Vec::new(), Vec::new())) };
}

fn with_work<T: Real, R>(
    work: &Work<T>,
    n: usize,
    scratch: usize,
    f: impl FnOnce(&mut [Complex<T>], &mut [Complex<T>]) -> R,
) -> R {
    let mut w = work.borrow_mut();
    let (buf, s) = &mut *w;
    let zero = Complex::new(T::zero(), T::zero());
    if buf.len() < n {
        buf.resize(n, zero);
    }
    if s.len() < scratch {
        s.resize(scratch, zero);
    }
    f(&mut buf[..n], &mut s[..scratch])
}

fn window_of<T: Real>(cache: &Windows<T>, kind: Window, w: &[f64]) -> Arc<[T]> {
    let mut c = cache.lock().unwrap_or_else(|p| p.into_inner());
    c.entry((kind, w.len()))
        .or_insert_with(|| w.iter().map(|&x| T::of(x)).collect())
        .clone()
}

impl Real for f64 {
    fn of(x: f64) -> Self {
        x
    }
    fn f64(self) -> f64 {
        self
    }
    fn code(c: i16) -> Self {
        f64::from(c)
    }
    fn with_work<R>(
        n: usize,
        scratch: usize,
        f: impl FnOnce(&mut [Complex<f64>], &mut [Complex<f64>]) -> R,
    ) -> R {
        WORK64.with(|w| with_work(w, n, scratch, f))
    }
    fn window(kind: Window, w: &[f64]) -> Arc<[f64]> {
        static C: LazyLock<Windows<f64>> = LazyLock::new(Default::default);
        window_of(&C, kind, w)
    }
}

impl Real for f32 {
    fn of(x: f64) -> Self {
        x as f32
    }
    fn f64(self) -> f64 {
        self as f64
    }
    fn code(c: i16) -> Self {
        f32::from(c)
    }
    fn with_work<R>(
        n: usize,
        scratch: usize,
        f: impl FnOnce(&mut [Complex<f32>], &mut [Complex<f32>]) -> R,
    ) -> R {
        WORK32.with(|w| with_work(w, n, scratch, f))
    }
    fn window(kind: Window, w: &[f64]) -> Arc<[f32]> {
        static C: LazyLock<Windows<f32>> = LazyLock::new(Default::default);
        window_of(&C, kind, w)
    }
}

/// Per-bin quantity a [`WelchStream`] sums (raw, before scaling): the
/// magnitude `|X_k|` (amplitude, linear mean), its square (PSD, or the
/// amplitude's RMS mean), or a running maximum (peak hold).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Accum {
    SumMag,
    SumPow,
    MaxMag,
    MaxPow,
}

/// One segment as it comes from the ring, in two pieces: values with the
/// mean to take off (0 unless detrending), or 16-bit codes with the
/// [`Affine`] that makes them detrended samples.
enum Seg<'a> {
    Values([&'a [f64]; 2], f64),
    Codes([&'a [i16]; 2], Affine),
}

/// Detrended sample `(code - mean) scale + offset` of a code (`mean` 0
/// without detrending, `offset` 0 with it): the difference first, so
/// that a large DC level costs no precision in `T`.
#[derive(Debug, Clone, Copy)]
struct Affine {
    mean: f64,
    scale: f64,
    offset: f64,
}

/// The first segment of a pair, kept until its partner is complete:
/// windowed values, or the raw codes with their [`Affine`] (a quarter of
/// the bytes of windowed f64 values, half those of f32).
enum Held<T> {
    None,
    Values(Vec<T>),
    Codes(Vec<i16>, Affine),
}

/// One complex FFT of two real segments `z = a + i b` and the one-sided
/// bins of each: `A_k = (Z_k + conj Z_{N-k}) / 2`,
/// `B_k = (Z_k - conj Z_{N-k}) / 2i`, so that
/// `|2 A_k|^2 = (re_k + re_m)^2 + (im_k - im_m)^2` and
/// `|2 B_k|^2 = (im_k + im_m)^2 + (re_k - re_m)^2` with `m = N - k`.
///
/// The FFT buffer and scratch are the thread's ([`Real::with_work`]) and
/// the window in `T` is shared by every stream of its shape and length
/// ([`Real::window`]): with one stream per channel, the memory a segment
/// touches stays one buffer, one window and the channel's own codes.
struct PairFft<T: Real> {
    fft: Arc<dyn Fft<T>>,
    held: Held<T>,
    /// The window in `T` (for the code path: half the bytes to stream in
    /// f32).
    win: Arc<[T]>,
}

impl<T: Real> PairFft<T> {
    fn new(fft: Arc<dyn Fft<T>>, window: Window, win: &[f64]) -> Self {
        PairFft {
            fft,
            held: Held::None,
            win: T::window(window, win),
        }
    }

    /// Keeps `seg` as the first of a pair (values windowed now, codes as
    /// they are).
    fn hold(&mut self, seg: Seg<'_>, win: &[f64]) {
        self.held = match seg {
            Seg::Values(parts, mean) => {
                let mut h = match std::mem::replace(&mut self.held, Held::None) {
                    Held::Values(h) => h,
                    _ => Vec::new(),
                };
                h.clear();
                let w = win.iter();
                let x = parts[0].iter().chain(parts[1]);
                h.extend(x.zip(w).map(|(&v, &w)| T::of((v - mean) * w)));
                Held::Values(h)
            }
            Seg::Codes(parts, f) => {
                let mut h = match std::mem::replace(&mut self.held, Held::None) {
                    Held::Codes(h, _) => h,
                    _ => Vec::new(),
                };
                h.clear();
                h.extend_from_slice(parts[0]);
                h.extend_from_slice(parts[1]);
                Held::Codes(h, f)
            }
        };
    }

    /// Transforms the held segment with `seg` (or alone, as a real signal,
    /// when `seg` is None) and adds the raw bins `|2 A_k|` (and `|2 B_k|`
    /// for a pair) into `acc` per `how`.
    fn transform(&mut self, seg: Option<Seg<'_>>, win: &[f64], acc: &mut [f64], how: Accum) {
        let n = self.fft.len();
        let scratch = self.fft.get_inplace_scratch_len();
        let (held, wt, fft) = (&self.held, &*self.win, &self.fft);
        T::with_work(n, scratch, |buf, scratch| {
            fill(buf, held, seg.as_ref(), win, wt);
            fft.process_with_scratch(buf, scratch);
            bins(buf, acc, how, seg.is_some());
        });
    }
}

/// Fills the FFT buffer: the held segment as the real part, `seg` (or
/// zero) as the imaginary part, each windowed.
fn fill<T: Real>(
    buf: &mut [Complex<T>],
    held: &Held<T>,
    seg: Option<&Seg<'_>>,
    win: &[f64],
    wt: &[T],
) {
    #[cfg(target_arch = "x86_64")]
    if simd::avx2() {
        // SAFETY: AVX2 is present (checked at run time).
        return unsafe { fill_avx2(buf, held, seg, win, wt) };
    }
    fill_impl(buf, held, seg, win, wt)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn fill_avx2<T: Real>(
    buf: &mut [Complex<T>],
    held: &Held<T>,
    seg: Option<&Seg<'_>>,
    win: &[f64],
    wt: &[T],
) {
    fill_impl(buf, held, seg, win, wt)
}

#[inline(always)]
fn fill_impl<T: Real>(
    buf: &mut [Complex<T>],
    held: &Held<T>,
    seg: Option<&Seg<'_>>,
    win: &[f64],
    wt: &[T],
) {
    // The hot case, codes paired with codes, in one pass, in `T` (f32:
    // the sample rounded once more, at f32 precision).
    let t = |f: &Affine| (T::of(f.mean), T::of(f.scale), T::of(f.offset));
    if let (Held::Codes(h, f0), Some(Seg::Codes(parts, f1))) = (held, seg) {
        let ((m0, s0, o0), (m1, s1, o1)) = (t(f0), t(f1));
        let (z0, z1) = buf.split_at_mut(parts[0].len());
        let (h0, h1) = h.split_at(parts[0].len());
        let (w0, w1) = wt.split_at(parts[0].len());
        for (z, h, x, w) in [(z0, h0, parts[0], w0), (z1, h1, parts[1], w1)] {
            for (((z, &h), &c), &w) in z.iter_mut().zip(h).zip(x).zip(w) {
                *z = Complex::new(
                    ((T::code(h) - m0) * s0 + o0) * w,
                    ((T::code(c) - m1) * s1 + o1) * w,
                );
            }
        }
        return;
    }
    match held {
        Held::Values(h) => {
            for (z, &h) in buf.iter_mut().zip(h) {
                *z = Complex::new(h, T::zero());
            }
        }
        Held::Codes(h, f) => {
            let (m, s, o) = t(f);
            for ((z, &c), &w) in buf.iter_mut().zip(h).zip(wt) {
                *z = Complex::new(((T::code(c) - m) * s + o) * w, T::zero());
            }
        }
        Held::None => buf.fill(Complex::new(T::zero(), T::zero())),
    }
    match seg {
        None => {}
        Some(Seg::Values(parts, mean)) => {
            let x = parts[0].iter().chain(parts[1]);
            for ((z, &v), &w) in buf.iter_mut().zip(x).zip(win) {
                z.im = T::of((v - mean) * w);
            }
        }
        Some(Seg::Codes(parts, f)) => {
            let (m, s, o) = t(f);
            let x = parts[0].iter().chain(parts[1]);
            for ((z, &c), &w) in buf.iter_mut().zip(x).zip(wt) {
                z.im = ((T::code(c) - m) * s + o) * w;
            }
        }
    }
}

/// Exact sum of 16-bit codes: `i32` lanes over pieces short enough not to
/// overflow (2^15 codes of at most 2^15), added up in `i64`.
fn code_sum(parts: [&[i16]; 2]) -> i64 {
    #[inline(always)]
    fn run(parts: [&[i16]; 2]) -> i64 {
        let mut total = 0i64;
        for p in parts {
            for q in p.chunks(1 << 15) {
                total += i64::from(q.iter().map(|&c| i32::from(c)).sum::<i32>());
            }
        }
        total
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(parts: [&[i16]; 2]) -> i64 {
        run(parts)
    }
    #[cfg(target_arch = "x86_64")]
    if simd::avx2() {
        // SAFETY: AVX2 is present (checked at run time).
        return unsafe { run_avx2(parts) };
    }
    run(parts)
}

/// Adds the raw bins of a transformed buffer into `acc` per `how`: `|2 A_k|`
/// (or its square), and `|2 B_k|` as well when `pair`.
fn bins<T: Real>(z: &[Complex<T>], acc: &mut [f64], how: Accum, pair: bool) {
    #[cfg(target_arch = "x86_64")]
    if simd::avx2() {
        // SAFETY: AVX2 is present (checked at run time).
        return unsafe { bins_avx2(z, acc, how, pair) };
    }
    bins_impl(z, acc, how, pair)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn bins_avx2<T: Real>(z: &[Complex<T>], acc: &mut [f64], how: Accum, pair: bool) {
    bins_impl(z, acc, how, pair)
}

#[inline(always)]
fn bins_impl<T: Real>(z: &[Complex<T>], acc: &mut [f64], how: Accum, pair: bool) {
    let n = z.len();
    let half = n / 2 + 1;
    let two = T::of(2.0);
    // k = 0: m = 0.
    let (sa0, sb0) = ((two * z[0].re).powi(2), (two * z[0].im).powi(2));
    let lo = &z[1..half];
    let hi = z[n + 1 - half..].iter().rev();
    let (acc0, rest) = acc.split_at_mut(1);
    let bins = lo.iter().zip(hi).zip(&mut rest[..half - 1]);
    let both = |p: &Complex<T>, q: &Complex<T>| {
        let (sr, dr) = (p.re + q.re, p.re - q.re);
        let (si, di) = (p.im + q.im, p.im - q.im);
        (sr * sr + di * di, si * si + dr * dr)
    };
    let one = |s: T, a: &mut f64, sb: T| match how {
        Accum::SumMag => *a += if pair { s.sqrt() + sb.sqrt() } else { s.sqrt() }.f64(),
        Accum::SumPow => *a += if pair { s + sb } else { s }.f64(),
        Accum::MaxMag => {
            *a = a.max(s.sqrt().f64());
            if pair {
                *a = a.max(sb.sqrt().f64());
            }
        }
        Accum::MaxPow => {
            *a = a.max(s.f64());
            if pair {
                *a = a.max(sb.f64());
            }
        }
    };
    one(sa0, &mut acc0[0], sb0);
    // The hot case gets its own loop so that it vectorizes.
    match (how, pair) {
        (Accum::SumMag, true) => {
            for ((p, q), a) in bins {
                let (s, sb) = both(p, q);
                *a += (s.sqrt() + sb.sqrt()).f64();
            }
        }
        _ => {
            for ((p, q), a) in bins {
                let (s, sb) = both(p, q);
                one(s, a, sb);
            }
        }
    }
}

enum Core {
    F64(PairFft<f64>),
    F32(PairFft<f32>),
}

/// Welch averaging fed in pieces of any size, so that an hour-long channel
/// is analysed without holding it: memory is one segment (a ring buffer),
/// the held first segment of a pair and the accumulator, whatever the
/// record length (the FFT buffer is the thread's, shared by all streams). The
/// segments are exactly those of the batch functions (start at `0, step,
/// 2 step, ...`, whole segments only). Two consecutive real segments share
/// one complex FFT ([`PairFft`]), which halves the FFT work; the results
/// differ from one FFT per segment only by rounding. Scaling (window sum,
/// one-sided doubling, `fs`) is applied once in [`WelchStream::finish`].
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
    core: Core,
    /// The next segment's samples: `ring[head..]` then `ring[..head]`,
    /// `filled` of them so far.
    ring: Vec<f64>,
    /// The same ring as 16-bit codes while `codes` holds their (scale,
    /// offset) ([`WelchStream::push_codes`]).
    cring: Vec<i16>,
    codes: Option<(f64, f64)>,
    head: usize,
    filled: usize,
    /// Samples still to drop before the next segment starts (step > n).
    skip: usize,
    /// Whether a segment sits in the FFT buffer waiting for its partner.
    waiting: bool,
    how: Accum,
    acc: Vec<f64>,
    /// Segments accumulated.
    count: usize,
    samples: usize,
}

/// AVX2 builds of the per-sample loops of [`WelchStream`]: the same
/// operations in the same order as the baseline (no FMA contraction: Rust
/// never fuses a multiply and an add on its own), so results are
/// bit-identical with and without AVX2. `ROTORDAQ_NO_SIMD=1` forces the
/// baseline.
#[cfg(target_arch = "x86_64")]
pub(crate) mod simd {
    use std::sync::OnceLock;

    pub(crate) fn avx2() -> bool {
        static ON: OnceLock<bool> = OnceLock::new();
        *ON.get_or_init(|| {
            std::env::var_os("ROTORDAQ_NO_SIMD").is_none() && is_x86_feature_detected!("avx2")
        })
    }
}

/// Sum in eight independent lanes (vectorizes; the order of a plain fold
/// would serialize on the add latency).
#[inline(always)]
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
    /// A stream with the segmentation of `o` for a signal sampled at `fs`
    /// (f64 FFT).
    pub fn new(fs: f64, o: &WelchOptions, output: WelchOutput) -> Result<Self, AnalysisError> {
        Self::with_precision(fs, o, output, FftPrecision::F64)
    }

    /// [`new`](Self::new) with the FFT in the given precision.
    pub fn with_precision(
        fs: f64,
        o: &WelchOptions,
        output: WelchOutput,
        precision: FftPrecision,
    ) -> Result<Self, AnalysisError> {
        check_fs(fs)?;
        check_options(o)?;
        let n = o.segment_len;
        let win = o.window.periodic(n);
        let scale = match output {
            WelchOutput::Psd => 1.0 / (fs * win.iter().map(|w| w * w).sum::<f64>()),
            WelchOutput::Amplitude(s) => s.factor() / win.iter().sum::<f64>(),
        };
        let how = match (output, o.average) {
            (WelchOutput::Psd, Average::PeakHold) => Accum::MaxPow,
            (WelchOutput::Psd, _) => Accum::SumPow,
            (WelchOutput::Amplitude(_), Average::Linear) => Accum::SumMag,
            (WelchOutput::Amplitude(_), Average::Rms) => Accum::SumPow,
            (WelchOutput::Amplitude(_), Average::PeakHold) => Accum::MaxMag,
        };
        let core = match precision {
            FftPrecision::F64 => Core::F64(PairFft::new(plan(n), o.window, &win)),
            FftPrecision::F32 => Core::F32(PairFft::new(plan32(n), o.window, &win)),
        };
        Ok(WelchStream {
            n,
            step: n - o.overlap,
            win,
            detrend: o.detrend,
            output,
            fs,
            window: o.window,
            scale,
            core,
            ring: vec![0.0; n],
            cring: Vec::new(),
            codes: None,
            head: 0,
            filled: 0,
            skip: 0,
            waiting: false,
            how,
            acc: vec![0.0; n / 2 + 1],
            count: 0,
            samples: 0,
        })
    }

    /// Feeds the next samples.
    pub fn push(&mut self, x: &[f64]) {
        if self.codes.is_some() {
            self.codes_to_values();
        }
        self.samples += x.len();
        self.feed(x.len(), |me, from, at, k| {
            me.ring[at..at + k].copy_from_slice(&x[from..from + k])
        });
    }

    /// Feeds the next samples as signed 16-bit codes of value `offset +
    /// scale * code`. While every sample comes this way with one scale and
    /// offset, the segment buffer holds the codes (a quarter of the bytes)
    /// and the segment mean is an exact integer sum; the result equals
    /// [`push`](Self::push) of the values to rounding. Otherwise the codes
    /// are converted and pushed as values.
    pub fn push_codes(&mut self, c: &[i16], scale: f64, offset: f64) {
        if self.samples == 0 && self.codes.is_none() && scale.is_finite() && offset.is_finite() {
            self.codes = Some((scale, offset));
            self.cring = vec![0; self.n];
        }
        match self.codes {
            Some((s, o)) if s.to_bits() == scale.to_bits() && o.to_bits() == offset.to_bits() => {
                self.samples += c.len();
                self.feed(c.len(), |me, from, at, k| {
                    me.cring[at..at + k].copy_from_slice(&c[from..from + k])
                });
            }
            _ => {
                let v: Vec<f64> = c.iter().map(|&c| offset + scale * f64::from(c)).collect();
                self.push(&v);
            }
        }
    }

    /// Turns the codes held into values (the value path from here on).
    fn codes_to_values(&mut self) {
        let Some((scale, offset)) = self.codes.take() else {
            return;
        };
        for (v, &c) in self.ring.iter_mut().zip(&self.cring) {
            *v = offset + scale * f64::from(c);
        }
        self.cring = Vec::new();
    }

    /// Advances the ring over `len` new samples; `copy(self, from, at, k)`
    /// puts samples `from..from + k` of the input at ring position `at`.
    fn feed(&mut self, len: usize, mut copy: impl FnMut(&mut Self, usize, usize, usize)) {
        let n = self.n;
        let mut from = 0;
        while from < len {
            if self.skip > 0 {
                let k = self.skip.min(len - from);
                self.skip -= k;
                from += k;
                continue;
            }
            // Free space in ring order: from the write position to the end
            // of the buffer, then from its start.
            let at = (self.head + self.filled) % n;
            let room = (n - self.filled).min(n - at);
            let k = room.min(len - from);
            copy(self, from, at, k);
            self.filled += k;
            from += k;
            if self.filled == n {
                self.segment();
                if self.step >= n {
                    self.skip = self.step - n;
                    self.filled = 0;
                    self.head = 0;
                } else {
                    self.head = (self.head + self.step) % n;
                    self.filled -= self.step;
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
        self.count + usize::from(self.waiting)
    }

    /// The whole ring holds the next segment: the first of a pair is held,
    /// the second transformed with it.
    fn segment(&mut self) {
        let detrend = self.detrend == Detrend::Constant;
        let seg = if let Some((scale, offset)) = self.codes {
            let (b, a) = self.cring.split_at(self.head);
            // The mean from an exact integer sum.
            let mean = if detrend {
                code_sum([a, b]) as f64 / self.n as f64
            } else {
                0.0
            };
            let offset = if detrend { 0.0 } else { offset };
            let f = Affine {
                mean,
                scale,
                offset,
            };
            Seg::Codes([a, b], f)
        } else {
            let (b, a) = self.ring.split_at(self.head);
            let mean = if detrend {
                (lane_sum(a) + lane_sum(b)) / self.n as f64
            } else {
                0.0
            };
            Seg::Values([a, b], mean)
        };
        if !self.waiting {
            match &mut self.core {
                Core::F64(c) => c.hold(seg, &self.win),
                Core::F32(c) => c.hold(seg, &self.win),
            }
            self.waiting = true;
            return;
        }
        let (acc, how) = (&mut self.acc, self.how);
        match &mut self.core {
            Core::F64(c) => c.transform(Some(seg), &self.win, acc, how),
            Core::F32(c) => c.transform(Some(seg), &self.win, acc, how),
        }
        self.count += 2;
        self.waiting = false;
    }

    /// A held segment with no partner, transformed alone.
    fn transform_single(&mut self) {
        let (acc, how) = (&mut self.acc, self.how);
        match &mut self.core {
            Core::F64(c) => c.transform(None, &self.win, acc, how),
            Core::F32(c) => c.transform(None, &self.win, acc, how),
        }
        self.count += 1;
        self.waiting = false;
    }

    /// The averaged spectrum. Errors if not one whole segment was fed.
    pub fn finish(mut self) -> Result<Spectrum, AnalysisError> {
        if self.waiting {
            self.transform_single();
        }
        if self.count == 0 {
            return Err(AnalysisError::TooShort {
                needed: self.n,
                got: self.samples,
            });
        }
        let n = self.n;
        let c = self.count as f64;
        // The bins hold |2 X_k| or |2 X_k|^2.
        let k = match self.how {
            Accum::SumMag | Accum::MaxMag => 0.5,
            Accum::SumPow | Accum::MaxPow => 0.25,
        };
        let sum = matches!(self.how, Accum::SumMag | Accum::SumPow);
        let rms = matches!(
            (self.how, self.output),
            (Accum::SumPow, WelchOutput::Amplitude(_))
        );
        let values = self
            .acc
            .iter()
            .enumerate()
            .map(|(i, &a)| {
                let d = if doubled(i, n) { 2.0 } else { 1.0 };
                let v = if rms {
                    (k * a / c).sqrt()
                } else if sum {
                    k * a / c
                } else {
                    k * a
                };
                d * self.scale * v
            })
            .collect();
        Ok(Spectrum {
            freqs: one_sided_freqs(n, self.fs),
            values,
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
            let s2: f64 = win.iter().map(|w| w * w).sum();
            for average in [Average::Linear, Average::Rms, Average::PeakHold] {
                for psd in [false, true] {
                    let mut segs: Vec<Vec<f64>> = Vec::new();
                    for_each_segment(&x[..len], &win, n - overlap, o.detrend, |bins| {
                        segs.push(
                            bins.iter()
                                .enumerate()
                                .map(|(k, c)| {
                                    let d = if doubled(k, n) { 2.0 } else { 1.0 };
                                    if psd {
                                        d * c.norm_sqr() / (fs * s2)
                                    } else {
                                        d * c.norm() / s
                                    }
                                })
                                .collect(),
                        )
                    });
                    let c = segs.len() as f64;
                    let want: Vec<f64> = (0..n / 2 + 1)
                        .map(|k| {
                            let v = segs.iter().map(|g| g[k]);
                            match average {
                                Average::Linear => v.sum::<f64>() / c,
                                Average::Rms if psd => v.sum::<f64>() / c,
                                Average::Rms => (v.map(|a| a * a).sum::<f64>() / c).sqrt(),
                                Average::PeakHold => v.fold(0.0, f64::max),
                            }
                        })
                        .collect();
                    let output = if psd {
                        WelchOutput::Psd
                    } else {
                        WelchOutput::Amplitude(Scaling::Peak)
                    };
                    let o = WelchOptions { average, ..o };
                    let top = want.iter().cloned().fold(0.0, f64::max);
                    for (precision, tol) in [(FftPrecision::F64, 1e-12), (FftPrecision::F32, 2e-6)]
                    {
                        let mut w = WelchStream::with_precision(fs, &o, output, precision).unwrap();
                        let mut at = 0;
                        let mut piece = 1;
                        while at < len {
                            let e = (at + piece).min(len);
                            w.push(&x[at..e]);
                            at = e;
                            piece = piece * 3 % 997 + 1;
                        }
                        assert_eq!(w.segments(), segs.len());
                        let got = w.finish().unwrap();
                        for (a, b) in got.values.iter().zip(&want) {
                            assert!(
                                (a - b).abs() <= tol * top,
                                "n {n} {average:?} psd {psd} {precision:?}: {a} vs {b}"
                            );
                        }
                    }
                    if !psd {
                        assert!((top - 3.0).abs() < 0.5, "{top}");
                    }
                }
            }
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
