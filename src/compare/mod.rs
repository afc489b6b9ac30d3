//! `rotordaq compare`: two logs side by side (typically simulated against
//! experimental), made measurable. Each log is analysed on its own with
//! [`crate::report::analyze`] (its own shaft speeds); channels are paired
//! ([`pairing`]); per pair the peak tables are matched in orders and the
//! order amplitudes, waveform features and orbits compared ([`lines`],
//! [`score`]), both as absolute levels and as patterns normalized to each
//! log's 1X; the diagnoses are compared location by location; and each
//! feature family gets an agreement score in [0, 1], labelled `absolute`
//! or `pattern`. When the two logs' speeds differ by more than
//! [`ORDER_AXIS_ABOVE`] the overlays are drawn in orders of X1. Serialised as JSON per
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
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct SpeedRow {
    /// `X1` or `X2`.
    #[schemars(extend("enum" = ["X1", "X2"]))]
    pub label: String,
    pub shaft_a: String,
    pub shaft_b: String,
    pub rpm_a: f64,
    pub rpm_b: f64,
    /// rpm_b / rpm_a.
    pub ratio: f64,
}

/// The two logs' X1 speeds differ by more than this share: the overlays
/// and the common band are in orders of X1, not in Hz.
pub const ORDER_AXIS_ABOVE: f64 = 0.03;

/// The axis the spectra are compared and drawn on: orders of each log's
/// X1 when the X1 speeds differ by more than 3 %, else Hz.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct Axis {
    /// `order` (orders of each log's X1) or `hz`.
    #[schemars(extend("enum" = ["order", "hz"]))]
    pub kind: String,
    /// The reference shaft label (`X1`) and each log's shaft there.
    #[schemars(extend("const" = "X1"))]
    pub reference: String,
    pub shaft_a: String,
    pub shaft_b: String,
    pub x1_a_hz: f64,
    pub x1_b_hz: f64,
    /// X1 of B over X1 of A.
    pub speed_ratio: f64,
    /// In words: why this axis.
    pub reason: String,
}

/// The frequency band both logs' spectra are compared over.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct Band {
    /// Upper limit, Hz (on the order axis: A's limit; B's is `fmax_b_hz`).
    pub fmax_hz: f64,
    /// Upper limit of B in Hz (equal to `fmax_hz` on the Hz axis).
    pub fmax_b_hz: f64,
    /// The same limit in orders of each log's X1.
    pub fmax_orders: f64,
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
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct PairComparison {
    pub channel_a: String,
    pub channel_b: String,
    /// `--pair`, `location`, `location (different sensor kind)`, `name`,
    /// `role`.
    #[schemars(extend("enum" = ["--pair", "location", "location (different sensor kind)", "name", "role"]))]
    pub paired_by: String,
    /// How the pair was made, in words (role pairs; else empty).
    pub pairing_note: String,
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
    /// Whether absolute levels are compared (false: units without a
    /// conversion, pattern only).
    pub absolute: bool,
    /// Each log's 1X1 amplitude (the pattern reference; null when it is
    /// not a line above the noise floor), in `unit` (B: in its own scale
    /// when `absolute` is false).
    pub one_x_a: Option<f64>,
    pub one_x_b: Option<f64>,
    pub band: Band,
    pub lines: Vec<LineRow>,
    pub orders: Vec<OrderRow>,
    pub waveform: Vec<FeatureRow>,
    pub scores: PairScores,
    /// The conversion itself.
    #[serde(skip)]
    pub conv: Conversion,
}

/// Scores of one pair (null: nothing to score). `lines`, `orders`,
/// `waveform` are absolute; `lines_pattern`, `harmonics`, `waveform_shape`
/// are pattern scores.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct PairScores {
    #[schemars(range(min = 0, max = 1))]
    pub lines: Option<f64>,
    #[schemars(range(min = 0, max = 1))]
    pub orders: Option<f64>,
    #[schemars(range(min = 0, max = 1))]
    pub waveform: Option<f64>,
    #[schemars(range(min = 0, max = 1))]
    pub lines_pattern: Option<f64>,
    #[schemars(range(min = 0, max = 1))]
    pub harmonics: Option<f64>,
    #[schemars(range(min = 0, max = 1))]
    pub waveform_shape: Option<f64>,
}

/// Two orbits whose probes are paired.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct OrbitComparison {
    pub location_a: String,
    pub location_b: String,
    /// A's x and y channels, B's x and y channels.
    pub channels_a: [String; 2],
    pub channels_b: [String; 2],
    pub features: Vec<FeatureRow>,
    /// Absolute (sizes) and pattern (shape, whirl) scores.
    #[schemars(range(min = 0, max = 1))]
    pub score: Option<f64>,
    #[schemars(range(min = 0, max = 1))]
    pub shape_score: Option<f64>,
}

/// One family's score and verdict.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct FamilyScore {
    /// `lines`, `orders`, `orbit`, `waveform` (absolute), `lines_pattern`,
    /// `harmonics`, `orbit_shape`, `waveform_shape` (pattern), `diagnosis`.
    #[schemars(extend("enum" = [
        "lines", "orders", "orbit", "waveform", "lines_pattern", "harmonics", "orbit_shape",
        "waveform_shape", "diagnosis"
    ]))]
    pub family: String,
    /// `absolute`, `pattern` or `verdict` (diagnosis).
    #[schemars(extend("enum" = ["absolute", "pattern", "verdict"]))]
    pub basis: String,
    /// Null when the family has nothing to compare.
    #[schemars(range(min = 0, max = 1))]
    pub score: Option<f64>,
    pub threshold: f64,
    /// score >= threshold (false when null).
    pub same: bool,
}

/// The scores of the whole comparison.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct Scores {
    pub families: Vec<FamilyScore>,
    /// Mean of the family scores that are not null.
    #[schemars(range(min = 0, max = 1))]
    pub overall: Option<f64>,
    /// Mean of the scored absolute families, and of the pattern families.
    #[schemars(range(min = 0, max = 1))]
    pub absolute: Option<f64>,
    #[schemars(range(min = 0, max = 1))]
    pub pattern: Option<f64>,
    /// Every scored family at or above its threshold (and at least one scored).
    pub basically_same: bool,
    /// The verdict in words.
    pub verdict: String,
}

/// Each log in brief.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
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

/// The comparison of log A with log B: the output of `rotordaq compare
/// A.mcap B.mcap --json OUT` (compare_version 2). Amplitudes are 0-pk in
/// the unit of log A's channel (B converted, see `conversion`; in B's own
/// scale when the pair's `absolute` is false); ratios are B/A. Scores are
/// in [0, 1], null when the family had nothing to compare; each family is
/// labelled `absolute` (levels, needs a unit conversion), `pattern`
/// (level-free: normalized to each log's 1X, or shape numbers) or
/// `verdict` (diagnosis). Non-finite numbers are written as null. See
/// docs/validation.md.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
#[schemars(title = "rotordaq.Comparison")]
pub struct Comparison {
    /// Format version of this JSON.
    #[schemars(extend("const" = 2))]
    pub compare_version: u32,
    pub a: LogSummary,
    pub b: LogSummary,
    pub speeds: Vec<SpeedRow>,
    pub axis: Axis,
    pub pairs: Vec<PairComparison>,
    pub unpaired_a: Vec<String>,
    pub unpaired_b: Vec<String>,
    /// Pairs compared by pattern only, ambiguous roles, ...
    pub warnings: Vec<String>,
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

/// The upper limit of one channel: its Nyquist frequency or its stated
/// anti-alias corner, whichever is lower, with what set it.
fn channel_limit(rec: &Recording, c: &crate::report::ChannelReport, log: &str) -> (f64, String) {
    let m = pairing::sensor_meta(rec);
    let mut lim = (0.5 * c.sample_rate_hz, format!("Nyquist of {log}"));
    if let Some(f) = m.get(&c.name).and_then(|m| m.anti_alias_hz)
        && f < lim.0
    {
        lim = (f, format!("anti-alias corner of {log}"));
    }
    lim
}

#[allow(clippy::too_many_arguments)]
fn band(
    rec_a: &Recording,
    rec_b: &Recording,
    ca: &crate::report::ChannelReport,
    cb: &crate::report::ChannelReport,
    sa: &Spectrum,
    sb: &Spectrum,
    axis: &Axis,
    tol_bins: f64,
) -> Band {
    let (la, by_a) = channel_limit(rec_a, ca, "A");
    let (lb, by_b) = channel_limit(rec_b, cb, "B");
    let (x1a, x1b) = (axis.x1_a_hz, axis.x1_b_hz);
    let (fmax_a, fmax_b, by) = if axis.kind == "order" {
        // The common band in orders: each log to the same order.
        if la / x1a <= lb / x1b {
            (la, la / x1a * x1b, by_a)
        } else {
            (lb / x1b * x1a, lb, by_b)
        }
    } else if la <= lb {
        (la, la, by_a)
    } else {
        (lb, lb, by_b)
    };
    let df = sa.df().max(sb.df());
    let method = if axis.kind == "order" {
        "each log's Welch amplitude spectrum at its own rate; line amplitudes read from each \
         spectrum; for the overlays each spectrum is put on orders of its own X1 (f / X1) and \
         both are linearly interpolated onto a common order axis up to fmax_orders (the time \
         signals are not resampled)"
    } else {
        "each log's Welch amplitude spectrum at its own rate; line amplitudes read from \
         each spectrum; for the overlays both spectra are linearly interpolated onto \
         the common axis k x df up to fmax (the time signals are not resampled)"
    };
    Band {
        fmax_hz: fmax_a,
        fmax_b_hz: fmax_b,
        fmax_orders: fmax_a / x1a,
        limited_by: by,
        df_hz: df,
        resolution_a_hz: sa.df(),
        resolution_b_hz: sb.df(),
        method: method.into(),
        tolerance_bins: tol_bins,
        tolerance_hz: tol_bins * df,
        tolerance_orders: tol_bins * df / x1a,
    }
}

/// The axis: orders of X1 when the logs' X1 speeds differ by more than
/// [`ORDER_AXIS_ABOVE`], else Hz.
fn choose_axis(ra: &Report, rb: &Report) -> Axis {
    let first = |r: &Report| {
        r.speeds
            .shafts
            .first()
            .map(|s| (s.name.clone(), s.hz))
            .unwrap_or_else(|| ("-".into(), f64::NAN))
    };
    let ((na, fa), (nb, fb)) = (first(ra), first(rb));
    let ratio = fb / fa;
    let differ = (ratio - 1.0).abs();
    let (kind, reason) = if !ratio.is_finite() || ratio <= 0.0 {
        (
            "hz",
            "no X1 speed in one of the logs: frequency axis in Hz".to_string(),
        )
    } else if differ > ORDER_AXIS_ABOVE {
        (
            "order",
            format!(
                "X1 speeds differ by {:.1} % (A {na} {fa:.3} Hz, B {nb} {fb:.3} Hz, more than {:.0} %): \
                 spectra in orders of each log's X1",
                100.0 * differ,
                100.0 * ORDER_AXIS_ABOVE
            ),
        )
    } else {
        (
            "hz",
            format!(
                "X1 speeds within {:.0} % (differ by {:.2} %): frequency axis in Hz",
                100.0 * ORDER_AXIS_ABOVE,
                100.0 * differ
            ),
        )
    };
    Axis {
        kind: kind.into(),
        reference: "X1".into(),
        shaft_a: na,
        shaft_b: nb,
        x1_a_hz: fa,
        x1_b_hz: fb,
        speed_ratio: ratio,
        reason,
    }
}

/// The error when no channel pairs: every analysed channel of both logs
/// with its kind and role, and how to pair them with `--pair`.
fn nothing_to_compare(
    a: &Recording,
    ra: &Report,
    b: &Recording,
    rb: &Report,
    notes: &[String],
) -> String {
    let list = |rec: &Recording, r: &Report| {
        let m = pairing::sensor_meta(rec);
        let v: Vec<String> = r
            .channels
            .iter()
            .map(|c| {
                let role = pairing::role(&c.kind, m.get(&c.name))
                    .map(|x| x.0)
                    .unwrap_or("-");
                format!("{} ({}, {}, {})", c.name, c.kind, role, c.location)
            })
            .collect();
        if v.is_empty() {
            "no proximity or accelerometer channel".to_string()
        } else {
            v.join(", ")
        }
    };
    let example = match (ra.channels.first(), rb.channels.first()) {
        (Some(x), Some(y)) => format!("e.g. --pair {}={}", x.name, y.name),
        _ => "e.g. --pair prox13x=sensor_1".into(),
    };
    let mut e = format!(
        "nothing to compare: no channel of log A ({}) pairs with a channel of log B ({}) by \
         location, name or sensor kind and role.\n  A: {}\n  B: {}\n",
        a.path.display(),
        b.path.display(),
        list(a, ra),
        list(b, rb)
    );
    for n in notes {
        e.push_str(&format!("  {n}\n"));
    }
    e.push_str(&format!(
        "Pair channels explicitly with --pair A_CHANNEL=B_CHANNEL (repeatable), {example}"
    ));
    e
}

/// Analyses `a` and `b` and compares them. No channel pair at all is an
/// error that says how to pair with `--pair`.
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
            threads: 0,
            slow_roll: None,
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
            threads: 0,
            slow_roll: None,
        },
    )
    .map_err(|e| format!("log B: {e}"))?;
    let pairing = pair_channels(a, &ra, b, &rb, &opts.pairs)?;
    if pairing.pairs.is_empty() {
        return Err(nothing_to_compare(a, &ra, b, &rb, &pairing.notes));
    }
    let cfg = &opts.config;
    let tol_bins = cfg.spectrum.label_tolerance_bins;
    let speeds_a = lines::shaft_hz(&ra.speeds);
    let speeds_b = lines::shaft_hz(&rb.speeds);
    let axis = choose_axis(&ra, &rb);
    let over = cfg.lines.present_over_floor;

    let mut warnings: Vec<String> = pairing.notes.clone();
    let mut pairs = Vec::new();
    for (na, nb, by, note) in &pairing.pairs {
        let (Some(ca), Some(cb)) = (
            ra.channels.iter().find(|c| &c.name == na),
            rb.channels.iter().find(|c| &c.name == nb),
        ) else {
            continue;
        };
        let (conv, conv_note) = Conversion::between(&ca.unit, &ca.kind, &cb.unit, &cb.kind);
        if let Some(w) = conv_note {
            warnings.push(format!("{na} <-> {nb}: {w}"));
        }
        let sa = channel_spectrum(a, &ra, na, cfg)?;
        let sb = channel_spectrum(b, &rb, nb, cfg)?;
        let band = band(a, b, ca, cb, &sa, &sb, &axis, tol_bins);
        let mut lines = lines::peak_table(
            ca,
            &sa,
            speeds_a,
            cb,
            &sb,
            speeds_b,
            conv,
            band.fmax_hz,
            band.fmax_b_hz,
            tol_bins,
            over,
        );
        let (one_x_a, one_x_b) = lines::one_x_refs(ca, cb, conv, over);
        lines::normalize_lines(&mut lines, one_x_a, one_x_b);
        if one_x_a.is_none() || one_x_b.is_none() {
            warnings.push(format!(
                "{na} <-> {nb}: no 1X1 line above the noise floor in {}: pattern scores of the \
                 lines and harmonics not computed",
                match (one_x_a, one_x_b) {
                    (None, None) => "A and B",
                    (None, _) => "A",
                    _ => "B",
                }
            ));
        }
        let orders = lines::order_table(ca, cb, conv, band.fmax_hz, band.fmax_b_hz, over);
        let waveform = score::waveform_rows(&ca.waveform, &cb.waveform, conv);
        let scores = PairScores {
            lines: score::lines_score(&lines),
            orders: score::orders_score(&orders),
            waveform: score::rows_score(&waveform, "absolute"),
            lines_pattern: score::lines_pattern_score(&lines),
            harmonics: score::harmonics_score(&orders),
            waveform_shape: score::rows_score(&waveform, "pattern"),
        };
        pairs.push(PairComparison {
            channel_a: na.clone(),
            channel_b: nb.clone(),
            paired_by: by.name().into(),
            pairing_note: note.clone(),
            kind_a: ca.kind.clone(),
            kind_b: cb.kind.clone(),
            location_a: ca.location.clone(),
            location_b: cb.location.clone(),
            unit_a: ca.unit.clone(),
            unit_b: cb.unit.clone(),
            unit: if conv.scale_known {
                format!("{} 0-pk", ca.unit)
            } else {
                format!(
                    "A {} 0-pk, B {} 0-pk (no conversion: pattern only)",
                    ca.unit, cb.unit
                )
            },
            conversion: conv.describe(),
            absolute: conv.scale_known,
            one_x_a,
            one_x_b,
            band,
            lines,
            orders,
            waveform,
            scores,
            conv,
        });
    }

    // Orbits whose x and y probes are paired with the other log's x and y.
    let partner = |n: &str| {
        pairs
            .iter()
            .find(|p| p.channel_a == n)
            .map(|p| (p.channel_b.clone(), p.conv))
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
        let features = score::orbit_rows(oa, ob, cx.scale_known.then_some(cx.factor));
        orbits.push(OrbitComparison {
            location_a: oa.location.clone(),
            location_b: ob.location.clone(),
            channels_a: [oa.x_channel.clone(), oa.y_channel.clone()],
            channels_b: [ob.x_channel.clone(), ob.y_channel.clone()],
            score: score::rows_score(&features, "absolute"),
            shape_score: score::rows_score(&features, "pattern"),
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
    let fam = |family: &str, basis: &str, score: Option<f64>, threshold: f64| FamilyScore {
        family: family.into(),
        basis: basis.into(),
        score,
        threshold,
        same: score.is_some_and(|s| s >= threshold - 1e-12),
    };
    let over_pairs =
        |f: fn(&PairScores) -> Option<f64>| score::mean(pairs.iter().map(|p| f(&p.scores)));
    let families = vec![
        fam("lines", "absolute", over_pairs(|s| s.lines), th.lines),
        fam("orders", "absolute", over_pairs(|s| s.orders), th.orders),
        fam(
            "orbit",
            "absolute",
            score::mean(orbits.iter().map(|o| o.score)),
            th.orbit,
        ),
        fam(
            "waveform",
            "absolute",
            over_pairs(|s| s.waveform),
            th.waveform,
        ),
        fam(
            "lines_pattern",
            "pattern",
            over_pairs(|s| s.lines_pattern),
            th.lines_pattern,
        ),
        fam(
            "harmonics",
            "pattern",
            over_pairs(|s| s.harmonics),
            th.harmonics,
        ),
        fam(
            "orbit_shape",
            "pattern",
            score::mean(orbits.iter().map(|o| o.shape_score)),
            th.orbit_shape,
        ),
        fam(
            "waveform_shape",
            "pattern",
            over_pairs(|s| s.waveform_shape),
            th.waveform_shape,
        ),
        fam(
            "diagnosis",
            "verdict",
            score::mean(diagnosis.iter().map(|d| d.score)),
            th.diagnosis,
        ),
    ];
    let scored: Vec<&FamilyScore> = families.iter().filter(|f| f.score.is_some()).collect();
    let overall = score::mean(families.iter().map(|f| f.score));
    let by_basis = |b: &str| score::mean(families.iter().filter(|f| f.basis == b).map(|f| f.score));
    let (absolute, pattern) = (by_basis("absolute"), by_basis("pattern"));
    let basically_same = !scored.is_empty() && scored.iter().all(|f| f.same);
    let pattern_only = absolute.is_none() && pattern.is_some();
    let mut verdict = if scored.is_empty() {
        "nothing scored: the paired channels have no comparable lines or features".to_string()
    } else if basically_same {
        "basically the same: every scored family is at or above its threshold".to_string()
    } else {
        let off: Vec<String> = scored
            .iter()
            .filter(|f| !f.same)
            .map(|f| {
                format!(
                    "{} ({}) {:.2} < {:.2}",
                    f.family,
                    f.basis,
                    f.score.unwrap_or(0.0),
                    f.threshold
                )
            })
            .collect();
        format!("different: {}", off.join(", "))
    };
    if pattern_only {
        verdict.push_str(" (by pattern only: absolute levels not comparable)");
    }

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
    let (na, nb) = (ra.speeds.shafts.len(), rb.speeds.shafts.len());
    if na != nb {
        warnings.push(format!(
            "log A has {na} shaft(s), log B {nb}: lines of a shaft one log lacks are listed as \
             shaft_not_in_a/shaft_not_in_b, not read in the other log and not scored"
        ));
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
        compare_version: 2,
        a: summary(a, &ra),
        b: summary(b, &rb),
        speeds,
        axis,
        pairs,
        unpaired_a: pairing.unpaired_a,
        unpaired_b: pairing.unpaired_b,
        warnings,
        orbits,
        diagnosis,
        scores: Scores {
            families,
            overall,
            absolute,
            pattern,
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
        for x in &self.warnings {
            let _ = writeln!(s, "  warning: {x}");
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
        let _ = writeln!(
            s,
            "axis: {} ({})",
            if self.axis.kind == "order" {
                "orders of X1"
            } else {
                "Hz"
            },
            self.axis.reason
        );
        let order_axis = self.axis.kind == "order";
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
            if !p.pairing_note.is_empty() {
                let _ = writeln!(s, "  paired: {}", p.pairing_note);
            }
            if order_axis {
                let _ = writeln!(
                    s,
                    "  band 0-{:.2} orders (A 0-{:.1} Hz, B 0-{:.1} Hz; {}), tolerance {:.3} Hz = {:.4} orders; amplitudes {}",
                    p.band.fmax_orders,
                    p.band.fmax_hz,
                    p.band.fmax_b_hz,
                    p.band.limited_by,
                    p.band.tolerance_hz,
                    p.band.tolerance_orders,
                    p.unit
                );
            } else {
                let _ = writeln!(
                    s,
                    "  band 0-{:.1} Hz ({}), tolerance {:.3} Hz = {:.4} orders; amplitudes {}",
                    p.band.fmax_hz,
                    p.band.limited_by,
                    p.band.tolerance_hz,
                    p.band.tolerance_orders,
                    p.unit
                );
            }
            let _ = writeln!(
                s,
                "  {:<10} {:>8} {:>8} {:>10} {:>10} {:>11} {:>11} {:>8} {:>7} {:>7} {:>7}  status",
                "label",
                "order A",
                "order B",
                "f A (Hz)",
                "f B (Hz)",
                "amp A",
                "amp B",
                "B/A",
                "dB",
                "A/1X",
                "B/1X"
            );
            let mut rows: Vec<&LineRow> = p.lines.iter().collect();
            rows.sort_by(|x, y| y.weight.total_cmp(&x.weight));
            rows.truncate(TEXT_LINES);
            let key = |r: &LineRow| {
                if r.order.is_finite() {
                    r.order
                } else {
                    r.order_b
                }
            };
            rows.sort_by(|x, y| key(x).total_cmp(&key(y)));
            let rel = |v: Option<f64>| v.map(|x| format!("{x:.3}")).unwrap_or_else(|| "-".into());
            for r in rows {
                let _ = writeln!(
                    s,
                    "  {:<10} {:>8.3} {:>8.3} {:>10.3} {:>10.3} {:>11} {:>11} {:>8.3} {:>7.1} {:>7} {:>7}  {}",
                    r.label.as_deref().unwrap_or("-"),
                    r.order,
                    r.order_b,
                    r.frequency_a_hz,
                    r.frequency_b_hz,
                    amp(r.amplitude_a),
                    amp(r.amplitude_b),
                    r.ratio,
                    r.ratio_db,
                    rel(r.relative_a),
                    rel(r.relative_b),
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
            let harm: Vec<String> = p
                .orders
                .iter()
                .filter(|o| o.label != "1X1" && (o.present_a || o.present_b))
                .map(|o| format!("{} {}/{}", o.label, rel(o.relative_a), rel(o.relative_b)))
                .collect();
            let _ = writeln!(s, "  harmonic ratios nX/1X, A/B: {}", harm.join(", "));
            let _ = writeln!(
                s,
                "  scores: absolute lines {} orders {} waveform {}; pattern lines {} harmonics {} waveform shape {}",
                opt(p.scores.lines),
                opt(p.scores.orders),
                opt(p.scores.waveform),
                opt(p.scores.lines_pattern),
                opt(p.scores.harmonics),
                opt(p.scores.waveform_shape)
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
                "\norbit {} / {}: absolute {} pattern {}",
                o.location_a,
                o.location_b,
                opt(o.score),
                opt(o.shape_score)
            );
        }
        let _ = writeln!(s, "\ndiagnosis");
        for d in &self.diagnosis {
            let _ = writeln!(
                s,
                "  {} / {} {}: A [{}] B [{}] agreement {}{}",
                d.location_a,
                d.location_b,
                d.shaft,
                d.faults_a.join(", "),
                d.faults_b.join(", "),
                d.score
                    .map(|x| format!("{x:.2}"))
                    .unwrap_or_else(|| "not_assessed".into()),
                if d.note.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", d.note)
                }
            );
        }
        let _ = writeln!(s, "\nagreement scores (threshold)");
        for f in &self.scores.families {
            let _ = writeln!(
                s,
                "  {:<14} {:<8} {:>6} ({:.2}) {}",
                f.family,
                f.basis,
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
        let _ = writeln!(
            s,
            "  absolute (mean) {:>6}, pattern (mean) {:>6}, overall {:>6}",
            opt(self.scores.absolute),
            opt(self.scores.pattern),
            opt(self.scores.overall)
        );
        let _ = writeln!(s, "verdict: {}", self.scores.verdict);
        s
    }
}
