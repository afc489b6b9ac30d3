//! Mechanical (pedestal) looseness: a one-sided, impacting contact makes
//! the response periodic but strongly nonlinear, so the shaft's harmonic
//! series grows (1X..10X and beyond), half orders appear when it is severe,
//! the waveform is truncated or impulsive on one side, and an orbit at the
//! loose bearing flattens (paper sections 3.1, 3.2 and 4; Bently & Hatch
//! 2002 ch. on looseness; Muszynska 2005 ch. 6; ISO 13373-3 annex,
//! "mechanical looseness: 1X and many harmonics, sometimes 1/2X
//! harmonics").
//!
//! No single signature decides: the rule weighs families (harmonics, half
//! orders, combination lines, waveform asymmetry, orbit shape, growth over
//! a baseline) and needs the harmonic family plus at least one other, since
//! harmonics alone are also what misalignment and many healthy machines
//! show (the CWRU normal motor has 2X-10X at 17-36 dB over their floors).

use super::{
    ChannelOrders, DiagnosisConfig, Evidence, LocationInput, RuleOutcome, best, ev, finding, score,
};

/// Evaluates the looseness rule at one location.
pub fn evaluate(loc: &LocationInput, cfg: &DiagnosisConfig) -> RuleOutcome {
    let ch = &loc.channels;
    let lc = &cfg.looseness;
    let w = &lc.weights;
    let db = cfg.lines.line_over_local_floor_db;
    let over = cfg.lines.present_over_floor;
    // A harmonic counts only where it stands out of the noise (the same
    // `db` over its local floor as 1X must): a line under it is absent (0),
    // since its measured ratio is then mostly the floor's (a tight rig with
    // its probes at the ADC noise read 3X/1X = 0.08 from a 3X line 6 dB over
    // its floor).
    let ratio = |c: &ChannelOrders, n: usize| {
        let l = c.x(n);
        let r = c.displacement_ratio(&l, db);
        if r.is_finite() && !ChannelOrders::present(&l, db) {
            0.0
        } else {
            r
        }
    };
    let r2 = best(ch, |c| ratio(c, 2));
    let r3 = best(ch, |c| ratio(c, 3));
    let count = |lines: &[super::OrderLine]| {
        if lines.iter().all(|l| !l.amplitude.is_finite()) {
            return f64::NAN;
        }
        lines
            .iter()
            .filter(|l| ChannelOrders::present(l, db))
            .count() as f64
    };
    let harmonics = best(ch, |c| count(c.harmonics.get(1..).unwrap_or(&[])));
    let halves = best(ch, |c| count(&c.half_orders));
    let db_txt = format!("{db} dB");
    let mut rows: Vec<(Family, Evidence)> = vec![
        (
            Family::Harmonics,
            ev(
                "2X/1X displacement-equivalent",
                r2.clone(),
                true,
                lc.ratio_2x,
                w.ratio_2x,
                false,
            ),
        ),
        (
            Family::Harmonics,
            ev(
                "3X/1X displacement-equivalent",
                r3.clone(),
                true,
                lc.ratio_3x,
                w.ratio_3x,
                false,
            ),
        ),
        (
            Family::Harmonics,
            ev(
                &format!("harmonics 2X-10X at >= {db_txt} over local floor, count"),
                harmonics,
                true,
                lc.harmonics_present as f64,
                w.harmonics_present,
                false,
            ),
        ),
        (
            Family::HalfOrders,
            ev(
                &format!("half orders 1/2X, 3/2X, 5/2X at >= {db_txt} over local floor, count"),
                halves,
                true,
                lc.half_orders_present as f64,
                w.half_orders_present,
                false,
            ),
        ),
        (
            Family::Combination,
            ev(
                "X2-X1 line / noise floor (median bin)",
                best(ch, |c| c.difference / c.floor),
                true,
                over,
                w.combination_difference,
                false,
            ),
        ),
        (
            Family::Combination,
            ev(
                "X1+X2 line / noise floor (median bin)",
                best(ch, |c| c.sum / c.floor),
                true,
                over,
                w.combination_sum,
                false,
            ),
        ),
        (
            Family::Waveform,
            ev(
                "waveform |skewness|",
                best(ch, |c| c.skewness.abs()),
                true,
                lc.skewness,
                w.skewness,
                false,
            ),
        ),
        (
            Family::Waveform,
            ev(
                "waveform tail asymmetry max(t, 1/t), 0.1 % quantiles",
                best(ch, |c| c.tail_asymmetry),
                true,
                lc.tail_asymmetry,
                w.tail_asymmetry,
                false,
            ),
        ),
        (
            Family::Waveform,
            ev(
                "waveform peak asymmetry max(a, 1/a), displacement",
                best(ch, |c| c.shape.map_or(f64::NAN, |s| s.0.max(1.0 / s.0))),
                true,
                lc.peak_asymmetry,
                w.peak_asymmetry,
                false,
            ),
        ),
        (
            Family::Waveform,
            ev(
                "waveform plateau share, displacement",
                best(ch, |c| c.shape.map_or(f64::NAN, |s| s.1)),
                true,
                lc.plateau_share,
                w.plateau_share,
                false,
            ),
        ),
        (
            Family::Impulsiveness,
            ev(
                "waveform kurtosis (impulsiveness; never decides alone)",
                best(ch, |c| c.kurtosis),
                true,
                lc.kurtosis,
                w.kurtosis,
                false,
            ),
        ),
        (
            Family::Orbit,
            ev(
                "orbit minor/major",
                (loc.orbit_ratio.unwrap_or(f64::NAN), None),
                false,
                lc.orbit_ratio,
                w.orbit_ratio,
                false,
            ),
        ),
    ];
    if !loc.baseline.is_empty() {
        let bc = &cfg.baseline;
        let growth = |name: &str, f: fn(&ChannelOrders) -> super::OrderLine| {
            (
                Family::Growth,
                ev(name, loc.growth(f), true, bc.growth, bc.weight, false),
            )
        };
        rows.push(growth("2X vs baseline", |c| c.x(2)));
        rows.push(growth("3X vs baseline", |c| c.x(3)));
        let line = |a: f64, floor: f64| super::OrderLine {
            order: f64::NAN,
            amplitude: a,
            floor,
        };
        rows.push((
            Family::Growth,
            ev(
                "X2-X1 vs baseline",
                loc.growth(|c| line(c.difference, c.floor)),
                true,
                bc.growth,
                bc.weight,
                false,
            ),
        ));
        rows.push((
            Family::Growth,
            ev(
                "X1+X2 vs baseline",
                loc.growth(|c| line(c.sum, c.floor)),
                true,
                bc.growth,
                bc.weight,
                false,
            ),
        ));
    }
    let passed = |f: Family| rows.iter().any(|(g, e)| *g == f && e.pass);
    let harmonic_family = passed(Family::Harmonics);
    let families = Family::DECIDING.iter().filter(|&&f| passed(f)).count();
    // Score: the weighted share of the applicable families that pass, a
    // family weighing as its heaviest applicable row. Per family, not per
    // row: an accelerometer sees the impacts as many high harmonics while
    // its displacement-equivalent 2X/1X stays small, and one failed row
    // must not outvote the family that passed.
    let (mut got, mut total) = (0.0, 0.0);
    for f in Family::DECIDING {
        let w = rows
            .iter()
            .filter(|(g, e)| *g == f && e.measured.is_finite())
            .map(|(_, e)| e.weight)
            .fold(0.0, f64::max);
        total += w;
        if passed(f) {
            got += w;
        }
    }
    let s = if total > 0.0 { got / total } else { 0.0 };
    let mut rows: Vec<Evidence> = rows.into_iter().map(|(_, e)| e).collect();
    rows.push(ev(
        "harmonic family passed (1 = yes)",
        (if harmonic_family { 1.0 } else { 0.0 }, None),
        true,
        1.0,
        0.0,
        true,
    ));
    rows.push(ev(
        "signature families passed (harmonics, half orders, combination lines, waveform asymmetry, orbit, baseline growth)",
        (families as f64, None),
        true,
        lc.min_signature_families as f64,
        0.0,
        true,
    ));
    let (_, req) = score(&rows);
    let finding = (req && s >= lc.min_score).then(|| {
        let mut f = finding(loc, "pedestal_looseness", s, rows.clone());
        let h = (r2.0.powi(2) + r3.0.max(0.0).powi(2)).sqrt();
        if h.is_finite() {
            let sev = if h >= lc.severity.severe {
                "severe"
            } else if h >= lc.severity.moderate {
                "moderate"
            } else {
                "slight"
            };
            f.severity = Some(sev.into());
            f.severity_index = Some(h);
        }
        f
    });
    RuleOutcome {
        rows,
        score: s,
        finding,
    }
}

/// Signature families of the rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Family {
    Harmonics,
    HalfOrders,
    Combination,
    Waveform,
    /// Kurtosis: evidence only (bearing defects are impulsive too).
    Impulsiveness,
    Orbit,
    Growth,
}

impl Family {
    /// The families counted against `min_signature_families`.
    const DECIDING: [Family; 6] = [
        Family::Harmonics,
        Family::HalfOrders,
        Family::Combination,
        Family::Waveform,
        Family::Orbit,
        Family::Growth,
    ];
}
