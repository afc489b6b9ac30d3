//! A self-contained HTML page of a [`Report`]: inline CSS and inline SVG
//! only (no scripts, no external resources), so it can be mailed or archived
//! as one file.
//!
//! Per analysed channel: a short waveform window (5 revolutions of the
//! slower shaft, keyphasor events marked), the amplitude spectrum with the
//! report's labelled peaks on linear and log amplitude axes; per X-Y probe
//! pair: the orbit (raw and 1X-filtered per shaft, keyphasor dots) and the
//! full spectrum (forward whirl up, reverse whirl down). Then the diagnosis,
//! the filtered vectors (Bode, polar), waterfall and cascades when the speed
//! varies, the overall trend and the shaft centreline (DC probes). Display
//! units and the spectrum range are [`HtmlOptions`].
//!
//! The spectra are recomputed from the recording with the settings the
//! report states (Welch, Hann, segment length) so the page shows what the
//! analysis saw. Polylines are decimated to a min/max pair per pixel column,
//! which keeps every peak visible and the file small.

use super::units::{Display, DisplayUnits};
use super::{Report, build};
use crate::analysis::{
    Average, Detrend, ProbePair, Scaling, Spectrum, WelchOptions, Window, filtered_orbit,
    full_spectrum, welch_amplitude,
};
use crate::diagnosis::DiagnosisConfig;
use crate::recording::{Recording, Waveform};
use std::fmt::Write;

/// Plot width and height in SVG user units (pixels).
pub(crate) const W: f64 = 900.0;
pub(crate) const H: f64 = 260.0;
/// Margins: left, right, top, bottom.
pub(crate) const ML: f64 = 78.0;
pub(crate) const MR: f64 = 16.0;
pub(crate) const MT: f64 = 22.0;
pub(crate) const MB: f64 = 40.0;
/// Revolutions of the slower shaft in the waveform and orbit windows.
pub(crate) const REVOLUTIONS: f64 = 5.0;

/// Escapes text for HTML element content and attribute values.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            _ => o.push(c),
        }
    }
    o
}

/// A number for tables: 4 significant digits, exponent form when small or large.
pub(crate) fn num(v: f64) -> String {
    if !v.is_finite() {
        return "n/a".into();
    }
    let a = v.abs();
    if v == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.3e}")
    } else {
        let d = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        format!("{v:.d$}")
    }
}

/// "Nice" tick positions covering `[lo, hi]`, about `n` of them.
fn ticks(lo: f64, hi: f64, n: usize) -> (Vec<f64>, f64) {
    let span = hi - lo;
    if !(span > 0.0) || !span.is_finite() {
        return (vec![lo], 1.0);
    }
    let raw = span / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    let t = (first..=last).map(|k| k as f64 * step).collect();
    (t, step)
}

/// A tick label with as many decimals as the step needs; `vmax` is the
/// largest tick magnitude, so that all labels of an axis share a format.
fn tick_label(v: f64, step: f64, vmax: f64) -> String {
    if v.abs() < step * 1e-9 {
        return "0".into();
    }
    if !(1e-3..1e5).contains(&step) {
        let es = step.log10().floor();
        let ms = step / 10f64.powf(es);
        let sd = if (ms - ms.round()).abs() > 1e-6 { 1 } else { 0 };
        let ev = vmax.abs().max(v.abs()).log10().floor();
        let d = ((ev - es).max(0.0) as usize + sd).min(4);
        format!("{v:.d$e}")
    } else {
        let d = (-step.log10().floor()).max(0.0) as usize;
        let scaled = step * 10f64.powi(d as i32);
        let d = if (scaled - scaled.round()).abs() > 1e-6 {
            d + 1
        } else {
            d
        };
        format!("{v:.d$}")
    }
}

/// The power of ten (a multiple of 3) that an axis's labels are divided
/// by: 0 when its largest tick `vmax` reads well as it is (1e-2 to 1e5),
/// else the one that brings it into [1, 1000).
fn eng_exponent(vmax: f64) -> i32 {
    if !(vmax > 0.0 && vmax.is_finite()) || (1e-2..1e5).contains(&vmax) {
        return 0;
    }
    3 * (vmax.log10() / 3.0).floor() as i32
}

/// `10` with `e` as a superscript, e.g. `10⁻⁶`.
pub(crate) fn pow10_label(e: i32) -> String {
    const SUP: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut out = String::from("10");
    if e < 0 {
        out.push('⁻');
    }
    for c in e.unsigned_abs().to_string().chars() {
        out.push(SUP[c.to_digit(10).unwrap_or(0) as usize]);
    }
    out
}

/// Tick positions and labels of a linear axis over `[lo, hi]`, with the
/// engineering factor (`10ⁿ`, n a multiple of 3) the labels are in.
fn linear_ticks(lo: f64, hi: f64, n: usize) -> (Vec<(f64, String)>, i32) {
    let (t, st) = ticks(lo, hi, n);
    let vmax = t.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let e = eng_exponent(vmax);
    let k = 10f64.powi(-e);
    let labels = t
        .iter()
        .map(|v| (*v, tick_label(v * k, st * k, vmax * k)))
        .collect();
    (labels, e)
}

/// An axis label with its engineering factor, e.g. `amplitude (V) ×10⁻³`.
fn with_factor(label: &str, e: i32) -> String {
    if e == 0 {
        label.to_string()
    } else {
        format!("{label} ×{}", pow10_label(e))
    }
}

/// Coordinate mapping of one plot area.
pub(crate) struct Frame {
    pub(crate) x0: f64,
    pub(crate) x1: f64,
    pub(crate) y0: f64,
    pub(crate) y1: f64,
    /// Plot-area size in pixels.
    pub(crate) w: f64,
    pub(crate) h: f64,
    /// Y values are log10 of the data.
    pub(crate) log_y: bool,
}

impl Frame {
    pub(crate) fn px(&self, x: f64) -> f64 {
        ML + (x - self.x0) / (self.x1 - self.x0) * self.w
    }
    pub(crate) fn py(&self, y: f64) -> f64 {
        let y = if self.log_y {
            y.max(10f64.powf(self.y0)).log10()
        } else {
            y
        };
        MT + (self.y1 - y) / (self.y1 - self.y0) * self.h
    }
}

/// Opens an SVG of the plot size with a title.
pub(crate) fn svg_open(s: &mut String, width: f64, height: f64, title: &str) {
    let _ = write!(
        s,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width:.0}\" height=\"{height:.0}\" \
         viewBox=\"0 0 {width:.0} {height:.0}\" role=\"img\"><title>{}</title>\
         <rect x=\"0\" y=\"0\" width=\"{width:.0}\" height=\"{height:.0}\" fill=\"#fff\"/>",
        escape(title)
    );
}

/// Axes, grid, ticks and axis labels of `f`.
pub(crate) fn axes(s: &mut String, f: &Frame, xlabel: &str, ylabel: &str) {
    let (xl, xr, yt, yb) = (ML, ML + f.w, MT, MT + f.h);
    let _ = write!(
        s,
        "<rect x=\"{xl:.1}\" y=\"{yt:.1}\" width=\"{:.1}\" height=\"{:.1}\" class=\"frame\"/>",
        f.w, f.h
    );
    let (xt, xe) = linear_ticks(f.x0, f.x1, ((f.w / 80.0) as usize).clamp(3, 10));
    for (v, label) in xt {
        let x = f.px(v);
        let _ = write!(
            s,
            "<line x1=\"{x:.1}\" y1=\"{yt:.1}\" x2=\"{x:.1}\" y2=\"{yb:.1}\" class=\"grid\"/>\
             <line x1=\"{x:.1}\" y1=\"{yb:.1}\" x2=\"{x:.1}\" y2=\"{:.1}\" class=\"tick\"/>\
             <text x=\"{x:.1}\" y=\"{:.1}\" class=\"tl\" text-anchor=\"middle\">{}</text>",
            yb + 5.0,
            yb + 17.0,
            escape(&label)
        );
    }
    let mut ye = 0;
    let yticks: Vec<(f64, String)> = if f.log_y {
        let lo = f.y0.ceil() as i32;
        let hi = f.y1.floor() as i32;
        let every = ((hi - lo) / 6 + 1).max(1);
        (lo..=hi)
            .filter(|k| (k - lo) % every == 0)
            .map(|k| (10f64.powi(k), pow10_label(k)))
            .collect()
    } else {
        let (t, e) = linear_ticks(f.y0, f.y1, 6);
        ye = e;
        t
    };
    for (v, label) in yticks {
        let y = f.py(v);
        let _ = write!(
            s,
            "<line x1=\"{xl:.1}\" y1=\"{y:.1}\" x2=\"{xr:.1}\" y2=\"{y:.1}\" class=\"grid\"/>\
             <line x1=\"{:.1}\" y1=\"{y:.1}\" x2=\"{xl:.1}\" y2=\"{y:.1}\" class=\"tick\"/>\
             <text x=\"{:.1}\" y=\"{:.1}\" class=\"tl\" text-anchor=\"end\">{}</text>",
            xl - 5.0,
            xl - 8.0,
            y + 4.0,
            escape(&label)
        );
    }
    let _ = write!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" class=\"al\" text-anchor=\"middle\">{}</text>\
         <text x=\"14\" y=\"{:.1}\" class=\"al\" text-anchor=\"middle\" \
         transform=\"rotate(-90 14 {:.1})\">{}</text>",
        ML + 0.5 * f.w,
        yb + 34.0,
        escape(&with_factor(xlabel, xe)),
        MT + 0.5 * f.h,
        MT + 0.5 * f.h,
        escape(&with_factor(ylabel, ye))
    );
}

/// Min/max decimation of `(x, y)` points ordered by `x` to at most two
/// points per pixel column (first-occurring extreme first).
pub(crate) fn decimate(f: &Frame, pts: impl Iterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut col: Option<i64> = None;
    let mut lo = (0.0, f64::INFINITY, 0usize);
    let mut hi = (0.0, f64::NEG_INFINITY, 0usize);
    let flush = |out: &mut Vec<(f64, f64)>, lo: (f64, f64, usize), hi: (f64, f64, usize)| {
        if lo.1.is_finite() {
            if lo.2 <= hi.2 {
                out.push((lo.0, lo.1));
                if hi.2 != lo.2 {
                    out.push((hi.0, hi.1));
                }
            } else {
                out.push((hi.0, hi.1));
                out.push((lo.0, lo.1));
            }
        }
    };
    for (i, (x, y)) in pts.enumerate() {
        if !(x.is_finite() && y.is_finite()) {
            continue;
        }
        let c = f.px(x).floor() as i64;
        if col != Some(c) {
            flush(&mut out, lo, hi);
            col = Some(c);
            lo = (x, f64::INFINITY, i);
            hi = (x, f64::NEG_INFINITY, i);
        }
        if y < lo.1 {
            lo = (x, y, i);
        }
        if y > hi.1 {
            hi = (x, y, i);
        }
    }
    flush(&mut out, lo, hi);
    out
}

/// A polyline of data points (already decimated or short).
pub(crate) fn polyline(s: &mut String, f: &Frame, pts: &[(f64, f64)], class: &str) {
    let _ = write!(s, "<polyline class=\"{class}\" points=\"");
    for (x, y) in pts {
        let _ = write!(s, "{:.1},{:.1} ", f.px(*x), f.py(*y));
    }
    s.push_str("\"/>");
}

/// Symmetric range around the data (or `[lo, hi]` padded by 5 %).
fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v.filter(|x| x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !(lo <= hi) {
        return (-1.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        lo.abs().max(1e-12)
    };
    (lo - pad, hi + pad)
}

/// The waveform over the first [`REVOLUTIONS`] revolutions of the slower shaft.
fn waveform_svg(
    s: &mut String,
    wf: &Waveform,
    slow_hz: f64,
    d: &Display,
    marks: &[(String, Vec<usize>)],
) {
    let n_all = wf.values.len();
    let fs = 1.0 / wf.dt;
    let n = if slow_hz > 0.0 {
        ((REVOLUTIONS * fs / slow_hz).ceil() as usize).clamp(2, n_all.max(2))
    } else {
        n_all
    }
    .min(n_all);
    let v: Vec<f64> = wf.values[..n].iter().map(|x| d.value(*x)).collect();
    let (y0, y1) = range(v.iter().copied());
    let t_end = (n.max(2) - 1) as f64 * wf.dt * 1e3;
    let f = Frame {
        x0: 0.0,
        x1: t_end,
        y0,
        y1,
        w: W - ML - MR,
        h: H - MT - MB,
        log_y: false,
    };
    let title = format!("{} waveform", wf.name);
    svg_open(s, W, H, &title);
    axes(
        s,
        &f,
        &format!("time from t0 = {:.3} s (ms)", wf.t0),
        &format!("{} ({})", wf.name, d.unit),
    );
    let pts = decimate(
        &f,
        v.iter()
            .enumerate()
            .map(|(k, y)| (k as f64 * wf.dt * 1e3, *y)),
    );
    polyline(s, &f, &pts, "trace");
    // Keyphasor events: a triangle under the top edge per event, one row
    // per shaft.
    let mut legend = Vec::new();
    for (i, (name, ks)) in marks.iter().enumerate() {
        let color = if i == 0 { "#d9480f" } else { "#2b8a3e" };
        let y = MT + 2.0 + 9.0 * i as f64;
        let shown: Vec<&usize> = ks.iter().filter(|k| **k < n).collect();
        for &&k in &shown {
            let x = f.px(k as f64 * wf.dt * 1e3);
            let _ = write!(
                s,
                "<path d=\"M{:.1},{y:.1}h7l-3.5,7z\" fill=\"{color}\" class=\"kpm\"/>",
                x - 3.5
            );
        }
        if !shown.is_empty() {
            legend.push(format!("{} keyphasor", name));
        }
    }
    if !legend.is_empty() {
        let _ = write!(
            s,
            "<text x=\"{:.1}\" y=\"{:.1}\" class=\"legend\" text-anchor=\"end\">triangles: {}</text>",
            ML + f.w - 4.0,
            MT + f.h - 6.0,
            escape(&legend.join(", "))
        );
    }
    s.push_str("</svg>");
}

/// Sample indices (below `n`, from a record starting at `t0` with step
/// `dt`) of each shaft's keyphasor events, by shaft label in the
/// report's order.
pub(crate) fn keyphasor_marks(
    rec: &Recording,
    report: &Report,
    t0: f64,
    dt: f64,
    n: usize,
) -> Vec<(String, Vec<usize>)> {
    let events = rec.keyphasor_events();
    report
        .speeds
        .shafts
        .iter()
        .filter_map(|sh| {
            let ev = events.get(&sh.name)?;
            let ks: Vec<usize> = ev
                .iter()
                .map(|e| (e.at() - t0) / dt)
                .filter(|k| k.is_finite() && *k >= 0.0 && (k.round() as usize) < n)
                .map(|k| k.round() as usize)
                .collect();
            Some((sh.label.clone(), ks))
        })
        .collect()
}

/// Spectrum of a channel with the report's settings.
pub(crate) fn spectrum_of(v: &[f64], fs: f64, segment_len: usize) -> Result<Spectrum, String> {
    let n = segment_len.min(v.len()).max(8);
    let ov = DiagnosisConfig::default().spectrum.overlap;
    let overlap = ((n as f64 * ov).round() as usize).min(n - 1);
    let o = WelchOptions {
        window: Window::Hann,
        segment_len: n,
        overlap,
        detrend: Detrend::Constant,
        average: Average::Linear,
    };
    welch_amplitude(v, fs, &o, Scaling::Peak).map_err(|e| e.to_string())
}

/// The plot frame of a spectrum over 0..`fmax` Hz: on a log axis from the
/// 1st percentile of the positive values to 4x above the top, on a linear
/// one from 0 to `headroom` times the top.
pub(crate) fn spectrum_frame(
    vals: impl Iterator<Item = f64>,
    fmax: f64,
    log_y: bool,
    headroom: f64,
) -> Frame {
    let vals: Vec<f64> = vals.filter(|v| v.is_finite()).collect();
    let top = vals.iter().copied().fold(0.0f64, f64::max);
    let (y0, y1) = if log_y {
        let mut pos: Vec<f64> = vals.iter().copied().filter(|v| *v > 0.0).collect();
        pos.sort_by(f64::total_cmp);
        let lo = pos.get(pos.len() / 100).copied().unwrap_or(1e-12);
        let hi = top.max(lo * 10.0);
        (lo.log10().floor(), hi.log10() + 0.6)
    } else {
        (0.0, if top > 0.0 { top * headroom } else { 1.0 })
    };
    Frame {
        x0: 0.0,
        x1: fmax,
        y0,
        y1,
        w: W - ML - MR,
        h: H - MT - MB,
        log_y,
    }
}

/// Amplitude spectrum up to `fmax` with the labelled peaks.
fn spectrum_svg(
    s: &mut String,
    spec: &Spectrum,
    fmax: f64,
    peaks: &[super::PeakReport],
    ylabel: &str,
    log_y: bool,
    d: &Display,
) {
    let kmax = spec
        .freqs
        .iter()
        .position(|f| *f > fmax)
        .unwrap_or(spec.freqs.len());
    let vals: Vec<f64> = spec.values[..kmax].iter().map(|v| d.line(*v)).collect();
    let vals = &vals[..];
    let f = spectrum_frame(vals.iter().copied(), fmax, log_y, 1.15);
    svg_open(
        s,
        W,
        H,
        &format!("spectrum ({})", if log_y { "log" } else { "linear" }),
    );
    axes(s, &f, "frequency (Hz)", ylabel);
    let pts = decimate(
        &f,
        spec.freqs[..kmax].iter().copied().zip(vals.iter().copied()),
    );
    polyline(s, &f, &pts, "trace");
    // Markers for every peak; labels placed strongest first, moved up
    // (then dropped) where they would overlap one already placed.
    let mut order: Vec<&super::PeakReport> =
        peaks.iter().filter(|p| p.frequency_hz <= fmax).collect();
    order.sort_by(|a, b| b.amplitude.total_cmp(&a.amplitude));
    let mut placed: Vec<(f64, f64, f64)> = Vec::new();
    for p in order {
        let (x, y) = (f.px(p.frequency_hz), f.py(d.line(p.amplitude)));
        let _ = write!(
            s,
            "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"3\" class=\"peak\"/>"
        );
        let Some(l) = &p.label else { continue };
        let half = 3.9 * l.chars().count() as f64 + 3.0;
        let mut ty = (y - 6.0).max(MT + 10.0);
        let clash = |ty: f64, placed: &[(f64, f64, f64)]| {
            placed
                .iter()
                .any(|(px, pw, py)| (px - x).abs() < pw + half && (py - ty).abs() < 12.0)
        };
        let mut tries = 0;
        while clash(ty, &placed) && tries < 4 {
            ty -= 12.0;
            tries += 1;
        }
        if ty < MT - 2.0 || clash(ty, &placed) {
            continue;
        }
        placed.push((x, half, ty));
        // Inside the frame: a label near an edge is shifted, not clipped.
        let tx = x.clamp(ML + half, (ML + f.w - half).max(ML + half));
        let _ = write!(
            s,
            "<text x=\"{tx:.1}\" y=\"{ty:.1}\" class=\"pl\" text-anchor=\"middle\">{}</text>",
            escape(l)
        );
    }
    s.push_str("</svg>");
}

pub(crate) const CSS: &str = "body{font-family:system-ui,Segoe UI,Helvetica,Arial,sans-serif;margin:24px;color:#222;max-width:1000px}\
h1{font-size:1.5em}h2{font-size:1.25em;border-bottom:1px solid #ccc;margin-top:2em}h3{font-size:1.05em}\
table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccc;padding:3px 8px;text-align:left;font-size:.9em}\
th{background:#f2f2f2}td.n{text-align:right;font-variant-numeric:tabular-nums}td.nw{white-space:nowrap}\
.pass{color:#1a7f37}.fail{color:#b42318}.na{color:#888}.warn{color:#9a6700}\
.fault{font-weight:bold}.fault-normal{color:#1a7f37}.fault-other{color:#b42318}\
svg{display:block;margin:6px 0;max-width:100%;height:auto}\
.frame{fill:none;stroke:#444;stroke-width:1}.grid{stroke:#e4e4e4;stroke-width:1}.tick{stroke:#444}\
.tl{font-size:11px;fill:#333}.al{font-size:12px;fill:#111}.pl{font-size:11px;fill:#b42318;font-weight:bold}\
.trace{fill:none;stroke:#1f5fbf;stroke-width:1}.trace2{fill:none;stroke:#d9480f;stroke-width:1.6}\
.trace3{fill:none;stroke:#2b8a3e;stroke-width:1.6}.rev{fill:none;stroke:#d9480f;stroke-width:1}\
.peak{fill:#b42318}.zero{stroke:#444;stroke-width:1}.legend{font-size:11px}\
.pair{display:flex;flex-wrap:wrap;gap:12px}\
.order{fill:none;stroke:#fff;stroke-width:1.2;stroke-dasharray:5 3}.ol{font-size:11px;fill:#fff;font-weight:bold}\
.casc{fill:#fff;stroke:#1f5fbf;stroke-width:.8}.col{font-size:11px;font-weight:bold}.kpm{stroke-width:.8}.tr{fill:none;stroke-width:1.3}\
.cbar{font-size:10px;fill:#333}";

/// Renders the report and plots of `rec` as one self-contained HTML page.
pub fn render_html(report: &Report, rec: &Recording) -> Result<String, String> {
    render_html_with(report, rec, &HtmlOptions::default())
}

/// Options of the HTML page (`analyze --units`, `--fmax`).
#[derive(Debug, Clone, Default)]
pub struct HtmlOptions {
    /// Display units of the plots and tables.
    pub units: DisplayUnits,
    /// Upper end of the spectra.
    pub spectrum_max: SpectrumMax,
}

/// Upper end of the spectrum plots.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum SpectrumMax {
    /// The alias-free band, `fs / 2.56` (the DSA and LabVIEW convention
    /// for a record sampled 2.56 times its analysis bandwidth).
    #[default]
    AntiAlias,
    /// A frequency, Hz (capped at Nyquist).
    Hz(f64),
    /// Times the fastest shaft's speed (capped at Nyquist).
    Orders(f64),
}

impl SpectrumMax {
    /// Parses `--fmax`: `aa` (the alias-free band), `HZ` (e.g. `500` or
    /// `500hz`) or `NX` (e.g. `12x`, orders of the fastest shaft).
    pub fn parse(text: &str) -> Result<SpectrumMax, String> {
        let t = text.trim().to_ascii_lowercase();
        let bad = || {
            format!(
                "--fmax `{text}`: expected `aa` (the alias-free band fs/2.56), a frequency in Hz \
                 (e.g. 500 or 500hz) or orders of the fastest shaft (e.g. 12x), positive"
            )
        };
        if t == "aa" {
            return Ok(SpectrumMax::AntiAlias);
        }
        let (num, orders) = if let Some(n) = t.strip_suffix('x') {
            (n, true)
        } else {
            (t.strip_suffix("hz").unwrap_or(&t), false)
        };
        let v: f64 = num.trim().parse().map_err(|_| bad())?;
        if !(v > 0.0 && v.is_finite()) {
            return Err(bad());
        }
        Ok(if orders {
            SpectrumMax::Orders(v)
        } else {
            SpectrumMax::Hz(v)
        })
    }

    /// The upper frequency for a channel sampled at `fs`, Hz.
    pub fn hz(self, report: &Report, fs: f64) -> f64 {
        let nyq = 0.5 * fs;
        let fast = report.speeds.fastest_hz();
        match self {
            SpectrumMax::AntiAlias => fs / 2.56,
            SpectrumMax::Hz(f) => f.min(nyq),
            SpectrumMax::Orders(k) if fast > 0.0 => (k * fast).min(nyq),
            SpectrumMax::Orders(_) => fs / 2.56,
        }
    }

    /// The upper frequency of the waterfall and cascades: the option when
    /// given, else 5 times the fastest shaft (order lines stay readable).
    pub fn hz_for_orders(self, report: &Report, fs: f64) -> f64 {
        match self {
            SpectrumMax::AntiAlias => SpectrumMax::Orders(5.0).hz(report, fs),
            o => o.hz(report, fs),
        }
    }
}

/// [`render_html`] with options.
pub fn render_html_with(
    report: &Report,
    rec: &Recording,
    opts: &HtmlOptions,
) -> Result<String, String> {
    let mut s = String::with_capacity(1 << 20);
    let title = format!("rotordaq analyze: {}", report.file);
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>{}</title><style>{CSS}</style></head><body>",
        escape(&title)
    );
    let _ = write!(s, "<h1>{}</h1>{TOC_MARK}", escape(&title));
    if report.truncated {
        s.push_str("<p class=\"warn\">warning: truncated file: analysed as far as it goes</p>");
    }
    for w in &report.warnings {
        let _ = write!(s, "<p class=\"warn\">warning: {}</p>", escape(w));
    }

    // Summary of the diagnosis first: it is what a reader looks for.
    s.push_str("<h2>Diagnosis</h2>");
    diagnosis_table(&mut s, report);
    bearing_section(&mut s, report);

    s.push_str("<h2>Speeds used</h2>");
    speeds_table(&mut s, report);
    let slow_hz = report.speeds.slowest_hz();
    let slow_hz = if slow_hz.is_finite() { slow_hz } else { 0.0 };

    s.push_str("<h2>Channels</h2>");
    for c in &report.channels {
        let wf = rec
            .waveform_head(&c.name, build::TIME_DOMAIN_SAMPLES)
            .map_err(|e| e.to_string())?;
        let fs = 1.0 / wf.dt;
        let _ = write!(
            s,
            "<h3>{} <small>({} at {}, {}, {:.0} samples/s, {} samples)</small></h3>",
            escape(&c.name),
            escape(&c.kind),
            escape(&c.location),
            escape(&c.unit),
            fs,
            c.samples
        );
        let w = &c.waveform;
        let d = opts.units.for_unit(&c.unit);
        let _ = write!(
            s,
            "<p>waveform: rms {} {u} pk-pk {} {u} crest {} asymmetry {} plateau low {} high {} \
             (first {REVOLUTIONS} revolutions of the slower shaft shown)</p>",
            num(d.value(w.rms)),
            num(d.value(w.peak_to_peak)),
            num(w.crest_factor),
            num(w.peak_asymmetry),
            num(w.plateau_share_low),
            num(w.plateau_share_high),
            u = escape(&d.unit)
        );
        let marks = keyphasor_marks(rec, report, wf.t0, wf.dt, wf.values.len());
        waveform_svg(&mut s, &wf, slow_hz, &d, &marks);
        // The analysis's own spectrum (the whole record); from the samples
        // shown for a report that does not carry it.
        let spec = match &c.spectrum_data {
            Some(sp) => sp.clone(),
            None => spectrum_of(&wf.values, fs, c.spectrum.segment_len)?,
        };
        let fmax = opts.spectrum_max.hz(report, fs);
        let _ = write!(
            s,
            "<p>amplitude spectrum: Welch {} x {} samples, {} window, {}, df {:.3} Hz, \
             shown to {:.0} Hz</p>",
            c.spectrum.segments,
            c.spectrum.segment_len,
            escape(&c.spectrum.window),
            escape(&c.spectrum.scaling),
            c.spectrum.resolution_hz,
            fmax
        );
        let ylabel = format!("amplitude ({})", d.line_unit());
        spectrum_svg(&mut s, &spec, fmax, &c.peaks, &ylabel, false, &d);
        spectrum_svg(&mut s, &spec, fmax, &c.peaks, &ylabel, true, &d);
        let _ = write!(
            s,
            "<table><tr><th>f (Hz)</th><th>amplitude ({})</th><th>labels</th></tr>",
            escape(&d.line_unit())
        );
        for p in &c.peaks {
            let _ = write!(
                s,
                "<tr><td class=\"n\">{:.3}</td><td class=\"n\">{}</td><td>{}</td></tr>",
                p.frequency_hz,
                num(d.line(p.amplitude)),
                escape(&p.labels.join(" = "))
            );
        }
        s.push_str("</table>");
        let ords: Vec<String> = c
            .orders
            .iter()
            .filter_map(|o| {
                o.ratio_to_1x
                    .map(|r| format!("{} {} ({:.1} dB)", o.label, num(r), o.over_local_floor_db))
            })
            .collect();
        let _ = write!(
            s,
            "<p>orders (ratio to 1X in the channel's own quantity; dB over the local floor): {}</p>",
            escape(&ords.join(", "))
        );
    }

    subharmonic_section(&mut s, report);
    super::bode::vector_section(&mut s, report, &opts.units);
    let fs_max = report
        .channels
        .iter()
        .map(|c| c.sample_rate_hz)
        .fold(0.0f64, f64::max);
    let fmax_orders = opts.spectrum_max.hz_for_orders(report, fs_max);
    super::waterfall::waterfall_section(&mut s, report, rec, fmax_orders, &opts.units)?;
    super::cascade::cascade_section(&mut s, report, rec, fmax_orders, &opts.units)?;
    super::trend::trend_section(&mut s, report, rec, &opts.units)?;

    if !report.orbits.is_empty() {
        s.push_str("<h2>Orbits</h2>");
    }
    for o in &report.orbits {
        orbit_section(&mut s, report, rec, o, slow_hz, opts)?;
    }
    super::trend::centreline_section(&mut s, report, rec, &opts.units)?;

    if let Some(b) = &report.baseline {
        let _ = write!(
            s,
            "<h2>Against the baseline</h2><p>{} (each log at its own speeds; ratio = current / baseline)</p>",
            escape(&b.file)
        );
        for c in &b.channels {
            let d = opts.units.for_unit(&c.unit);
            let _ = write!(
                s,
                "<h3>{}</h3><table><tr><th>line</th><th>current ({u})</th><th>baseline ({u})</th><th>ratio</th></tr>",
                escape(&c.channel),
                u = escape(&d.line_unit())
            );
            for l in &c.lines {
                let _ = write!(
                    s,
                    "<tr><td>{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{:.2}</td></tr>",
                    escape(&l.label),
                    num(d.line(l.current)),
                    num(d.line(l.baseline)),
                    l.ratio
                );
            }
            s.push_str("</table>");
        }
    }
    s.push_str("</body></html>\n");
    Ok(with_contents(s))
}

/// The speeds used (shaft, label, rpm, Hz) and their source.
pub(crate) fn speeds_table(s: &mut String, report: &Report) {
    s.push_str("<table><tr><th>shaft</th><th>label</th><th>rpm</th><th>Hz</th></tr>");
    for sh in &report.speeds.shafts {
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td class=\"n\">{:.1}</td><td class=\"n\">{:.3}</td></tr>",
            escape(&sh.name),
            escape(&sh.label),
            sh.rpm,
            sh.hz
        );
    }
    let _ = write!(
        s,
        "</table><p>source: {} ({})</p>",
        escape(&report.speeds.source),
        escape(&report.speeds.note)
    );
}

/// Where [`with_contents`] puts the table of contents.
const TOC_MARK: &str = "<!--toc-->";

/// The page with an id on every `<h2>` and, at [`TOC_MARK`], a table of
/// contents linking to them.
fn with_contents(page: String) -> String {
    let mut out = String::with_capacity(page.len() + 2048);
    let mut toc = String::from("<nav><p><b>Contents:</b> ");
    let mut rest = page.as_str();
    let mut n = 0;
    while let Some(i) = rest.find("<h2>") {
        let Some(j) = rest[i..].find("</h2>") else {
            break;
        };
        let heading = &rest[i + 4..i + j];
        n += 1;
        out.push_str(&rest[..i]);
        let _ = write!(out, "<h2 id=\"s{n}\">{heading}</h2>");
        if n > 1 {
            toc.push_str(" &middot; ");
        }
        let _ = write!(toc, "<a href=\"#s{n}\">{heading}</a>");
        rest = &rest[i + j + 5..];
    }
    out.push_str(rest);
    toc.push_str("</p></nav>");
    out.replacen(TOC_MARK, if n > 1 { &toc } else { "" }, 1)
}

/// The keyphasor-synchronous subharmonic tests, when there are any.
fn subharmonic_section(s: &mut String, report: &Report) {
    if report.subharmonic_tests.is_empty() {
        return;
    }
    s.push_str(
        "<h2>Subharmonic tests (keyphasor-synchronous)</h2><p>Each channel resampled to \
         fixed points per revolution and averaged over blocks of 12 revolutions; the \
         statistic is the 1/2 or 1/3 order amplitude of the average over the residual that \
         asynchronous content leaves (docs/analysis.md).</p><table><tr><th>channel</th>\
         <th>order</th><th>f (Hz)</th><th>averages</th><th>amplitude</th><th>statistic</th>\
         <th>coincides with</th><th>verdict</th></tr>",
    );
    for t in &report.subharmonic_tests {
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td class=\"n\">{:.3}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{}</td><td class=\"n\">{:.2}</td><td>{}</td><td>{}</td></tr>",
            escape(&t.channel),
            escape(&t.order),
            t.frequency_hz,
            t.averages,
            num(t.amplitude),
            t.statistic,
            escape(&t.coincident.join(" = ")),
            escape(&t.verdict)
        );
    }
    s.push_str("</table><ul>");
    for t in report
        .subharmonic_tests
        .iter()
        .filter(|t| !t.coincident.is_empty() || !t.verdict.starts_with("no_"))
    {
        let _ = write!(s, "<li>{}</li>", escape(&t.text));
    }
    s.push_str("</ul>");
}

/// Bearing assessment per location; for assessed ones the squared-envelope
/// spectrum of each accelerometer with the defect lines marked.
fn bearing_section(s: &mut String, report: &Report) {
    if report.bearings.is_empty() {
        return;
    }
    s.push_str("<h2>Bearings (envelope analysis)</h2>");
    for b in &report.bearings {
        if let Some(r) = &b.reason {
            let _ = write!(
                s,
                "<p>{}: not assessed ({})</p>",
                escape(&b.location),
                escape(r)
            );
            continue;
        }
        let _ = write!(
            s,
            "<p>{}: assessed; faults: {}</p>",
            escape(&b.location),
            if b.faults.is_empty() {
                "none".to_string()
            } else {
                escape(&b.faults.join(", "))
            }
        );
        let (Some(bi), Some(hz)) = (&b.bearing, b.shaft_hz) else {
            continue;
        };
        let o = bi.orders;
        let marks = [
            ("BPFO", o.bpfo, "#d62728"),
            ("BPFI", o.bpfi, "#1f77b4"),
            ("2BSF", 2.0 * o.bsf, "#2ca02c"),
            ("FTF", o.ftf, "#9467bd"),
        ];
        for c in &b.channels {
            let _ = write!(
                s,
                "<p>{}: band {:.0}-{:.0} Hz (spectral kurtosis {}, band kurtosis {}), \
                 bin {:.2} Hz</p>",
                escape(&c.channel),
                c.band_hz[0],
                c.band_hz[1],
                num(c.spectral_kurtosis),
                num(c.band_kurtosis),
                c.resolution_hz
            );
            let sb: Vec<String> = c
                .sidebands
                .iter()
                .filter(|l| l.over_floor_db.is_finite())
                .map(|l| format!("{} {:.1} dB", l.label, l.over_floor_db))
                .collect();
            if !sb.is_empty() {
                let _ = write!(
                    s,
                    "<p>sidebands (found Hz in the JSON), dB over the local floor: {}</p>",
                    escape(&sb.join(", "))
                );
            }
            for n in &c.notes {
                let _ = write!(s, "<p>not measured: {}</p>", escape(n));
            }
            if c.spectrum.len() < 4 {
                continue;
            }
            let fmax = (c.spectrum.len() - 1) as f64 * c.resolution_hz;
            let f = spectrum_frame(c.spectrum.iter().copied(), fmax, false, 1.15);
            svg_open(s, W, H, "squared-envelope spectrum");
            axes(s, &f, "frequency (Hz)", "squared envelope, 0-pk");
            let pts = decimate(
                &f,
                c.spectrum
                    .iter()
                    .enumerate()
                    .map(|(k, v)| (k as f64 * c.resolution_hz, *v)),
            );
            polyline(s, &f, &pts, "trace");
            let mut labels = Vec::new();
            for (label, order, color) in marks {
                for h in 1..=3 {
                    let fr = h as f64 * order * hz;
                    if fr > fmax {
                        continue;
                    }
                    let x = f.px(fr);
                    let _ = write!(
                        s,
                        "<line x1=\"{x:.1}\" x2=\"{x:.1}\" y1=\"{:.1}\" y2=\"{:.1}\" \
                         stroke=\"{color}\" stroke-dasharray=\"3,3\" stroke-width=\"1\"/>",
                        MT,
                        MT + f.h
                    );
                    if h == 1 {
                        labels.push((x, label, color));
                    }
                }
            }
            // labels left to right, each one row lower than a neighbour
            // closer than a label's width (so that none overlaps)
            labels.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut last: Vec<f64> = Vec::new();
            for (x, label, color) in labels {
                let row = last
                    .iter()
                    .position(|&px| x - px >= 34.0)
                    .unwrap_or(last.len());
                if row == last.len() {
                    last.push(x);
                } else {
                    last[row] = x;
                }
                let _ = write!(
                    s,
                    "<text x=\"{x:.1}\" y=\"{:.1}\" class=\"pl\" style=\"fill:{color}\" \
                     text-anchor=\"middle\">{label}</text>",
                    MT + 10.0 + 12.0 * row as f64
                );
            }
            s.push_str("</svg>");
        }
    }
}

pub(crate) fn diagnosis_table(s: &mut String, report: &Report) {
    if report.diagnosis.is_empty() {
        s.push_str("<p>no findings</p>");
        return;
    }
    s.push_str(
        "<table><tr><th>location</th><th>shaft</th><th>fault</th><th>severity</th>\
         <th>score</th><th>confidence</th></tr>",
    );
    for f in &report.diagnosis {
        let cls = if f.fault == "normal" {
            "fault fault-normal"
        } else if f.fault == "not_assessed" {
            "fault"
        } else {
            "fault fault-other"
        };
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td class=\"{cls}\">{}</td><td>{}</td>\
             <td class=\"n\">{:.2}</td><td class=\"n\">{:.2}</td></tr>",
            escape(&f.location),
            escape(&f.shaft),
            escape(&f.fault),
            escape(f.severity.as_deref().unwrap_or("-")),
            f.score,
            f.confidence
        );
        if let Some(n) = &f.note {
            let _ = write!(s, "<tr><td></td><td colspan=\"5\">{}</td></tr>", escape(n));
        }
        if f.evidence.is_empty() {
            continue;
        }
        s.push_str(
            "<tr><td></td><td colspan=\"5\"><table><tr><th>signature</th><th>measured</th>\
             <th>test</th><th>result</th><th>channel</th><th>weight</th></tr>",
        );
        for e in &f.evidence {
            let (cls, res) = if !e.measured.is_finite() {
                ("na", "n/a")
            } else if e.pass {
                ("pass", "pass")
            } else {
                ("fail", "fail")
            };
            let _ = write!(
                s,
                "<tr><td>{}{}</td><td class=\"n\">{}</td><td class=\"nw\">{} {}</td><td class=\"{cls}\">{res}</td>\
                 <td>{}</td><td class=\"n\">{}</td></tr>",
                escape(&e.signature),
                if e.required { " (required)" } else { "" },
                num(e.measured),
                escape(&e.comparison),
                num(e.threshold),
                escape(e.channel.as_deref().unwrap_or("-")),
                num(e.weight)
            );
        }
        s.push_str("</table></td></tr>");
    }
    s.push_str("</table>");
}

/// The first [`build::TIME_DOMAIN_SAMPLES`] of a probe pair in its x/y
/// frame: `(the x channel's head, x, y)`, channel unit, as long as the
/// shorter channel.
pub(crate) fn pair_xy(
    rec: &Recording,
    o: &super::OrbitReport,
) -> Result<(Waveform, Vec<f64>, Vec<f64>), String> {
    let a = rec
        .waveform_head(&o.x_channel, build::TIME_DOMAIN_SAMPLES)
        .map_err(|e| e.to_string())?;
    let b = rec
        .waveform_head(&o.y_channel, build::TIME_DOMAIN_SAMPLES)
        .map_err(|e| e.to_string())?;
    let n = a.values.len().min(b.values.len());
    let pp = ProbePair {
        angle_1_deg: o.angles_deg[0],
        angle_2_deg: o.angles_deg[1],
    };
    let (x, y) = pp
        .to_xy(&a.values[..n], &b.values[..n])
        .map_err(|e| e.to_string())?;
    Ok((a, x, y))
}

/// Orbit (raw and 1X-filtered) and full spectrum of one probe pair.
fn orbit_section(
    s: &mut String,
    report: &Report,
    rec: &Recording,
    o: &super::OrbitReport,
    slow_hz: f64,
    opts: &HtmlOptions,
) -> Result<(), String> {
    let (a, x, y) = pair_xy(rec, o)?;
    let n = x.len();
    let fs = 1.0 / a.dt;
    let d = opts.units.for_unit(&a.unit);
    let x: Vec<f64> = x.iter().map(|v| d.value(*v)).collect();
    let y: Vec<f64> = y.iter().map(|v| d.value(*v)).collect();
    let _ = write!(
        s,
        "<h3>{} ({} at {:.0} deg / {} at {:.0} deg)</h3>\
         <p>unfiltered: major {} minor {} {} (semi-axes) ratio {} inclination {:.1} deg</p>",
        escape(&o.location),
        escape(&o.x_channel),
        o.angles_deg[0],
        escape(&o.y_channel),
        o.angles_deg[1],
        num(d.value(o.major)),
        num(d.value(o.minor)),
        escape(&d.unit),
        num(o.ratio),
        o.inclination_deg
    );
    for f in &o.filtered {
        let _ = write!(
            s,
            "<p>1X {} ({:.3} Hz): semi-major {} {} ratio {} inclination {:.1} deg, {} whirl</p>",
            escape(&f.shaft),
            f.frequency_hz,
            num(d.value(f.semi_major)),
            escape(&d.unit),
            num(f.ratio),
            f.inclination_deg,
            escape(&f.whirl)
        );
    }
    let unit = d.unit.clone();

    // Orbit plot: equal scales, centred on the mean.
    let m = if slow_hz > 0.0 {
        ((REVOLUTIONS * fs / slow_hz).ceil() as usize).clamp(2, n.max(2))
    } else {
        n
    }
    .min(n);
    let (mx, my) = (d.value(o.mean_x), d.value(o.mean_y));
    let raw: Vec<(f64, f64)> = (0..m).map(|k| (x[k] - mx, y[k] - my)).collect();
    let mut ellipses = Vec::new();
    for sh in &report.speeds.shafts {
        if let Ok(f) = filtered_orbit(&x, &y, fs, sh.hz) {
            let pts: Vec<(f64, f64)> = (0..=180)
                .map(|k| {
                    let t = k as f64 / 180.0 * std::f64::consts::TAU;
                    (
                        f.x_amplitude * (t + f.x_phase_deg.to_radians()).cos(),
                        f.y_amplitude * (t + f.y_phase_deg.to_radians()).cos(),
                    )
                })
                .collect();
            ellipses.push((sh.name.clone(), pts));
        }
    }
    let r = raw
        .iter()
        .chain(ellipses.iter().flat_map(|e| e.1.iter()))
        .map(|(a, b)| a.abs().max(b.abs()))
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    let r = if r > 0.0 { 1.08 * r } else { 1.0 };
    let side = 420.0;
    let f = Frame {
        x0: -r,
        x1: r,
        y0: -r,
        y1: r,
        w: side - ML - MR,
        h: side - ML - MR,
        log_y: false,
    };
    s.push_str("<div class=\"pair\">");
    svg_open(
        s,
        side,
        side - ML - MR + MT + MB,
        &format!("orbit {}", o.location),
    );
    axes(s, &f, &format!("x ({unit})"), &format!("y ({unit})"));
    // Raw orbit: up to a few thousand points, thinned evenly.
    let step = raw.len().div_ceil(2000).max(1);
    let thin: Vec<(f64, f64)> = raw.iter().step_by(step).copied().collect();
    polyline(s, &f, &thin, "trace");
    // Keyphasor marks: the orbit's point at each once-per-turn event of
    // each shaft (Bently's blank-bright dot; the rotor's phase in the orbit).
    let marks = keyphasor_marks(rec, report, a.t0, a.dt, m);
    for (i, (name, ks)) in marks.iter().enumerate() {
        let color = if i == 0 { "#d9480f" } else { "#2b8a3e" };
        for &k in ks {
            let (px, py) = (f.px(raw[k].0), f.py(raw[k].1));
            let _ = write!(
                s,
                "<circle cx=\"{px:.1}\" cy=\"{py:.1}\" r=\"3.5\" fill=\"{color}\" stroke=\"#fff\" \
                 class=\"kpm\"><title>keyphasor {}</title></circle>",
                escape(name)
            );
        }
    }
    for (i, (name, pts)) in ellipses.iter().enumerate() {
        let cls = if i == 0 { "trace2" } else { "trace3" };
        polyline(s, &f, pts, cls);
        let color = if i == 0 { "#d9480f" } else { "#2b8a3e" };
        let _ = write!(
            s,
            "<text x=\"{:.1}\" y=\"{:.1}\" class=\"legend\" fill=\"{color}\">1X {} filtered</text>",
            ML + 6.0,
            MT + 14.0 * (i as f64 + 2.0),
            escape(name)
        );
    }
    let _ = write!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" class=\"legend\">raw, first {REVOLUTIONS} rev. of the slower shaft (blue); \
         1X filtered</text><text x=\"{:.1}\" y=\"{:.1}\" class=\"legend\">dots: keyphasor events</text>",
        ML + 6.0,
        MT + 14.0,
        ML + 6.0,
        MT + 14.0 * (ellipses.len() as f64 + 2.0)
    );
    s.push_str("</svg>");

    // Full spectrum: forward whirl up, reverse whirl down.
    let full = full_spectrum(&x, &y, fs, Window::Hann).map_err(|e| e.to_string())?;
    // The full spectrum's lines sit at low orders: 12X of the fastest
    // shaft unless a range is asked for.
    let fmax = match opts.spectrum_max {
        SpectrumMax::AntiAlias => SpectrumMax::Orders(12.0),
        o => o,
    }
    .hz(report, fs);
    let kmax = full
        .freqs
        .iter()
        .position(|f| *f > fmax)
        .unwrap_or(full.freqs.len());
    let top = full.forward[1..kmax]
        .iter()
        .chain(&full.reverse[1..kmax])
        .copied()
        .fold(0.0f64, f64::max);
    let top = if top > 0.0 { 1.1 * top } else { 1.0 };
    let fw = W - side - 12.0;
    let f2 = Frame {
        x0: 0.0,
        x1: fmax,
        y0: -top,
        y1: top,
        w: fw.max(300.0) - ML - MR,
        h: side - ML - MR,
        log_y: false,
    };
    svg_open(
        s,
        fw.max(300.0),
        side - ML - MR + MT + MB,
        &format!("full spectrum {}", o.location),
    );
    axes(
        s,
        &f2,
        "frequency (Hz)",
        &format!("reverse (down) / forward (up), {unit} (circle radius)"),
    );
    let _ = write!(
        s,
        "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" class=\"zero\"/>",
        ML,
        f2.py(0.0),
        ML + f2.w,
        f2.py(0.0)
    );
    let fwd = decimate(
        &f2,
        full.freqs[1..kmax]
            .iter()
            .copied()
            .zip(full.forward[1..kmax].iter().copied()),
    );
    polyline(s, &f2, &fwd, "trace");
    let rev = decimate(
        &f2,
        full.freqs[1..kmax]
            .iter()
            .copied()
            .zip(full.reverse[1..kmax].iter().map(|v| -v)),
    );
    polyline(s, &f2, &rev, "rev");
    let _ = write!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" class=\"legend\">forward whirl (blue, up); reverse whirl (orange, down)</text>",
        ML + 6.0,
        MT + 14.0
    );
    s.push_str("</svg></div>");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup() {
        assert_eq!(
            escape("<a href=\"x\">&'"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
    }

    #[test]
    fn nice_ticks() {
        let (t, s) = ticks(0.0, 1000.0, 10);
        assert_eq!(s, 100.0);
        assert_eq!(t.len(), 11);
        assert_eq!(tick_label(2.5e-6, 5e-7, 2.5e-6), "2.5e-6");
        assert_eq!(tick_label(5e-7, 5e-7, 5e-7), "5e-7");
        assert_eq!(tick_label(5e-6, 5e-6, 1.5e-5), "5.0e-6");
        assert_eq!(tick_label(7.5e-7, 2.5e-7, 7.5e-7), "7.5e-7");
        assert_eq!(tick_label(200.0, 100.0, 1000.0), "200");
        assert_eq!(tick_label(0.25, 0.25, 1.0), "0.25");
    }

    #[test]
    fn decimation_bounds_points() {
        let f = Frame {
            x0: 0.0,
            x1: 1.0,
            y0: -1.0,
            y1: 1.0,
            w: 100.0,
            h: 100.0,
            log_y: false,
        };
        let pts = decimate(
            &f,
            (0..100_000).map(|k| {
                let x = k as f64 / 100_000.0;
                (x, (x * 5000.0).sin())
            }),
        );
        assert!(pts.len() <= 202, "{}", pts.len());
        let hi = pts.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        assert!(hi > 0.99);
    }
}

#[cfg(test)]
mod contents_tests {
    #[test]
    fn contents_link_every_section() {
        let page = format!(
            "<h1>t</h1>{}<h2>Diagnosis</h2><p>x</p><h2>Orbits</h2>",
            super::TOC_MARK
        );
        let out = super::with_contents(page);
        assert!(out.contains("<h2 id=\"s1\">Diagnosis</h2>"), "{out}");
        assert!(out.contains("<h2 id=\"s2\">Orbits</h2>"), "{out}");
        assert!(out.contains("<a href=\"#s1\">Diagnosis</a> &middot; <a href=\"#s2\">Orbits</a>"));
        assert!(!out.contains(super::TOC_MARK));
        // one section: no contents
        let one = super::with_contents(format!("{}<h2>A</h2>", super::TOC_MARK));
        assert_eq!(one, "<h2 id=\"s1\">A</h2>");
    }
}
