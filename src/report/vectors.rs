//! The filtered-vector part of a report ([`crate::analysis::vectors`]): per
//! shaft with keyphasor events and per channel, 1X and 2X amplitude and
//! phase lag block by block (the APHT list), their mean, and the critical
//! speeds a run-up or coast-down shows in the Bode plot.

use super::ShaftSpeed;
use crate::analysis::vectors::{
    BodeCritical, VectorOptions, VectorPoint, block_revs_for, bode_criticals, filtered_vectors,
    is_speed_sweep, mean_vector, slow_roll_compensate,
};
use crate::recording::Recording;
use serde::Serialize;

/// The vectors of one order of one shaft in one channel.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct VectorReport {
    pub channel: String,
    pub shaft: String,
    /// `1X1`, `2X1`, `1X2`, ... (order, then the shaft's label).
    pub order: String,
    /// Order number n.
    #[schemars(range(min = 1))]
    pub n: u32,
    /// Unit of the amplitudes (the channel's).
    pub unit: String,
    /// Delay removed from the phase, s: the channel's stated anti-alias and
    /// conditioning group delay less its multiplexing offset (the `daq`
    /// metadata), 0 when the log states none.
    pub delay_s: f64,
    /// Where the delay came from: `daq metadata` or `not stated`.
    #[schemars(extend("enum" = ["daq metadata", "not stated"]))]
    pub delay_source: String,
    /// Complex mean over the blocks: 0-pk amplitude, phase lag (deg), and
    /// the RMS scatter of the blocks about it relative to the amplitude.
    pub amplitude: f64,
    /// Phase lag of the complex mean, deg in `[0, 360)`.
    pub phase_deg: f64,
    /// RMS distance of the blocks from their mean, relative to its
    /// amplitude.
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
    /// The slow-roll vector subtracted (`--slow-roll`), else null.
    pub slow_roll: Option<SlowRoll>,
}

/// A subtracted slow-roll vector.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct SlowRoll {
    /// Speed range averaged, rpm.
    pub rpm_range: [f64; 2],
    pub amplitude: f64,
    pub phase_deg: f64,
    /// Blocks averaged.
    pub blocks: usize,
}

/// Blocks listed per series at steady speed.
pub const STEADY_BLOCKS: usize = 40;

/// Blocks per series, about: the hop between blocks grows beyond the
/// default 3 revolutions on long records.
pub const MAX_BLOCKS: usize = 400;

/// One channel as [`vector_reports`] reads it.
pub struct VectorChannel<'a> {
    pub name: &'a str,
    pub unit: &'a str,
    pub values: &'a [f64],
    pub fs: f64,
    /// Time of the first sample, s.
    pub t0: f64,
    /// The delay the log states for the channel (`filter_delay -
    /// sample_delay` of the `daq` metadata), s.
    pub delay: Option<f64>,
}

/// Vectors of the `channels` against every shaft's keyphasor (`shafts` in
/// report order; shafts without enough events are skipped).
/// With `slow_roll = Some((lo, hi))` (rpm of each series' own shaft), the
/// mean vector of the blocks in that range is subtracted from every block
/// before the mean and the criticals; a series with no block there is
/// left as it is and named in `warnings`.
pub fn vector_reports(
    rec: &Recording,
    shafts: &[ShaftSpeed],
    channels: &[VectorChannel],
    slow_roll: Option<(f64, f64)>,
    warnings: &mut Vec<String>,
) -> Vec<VectorReport> {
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
        for c in channels {
            let name = c.name;
            let (delay, source) = match c.delay {
                Some(d) => (d, "daq metadata"),
                None => (0.0, "not stated"),
            };
            let Ok(orders) = filtered_vectors(c.values, c.fs, c.t0, &kp, delay, &o) else {
                continue;
            };
            for mut ov in orders {
                let (lo, hi) = ov.points.iter().fold((f64::INFINITY, 0.0f64), |(l, h), p| {
                    (l.min(p.rpm), h.max(p.rpm))
                });
                let mut sr = None;
                if let Some((lo, hi)) = slow_roll {
                    match slow_roll_compensate(&ov.points, lo, hi) {
                        Some((c, (a, p, n))) => {
                            ov.points = c;
                            sr = Some(SlowRoll {
                                rpm_range: [lo, hi],
                                amplitude: a,
                                phase_deg: p,
                                blocks: n,
                            });
                        }
                        None if !ov.points.is_empty() => warnings.push(format!(
                            "--slow-roll {lo}-{hi} rpm: {name} {}X against {}: no block in that range \
                             (its blocks span {lo:.0}-{hi:.0} rpm); not compensated",
                            ov.order,
                            s.name,
                        )),
                        None => {}
                    }
                }
                let Some((amplitude, phase_deg, scatter)) = mean_vector(&ov.points) else {
                    continue;
                };
                let criticals = bode_criticals(&ov.points, o.block_revs.div_ceil(o.hop_revs));
                let blocks = if is_speed_sweep(lo, hi, ov.points.len()) {
                    ov.points
                } else {
                    thinned(ov.points, STEADY_BLOCKS)
                };
                out.push(VectorReport {
                    channel: name.to_string(),
                    shaft: s.name.clone(),
                    order: format!("{}{}", ov.order, s.label),
                    n: ov.order,
                    unit: c.unit.to_string(),
                    delay_s: delay,
                    delay_source: source.into(),
                    amplitude,
                    phase_deg,
                    scatter,
                    rpm_range: [lo, hi],
                    criticals,
                    blocks,
                    slow_roll: sr,
                });
            }
        }
    }
    out
}

/// At most `max` of `blocks`, evenly spaced from the first.
fn thinned(blocks: Vec<VectorPoint>, max: usize) -> Vec<VectorPoint> {
    if blocks.len() <= max {
        return blocks;
    }
    let step = blocks.len().div_ceil(max);
    blocks.into_iter().step_by(step).collect()
}

/// Whether the vectors span a speed range worth a Bode and polar plot
/// ([`is_speed_sweep`]).
pub fn is_transient(v: &VectorReport) -> bool {
    is_speed_sweep(v.rpm_range[0], v.rpm_range[1], v.blocks.len())
}

/// The critical speeds the log's own rig predicts, for a simulated log
/// with a speed ramp (the `rig` and `run` metadata, as `rotordaq campbell`
/// computes them: modes linearized about static equilibrium, each shaft's
/// 1X line against the forward branches), and each Bode critical beside
/// the nearest prediction for its shaft.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct ModelCriticals {
    /// What was swept: shaft and rpm range.
    pub swept_shaft: String,
    pub swept_rpm: [f64; 2],
    /// Predicted critical speeds: exciting shaft, its rpm, and the mode.
    pub predicted: Vec<PredictedCritical>,
    /// Bode critical speeds of the 1X series beside the nearest prediction
    /// of the same shaft (within 15 %).
    pub comparisons: Vec<CriticalComparison>,
}

/// A critical speed the rig model predicts.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct PredictedCritical {
    pub shaft: String,
    pub rpm: f64,
    pub frequency_hz: f64,
    /// Branch number (1-based) of the Campbell diagram.
    pub mode: usize,
}

/// A Bode critical speed beside the nearest prediction of its shaft.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct CriticalComparison {
    pub channel: String,
    pub order: String,
    pub bode_rpm: f64,
    pub model_rpm: f64,
    /// `100 (bode / model - 1)`.
    pub deviation_pct: f64,
}

/// Points of the sweep behind [`model_criticals`].
const SWEEP_POINTS: usize = 41;

/// [`ModelCriticals`] when the log carries its rig and run and has 1X
/// series over a speed range; `Err` with the reason when it has the series
/// but the model cannot be rebuilt (a warning for the report).
pub fn model_criticals(
    rec: &Recording,
    vectors: &[VectorReport],
) -> Option<Result<ModelCriticals, String>> {
    let transient: Vec<&VectorReport> = vectors
        .iter()
        .filter(|v| v.n == 1 && is_transient(v))
        .collect();
    if transient.is_empty() {
        return None;
    }
    let rig_json = rec.metadata.get("rig")?.get("json")?;
    let run_json = rec.metadata.get("run")?.get("json")?;
    Some(predict(rig_json, run_json, &transient))
}

fn predict(
    rig_json: &str,
    run_json: &str,
    transient: &[&VectorReport],
) -> Result<ModelCriticals, String> {
    let rig: crate::config::RigConfig = serde_json::from_str(rig_json)
        .map_err(|e| format!("rig metadata: not a rig config ({e})"))?;
    let run: crate::config::RunConfig = serde_json::from_str(run_json)
        .map_err(|e| format!("run metadata: not a run config ({e})"))?;
    let model = crate::model::Model::build(&rig, run.fault.as_ref())
        .map_err(|e| format!("rig metadata: {e}"))?;
    let swept = model
        .shafts
        .first()
        .cloned()
        .ok_or("rig metadata: no shaft")?;
    let ratio_of = |shaft: &str| -> Option<f64> {
        let r = run.speeds.get(shaft)? / run.speeds.get(&swept)?;
        r.is_finite().then_some(r)
    };
    // the swept shaft's range covering every series, 10 % wider
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for v in transient {
        if let Some(r) = ratio_of(&v.shaft).filter(|r| *r > 0.0) {
            lo = lo.min(v.rpm_range[0] / r);
            hi = hi.max(v.rpm_range[1] / r);
        }
    }
    if !(hi > lo && lo.is_finite()) {
        return Err("run metadata: no speed ratio for the keyphasor shafts".into());
    }
    let (lo, hi) = (0.9 * lo, 1.1 * hi);
    let rpms: Vec<f64> = (0..SWEEP_POINTS)
        .map(|i| lo + (hi - lo) * i as f64 / (SWEEP_POINTS - 1) as f64)
        .collect();
    let sweep = crate::solver::modal::CampbellSweep::new(&model, &run, &swept, &rpms, 10)
        .map_err(|e| format!("Campbell sweep of the log's rig: {e}"))?;
    let mut predicted = Vec::new();
    for (shaft, cs) in sweep.criticals_1x() {
        for c in cs {
            predicted.push(PredictedCritical {
                shaft: shaft.clone(),
                rpm: c.exciting_rpm,
                frequency_hz: c.frequency_hz,
                mode: c.branch + 1,
            });
        }
    }
    let mut comparisons = Vec::new();
    for v in transient {
        for c in &v.criticals {
            let near = predicted
                .iter()
                .filter(|p| p.shaft == v.shaft)
                .min_by(|a, b| (a.rpm - c.rpm).abs().total_cmp(&(b.rpm - c.rpm).abs()));
            if let Some(p) = near.filter(|p| (c.rpm / p.rpm - 1.0).abs() <= 0.15) {
                comparisons.push(CriticalComparison {
                    channel: v.channel.clone(),
                    order: v.order.clone(),
                    bode_rpm: c.rpm,
                    model_rpm: p.rpm,
                    deviation_pct: 100.0 * (c.rpm / p.rpm - 1.0),
                });
            }
        }
    }
    Ok(ModelCriticals {
        swept_shaft: swept,
        swept_rpm: [lo, hi],
        predicted,
        comparisons,
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn steady_series_list_a_few_blocks() {
        let p = crate::analysis::vectors::VectorPoint {
            time: 0.0,
            rpm: 4200.0,
            amplitude: 1.0,
            phase_deg: 0.0,
        };
        let blocks: Vec<_> = (0..230)
            .map(|i| crate::analysis::vectors::VectorPoint {
                time: i as f64,
                ..p
            })
            .collect();
        let kept = super::thinned(blocks, super::STEADY_BLOCKS);
        assert!(kept.len() <= super::STEADY_BLOCKS);
        // evenly spaced from the first
        assert_eq!(kept[0].time, 0.0);
        let step = kept[1].time - kept[0].time;
        assert!(kept.windows(2).all(|w| w[1].time - w[0].time == step));
    }
}
