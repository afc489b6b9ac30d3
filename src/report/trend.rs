//! Trends of the HTML report: every channel's overall level against time,
//! and the shaft centreline (average shaft position) of DC-coupled probe
//! pairs.
//!
//! The levels come from the recorder's `<waveform topic>/overall` messages
//! (`schemas/overall.json`: mean, AC RMS and pk-pk of each block) when the
//! log has them, else from windows of the samples (at most
//! [`MAX_POINTS`] per channel). Each level is stated in the display
//! unit's convention: pk-pk for pk-pk units, RMS for RMS units, half the
//! pk-pk for 0-pk units.

use super::Report;
use super::html::{Frame, H, MB, ML, MR, MT, W, axes, escape, num, polyline, svg_open};
use super::units::{Amplitude, DisplayUnits};
use crate::analysis::ProbePair;
use crate::recording::Recording;
use serde_json::Value;
use std::fmt::Write;

/// Most points per channel trend when computed from the samples.
pub const MAX_POINTS: usize = 400;
/// Most channels per trend plot (one plot per display unit).
const MAX_SERIES: usize = 8;
const COLOURS: [&str; 8] = [
    "#1f5fbf", "#d9480f", "#2b8a3e", "#7048e8", "#c2255c", "#0b7285", "#5c940d", "#862e9c",
];

/// One block's statistics: time of its centre, mean, AC RMS, pk-pk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Level {
    pub time: f64,
    pub mean: f64,
    pub rms: f64,
    pub peak_to_peak: f64,
}

/// The levels of a channel: from its `/overall` topic when the log has
/// one, else from windows of its samples.
pub fn levels(rec: &Recording, channel: &str) -> Result<Vec<Level>, String> {
    let info = rec.channel(channel).map_err(|e| e.to_string())?;
    let topic = format!("{}/overall", info.topic);
    let mut out = Vec::new();
    if rec.json_topics().any(|t| t == topic) {
        rec.for_each_json(&topic, |_, v| {
            let g = |k: &str| v.get(k).and_then(Value::as_f64);
            if let (Some(t0), Some(d), Some(mean), Some(rms), Some(pp)) = (
                g("t0"),
                g("duration"),
                g("mean"),
                g("rms"),
                g("peak_to_peak"),
            ) {
                out.push(Level {
                    time: t0 + 0.5 * d,
                    mean,
                    rms,
                    peak_to_peak: pp,
                });
            }
            true
        })
        .map_err(|e| e.to_string())?;
        if !out.is_empty() {
            return Ok(out);
        }
    }
    let total = info.samples as usize;
    let win = total
        .div_ceil(MAX_POINTS)
        .max((0.1 * info.sample_rate()) as usize);
    levels_from_samples(rec, channel, win)
}

/// The levels of `channel` over consecutive windows of `win` samples (a
/// last, shorter window is left out).
pub fn levels_from_samples(
    rec: &Recording,
    channel: &str,
    win: usize,
) -> Result<Vec<Level>, String> {
    let info = rec.channel(channel).map_err(|e| e.to_string())?;
    let win = win.max(2);
    let fs = info.sample_rate();
    let mut out = Vec::new();
    let (mut n, mut sum, mut sq, mut lo, mut hi) =
        (0usize, 0.0, 0.0, f64::INFINITY, f64::NEG_INFINITY);
    let mut k = 0usize;
    let t0 = info.t_start;
    let dt = 1.0 / fs;
    rec.stream_waveforms(&[channel], |_, v| {
        for &x in v {
            n += 1;
            sum += x;
            sq += x * x;
            lo = lo.min(x);
            hi = hi.max(x);
            if n == win {
                let mean = sum / n as f64;
                out.push(Level {
                    time: t0 + (k as f64 + 0.5 * n as f64) * dt,
                    mean,
                    rms: (sq / n as f64 - mean * mean).max(0.0).sqrt(),
                    peak_to_peak: hi - lo,
                });
                k += n;
                (n, sum, sq, lo, hi) = (0, 0.0, 0.0, f64::INFINITY, f64::NEG_INFINITY);
            }
        }
        true
    })
    .map_err(|e| e.to_string())?;
    Ok(out)
}

/// A level in the display amplitude convention.
fn overall(l: &Level, a: Amplitude) -> f64 {
    match a {
        Amplitude::PeakPeak => l.peak_to_peak,
        Amplitude::Rms => l.rms,
        Amplitude::ZeroPeak => 0.5 * l.peak_to_peak,
    }
}

/// Appends the overall-level trend: one plot per display unit, every
/// analysed channel of that unit a line.
pub fn trend_section(
    s: &mut String,
    report: &Report,
    rec: &Recording,
    units: &DisplayUnits,
) -> Result<(), String> {
    // (display unit label, [(channel, points)])
    type Series = (String, Vec<(f64, f64)>);
    let mut groups: Vec<(String, Vec<Series>)> = Vec::new();
    let mut from_topic = 0;
    for c in &report.channels {
        let Ok(info) = rec.channel(&c.name) else {
            continue;
        };
        let d = units.for_unit(&c.unit);
        let lv = levels(rec, &c.name)?;
        if lv.len() < 2 {
            continue;
        }
        if rec
            .json_topics()
            .any(|t| t == format!("{}/overall", info.topic))
        {
            from_topic += 1;
        }
        let pts: Vec<(f64, f64)> = lv
            .iter()
            .map(|l| (l.time, d.scale * overall(l, d.amplitude)))
            .collect();
        let label = d.line_unit();
        match groups.iter_mut().find(|g| g.0 == label) {
            Some(g) if g.1.len() < MAX_SERIES => g.1.push((c.name.clone(), pts)),
            Some(_) => {}
            None => groups.push((label, vec![(c.name.clone(), pts)])),
        }
    }
    if groups.is_empty() {
        return Ok(());
    }
    let _ = write!(
        s,
        "<h2>Overall trend</h2><p>Overall level of each channel against time: pk-pk, RMS (AC) \
         or half the pk-pk (0-pk units) of each {} ({} of {} channels from the recorder's \
         <code>/overall</code> messages).</p>",
        if from_topic > 0 {
            "recorded block"
        } else {
            "window of samples"
        },
        from_topic,
        groups.iter().map(|g| g.1.len()).sum::<usize>()
    );
    for (unit, series) in &groups {
        let all = series.iter().flat_map(|s| s.1.iter());
        let (mut t0, mut t1, mut top) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
        for (t, v) in all {
            t0 = t0.min(*t);
            t1 = t1.max(*t);
            if v.is_finite() {
                top = top.max(*v);
            }
        }
        if !(t1 > t0) {
            continue;
        }
        let f = Frame {
            x0: t0,
            x1: t1,
            y0: 0.0,
            y1: if top > 0.0 { 1.15 * top } else { 1.0 },
            w: W - ML - MR,
            h: H - MT - MB,
            log_y: false,
        };
        let title = format!("overall trend ({unit})");
        svg_open(s, W, H, &title);
        axes(s, &f, "time (s)", &format!("overall ({unit})"));
        for (i, (name, pts)) in series.iter().enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            let step = pts.len().div_ceil(2 * MAX_POINTS).max(1);
            let thin: Vec<(f64, f64)> = pts.iter().step_by(step).copied().collect();
            let _ = write!(s, "<g style=\"stroke:{colour}\">");
            polyline(s, &f, &thin, "tr");
            let _ = write!(
                s,
                "</g><text x=\"{:.1}\" y=\"{:.1}\" class=\"legend\" fill=\"{colour}\">{}</text>",
                ML + 6.0 + 120.0 * (i % 6) as f64,
                MT + 14.0 + 13.0 * (i / 6) as f64,
                escape(name)
            );
        }
        s.push_str("</svg>");
    }
    Ok(())
}

/// Hann-weighted means of `channel` over windows of `win` samples every
/// `win / 2`: `(centre time s, mean)`. The weighting takes a sinusoid of
/// `c` cycles per window down by Hann's sidelobes (-75 dB at 8 cycles,
/// 18 dB per octave beyond) instead of the `1 / (pi c)` a plain mean over
/// a fractional number of cycles leaves: the shaft's position, not its
/// vibration.
pub fn hann_means(rec: &Recording, channel: &str, win: usize) -> Result<Vec<(f64, f64)>, String> {
    let info = rec.channel(channel).map_err(|e| e.to_string())?;
    let win = win.max(4);
    let hop = win / 2;
    let w: Vec<f64> = (0..win)
        .map(|k| 0.5 - 0.5 * (std::f64::consts::TAU * (k as f64 + 0.5) / win as f64).cos())
        .collect();
    let sw: f64 = w.iter().sum();
    let dt = 1.0 / info.sample_rate();
    let mut buf: Vec<f64> = Vec::with_capacity(win);
    let mut first = 0usize;
    let mut out = Vec::new();
    rec.stream_waveforms(&[channel], |_, v| {
        for &x in v {
            buf.push(x);
            if buf.len() == win {
                let m = buf.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>() / sw;
                out.push((info.t_start + (first as f64 + 0.5 * win as f64) * dt, m));
                buf.drain(..hop);
                first += hop;
            }
        }
        true
    })
    .map_err(|e| e.to_string())?;
    Ok(out)
}

/// The centreline of a probe pair: `(time, x, y)` of its Hann-weighted
/// means ([`hann_means`]) in the pair's x/y frame, channel unit, over
/// windows of 8 turns of the slower shaft at its lowest keyphasor speed
/// (0.5 s without keyphasors), at least 0.1 s.
pub fn centreline(
    rec: &Recording,
    pair: &super::OrbitReport,
) -> Result<Vec<(f64, f64, f64)>, String> {
    let info = rec.channel(&pair.x_channel).map_err(|e| e.to_string())?;
    let fs = info.sample_rate();
    let slowest = rec
        .keyphasor_events()
        .values()
        .flat_map(|ev| ev.iter().skip(1).map(|e| e.speed_rpm / 60.0))
        .filter(|h| h.is_finite() && *h > 0.0)
        .fold(f64::INFINITY, f64::min);
    let seconds = if slowest.is_finite() {
        (8.0 / slowest).max(0.1)
    } else {
        0.5
    };
    let win = ((seconds * fs) as usize).min((info.samples as usize / 4).max(4));
    let a = hann_means(rec, &pair.x_channel, win)?;
    let b = hann_means(rec, &pair.y_channel, win)?;
    let pp = ProbePair {
        angle_1_deg: pair.angles_deg[0],
        angle_2_deg: pair.angles_deg[1],
    };
    let m = a.len().min(b.len());
    let p1: Vec<f64> = a[..m].iter().map(|l| l.1).collect();
    let p2: Vec<f64> = b[..m].iter().map(|l| l.1).collect();
    let (x, y) = pp.to_xy(&p1, &p2).map_err(|e| e.to_string())?;
    Ok((0..m).map(|k| (a[k].0, x[k], y[k])).collect())
}

/// Appends the shaft centreline plot of every probe pair whose two
/// channels are DC-coupled (the daq metadata says so): the mean position
/// block by block, equal scales, a few points labelled with their time or
/// the first shaft's rpm.
pub fn centreline_section(
    s: &mut String,
    report: &Report,
    rec: &Recording,
    units: &DisplayUnits,
) -> Result<(), String> {
    let meta = super::build::channel_meta(rec);
    let dc = |name: &str| meta.get(name).is_some_and(|m| m.dc);
    let pairs: Vec<&super::OrbitReport> = report
        .orbits
        .iter()
        .filter(|o| dc(&o.x_channel) && dc(&o.y_channel))
        .collect();
    if pairs.is_empty() {
        return Ok(());
    }
    s.push_str(
        "<h2>Shaft centreline</h2><p>Average shaft position of each DC-coupled probe pair: \
         the probes' Hann-weighted mean displacement (gap voltage less the set gap, over the \
         sensitivity) over windows of 8 turns of the slower shaft at its lowest speed, every \
         half window, in the pair's x/y frame (x along the first probe).</p>",
    );
    let speeds = rec.keyphasor_events();
    let first = report.speeds.shafts.first().and_then(|sh| {
        speeds.get(&sh.name).map(|ev| {
            let h: Vec<(f64, f64)> = ev
                .iter()
                .skip(1)
                .filter(|e| e.speed_rpm.is_finite())
                .map(|e| (e.at(), e.speed_rpm))
                .collect();
            (sh.label.clone(), h)
        })
    });
    s.push_str("<div class=\"pair\">");
    for pair in pairs {
        let d = units.for_unit(
            &rec.channel(&pair.x_channel)
                .map(|w| w.unit.clone())
                .unwrap_or_default(),
        );
        let pts: Vec<(f64, f64, f64)> = centreline(rec, pair)?
            .into_iter()
            .map(|(t, x, y)| (t, d.value(x), d.value(y)))
            .collect();
        if pts.len() < 2 {
            continue;
        }
        let (mut xl, mut xh, mut yl, mut yh) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for (_, x, y) in &pts {
            xl = xl.min(*x);
            xh = xh.max(*x);
            yl = yl.min(*y);
            yh = yh.max(*y);
        }
        // Equal scales around the points' box, at least 2 display units.
        let half = (0.6 * (xh - xl).max(yh - yl)).max(1.0);
        let (cx, cy) = (0.5 * (xl + xh), 0.5 * (yl + yh));
        let side = 420.0;
        let f = Frame {
            x0: cx - half,
            x1: cx + half,
            y0: cy - half,
            y1: cy + half,
            w: side - ML - MR,
            h: side - ML - MR,
            log_y: false,
        };
        let title = format!("shaft centreline {}", pair.location);
        svg_open(s, side, side - ML - MR + MT + MB, &title);
        axes(
            s,
            &f,
            &format!("x ({})", d.unit),
            &format!("y ({})", d.unit),
        );
        let xy: Vec<(f64, f64)> = pts.iter().map(|(_, x, y)| (*x, *y)).collect();
        polyline(s, &f, &xy, "trace");
        // About 5 labelled points, none within 40 px of a labelled one.
        let step = (pts.len() / 5).max(1);
        let mut placed: Vec<(f64, f64)> = Vec::new();
        for (t, x, y) in pts.iter().step_by(step) {
            let (px, py) = (f.px(*x), f.py(*y));
            if placed.iter().any(|(a, b)| (a - px).hypot(b - py) < 40.0) {
                continue;
            }
            placed.push((px, py));
            let label = match &first {
                Some((l, h)) if h.len() >= 2 => super::cascade::interpolate(h, *t)
                    .map(|r| format!("{r:.0} rpm {l}"))
                    .unwrap_or_else(|| format!("{t:.1} s")),
                _ => format!("{t:.1} s"),
            };
            let _ = write!(
                s,
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"2.5\" class=\"peak\"/>\
                 <text x=\"{:.1}\" y=\"{:.1}\" class=\"tl\">{}</text>",
                f.px(*x),
                f.py(*y),
                f.px(*x) + 4.0,
                f.py(*y) - 4.0,
                escape(&label)
            );
        }
        let _ = write!(
            s,
            "<text x=\"{:.1}\" y=\"{:.1}\" class=\"legend\">{} (mean x {} y {} {})</text>",
            ML + 6.0,
            MT + 14.0,
            escape(&pair.location),
            num(pts.iter().map(|p| p.1).sum::<f64>() / pts.len() as f64),
            num(pts.iter().map(|p| p.2).sum::<f64>() / pts.len() as f64),
            escape(&d.unit)
        );
        s.push_str("</svg>");
    }
    s.push_str("</div>");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overall_follows_the_display_convention() {
        let l = Level {
            time: 0.0,
            mean: 0.0,
            rms: 0.5,
            peak_to_peak: 2.0,
        };
        assert_eq!(overall(&l, Amplitude::PeakPeak), 2.0);
        assert_eq!(overall(&l, Amplitude::Rms), 0.5);
        assert_eq!(overall(&l, Amplitude::ZeroPeak), 1.0);
    }
}
