//! The report of `rotordaq analyze` (serialised as JSON per
//! `schemas/report.schema.json`) and its terminal rendering. [`build`]
//! computes it from a [`crate::recording::Recording`].

pub mod bode;
pub mod build;
pub mod campbell;
pub mod cascade;
pub mod foxglove;
pub mod html;
pub mod interactive;
pub mod speeds;
pub mod subharmonic;
mod summary;
pub mod trend;
pub mod units;
pub mod vectors;
pub mod waterfall;

use crate::analysis::Spectrum;
use crate::diagnosis::Finding;
use serde::Serialize;
use std::fmt::Write;

pub use build::{
    AnalyzeOptions, SpeedOverride, analyze, parse_slow_roll, parse_speed_list, parse_speeds,
};

/// The whole analysis of one log: the report of `rotordaq analyze
/// FILE.mcap --json OUT` (report_version 1). Amplitudes are 0-pk in the
/// channel's unit; ratios are displacement-equivalent (acceleration order
/// n divided by n^2). Non-finite numbers are written as null. See
/// docs/diagnosis.md.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
#[schemars(title = "rotordaq.AnalyzeReport")]
pub struct Report {
    /// Report format version.
    #[schemars(extend("const" = 1))]
    pub report_version: u32,
    /// The analysed log's path.
    pub file: String,
    /// The file had no footer (cut or unfinished): analysed as far as it goes.
    pub truncated: bool,
    pub warnings: Vec<String>,
    pub speeds: SpeedsUsed,
    pub channels: Vec<ChannelReport>,
    pub orbits: Vec<OrbitReport>,
    pub diagnosis: Vec<Finding>,
    /// `--baseline FILE`: each channel's order lines against the same
    /// channel of a healthy recording (each at its own speeds); null
    /// without one.
    pub baseline: Option<BaselineReport>,
    /// Keyphasor-synchronous tests of period 2 and 3 per shaft and channel
    /// (docs/analysis.md); empty without keyphasor events.
    pub subharmonic_tests: Vec<subharmonic::SubharmonicTestReport>,
    /// Filtered vectors (docs/analysis.md, 'Filtered vectors'): per shaft
    /// with keyphasor events, channel and order (1X, 2X), the 0-pk
    /// amplitude and phase lag (deg from the keyphasor event to the next
    /// positive peak, in the order's cycle, [0, 360)) per block of
    /// revolutions, their complex mean, and the critical speeds of the Bode
    /// plot.
    pub vectors: Vec<vectors::VectorReport>,
    /// For a simulated run-up or coast-down: the critical speeds the log's
    /// own rig (rig and run metadata) predicts, as `rotordaq campbell`
    /// computes them, and each 1X Bode critical beside the nearest
    /// prediction of its shaft (within 15 %); null otherwise.
    pub model_criticals: Option<vectors::ModelCriticals>,
    /// Speed variation seen in the keyphasor events when it is large
    /// enough for the HTML report to draw a waterfall, else null.
    pub waterfall: Option<waterfall::SpeedVariation>,
    /// Rolling-element bearing assessment per location (docs/diagnosis.md,
    /// 'Bearing defects'): `assessed` where the log's rig metadata places a
    /// `[[bearing]]` and an accelerometer measures, else `not_assessed`
    /// with the reason.
    pub bearings: Vec<BearingReport>,
}

/// The bearing-defect rule at one location.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct BearingReport {
    pub location: String,
    /// `assessed` or `not_assessed`.
    #[schemars(extend("enum" = ["assessed", "not_assessed"]))]
    pub status: String,
    /// Why not assessed.
    pub reason: Option<String>,
    pub shaft: Option<String>,
    pub shaft_hz: Option<f64>,
    /// The bearing: plane/node, geometry (null when given as orders) and
    /// the defect orders bpfo, bpfi, bsf (ball spin), ftf of the shaft
    /// speed.
    pub bearing: Option<crate::diagnosis::BearingInfo>,
    /// Per accelerometer channel: band, kurtosis, defect lines.
    pub channels: Vec<BearingChannelReport>,
    /// Bearing faults declared here.
    pub faults: Vec<String>,
}

/// Envelope analysis of one channel at a bearing.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct BearingChannelReport {
    pub channel: String,
    pub band_hz: [f64; 2],
    pub sk_window: usize,
    pub spectral_kurtosis: f64,
    pub band_kurtosis: f64,
    pub resolution_hz: f64,
    /// Bin spacing of the fine envelope spectrum (the cage series), Hz.
    pub fine_resolution_hz: Option<f64>,
    /// Its Welch averages.
    pub fine_averages: Option<usize>,
    /// Defect lines: label (e.g. `BPFO`, `2xBPFO`, `2BSF`), expected and found Hz,
    /// dB over the local floor (the harmonics searched at 2x and 3x the
    /// fundamental found; FTF on the fine spectrum).
    pub lines: Vec<BearingLineReport>,
    /// Sidebands: +-1X around the BPFI lines, +-FTF around the 2BSF lines
    /// (e.g. `2xBPFI-1X`).
    pub sidebands: Vec<BearingLineReport>,
    /// Series that could not be measured, and why.
    pub notes: Vec<String>,
    /// The squared-envelope spectrum up to 5 x the highest defect line
    /// (HTML plot; not in the JSON).
    #[serde(skip)]
    pub spectrum: Vec<f64>,
}

/// One envelope line.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct BearingLineReport {
    pub label: String,
    pub expected_hz: f64,
    pub found_hz: f64,
    pub over_floor_db: f64,
}

impl BearingReport {
    pub(crate) fn not_assessed(location: &str, reason: &str) -> Self {
        BearingReport {
            location: location.into(),
            status: "not_assessed".into(),
            reason: Some(reason.into()),
            shaft: None,
            shaft_hz: None,
            bearing: None,
            channels: Vec::new(),
            faults: Vec::new(),
        }
    }

    pub(crate) fn assessed(
        location: &str,
        shaft: &str,
        shaft_hz: f64,
        b: &crate::diagnosis::BearingInfo,
        envs: &[(String, crate::analysis::envelope::EnvelopeAnalysis)],
        faults: Vec<String>,
        cfg: &crate::diagnosis::BearingConfig,
    ) -> Self {
        let o = &b.orders;
        let mut channels = Vec::new();
        for (name, e) in envs {
            let mut lines = Vec::new();
            let mut sidebands = Vec::new();
            let mut notes = Vec::new();
            let series = crate::diagnosis::bearing::measure_series(e, shaft_hz, o, cfg);
            for s in &series {
                for (h, l) in s.lines.iter().enumerate() {
                    lines.push(BearingLineReport {
                        label: s.line_label(h),
                        expected_hz: l.expected_hz,
                        found_hz: l.found_hz,
                        over_floor_db: l.over_floor_db,
                    });
                }
                for (label, l) in &s.sidebands {
                    sidebands.push(BearingLineReport {
                        label: label.clone(),
                        expected_hz: l.expected_hz,
                        found_hz: l.found_hz,
                        over_floor_db: l.over_floor_db,
                    });
                }
                notes.extend(s.not_measured.clone());
            }
            // BSF itself (odd BSF lines: a spall striking the two races
            // unequally), in its slip window: shown, not a rule.
            for h in 1..=3 {
                let f = h as f64 * o.bsf * shaft_hz;
                let mut l = crate::diagnosis::bearing::line_over_floor(&e.spectrum, e.df, f, cfg);
                if e.df > 2.0 * cfg.slip_tolerance * f {
                    l.over_floor_db = f64::NAN;
                    l.found_hz = f64::NAN;
                }
                lines.push(BearingLineReport {
                    label: if h == 1 {
                        "BSF".to_string()
                    } else {
                        format!("{h}xBSF")
                    },
                    expected_hz: l.expected_hz,
                    found_hz: l.found_hz,
                    over_floor_db: l.over_floor_db,
                });
            }
            let top = 5.0 * o.bpfi.max(2.0 * o.bsf).max(o.bpfo) * shaft_hz;
            let n = ((top / e.df).ceil() as usize + 1).min(e.spectrum.len());
            channels.push(BearingChannelReport {
                channel: name.clone(),
                band_hz: [e.band_hz.0, e.band_hz.1],
                sk_window: e.sk_window,
                spectral_kurtosis: e.sk,
                band_kurtosis: e.band_kurtosis,
                resolution_hz: e.df,
                fine_resolution_hz: e.fine.as_ref().map(|f| f.df),
                fine_averages: e.fine.as_ref().map(|f| f.averages),
                lines,
                sidebands,
                notes,
                spectrum: e.spectrum[..n].to_vec(),
            });
        }
        BearingReport {
            location: location.into(),
            status: "assessed".into(),
            reason: None,
            shaft: Some(shaft.into()),
            shaft_hz: Some(shaft_hz),
            bearing: Some(b.clone()),
            channels,
            faults,
        }
    }
}

/// The order lines of each channel against a healthy baseline recording
/// of the same machine (each log at its own shaft speeds).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct BaselineReport {
    pub file: String,
    /// The baseline's speeds.
    pub speeds: SpeedsUsed,
    /// The baseline's own diagnosis.
    pub diagnosis: Vec<Finding>,
    pub channels: Vec<BaselineChannel>,
    /// Channels of this log that the baseline lacks.
    pub missing: Vec<String>,
    /// Whether the baseline ran at the same speed and covers the same
    /// orders (a warning is added to the report when not).
    pub compatibility: String,
}

/// One channel against its baseline.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct BaselineChannel {
    pub channel: String,
    pub unit: String,
    pub lines: Vec<BaselineLine>,
}

/// One order line: current and baseline amplitude (0-pk, channel unit).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct BaselineLine {
    pub label: String,
    pub current: f64,
    pub baseline: f64,
    /// current / max(baseline, baseline noise floor).
    pub ratio: f64,
}

/// The shaft speeds the analysis used.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct SpeedsUsed {
    /// `keyphasor`, `command_line`, `metadata` or `estimated`.
    #[schemars(extend("enum" = ["keyphasor", "command_line", "metadata", "estimated"]))]
    pub source: String,
    /// Explanation (e.g. how an estimate was made).
    pub note: String,
    /// In label order: the first is X1, the second X2.
    pub shafts: Vec<ShaftSpeed>,
    /// Nominal speeds declared by the run metadata (`speeds_rpm`), rpm per
    /// shaft; empty when there are none or they were not needed.
    pub declared_rpm: std::collections::BTreeMap<String, f64>,
    /// The harmonic-family estimate from the data, when one was made.
    pub estimate: Option<SpeedEstimateReport>,
}

impl SpeedsUsed {
    /// The fastest shaft's speed, Hz (0 without shafts).
    pub fn fastest_hz(&self) -> f64 {
        self.shafts.iter().map(|s| s.hz).fold(0.0f64, f64::max)
    }

    /// The slowest positive shaft speed, Hz (infinite without one).
    pub fn slowest_hz(&self) -> f64 {
        self.shafts
            .iter()
            .map(|s| s.hz)
            .filter(|h| *h > 0.0)
            .fold(f64::INFINITY, f64::min)
    }
}

/// The data's 1X estimate and how far to trust it
/// (see [`crate::analysis::speed::SpeedEstimate`]).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct SpeedEstimateReport {
    pub hz: f64,
    pub rpm: f64,
    /// `whole range` or `within +-5 % of the declared speed`.
    pub search: String,
    /// `agreement * harmonics * margin` in 0..1 (see `definition`).
    pub confidence: f64,
    pub definition: String,
    /// `1 - R(runner-up) / R(estimate)` of the line-spacing score.
    pub margin: f64,
    pub runner_up_hz: Option<f64>,
    /// A non-synchronous tone with +-1X sidebands that scored better and
    /// was set aside, Hz.
    pub set_aside_hz: Option<f64>,
    pub harmonics_found: usize,
    pub channels_agreeing: usize,
    pub channels: usize,
}

/// One shaft's speed.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct ShaftSpeed {
    pub name: String,
    /// `X1`, `X2`, or `-` beyond the second shaft.
    #[schemars(extend("enum" = ["X1", "X2", "-"]))]
    pub label: String,
    pub rpm: f64,
    pub hz: f64,
}

/// Per-channel results.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct ChannelReport {
    pub name: String,
    /// Sensor kind from the `daq` metadata (`proximity`, `velocity`,
    /// `accelerometer`, ...), else guessed from the unit (`unknown` when
    /// it cannot be).
    pub kind: String,
    pub unit: String,
    /// `node N`, `pedestal NAME` or `channel NAME`.
    pub location: String,
    pub shaft: Option<String>,
    pub sample_rate_hz: f64,
    /// Samples in the record (all of them feed the spectrum and moments).
    pub samples: usize,
    /// The first samples, kept for orbits, the speed search and plots
    /// (all of them unless the record is longer than 2^20 samples,
    /// [`build::TIME_DOMAIN_SAMPLES`]).
    pub time_domain_samples: usize,
    pub spectrum: SpectrumInfo,
    pub peaks: Vec<PeakReport>,
    pub orders: Vec<OrderReport>,
    /// Orbit of the X-Y pair this channel belongs to.
    pub orbit: Option<OrbitReport>,
    pub waveform: WaveformReport,
    /// The averaged spectrum itself, over the whole record, for the HTML
    /// plots (not in the JSON, whose schema gives the peaks).
    #[serde(skip)]
    pub spectrum_data: Option<Spectrum>,
}

/// How the spectrum was made.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct SpectrumInfo {
    pub method: String,
    pub window: String,
    pub scaling: String,
    pub segment_len: usize,
    pub segments: usize,
    pub resolution_hz: f64,
    /// Median bin: the noise-floor estimate.
    pub noise_floor: f64,
    /// Band of the velocity shares, Hz (`lines.velocity_band_hz`, capped
    /// at 0.4 x the sample rate; 2 Hz from below 600 rpm).
    pub velocity_band_hz: [f64; 2],
    /// RMS velocity in that band, in the channel's unit turned into
    /// velocity (x omega for displacement, / omega for acceleration).
    pub velocity_band_rms: f64,
}

/// A spectral peak.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct PeakReport {
    pub frequency_hz: f64,
    pub amplitude: f64,
    /// E.g. `m 0-pk`.
    pub unit: String,
    /// The simplest label within the tolerance, or null.
    pub label: Option<String>,
    /// Every label within the tolerance.
    pub labels: Vec<String>,
}

/// Amplitude at an order of a shaft (or a combination line).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct OrderReport {
    /// `1X1`..`10X1`, `1/2X1`, `1/3X1`, `3/2X1`, `5/2X1`, likewise X2,
    /// `X2-X1`, `X1+X2`.
    pub label: String,
    /// Shaft, or null for combination lines.
    pub shaft: Option<String>,
    pub frequency_hz: f64,
    pub amplitude: f64,
    /// Amplitude over the same channel's 1X of that shaft, both in the
    /// channel's own quantity (not displacement-equivalent).
    pub ratio_to_1x: Option<f64>,
    /// Median of the spectrum within `lines.local_floor_halfwidth_bins` of
    /// the line, its own +-2 bins left out.
    pub local_floor: f64,
    /// Amplitude over the local floor, dB.
    pub over_local_floor_db: f64,
}

/// Waveform features (see docs/analysis.md).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct WaveformReport {
    pub mean: f64,
    pub rms: f64,
    pub peak_to_peak: f64,
    pub crest_factor: f64,
    pub skewness: f64,
    pub kurtosis: f64,
    pub positive_peak: f64,
    pub negative_peak: f64,
    pub peak_asymmetry: f64,
    pub plateau_share_low: f64,
    pub plateau_share_high: f64,
    /// max(t, 1/t) of the 0.1 % quantiles about the median
    /// ([`crate::analysis::tail_asymmetry`]), of the time-domain samples.
    pub tail_asymmetry: f64,
}

/// An X-Y probe pair's orbit.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct OrbitReport {
    pub location: String,
    pub x_channel: String,
    pub y_channel: String,
    pub angles_deg: [f64; 2],
    pub mean_x: f64,
    pub mean_y: f64,
    pub major: f64,
    pub minor: f64,
    pub inclination_deg: f64,
    /// minor / major of the unfiltered orbit.
    pub ratio: f64,
    /// 1X-filtered orbit of each shaft.
    pub filtered: Vec<FilteredOrbitReport>,
}

/// The orbit filtered at one shaft's 1X.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct FilteredOrbitReport {
    pub shaft: String,
    pub frequency_hz: f64,
    pub semi_major: f64,
    pub semi_minor: f64,
    pub ratio: f64,
    pub inclination_deg: f64,
    /// `forward`, `backward`, `linear`.
    #[schemars(extend("enum" = ["forward", "backward", "linear"]))]
    pub whirl: String,
}

fn fmt_amp(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        format!("{v}")
    } else {
        format!("{v:.3e}")
    }
}

impl Report {
    /// The terminal summary.
    pub fn render_text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "{}", self.file);
        for w in &self.warnings {
            let _ = writeln!(s, "  warning: {w}");
        }
        if self.truncated {
            let _ = writeln!(s, "  warning: truncated file: analysed as far as it goes");
        }
        let sp: Vec<String> = self
            .speeds
            .shafts
            .iter()
            .map(|x| format!("{}={:.1} rpm ({} {:.3} Hz)", x.name, x.rpm, x.label, x.hz))
            .collect();
        let _ = writeln!(
            s,
            "speeds used: {} (source: {}; {})",
            sp.join(", "),
            self.speeds.source,
            self.speeds.note
        );
        if let Some(e) = &self.speeds.estimate {
            let _ = writeln!(
                s,
                "speed estimate: {:.3} Hz ({:.1} rpm, {}), confidence {:.2} (margin {:.3}, {}/{} channels agree, {} harmonics)",
                e.hz,
                e.rpm,
                e.search,
                e.confidence,
                e.margin,
                e.channels_agreeing,
                e.channels,
                e.harmonics_found
            );
        }
        for c in &self.channels {
            let _ = writeln!(
                s,
                "\n{} [{} at {}, {}], Welch {} x {} samples, df {:.3} Hz",
                c.name,
                c.kind,
                c.location,
                c.unit,
                c.spectrum.segments,
                c.spectrum.segment_len,
                c.spectrum.resolution_hz
            );
            let _ = writeln!(s, "  {:>10}  {:>11}  label", "f (Hz)", "amplitude");
            for p in &c.peaks {
                let _ = writeln!(
                    s,
                    "  {:>10.3}  {:>11}  {}",
                    p.frequency_hz,
                    fmt_amp(p.amplitude),
                    p.labels.join(" = ")
                );
            }
            let ords: Vec<String> = c
                .orders
                .iter()
                .filter_map(|o| {
                    o.ratio_to_1x
                        .map(|r| format!("{} {:.3} ({:.1} dB)", o.label, r, o.over_local_floor_db))
                })
                .collect();
            let _ = writeln!(
                s,
                "  orders (ratio to 1X in the channel's own quantity; dB over the local floor): {}",
                ords.join(", ")
            );
            let w = &c.waveform;
            let _ = writeln!(
                s,
                "  waveform: rms {} pk-pk {} crest {:.2} skewness {:+.3} kurtosis {:.2} peak asymmetry {:.3} tail asymmetry {:.3} plateau low {:.3} high {:.3}",
                fmt_amp(w.rms),
                fmt_amp(w.peak_to_peak),
                w.crest_factor,
                w.skewness,
                w.kurtosis,
                w.peak_asymmetry,
                w.tail_asymmetry,
                w.plateau_share_low,
                w.plateau_share_high
            );
        }
        for o in &self.orbits {
            let _ = writeln!(
                s,
                "\norbit {} ({}/{}): major {} minor {} ratio {:.3} inclination {:.1} deg",
                o.location,
                o.x_channel,
                o.y_channel,
                fmt_amp(o.major),
                fmt_amp(o.minor),
                o.ratio,
                o.inclination_deg
            );
            for f in &o.filtered {
                let _ = writeln!(
                    s,
                    "  1X {} ({:.3} Hz): semi-major {} ratio {:.3} {}",
                    f.shaft,
                    f.frequency_hz,
                    fmt_amp(f.semi_major),
                    f.ratio,
                    f.whirl
                );
            }
        }
        if !self.bearings.is_empty() {
            let _ = writeln!(s, "\nbearings (envelope analysis)");
        }
        for b in &self.bearings {
            match &b.reason {
                Some(r) => {
                    let _ = writeln!(s, "  {:<34} not_assessed: {r}", b.location);
                }
                None => {
                    let o = b.bearing.as_ref().map(|x| x.orders);
                    let _ = writeln!(
                        s,
                        "  {:<34} assessed ({}{}); faults: {}",
                        b.location,
                        b.bearing.as_ref().map(|x| x.describe()).unwrap_or_default(),
                        o.map(|o| format!(
                            ", orders BPFO {:.4} BPFI {:.4} BSF {:.4} FTF {:.4}",
                            o.bpfo, o.bpfi, o.bsf, o.ftf
                        ))
                        .unwrap_or_default(),
                        if b.faults.is_empty() {
                            "none".to_string()
                        } else {
                            b.faults.join(", ")
                        }
                    );
                    for c in &b.channels {
                        let db: Vec<String> = c
                            .lines
                            .iter()
                            .filter(|l| {
                                ["FTF", "BPFO", "BPFI", "BSF", "2BSF"].contains(&l.label.as_str())
                            })
                            .map(|l| format!("{} {:.1}", l.label, l.over_floor_db))
                            .collect();
                        let _ = writeln!(
                            s,
                            "      {}: band {:.0}-{:.0} Hz (SK {:.2}, band kurtosis {:.2}), df {:.2} Hz; dB over local floor: {}",
                            c.channel,
                            c.band_hz[0],
                            c.band_hz[1],
                            c.spectral_kurtosis,
                            c.band_kurtosis,
                            c.resolution_hz,
                            db.join(", ")
                        );
                        let sb: Vec<String> = c
                            .sidebands
                            .iter()
                            .map(|l| format!("{} {:.1}", l.label, l.over_floor_db))
                            .collect();
                        if !sb.is_empty() {
                            let _ = writeln!(s, "        sidebands, dB: {}", sb.join(", "));
                        }
                        for n in &c.notes {
                            let _ = writeln!(s, "        not measured: {n}");
                        }
                    }
                }
            }
        }
        let _ = writeln!(s, "\ndiagnosis");
        let _ = writeln!(
            s,
            "  {:<34} {:<6} {:<19} {:<9} {:>6} {:>6}",
            "location", "shaft", "fault", "severity", "score", "conf"
        );
        for f in &self.diagnosis {
            let _ = writeln!(
                s,
                "  {:<34} {:<6} {:<19} {:<9} {:>6.2} {:>6.2}",
                f.location,
                f.shaft,
                f.fault,
                f.severity.as_deref().unwrap_or("-"),
                f.score,
                f.confidence
            );
            if let Some(n) = &f.note {
                let _ = writeln!(s, "      note: {n}");
            }
            for e in &f.evidence {
                let _ = writeln!(
                    s,
                    "      {:<64} {:>10.4} {} {:<8.4} {}{}",
                    e.signature,
                    e.measured,
                    e.comparison,
                    e.threshold,
                    if !e.measured.is_finite() {
                        "n/a"
                    } else if e.pass {
                        "pass"
                    } else {
                        "fail"
                    },
                    e.channel
                        .as_deref()
                        .map(|c| format!(" ({c})"))
                        .unwrap_or_default()
                );
            }
        }
        if !self.subharmonic_tests.is_empty() {
            let _ = writeln!(s, "\nsubharmonic tests (keyphasor-synchronous)");
            for t in &self.subharmonic_tests {
                let _ = writeln!(s, "  {}", t.text);
            }
        }
        if !self.vectors.is_empty() {
            let _ = writeln!(
                s,
                "\nfiltered vectors (0-pk, phase lag from the keyphasor to the positive peak, deg; \
                 delay removed)"
            );
            for v in &self.vectors {
                let speed = if vectors::is_transient(v) {
                    format!("{:.0}-{:.0} rpm", v.rpm_range[0], v.rpm_range[1])
                } else {
                    format!("{:.0} rpm", 0.5 * (v.rpm_range[0] + v.rpm_range[1]))
                };
                let _ = writeln!(
                    s,
                    "  {:<12} {:<4} {:>11.4e} {:<6} {:>6.1} deg  scatter {:>5.1} %  {} blocks, {}, delay {:.1} us ({})",
                    v.channel,
                    v.order,
                    v.amplitude,
                    v.unit,
                    v.phase_deg,
                    100.0 * v.scatter,
                    v.blocks.len(),
                    speed,
                    1e6 * v.delay_s,
                    v.delay_source
                );
                for c in &v.criticals {
                    let _ = writeln!(
                        s,
                        "      critical speed {:.0} rpm ({}): peak {:.4e} {}, half-power {:.0}-{:.0} rpm, \
                         amplification factor {:.1}, phase change {:.0} deg",
                        c.rpm,
                        v.shaft,
                        c.amplitude,
                        v.unit,
                        c.half_power_rpm[0],
                        c.half_power_rpm[1],
                        c.amplification_factor,
                        c.phase_change_deg
                    );
                }
            }
        }
        if let Some(m) = &self.model_criticals {
            let p: Vec<String> = m
                .predicted
                .iter()
                .map(|p| {
                    format!(
                        "1X {} {:.0} rpm (mode {}, {:.2} Hz)",
                        p.shaft, p.rpm, p.mode, p.frequency_hz
                    )
                })
                .collect();
            let _ = writeln!(
                s,
                "\ncritical speeds of the log's rig (Campbell diagram, {} {:.0}-{:.0} rpm): {}",
                m.swept_shaft,
                m.swept_rpm[0],
                m.swept_rpm[1],
                if p.is_empty() {
                    "none in range".to_string()
                } else {
                    p.join(", ")
                }
            );
            for c in &m.comparisons {
                let _ = writeln!(
                    s,
                    "  {:<12} {:<4} Bode {:.0} rpm, model {:.0} rpm ({:+.2} %)",
                    c.channel, c.order, c.bode_rpm, c.model_rpm, c.deviation_pct
                );
            }
        }
        if let Some(w) = &self.waterfall {
            let r: Vec<String> = w
                .shafts
                .iter()
                .map(|x| format!("{} {:.0}-{:.0} rpm", x.shaft, x.min_rpm, x.max_rpm))
                .collect();
            let _ = writeln!(
                s,
                "\nspeed varies ({}): the HTML report has a waterfall",
                r.join(", ")
            );
        }
        if let Some(b) = &self.baseline {
            let _ = writeln!(s, "\nagainst baseline {} (its diagnosis: {}):", b.file, {
                let f: Vec<String> = b
                    .diagnosis
                    .iter()
                    .map(|d| format!("{} {}", d.location, d.fault))
                    .collect();
                f.join(", ")
            });
            let _ = writeln!(s, "  {}", b.compatibility);
            for c in &b.channels {
                let grown: Vec<String> = c
                    .lines
                    .iter()
                    .filter(|l| l.ratio.is_finite())
                    .map(|l| format!("{} x{:.2}", l.label, l.ratio))
                    .collect();
                let _ = writeln!(s, "  {:<10} {}", c.channel, grown.join(", "));
            }
            if !b.missing.is_empty() {
                let _ = writeln!(s, "  not in the baseline: {}", b.missing.join(", "));
            }
        }
        s
    }
}
