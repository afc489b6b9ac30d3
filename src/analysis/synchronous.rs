//! Keyphasor-synchronous test of period doubling and tripling.
//!
//! A spectral line at 1/2 X or 1/3 X of a shaft is no proof of subharmonic
//! motion: at the paper's speed pairs the combination tones 3X1 - 2X2
//! (case 1) and 2X2 - 2X1 (case 2) fall on 1/3 X2 and 1/2 X1 exactly. This
//! module tells them apart where the data can:
//!
//! 1. [`order_track`] resamples a channel to `samples_per_rev` points per
//!    revolution between consecutive keyphasor events (linear interpolation
//!    in time, the shaft angle taken as linear in time within a revolution).
//! 2. [`subharmonic_test`] cuts the revolutions into `M` consecutive,
//!    non-overlapping blocks of [`BLOCK_REVS`] = 12 revolutions (a period of
//!    both 2 and 3), applies a periodic Hann window to each block and takes
//!    the complex amplitude `c_m` of the 1/p order, p = 2 or 3 (DFT bin
//!    `12 / p` of the `12 N`-point block, scaled
//!    to 0-pk by `2 / sum(w)`). Motion of period `p` revolutions is the same
//!    in every block, so the mean `c` (the bin of the windowed synchronous
//!    average) keeps it; content not locked to this shaft's keyphasor (the
//!    other shaft's lines, its combination tones when the speed ratio is not
//!    exactly rational, noise) has a phase that changes from block to block
//!    and averages down as `1/sqrt(M)`. The Hann window keeps the shaft's
//!    other locked orders (1/2, 1/3, integer) out of the tested bin exactly,
//!    and cuts the leakage of strong asynchronous
//!    lines (the other shaft's 1X) that would otherwise dominate the
//!    residual.
//!
//! The statistic is `ratio = |mean c_m| / se`, with the standard error
//! `se = sqrt(sum |c_m - mean c|^2 / (M (M - 1)))`: the residual that
//! asynchronous content leaves in the average. Without locked content,
//! `ratio^2` is about exponentially distributed with mean 1 for large `M`
//! (`P(ratio > 4)` is about `exp(-16)`; `(1 + 16/(M-1))^-(M-1)`, 2.4e-4, at
//! `M = 8`).

use super::{AnalysisError, invalid};

/// Settings of [`subharmonic_test`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SyncOptions {
    /// Resampled points per revolution (default 128).
    pub samples_per_rev: usize,
    /// Fewest blocks of [`BLOCK_REVS`] revolutions for a verdict (default 8).
    pub min_averages: usize,
    /// `ratio` at or above which the 1/p order counts as locked (default 4).
    pub threshold: f64,
    /// Smallest locked 1/p amplitude, relative to the 1X amplitude of the
    /// same synchronous average, that counts as motion (default 1e-3): a
    /// numerically locked but negligible residue is not a subharmonic.
    pub min_rel_to_1x: f64,
}

impl Default for SyncOptions {
    fn default() -> Self {
        SyncOptions {
            samples_per_rev: 128,
            min_averages: 8,
            threshold: 4.0,
            min_rel_to_1x: 1e-3,
        }
    }
}

/// Result of one keyphasor-synchronous test.
#[derive(Debug, Clone, PartialEq)]
pub struct SubharmonicStat {
    /// Block length `p` in revolutions (2: period doubling, 3: tripling).
    pub period_revs: usize,
    /// Number of blocks `M` (of [`BLOCK_REVS`] revolutions) averaged.
    pub averages: usize,
    /// 0-pk amplitude of the 1/p order in the `p`-revolution synchronous
    /// average (`|mean c_m|`), signal units.
    pub amplitude: f64,
    /// Expected residual of asynchronous content at that order (`se`).
    pub residual: f64,
    /// `amplitude / residual`.
    pub ratio: f64,
    /// RMS over blocks of `|c_m|`: the line's level without averaging.
    pub block_rms: f64,
    /// 0-pk amplitude of 1X in the same synchronous average.
    pub amplitude_1x: f64,
    /// `ratio >= threshold` and `amplitude >= min_rel_to_1x * amplitude_1x`.
    pub locked: bool,
}

/// Resamples `values` (sampled at `fs`, first sample at time `t0`) to
/// `samples_per_rev` points per revolution between consecutive `keyphasor`
/// times (s, increasing). Revolutions not wholly inside the record are left
/// out. Returns one row per revolution.
pub fn order_track(
    values: &[f64],
    fs: f64,
    t0: f64,
    keyphasor: &[f64],
    samples_per_rev: usize,
) -> Result<Vec<Vec<f64>>, AnalysisError> {
    Ok(
        order_track_indexed(values, fs, t0, keyphasor, samples_per_rev)?
            .into_iter()
            .map(|(_, row)| row)
            .collect(),
    )
}

/// Like [`order_track`], each revolution with the index `k` of its first
/// keyphasor time (the revolution from `keyphasor[k]` to `keyphasor[k + 1]`).
pub fn order_track_indexed(
    values: &[f64],
    fs: f64,
    t0: f64,
    keyphasor: &[f64],
    samples_per_rev: usize,
) -> Result<Vec<(usize, Vec<f64>)>, AnalysisError> {
    if !(fs > 0.0 && fs.is_finite() && t0.is_finite()) {
        return invalid("sampling rate must be positive and t0 finite");
    }
    if samples_per_rev < 4 {
        return invalid("samples_per_rev must be at least 4");
    }
    if values.len() < 2 {
        return Err(AnalysisError::TooShort {
            needed: 2,
            got: values.len(),
        });
    }
    let last = (values.len() - 1) as f64;
    let mut revs = Vec::new();
    for (i, w) in keyphasor.windows(2).enumerate() {
        let (a, b) = (w[0], w[1]);
        if !(b > a) || !a.is_finite() || !b.is_finite() {
            continue;
        }
        let (ia, ib) = ((a - t0) * fs, (b - t0) * fs);
        if ia < 0.0 || ib > last {
            continue;
        }
        let row = (0..samples_per_rev)
            .map(|j| {
                let x = ia + (ib - ia) * j as f64 / samples_per_rev as f64;
                let k = (x.floor() as usize).min(values.len() - 2);
                let u = x - k as f64;
                values[k] * (1.0 - u) + values[k + 1] * u
            })
            .collect();
        revs.push((i, row));
    }
    Ok(revs)
}

/// Revolutions per block: a multiple of 2 and 3, so that 1/2 X (bin 6),
/// 1/3 X (bin 4) and the integer orders (bins 12, 24, ...) are exact bins
/// at least two apart, which a Hann window's main lobe (one bin either
/// side) keeps separate.
pub const BLOCK_REVS: usize = 12;

/// Complex DFT bin `k` of `x * w`, scaled to a 0-pk amplitude
/// (`2 / sum(w)`).
fn bin(x: &[f64], w: &[f64], k: usize) -> (f64, f64) {
    let l = x.len() as f64;
    let (mut re, mut im) = (0.0, 0.0);
    for (j, (v, wj)) in x.iter().zip(w).enumerate() {
        let ph = -2.0 * std::f64::consts::PI * (k * j) as f64 / l;
        re += v * wj * ph.cos();
        im += v * wj * ph.sin();
    }
    let s: f64 = w.iter().sum();
    (2.0 * re / s, 2.0 * im / s)
}

/// Tests the order-tracked revolutions `revs` (from [`order_track`]) for
/// motion of period `period_revs` (2 or 3) revolutions; see the module doc
/// for the statistic. Consecutive revolutions are taken as blocks of
/// [`BLOCK_REVS`] from the first; a trailing partial block is dropped.
pub fn subharmonic_test(
    revs: &[Vec<f64>],
    period_revs: usize,
    o: &SyncOptions,
) -> Result<SubharmonicStat, AnalysisError> {
    if !(2..=3).contains(&period_revs) {
        return invalid("period_revs must be 2 or 3");
    }
    let n = revs.first().map_or(0, Vec::len);
    if n < 4 || revs.iter().any(|r| r.len() != n) {
        return invalid("revolutions must all have the same number (>= 4) of samples");
    }
    let span = BLOCK_REVS;
    let m = revs.len() / span;
    let needed = o.min_averages.max(2);
    if m < needed {
        return Err(AnalysisError::TooShort {
            needed: needed * span,
            got: revs.len(),
        });
    }
    let mut cs = Vec::with_capacity(m);
    let len = n * span;
    let w = super::Window::Hann.periodic(len);
    let mut avg = vec![0.0; len];
    let mut block = Vec::with_capacity(len);
    for b in 0..m {
        block.clear();
        for r in &revs[b * span..(b + 1) * span] {
            block.extend_from_slice(r);
        }
        for (a, v) in avg.iter_mut().zip(&block) {
            *a += v / m as f64;
        }
        cs.push(bin(&block, &w, BLOCK_REVS / period_revs));
    }
    let mean = (
        cs.iter().map(|c| c.0).sum::<f64>() / m as f64,
        cs.iter().map(|c| c.1).sum::<f64>() / m as f64,
    );
    let ss: f64 = cs
        .iter()
        .map(|c| (c.0 - mean.0).powi(2) + (c.1 - mean.1).powi(2))
        .sum();
    let residual = (ss / (m * (m - 1)) as f64).sqrt();
    let amplitude = mean.0.hypot(mean.1);
    let block_rms = (cs.iter().map(|c| c.0 * c.0 + c.1 * c.1).sum::<f64>() / m as f64).sqrt();
    let x1 = bin(&avg, &w, span);
    let amplitude_1x = x1.0.hypot(x1.1);
    let ratio = if residual > 0.0 {
        amplitude / residual
    } else if amplitude > 0.0 {
        f64::INFINITY
    } else {
        0.0
    };
    Ok(SubharmonicStat {
        period_revs,
        averages: m,
        amplitude,
        residual,
        ratio,
        block_rms,
        amplitude_1x,
        locked: ratio >= o.threshold && amplitude >= o.min_rel_to_1x * amplitude_1x,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn bin_scales_to_zero_to_peak() {
        let x: Vec<f64> = (0..64)
            .map(|j| 0.7 * (2.0 * PI * 3.0 * j as f64 / 64.0 + 0.3).cos())
            .collect();
        let (re, im) = bin(&x, &vec![1.0; 64], 3);
        assert!((re.hypot(im) - 0.7).abs() < 1e-12);
        assert!((im.atan2(re) - 0.3).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_parameters() {
        let revs = vec![vec![0.0; 8]; 40];
        assert!(subharmonic_test(&revs, 4, &SyncOptions::default()).is_err());
        assert!(subharmonic_test(&revs[..6], 2, &SyncOptions::default()).is_err());
        assert!(order_track(&[0.0; 10], 0.0, 0.0, &[0.0, 1.0], 16).is_err());
    }
}
