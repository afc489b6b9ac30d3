//! The HTML section of the filtered vectors: the vector table (amplitude,
//! phase lag, scatter per channel and order) and, for run-ups and
//! coast-downs, a Bode plot (amplitude and phase lag against rpm) and a
//! polar plot of each channel's 1X against each shaft, with the critical
//! speeds marked.

use super::Report;
use super::html::{Frame, MB, ML, MR, MT, axes, escape, num, polyline, svg_open};
use super::units::{Display, DisplayUnits};
use super::vectors::{VectorReport, is_transient};
use std::fmt::Write;

/// The vector table and the transient plots, when there are vectors.
pub fn vector_section(s: &mut String, report: &Report, units: &DisplayUnits) {
    if report.vectors.is_empty() {
        return;
    }
    s.push_str(
        "<h2>Filtered vectors</h2><p>Amplitude (display units) and phase lag of each \
         order against its shaft's keyphasor: degrees of the order's cycle from the \
         keyphasor event to the next positive peak (Bently Nevada / API 670 practice), \
         block by block of revolutions and averaged as complex numbers; the channel's \
         stated filter delay is removed (docs/analysis.md).</p><table><tr><th>channel</th>\
         <th>order</th><th>amplitude</th><th>phase lag (deg)</th><th>scatter</th>\
         <th>rpm</th><th>blocks</th><th>delay removed</th></tr>",
    );
    for v in &report.vectors {
        let rpm = if is_transient(v) {
            format!("{:.0}-{:.0}", v.rpm_range[0], v.rpm_range[1])
        } else {
            format!("{:.0}", 0.5 * (v.rpm_range[0] + v.rpm_range[1]))
        };
        let d = units.for_unit(&v.unit);
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td class=\"n nw\">{} {}</td>\
             <td class=\"n\">{:.1}</td><td class=\"n\">{:.1} %</td><td class=\"n\">{}</td>\
             <td class=\"n\">{}</td><td class=\"n\">{:.1} us ({})</td></tr>",
            escape(&v.channel),
            escape(&v.order),
            num(d.line(v.amplitude)),
            escape(&d.line_unit()),
            v.phase_deg,
            100.0 * v.scatter,
            rpm,
            v.blocks.len(),
            1e6 * v.delay_s,
            escape(&v.delay_source)
        );
    }
    s.push_str("</table>");
    let compensated: Vec<String> = report
        .vectors
        .iter()
        .filter_map(|v| {
            v.slow_roll.as_ref().map(|r| {
                format!(
                    "{} {} {} {} at {:.1} deg ({} blocks, {:.0}-{:.0} rpm)",
                    v.channel,
                    v.order,
                    num(units.for_unit(&v.unit).line(r.amplitude)),
                    units.for_unit(&v.unit).line_unit(),
                    r.phase_deg,
                    r.blocks,
                    r.rpm_range[0],
                    r.rpm_range[1]
                )
            })
        })
        .collect();
    if !compensated.is_empty() {
        let _ = write!(
            s,
            "<p>Slow-roll vectors subtracted (<code>--slow-roll</code>): {}.</p>",
            escape(&compensated.join("; "))
        );
    }
    let transient: Vec<&VectorReport> = report
        .vectors
        .iter()
        .filter(|v| v.n == 1 && is_transient(v))
        .collect();
    if transient.is_empty() {
        return;
    }
    s.push_str(
        "<h2>Bode and polar plots</h2><p>1X of each channel against each shaft's \
         keyphasor over the speed range; dashed lines: critical speeds picked from the \
         Bode plot (amplitude peak with its half-power band, phase change and amplification \
         factor). A run-up shows the peak above the steady-state critical speed, the \
         more the faster it is.</p>",
    );
    let mut crit = String::from(
        "<table><tr><th>channel</th><th>order</th><th>critical speed (rpm)</th>\
         <th>peak</th><th>half-power band (rpm)</th><th>amplification factor</th>\
         <th>phase change (deg)</th></tr>",
    );
    let mut any = false;
    for v in &transient {
        for c in &v.criticals {
            any = true;
            let _ = write!(
                crit,
                "<tr><td>{}</td><td>{}</td><td class=\"n\">{:.0}</td><td class=\"n nw\">{} {}</td>\
                 <td class=\"n\">{:.0}-{:.0}</td><td class=\"n\">{:.1}</td><td class=\"n\">{:.0}</td></tr>",
                escape(&v.channel),
                escape(&v.order),
                c.rpm,
                num(units.for_unit(&v.unit).line(c.amplitude)),
                escape(&units.for_unit(&v.unit).line_unit()),
                c.half_power_rpm[0],
                c.half_power_rpm[1],
                c.amplification_factor,
                c.phase_change_deg
            );
        }
    }
    crit.push_str("</table>");
    if any {
        s.push_str(&crit);
    }
    if let Some(m) = &report.model_criticals {
        let _ = write!(
            s,
            "<p>Critical speeds of the log's own rig (Campbell diagram: modes linearized about \
             static equilibrium, {} swept {:.0}-{:.0} rpm, each shaft's 1X against the forward \
             branches): {}.</p>",
            escape(&m.swept_shaft),
            m.swept_rpm[0],
            m.swept_rpm[1],
            if m.predicted.is_empty() {
                "none in range".to_string()
            } else {
                m.predicted
                    .iter()
                    .map(|p| {
                        format!(
                            "1X {} {:.0} rpm (mode {}, {:.2} Hz)",
                            escape(&p.shaft),
                            p.rpm,
                            p.mode,
                            p.frequency_hz
                        )
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        );
        if !m.comparisons.is_empty() {
            s.push_str(
                "<table><tr><th>channel</th><th>order</th><th>Bode (rpm)</th>\
                 <th>model (rpm)</th><th>deviation</th></tr>",
            );
            for c in &m.comparisons {
                let _ = write!(
                    s,
                    "<tr><td>{}</td><td>{}</td><td class=\"n\">{:.0}</td><td class=\"n\">{:.0}</td>\
                     <td class=\"n\">{:+.2} %</td></tr>",
                    escape(&c.channel),
                    escape(&c.order),
                    c.bode_rpm,
                    c.model_rpm,
                    c.deviation_pct
                );
            }
            s.push_str("</table>");
        }
    }
    for v in transient {
        let _ = write!(
            s,
            "<h3>{} {} ({})</h3><div class=\"pair\">",
            escape(&v.channel),
            escape(&v.order),
            escape(&v.shaft)
        );
        let d = units.for_unit(&v.unit);
        bode_svg(s, v, &d);
        polar_svg(s, v, &d);
        s.push_str("</div>");
        apht_table(s, v, &d);
    }
}

/// Amplitude, phase and speed against time (APHT), about 30 rows spread
/// over the series, folded.
fn apht_table(s: &mut String, v: &VectorReport, d: &Display) {
    let step = v.blocks.len().div_ceil(30).max(1);
    let _ = write!(
        s,
        "<details><summary>APHT table of {} {} (every {} of {} blocks)</summary><table>\
         <tr><th>time (s)</th><th>rpm</th><th>amplitude ({})</th><th>phase lag (deg)</th></tr>",
        escape(&v.channel),
        escape(&v.order),
        step,
        v.blocks.len(),
        escape(&d.line_unit())
    );
    for p in v.blocks.iter().step_by(step) {
        let _ = write!(
            s,
            "<tr><td class=\"n\">{:.3}</td><td class=\"n\">{:.0}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{:.1}</td></tr>",
            p.time,
            p.rpm,
            num(d.line(p.amplitude)),
            p.phase_deg
        );
    }
    s.push_str("</table></details>");
}

/// Amplitude over phase lag against rpm, sharing the rpm axis.
fn bode_svg(s: &mut String, v: &VectorReport, d: &Display) {
    let (w, h) = (460.0, 150.0);
    let mut pts = v.blocks.clone();
    pts.sort_by(|a, b| a.rpm.total_cmp(&b.rpm));
    let (x0, x1) = (v.rpm_range[0], v.rpm_range[1]);
    let amax = pts
        .iter()
        .map(|p| d.line(p.amplitude))
        .fold(0.0f64, f64::max);
    let height = 2.0 * (h + MT + MB);
    svg_open(
        s,
        w + ML + MR,
        height,
        &format!("Bode plot of {} {}", v.channel, v.order),
    );
    let fa = Frame {
        x0,
        x1,
        y0: 0.0,
        y1: if amax > 0.0 { 1.05 * amax } else { 1.0 },
        w,
        h,
        log_y: false,
    };
    axes(s, &fa, "", &format!("1X amplitude, {}", d.line_unit()));
    let a: Vec<(f64, f64)> = pts.iter().map(|p| (p.rpm, d.line(p.amplitude))).collect();
    polyline(s, &fa, &a, "trace");
    // the phase frame below: shift by one plot height
    let _ = write!(s, "<g transform=\"translate(0 {:.1})\">", h + MT + MB);
    let fp = Frame {
        x0,
        x1,
        y0: 0.0,
        y1: 360.0,
        w,
        h,
        log_y: false,
    };
    axes(s, &fp, &format!("{} speed, rpm", v.shaft), "phase lag, deg");
    for p in &pts {
        let _ = write!(
            s,
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"1.6\" fill=\"#1f5fbf\"/>",
            fp.px(p.rpm),
            fp.py(p.phase_deg)
        );
    }
    s.push_str("</g>");
    for c in &v.criticals {
        let x = fa.px(c.rpm);
        let _ = write!(
            s,
            "<line x1=\"{x:.1}\" y1=\"{MT:.1}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"#b42318\" \
             stroke-dasharray=\"4 3\"/><text x=\"{:.1}\" y=\"{:.1}\" class=\"pl\">{:.0} rpm</text>",
            height - MB,
            x + 4.0,
            MT + 12.0,
            c.rpm
        );
    }
    s.push_str("</svg>");
}

/// The 1X vector in the plane: radius the amplitude, angle the phase lag
/// (0 at the right, lag growing clockwise, as on a Bently polar plot with
/// the probe at the right), a few points labelled with their rpm.
fn polar_svg(s: &mut String, v: &VectorReport, d: &Display) {
    let size = 300.0;
    let r = 0.5 * size - 30.0;
    let (cx, cy) = (0.5 * size, 0.5 * size);
    svg_open(
        s,
        size,
        size,
        &format!("Polar plot of {} {}", v.channel, v.order),
    );
    let amax = v
        .blocks
        .iter()
        .map(|p| d.line(p.amplitude))
        .fold(0.0f64, f64::max);
    let scale = if amax > 0.0 { r / amax } else { 1.0 };
    for k in 1..=4 {
        let _ = write!(
            s,
            "<circle cx=\"{cx:.1}\" cy=\"{cy:.1}\" r=\"{:.1}\" class=\"grid\" fill=\"none\"/>",
            r * k as f64 / 4.0
        );
    }
    for (deg, anchor, dx, dy) in [
        (0.0, "start", 4.0, 4.0),
        (90.0, "middle", 0.0, 14.0),
        (180.0, "end", -4.0, 4.0),
        (270.0, "middle", 0.0, -6.0),
    ] {
        let a = f64::to_radians(deg);
        let (x, y) = (cx + r * a.cos(), cy + r * a.sin());
        let _ = write!(
            s,
            "<line x1=\"{cx:.1}\" y1=\"{cy:.1}\" x2=\"{x:.1}\" y2=\"{y:.1}\" class=\"grid\"/>\
             <text x=\"{:.1}\" y=\"{:.1}\" class=\"tl\" text-anchor=\"{anchor}\">{deg:.0}</text>",
            x + dx,
            y + dy
        );
    }
    let _ = write!(
        s,
        "<text x=\"6\" y=\"14\" class=\"tl\">outer ring {} {}</text>",
        num(amax),
        escape(&d.line_unit())
    );
    let pt = |p: &crate::analysis::vectors::VectorPoint| {
        let a = p.phase_deg.to_radians();
        (
            cx + scale * d.line(p.amplitude) * a.cos(),
            cy + scale * d.line(p.amplitude) * a.sin(),
        )
    };
    let _ = write!(s, "<polyline class=\"trace\" points=\"");
    for p in &v.blocks {
        let (x, y) = pt(p);
        let _ = write!(s, "{x:.1},{y:.1} ");
    }
    s.push_str("\"/>");
    // about 6 labelled points; none within 28 px of a labelled one
    let step = (v.blocks.len() / 6).max(1);
    let mut placed: Vec<(f64, f64)> = Vec::new();
    for p in v.blocks.iter().step_by(step) {
        let (x, y) = pt(p);
        if placed.iter().any(|&(a, b)| (a - x).hypot(b - y) < 28.0) {
            continue;
        }
        placed.push((x, y));
        let _ = write!(
            s,
            "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"2.5\" class=\"peak\"/>\
             <text x=\"{:.1}\" y=\"{:.1}\" class=\"tl\">{:.0}</text>",
            x + 4.0,
            y - 4.0,
            p.rpm
        );
    }
    s.push_str("</svg>");
}
