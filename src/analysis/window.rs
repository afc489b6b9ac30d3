//! Spectral windows as cosine sums `w[n] = sum_k (-1)^k a_k cos(2 pi k n / D)`.
//!
//! *Periodic* windows use `D = N` (the DFT-even form, what
//! `scipy.signal.get_window(name, N, fftbins=True)` returns and what
//! `scipy.signal.welch` uses); *symmetric* windows use `D = N - 1` (filter
//! design form, `w[0] == w[N-1]`). Spectral analysis here always uses the
//! periodic form.
//!
//! Flat-top uses scipy's `flattop` (= MATLAB `flattopwin`) 5-term
//! coefficients, not the HFT/SRS variants.

use std::f64::consts::PI;

/// Window shapes offered for spectral analysis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Window {
    /// All ones: no amplitude correction needed on-bin, worst leakage.
    Rectangular,
    /// `0.5 - 0.5 cos`: coherent gain 0.5, ENBW 1.5 bins.
    Hann,
    /// `0.54 - 0.46 cos`: coherent gain 0.54, ENBW 1.3628 bins.
    Hamming,
    /// 4-term Blackman-Harris (-92 dB sidelobes): coherent gain 0.35875,
    /// ENBW 2.0044 bins.
    BlackmanHarris,
    /// scipy `flattop` 5-term: coherent gain 0.21558, ENBW 3.7702 bins;
    /// amplitude error off-bin between +0.026 % and -0.113 % (at half a bin),
    /// so the highest bin's value is the tone's amplitude to about 0.1 %.
    FlatTop,
}

/// Which cosine-sum period the window uses (see module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Symmetry {
    /// `D = N`: for FFT analysis (scipy `fftbins=True`).
    Periodic,
    /// `D = N - 1`: symmetric, `w[0] == w[N-1]`.
    Symmetric,
}

impl Window {
    /// Cosine-sum coefficients `a_k` (alternating signs applied in
    /// [`Window::samples`]).
    pub fn coefficients(self) -> &'static [f64] {
        match self {
            Window::Rectangular => &[1.0],
            Window::Hann => &[0.5, 0.5],
            Window::Hamming => &[0.54, 0.46],
            Window::BlackmanHarris => &[0.35875, 0.48829, 0.14128, 0.01168],
            Window::FlatTop => &[
                0.215_578_95,
                0.416_631_58,
                0.277_263_158,
                0.083_578_947,
                0.006_947_368,
            ],
        }
    }

    /// The `n` window samples. A one-sample symmetric window is `[1.0]`.
    pub fn samples(self, n: usize, symmetry: Symmetry) -> Vec<f64> {
        let d = match symmetry {
            Symmetry::Periodic => n as f64,
            Symmetry::Symmetric if n > 1 => (n - 1) as f64,
            Symmetry::Symmetric => return vec![1.0; n],
        };
        let a = self.coefficients();
        (0..n)
            .map(|i| {
                // (the k = 0 term is a_0 exactly: cos 0 = 1, not computed)
                a.iter()
                    .enumerate()
                    .map(|(k, &ak)| {
                        if k == 0 {
                            return ak;
                        }
                        let s = if k.is_multiple_of(2) { 1.0 } else { -1.0 };
                        s * ak * (2.0 * PI * k as f64 * i as f64 / d).cos()
                    })
                    .sum()
            })
            .collect()
    }

    /// Periodic window of length `n` (the form used by all spectra here).
    pub fn periodic(self, n: usize) -> Vec<f64> {
        self.samples(n, Symmetry::Periodic)
    }

    /// Coherent gain `sum(w) / N` of the periodic window: the factor by which
    /// an on-bin tone's DFT magnitude is reduced relative to a rectangular
    /// window. Equals `a_0` exactly for periodic cosine sums.
    pub fn coherent_gain(self, n: usize) -> f64 {
        let w = self.periodic(n);
        w.iter().sum::<f64>() / n.max(1) as f64
    }

    /// Equivalent noise bandwidth in bins, `N sum(w^2) / (sum w)^2`, of the
    /// periodic window. Multiply by `fs / N` for hertz.
    pub fn enbw_bins(self, n: usize) -> f64 {
        let w = self.periodic(n);
        let s1: f64 = w.iter().sum();
        let s2: f64 = w.iter().map(|v| v * v).sum();
        n as f64 * s2 / (s1 * s1)
    }

    /// Normalised magnitude response `|W(nu)| / W(0)` at an offset of `nu`
    /// bins from a tone, in the large-N limit:
    /// `sum_k a_k/2 [sinc(nu-k) + sinc(nu+k)] / a_0`. Used for window-model
    /// peak interpolation.
    pub fn response(self, nu: f64) -> f64 {
        let a = self.coefficients();
        let sinc = |u: f64| {
            if u.abs() < 1e-12 {
                1.0
            } else {
                (PI * u).sin() / (PI * u)
            }
        };
        let r: f64 = a
            .iter()
            .enumerate()
            .map(|(k, &ak)| {
                if k == 0 {
                    ak * sinc(nu)
                } else {
                    0.5 * ak * (sinc(nu - k as f64) + sinc(nu + k as f64))
                }
            })
            .sum();
        (r / a[0]).abs()
    }

    /// Half-width of the main lobe in bins (first null), i.e. the number of
    /// cosine terms; the window-model interpolation is valid inside it.
    pub fn main_lobe_half_width(self) -> usize {
        self.coefficients().len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gains_and_enbw() {
        let n = 4096;
        assert!((Window::Hann.coherent_gain(n) - 0.5).abs() < 1e-12);
        assert!((Window::Hann.enbw_bins(n) - 1.5).abs() < 1e-9);
        assert!((Window::Hamming.enbw_bins(n) - 1.3628).abs() < 1e-3);
        assert!((Window::BlackmanHarris.enbw_bins(n) - 2.0044).abs() < 1e-3);
        assert!((Window::FlatTop.enbw_bins(n) - 3.7702).abs() < 1e-3);
        assert!((Window::Rectangular.enbw_bins(n) - 1.0).abs() < 1e-12);
        let s = Window::Hann.samples(5, Symmetry::Symmetric);
        assert!((s[0] - s[4]).abs() < 1e-15 && (s[2] - 1.0).abs() < 1e-15);
        let p = Window::Hann.periodic(4);
        assert!((p[2] - 1.0).abs() < 1e-15 && p[0].abs() < 1e-15);
    }

    #[test]
    fn flat_top_scalloping_is_tiny() {
        let worst = (0..=50)
            .map(|i| (1.0 - Window::FlatTop.response(i as f64 / 100.0)).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1.2e-3 && worst > 1.0e-3, "scalloping {worst}");
    }
}
