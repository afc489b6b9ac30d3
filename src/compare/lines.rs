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

/// Converts amplitudes of log B's channel into the unit of log A's channel:
/// `a = b * factor * (2 pi f)^power` at each line frequency `f`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conversion {
    /// SI scale of B's unit over SI scale of A's unit.
    pub factor: f64,
    /// Time derivatives from B's quantity to A's: negative integrates
    /// (e.g. -2 for acceleration to displacement).
    pub power: i32,
}

impl Conversion {
    /// The identity.
    pub const NONE: Conversion = Conversion {
        factor: 1.0,
        power: 0,
    };

    /// From `unit_b` to `unit_a`, or why there is none.
    pub fn between(unit_a: &str, unit_b: &str) -> Result<Self, String> {
        if unit_a == unit_b {
            return Ok(Self::NONE);
        }
        match (quantity(unit_a), quantity(unit_b)) {
            (Some((qa, fa)), Some((qb, fb))) => Ok(Conversion {
                factor: fb / fa,
                power: qa - qb,
            }),
            _ => Err(format!(
                "units `{unit_a}` and `{unit_b}` have no defined conversion \
                 (known: m, mm, um, mil, m/s, mm/s, in/s, m/s^2, mm/s^2, g)"
            )),
        }
    }

    /// B's amplitude `v` at `f_hz` in A's unit.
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

    /// In words.
    pub fn describe(&self) -> String {
        let scale = if self.factor == 1.0 {
            String::new()
        } else {
            format!("x {:e}", self.factor)
        };
        match self.power {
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
        }
    }
}

/// One row of the peak table.
#[derive(Debug, Clone, Serialize)]
pub struct LineRow {
    /// Order label (in A's speeds, else B's), or null.
    pub label: Option<String>,
    /// Frequency over A's X1.
    pub order: f64,
    pub frequency_a_hz: f64,
    pub frequency_b_hz: f64,
    /// A's amplitude (its reported peak, or the spectrum read at the
    /// order-mapped frequency when only B has the peak), A's unit.
    pub amplitude_a: f64,
    /// B's amplitude converted to A's unit.
    pub amplitude_b: f64,
    /// amplitude_b / amplitude_a.
    pub ratio: f64,
    pub ratio_db: f64,
    /// `matched`, `only_a`, `only_b`.
    pub status: String,
    /// max(amplitude_a, amplitude_b): the line's weight in the score.
    pub weight: f64,
    /// min/max of the two amplitudes.
    pub score: f64,
}

/// One order of the order table.
#[derive(Debug, Clone, Serialize)]
pub struct OrderRow {
    /// `1X1`, `2X1`, ..., `X2-X1`, `X1+X2`.
    pub label: String,
    pub frequency_a_hz: f64,
    pub frequency_b_hz: f64,
    pub amplitude_a: f64,
    /// In A's unit.
    pub amplitude_b: f64,
    pub ratio: f64,
    pub ratio_db: f64,
    /// The order is a line in A / in B: at least `present_over_floor` times
    /// that channel's noise floor (median bin). Orders absent from both are
    /// listed but left out of the score.
    pub present_a: bool,
    pub present_b: bool,
    pub score: f64,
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

/// Where a line at `f` (of a log with speeds `from`) falls in a log with
/// speeds `to`: through its order label `m X1 + n X2` (or `p/q` of a shaft)
/// when it has one (and the target log has the shafts it names), else at
/// the same multiple of X1.
fn map_frequency(
    f: f64,
    from: (f64, Option<f64>),
    to: (f64, Option<f64>),
    tol_hz: f64,
) -> (f64, Option<Label>) {
    let labels = label_peak(f, from.0, from.1, tol_hz);
    // A label with an X2 term maps only into a log that has an X2.
    if let Some(l) = labels
        .into_iter()
        .next()
        .filter(|l| l.n == 0 || to.1.is_some())
    {
        let (x1, x2) = (to.0, to.1.unwrap_or(0.0));
        let base = l.m as f64 * x1 + l.n as f64 * x2;
        let exact = match l.fraction {
            Some((p, q)) => base * p as f64 / q as f64,
            None => base,
        };
        let g = exact + l.error_hz * to.0 / from.0;
        return (g, Some(l));
    }
    (f * to.0 / from.0, None)
}

/// The peak table of a pair: peaks of A and of B below `fmax_hz`, paired
/// one to one when B's peak lies within `tol_bins` bins (of the coarser
/// spectrum) of A's peak mapped into B by its order. A peak without a
/// partner reads the other spectrum at the mapped frequency; it still counts
/// as matched when that reading is a line there (at least
/// `present_over_floor` times the other channel's noise floor: it was only
/// below the other log's top-N peak cut), else it is `only_a`/`only_b`.
#[allow(clippy::too_many_arguments)]
pub fn peak_table(
    ca: &ChannelReport,
    sa: &Spectrum,
    speeds_a: (f64, Option<f64>),
    cb: &ChannelReport,
    sb: &Spectrum,
    speeds_b: (f64, Option<f64>),
    conv: Conversion,
    fmax_hz: f64,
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
        .filter(|p| p.frequency_hz <= fmax_hz)
        .collect();
    let pb: Vec<_> = cb
        .peaks
        .iter()
        .filter(|p| p.frequency_hz <= fmax_hz)
        .collect();
    let mapped: Vec<(f64, Option<Label>)> = pa
        .iter()
        .map(|p| map_frequency(p.frequency_hz, speeds_a, speeds_b, tol_a))
        .collect();
    // Candidates by distance, assigned greedily one to one.
    let mut cand = Vec::new();
    for (i, (g, _)) in mapped.iter().enumerate() {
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
    let x1a = speeds_a.0;
    let mut rows = Vec::new();
    let mut push = |label: Option<String>, fa: f64, fb: f64, aa: f64, ab: f64, status: &str| {
        let r = ab / aa;
        rows.push(LineRow {
            label,
            order: fa / x1a,
            frequency_a_hz: fa,
            frequency_b_hz: fb,
            amplitude_a: aa,
            amplitude_b: ab,
            ratio: r,
            ratio_db: ratio_db(r),
            status: status.into(),
            weight: aa.max(ab),
            score: amplitude_score(aa, ab),
        });
    };
    for (i, p) in pa.iter().enumerate() {
        let (g, l) = &mapped[i];
        let label = p
            .label
            .clone()
            .or_else(|| l.as_ref().map(|l| l.name.clone()));
        match used_a[i] {
            Some(j) => push(
                label,
                p.frequency_hz,
                pb[j].frequency_hz,
                p.amplitude,
                conv.apply(pb[j].amplitude, pb[j].frequency_hz),
                "matched",
            ),
            None => {
                let vb = amplitude_at(sb, *g);
                push(
                    label,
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
        let (g, l) = map_frequency(q.frequency_hz, speeds_b, speeds_a, tol_b);
        let label = l.map(|l| l.name).or_else(|| q.label.clone());
        let va = amplitude_at(sa, g);
        push(
            label,
            g,
            q.frequency_hz,
            va,
            conv.apply(q.amplitude, q.frequency_hz),
            if va >= present_a { "matched" } else { "only_b" },
        );
    }
    rows.retain(|r| r.amplitude_a.is_finite() && r.amplitude_b.is_finite());
    rows.sort_by(|x, y| x.order.total_cmp(&y.order));
    rows
}

/// The order table: each order label of A's channel against the same label
/// of B's (each at its own shaft speeds), below `fmax_hz` in both.
pub fn order_table(
    ca: &ChannelReport,
    cb: &ChannelReport,
    conv: Conversion,
    fmax_hz: f64,
    present_over_floor: f64,
) -> Vec<OrderRow> {
    let mut out = Vec::new();
    for oa in &ca.orders {
        let Some(ob) = cb.orders.iter().find(|o| o.label == oa.label) else {
            continue;
        };
        if oa.frequency_hz > fmax_hz || ob.frequency_hz > fmax_hz {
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
            score: amplitude_score(aa, ab),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions() {
        let c = Conversion::between("m", "um").unwrap();
        assert_eq!(c.power, 0);
        assert!((c.apply(5.0, 10.0) - 5e-6).abs() < 1e-18);
        // 1 m/s^2 at 1/(2 pi) Hz is 1 m of displacement.
        let c = Conversion::between("m", "m/s^2").unwrap();
        assert_eq!(c.power, -2);
        assert!((c.apply(1.0, 1.0 / TAU) - 1.0).abs() < 1e-12);
        // 1 g at 10 Hz: 9.80665 / (2 pi 10)^2 m.
        let c = Conversion::between("m", "g").unwrap();
        let want = 9.80665 / (TAU * 10.0).powi(2);
        assert!((c.apply(1.0, 10.0) - want).abs() < 1e-15);
        // Displacement to acceleration differentiates.
        let c = Conversion::between("m/s^2", "mm").unwrap();
        assert!((c.apply(1.0, 1.0) - 1e-3 * TAU * TAU).abs() < 1e-12);
        assert!(Conversion::between("V", "m").is_err());
        assert_eq!(
            Conversion::between("unknown", "unknown").unwrap(),
            Conversion::NONE
        );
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
        // X2 - X1 at 20 Hz with X1 70, X2 90 Hz maps to 20.5 Hz when
        // X1 is 70.35 and X2 90.85 Hz.
        let (g, l) = map_frequency(20.0, (70.0, Some(90.0)), (70.35, Some(90.85)), 0.5);
        assert_eq!(l.unwrap().name, "X2-X1");
        assert!((g - 20.5).abs() < 1e-12, "{g}");
        // An unlabelled line scales with X1.
        let (g, l) = map_frequency(1000.3, (70.0, None), (70.7, None), 0.5);
        assert!(l.is_none());
        assert!((g - 1010.303).abs() < 1e-9, "{g}");
        // X1+X2 of a two-shaft log into a one-shaft log: scaled with X1.
        let (g, l) = map_frequency(160.0, (70.0, Some(90.0)), (71.0, None), 0.5);
        assert!(l.is_none());
        assert!((g - 160.0 * 71.0 / 70.0).abs() < 1e-9, "{g}");
    }
}
