//! The self-contained HTML page of a [`Comparison`] (inline CSS and SVG, no
//! scripts): the scores first, then per channel pair the two spectra
//! overlaid on the common axis (linear and log) with the peaks of both
//! labelled, the peak table, the order amplitudes as side-by-side bars and
//! the waveform features; the orbits of paired probe pairs overlaid; both
//! diagnoses. Log A is drawn in blue, log B in orange.

use super::{Analyses, Comparison, PairComparison, channel_spectrum};
use crate::analysis::{ProbePair, Spectrum};
use crate::diagnosis::DiagnosisConfig;
use crate::recording::Recording;
use crate::report::OrbitReport;
use crate::report::html::{
    CSS, Frame, H, MB, ML, MR, MT, W, axes, decimate, diagnosis_table, escape, num, polyline,
    spectrum_frame, svg_open,
};
use std::fmt::Write;

const EXTRA_CSS: &str = ".ta{fill:none;stroke:#1f5fbf;stroke-width:1.1}.tb{fill:none;stroke:#d9480f;stroke-width:1.1;stroke-opacity:.85}\
.pa{fill:#1f5fbf}.pb{fill:#d9480f}.la{font-size:11px;fill:#1f5fbf;font-weight:bold}.lb{font-size:11px;fill:#d9480f;font-weight:bold}\
.ba{fill:#1f5fbf}.bb{fill:#d9480f}.same{color:#1a7f37;font-weight:bold}.diff{color:#b42318;font-weight:bold}";

/// Revolutions of the slower shaft in the orbit overlays.
const REVOLUTIONS: f64 = 5.0;

/// Linear interpolation of `spec` at `f` (NaN outside).
fn interp(spec: &Spectrum, f: f64) -> f64 {
    let df = spec.df();
    let pos = f / df;
    if !(pos >= 0.0) || pos > (spec.values.len() - 1) as f64 {
        return f64::NAN;
    }
    let i = (pos.floor() as usize).min(spec.values.len() - 2);
    let t = pos - i as f64;
    spec.values[i] * (1.0 - t) + spec.values[i + 1] * t
}

fn score_text(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.3}")).unwrap_or_else(|| "n/a".into())
}

/// Renders the page; `ra`/`rb` are the logs the comparison was made from.
pub fn render_html(
    cmp: &Comparison,
    an: &Analyses,
    ra: &Recording,
    rb: &Recording,
    cfg: &DiagnosisConfig,
) -> Result<String, String> {
    let mut s = String::with_capacity(1 << 20);
    let title = format!("rotordaq compare: {} vs {}", cmp.a.file, cmp.b.file);
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>{}</title><style>{CSS}{EXTRA_CSS}</style></head><body>",
        escape(&title)
    );
    let _ = write!(
        s,
        "<h1>rotordaq compare</h1><p><span class=\"la\">A</span>: {} (simulated: {})<br>\
         <span class=\"lb\">B</span>: {} (simulated: {})</p>",
        escape(&cmp.a.file),
        cmp.a
            .simulated
            .map(|b| b.to_string())
            .unwrap_or("unknown".into()),
        escape(&cmp.b.file),
        cmp.b
            .simulated
            .map(|b| b.to_string())
            .unwrap_or("unknown".into()),
    );
    for (w, l) in [(&cmp.a.warnings, "A"), (&cmp.b.warnings, "B")] {
        for x in w {
            let _ = write!(s, "<p class=\"warn\">warning ({l}): {}</p>", escape(x));
        }
    }

    // Scores.
    let cls = if cmp.scores.basically_same {
        "same"
    } else {
        "diff"
    };
    let _ = write!(
        s,
        "<h2>Agreement</h2><p class=\"{cls}\">{}</p><table><tr><th>family</th><th>basis</th><th>score</th>\
         <th>threshold</th><th>result</th></tr>",
        escape(&cmp.scores.verdict)
    );
    for f in &cmp.scores.families {
        let (c, r) = match f.score {
            None => ("na", "n/a"),
            Some(_) if f.same => ("pass", "same"),
            Some(_) => ("fail", "different"),
        };
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td class=\"n\">{}</td><td class=\"n\">{:.2}</td><td class=\"{c}\">{r}</td></tr>",
            escape(&f.family),
            escape(&f.basis),
            score_text(f.score),
            f.threshold
        );
    }
    let _ = write!(
        s,
        "<tr><td>absolute (mean)</td><td>absolute</td><td class=\"n\">{}</td><td></td><td></td></tr>\
         <tr><td>pattern (mean)</td><td>pattern</td><td class=\"n\">{}</td><td></td><td></td></tr>\
         <tr><td>overall (mean)</td><td></td><td class=\"n\">{}</td><td></td><td></td></tr></table>\
         <p>Scores are defined in docs/validation.md. <b>absolute</b>: levels in A's unit (amplitude-weighted \
         min/max of the line and order amplitudes, rms, pk-pk, orbit sizes); needs a unit conversion. \
         <b>pattern</b>: level-free (lines and harmonic ratios nX/1X normalized to each log's 1X, waveform \
         and orbit shape). <b>verdict</b>: the overlap of the fault sets where both logs were assessed.</p>",
        score_text(cmp.scores.absolute),
        score_text(cmp.scores.pattern),
        score_text(cmp.scores.overall)
    );
    for w in &cmp.warnings {
        let _ = write!(s, "<p class=\"warn\">warning: {}</p>", escape(w));
    }

    // Speeds and pairing.
    let _ = write!(
        s,
        "<h2>Speeds</h2><p>A: {} ({}); B: {} ({})</p><table><tr><th>label</th><th>shaft A</th>\
         <th>rpm A</th><th>shaft B</th><th>rpm B</th><th>B/A</th></tr>",
        escape(&cmp.a.speeds.source),
        escape(&cmp.a.speeds.note),
        escape(&cmp.b.speeds.source),
        escape(&cmp.b.speeds.note)
    );
    for r in &cmp.speeds {
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td class=\"n\">{:.1}</td><td>{}</td><td class=\"n\">{:.1}</td><td class=\"n\">{:.5}</td></tr>",
            escape(&r.label),
            escape(&r.shaft_a),
            r.rpm_a,
            escape(&r.shaft_b),
            r.rpm_b,
            r.ratio
        );
    }
    let _ = write!(
        s,
        "</table><p>Axis: <b>{}</b> ({})</p>",
        if cmp.axis.kind == "order" {
            "orders of X1"
        } else {
            "Hz"
        },
        escape(&cmp.axis.reason)
    );
    s.push_str(
        "<h2>Channel pairs</h2><table><tr><th>A</th><th>B</th><th>paired by</th>\
         <th>conversion B to A</th><th>band</th><th>lines (absolute)</th><th>orders (absolute)</th>\
         <th>waveform (absolute)</th><th>lines (pattern)</th><th>harmonics (pattern)</th>\
         <th>waveform shape (pattern)</th></tr>",
    );
    for p in &cmp.pairs {
        let _ = write!(
            s,
            "<tr><td>{} ({}, {})</td><td>{} ({}, {})</td><td>{}</td><td>{}</td><td>0-{:.0} Hz, {:.1} orders ({})</td>\
             <td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td></tr>",
            escape(&p.channel_a),
            escape(&p.kind_a),
            escape(&p.location_a),
            escape(&p.channel_b),
            escape(&p.kind_b),
            escape(&p.location_b),
            escape(&p.paired_by),
            escape(&p.conversion),
            p.band.fmax_hz,
            p.band.fmax_orders,
            escape(&p.band.limited_by),
            score_text(p.scores.lines),
            score_text(p.scores.orders),
            score_text(p.scores.waveform),
            score_text(p.scores.lines_pattern),
            score_text(p.scores.harmonics),
            score_text(p.scores.waveform_shape)
        );
    }
    s.push_str("</table>");
    if !cmp.unpaired_a.is_empty() || !cmp.unpaired_b.is_empty() {
        let _ = write!(
            s,
            "<p>unpaired: A [{}], B [{}]</p>",
            escape(&cmp.unpaired_a.join(", ")),
            escape(&cmp.unpaired_b.join(", "))
        );
    }

    for p in &cmp.pairs {
        pair_section(&mut s, p, an, ra, rb, cfg)?;
    }

    if !cmp.orbits.is_empty() {
        s.push_str("<h2>Orbits</h2>");
    }
    let slow = |r: &crate::report::Report| {
        r.speeds
            .shafts
            .iter()
            .map(|x| x.hz)
            .filter(|h| *h > 0.0)
            .fold(f64::INFINITY, f64::min)
    };
    for o in &cmp.orbits {
        let (Some(oa), Some(ob)) = (
            an.a.orbits.iter().find(|x| x.x_channel == o.channels_a[0]),
            an.b.orbits.iter().find(|x| x.x_channel == o.channels_b[0]),
        ) else {
            continue;
        };
        let scale = cmp
            .pairs
            .iter()
            .find(|p| p.channel_a == o.channels_a[0])
            .map(|p| p.conv.factor)
            .unwrap_or(1.0);
        let _ = write!(
            s,
            "<h3>{} ({}/{}) vs {} ({}/{}): absolute {}, pattern {}</h3>",
            escape(&o.location_a),
            escape(&o.channels_a[0]),
            escape(&o.channels_a[1]),
            escape(&o.location_b),
            escape(&o.channels_b[0]),
            escape(&o.channels_b[1]),
            score_text(o.score),
            score_text(o.shape_score)
        );
        orbit_overlay(&mut s, ra, oa, slow(&an.a), rb, ob, slow(&an.b), scale)?;
        feature_table(&mut s, &o.features);
    }

    s.push_str("<h2>Diagnosis</h2><table><tr><th>location A</th><th>location B</th><th>shaft</th><th>faults A</th><th>faults B</th><th>agreement</th><th>note</th></tr>");
    for d in &cmp.diagnosis {
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"n\">{}</td><td>{}</td></tr>",
            escape(&d.location_a),
            escape(&d.location_b),
            escape(&d.shaft),
            escape(&d.faults_a.join(", ")),
            escape(&d.faults_b.join(", ")),
            d.score
                .map(|x| format!("{x:.2}"))
                .unwrap_or_else(|| "not_assessed".into()),
            escape(&d.note)
        );
    }
    s.push_str("</table><div class=\"pair\"><div><h3>A</h3>");
    diagnosis_table(&mut s, &an.a);
    s.push_str("</div><div><h3>B</h3>");
    diagnosis_table(&mut s, &an.b);
    s.push_str("</div></div></body></html>\n");
    Ok(s)
}

fn feature_table(s: &mut String, rows: &[super::score::FeatureRow]) {
    s.push_str("<table><tr><th>feature</th><th>basis</th><th>A</th><th>B</th><th>score</th><th>how</th></tr>");
    for r in rows {
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td>{}</td></tr>",
            escape(&r.name),
            escape(&r.basis),
            num(r.a),
            num(r.b),
            score_text(r.score),
            escape(&r.note)
        );
    }
    s.push_str("</table>");
}

fn pair_section(
    s: &mut String,
    p: &PairComparison,
    an: &Analyses,
    ra: &Recording,
    rb: &Recording,
    cfg: &DiagnosisConfig,
) -> Result<(), String> {
    let sa = channel_spectrum(ra, &an.a, &p.channel_a, cfg)?;
    let sb = channel_spectrum(rb, &an.b, &p.channel_b, cfg)?;
    let conv = p.conv;
    let order_axis = an_axis_is_order(an);
    let (x1a, x1b) = (
        an.a.speeds.shafts.first().map(|x| x.hz).unwrap_or(f64::NAN),
        an.b.speeds.shafts.first().map(|x| x.hz).unwrap_or(f64::NAN),
    );
    let _ = write!(
        s,
        "<h2>{} (A) vs {} (B)</h2><p>paired by {}{}; amplitudes in {}; B converted: {}; \
         common band 0-{:.1} Hz in A, 0-{:.1} Hz in B ({:.2} orders of X1; {}), df {:.3} Hz (A {:.3}, B {:.3}); {}; peak match within \
         {:.3} Hz = {:.4} orders of X1; overlays on the <b>{}</b> axis</p>",
        escape(&p.channel_a),
        escape(&p.channel_b),
        escape(&p.paired_by),
        if p.pairing_note.is_empty() {
            String::new()
        } else {
            format!(" ({})", escape(&p.pairing_note))
        },
        escape(&p.unit),
        escape(&p.conversion),
        p.band.fmax_hz,
        p.band.fmax_b_hz,
        p.band.fmax_orders,
        escape(&p.band.limited_by),
        p.band.df_hz,
        p.band.resolution_a_hz,
        p.band.resolution_b_hz,
        escape(&p.band.method),
        p.band.tolerance_hz,
        p.band.tolerance_orders,
        if order_axis {
            "order (of each log's X1)"
        } else {
            "Hz"
        }
    );
    // Spectra on the common axis (Hz, or orders of each log's X1), to a
    // bit past the highest line shown.
    let (sxa, sxb) = if order_axis { (x1a, x1b) } else { (1.0, 1.0) };
    let top_line = p
        .lines
        .iter()
        .map(|r| (r.frequency_a_hz / sxa).max(r.frequency_b_hz / sxb))
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    let fast_a =
        an.a.speeds
            .shafts
            .iter()
            .map(|x| x.hz / sxa)
            .fold(0.0f64, f64::max);
    let fast_b =
        an.b.speeds
            .shafts
            .iter()
            .map(|x| x.hz / sxb)
            .fold(0.0f64, f64::max);
    let xmax = if order_axis {
        p.band.fmax_orders
    } else {
        p.band.fmax_hz
    };
    let xplot = (12.0 * fast_a.max(fast_b)).max(1.1 * top_line).min(xmax);
    let xplot = if xplot > 0.0 { xplot } else { xmax };
    let dx = if order_axis {
        (sa.df() / x1a).max(sb.df() / x1b)
    } else {
        p.band.df_hz
    };
    let n = (xplot / dx).floor() as usize;
    let axis: Vec<f64> = (1..=n).map(|k| k as f64 * dx).collect();
    let va: Vec<f64> = axis.iter().map(|x| interp(&sa, *x * sxa)).collect();
    let vb: Vec<f64> = axis
        .iter()
        .map(|x| conv.apply(interp(&sb, *x * sxb), *x * sxb))
        .collect();
    let xlabel = if order_axis {
        format!("order of X1 (A {:.2} Hz, B {:.2} Hz)", x1a, x1b)
    } else {
        "frequency (Hz)".to_string()
    };
    let ov = Overlay {
        axis: &axis,
        xmax: xplot,
        xdiv: (sxa, sxb),
        xlabel: &xlabel,
    };
    if p.absolute {
        let ylabel = format!("amplitude ({})", p.unit);
        for log_y in [false, true] {
            overlay_svg(s, &ov, &va, &vb, (1.0, 1.0), p, &ylabel, log_y);
        }
    }
    // Pattern: each spectrum over its own 1X1 amplitude (over its largest
    // value in the plot when a log has no 1X1 line).
    let largest = |v: &[f64]| {
        v.iter()
            .copied()
            .filter(|x| x.is_finite())
            .fold(0.0f64, f64::max)
    };
    let (ka, kb, what) = match (p.one_x_a, p.one_x_b) {
        (Some(ka), Some(kb)) => (ka, kb, "amplitude / own 1X1 (pattern)"),
        _ => (
            largest(&va),
            largest(&vb),
            "amplitude / own largest line (pattern; no 1X1 line in a log)",
        ),
    };
    if ka > 0.0 && kb > 0.0 {
        let na: Vec<f64> = va.iter().map(|v| v / ka).collect();
        let nb: Vec<f64> = vb.iter().map(|v| v / kb).collect();
        let modes: &[bool] = if p.absolute { &[true] } else { &[false, true] };
        for log_y in modes {
            overlay_svg(s, &ov, &na, &nb, (ka, kb), p, what, *log_y);
        }
    }

    // Peak table.
    s.push_str(
        "<table><tr><th>label</th><th>order A</th><th>order B</th><th>f A (Hz)</th><th>f B (Hz)</th><th>amp A</th>\
         <th>amp B</th><th>B/A</th><th>dB</th><th>A/1X</th><th>B/1X</th><th>status</th>\
         <th>score (absolute)</th><th>score (pattern)</th></tr>",
    );
    for r in &p.lines {
        let _ = write!(
            s,
            "<tr><td>{}</td><td class=\"n\">{:.3}</td><td class=\"n\">{:.3}</td><td class=\"n\">{:.3}</td><td class=\"n\">{:.3}</td>\
             <td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{:.1}</td>\
             <td class=\"n\">{}</td><td class=\"n\">{}</td>\
             <td class=\"{}\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td></tr>",
            escape(r.label.as_deref().unwrap_or("-")),
            r.order,
            r.order_b,
            r.frequency_a_hz,
            r.frequency_b_hz,
            num(r.amplitude_a),
            num(r.amplitude_b),
            num(r.ratio),
            r.ratio_db,
            r.relative_a.map(num).unwrap_or_else(|| "-".into()),
            r.relative_b.map(num).unwrap_or_else(|| "-".into()),
            if r.status == "matched" {
                "pass"
            } else {
                "fail"
            },
            escape(&r.status),
            score_text(r.score),
            score_text(r.pattern_score)
        );
    }
    s.push_str("</table>");
    orders_svg(s, p);
    s.push_str("<h3>Waveform features</h3>");
    feature_table(s, &p.waveform);
    Ok(())
}

/// The x axis of an overlay: points, extent, the divisors that put each
/// log's frequencies on it (1 for Hz, X1 for orders), label.
struct Overlay<'a> {
    axis: &'a [f64],
    xmax: f64,
    xdiv: (f64, f64),
    xlabel: &'a str,
}

fn an_axis_is_order(an: &Analyses) -> bool {
    let x = |r: &crate::report::Report| r.speeds.shafts.first().map(|s| s.hz).unwrap_or(f64::NAN);
    let ratio = x(&an.b) / x(&an.a);
    ratio.is_finite() && ratio > 0.0 && (ratio - 1.0).abs() > super::ORDER_AXIS_ABOVE
}

/// Overlaid spectra of A and B; `ydiv` divides each log's peak amplitudes
/// (its 1X1 for the pattern plot, else 1).
#[allow(clippy::too_many_arguments)]
fn overlay_svg(
    s: &mut String,
    ov: &Overlay,
    va: &[f64],
    vb: &[f64],
    ydiv: (f64, f64),
    p: &PairComparison,
    ylabel: &str,
    log_y: bool,
) {
    let (axis, fmax) = (ov.axis, ov.xmax);
    let f = spectrum_frame(va.iter().chain(vb).copied(), fmax, log_y, 1.2);
    svg_open(
        s,
        W,
        H,
        &format!(
            "spectra A and B ({}{})",
            if log_y { "log" } else { "linear" },
            if ydiv == (1.0, 1.0) {
                ""
            } else {
                ", normalized: pattern"
            }
        ),
    );
    axes(s, &f, ov.xlabel, ylabel);
    let pa = decimate(&f, axis.iter().copied().zip(va.iter().copied()));
    polyline(s, &f, &pa, "ta");
    let pb = decimate(&f, axis.iter().copied().zip(vb.iter().copied()));
    polyline(s, &f, &pb, "tb");
    // Peaks of both: A's labels above, B's below their markers; strongest
    // first, dropped where they would overlap one already placed.
    let mut marks: Vec<(f64, f64, Option<&str>, bool)> = Vec::new();
    for r in &p.lines {
        let (xa, xb) = (r.frequency_a_hz / ov.xdiv.0, r.frequency_b_hz / ov.xdiv.1);
        let (ya, yb) = (r.amplitude_a / ydiv.0, r.amplitude_b / ydiv.1);
        let a_side = r.status == "matched" || r.status == "only_a" || r.status == "shaft_not_in_b";
        let b_side = r.status == "matched" || r.status == "only_b" || r.status == "shaft_not_in_a";
        if a_side && xa <= fmax && xa.is_finite() && ya.is_finite() {
            marks.push((xa, ya, r.label.as_deref(), true));
        }
        if b_side && xb <= fmax && xb.is_finite() && yb.is_finite() {
            marks.push((xb, yb, r.label.as_deref(), false));
        }
    }
    marks.sort_by(|x, y| y.1.total_cmp(&x.1));
    let mut placed: Vec<(f64, f64, f64)> = Vec::new();
    for (fr, a, label, is_a) in marks {
        let (x, y) = (f.px(fr), f.py(a));
        let _ = write!(
            s,
            "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"3\" class=\"{}\"/>",
            if is_a { "pa" } else { "pb" }
        );
        let Some(l) = label else { continue };
        let text = format!("{l} {}", if is_a { "A" } else { "B" });
        let half = 3.9 * text.chars().count() as f64 + 3.0;
        let mut ty = if is_a {
            (y - 6.0).max(MT + 10.0)
        } else {
            (y + 14.0).min(MT + f.h - 2.0)
        };
        let clash = |ty: f64, placed: &[(f64, f64, f64)]| {
            placed
                .iter()
                .any(|(px, pw, py)| (px - x).abs() < pw + half && (py - ty).abs() < 12.0)
        };
        let mut tries = 0;
        while clash(ty, &placed) && tries < 4 {
            ty += if is_a { -12.0 } else { 12.0 };
            tries += 1;
        }
        if ty < MT - 2.0 || ty > MT + f.h || clash(ty, &placed) {
            continue;
        }
        placed.push((x, half, ty));
        // Inside the frame: a label near an edge is shifted, not clipped.
        let tx = x.clamp(ML + half, (ML + f.w - half).max(ML + half));
        let _ = write!(
            s,
            "<text x=\"{tx:.1}\" y=\"{ty:.1}\" class=\"{}\" text-anchor=\"middle\">{}</text>",
            if is_a { "la" } else { "lb" },
            escape(&text)
        );
    }
    let _ = write!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" class=\"la\" text-anchor=\"end\">A {}</text>\
         <text x=\"{:.1}\" y=\"{:.1}\" class=\"lb\" text-anchor=\"end\">B {}</text></svg>",
        ML + f.w - 6.0,
        MT + 14.0,
        escape(&p.channel_a),
        ML + f.w - 6.0,
        MT + 28.0,
        escape(&p.channel_b)
    );
}

/// Order amplitudes of A and B side by side (log amplitude axis).
fn orders_svg(s: &mut String, p: &PairComparison) {
    if p.orders.is_empty() {
        return;
    }
    // Absolute amplitudes, or (without a unit conversion) the harmonic
    // ratios nX/1X of each log.
    let value = |o: &super::lines::OrderRow| {
        if p.absolute {
            (o.amplitude_a, o.amplitude_b)
        } else {
            (
                o.relative_a.unwrap_or(f64::NAN),
                o.relative_b.unwrap_or(f64::NAN),
            )
        }
    };
    let vals: Vec<f64> = p
        .orders
        .iter()
        .flat_map(|o| {
            let (a, b) = value(o);
            [a, b]
        })
        .filter(|v| *v > 0.0 && v.is_finite())
        .collect();
    let hi = vals.iter().copied().fold(0.0f64, f64::max);
    let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
    if !(hi > 0.0) {
        return;
    }
    let (y0, y1) = (lo.log10().floor(), hi.log10() + 0.3);
    let nx = p.orders.len() as f64;
    let f = Frame {
        x0: 0.0,
        x1: nx,
        y0,
        y1,
        w: W - ML - MR,
        h: H - MT - MB,
        log_y: true,
    };
    svg_open(s, W, H, "order amplitudes A and B");
    // Frame and log amplitude ticks; the order labels take the x ticks' place.
    let _ = write!(
        s,
        "<rect x=\"{ML:.1}\" y=\"{MT:.1}\" width=\"{:.1}\" height=\"{:.1}\" class=\"frame\"/>",
        f.w, f.h
    );
    let (lo_k, hi_k) = (y0.ceil() as i32, y1.floor() as i32);
    for k in lo_k..=hi_k {
        let y = f.py(10f64.powi(k));
        let _ = write!(
            s,
            "<line x1=\"{ML:.1}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" class=\"grid\"/>\
             <text x=\"{:.1}\" y=\"{:.1}\" class=\"tl\" text-anchor=\"end\">1e{k}</text>",
            ML + f.w,
            ML - 8.0,
            y + 4.0
        );
    }
    let _ = write!(
        s,
        "<text x=\"14\" y=\"{:.1}\" class=\"al\" text-anchor=\"middle\" \
         transform=\"rotate(-90 14 {:.1})\">{}</text>",
        MT + 0.5 * f.h,
        MT + 0.5 * f.h,
        escape(&if p.absolute {
            format!("amplitude ({})", p.unit)
        } else {
            "order / own 1X1 (pattern)".to_string()
        })
    );
    let slot = f.w / nx;
    let base = f.py(10f64.powf(y0));
    for (k, o) in p.orders.iter().enumerate() {
        let x = ML + k as f64 * slot;
        let (va, vb) = value(o);
        for (j, (v, cls)) in [(va, "ba"), (vb, "bb")].into_iter().enumerate() {
            if !(v > 0.0 && v.is_finite()) {
                continue;
            }
            let y = f.py(v);
            let _ = write!(
                s,
                "<rect x=\"{:.1}\" y=\"{y:.1}\" width=\"{:.1}\" height=\"{:.1}\" class=\"{cls}\"/>",
                x + slot * (0.15 + 0.35 * j as f64),
                slot * 0.33,
                (base - y).max(0.0)
            );
        }
        let _ = write!(
            s,
            "<text x=\"{:.1}\" y=\"{:.1}\" class=\"tl\" text-anchor=\"middle\">{}</text>",
            x + 0.5 * slot,
            MT + f.h + 16.0,
            escape(&o.label)
        );
    }
    let _ = write!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" class=\"la\" text-anchor=\"end\">A (left bars)</text>\
         <text x=\"{:.1}\" y=\"{:.1}\" class=\"lb\" text-anchor=\"end\">B (right bars)</text></svg>",
        ML + f.w - 6.0,
        MT + 14.0,
        ML + f.w - 6.0,
        MT + 28.0
    );
}

/// The raw orbits of A and B (first revolutions of each log's slower
/// shaft), each centred on its mean, on one equal-scale plot.
#[allow(clippy::too_many_arguments)]
fn orbit_overlay(
    s: &mut String,
    ra: &Recording,
    oa: &OrbitReport,
    slow_a: f64,
    rb: &Recording,
    ob: &OrbitReport,
    slow_b: f64,
    scale_b: f64,
) -> Result<(), String> {
    let points = |rec: &Recording, o: &OrbitReport, slow: f64, k: f64| {
        let x = rec.waveform(&o.x_channel).map_err(|e| e.to_string())?;
        let y = rec.waveform(&o.y_channel).map_err(|e| e.to_string())?;
        let n = x.values.len().min(y.values.len());
        let pp = ProbePair {
            angle_1_deg: o.angles_deg[0],
            angle_2_deg: o.angles_deg[1],
        };
        let (xs, ys) = pp
            .to_xy(&x.values[..n], &y.values[..n])
            .map_err(|e| e.to_string())?;
        let fs = 1.0 / x.dt;
        let m = if slow.is_finite() && slow > 0.0 {
            ((REVOLUTIONS * fs / slow).ceil() as usize).clamp(2, n.max(2))
        } else {
            n
        }
        .min(n);
        let step = m.div_ceil(2000).max(1);
        Ok::<_, String>(
            (0..m)
                .step_by(step)
                .map(|i| (k * (xs[i] - o.mean_x), k * (ys[i] - o.mean_y)))
                .collect::<Vec<_>>(),
        )
    };
    let pa = points(ra, oa, slow_a, 1.0)?;
    let pb = points(rb, ob, slow_b, scale_b)?;
    let r = pa
        .iter()
        .chain(&pb)
        .map(|(a, b)| a.abs().max(b.abs()))
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    let r = if r > 0.0 { 1.08 * r } else { 1.0 };
    let side = 460.0;
    let f = Frame {
        x0: -r,
        x1: r,
        y0: -r,
        y1: r,
        w: side - ML - MR,
        h: side - ML - MR,
        log_y: false,
    };
    let unit = rb_unit(ra, &oa.x_channel);
    svg_open(s, side, side - ML - MR + MT + MB, "orbits A and B");
    axes(s, &f, &format!("x ({unit})"), &format!("y ({unit})"));
    polyline(s, &f, &pa, "ta");
    polyline(s, &f, &pb, "tb");
    let _ = write!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" class=\"la\">A, {REVOLUTIONS} rev.</text>\
         <text x=\"{:.1}\" y=\"{:.1}\" class=\"lb\">B, {REVOLUTIONS} rev.</text></svg>",
        ML + 6.0,
        MT + 14.0,
        ML + 6.0,
        MT + 28.0
    );
    Ok(())
}

fn rb_unit(rec: &Recording, name: &str) -> String {
    rec.waveforms
        .iter()
        .find(|w| w.name == name)
        .map(|w| w.unit.clone())
        .unwrap_or_default()
}
