//! The keyphasor-synchronous subharmonic tests of a report
//! ([`crate::analysis::synchronous`]): per shaft with keyphasor events and
//! per channel, period 2 and 3, with the combination labels that coincide
//! with 1/2 X and 1/3 X and the verdict the data support.

use super::ShaftSpeed;
use crate::analysis::label_peak;
use crate::analysis::synchronous::{SyncOptions, order_track, subharmonic_test};
use crate::recording::Recording;
use serde::Serialize;

/// One test: a channel, a shaft, a period of 2 or 3 revolutions.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct SubharmonicTestReport {
    pub channel: String,
    pub shaft: String,
    /// `1/2X1`, `1/3X2`, ...
    pub order: String,
    pub frequency_hz: f64,
    /// Revolutions per period: 2 or 3.
    #[schemars(extend("enum" = [2, 3]))]
    pub period_revs: usize,
    /// Blocks of `period_revs` revolutions averaged.
    pub averages: usize,
    /// 0-pk amplitude of the order in the synchronous average.
    pub amplitude: f64,
    /// Residual expected from asynchronous content (standard error).
    pub residual: f64,
    /// `amplitude / residual`: the test statistic.
    pub statistic: f64,
    pub threshold: f64,
    /// `amplitude` over the 1X amplitude of the same average.
    pub relative_to_1x: f64,
    /// Combination tones `m X1 + n X2` within the label tolerance.
    pub coincident: Vec<String>,
    /// `period_N` (locked subharmonic motion), `no_period_N`, or
    /// `ambiguous` (locked, but a combination tone lies within the record's
    /// resolution 1/T: the two shafts are phase-locked and the data cannot
    /// tell a subharmonic from the combination).
    #[schemars(extend("enum" = ["period_2", "no_period_2", "period_3", "no_period_3", "ambiguous"]))]
    pub verdict: String,
    /// One sentence for people.
    pub text: String,
}

/// Keyphasor times (s) of each shaft, from `/daq/keyphasor/<shaft>`
/// (`time`, else the log time), sorted.
pub fn keyphasor_times(rec: &Recording, shaft: &str) -> Vec<f64> {
    let mut t: Vec<f64> = rec
        .keyphasor_events()
        .get(shaft)
        .map(|events| {
            events
                .iter()
                .map(|e| e.at())
                .filter(|x| x.is_finite())
                .collect()
        })
        .unwrap_or_default();
    t.sort_by(f64::total_cmp);
    t
}

/// Runs the tests on the channels `(name, values, fs, t0)`. `tol_hz` is the
/// peak-label tolerance.
pub fn subharmonic_tests(
    rec: &Recording,
    shafts: &[ShaftSpeed],
    channels: &[(&str, &[f64], f64, f64)],
    tol_hz: f64,
) -> Vec<SubharmonicTestReport> {
    let o = SyncOptions::default();
    let x1 = shafts.first().map_or(0.0, |s| s.hz);
    let x2 = shafts.get(1).map(|s| s.hz);
    let mut out = Vec::new();
    for (k, s) in shafts.iter().enumerate().take(2) {
        let kp = keyphasor_times(rec, &s.name);
        if kp.len() < crate::analysis::synchronous::BLOCK_REVS * o.min_averages + 1 {
            continue;
        }
        for &(name, values, fs, t0) in channels {
            let Ok(revs) = order_track(values, fs, t0, &kp, o.samples_per_rev) else {
                continue;
            };
            let duration = values.len() as f64 / fs;
            for p in [2usize, 3] {
                let Ok(st) = subharmonic_test(&revs, p, &o) else {
                    continue;
                };
                let f = s.hz / p as f64;
                let order = format!("1/{p}X{}", k + 1);
                let labels = label_peak(f, x1, x2, tol_hz);
                let coincident: Vec<String> = labels
                    .iter()
                    .filter(|l| l.fraction.is_none())
                    .map(|l| l.name.clone())
                    .collect();
                let exact = labels
                    .iter()
                    .any(|l| l.fraction.is_none() && l.error_hz.abs() < 1.0 / duration);
                let verdict = match (st.locked, exact) {
                    (false, _) => format!("no_period_{p}"),
                    (true, false) => format!("period_{p}"),
                    (true, true) => "ambiguous".to_string(),
                };
                let motion = if p == 2 { "period-2" } else { "period-3" };
                let stat = format!("statistic {:.2}, threshold {}", st.ratio, o.threshold);
                let finding = match verdict.as_str() {
                    "ambiguous" => format!(
                        "locked to the keyphasor ({stat}), but the speed ratio is rational within 1/T = {:.3} Hz, so {motion} motion and the combination tone cannot be told apart",
                        1.0 / duration
                    ),
                    v if v.starts_with("no_") => format!("no {motion} motion ({stat})"),
                    _ => format!(
                        "{motion} motion ({stat}, {:.2e} of 1X)",
                        st.amplitude / st.amplitude_1x
                    ),
                };
                let text = if coincident.is_empty() {
                    format!("{name}: {order}: keyphasor-synchronous test: {finding}")
                } else {
                    format!(
                        "{name}: line at {order} coincides with {}; keyphasor-synchronous test: {finding}",
                        coincident.join(" = ")
                    )
                };
                out.push(SubharmonicTestReport {
                    channel: name.to_string(),
                    shaft: s.name.clone(),
                    order,
                    frequency_hz: f,
                    period_revs: p,
                    averages: st.averages,
                    amplitude: st.amplitude,
                    residual: st.residual,
                    statistic: st.ratio,
                    threshold: o.threshold,
                    relative_to_1x: st.amplitude / st.amplitude_1x,
                    coincident,
                    verdict,
                    text,
                });
            }
        }
    }
    out
}
