//! The interactive HTML page of a [`Report`] (`analyze --html OUT
//! --interactive`): per analysed channel the waveform and the amplitude
//! spectrum drawn by uPlot (zoom by drag, pan by shift+drag, reset), with a
//! harmonic cursor (f, 2f, 3f, ...) and a sideband cursor (f_c +- k df) on
//! the spectra whose readouts give each marker's line (frequency,
//! amplitude) and its ratio to every shaft speed of the report; then the
//! speeds and the diagnosis tables of the static page.
//!
//! Self-contained like [`super::html`]: uPlot 1.6.32 (MIT, vendored under
//! `assets/js/`, see its README.md) and the page's own script are inlined
//! with the data, a JSON document in a `<script type="application/json">`,
//! so the page works offline and makes no request. Each series holds at most
//! [`MAX_POINTS`] points (min/max decimation beyond that, every peak kept)
//! with 6 significant digits: the default simulated run's spectra (0.5 Hz
//! bins to 2.5 kHz) keep every bin, and its page is about 0.6 MB.

use super::html::{self, Frame, REVOLUTIONS, escape, spectrum_of};
use super::units::DisplayUnits;
use super::{Report, build};
use crate::recording::Recording;
use serde::Serialize;
use std::fmt::Write;

/// The vendored plotting library (see `assets/js/README.md`).
pub const UPLOT_VERSION: &str = "1.6.32";
const UPLOT_JS: &str = include_str!("../../assets/js/uPlot.iife.min.js");
const UPLOT_CSS: &str = include_str!("../../assets/js/uPlot.min.css");
const UPLOT_LICENSE: &str = include_str!("../../assets/js/uPlot.LICENSE");
/// The page's own script (plots, cursors, readouts).
const PAGE_JS: &str = include_str!("interactive.js");

/// At most this many points per plotted series (waveform or spectrum):
/// about 150 kB of JSON per series at most.
pub const MAX_POINTS: usize = 8192;

/// The page's CSS beside the static page's and uPlot's.
const PAGE_CSS: &str = "#controls{position:sticky;top:0;z-index:10;background:#f7f7f7;\
border:1px solid #ccc;padding:6px 10px;font-size:.9em;display:flex;flex-wrap:wrap;gap:6px 14px;align-items:center}\
#controls input[type=number]{width:7em}#status{font-size:.85em;color:#555;margin:4px 0}\
.plot{margin:6px 0}.ro{font-size:.85em}.ro caption{text-align:left;font-weight:bold;padding:2px 0}\
.uplot .u-title{font-size:14px}.help{color:#555;font-size:.85em}";

/// One plotted series: x and y of equal length.
#[derive(Debug, Serialize)]
struct Series {
    x: Vec<f64>,
    y: Vec<f64>,
    xlabel: String,
    ylabel: String,
}

/// A spectrum series with its bin spacing and frequency range.
#[derive(Debug, Serialize)]
struct SpectrumSeries {
    #[serde(flatten)]
    series: Series,
    /// Bin spacing of the analysed spectrum, Hz.
    df: f64,
    /// Top of the frequency range shown, Hz.
    fmax: f64,
}

#[derive(Debug, Serialize)]
struct ChannelData {
    name: String,
    unit: String,
    wave: Series,
    spec: SpectrumSeries,
}

#[derive(Debug, Serialize)]
struct ShaftData {
    name: String,
    label: String,
    hz: f64,
}

/// The JSON document the page's script reads.
#[derive(Debug, Serialize)]
struct PageData {
    max_points: usize,
    shafts: Vec<ShaftData>,
    channels: Vec<ChannelData>,
}

/// `v` to 6 significant digits (non-finite values become JSON `null`), so
/// the numbers in the page are short.
fn sig6(v: f64) -> f64 {
    if !v.is_finite() {
        return f64::NAN;
    }
    format!("{v:.5e}").parse().unwrap_or(v)
}

/// At most [`MAX_POINTS`] points of `pts` (ordered by x): all of them when
/// few enough, else a min/max pair per column of `MAX_POINTS / 2 - 1`
/// columns over the x range, which keeps every extreme.
fn bounded(pts: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    if pts.len() <= MAX_POINTS {
        return pts;
    }
    let (x0, x1) = match (pts.first(), pts.last()) {
        (Some(a), Some(b)) if b.0 > a.0 => (a.0, b.0),
        _ => return pts.into_iter().take(MAX_POINTS).collect(),
    };
    let f = Frame {
        x0,
        x1,
        y0: 0.0,
        y1: 1.0,
        // columns floor(ML + 0 ..= ML + w): w + 1 of them, 2 points each
        w: (MAX_POINTS / 2 - 1) as f64,
        h: 1.0,
        log_y: false,
    };
    html::decimate(&f, pts.into_iter())
}

fn series(pts: Vec<(f64, f64)>, xlabel: String, ylabel: String) -> Series {
    let pts = bounded(pts);
    Series {
        x: pts.iter().map(|p| sig6(p.0)).collect(),
        y: pts.iter().map(|p| sig6(p.1)).collect(),
        xlabel,
        ylabel,
    }
}

/// The JSON text for a `<script type="application/json">` element: `<`,
/// `>` and `&` escaped as JSON `\u` sequences (they can only occur inside
/// strings), so no channel name can close the element.
fn script_json<T: Serialize>(v: &T) -> Result<String, String> {
    let s = serde_json::to_string(v).map_err(|e| format!("page data: {e}"))?;
    Ok(s.replace('<', "\\u003c")
        .replace('>', "\\u003e")
        .replace('&', "\\u0026"))
}

/// Frequency range of the spectra: up to 12 times the fastest shaft or a
/// bit past the highest peak, within Nyquist (the plots zoom).
fn fmax_of(report: &Report, fs: f64) -> f64 {
    let fast = report.speeds.fastest_hz();
    let pk = report
        .channels
        .iter()
        .flat_map(|c| c.peaks.iter().map(|p| p.frequency_hz))
        .fold(0.0f64, f64::max);
    let want = (12.0 * fast).max(1.1 * pk);
    if want > 0.0 {
        want.min(0.5 * fs)
    } else {
        0.5 * fs
    }
}

/// The page data of every analysed channel.
fn page_data(report: &Report, rec: &Recording, units: &DisplayUnits) -> Result<PageData, String> {
    let slow_hz = report.speeds.slowest_hz();
    let mut channels = Vec::new();
    for c in &report.channels {
        let wf = rec
            .waveform_head(&c.name, build::TIME_DOMAIN_SAMPLES)
            .map_err(|e| format!("{}: {e}", c.name))?;
        if !(wf.dt > 0.0) || wf.values.is_empty() {
            return Err(format!("{}: no samples to plot", c.name));
        }
        let fs = 1.0 / wf.dt;
        let d = units.for_unit(&c.unit);
        let n_all = wf.values.len();
        let n = if slow_hz.is_finite() {
            ((REVOLUTIONS * fs / slow_hz).ceil() as usize).clamp(2, n_all.max(2))
        } else {
            n_all
        }
        .min(n_all);
        let wave = series(
            wf.values[..n]
                .iter()
                .enumerate()
                .map(|(k, y)| (k as f64 * wf.dt * 1e3, d.value(*y)))
                .collect(),
            format!("time from t0 = {:.3} s (ms)", wf.t0),
            format!("{} ({})", c.name, d.unit),
        );
        let own;
        let spec = match &c.spectrum_data {
            Some(sp) => sp,
            None => {
                own = spectrum_of(&wf.values, fs, c.spectrum.segment_len)
                    .map_err(|e| format!("{}: spectrum: {e}", c.name))?;
                &own
            }
        };
        let fmax = fmax_of(report, fs);
        let pts: Vec<(f64, f64)> = spec
            .freqs
            .iter()
            .copied()
            .zip(spec.values.iter().map(|v| d.line(*v)))
            .take_while(|(f, _)| *f <= fmax)
            .collect();
        channels.push(ChannelData {
            name: c.name.clone(),
            unit: d.line_unit(),
            wave,
            spec: SpectrumSeries {
                series: series(
                    pts,
                    "frequency (Hz)".into(),
                    format!("amplitude ({})", d.line_unit()),
                ),
                df: spec.df(),
                fmax,
            },
        });
    }
    Ok(PageData {
        max_points: MAX_POINTS,
        shafts: report
            .speeds
            .shafts
            .iter()
            .map(|s| ShaftData {
                name: s.name.clone(),
                label: s.label.clone(),
                hz: s.hz,
            })
            .collect(),
        channels,
    })
}

/// Renders the report and plots of `rec` as one interactive,
/// self-contained HTML page.
pub fn render_interactive(
    report: &Report,
    rec: &Recording,
    units: &DisplayUnits,
) -> Result<String, String> {
    let data = page_data(report, rec, units)?;
    let json = script_json(&data)?;
    let mut s = String::with_capacity(json.len() + UPLOT_JS.len() + (1 << 16));
    let title = format!("rotordaq analyze (interactive): {}", report.file);
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>{}</title><style>{}{UPLOT_CSS}{PAGE_CSS}</style></head><body>",
        escape(&title),
        html::CSS
    );
    let _ = write!(
        s,
        "<h1>{}</h1><nav><p><b>Contents:</b> <a href=\"#diagnosis\">Diagnosis</a> &middot; \
         <a href=\"#speeds\">Speeds used</a> &middot; <a href=\"#channels\">Channels</a>:",
        escape(&title)
    );
    for (i, c) in report.channels.iter().enumerate() {
        let _ = write!(s, " <a href=\"#ch-{i}\">{}</a>", escape(&c.name));
    }
    s.push_str("</p></nav>");
    if report.truncated {
        s.push_str("<p class=\"warn\">warning: truncated file: analysed as far as it goes</p>");
    }
    for w in &report.warnings {
        let _ = write!(s, "<p class=\"warn\">warning: {}</p>", escape(w));
    }
    s.push_str("<h2 id=\"diagnosis\">Diagnosis</h2>");
    html::diagnosis_table(&mut s, report);
    s.push_str("<h2 id=\"speeds\">Speeds used</h2>");
    html::speeds_table(&mut s, report);
    s.push_str(
        "<h2 id=\"channels\">Channels</h2>\
         <div id=\"controls\"><span><b>cursor</b> \
         <label><input type=\"radio\" name=\"mode\" value=\"none\"> none</label> \
         <label><input type=\"radio\" name=\"mode\" value=\"harmonic\"> harmonic</label> \
         <label><input type=\"radio\" name=\"mode\" value=\"sideband\"> sideband</label></span>\
         <label>harmonic f <input id=\"hf\" type=\"number\" step=\"any\" min=\"0\"> Hz</label>\
         <label>sideband f_c <input id=\"fc\" type=\"number\" step=\"any\" min=\"0\"> Hz</label>\
         <label>spacing df <input id=\"sd\" type=\"number\" step=\"any\" min=\"0\"> Hz</label>\
         <label>&plusmn;k <input id=\"sk\" type=\"number\" step=\"1\" min=\"1\" max=\"20\"></label>\
         <label><input id=\"logy\" type=\"checkbox\"> log amplitude</label>\
         <button id=\"reset\" type=\"button\">reset zoom</button></div>",
    );
    let _ = write!(
        s,
        "<p class=\"help\">Drag across a plot to zoom, shift+drag to pan, double-click or \
         &ldquo;reset zoom&rdquo; for the full range. Click a spectrum to place the harmonic \
         cursor there (on the highest point within 4 px) (markers at f, 2f, 3f, &hellip; up to the top of the range shown); in sideband mode a click places the \
         centre f_c and ctrl/alt+click sets the spacing df. Readouts: the largest point within \
         one bin of each marker. Links: <code>#harmonic=F</code>, \
         <code>#sideband=FC,DF[,K]</code>, <code>&amp;x=LO,HI</code> (spectrum range, Hz). Each series has at most {MAX_POINTS} points \
         (min/max decimated); waveforms show the first {REVOLUTIONS} revolutions of the slower \
         shaft.</p>\
         <div id=\"status\" data-ready=\"0\">The interactive plots need JavaScript.</div>"
    );
    for (i, c) in report.channels.iter().enumerate() {
        let _ = write!(
            s,
            "<section class=\"ch\" id=\"ch-{i}\"><h3>{} <small>({} at {}, {}, {} samples; Welch {} x {} \
             samples, df {:.3} Hz)</small></h3>\
             <div class=\"plot\" id=\"wave-{i}\"></div><div class=\"plot\" id=\"spec-{i}\"></div>\
             <div class=\"readout\" id=\"ro-{i}\"></div></section>",
            escape(&c.name),
            escape(&c.kind),
            escape(&c.location),
            escape(&c.unit),
            c.samples,
            c.spectrum.segments,
            c.spectrum.segment_len,
            c.spectrum.resolution_hz
        );
    }
    let _ = write!(
        s,
        "<script type=\"application/json\" id=\"report-data\">{json}</script>\
         <script>/* uPlot {UPLOT_VERSION}, vendored from npm (assets/js/README.md)\n{}*/\n{UPLOT_JS}\n</script>\
         <script>{PAGE_JS}</script></body></html>\n",
        UPLOT_LICENSE.replace("*/", "* /")
    );
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use sha2::{Digest, Sha256};

    fn hex(b: &[u8]) -> String {
        b.iter().map(|x| format!("{x:02x}")).collect()
    }

    #[test]
    fn data_json_cannot_close_its_script_and_round_trips() {
        let name = "a</script><script>alert(1)</script>&<!--";
        let d = PageData {
            max_points: MAX_POINTS,
            shafts: vec![ShaftData {
                name: "</SCRIPT>".into(),
                label: "X1".into(),
                hz: 70.0,
            }],
            channels: vec![ChannelData {
                name: name.into(),
                unit: "m".into(),
                wave: series(vec![(0.0, 1.0), (1.0, f64::NAN)], "t".into(), "y".into()),
                spec: SpectrumSeries {
                    series: series(vec![(0.0, 0.5)], "f".into(), "a".into()),
                    df: 0.5,
                    fmax: 1.0,
                },
            }],
        };
        let j = script_json(&d).unwrap();
        assert!(
            !j.contains('<') && !j.contains('>') && !j.contains('&'),
            "{j}"
        );
        let back: serde_json::Value = serde_json::from_str(&j).unwrap();
        assert_eq!(back["channels"][0]["name"], name);
        assert_eq!(back["shafts"][0]["name"], "</SCRIPT>");
        // a NaN sample is a gap (null), not invalid JSON
        assert!(back["channels"][0]["wave"]["y"][1].is_null());
        assert_eq!(back["channels"][0]["spec"]["df"], 0.5);
    }

    #[test]
    fn series_are_bounded_and_keep_their_extremes() {
        // 200 000 samples of a 1 Hz sine over 1 s with one spike
        let n = 200_000;
        let mut pts: Vec<(f64, f64)> = (0..n)
            .map(|k| {
                let t = k as f64 / n as f64;
                (t, (std::f64::consts::TAU * t).sin())
            })
            .collect();
        pts[123_457].1 = 7.5;
        let s = series(pts, "t".into(), "y".into());
        assert!(s.x.len() <= MAX_POINTS && s.x.len() == s.y.len());
        assert!(s.x.len() > MAX_POINTS / 2, "{}", s.x.len());
        assert_eq!(s.y.iter().copied().fold(f64::MIN, f64::max), 7.5);
        let lo = s.y.iter().copied().fold(f64::MAX, f64::min);
        assert!((lo + 1.0).abs() < 1e-6, "{lo}");
        assert!(s.x.windows(2).all(|w| w[0] <= w[1]));
        // short series pass unchanged (to 6 significant digits)
        let s = series(vec![(0.0, 1.0 / 3.0), (2.0, 2e-7)], "t".into(), "y".into());
        assert_eq!(s.y, vec![0.333333, 2e-7]);
    }

    /// The embedded library is the pinned file of `assets/js/README.md`.
    #[test]
    fn vendored_library_is_the_pinned_one() {
        let note = include_str!("../../assets/js/README.md");
        for (body, file) in [
            (UPLOT_JS, "uPlot.iife.min.js"),
            (UPLOT_CSS, "uPlot.min.css"),
        ] {
            let sum = hex(&Sha256::digest(body.as_bytes()));
            let row = note
                .lines()
                .find(|l| l.starts_with(&format!("| `{file}`")))
                .unwrap_or_else(|| panic!("no row for {file}"));
            assert!(row.contains(&sum), "{file}: sha256 {sum} not in {row}");
        }
        assert!(UPLOT_JS.starts_with(&format!(
            "/*! https://github.com/leeoniya/uPlot (v{UPLOT_VERSION}) */"
        )));
        assert!(note.contains(&format!("version **{UPLOT_VERSION}**")));
        assert!(UPLOT_LICENSE.contains("MIT License"));
        // nothing in the inlined code can end its <script> or <style>
        for body in [UPLOT_JS, PAGE_JS] {
            let lower = body.to_ascii_lowercase();
            assert!(!lower.contains("</script") && !lower.contains("<!--"));
        }
        assert!(!UPLOT_CSS.to_ascii_lowercase().contains("</style"));
    }
}
