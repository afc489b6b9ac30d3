//! Waterfall of the HTML report when the speed varies: detection from the
//! keyphasor events, then a colour-map spectrogram (time across, frequency
//! up, amplitude in dB as colour) with each shaft's order lines drawn from
//! its keyphasor speed history.

use super::Report;
use super::html::{Frame, H, MB, ML, MR, MT, W, axes, escape, polyline, svg_open};
use crate::analysis::waterfall::{WaterfallOptions, WaterfallStream};
use crate::recording::Recording;
use serde::Serialize;
use std::fmt::Write;

/// Relative speed range `(max - min) / median` of a shaft's keyphasor
/// speeds above which the report draws a waterfall.
pub const VARYING_SPEED: f64 = 0.02;
/// Most slices of a waterfall (bounds its memory and page size).
pub const MAX_SLICES: usize = 80;
/// Most channels given a waterfall.
pub const MAX_CHANNELS: usize = 4;
/// Colour-map range below the plot's maximum, dB.
const DB_RANGE: f64 = 60.0;

/// The speed range of one shaft in its keyphasor events.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct ShaftRange {
    pub shaft: String,
    pub min_rpm: f64,
    pub max_rpm: f64,
    /// `(max - min) / median`.
    pub relative_range: f64,
}

/// Why the report has a waterfall.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct SpeedVariation {
    /// Every shaft with keyphasor events.
    pub shafts: Vec<ShaftRange>,
    /// The relative speed range from which a waterfall is drawn
    /// ([`VARYING_SPEED`]).
    pub threshold: f64,
}

/// `(time s, speed Hz)` of a shaft's keyphasor events.
pub fn speed_history(rec: &Recording, shaft: &str) -> Vec<(f64, f64)> {
    rec.keyphasor_events()
        .get(shaft)
        .map(|events| {
            events
                .iter()
                .filter(|e| e.at().is_finite() && e.speed_rpm.is_finite() && e.speed_rpm > 0.0)
                .map(|e| (e.at(), e.speed_rpm / 60.0))
                .collect()
        })
        .unwrap_or_default()
}

/// The shafts' keyphasor speed ranges, `Some` when any shaft's relative
/// range exceeds [`VARYING_SPEED`].
pub fn speed_variation(rec: &Recording) -> Option<SpeedVariation> {
    let mut shafts = Vec::new();
    for shaft in rec.keyphasor_events().keys() {
        // The first event's speed is that of an incomplete revolution in
        // some recorders: skip it.
        let mut v: Vec<f64> = speed_history(rec, shaft)
            .into_iter()
            .skip(1)
            .map(|(_, h)| h * 60.0)
            .collect();
        if v.len() < 3 {
            continue;
        }
        v.sort_by(f64::total_cmp);
        let (lo, hi, med) = (v[0], v[v.len() - 1], v[v.len() / 2]);
        shafts.push(ShaftRange {
            shaft: shaft.to_string(),
            min_rpm: lo,
            max_rpm: hi,
            relative_range: (hi - lo) / med,
        });
    }
    shafts
        .iter()
        .any(|s| s.relative_range > VARYING_SPEED)
        .then_some(SpeedVariation {
            shafts,
            threshold: VARYING_SPEED,
        })
}

/// Width kept right of a waterfall for its colour bar, px.
const COLOUR_BAR: f64 = 70.0;

/// The colour bar right of the plot area of `f`: the ramp from
/// -[`DB_RANGE`] to 0 dB re the plot's maximum `vmax` (stated in `unit`).
fn colour_bar(s: &mut String, f: &Frame, vmax: f64, unit: &str) {
    let x = ML + f.w + 14.0;
    let (top, h) = (MT, f.h);
    let steps = 24;
    for k in 0..steps {
        let u = (k as f64 + 0.5) / steps as f64;
        let y = top + h * (1.0 - (k + 1) as f64 / steps as f64);
        let _ = write!(
            s,
            "<rect x=\"{x:.1}\" y=\"{y:.1}\" width=\"12\" height=\"{:.1}\" fill=\"{}\"/>",
            h / steps as f64 + 0.3,
            colour(u)
        );
    }
    for db in [0.0, -20.0, -40.0, -60.0] {
        let y = top + h * (-db / DB_RANGE);
        let _ = write!(
            s,
            "<text x=\"{:.1}\" y=\"{:.1}\" class=\"cbar\">{db:.0}</text>",
            x + 15.0,
            y + 3.5
        );
    }
    let _ = write!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" class=\"cbar\" text-anchor=\"middle\">dB re</text>\
         <text x=\"{:.1}\" y=\"{:.1}\" class=\"cbar\" text-anchor=\"middle\">{} {}</text>",
        x + 16.0,
        top + h + 14.0,
        x + 12.0,
        top + h + 26.0,
        super::html::num(vmax),
        escape(unit)
    );
}

/// A perceptually ordered colour ramp (viridis anchors) at `u` in [0, 1].
fn colour(u: f64) -> String {
    const A: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let x = u.clamp(0.0, 1.0) * 4.0;
    let i = (x.floor() as usize).min(3);
    let t = x - i as f64;
    let c = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    let (p, q) = (A[i], A[i + 1]);
    format!("#{:02x}{:02x}{:02x}", c(p.0, q.0), c(p.1, q.1), c(p.2, q.2))
}

/// Appends the waterfall section (heading, note, one plot per channel, up
/// to [`MAX_CHANNELS`]) when `report.waterfall` is set; nothing otherwise.
pub fn waterfall_section(
    s: &mut String,
    report: &Report,
    rec: &Recording,
    fmax: f64,
    units: &super::units::DisplayUnits,
) -> Result<(), String> {
    let Some(var) = &report.waterfall else {
        return Ok(());
    };
    s.push_str("<h2>Waterfall</h2>");
    let ranges: Vec<String> = var
        .shafts
        .iter()
        .map(|r| {
            format!(
                "{} {:.0}-{:.0} rpm ({:.1} %)",
                r.shaft,
                r.min_rpm,
                r.max_rpm,
                100.0 * r.relative_range
            )
        })
        .collect();
    let _ = write!(
        s,
        "<p>The speed varies (keyphasor speeds: {}; threshold {:.0} %): short-time Hann \
         amplitude spectra (0-pk) over the whole record, colour in dB below the plot's \
         maximum ({DB_RANGE:.0} dB range), with each shaft's 1X and 2X order lines from \
         its keyphasor speeds.</p>",
        escape(&ranges.join(", ")),
        100.0 * var.threshold
    );
    let lines: Vec<(String, Vec<(f64, f64)>)> = report
        .speeds
        .shafts
        .iter()
        .map(|sh| (sh.label.clone(), speed_history(rec, &sh.name)))
        .collect();
    // Up to 5X of the fastest shaft: the orders stay readable.
    let fast = report.speeds.fastest_hz();
    let fast = if fast > 0.0 { fast } else { fmax };
    for c in report.channels.iter().take(MAX_CHANNELS) {
        let Some(info) = rec.waveforms.iter().find(|w| w.name == c.name) else {
            continue;
        };
        let fs = info.sample_rate();
        let total = c.samples;
        // About 0.1 s slices (resolution near 6 Hz), at least 8 per record.
        let slice_len = ((0.1 * fs) as usize)
            .next_power_of_two()
            .min((total / 8).max(8))
            .max(8);
        let o = WaterfallOptions {
            slice_len,
            max_slices: MAX_SLICES,
            fmax_hz: fmax.min(5.0 * fast).max(1.0),
        };
        let mut st = WaterfallStream::new(fs, total, o).map_err(|e| e.to_string())?;
        rec.stream_waveforms(&[c.name.as_str()], |_, v| {
            st.push(v);
            true
        })
        .map_err(|e| e.to_string())?;
        let wf = st.finish();
        if wf.spectra.len() < 2 || wf.freqs.len() < 2 {
            continue;
        }
        let half = 0.5 * slice_len as f64 / fs;
        let t0 = info.t_start + wf.times[0] - half;
        let t1 = info.t_start + wf.times[wf.times.len() - 1] + half;
        let f = Frame {
            x0: t0,
            x1: t1,
            y0: 0.0,
            y1: wf.freqs[wf.freqs.len() - 1],
            w: W - ML - MR - COLOUR_BAR,
            h: H + 80.0 - MT - MB,
            log_y: false,
        };
        let title = format!("{} waterfall", c.name);
        let _ = write!(s, "<h3>{}</h3>", escape(&title));
        svg_open(s, W, H + 80.0, &title);
        let _ = write!(
            s,
            "<rect x=\"{ML:.1}\" y=\"{MT:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"{}\"/>",
            f.w,
            f.h,
            colour(0.0)
        );
        let vmax = wf.spectra.iter().flatten().fold(0.0f64, |m, v| m.max(*v));
        let levels = 24.0;
        // At most 200 frequency rows: each row shows its bins' maximum.
        let group = wf.freqs.len().div_ceil(200);
        let rows = wf.freqs.len().div_ceil(group);
        let df = wf.freqs[1] - wf.freqs[0];
        for (i, sp) in wf.spectra.iter().enumerate() {
            let ta = info.t_start + wf.times[i] - half;
            let tb = ta + (t1 - t0) / wf.spectra.len() as f64;
            let (xa, xb) = (f.px(ta), f.px(tb.min(t1)));
            let mut run: Option<(usize, usize, f64)> = None; // (first row, last row, level)
            let emit = |s: &mut String, r: (usize, usize, f64)| {
                if r.2 <= 0.0 {
                    return;
                }
                let fa = r.0 as f64 * group as f64 * df - 0.5 * df;
                let fb = (r.1 + 1) as f64 * group as f64 * df - 0.5 * df;
                let (ya, yb) = (f.py(fb.min(f.y1)), f.py(fa.max(0.0)));
                let _ = write!(
                    s,
                    "<rect x=\"{xa:.1}\" y=\"{ya:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"{}\"/>",
                    (xb - xa + 0.5).max(0.5),
                    (yb - ya).max(0.5),
                    colour(r.2 / levels)
                );
            };
            for r in 0..rows {
                let a = sp[r * group..((r + 1) * group).min(sp.len())]
                    .iter()
                    .fold(0.0f64, |m, v| m.max(*v));
                let db = if a > 0.0 && vmax > 0.0 {
                    20.0 * (a / vmax).log10()
                } else {
                    -f64::INFINITY
                };
                let level = ((db + DB_RANGE) / DB_RANGE * levels).floor().max(0.0);
                match run {
                    Some((a0, _, l)) if l == level => run = Some((a0, r, l)),
                    Some(prev) => {
                        emit(s, prev);
                        run = Some((r, r, level));
                    }
                    None => run = Some((r, r, level)),
                }
            }
            if let Some(prev) = run {
                emit(s, prev);
            }
        }
        axes(s, &f, "time (s)", "frequency (Hz)");
        let d = units.for_unit(&c.unit);
        colour_bar(s, &f, d.line(vmax), &d.line_unit());
        for (label, hist) in &lines {
            for k in [1.0, 2.0] {
                let pts: Vec<(f64, f64)> = hist
                    .iter()
                    .filter(|(t, h)| *t >= t0 && *t <= t1 && k * h <= f.y1)
                    .map(|(t, h)| (*t, k * h))
                    .collect();
                if pts.len() < 2 {
                    continue;
                }
                let step = pts.len().div_ceil(400);
                let pts: Vec<(f64, f64)> = pts.into_iter().step_by(step).collect();
                polyline(s, &f, &pts, "order");
                let (xl, yl) = pts[pts.len() - 1];
                let _ = write!(
                    s,
                    "<text x=\"{:.1}\" y=\"{:.1}\" class=\"ol\" text-anchor=\"end\">{}{}</text>",
                    f.px(xl) - 4.0,
                    f.py(yl) - 4.0,
                    k,
                    escape(label)
                );
            }
        }
        s.push_str("</svg>");
    }
    Ok(())
}
