//! `rotordaq compare`: two logs side by side (typically simulated against
//! experimental), made measurable. Each log is analysed on its own with
//! [`crate::report::analyze`] (its own shaft speeds); channels are paired
//! ([`pairing`]); per pair the peak tables are matched in orders and the
//! order amplitudes, waveform features and orbits compared ([`lines`],
//! [`score`]); the diagnoses are compared location by location; and each
//! feature family gets an agreement score in [0, 1]. Serialised as JSON per
//! `schemas/compare.schema.json`; [`html`] renders the overlays. Definitions
//! and thresholds: docs/validation.md.

pub mod html;
pub mod lines;
pub mod pairing;
pub mod score;

use crate::analysis::{Average, Detrend, Scaling, Spectrum, WelchOptions, Window, welch_amplitude};
use crate::diagnosis::{DiagnosisConfig, Finding};
use crate::recording::Recording;
use crate::report::{AnalyzeOptions, Report, SpeedOverride, SpeedsUsed, analyze};
use lines::{Conversion, LineRow, OrderRow};
use pairing::PairedBy;
use score::{DiagnosisRow, FeatureRow, Thresholds};
use serde::Serialize;
use std::fmt::Write;

pub use pairing::{Pairing, pair_channels};

/// What to compare and how.
#[derive(Debug, Clone, Default)]
pub struct CompareOptions {
    /// `--pair A_CHANNEL=B_CHANNEL` entries, applied before the automatic rules.
    pub pairs: Vec<(String, String)>,
    /// Shaft speeds of log A when it has no keyphasor events (as `analyze --speed`).
    pub speeds_a: Vec<SpeedOverride>,
    /// The same for log B.
    pub speeds_b: Vec<SpeedOverride>,
    /// Analysis settings and thresholds used for both logs.
    pub config: DiagnosisConfig,
    /// Agreement thresholds.
    pub thresholds: Thresholds,
}

/// Parses `A_CHANNEL=B_CHANNEL`.
pub fn parse_pair(text: &str) -> Result<(String, String), String> {
    match text.split_once('=') {
        Some((a, b)) if !a.trim().is_empty() && !b.trim().is_empty() => {
            Ok((a.trim().to_string(), b.trim().to_string()))
        }
        _ => Err(format!(
            "--pair `{text}`: expected A_CHANNEL=B_CHANNEL, e.g. prox13x=sensor_1"
        )),
    }
}

/// Speeds of one shaft label in both logs.
#[derive(Debug, Clone, Serialize)]
pub struct SpeedRow {
    /// `X1` or `X2`.
    pub label: String,
    pub shaft_a: String,
    pub shaft_b: String,
    pub rpm_a: f64,
    pub rpm_b: f64,
    /// rpm_b / rpm_a.
    pub ratio: f64,
}

/// The frequency band both logs' spectra are compared over.
#[derive(Debug, Clone, Serialize)]
pub struct Band {
    /// Upper limit, Hz.
    pub fmax_hz: f64,
    /// What set it: `Nyquist of A`, `anti-alias corner of B`, ...
    pub limited_by: String,
    /// Resolution of the common axis (the coarser of the two), Hz.
    pub df_hz: f64,
    pub resolution_a_hz: f64,
    pub resolution_b_hz: f64,
    /// How the spectra are brought onto the common axis.
    pub method: String,
    /// Peak-matching tolerance in Hz (`tolerance_bins` x `df_hz`) and in
    /// orders of A's X1.
    pub tolerance_bins: f64,
    pub tolerance_hz: f64,
    pub tolerance_orders: f64,
}

/// One channel pair.
#[derive(Debug, Clone, Serialize)]
pub struct PairComparison {
    pub channel_a: String,
    pub channel_b: String,
    /// `--pair`, `location`, `location (different sensor kind)`, `name`.
    pub paired_by: String,
    pub kind_a: String,
    pub kind_b: String,
    pub location_a: String,
    pub location_b: String,
    pub unit_a: String,
    pub unit_b: String,
    /// Unit of every amplitude below (A's channel unit, 0-pk).
    pub unit: String,
    /// How B's amplitudes were brought to A's unit.
    pub conversion: String,
    pub band: Band,
    pub lines: Vec<LineRow>,
    pub orders: Vec<OrderRow>,
    pub waveform: Vec<FeatureRow>,
    pub scores: PairScores,
}

/// Scores of one pair (null: nothing to score).
#[derive(Debug, Clone, Serialize)]
pub struct PairScores {
    pub lines: Option<f64>,
    pub orders: Option<f64>,
    pub waveform: Option<f64>,
}

/// Two channels that share a location or name but cannot be compared.
#[derive(Debug, Clone, Serialize)]
pub struct RefusedPair {
    pub channel_a: String,
    pub channel_b: String,
    pub reason: String,
}

/// Two orbits whose probes are paired.
#[derive(Debug, Clone, Serialize)]
pub struct OrbitComparison {
    pub location_a: String,
    pub location_b: String,
    /// A's x and y channels, B's x and y channels.
    pub channels_a: [String; 2],
    pub channels_b: [String; 2],
    pub features: Vec<FeatureRow>,
    pub score: Option<f64>,
}

/// One family's score and verdict.
#[derive(Debug, Clone, Serialize)]
pub struct FamilyScore {
    /// `lines`, `orders`, `orbit`, `waveform`, `diagnosis`.
    pub family: String,
    /// Null when the family has nothing to compare.
    pub score: Option<f64>,
    pub threshold: f64,
    /// score >= threshold (false when null).
    pub same: bool,
}

/// The scores of the whole comparison.
#[derive(Debug, Clone, Serialize)]
pub struct Scores {
    pub families: Vec<FamilyScore>,
    /// Mean of the family scores that are not null.
    pub overall: Option<f64>,
    /// Every scored family at or above its threshold (and at least one scored).
    pub basically_same: bool,
    /// The verdict in words.
    pub verdict: String,
}

/// Each log in brief.
#[derive(Debug, Clone, Serialize)]
pub struct LogSummary {
    pub file: String,
    /// From the `run` metadata (null when not stated).
    pub simulated: Option<bool>,
    pub truncated: bool,
    pub speeds: SpeedsUsed,
    pub channels: Vec<String>,
    pub diagnosis: Vec<Finding>,
    pub warnings: Vec<String>,
}

/// The comparison of log A with log B.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// Format version of this JSON.
    pub compare_version: u32,
    pub a: LogSummary,
    pub b: LogSummary,
    pub speeds: Vec<SpeedRow>,
    pub pairs: Vec<PairComparison>,
    pub unpaired_a: Vec<String>,
    pub unpaired_b: Vec<String>,
    pub refused: Vec<RefusedPair>,
    pub orbits: Vec<OrbitComparison>,
    pub diagnosis: Vec<DiagnosisRow>,
    pub scores: Scores,
}

/// The analyses behind a [`Comparison`] (for the HTML page).
pub struct Analyses {
    pub a: Report,
    pub b: Report,
}

/// Welch amplitude spectrum of `name` with the settings `report` states.
pub fn channel_spectrum(
    rec: &Recording,
    report: &Report,
    name: &str,
    cfg: &DiagnosisConfig,
) -> Result<Spectrum, String> {
    let c = report
        .channels
        .iter()
        .find(|c| c.name == name)
        .ok_or_else(|| format!("{}: no analysed channel `{name}`", report.file))?;
    let wf = rec.waveform(name).map_err(|e| e.to_string())?;
    let n = c.spectrum.segment_len.min(wf.values.len()).max(8);
    let overlap = ((n as f64 * cfg.spectrum.overlap).round() as usize).min(n - 1);
    let o = WelchOptions {
        window: Window::Hann,
        segment_len: n,
        overlap,
        detrend: Detrend::Constant,
        average: Average::Linear,
    };
    welch_amplitude(&wf.values, 1.0 / wf.dt, &o, Scaling::Peak)
        .map_err(|e| format!("{}: channel `{name}`: {e}", report.file))
}

#[allow(clippy::too_many_arguments)]
fn band(
    rec_a: &Recording,
    rec_b: &Recording,
    ca: &crate::report::ChannelReport,
    cb: &crate::report::ChannelReport,
    sa: &Spectrum,
    sb: &Spectrum,
    x1a: f64,
    tol_bins: f64,
) -> Band {
    let ma = pairing::sensor_meta(rec_a);
    let mb = pairing::sensor_meta(rec_b);
    let mut lim = vec![
        (0.5 * ca.sample_rate_hz, "Nyquist of A".to_string()),
        (0.5 * cb.sample_rate_hz, "Nyquist of B".to_string()),
    ];
    if let Some(f) = ma.get(&ca.name).and_then(|m| m.anti_alias_hz) {
        lim.push((f, "anti-alias corner of A".into()));
    }
    if let Some(f) = mb.get(&cb.name).and_then(|m| m.anti_alias_hz) {
        lim.push((f, "anti-alias corner of B".into()));
    }
    let (fmax, by) = lim
        .into_iter()
        .fold((f64::INFINITY, String::new()), |acc, x| {
            if x.0 < acc.0 { x } else { acc }
        });
    let df = sa.df().max(sb.df());
    Band {
        fmax_hz: fmax,
        limited_by: by,
        df_hz: df,
        resolution_a_hz: sa.df(),
        resolution_b_hz: sb.df(),
        method: "each log's Welch amplitude spectrum at its own rate; line amplitudes read from \
                 each spectrum; for the overlays both spectra are linearly interpolated onto \
                 the common axis k x df up to fmax (the time signals are not resampled)"
            .into(),
        tolerance_bins: tol_bins,
        tolerance_hz: tol_bins * df,
        tolerance_orders: tol_bins * df / x1a,
    }
}

/// Analyses `a` and `b` and compares them.
pub fn compare(
    a: &Recording,
    b: &Recording,
    opts: &CompareOptions,
) -> Result<(Comparison, Analyses), String> {
    let ra = analyze(
        a,
        &AnalyzeOptions {
            channels: Vec::new(),
            speeds: opts.speeds_a.clone(),
            config: opts.config.clone(),
            baseline: None,
        },
    )
    .map_err(|e| format!("log A: {e}"))?;
    let rb = analyze(
        b,
        &AnalyzeOptions {
            channels: Vec::new(),
            speeds: opts.speeds_b.clone(),
            config: opts.config.clone(),
            baseline: None,
        },
    )
    .map_err(|e| format!("log B: {e}"))?;
    let pairing = pair_channels(a, &ra, b, &rb, &opts.pairs)?;
    let cfg = &opts.config;
    let tol_bins = cfg.spectrum.label_tolerance_bins;
    let speeds_a = lines::shaft_hz(&ra.speeds);
    let speeds_b = lines::shaft_hz(&rb.speeds);

    let mut pairs = Vec::new();
    let mut refused = Vec::new();
    let mut conversions = Vec::new();
    for (na, nb, by) in &pairing.pairs {
        let (Some(ca), Some(cb)) = (
            ra.channels.iter().find(|c| &c.name == na),
            rb.channels.iter().find(|c| &c.name == nb),
        ) else {
            continue;
        };
        let conv = match Conversion::between(&ca.unit, &cb.unit) {
            Ok(c) => c,
            Err(e) => {
                if *by == PairedBy::Explicit {
                    return Err(format!("--pair {na}={nb}: {e}"));
                }
                refused.push(RefusedPair {
                    channel_a: na.clone(),
                    channel_b: nb.clone(),
                    reason: e,
                });
                continue;
            }
        };
        let sa = channel_spectrum(a, &ra, na, cfg)?;
        let sb = channel_spectrum(b, &rb, nb, cfg)?;
        let band = band(a, b, ca, cb, &sa, &sb, speeds_a.0, tol_bins);
        let lines = lines::peak_table(
            ca,
            &sa,
            speeds_a,
            cb,
            &sb,
            speeds_b,
            conv,
            band.fmax_hz,
            tol_bins,
            cfg.lines.present_over_floor,
        );
        let orders = lines::order_table(ca, cb, conv, band.fmax_hz, cfg.lines.present_over_floor);
        let waveform = score::waveform_rows(
            &ca.waveform,
            &cb.waveform,
            conv.same_quantity().then_some(conv.factor),
        );
        let scores = PairScores {
            lines: score::lines_score(&lines),
            orders: score::orders_score(&orders),
            waveform: score::rows_score(&waveform),
        };
        conversions.push((na.clone(), nb.clone(), conv));
        pairs.push(PairComparison {
            channel_a: na.clone(),
            channel_b: nb.clone(),
            paired_by: by.name().into(),
            kind_a: ca.kind.clone(),
            kind_b: cb.kind.clone(),
            location_a: ca.location.clone(),
            location_b: cb.location.clone(),
            unit_a: ca.unit.clone(),
            unit_b: cb.unit.clone(),
            unit: format!("{} 0-pk", ca.unit),
            conversion: conv.describe(),
            band,
            lines,
            orders,
            waveform,
            scores,
        });
    }

    // Orbits whose x and y probes are paired with the other log's x and y.
    let partner = |n: &str| {
        conversions
            .iter()
            .find(|(x, _, _)| x == n)
            .map(|(_, y, c)| (y.clone(), *c))
    };
    let mut orbits = Vec::new();
    for oa in &ra.orbits {
        let (Some((bx, cx)), Some((by, _))) = (partner(&oa.x_channel), partner(&oa.y_channel))
        else {
            continue;
        };
        let Some(ob) = rb
            .orbits
            .iter()
            .find(|o| o.x_channel == bx && o.y_channel == by)
        else {
            continue;
        };
        if !cx.same_quantity() {
            continue;
        }
        let features = score::orbit_rows(oa, ob, cx.factor);
        orbits.push(OrbitComparison {
            location_a: oa.location.clone(),
            location_b: ob.location.clone(),
            channels_a: [oa.x_channel.clone(), oa.y_channel.clone()],
            channels_b: [ob.x_channel.clone(), ob.y_channel.clone()],
            score: score::rows_score(&features),
            features,
        });
    }

    // Diagnoses at the paired locations.
    let locations: Vec<(String, String)> = pairs
        .iter()
        .map(|p| (p.location_a.clone(), p.location_b.clone()))
        .collect();
    let names =
        |r: &Report| -> Vec<String> { r.speeds.shafts.iter().map(|s| s.name.clone()).collect() };
    let diagnosis = score::diagnosis_rows(
        &ra.diagnosis,
        &rb.diagnosis,
        &names(&ra),
        &names(&rb),
        &locations,
    );

    let th = opts.thresholds;
    let fam = |family: &str, score: Option<f64>, threshold: f64| FamilyScore {
        family: family.into(),
        score,
        threshold,
        same: score.is_some_and(|s| s >= threshold - 1e-12),
    };
    let families = vec![
        fam(
            "lines",
            score::mean(pairs.iter().map(|p| p.scores.lines)),
            th.lines,
        ),
        fam(
            "orders",
            score::mean(pairs.iter().map(|p| p.scores.orders)),
            th.orders,
        ),
        fam(
            "orbit",
            score::mean(orbits.iter().map(|o| o.score)),
            th.orbit,
        ),
        fam(
            "waveform",
            score::mean(pairs.iter().map(|p| p.scores.waveform)),
            th.waveform,
        ),
        fam(
            "diagnosis",
            score::mean(diagnosis.iter().map(|d| Some(d.score))),
            th.diagnosis,
        ),
    ];
    let scored: Vec<&FamilyScore> = families.iter().filter(|f| f.score.is_some()).collect();
    let overall = score::mean(families.iter().map(|f| f.score));
    let basically_same = !scored.is_empty() && scored.iter().all(|f| f.same);
    let verdict = if scored.is_empty() {
        "nothing to compare: no channel pairs".to_string()
    } else if basically_same {
        "basically the same: every scored family is at or above its threshold".to_string()
    } else {
        let off: Vec<String> = scored
            .iter()
            .filter(|f| !f.same)
            .map(|f| {
                format!(
                    "{} {:.2} < {:.2}",
                    f.family,
                    f.score.unwrap_or(0.0),
                    f.threshold
                )
            })
            .collect();
        format!("different: {}", off.join(", "))
    };

    let mut speeds = Vec::new();
    for (k, (sa, sb)) in ra.speeds.shafts.iter().zip(&rb.speeds.shafts).enumerate() {
        speeds.push(SpeedRow {
            label: format!("X{}", k + 1),
            shaft_a: sa.name.clone(),
            shaft_b: sb.name.clone(),
            rpm_a: sa.rpm,
            rpm_b: sb.rpm,
            ratio: sb.rpm / sa.rpm,
        });
    }
    let summary = |rec: &Recording, r: &Report| LogSummary {
        file: r.file.clone(),
        simulated: rec.is_simulated(),
        truncated: r.truncated,
        speeds: r.speeds.clone(),
        channels: r.channels.iter().map(|c| c.name.clone()).collect(),
        diagnosis: r.diagnosis.clone(),
        warnings: r.warnings.clone(),
    };
    let cmp = Comparison {
        compare_version: 1,
        a: summary(a, &ra),
        b: summary(b, &rb),
        speeds,
        pairs,
        unpaired_a: pairing.unpaired_a,
        unpaired_b: pairing.unpaired_b,
        refused,
        orbits,
        diagnosis,
        scores: Scores {
            families,
            overall,
            basically_same,
            verdict,
        },
    };
    Ok((cmp, Analyses { a: ra, b: rb }))
}

fn opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.3}")).unwrap_or_else(|| "n/a".into())
}

fn amp(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        format!("{v}")
    } else {
        format!("{v:.3e}")
    }
}

/// Lines shown per pair in the terminal summary (strongest first).
const TEXT_LINES: usize = 12;

impl Comparison {
    /// The terminal summary.
    pub fn render_text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "A: {}", self.a.file);
        let _ = writeln!(s, "B: {}", self.b.file);
        for (w, l) in [(&self.a.warnings, "A"), (&self.b.warnings, "B")] {
            for x in w {
                let _ = writeln!(s, "  warning ({l}): {x}");
            }
        }
        let _ = writeln!(
            s,
            "speeds: A from {}, B from {}",
            self.a.speeds.source, self.b.speeds.source
        );
        for r in &self.speeds {
            let _ = writeln!(
                s,
                "  {} {}={:.1} rpm / {}={:.1} rpm, B/A {:.5}",
                r.label, r.shaft_a, r.rpm_a, r.shaft_b, r.rpm_b, r.ratio
            );
        }
        for p in &self.pairs {
            let _ = writeln!(
                s,
                "\n{} <-> {} (by {}; {} at {} / {} at {}; conversion: {})",
                p.channel_a,
                p.channel_b,
                p.paired_by,
                p.kind_a,
                p.location_a,
                p.kind_b,
                p.location_b,
                p.conversion
            );
            let _ = writeln!(
                s,
                "  band 0-{:.1} Hz ({}), tolerance {:.3} Hz = {:.4} orders; amplitudes {}",
                p.band.fmax_hz,
                p.band.limited_by,
                p.band.tolerance_hz,
                p.band.tolerance_orders,
                p.unit
            );
            let _ = writeln!(
                s,
                "  {:<10} {:>8} {:>10} {:>10} {:>11} {:>11} {:>8} {:>7}  status",
                "label", "order", "f A (Hz)", "f B (Hz)", "amp A", "amp B", "B/A", "dB"
            );
            let mut rows: Vec<&LineRow> = p.lines.iter().collect();
            rows.sort_by(|x, y| y.weight.total_cmp(&x.weight));
            rows.truncate(TEXT_LINES);
            rows.sort_by(|x, y| x.order.total_cmp(&y.order));
            for r in rows {
                let _ = writeln!(
                    s,
                    "  {:<10} {:>8.3} {:>10.3} {:>10.3} {:>11} {:>11} {:>8.3} {:>7.1}  {}",
                    r.label.as_deref().unwrap_or("-"),
                    r.order,
                    r.frequency_a_hz,
                    r.frequency_b_hz,
                    amp(r.amplitude_a),
                    amp(r.amplitude_b),
                    r.ratio,
                    r.ratio_db,
                    r.status
                );
            }
            if p.lines.len() > TEXT_LINES {
                let _ = writeln!(
                    s,
                    "  ({} more lines in --json/--html)",
                    p.lines.len() - TEXT_LINES
                );
            }
            let ords: Vec<String> = p
                .orders
                .iter()
                .map(|o| {
                    if o.present_a || o.present_b {
                        format!("{} {:.2}", o.label, o.ratio)
                    } else {
                        format!("{} floor", o.label)
                    }
                })
                .collect();
            let _ = writeln!(
                s,
                "  orders B/A ('floor': at the noise floor in both): {}",
                ords.join(", ")
            );
            let _ = writeln!(
                s,
                "  scores: lines {} orders {} waveform {}",
                opt(p.scores.lines),
                opt(p.scores.orders),
                opt(p.scores.waveform)
            );
        }
        for r in &self.refused {
            let _ = writeln!(
                s,
                "\nnot compared: {} <-> {}: {}",
                r.channel_a, r.channel_b, r.reason
            );
        }
        if !self.unpaired_a.is_empty() || !self.unpaired_b.is_empty() {
            let _ = writeln!(
                s,
                "\nunpaired: A [{}], B [{}]",
                self.unpaired_a.join(", "),
                self.unpaired_b.join(", ")
            );
        }
        for o in &self.orbits {
            let _ = writeln!(
                s,
                "\norbit {} / {}: score {}",
                o.location_a,
                o.location_b,
                opt(o.score)
            );
        }
        let _ = writeln!(s, "\ndiagnosis");
        for d in &self.diagnosis {
            let _ = writeln!(
                s,
                "  {} / {} {}: A [{}] B [{}] agreement {:.2}",
                d.location_a,
                d.location_b,
                d.shaft,
                d.faults_a.join(", "),
                d.faults_b.join(", "),
                d.score
            );
        }
        let _ = writeln!(s, "\nagreement scores (threshold)");
        for f in &self.scores.families {
            let _ = writeln!(
                s,
                "  {:<10} {:>6} ({:.2}) {}",
                f.family,
                opt(f.score),
                f.threshold,
                if f.score.is_none() {
                    "n/a"
                } else if f.same {
                    "same"
                } else {
                    "different"
                }
            );
        }
        let _ = writeln!(s, "  overall    {:>6}", opt(self.scores.overall));
        let _ = writeln!(s, "verdict: {}", self.scores.verdict);
        s
    }
}
