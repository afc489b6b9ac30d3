//! The per-run feature vector of a dataset, taken from the analyzer's
//! [`Report`] (`docs/datasets.md` lists the columns).

use crate::report::Report;

/// Features of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct Features {
    /// (column name, value) in report order; NaN where not applicable.
    pub values: Vec<(String, f64)>,
    /// Unit of each value (`rpm`, the channel's unit for amplitudes and
    /// rms, `1` for ratios and shape statistics).
    pub units: Vec<String>,
    /// `location/shaft:fault` of every finding of the analyzer, sorted.
    pub faults: Vec<String>,
    /// Whether the analyzer found pedestal looseness at any location.
    pub loose_detected: bool,
}

fn clean(name: &str) -> String {
    name.replace([' ', ','], "_")
}

/// The feature vector of a report.
///
/// Per analog channel `C`: `C.1X1_amp`, `C.1X2_amp` (0-pk, channel unit),
/// `C.<order>_ratio` for every other order of the report (2X1, 3X1, 1/2X1,
/// 1/3X1, the same for X2, and the X2-X1, X1+X2 lines) over the 1X of its
/// shaft (X1 for the combination lines), `C.X2-X1_over_floor` and
/// `C.X1+X2_over_floor` (line over the median bin), `C.rms`,
/// `C.crest_factor`, `C.skewness`, `C.kurtosis`, `C.peak_asymmetry`,
/// `C.plateau_share_low`, `C.plateau_share_high`. Per orbit at location `L`:
/// `orbit.L.ratio` (minor/major) and `orbit.L.1X_<shaft>_ratio`. Per shaft:
/// `speed.<shaft>_rpm` as used by the analysis.
pub fn features(report: &Report) -> Features {
    let mut v: Vec<(String, f64)> = Vec::new();
    let mut units: Vec<String> = Vec::new();
    for s in &report.speeds.shafts {
        v.push((format!("speed.{}_rpm", clean(&s.name)), s.rpm));
        units.push("rpm".into());
    }
    for c in &report.channels {
        let n = clean(&c.name);
        for o in &c.orders {
            if o.label == "1X1" || o.label == "1X2" {
                v.push((format!("{n}.{}_amp", o.label), o.amplitude));
                units.push(c.unit.clone());
            }
        }
        for o in &c.orders {
            if o.label != "1X1" && o.label != "1X2" {
                v.push((
                    format!("{n}.{}_ratio", o.label),
                    o.ratio_to_1x.unwrap_or(f64::NAN),
                ));
            }
        }
        for o in &c.orders {
            if o.label == "X2-X1" || o.label == "X1+X2" {
                v.push((
                    format!("{n}.{}_over_floor", o.label),
                    o.amplitude / c.spectrum.noise_floor,
                ));
            }
        }
        let w = &c.waveform;
        for (k, x) in [
            ("rms", w.rms),
            ("crest_factor", w.crest_factor),
            ("skewness", w.skewness),
            ("kurtosis", w.kurtosis),
            ("peak_asymmetry", w.peak_asymmetry),
            ("plateau_share_low", w.plateau_share_low),
            ("plateau_share_high", w.plateau_share_high),
        ] {
            v.push((format!("{n}.{k}"), x));
        }
        // every value of the channel after its amplitudes is a ratio or
        // a shape statistic, but rms
        units.resize(v.len(), "1".into());
        if let Some(k) = v.iter().rposition(|(name, _)| name == &format!("{n}.rms")) {
            units[k] = c.unit.clone();
        }
    }
    for o in &report.orbits {
        let l = clean(&o.location);
        v.push((format!("orbit.{l}.ratio"), o.ratio));
        for f in &o.filtered {
            v.push((format!("orbit.{l}.1X_{}_ratio", clean(&f.shaft)), f.ratio));
        }
    }
    units.resize(v.len(), "1".into());
    let mut faults: Vec<String> = report
        .diagnosis
        .iter()
        .map(|f| format!("{}/{}:{}", f.location, f.shaft, f.fault))
        .collect();
    faults.sort();
    faults.dedup();
    let loose_detected = report
        .diagnosis
        .iter()
        .any(|f| f.fault == "pedestal_looseness");
    Features {
        values: v,
        units,
        faults,
        loose_detected,
    }
}
