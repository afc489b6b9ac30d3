//! Agreement scores in [0, 1] per feature family (definitions and
//! thresholds in docs/validation.md).

use super::lines::{LineRow, OrderRow, amplitude_score};
use crate::diagnosis::Finding;
use crate::report::{OrbitReport, WaveformReport};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};

/// A family is "basically the same" at or above these scores.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Thresholds {
    /// Spectral lines (peak table).
    pub lines: f64,
    /// Order amplitudes.
    pub orders: f64,
    /// Orbit shape.
    pub orbit: f64,
    /// Waveform shape.
    pub waveform: f64,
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
            diagnosis: 1.0,
        }
    }
}

/// Amplitude-weighted mean of the per-line min/max scores.
pub fn lines_score(rows: &[LineRow]) -> Option<f64> {
    weighted(rows.iter().map(|r| (r.weight, r.score)))
}

/// Amplitude-weighted (max of the two amplitudes) mean of the per-order
/// min/max scores over the orders present in at least one log.
pub fn orders_score(rows: &[OrderRow]) -> Option<f64> {
    weighted(
        rows.iter()
            .filter(|r| r.present_a || r.present_b)
            .map(|r| (r.amplitude_a.max(r.amplitude_b), r.score)),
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
#[derive(Debug, Clone, Serialize)]
pub struct FeatureRow {
    pub name: String,
    pub a: f64,
    /// In A's unit where the feature has one.
    pub b: f64,
    /// Null when not comparable (see `note`).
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

/// Waveform features of a pair; `scale` converts B's values to A's unit,
/// None when the two channels measure different quantities (then only the
/// features are listed, not scored).
pub fn waveform_rows(
    a: &WaveformReport,
    b: &WaveformReport,
    scale: Option<f64>,
) -> Vec<FeatureRow> {
    let mut out = Vec::new();
    let ratio = "min/max";
    let mut add = |name: &str, x: f64, y: f64, score: Option<f64>, note: &str| {
        out.push(FeatureRow {
            name: name.into(),
            a: x,
            b: y,
            score,
            note: note.into(),
        })
    };
    let s = scale.unwrap_or(1.0);
    let comparable = scale.is_some();
    let gate = |x: f64| comparable.then_some(x);
    let na = "different quantities: not scored";
    add(
        "rms",
        a.rms,
        b.rms * s,
        gate(amplitude_score(a.rms, b.rms * s)),
        if comparable { ratio } else { na },
    );
    add(
        "peak_to_peak",
        a.peak_to_peak,
        b.peak_to_peak * s,
        gate(amplitude_score(a.peak_to_peak, b.peak_to_peak * s)),
        if comparable { ratio } else { na },
    );
    add(
        "crest_factor",
        a.crest_factor,
        b.crest_factor,
        gate(amplitude_score(a.crest_factor, b.crest_factor)),
        if comparable { ratio } else { na },
    );
    add(
        "kurtosis",
        a.kurtosis,
        b.kurtosis,
        gate(amplitude_score(a.kurtosis, b.kurtosis)),
        if comparable { ratio } else { na },
    );
    add(
        "skewness",
        a.skewness,
        b.skewness,
        gate(diff_score(a.skewness, b.skewness, 1.0)),
        if comparable {
            "1 - |difference| / 1"
        } else {
            na
        },
    );
    add(
        "peak_asymmetry",
        a.peak_asymmetry,
        b.peak_asymmetry,
        gate(amplitude_score(a.peak_asymmetry, b.peak_asymmetry)),
        if comparable { ratio } else { na },
    );
    let plateau = |w: &WaveformReport| w.plateau_share_low.max(w.plateau_share_high);
    add(
        "plateau_share",
        plateau(a),
        plateau(b),
        gate(diff_score(plateau(a), plateau(b), 0.05)),
        if comparable {
            "1 - |difference| / 0.05"
        } else {
            na
        },
    );
    out
}

/// Orbit features of two orbits; `scale` converts B's amplitudes to A's unit.
pub fn orbit_rows(a: &OrbitReport, b: &OrbitReport, scale: f64) -> Vec<FeatureRow> {
    let mut out = Vec::new();
    let mut add = |name: String, x: f64, y: f64, score: f64, note: &str| {
        out.push(FeatureRow {
            name,
            a: x,
            b: y,
            score: Some(score),
            note: note.into(),
        })
    };
    add(
        "major".into(),
        a.major,
        b.major * scale,
        amplitude_score(a.major, b.major * scale),
        "min/max",
    );
    add(
        "minor/major".into(),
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
        a.inclination_deg,
        b.inclination_deg,
        1.0 - dinc(a.inclination_deg, b.inclination_deg) / 90.0,
        "1 - |difference mod 180| / 90",
    );
    for (k, (fa, fb)) in a.filtered.iter().zip(&b.filtered).enumerate() {
        let n = k + 1;
        add(
            format!("1X{n} semi_major"),
            fa.semi_major,
            fb.semi_major * scale,
            amplitude_score(fa.semi_major, fb.semi_major * scale),
            "min/max",
        );
        add(
            format!("1X{n} minor/major"),
            fa.ratio,
            fb.ratio,
            diff_score(fa.ratio, fb.ratio, 1.0),
            "1 - |difference|",
        );
        add(
            format!("1X{n} whirl ({} / {})", fa.whirl, fb.whirl),
            0.0,
            0.0,
            if fa.whirl == fb.whirl { 1.0 } else { 0.0 },
            "1 if the same whirl direction",
        );
    }
    out
}

/// Mean score of feature rows (scored ones only).
pub fn rows_score(rows: &[FeatureRow]) -> Option<f64> {
    mean(rows.iter().map(|r| r.score))
}

/// The faults found at one compared location and shaft.
#[derive(Debug, Clone, Serialize)]
pub struct DiagnosisRow {
    pub location_a: String,
    pub location_b: String,
    /// `X1` or `X2`, with each log's shaft name.
    pub shaft: String,
    pub faults_a: Vec<String>,
    pub faults_b: Vec<String>,
    /// |A and B| / |A or B| of the fault sets.
    pub score: f64,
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
    let set = |f: &[Finding], loc: &str, shaft: &str| -> BTreeSet<String> {
        f.iter()
            .filter(|x| x.location == loc && x.shaft == shaft)
            .map(|x| x.fault.clone())
            .collect()
    };
    let mut out = Vec::new();
    let mut seen = BTreeMap::new();
    for (la, lb) in locations {
        if seen.insert((la.clone(), lb.clone()), ()).is_some() {
            continue;
        }
        for k in 0..shafts_a.len().min(shafts_b.len()).min(2) {
            let fa = set(a, la, &shafts_a[k]);
            let fb = set(b, lb, &shafts_b[k]);
            if fa.is_empty() && fb.is_empty() {
                continue;
            }
            let inter = fa.intersection(&fb).count() as f64;
            let union = fa.union(&fb).count() as f64;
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
                score: inter / union,
            });
        }
    }
    out
}
