//! `rotordaq campbell --html`: the Campbell diagram as a self-contained
//! page: the tracked branches (forward and backward whirl in two colours),
//! each shaft's 1X line and the critical speeds where a 1X line crosses a
//! forward branch.

use super::html::{CSS, Frame, MB, ML, MR, MT, axes, escape, polyline, svg_open};
use crate::solver::modal::{CampbellSweep, Whirl};
use std::fmt::Write;

/// The page for `sweep` of the rig named `title`.
pub fn campbell_html(sweep: &CampbellSweep, title: &str) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>Campbell diagram: {}</title><style>{CSS}</style></head><body>\
         <h1>Campbell diagram: {}</h1><p>Damped natural frequencies of the modes linearized \
         about static equilibrium, {} swept, every other shaft at its ratio to it ({}); \
         orange: forward whirl, blue: backward; dashed: each shaft's 1X line; red dots: \
         critical speeds (a 1X line crossing a forward branch).</p>",
        escape(title),
        escape(title),
        escape(&sweep.swept_shaft),
        escape(
            &sweep
                .ratios
                .iter()
                .map(|(k, r)| format!("{k} x{r:.4}"))
                .collect::<Vec<_>>()
                .join(", ")
        )
    );
    let pts = &sweep.points;
    let (x0, x1) = (
        pts.first().map_or(0.0, |p| p.speed_rpm),
        pts.last().map_or(1.0, |p| p.speed_rpm),
    );
    let fmax = pts
        .iter()
        .flat_map(|p| p.modes.iter().map(|m| m.frequency_hz))
        .fold(0.0f64, f64::max);
    let (w, h) = (760.0, 460.0);
    svg_open(
        &mut s,
        w + ML + MR,
        h + MT + MB,
        &format!("Campbell diagram of {title}"),
    );
    let f = Frame {
        x0,
        x1: if x1 > x0 { x1 } else { x0 + 1.0 },
        y0: 0.0,
        y1: if fmax > 0.0 { 1.05 * fmax } else { 1.0 },
        w,
        h,
        log_y: false,
    };
    axes(
        &mut s,
        &f,
        &format!("{} speed, rpm", sweep.swept_shaft),
        "natural frequency, Hz",
    );
    let branches = pts.first().map_or(0, |p| p.modes.len());
    for j in 0..branches {
        for seg in pts.windows(2) {
            let (a, b) = (&seg[0].modes[j], &seg[1].modes[j]);
            let class = if a.whirl == Whirl::Forward {
                "trace2"
            } else {
                "trace"
            };
            polyline(
                &mut s,
                &f,
                &[
                    (seg[0].speed_rpm, a.frequency_hz),
                    (seg[1].speed_rpm, b.frequency_hz),
                ],
                class,
            );
        }
    }
    for (k, r) in &sweep.ratios {
        // 1X of shaft k: f = r rpm / 60, clipped to the frame
        let xe = f.x1.min(f.y1 * 60.0 / r.max(1e-12));
        let _ = write!(
            s,
            "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"#555\" \
             stroke-dasharray=\"6 4\"/><text x=\"{:.1}\" y=\"{:.1}\" class=\"legend\">1X {}</text>",
            f.px(f.x0),
            f.py(r * f.x0 / 60.0),
            f.px(xe),
            f.py(r * xe / 60.0),
            f.px(xe) - 40.0,
            f.py(r * xe / 60.0) + 14.0,
            escape(k)
        );
    }
    let mut rows = String::new();
    for (k, cs) in sweep.criticals_1x() {
        for c in cs {
            let (x, y) = (f.px(c.swept_rpm), f.py(c.frequency_hz));
            // labels near the right edge end at the dot, inside the frame
            let (lx, anchor) = if x > ML + w - 80.0 {
                (x - 6.0, "end")
            } else {
                (x + 6.0, "start")
            };
            let _ = write!(
                s,
                "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"4\" class=\"peak\"/>\
                 <text x=\"{lx:.1}\" y=\"{:.1}\" class=\"pl\" text-anchor=\"{anchor}\">\
                 1X {} {:.0} rpm</text>",
                y - 6.0,
                escape(&k),
                c.exciting_rpm
            );
            let _ = write!(
                rows,
                "<tr><td>1X {}</td><td class=\"n\">{:.1}</td><td class=\"n\">{:.1}</td>\
                 <td class=\"n\">{}</td><td class=\"n\">{:.3}</td></tr>",
                escape(&k),
                c.exciting_rpm,
                c.swept_rpm,
                c.branch + 1,
                c.frequency_hz
            );
        }
    }
    s.push_str("</svg>");
    let _ = write!(
        s,
        "<h2>Critical speeds</h2><table><tr><th>excitation</th><th>its shaft (rpm)</th>\
         <th>{} (rpm)</th><th>branch</th><th>frequency (Hz)</th></tr>{rows}</table>\
         </body></html>",
        escape(&sweep.swept_shaft)
    );
    s
}
