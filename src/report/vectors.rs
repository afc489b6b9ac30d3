//! The filtered-vector part of a report ([`crate::analysis::vectors`]): per
//! shaft with keyphasor events and per channel, 1X and 2X amplitude and
//! phase lag block by block (the APHT list), their mean, and the critical
//! speeds a run-up or coast-down shows in the Bode plot.

use super::ShaftSpeed;
use crate::analysis::vectors::{
    BodeCritical, VectorOptions, VectorPoint, block_revs_for, bode_criticals, filtered_vectors,
    mean_vector,
};
use crate::recording::Recording;
use serde::Serialize;

/// The vectors of one order of one shaft in one channel.
#[derive(Debug, Clone, Serialize)]
pub struct VectorReport {
    pub channel: String,
    pub shaft: String,
    /// `1X1`, `2X1`, `1X2`, ... (order, then the shaft's label).
    pub order: String,
    /// Order number n.
    pub n: u32,
    /// Unit of the amplitudes (the channel's).
    pub unit: String,
    /// Delay removed from the phase, s: the channel's stated anti-alias and
    /// conditioning group delay less its multiplexing offset (the `daq`
    /// metadata), 0 when the log states none.
    pub delay_s: f64,
    /// Where the delay came from: `daq metadata` or `not stated`.
    pub delay_source: String,
    /// Complex mean over the blocks: 0-pk amplitude, phase lag (deg), and
    /// the RMS scatter of the blocks about it relative to the amplitude.
    pub amplitude: f64,
    pub phase_deg: f64,
    pub scatter: f64,
    /// Speed range of the blocks, rpm.
    pub rpm_range: [f64; 2],
    /// One vector per block of [`VectorOptions::block_revs`] revolutions
    /// (run-ups and coast-downs: every block computed; steady speed: at
    /// most [`STEADY_BLOCKS`] of them, evenly spaced, the mean still over
    /// all).
    pub blocks: Vec<VectorPoint>,
    /// Resonances in the Bode plot (run-ups and coast-downs).
    pub criticals: Vec<BodeCritical>,
}

/// Blocks listed per series at steady speed.
pub const STEADY_BLOCKS: usize = 40;

/// Blocks per series, about: the hop between blocks grows beyond the
/// default 3 revolutions on long records.
pub const MAX_BLOCKS: usize = 400;

/// The stated delay of each channel from the `daq` metadata's `channels`
/// table (`filter_delay - sample_delay`, s).
fn stated_delays(rec: &Recording) -> std::collections::BTreeMap<String, f64> {
    let mut out = std::collections::BTreeMap::new();
    let Some(table) = rec
        .metadata
        .get("daq")
        .and_then(|d| d.get("channels"))
        .and_then(|t| serde_json::from_str::<serde_json::Value>(t).ok())
    else {
        return out;
    };
    for ch in table.as_array().into_iter().flatten() {
        let (Some(name), Some(fd)) = (
            ch.get("name").and_then(|v| v.as_str()),
            ch.get("filter_delay").and_then(|v| v.as_f64()),
        ) else {
            continue;
        };
        let sd = ch
            .get("sample_delay")
            .and_then(|v| v.as_f64())
            .unwrap_or(0.0);
        if (fd - sd).is_finite() {
            out.insert(name.to_string(), fd - sd);
        }
    }
    out
}

/// Vectors of the channels `(name, unit, values, fs, t0)` against every
/// shaft's keyphasor (`shafts` in report order; shafts without enough
/// events are skipped).
pub fn vector_reports(
    rec: &Recording,
    shafts: &[ShaftSpeed],
    channels: &[(&str, &str, &[f64], f64, f64)],
) -> Vec<VectorReport> {
    let delays = stated_delays(rec);
    let mut out = Vec::new();
    for s in shafts {
        let kp = super::subharmonic::keyphasor_times(rec, &s.name);
        let ratios: Vec<f64> = shafts
            .iter()
            .filter(|x| x.name != s.name && s.hz > 0.0)
            .map(|x| x.hz / s.hz)
            .collect();
        let (block_revs, _) = block_revs_for(&ratios);
        let mut o = VectorOptions {
            block_revs,
            ..VectorOptions::default()
        };
        if kp.len() <= o.block_revs {
            continue;
        }
        // at most about MAX_BLOCKS blocks per series
        o.hop_revs = o.hop_revs.max(kp.len().div_ceil(MAX_BLOCKS));
        for &(name, unit, values, fs, t0) in channels {
            let (delay, source) = match delays.get(name) {
                Some(&d) => (d, "daq metadata"),
                None => (0.0, "not stated"),
            };
            let Ok(orders) = filtered_vectors(values, fs, t0, &kp, delay, &o) else {
                continue;
            };
            for ov in orders {
                let Some((amplitude, phase_deg, scatter)) = mean_vector(&ov.points) else {
                    continue;
                };
                let (lo, hi) = ov.points.iter().fold((f64::INFINITY, 0.0f64), |(l, h), p| {
                    (l.min(p.rpm), h.max(p.rpm))
                });
                let criticals = bode_criticals(&ov.points, o.block_revs.div_ceil(o.hop_revs));
                let mut blocks = ov.points;
                let transient = hi >= 1.1 * lo && blocks.len() >= 5;
                if !transient && blocks.len() > STEADY_BLOCKS {
                    let step = blocks.len().div_ceil(STEADY_BLOCKS);
                    blocks = blocks.into_iter().step_by(step).collect();
                }
                out.push(VectorReport {
                    channel: name.to_string(),
                    shaft: s.name.clone(),
                    order: format!("{}{}", ov.order, s.label),
                    n: ov.order,
                    unit: unit.to_string(),
                    delay_s: delay,
                    delay_source: source.into(),
                    amplitude,
                    phase_deg,
                    scatter,
                    rpm_range: [lo, hi],
                    criticals,
                    blocks,
                });
            }
        }
    }
    out
}

/// Whether the vectors span a speed range worth a Bode and polar plot (10 %).
pub fn is_transient(v: &VectorReport) -> bool {
    v.rpm_range[1] >= 1.1 * v.rpm_range[0] && v.blocks.len() >= 5
}

#[cfg(test)]
mod tests {
    #[test]
    fn steady_series_list_a_few_blocks() {
        let n = 230usize;
        let step = n.div_ceil(super::STEADY_BLOCKS);
        assert!((0..n).step_by(step).count() <= super::STEADY_BLOCKS);
    }
}
