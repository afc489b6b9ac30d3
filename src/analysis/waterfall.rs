//! Short-time amplitude spectra over a record (a waterfall or spectrogram),
//! computed while the samples stream past with bounded memory.
//!
//! The record is cut into slices of `slice_len` samples starting every
//! `hop` samples; each slice gets one Hann-windowed amplitude spectrum
//! (0-pk scaling, mean removed, as [`super::amplitude_spectrum`]), kept up
//! to `fmax_hz`. With `hop = max(slice_len, ceil(total / max_slices))` at
//! most `max_slices` spectra are kept whatever the record's length, and
//! the stream holds one slice of samples at a time.

use super::{AnalysisError, Detrend, Scaling, Window, amplitude_spectrum, invalid};

/// Settings of a [`WaterfallStream`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaterfallOptions {
    /// Samples per slice (resolution `fs / slice_len`).
    pub slice_len: usize,
    /// Most slices kept.
    pub max_slices: usize,
    /// Highest frequency kept, Hz.
    pub fmax_hz: f64,
}

/// The short-time spectra of one channel.
#[derive(Debug, Clone, PartialEq)]
pub struct Waterfall {
    /// Bin frequencies, Hz (common to all slices).
    pub freqs: Vec<f64>,
    /// Centre time of each slice, s from the record's first sample.
    pub times: Vec<f64>,
    /// `spectra[i][k]`: 0-pk amplitude of slice `i` at `freqs[k]`.
    pub spectra: Vec<Vec<f64>>,
}

/// Streaming computation of a [`Waterfall`]: [`push`](Self::push) blocks of
/// samples in order, then [`finish`](Self::finish).
#[derive(Debug, Clone)]
pub struct WaterfallStream {
    fs: f64,
    o: WaterfallOptions,
    hop: usize,
    /// Samples seen so far.
    seen: usize,
    /// Start of the next slice, in samples.
    next: usize,
    buf: Vec<f64>,
    out: Waterfall,
}

impl WaterfallStream {
    /// A stream for a record of about `total` samples at `fs` Hz.
    pub fn new(fs: f64, total: usize, o: WaterfallOptions) -> Result<Self, AnalysisError> {
        if !(fs > 0.0 && fs.is_finite()) {
            return invalid("sampling rate must be positive");
        }
        if o.slice_len < 8 || o.max_slices < 2 || !(o.fmax_hz > 0.0) {
            return invalid("waterfall needs slice_len >= 8, max_slices >= 2, fmax_hz > 0");
        }
        let hop = o.slice_len.max(total.div_ceil(o.max_slices));
        Ok(WaterfallStream {
            fs,
            o,
            hop,
            seen: 0,
            next: 0,
            buf: Vec::with_capacity(o.slice_len),
            out: Waterfall {
                freqs: Vec::new(),
                times: Vec::new(),
                spectra: Vec::new(),
            },
        })
    }

    /// Feeds the next samples.
    pub fn push(&mut self, x: &[f64]) {
        for &v in x {
            let i = self.seen;
            self.seen += 1;
            if i < self.next || self.out.spectra.len() >= self.o.max_slices {
                continue;
            }
            self.buf.push(v);
            if self.buf.len() == self.o.slice_len {
                self.slice();
                self.buf.clear();
                self.next += self.hop;
            }
        }
    }

    fn slice(&mut self) {
        let Ok(sp) = amplitude_spectrum(
            &self.buf,
            self.fs,
            Window::Hann,
            Scaling::Peak,
            Detrend::Constant,
        ) else {
            return;
        };
        let keep = sp
            .freqs
            .iter()
            .take_while(|f| **f <= self.o.fmax_hz)
            .count();
        if self.out.freqs.is_empty() {
            self.out.freqs = sp.freqs[..keep].to_vec();
        }
        self.out
            .times
            .push((self.next as f64 + 0.5 * self.o.slice_len as f64) / self.fs);
        self.out.spectra.push(sp.values[..keep].to_vec());
    }

    /// The slices computed (a trailing partial slice is dropped).
    pub fn finish(self) -> Waterfall {
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// A chirp's peak follows its instantaneous frequency; the slice count
    /// stays under the cap.
    #[test]
    fn chirp_is_tracked() {
        let fs = 2048.0;
        let n = 20 * 2048;
        // f(t) = 50 + 5 t Hz; phase = 2 pi (50 t + 2.5 t^2).
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                (2.0 * PI * (50.0 * t + 2.5 * t * t)).sin()
            })
            .collect();
        let o = WaterfallOptions {
            slice_len: 1024,
            max_slices: 16,
            fmax_hz: 300.0,
        };
        let mut s = WaterfallStream::new(fs, n, o).unwrap();
        for c in x.chunks(777) {
            s.push(c);
        }
        let w = s.finish();
        assert_eq!(w.spectra.len(), 16);
        for (t, sp) in w.times.iter().zip(&w.spectra) {
            let k = (0..sp.len())
                .max_by(|&a, &b| sp[a].total_cmp(&sp[b]))
                .unwrap();
            let f = w.freqs[k];
            assert!((f - (50.0 + 5.0 * t)).abs() <= 2.0, "t {t}: {f}");
        }
    }
}
