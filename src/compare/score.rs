//! Agreement scores in [0, 1] per feature family (definitions and
//! thresholds in docs/validation.md).

use super::lines::{Conversion, LineRow, OrderRow, amplitude_score};
use crate::diagnosis::Finding;
use crate::report::{OrbitReport, WaveformReport};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};

/// A family is "basically the same" at or above these scores.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Thresholds {
    /// Spectral lines (peak table), absolute.
    pub lines: f64,
    /// Order amplitudes, absolute.
    pub orders: f64,
    /// Orbit size, absolute.
    pub orbit: f64,
    /// Waveform levels (rms, pk-pk), absolute.
    pub waveform: f64,
    /// Spectral lines normalized to each log's 1X, pattern.
    pub lines_pattern: f64,
    /// Harmonic ratios nX/1X of the order table, pattern.
    pub harmonics: f64,
    /// Waveform shape (crest factor, kurtosis, ...), pattern.
    pub waveform_shape: f64,
    /// Orbit shape (minor/major, inclination, whirl), pattern.
    pub orbit_shape: f64,
    /// Diagnosis (1: the same faults at every compared location).
    pub diagnosis: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Self {
            lines: 0.8,
            orders: 0.8,
            orbit: 0.8,
            waveform: 0.8,
            lines_pattern: 0.8,
            harmonics: 0.8,
            waveform_shape: 0.8,
            orbit_shape: 0.8,
            diagnosis: 1.0,
        }
    }
}

/// Absolute: amplitude-weighted mean of the per-line min/max scores (rows
/// of a shaft one log lacks are not scored).
pub fn lines_score(rows: &[LineRow]) -> Option<f64> {
    weighted(rows.iter().filter_map(|r| r.score.map(|s| (r.weight, s))))
}

/// Pattern: the same on the amplitudes over each log's 1X1, weighted by
/// the larger relative amplitude; the 1X1 line itself (1 on both sides by
/// construction) is left out.
pub fn lines_pattern_score(rows: &[LineRow]) -> Option<f64> {
    weighted(
        rows.iter()
            .filter(|r| r.label.as_deref() != Some("1X1"))
            .filter_map(|r| {
                let (a, b) = (r.relative_a?, r.relative_b?);
                r.pattern_score.map(|s| (a.max(b), s))
            }),
    )
}

/// Absolute: amplitude-weighted (max of the two amplitudes) mean of the
/// per-order min/max scores over the orders present in at least one log.
pub fn orders_score(rows: &[OrderRow]) -> Option<f64> {
    weighted(
        rows.iter()
            .filter(|r| r.present_a || r.present_b)
            .filter_map(|r| r.score.map(|s| (r.amplitude_a.max(r.amplitude_b), s))),
    )
}

/// Pattern: the harmonic ratios nX/1X1 (every order but 1X1 present in at
/// least one log), min/max per order weighted by the larger ratio.
pub fn harmonics_score(rows: &[OrderRow]) -> Option<f64> {
    weighted(
        rows.iter()
            .filter(|r| (r.present_a || r.present_b) && r.label != "1X1")
            .filter_map(|r| {
                let (a, b) = (r.relative_a?, r.relative_b?);
                r.pattern_score.map(|s| (a.max(b), s))
            }),
    )
}

fn weighted(it: impl Iterator<Item = (f64, f64)>) -> Option<f64> {
    let (mut sw, mut s) = (0.0, 0.0);
    for (w, x) in it {
        if w.is_finite() && w > 0.0 && x.is_finite() {
            sw += w;
            s += w * x;
        }
    }
    (sw > 0.0).then(|| s / sw)
}

/// Plain mean of the finite values.
pub fn mean(v: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let x: Vec<f64> = v.flatten().filter(|x| x.is_finite()).collect();
    (!x.is_empty()).then(|| x.iter().sum::<f64>() / x.len() as f64)
}

/// One compared feature.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct FeatureRow {
    pub name: String,
    /// `absolute` (a level, needs the unit conversion) or `pattern`
    /// (level-free shape number).
    #[schemars(extend("enum" = ["absolute", "pattern"]))]
    pub basis: String,
    pub a: f64,
    /// In A's unit where the feature has one.
    pub b: f64,
    /// Null when not comparable (see `note`).
    #[schemars(range(min = 0, max = 1))]
    pub score: Option<f64>,
    /// How the score is made.
    pub note: String,
}

fn diff_score(a: f64, b: f64, scale: f64) -> f64 {
    if a.is_finite() && b.is_finite() {
        (1.0 - (a - b).abs() / scale).max(0.0)
    } else {
        0.0
    }
}

const ABSOLUTE: &str = "absolute";
const PATTERN: &str = "pattern";

/// Waveform features of a pair. Levels (rms, pk-pk) are `absolute`:
/// scored when the two channels measure the same quantity and the scale is
/// known (`conv`). Shape numbers (crest factor, kurtosis, skewness, peak
/// asymmetry, plateau share) are `pattern`: scored when the quantities are
/// the same (from the units, else the sensor kinds), whatever the scale.
pub fn waveform_rows(a: &WaveformReport, b: &WaveformReport, conv: Conversion) -> Vec<FeatureRow> {
    let mut out = Vec::new();
    let ratio = "min/max";
    let same_q = conv.same_quantity();
    let abs_ok = same_q && conv.scale_known;
    let na_q = "different quantities: not scored";
    let na_s = "units without a conversion: level not scored";
    let mut add = |name: &str, basis: &str, x: f64, y: f64, score: f64, note: &str| {
        let ok = if basis == ABSOLUTE { abs_ok } else { same_q };
        out.push(FeatureRow {
            name: name.into(),
            basis: basis.into(),
            a: x,
            b: y,
            score: ok.then_some(score),
            note: if ok {
                note.into()
            } else if !same_q {
                na_q.into()
            } else {
                na_s.into()
            },
        })
    };
    let s = conv.factor;
    add(
        "rms",
        ABSOLUTE,
        a.rms,
        b.rms * s,
        amplitude_score(a.rms, b.rms * s),
        ratio,
    );
    add(
        "peak_to_peak",
        ABSOLUTE,
        a.peak_to_peak,
        b.peak_to_peak * s,
        amplitude_score(a.peak_to_peak, b.peak_to_peak * s),
        ratio,
    );
    add(
        "crest_factor",
        PATTERN,
        a.crest_factor,
        b.crest_factor,
        amplitude_score(a.crest_factor, b.crest_factor),
        ratio,
    );
    add(
        "kurtosis",
        PATTERN,
        a.kurtosis,
        b.kurtosis,
        amplitude_score(a.kurtosis, b.kurtosis),
        ratio,
    );
    add(
        "skewness",
        PATTERN,
        a.skewness,
        b.skewness,
        diff_score(a.skewness, b.skewness, 1.0),
        "1 - |difference| / 1",
    );
    add(
        "peak_asymmetry",
        PATTERN,
        a.peak_asymmetry,
        b.peak_asymmetry,
        amplitude_score(a.peak_asymmetry, b.peak_asymmetry),
        ratio,
    );
    let plateau = |w: &WaveformReport| w.plateau_share_low.max(w.plateau_share_high);
    add(
        "plateau_share",
        PATTERN,
        plateau(a),
        plateau(b),
        diff_score(plateau(a), plateau(b), 0.05),
        "1 - |difference| / 0.05",
    );
    out
}

/// Orbit features of two orbits; `scale` converts B's amplitudes to A's
/// unit (None: unknown, the sizes are listed but not scored). Sizes are
/// `absolute`, shape and whirl `pattern`.
pub fn orbit_rows(a: &OrbitReport, b: &OrbitReport, scale: Option<f64>) -> Vec<FeatureRow> {
    let mut out = Vec::new();
    let k = scale.unwrap_or(1.0);
    let mut add = |name: String, basis: &str, x: f64, y: f64, score: f64, note: &str| {
        let ok = basis == PATTERN || scale.is_some();
        out.push(FeatureRow {
            name,
            basis: basis.into(),
            a: x,
            b: y,
            score: ok.then_some(score),
            note: if ok {
                note.into()
            } else {
                "units without a conversion: size not scored".into()
            },
        })
    };
    add(
        "major".into(),
        ABSOLUTE,
        a.major,
        b.major * k,
        amplitude_score(a.major, b.major * k),
        "min/max",
    );
    add(
        "minor/major".into(),
        PATTERN,
        a.ratio,
        b.ratio,
        diff_score(a.ratio, b.ratio, 1.0),
        "1 - |difference|",
    );
    let dinc = |x: f64, y: f64| {
        let d = (x - y).rem_euclid(180.0);
        d.min(180.0 - d)
    };
    add(
        "inclination_deg".into(),
        PATTERN,
        a.inclination_deg,
        b.inclination_deg,
        1.0 - dinc(a.inclination_deg, b.inclination_deg) / 90.0,
        "1 - |difference mod 180| / 90",
    );
    for (n, (fa, fb)) in a.filtered.iter().zip(&b.filtered).enumerate() {
        let n = n + 1;
        add(
            format!("1X{n} semi_major"),
            ABSOLUTE,
            fa.semi_major,
            fb.semi_major * k,
            amplitude_score(fa.semi_major, fb.semi_major * k),
            "min/max",
        );
        add(
            format!("1X{n} minor/major"),
            PATTERN,
            fa.ratio,
            fb.ratio,
            diff_score(fa.ratio, fb.ratio, 1.0),
            "1 - |difference|",
        );
        add(
            format!("1X{n} whirl ({} / {})", fa.whirl, fb.whirl),
            PATTERN,
            0.0,
            0.0,
            if fa.whirl == fb.whirl { 1.0 } else { 0.0 },
            "1 if the same whirl direction",
        );
    }
    out
}

/// Mean score of the scored feature rows of one basis (`absolute` or
/// `pattern`).
pub fn rows_score(rows: &[FeatureRow], basis: &str) -> Option<f64> {
    mean(rows.iter().filter(|r| r.basis == basis).map(|r| r.score))
}

/// The faults found at one compared location and shaft.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct DiagnosisRow {
    pub location_a: String,
    pub location_b: String,
    /// `X1` or `X2`, with each log's shaft name.
    pub shaft: String,
    pub faults_a: Vec<String>,
    pub faults_b: Vec<String>,
    /// `assessed` (both logs evaluated a rule here), or `not_assessed` (a
    /// log has no finding here, or its required evidence could not be
    /// evaluated, e.g. no 1X line above the noise floor: its `normal` is a
    /// default, not a result).
    #[schemars(extend("enum" = ["assessed", "not_assessed"]))]
    pub status: String,
    /// Which log was not assessed, and why (empty when assessed).
    pub note: String,
    /// |A and B| / |A or B| of the fault sets; null when not assessed.
    #[schemars(range(min = 0, max = 1))]
    pub score: Option<f64>,
}

/// Whether `findings` are the result of an evaluated rule: some finding
/// whose required evidence could all be evaluated (finite). A declared
/// fault always is; `not_assessed` (no shaft-order line above its floor)
/// never is.
fn assessed(findings: &[&Finding]) -> bool {
    findings.iter().any(|f| {
        f.fault != "not_assessed"
            && f.evidence.iter().any(|e| e.measured.is_finite())
            && f.evidence
                .iter()
                .filter(|e| e.required)
                .all(|e| e.measured.is_finite())
    })
}

/// Compares the findings location by location; `locations` maps each
/// location of A to the location of B its channels are paired with.
pub fn diagnosis_rows(
    a: &[Finding],
    b: &[Finding],
    shafts_a: &[String],
    shafts_b: &[String],
    locations: &[(String, String)],
) -> Vec<DiagnosisRow> {
    fn at<'a>(f: &'a [Finding], loc: &str, shaft: &str) -> Vec<&'a Finding> {
        f.iter()
            .filter(|x| x.location == loc && x.shaft == shaft)
            .collect()
    }
    let mut out = Vec::new();
    let mut seen = BTreeMap::new();
    for (la, lb) in locations {
        if seen.insert((la.clone(), lb.clone()), ()).is_some() {
            continue;
        }
        for k in 0..shafts_a.len().min(shafts_b.len()).min(2) {
            let (xa, xb) = (at(a, la, &shafts_a[k]), at(b, lb, &shafts_b[k]));
            if xa.is_empty() && xb.is_empty() {
                continue;
            }
            let set = |x: &[&Finding]| -> BTreeSet<String> {
                x.iter().map(|f| f.fault.clone()).collect()
            };
            let (fa, fb) = (set(&xa), set(&xb));
            let why = |x: &[&Finding], which: &str| {
                if x.is_empty() {
                    Some(format!("{which}: no finding at this location and shaft"))
                } else if !assessed(x) {
                    Some(format!(
                        "{which}: not assessed (no shaft-order line above its local floor, or required evidence not applicable)"
                    ))
                } else {
                    None
                }
            };
            let notes: Vec<String> = [why(&xa, "A"), why(&xb, "B")]
                .into_iter()
                .flatten()
                .collect();
            let score = notes.is_empty().then(|| {
                let inter = fa.intersection(&fb).count() as f64;
                let union = fa.union(&fb).count() as f64;
                inter / union
            });
            out.push(DiagnosisRow {
                location_a: la.clone(),
                location_b: lb.clone(),
                shaft: if shafts_a[k] == shafts_b[k] {
                    format!("X{} {}", k + 1, shafts_a[k])
                } else {
                    format!("X{} {} / {}", k + 1, shafts_a[k], shafts_b[k])
                },
                faults_a: fa.into_iter().collect(),
                faults_b: fb.into_iter().collect(),
                status: if score.is_some() {
                    "assessed".into()
                } else {
                    "not_assessed".into()
                },
                note: notes.join("; "),
                score,
            });
        }
    }
    out
}
