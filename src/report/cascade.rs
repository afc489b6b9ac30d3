//! Cascade plots of the HTML report for run-ups and coast-downs: each
//! short-time spectrum drawn as a trace standing on its shaft speed (rpm up
//! the page, hidden lines removed, ADRE's "cascade"), with both shafts'
//! 1X and 2X order lines; and the full-spectrum cascade of each X-Y probe
//! pair (reverse whirl left of zero, forward right), which tells forward
//! from reverse precession through a critical speed.
//!
//! Drawn when the report found the speed varying (its waterfall) and the
//! reference shaft's keyphasor speeds sweep 10 % or more
//! ([`is_speed_sweep`]). The rpm of a spectrum is the reference shaft's
//! keyphasor speed at the slice's centre, interpolated between events.

use super::html::{Frame, MB, ML, MR, MT, W, axes, decimate, escape, num, svg_open};
use super::units::DisplayUnits;
use super::waterfall::speed_history;
use super::{Report, build};
use crate::analysis::vectors::is_speed_sweep;
use crate::analysis::waterfall::{WaterfallOptions, WaterfallStream};
use crate::analysis::{Window, full_spectrum};
use crate::recording::Recording;
use std::fmt::Write;

/// Most spectra (rows) of a cascade.
pub const MAX_ROWS: usize = 40;
/// Most channels given an rpm cascade, and probe pairs a full one.
pub const MAX_PLOTS: usize = 4;
/// The tallest trace spans this many row spacings.
const TALLEST_ROWS: f64 = 3.0;

/// Linear interpolation of a `(time, value)` history ordered by time at
/// `t`; `None` outside it.
pub(crate) fn interpolate(hist: &[(f64, f64)], t: f64) -> Option<f64> {
    let (first, last) = (hist.first()?, hist.last()?);
    if !(t >= first.0 && t <= last.0) {
        return None;
    }
    let i = hist.partition_point(|p| p.0 <= t);
    if i == 0 {
        return Some(first.1);
    }
    if i >= hist.len() {
        return Some(last.1);
    }
    let (a, b) = (hist[i - 1], hist[i]);
    let u = if b.0 > a.0 {
        (t - a.0) / (b.0 - a.0)
    } else {
        0.0
    };
    Some(a.1 + u * (b.1 - a.1))
}

/// One row of a cascade: its speed and spectrum `(f, amplitude)`.
struct Row {
    rpm: f64,
    line: Vec<(f64, f64)>,
}

/// Speed histories (time s, Hz) of the report's shafts, by label.
/// A shaft's speed history: (name, label, [(time s, Hz)]).
type History = (String, String, Vec<(f64, f64)>);

fn histories(report: &Report, rec: &Recording) -> Vec<History> {
    report
        .speeds
        .shafts
        .iter()
        .map(|sh| {
            (
                sh.name.clone(),
                sh.label.clone(),
                // The first event's speed may be that of an incomplete turn.
                speed_history(rec, &sh.name)
                    .into_iter()
                    .skip(1)
                    .collect::<Vec<_>>(),
            )
        })
        .filter(|h| h.2.len() >= 3)
        .collect()
}

/// Whether a history sweeps the speed.
fn sweeps(hist: &[(f64, f64)]) -> bool {
    let lo = hist.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let hi = hist.iter().map(|p| p.1).fold(0.0f64, f64::max);
    is_speed_sweep(lo * 60.0, hi * 60.0, hist.len())
}

/// Samples per slice: at least 0.2 s, and long enough that bins of
/// `1 / T` put [`SEPARATION_BINS`] between the two closest 1X lines of
/// different shafts (`min_gap_hz`, 0 for one shaft), but at most an eighth
/// of the record and 2 s.
pub fn slice_len(fs: f64, total: usize, min_gap_hz: f64) -> usize {
    let mut t = 0.2f64;
    if min_gap_hz > 0.0 {
        t = t.max(SEPARATION_BINS / min_gap_hz);
    }
    ((t.min(2.0) * fs).ceil() as usize)
        .min((total / 8).max(8))
        .max(8)
}

/// The smallest gap between the 1X lines of two different shafts over
/// their histories (time s, Hz), Hz; 0 with fewer than two shafts.
pub fn min_line_gap(hist: &[&[(f64, f64)]]) -> f64 {
    let mut gap = f64::INFINITY;
    for (i, a) in hist.iter().enumerate() {
        for b in &hist[i + 1..] {
            for (t, f) in a.iter() {
                if let Some(g) = interpolate(b, *t) {
                    gap = gap.min((g - f).abs());
                }
            }
        }
    }
    if gap.is_finite() { gap } else { 0.0 }
}

/// One spectrum of a cascade, in the channel's unit: 0-pk line amplitudes
/// of an rpm cascade, whirl-circle radii of a full-spectrum cascade (whose
/// reverse whirl has negative frequencies).
#[derive(Debug, Clone, PartialEq)]
pub struct CascadeRow {
    /// Centre of the slice, s.
    pub time: f64,
    /// The reference shaft's speed there, rpm.
    pub rpm: f64,
    pub freqs: Vec<f64>,
    pub amplitude: Vec<f64>,
}

/// The rpm cascade of `channel` up to `fmax` Hz: at most [`MAX_ROWS`]
/// short-time spectra over the whole record (streamed), each at the speed
/// `reference` (time s, Hz) gives at its centre; slices outside the
/// reference's span are left out.
pub fn rpm_cascade(
    rec: &Recording,
    channel: &str,
    reference: &[(f64, f64)],
    fmax: f64,
    min_gap_hz: f64,
) -> Result<Vec<CascadeRow>, String> {
    let info = rec.channel(channel).map_err(|e| e.to_string())?;
    let fs = info.sample_rate();
    let total = info.samples as usize;
    let o = WaterfallOptions {
        slice_len: slice_len(fs, total, min_gap_hz),
        max_slices: MAX_ROWS,
        fmax_hz: fmax.min(0.5 * fs).max(1.0),
    };
    let mut st = WaterfallStream::new(fs, total, o).map_err(|e| e.to_string())?;
    rec.stream_waveforms(&[channel], |_, v| {
        st.push(v);
        true
    })
    .map_err(|e| e.to_string())?;
    let wf = st.finish();
    Ok(wf
        .times
        .iter()
        .zip(wf.spectra)
        .filter_map(|(t, sp)| {
            let t = info.t_start + t;
            interpolate(reference, t).map(|hz| CascadeRow {
                time: t,
                rpm: 60.0 * hz,
                freqs: wf.freqs.clone(),
                amplitude: sp,
            })
        })
        .collect())
}

/// The full-spectrum cascade of a probe pair from the first
/// [`build::TIME_DOMAIN_SAMPLES`] samples, up to `fmax` Hz each way.
pub fn full_cascade(
    rec: &Recording,
    pair: &super::OrbitReport,
    reference: &[(f64, f64)],
    fmax: f64,
    min_gap_hz: f64,
) -> Result<Vec<CascadeRow>, String> {
    let (a, x, y) = super::html::pair_xy(rec, pair)?;
    let m = x.len();
    let fs = 1.0 / a.dt;
    let n = slice_len(fs, m, min_gap_hz);
    let mut rows = Vec::new();
    if m < 2 * n {
        return Ok(rows);
    }
    let hop = n.max(m.div_ceil(MAX_ROWS));
    let fm = fmax.min(0.5 * fs);
    let mut i = 0;
    while i + n <= m && rows.len() < MAX_ROWS {
        let t = a.t0 + (i as f64 + 0.5 * n as f64) * a.dt;
        if let Some(hz) = interpolate(reference, t) {
            let full = full_spectrum(&x[i..i + n], &y[i..i + n], fs, Window::Hann)
                .map_err(|e| e.to_string())?;
            let k = full.freqs.iter().take_while(|f| **f <= fm).count();
            let mut freqs: Vec<f64> = full.freqs[1..k].iter().rev().map(|f| -f).collect();
            let mut amplitude: Vec<f64> = full.reverse[1..k].iter().rev().copied().collect();
            freqs.extend_from_slice(&full.freqs[..k]);
            amplitude.extend_from_slice(&full.forward[..k]);
            rows.push(CascadeRow {
                time: t,
                rpm: 60.0 * hz,
                freqs,
                amplitude,
            });
        }
        i += hop;
    }
    Ok(rows)
}

/// Where an order line peaks in a cascade.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrderPeak {
    /// Reference speed of the peak, rpm (parabola through the three rows
    /// around the largest).
    pub rpm: f64,
    /// The same speed in the order's own shaft's rpm (the two shafts'
    /// ratio at the largest row).
    pub shaft_rpm: f64,
    /// The line's amplitude there (largest row), channel unit.
    pub amplitude: f64,
}

/// The amplitude of a Hann-windowed line at `f` in a row: the root of the
/// sum of squares of the bins within 2 bins of it over Hann's equivalent
/// noise bandwidth (1.5 bins), which does not scallop as the line moves
/// between bins. `None` off the row's range.
fn line_amplitude(row: &CascadeRow, f: f64) -> Option<f64> {
    if row.freqs.len() < 5 {
        return None;
    }
    let df = (row.freqs[1] - row.freqs[0]).abs();
    let sq: f64 = row
        .freqs
        .iter()
        .zip(&row.amplitude)
        .filter(|(x, _)| (**x - f).abs() <= 2.0 * df)
        .map(|(_, a)| a * a)
        .sum();
    let inside = f >= row.freqs[0] && f <= row.freqs[row.freqs.len() - 1];
    (inside && sq > 0.0).then(|| (sq / 1.5).sqrt())
}

/// Bins a line must keep from the other shafts' 1X lines to be measured
/// in a cascade row (Hann's main lobe is 2 bins wide each side; at 4 bins
/// a line leaks below -60 dB into the other's 2-bin sum).
pub const SEPARATION_BINS: f64 = 4.0;

/// The peak of the order line `order` times the speed in `shaft` (time s,
/// Hz) over the rows, skipping rows where another shaft's 1X (`others`)
/// is within [`SEPARATION_BINS`] of it: `None` when fewer than 3 rows
/// remain or the largest is the first or last (no peak inside the sweep).
pub fn order_peak(
    rows: &[CascadeRow],
    shaft: &[(f64, f64)],
    order: f64,
    others: &[&[(f64, f64)]],
) -> Option<OrderPeak> {
    let pts: Vec<(f64, f64, f64)> = rows
        .iter()
        .filter_map(|r| {
            let hz = interpolate(shaft, r.time)?;
            let f = order * hz;
            let df = (r.freqs.get(1)? - r.freqs.first()?).abs();
            let clear = others.iter().all(|o| {
                interpolate(o, r.time).is_none_or(|g| (g - f).abs() >= SEPARATION_BINS * df)
            });
            clear.then_some(())?;
            line_amplitude(r, f).map(|a| (r.rpm, a, 60.0 * hz / r.rpm))
        })
        .collect();
    let (k, &(r1, a1, ratio)) = pts
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.1.total_cmp(&b.1.1))?;
    if k == 0 || k + 1 >= pts.len() {
        return None;
    }
    let ((r0, a0, _), (r2, a2, _)) = (pts[k - 1], pts[k + 1]);
    // Vertex of the parabola through the three points.
    let num = (r1 - r0).powi(2) * (a1 - a2) - (r1 - r2).powi(2) * (a1 - a0);
    let den = (r1 - r0) * (a1 - a2) - (r1 - r2) * (a1 - a0);
    let rpm = if den.abs() > 0.0 {
        (r1 - 0.5 * num / den).clamp(r0.min(r2), r0.max(r2))
    } else {
        r1
    };
    Some(OrderPeak {
        rpm,
        shaft_rpm: rpm * ratio,
        amplitude: a1,
    })
}

/// Appends the cascades (rpm cascade per channel, full-spectrum cascade
/// per probe pair) when the report has a waterfall and a shaft sweeps.
pub fn cascade_section(
    s: &mut String,
    report: &Report,
    rec: &Recording,
    fmax: f64,
    units: &DisplayUnits,
) -> Result<(), String> {
    if report.waterfall.is_none() {
        return Ok(());
    }
    let hist = histories(report, rec);
    let Some(reference) = hist.iter().find(|h| sweeps(&h.2)) else {
        return Ok(());
    };
    let gap = min_line_gap(&hist.iter().map(|h| h.2.as_slice()).collect::<Vec<_>>());
    let _ = write!(
        s,
        "<h2>Cascades</h2><p>Short-time Hann amplitude spectra (0.2 s or more each, at most \
         {MAX_ROWS}; long enough to put {SEPARATION_BINS:.0} bins between the shafts' 1X lines \
         where they are closest, {gap:.1} Hz apart, up to 2 s) each drawn standing on the {} shaft's keyphasor speed at its centre; the \
         tallest trace spans {TALLEST_ROWS:.0} row spacings. Dashed: the order lines 1X and 2X \
         of each shaft; below each plot, the speed where each shaft's 1X line peaks. \
         Full-spectrum cascades (probe pairs): reverse whirl left of zero, forward right, from \
         the first {} samples.</p>",
        escape(&reference.0),
        build::TIME_DOMAIN_SAMPLES
    );
    let peaks_note = |s: &mut String, rows: &[CascadeRow], unit: &dyn Fn(f64) -> String| {
        let notes: Vec<String> = hist
            .iter()
            .map(|(name, label, h)| {
                let others: Vec<&[(f64, f64)]> = hist
                    .iter()
                    .filter(|o| o.0 != *name)
                    .map(|o| o.2.as_slice())
                    .collect();
                match order_peak(rows, h, 1.0, &others) {
                    Some(p) if name == &reference.0 => format!(
                        "1{} peaks at {:.0} rpm {} ({})",
                        escape(label),
                        p.rpm,
                        escape(name),
                        unit(p.amplitude)
                    ),
                    Some(p) => format!(
                        "1{} peaks at {:.0} rpm {} ({:.0} rpm {}; {})",
                        escape(label),
                        p.shaft_rpm,
                        escape(name),
                        p.rpm,
                        escape(&reference.0),
                        unit(p.amplitude)
                    ),
                    None => format!(
                        "1{}: no peak inside the sweep where it is {SEPARATION_BINS:.0} bins \
                         clear of the other shaft's 1X (see the Bode plots)",
                        escape(label)
                    ),
                }
            })
            .collect();
        if !notes.is_empty() {
            let _ = write!(s, "<p>{}</p>", notes.join("; "));
        }
    };
    // Rows in display units, drawn over `span` (or the rows' own range).
    let draw = |s: &mut String,
                title: String,
                rows: &[CascadeRow],
                full: bool,
                xlabel: &str,
                unit: &str,
                scale: &dyn Fn(f64) -> f64| {
        let plotted: Vec<Row> = rows
            .iter()
            .map(|r| Row {
                rpm: r.rpm,
                line: r
                    .freqs
                    .iter()
                    .zip(&r.amplitude)
                    .map(|(f, a)| (*f, scale(*a)))
                    .collect(),
            })
            .collect();
        let times: Vec<f64> = rows.iter().map(|r| r.time).collect();
        let f1 = rows
            .first()
            .and_then(|r| r.freqs.last())
            .copied()
            .unwrap_or(fmax);
        let span = if full { (-f1, f1) } else { (0.0, f1) };
        plot(
            s,
            &title,
            span,
            xlabel,
            &reference.0,
            &plotted,
            &times,
            &hist,
            unit,
        );
    };
    for c in report.channels.iter().take(MAX_PLOTS) {
        let rows = rpm_cascade(rec, &c.name, &reference.2, fmax, gap)?;
        let d = units.for_unit(&c.unit);
        draw(
            s,
            format!("{} rpm cascade", c.name),
            &rows,
            false,
            "frequency (Hz)",
            &d.line_unit(),
            &|a| d.line(a),
        );
        peaks_note(s, &rows, &|a| {
            format!("{} {}", num(d.line(a)), d.line_unit())
        });
    }
    for pair in report.orbits.iter().take(MAX_PLOTS) {
        let rows = full_cascade(rec, pair, &reference.2, fmax, gap)?;
        let unit = rec
            .channel(&pair.x_channel)
            .map(|w| w.unit.clone())
            .unwrap_or_default();
        let d = units.for_unit(&unit);
        draw(
            s,
            format!("{} full-spectrum cascade", pair.location),
            &rows,
            true,
            "frequency (Hz): reverse < 0 < forward",
            &format!("{} (circle radius)", d.unit),
            &|a| d.value(a),
        );
    }
    Ok(())
}

/// One cascade plot: rows back (fast) to front (slow), each trace with a
/// white area under it that hides the rows behind, then the order lines.
#[allow(clippy::too_many_arguments)]
fn plot(
    s: &mut String,
    title: &str,
    (f0, f1): (f64, f64),
    xlabel: &str,
    reference: &str,
    rows: &[Row],
    times: &[f64],
    hist: &[History],
    amp_unit: &str,
) {
    if rows.len() < 2 {
        return;
    }
    let lo = rows.iter().map(|r| r.rpm).fold(f64::INFINITY, f64::min);
    let hi = rows.iter().map(|r| r.rpm).fold(0.0f64, f64::max);
    let spacing = ((hi - lo) / (rows.len() - 1) as f64).max(1e-9);
    let tall = TALLEST_ROWS * spacing;
    let amax = rows
        .iter()
        .flat_map(|r| r.line.iter().map(|p| p.1))
        .fold(0.0f64, f64::max);
    let k = if amax > 0.0 { tall / amax } else { 0.0 };
    let f = Frame {
        x0: f0,
        x1: f1,
        y0: lo - 0.5 * spacing,
        y1: hi + tall + 0.5 * spacing,
        w: W - ML - MR,
        h: 420.0 - MT - MB,
        log_y: false,
    };
    let _ = write!(s, "<h3>{}</h3>", escape(title));
    svg_open(s, W, 420.0, title);
    axes(s, &f, xlabel, &format!("{reference} speed (rpm)"));
    let mut order: Vec<&Row> = rows.iter().collect();
    order.sort_by(|a, b| b.rpm.total_cmp(&a.rpm));
    for r in order {
        let pts = decimate(&f, r.line.iter().map(|(x, a)| (*x, r.rpm + k * a)));
        if pts.len() < 2 {
            continue;
        }
        let _ = write!(
            s,
            "<path class=\"casc\" d=\"M{:.1},{:.1}",
            f.px(pts[0].0),
            f.py(r.rpm)
        );
        for (x, y) in &pts {
            let _ = write!(s, "L{:.1},{:.1}", f.px(*x), f.py(*y));
        }
        let _ = write!(
            s,
            "L{:.1},{:.1}Z\"/>",
            f.px(pts[pts.len() - 1].0),
            f.py(r.rpm)
        );
    }
    // Order lines: k times each shaft's speed at the rows' times, against
    // the rows' reference rpm; labels moved down a line where they would
    // overlap one already placed.
    let mut placed: Vec<(f64, f64)> = Vec::new();
    for (i, (_, label, h)) in hist.iter().enumerate() {
        let color = if i == 0 { "#d9480f" } else { "#2b8a3e" };
        for n in [1.0, 2.0] {
            let pts: Vec<(f64, f64)> = times
                .iter()
                .zip(rows)
                .filter_map(|(t, r)| interpolate(h, *t).map(|hz| (n * hz, r.rpm)))
                .filter(|(x, _)| *x >= f0 && *x <= f1)
                .collect();
            for sign in [1.0, -1.0] {
                if sign < 0.0 && f0 >= 0.0 {
                    continue;
                }
                let p: Vec<(f64, f64)> = pts.iter().map(|(x, y)| (sign * x, *y)).collect();
                if p.len() < 2 {
                    continue;
                }
                let _ = write!(
                    s,
                    "<polyline fill=\"none\" stroke=\"{color}\" stroke-dasharray=\"5 3\" \
                     stroke-width=\"1.2\" points=\""
                );
                for (x, y) in &p {
                    let _ = write!(s, "{:.1},{:.1} ", f.px(*x), f.py(*y));
                }
                let (xl, yl) = p[p.len() - 1];
                let text = format!("{}{}{}", if sign < 0.0 { "-" } else { "" }, n, label);
                let half = 3.4 * text.chars().count() as f64 + 3.0;
                let tx = f.px(xl);
                let mut ty = (f.py(yl) - 4.0).max(MT + 10.0);
                while placed
                    .iter()
                    .any(|(x, y)| (x - tx).abs() < 2.0 * half && (y - ty).abs() < 11.0)
                {
                    ty += 12.0;
                }
                placed.push((tx, ty));
                let _ = write!(
                    s,
                    "\"/><text x=\"{tx:.1}\" y=\"{ty:.1}\" class=\"col\" fill=\"{color}\" \
                     text-anchor=\"middle\">{}</text>",
                    escape(&text)
                );
            }
        }
    }

    let _ = write!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" class=\"legend\" text-anchor=\"end\">tallest trace {} {}</text>",
        ML + f.w - 4.0,
        MT + 14.0,
        num(amax),
        escape(amp_unit)
    );
    s.push_str("</svg>");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_is_linear_and_bounded() {
        let h = [(0.0, 10.0), (1.0, 20.0), (3.0, 20.0)];
        assert_eq!(interpolate(&h, 0.5), Some(15.0));
        assert_eq!(interpolate(&h, 1.0), Some(20.0));
        assert_eq!(interpolate(&h, 2.0), Some(20.0));
        assert_eq!(interpolate(&h, 0.0), Some(10.0));
        assert_eq!(interpolate(&h, -0.1), None);
        assert_eq!(interpolate(&h, 3.1), None);
        assert_eq!(interpolate(&[], 1.0), None);
    }

    #[test]
    fn slices_are_powers_of_two_near_a_fifth_of_a_second() {
        assert_eq!(slice_len(10240.0, 102_400, 0.0), 2048);
        // 9 Hz between the lines: 4 bins of 2.25 Hz, 0.444 s.
        assert_eq!(slice_len(10240.0, 102_400, 9.0), 4552);
        // A short record still gives 8 slices.
        assert_eq!(slice_len(10240.0, 8000, 9.0), 1000);
        let a = [(0.0, 30.0), (10.0, 50.0)];
        let b = [(0.0, 39.0), (10.0, 65.0)];
        assert!((min_line_gap(&[&a, &b]) - 9.0).abs() < 1e-12);
        assert_eq!(min_line_gap(&[&a]), 0.0);
    }
}
