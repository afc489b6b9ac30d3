//! Time-domain features of one channel, chosen to expose a loose pedestal:
//! truncated (clipped-looking) motion raises the plateau shares and skews
//! the peak asymmetry away from 1.

use super::AnalysisError;

/// Statistics of a record. Moments are population moments about the mean.
/// Features that divide by the spread (crest factor, skewness, kurtosis,
/// asymmetry) are NaN for a constant record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaveformFeatures {
    pub mean: f64,
    /// RMS of `x - mean` (AC RMS, i.e. the standard deviation).
    pub rms: f64,
    pub peak_to_peak: f64,
    /// `max(|max - mean|, |min - mean|) / rms` (sqrt 2 for a sine).
    pub crest_factor: f64,
    /// `m3 / m2^1.5` (0 for a sine).
    pub skewness: f64,
    /// Non-excess kurtosis `m4 / m2^2`: 3 for Gaussian noise, 1.5 for a sine.
    pub kurtosis: f64,
    /// Largest sample (raw, not mean-removed).
    pub positive_peak: f64,
    /// Smallest sample (raw, not mean-removed).
    pub negative_peak: f64,
    /// `(max - mean) / (mean - min)`: 1 for a symmetric wave.
    pub peak_asymmetry: f64,
    /// Share of samples `<= min + 0.05 (max - min)`: `acos(0.9)/pi ~ 0.1436`
    /// for a sine.
    pub plateau_share_low: f64,
    /// Share of samples `>= max - 0.05 (max - min)`.
    pub plateau_share_high: f64,
    /// Share of samples at or beyond the ADC limits `(lo, hi)` when given,
    /// else 0.
    pub clipped_share: f64,
}

/// Features of `x`; `adc_limits` are the extreme values the converter can
/// output (in the same units as `x`). Errors on an empty slice.
pub fn waveform_features(
    x: &[f64],
    adc_limits: Option<(f64, f64)>,
) -> Result<WaveformFeatures, AnalysisError> {
    if x.is_empty() {
        return Err(AnalysisError::TooShort { needed: 1, got: 0 });
    }
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let (mut m2, mut m3, mut m4) = (0.0, 0.0, 0.0);
    let (mut max, mut min) = (f64::NEG_INFINITY, f64::INFINITY);
    for &v in x {
        let d = v - mean;
        m2 += d * d;
        m3 += d * d * d;
        m4 += d * d * d * d;
        max = max.max(v);
        min = min.min(v);
    }
    let (m2, m3, m4) = (m2 / n, m3 / n, m4 / n);
    let rms = m2.sqrt();
    let nan_if_flat = |v: f64| if rms > 0.0 { v } else { f64::NAN };
    let band = 0.05 * (max - min);
    let share = |pred: &dyn Fn(f64) -> bool| x.iter().filter(|&&v| pred(v)).count() as f64 / n;
    Ok(WaveformFeatures {
        mean,
        rms,
        peak_to_peak: max - min,
        crest_factor: nan_if_flat((max - mean).abs().max((mean - min).abs()) / rms),
        skewness: nan_if_flat(m3 / (m2 * rms)),
        kurtosis: nan_if_flat(m4 / (m2 * m2)),
        positive_peak: max,
        negative_peak: min,
        peak_asymmetry: nan_if_flat((max - mean) / (mean - min)),
        plateau_share_low: share(&|v| v <= min + band),
        plateau_share_high: share(&|v| v >= max - band),
        clipped_share: adc_limits.map_or(0.0, |(lo, hi)| share(&|v| v <= lo || v >= hi)),
    })
}
