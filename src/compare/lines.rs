//! Spectral lines of a channel pair: unit conversion, the common frequency
//! band, the peak table matched in orders, and the order amplitudes.

use crate::analysis::{Label, label_peak};
use crate::report::build::amplitude_at;
use crate::report::{ChannelReport, SpeedsUsed};
use serde::Serialize;
use std::f64::consts::TAU;

use crate::analysis::Spectrum;

/// Measured quantity of a unit: displacement, velocity or acceleration.
fn quantity(unit: &str) -> Option<(i32, f64)> {
    let u = unit.trim();
    Some(match u {
        "m" => (0, 1.0),
        "mm" => (0, 1e-3),
        "um" | "\u{b5}m" | "\u{3bc}m" | "micron" => (0, 1e-6),
        "mil" => (0, 25.4e-6),
        "m/s" => (1, 1.0),
        "mm/s" => (1, 1e-3),
        "in/s" => (1, 0.0254),
        "m/s^2" | "m/s2" | "m/s\u{b2}" => (2, 1.0),
        "mm/s^2" | "mm/s2" => (2, 1e-3),
        "g" => (2, 9.80665),
        _ => return None,
    })
}

/// Quantity a sensor kind measures when its unit says nothing (e.g.
/// `unknown`): proximity probes displacement, velocity pickups velocity,
/// accelerometers acceleration.
fn kind_quantity(kind: &str) -> Option<i32> {
    match kind {
        "proximity" => Some(0),
        "velocity" => Some(1),
        "accelerometer" => Some(2),
        _ => None,
    }
}

const KNOWN_UNITS: &str = "m, mm, um, mil, m/s, mm/s, in/s, m/s^2, mm/s^2, g";

/// Converts amplitudes of log B's channel into the unit of log A's channel:
/// `a = b * factor * (2 pi f)^power` at each line frequency `f`. When the
/// units have no defined conversion the scale is unknown (`scale_known`
/// false, `factor` 1): only level-free (pattern) features are compared.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conversion {
    /// SI scale of B's unit over SI scale of A's unit (1 when unknown).
    pub factor: f64,
    /// Time derivatives from B's quantity to A's: negative integrates
    /// (e.g. -2 for acceleration to displacement).
    pub power: i32,
    /// Whether B's amplitudes are in A's unit after the conversion.
    pub scale_known: bool,
}

impl Conversion {
    /// The identity.
    pub const NONE: Conversion = Conversion {
        factor: 1.0,
        power: 0,
        scale_known: true,
    };

    /// From B's channel (`unit_b`, sensor `kind_b`) to A's, with a warning
    /// when the scale is unknown. Never fails: without a defined conversion
    /// the quantity is taken from the units, else from the sensor kinds
    /// (else assumed the same), and the scale is left unknown.
    pub fn between(
        unit_a: &str,
        kind_a: &str,
        unit_b: &str,
        kind_b: &str,
    ) -> (Self, Option<String>) {
        if unit_a == unit_b {
            let note = (quantity(unit_a).is_none()).then(|| {
                format!(
                    "both units are `{unit_a}`: taken as the same unit, absolute levels compared as they are"
                )
            });
            return (Self::NONE, note);
        }
        let (qa, qb) = (quantity(unit_a), quantity(unit_b));
        if let (Some((qa, fa)), Some((qb, fb))) = (qa, qb) {
            return (
                Conversion {
                    factor: fb / fa,
                    power: qa - qb,
                    scale_known: true,
                },
                None,
            );
        }
        let pa = qa.map(|q| q.0).or_else(|| kind_quantity(kind_a));
        let pb = qb.map(|q| q.0).or_else(|| kind_quantity(kind_b));
        let mut note = format!(
            "units `{unit_a}` and `{unit_b}` have no defined conversion (known: {KNOWN_UNITS}): \
             compared by pattern only (spectra normalized to each log's 1X, waveform shape); \
             absolute scores not computed"
        );
        let power = match (pa, pb) {
            (Some(a), Some(b)) => {
                if a != b {
                    let _ = std::fmt::Write::write_fmt(
                        &mut note,
                        format_args!(
                            "; quantities from the units or sensor kinds ({} for A, {} for B)",
                            quantity_name(a),
                            quantity_name(b)
                        ),
                    );
                }
                a - b
            }
            _ => {
                note.push_str(
                    "; the same quantity is assumed (neither unit nor sensor kind states it)",
                );
                0
            }
        };
        (
            Conversion {
                factor: 1.0,
                power,
                scale_known: false,
            },
            Some(note),
        )
    }

    /// B's amplitude `v` at `f_hz` in A's unit (in B's own scale when
    /// `scale_known` is false).
    pub fn apply(&self, v: f64, f_hz: f64) -> f64 {
        if self.power == 0 {
            v * self.factor
        } else {
            v * self.factor * (TAU * f_hz).powi(self.power)
        }
    }

    /// Whether amplitudes and waveforms share a quantity (only a scale).
    pub fn same_quantity(&self) -> bool {
        self.power == 0
    }

    /// Whether absolute amplitudes of the two channels can be compared.
    pub fn absolute(&self) -> bool {
        self.scale_known
    }

    /// In words.
    pub fn describe(&self) -> String {
        let scale = if !self.scale_known || self.factor == 1.0 {
            String::new()
        } else {
            format!("x {:e}", self.factor)
        };
        let base = match self.power {
            0 if scale.is_empty() => "none".into(),
            0 => format!("scale {scale}"),
            p => format!(
                "{} {} in the frequency domain, (2 pi f)^{p} at each line{}",
                if p < 0 { "integrate" } else { "differentiate" },
                match p.abs() {
                    1 => "once".to_string(),
                    2 => "twice".to_string(),
                    n => format!("{n} times"),
                },
                if scale.is_empty() {
                    String::new()
                } else {
                    format!(", {scale}")
                }
            ),
        };
        if self.scale_known {
            base
        } else {
            format!("{base}; scale unknown: pattern only")
        }
    }
}

fn quantity_name(q: i32) -> &'static str {
    match q {
        0 => "displacement",
        1 => "velocity",
        2 => "acceleration",
        _ => "?",
    }
}

/// One row of the peak table: amplitudes 0-pk in the pair's unit (A's).
/// The side without a reported peak is that log's spectrum read at the
/// order-mapped frequency; `status` is `matched` when the line is present
/// in both (a reported peak or a reading of at least `present_over_floor`
/// times the noise floor).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct LineRow {
    /// Order label (in A's speeds, else B's), or null.
    pub label: Option<String>,
    /// A's frequency over A's X1.
    pub order: f64,
    /// B's frequency over B's X1.
    pub order_b: f64,
    pub frequency_a_hz: f64,
    /// Null for a line of a shaft log B does not have.
    pub frequency_b_hz: f64,
    /// A's amplitude (its reported peak, or the spectrum read at the
    /// order-mapped frequency when only B has the peak), A's unit.
    pub amplitude_a: f64,
    /// B's amplitude converted to A's unit (B's own scale when the units
    /// have no conversion).
    pub amplitude_b: f64,
    /// amplitude_b / amplitude_a.
    pub ratio: f64,
    pub ratio_db: f64,
    /// `matched`, `only_a`, `only_b`, or `shaft_not_in_b`/`shaft_not_in_a`
    /// (a line of a shaft the other log does not have: not read in the
    /// other log, not scored).
    #[schemars(extend("enum" = ["matched", "only_a", "only_b", "shaft_not_in_b", "shaft_not_in_a"]))]
    pub status: String,
    /// max(amplitude_a, amplitude_b): the line's weight in the absolute score.
    pub weight: f64,
    /// Absolute: min/max of the two amplitudes (null when the units have
    /// no conversion, or for a shaft the other log lacks).
    #[schemars(range(min = 0, max = 1))]
    pub score: Option<f64>,
    /// Pattern: amplitude over the same log's 1X1 amplitude (null when a
    /// 1X1 line is not above the noise floor).
    pub relative_a: Option<f64>,
    pub relative_b: Option<f64>,
    /// Pattern: min/max of the two relative amplitudes.
    #[schemars(range(min = 0, max = 1))]
    pub pattern_score: Option<f64>,
}

/// One order of the order table.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct OrderRow {
    /// `1X1`, `2X1`, ..., `X2-X1`, `X1+X2`.
    pub label: String,
    pub frequency_a_hz: f64,
    pub frequency_b_hz: f64,
    pub amplitude_a: f64,
    /// In A's unit (B's own scale when the units have no conversion).
    pub amplitude_b: f64,
    pub ratio: f64,
    pub ratio_db: f64,
    /// The order is a line in A / in B: at least `present_over_floor` times
    /// that channel's noise floor (median bin). Orders absent from both are
    /// listed but left out of the score.
    pub present_a: bool,
    pub present_b: bool,
    /// Absolute: min/max of the amplitudes (null without a unit conversion).
    #[schemars(range(min = 0, max = 1))]
    pub score: Option<f64>,
    /// Pattern: the order over the same log's 1X1 (harmonic ratio nX/1X).
    pub relative_a: Option<f64>,
    pub relative_b: Option<f64>,
    /// Pattern: min/max of the two harmonic ratios.
    #[schemars(range(min = 0, max = 1))]
    pub pattern_score: Option<f64>,
}

/// min/max of two amplitudes (0 unless both are positive and finite).
pub fn amplitude_score(a: f64, b: f64) -> f64 {
    if a > 0.0 && b > 0.0 && a.is_finite() && b.is_finite() {
        a.min(b) / a.max(b)
    } else if a == b && a.is_finite() {
        1.0
    } else {
        0.0
    }
}

fn ratio_db(r: f64) -> f64 {
    20.0 * r.log10()
}

/// Speeds (Hz) of X1 and X2 of a report.
pub fn shaft_hz(s: &SpeedsUsed) -> (f64, Option<f64>) {
    (
        s.shafts.first().map(|x| x.hz).unwrap_or(f64::NAN),
        s.shafts.get(1).map(|x| x.hz),
    )
}

/// Whether an order label names the second shaft (`1X2`, `X2-X1`, `1/2X2`).
pub fn names_x2(label: &str) -> bool {
    label.contains("X2")
}

/// Where a line of a log with speeds `from` falls in a log with speeds `to`.
#[derive(Debug, Clone, PartialEq)]
enum Mapped {
    /// At this frequency, through this label (None: the same multiple of X1).
    At(f64, Option<Label>),
    /// Every label of the line names a shaft the target log does not have.
    MissingShaft(String),
}

/// Where a line at `f` (of a log with speeds `from`) falls in a log with
/// speeds `to`: through its simplest order label `m X1 + n X2` (or `p/q` of
/// a shaft) that names only shafts the target log has; when every label of
/// the line names the second shaft and the target log has none, nowhere;
/// an unlabelled line at the same multiple of X1.
fn map_frequency(f: f64, from: (f64, Option<f64>), to: (f64, Option<f64>), tol_hz: f64) -> Mapped {
    let labels = label_peak(f, from.0, from.1, tol_hz);
    let first = labels.first().map(|l| l.name.clone());
    // A label with an X2 term maps only into a log that has an X2.
    if let Some(l) = labels.into_iter().find(|l| l.n == 0 || to.1.is_some()) {
        let (x1, x2) = (to.0, to.1.unwrap_or(0.0));
        let base = l.m as f64 * x1 + l.n as f64 * x2;
        let exact = match l.fraction {
            Some((p, q)) => base * p as f64 / q as f64,
            None => base,
        };
        let g = exact + l.error_hz * to.0 / from.0;
        return Mapped::At(g, Some(l));
    }
    if let Some(name) = first {
        return Mapped::MissingShaft(name);
    }
    Mapped::At(f * to.0 / from.0, None)
}

/// The peak table of a pair: peaks of A below `fmax_a_hz` and of B below
/// `fmax_b_hz`, paired one to one when B's peak lies within `tol_bins` bins
/// (of the coarser spectrum) of A's peak mapped into B by its order. A peak
/// without a partner reads the other spectrum at the mapped frequency; it
/// still counts as matched when that reading is a line there (at least
/// `present_over_floor` times the other channel's noise floor: it was only
/// below the other log's top-N peak cut), else it is `only_a`/`only_b`. A
/// peak whose labels all name a shaft the other log lacks is not read there
/// (`shaft_not_in_b`/`shaft_not_in_a`), and no peak of the other log is
/// matched on it.
#[allow(clippy::too_many_arguments)]
pub fn peak_table(
    ca: &ChannelReport,
    sa: &Spectrum,
    speeds_a: (f64, Option<f64>),
    cb: &ChannelReport,
    sb: &Spectrum,
    speeds_b: (f64, Option<f64>),
    conv: Conversion,
    fmax_a_hz: f64,
    fmax_b_hz: f64,
    tol_bins: f64,
    present_over_floor: f64,
) -> Vec<LineRow> {
    let present_a = present_over_floor * ca.spectrum.noise_floor;
    let present_b = present_over_floor * cb.spectrum.noise_floor;
    let df = sa.df().max(sb.df());
    let tol = tol_bins * df;
    let tol_a = tol_bins * sa.df();
    let tol_b = tol_bins * sb.df();
    let pa: Vec<_> = ca
        .peaks
        .iter()
        .filter(|p| p.frequency_hz <= fmax_a_hz)
        .collect();
    let pb: Vec<_> = cb
        .peaks
        .iter()
        .filter(|p| p.frequency_hz <= fmax_b_hz)
        .collect();
    // A peak the analyzer labelled with the second shaft only (every label
    // names X2) has no place in a log without one.
    let lacks = |labels: &[String], to: (f64, Option<f64>)| {
        to.1.is_none() && !labels.is_empty() && labels.iter().all(|l| names_x2(l))
    };
    let mapped: Vec<Mapped> = pa
        .iter()
        .map(|p| {
            if lacks(&p.labels, speeds_b) {
                Mapped::MissingShaft(p.labels[0].clone())
            } else {
                map_frequency(p.frequency_hz, speeds_a, speeds_b, tol_a)
            }
        })
        .collect();
    // Candidates by distance, assigned greedily one to one.
    let mut cand = Vec::new();
    for (i, m) in mapped.iter().enumerate() {
        let Mapped::At(g, _) = m else { continue };
        for (j, q) in pb.iter().enumerate() {
            let d = (q.frequency_hz - g).abs();
            if d <= tol {
                cand.push((d, i, j));
            }
        }
    }
    cand.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    let mut used_a = vec![None; pa.len()];
    let mut used_b = vec![false; pb.len()];
    for (_, i, j) in cand {
        if used_a[i].is_none() && !used_b[j] {
            used_a[i] = Some(j);
            used_b[j] = true;
        }
    }
    // A's lines of a shaft B lacks: B's peaks must not be matched on them.
    let a_only_shaft: Vec<f64> = pa
        .iter()
        .zip(&mapped)
        .filter(|(_, m)| matches!(m, Mapped::MissingShaft(_)))
        .map(|(p, _)| p.frequency_hz)
        .collect();
    let (x1a, x1b) = (speeds_a.0, speeds_b.0);
    let absolute = conv.scale_known;
    let mut rows = Vec::new();
    let mut push = |label: Option<String>, fa: f64, fb: f64, aa: f64, ab: f64, status: &str| {
        let r = ab / aa;
        let scored = status != "shaft_not_in_a" && status != "shaft_not_in_b";
        rows.push(LineRow {
            label,
            order: fa / x1a,
            order_b: fb / x1b,
            frequency_a_hz: fa,
            frequency_b_hz: fb,
            amplitude_a: aa,
            amplitude_b: ab,
            ratio: r,
            ratio_db: ratio_db(r),
            status: status.into(),
            weight: aa.max(ab),
            score: (absolute && scored).then(|| amplitude_score(aa, ab)),
            relative_a: None,
            relative_b: None,
            pattern_score: None,
        });
    };
    for (i, p) in pa.iter().enumerate() {
        match (&mapped[i], used_a[i]) {
            (Mapped::MissingShaft(name), _) => push(
                p.label.clone().or_else(|| Some(name.clone())),
                p.frequency_hz,
                f64::NAN,
                p.amplitude,
                f64::NAN,
                "shaft_not_in_b",
            ),
            (Mapped::At(_, l), Some(j)) => push(
                p.label
                    .clone()
                    .or_else(|| l.as_ref().map(|l| l.name.clone())),
                p.frequency_hz,
                pb[j].frequency_hz,
                p.amplitude,
                conv.apply(pb[j].amplitude, pb[j].frequency_hz),
                "matched",
            ),
            (Mapped::At(g, l), None) => {
                let vb = amplitude_at(sb, *g);
                push(
                    p.label
                        .clone()
                        .or_else(|| l.as_ref().map(|l| l.name.clone())),
                    p.frequency_hz,
                    *g,
                    p.amplitude,
                    conv.apply(vb, *g),
                    if vb >= present_b { "matched" } else { "only_a" },
                )
            }
        }
    }
    for (j, q) in pb.iter().enumerate() {
        if used_b[j] {
            continue;
        }
        let m = if lacks(&q.labels, speeds_a) {
            Mapped::MissingShaft(q.labels[0].clone())
        } else {
            map_frequency(q.frequency_hz, speeds_b, speeds_a, tol_b)
        };
        let ab = conv.apply(q.amplitude, q.frequency_hz);
        match m {
            Mapped::MissingShaft(name) => push(
                q.label.clone().or(Some(name)),
                f64::NAN,
                q.frequency_hz,
                f64::NAN,
                ab,
                "shaft_not_in_a",
            ),
            Mapped::At(g, l) => {
                let label = l.map(|l| l.name).or_else(|| q.label.clone());
                // On a line of a shaft B lacks, A's reading is that line:
                // not a match.
                if a_only_shaft.iter().any(|f| (f - g).abs() <= tol) {
                    push(label, g, q.frequency_hz, 0.0, ab, "only_b");
                    continue;
                }
                let va = amplitude_at(sa, g);
                push(
                    label,
                    g,
                    q.frequency_hz,
                    va,
                    ab,
                    if va >= present_a { "matched" } else { "only_b" },
                );
            }
        }
    }
    rows.retain(|r| {
        r.status.starts_with("shaft_not_in")
            || (r.amplitude_a.is_finite() && r.amplitude_b.is_finite())
    });
    rows.sort_by(|x, y| {
        let key = |r: &LineRow| {
            if r.order.is_finite() {
                r.order
            } else {
                r.order_b
            }
        };
        key(x).total_cmp(&key(y))
    });
    rows
}

/// Fills the pattern columns of the peak table: each amplitude over the
/// same log's 1X1 amplitude (`ref_a`, `ref_b` in the rows' units; None
/// when that log's 1X1 is not a line).
pub fn normalize_lines(rows: &mut [LineRow], ref_a: Option<f64>, ref_b: Option<f64>) {
    for r in rows {
        r.relative_a = ref_a.map(|x| r.amplitude_a / x).filter(|v| v.is_finite());
        r.relative_b = ref_b.map(|x| r.amplitude_b / x).filter(|v| v.is_finite());
        r.pattern_score = match (r.relative_a, r.relative_b) {
            (Some(a), Some(b)) if !r.status.starts_with("shaft_not_in") => {
                Some(amplitude_score(a, b))
            }
            _ => None,
        };
    }
}

/// The order table: each order label of A's channel against the same label
/// of B's (each at its own shaft speeds), below `fmax_a_hz` in A and
/// `fmax_b_hz` in B. Labels of a shaft one log lacks are not in both.
#[allow(clippy::too_many_arguments)]
pub fn order_table(
    ca: &ChannelReport,
    cb: &ChannelReport,
    conv: Conversion,
    fmax_a_hz: f64,
    fmax_b_hz: f64,
    present_over_floor: f64,
) -> Vec<OrderRow> {
    let mut out = Vec::new();
    let (ref_a, ref_b) = one_x_refs(ca, cb, conv, present_over_floor);
    for oa in &ca.orders {
        let Some(ob) = cb.orders.iter().find(|o| o.label == oa.label) else {
            continue;
        };
        if oa.frequency_hz > fmax_a_hz || ob.frequency_hz > fmax_b_hz {
            continue;
        }
        let aa = oa.amplitude;
        let ab = conv.apply(ob.amplitude, ob.frequency_hz);
        let present_a = aa >= present_over_floor * ca.spectrum.noise_floor;
        let present_b = ob.amplitude >= present_over_floor * cb.spectrum.noise_floor;
        if !(aa.is_finite() && ab.is_finite()) {
            continue;
        }
        let r = ab / aa;
        let relative_a = ref_a.map(|x| aa / x).filter(|v| v.is_finite());
        let relative_b = ref_b.map(|x| ab / x).filter(|v| v.is_finite());
        out.push(OrderRow {
            label: oa.label.clone(),
            frequency_a_hz: oa.frequency_hz,
            frequency_b_hz: ob.frequency_hz,
            amplitude_a: aa,
            amplitude_b: ab,
            ratio: r,
            ratio_db: ratio_db(r),
            present_a,
            present_b,
            score: conv.scale_known.then(|| amplitude_score(aa, ab)),
            relative_a,
            relative_b,
            pattern_score: match (relative_a, relative_b) {
                (Some(a), Some(b)) => Some(amplitude_score(a, b)),
                _ => None,
            },
        });
    }
    out
}

/// Each log's 1X1 amplitude in the rows' units (B converted), when it is a
/// line (at least `present_over_floor` times the channel's noise floor).
pub fn one_x_refs(
    ca: &ChannelReport,
    cb: &ChannelReport,
    conv: Conversion,
    present_over_floor: f64,
) -> (Option<f64>, Option<f64>) {
    let one_x = |c: &ChannelReport| {
        c.orders
            .iter()
            .find(|o| o.label == "1X1")
            .filter(|o| o.amplitude >= present_over_floor * c.spectrum.noise_floor)
            .map(|o| (o.amplitude, o.frequency_hz))
    };
    (
        one_x(ca).map(|x| x.0),
        one_x(cb).map(|(v, f)| conv.apply(v, f)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn conv(ua: &str, ub: &str) -> Conversion {
        let (c, note) = Conversion::between(ua, "", ub, "");
        assert!(c.scale_known && note.is_none(), "{ua} {ub}");
        c
    }

    #[test]
    fn conversions() {
        let c = conv("m", "um");
        assert_eq!(c.power, 0);
        assert!((c.apply(5.0, 10.0) - 5e-6).abs() < 1e-18);
        // 1 m/s^2 at 1/(2 pi) Hz is 1 m of displacement.
        let c = conv("m", "m/s^2");
        assert_eq!(c.power, -2);
        assert!((c.apply(1.0, 1.0 / TAU) - 1.0).abs() < 1e-12);
        // 1 g at 10 Hz: 9.80665 / (2 pi 10)^2 m.
        let c = conv("m", "g");
        let want = 9.80665 / (TAU * 10.0).powi(2);
        assert!((c.apply(1.0, 10.0) - want).abs() < 1e-15);
        // Displacement to acceleration differentiates.
        let c = conv("m/s^2", "mm");
        assert!((c.apply(1.0, 1.0) - 1e-3 * TAU * TAU).abs() < 1e-12);
        // No defined conversion: pattern only, quantity from the kind.
        let (c, note) = Conversion::between("m/s^2", "accelerometer", "unknown", "accelerometer");
        assert!(!c.scale_known && c.power == 0);
        assert!(note.unwrap().contains("pattern only"));
        let (c, _) = Conversion::between("m", "proximity", "unknown", "accelerometer");
        assert!(!c.scale_known);
        assert_eq!(c.power, -2);
        let (c, note) = Conversion::between("m", "", "V", "");
        assert!(!c.scale_known && c.power == 0);
        assert!(note.unwrap().contains("same quantity is assumed"));
        let (c, note) = Conversion::between("unknown", "", "unknown", "");
        assert_eq!(c, Conversion::NONE);
        assert!(note.unwrap().contains("same unit"));
    }

    #[test]
    fn scores() {
        assert_eq!(amplitude_score(2.0, 1.0), 0.5);
        assert_eq!(amplitude_score(1.0, 1.0), 1.0);
        assert_eq!(amplitude_score(0.0, 1.0), 0.0);
        assert_eq!(amplitude_score(f64::NAN, 1.0), 0.0);
    }

    #[test]
    fn mapping_follows_each_shaft() {
        let at = |m: Mapped| match m {
            Mapped::At(g, l) => (g, l),
            Mapped::MissingShaft(n) => panic!("missing shaft {n}"),
        };
        // X2 - X1 at 20 Hz with X1 70, X2 90 Hz maps to 20.5 Hz when
        // X1 is 70.35 and X2 90.85 Hz.
        let (g, l) = at(map_frequency(
            20.0,
            (70.0, Some(90.0)),
            (70.35, Some(90.85)),
            0.5,
        ));
        assert_eq!(l.unwrap().name, "X2-X1");
        assert!((g - 20.5).abs() < 1e-12, "{g}");
        // An unlabelled line scales with X1.
        let (g, l) = at(map_frequency(1000.3, (70.0, None), (70.7, None), 0.5));
        assert!(l.is_none());
        assert!((g - 1010.303).abs() < 1e-9, "{g}");
        // X1+X2 of a two-shaft log has no place in a one-shaft log.
        assert_eq!(
            map_frequency(160.0, (70.0, Some(90.0)), (71.0, None), 0.5),
            Mapped::MissingShaft("X1+X2".into())
        );
        // 2X1 of a two-shaft log maps by X1.
        let (g, _) = at(map_frequency(140.0, (70.0, Some(90.0)), (21.0, None), 0.5));
        assert!((g - 42.0).abs() < 1e-12);
    }
}
