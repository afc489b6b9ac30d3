//! From a recording to a [`Report`]: speeds, spectra, peaks, orders,
//! waveform features, orbits, then the rules of [`crate::diagnosis`].

use super::*;
use crate::analysis::envelope::envelope_analysis;
use crate::analysis::{
    Average, Detrend, FftPrecision, PeakOptions, ProbePair, Scaling, Spectrum, WaveformStream,
    WelchOptions, WelchOutput, WelchStream, Window, filtered_orbit, find_peaks, label_peak,
    orbit_stats, tail_asymmetry, waveform_features,
};
use crate::diagnosis::bearing::{BearingInput, diagnose_bearing};
use crate::diagnosis::{
    BearingInfo, ChannelOrders, DiagnosisConfig, LocationInput, OrderLine, Quantity, diagnose,
};
use crate::recording::{Block, Recording};
use serde_json::Value;
use std::collections::BTreeMap;

/// A `--speed` entry: shaft and rpm.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedOverride {
    pub shaft: String,
    pub rpm: f64,
}

/// Parses `inner=4200rpm,outer=5400rpm` (units `rpm` (default) or `hz`):
/// the `--speed` syntax of every command, given once as a comma list or
/// repeated. Speeds must be positive (a log is analysed at running speed).
pub fn parse_speeds(text: &str) -> Result<Vec<SpeedOverride>, String> {
    parse_speed_list(text, false)
}

/// [`parse_speeds`], also taking `SHAFT=0` when `allow_zero` (the model
/// commands: a shaft at rest).
pub fn parse_speed_list(text: &str, allow_zero: bool) -> Result<Vec<SpeedOverride>, String> {
    let mut out = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (name, val) = part
            .split_once('=')
            .ok_or_else(|| format!("--speed `{part}`: expected SHAFT=RPM, e.g. inner=4200rpm"))?;
        let v = val.trim().to_ascii_lowercase();
        let (num, factor) = if let Some(n) = v.strip_suffix("rpm") {
            (n, 1.0)
        } else if let Some(n) = v.strip_suffix("hz") {
            (n, 60.0)
        } else {
            (v.as_str(), 1.0)
        };
        let x: f64 = num.trim().parse().map_err(|_| {
            format!("--speed `{part}`: `{val}` is not a speed (e.g. 4200rpm, 70hz)")
        })?;
        let ok = x.is_finite() && (x > 0.0 || (allow_zero && x == 0.0));
        if !ok {
            let what = if allow_zero {
                "zero or positive"
            } else {
                "positive"
            };
            return Err(format!("--speed `{part}`: the speed must be {what}"));
        }
        out.push(SpeedOverride {
            shaft: name.trim().to_string(),
            rpm: x * factor,
        });
    }
    Ok(out)
}

/// What to analyse.
#[derive(Debug, Clone, Default)]
pub struct AnalyzeOptions {
    /// Only these channels (all analog channels if empty).
    pub channels: Vec<String>,
    /// Speeds used when the log has no keyphasor events.
    pub speeds: Vec<SpeedOverride>,
    pub config: DiagnosisConfig,
    /// The report of a healthy recording of the same machine: each channel
    /// is compared with the baseline's channel of the same name.
    pub baseline: Option<Box<Report>>,
    /// Threads of the streaming pass (spectra and waveform statistics of
    /// the channels split among them, and the log's decompression): 0 for
    /// every core, 1 for none besides the caller's. The report does not
    /// depend on it (each channel sees the same blocks in the same order).
    pub threads: usize,
    /// Slow-roll speed range (rpm of each vector's shaft): its mean 1X and
    /// 2X vectors are subtracted from the filtered vectors.
    pub slow_roll: Option<(f64, f64)>,
}

/// Parses a slow-roll range `LO-HI` (rpm, `0 <= LO < HI`), e.g. `300-600`.
pub fn parse_slow_roll(text: &str) -> Result<(f64, f64), String> {
    let bad =
        || format!("--slow-roll `{text}`: expected LO-HI in rpm with 0 <= LO < HI, e.g. 300-600");
    let (a, b) = text.trim().split_once('-').ok_or_else(bad)?;
    let lo: f64 = a
        .trim()
        .trim_end_matches("rpm")
        .trim()
        .parse()
        .map_err(|_| bad())?;
    let hi: f64 = b
        .trim()
        .trim_end_matches("rpm")
        .trim()
        .parse()
        .map_err(|_| bad())?;
    if !(lo >= 0.0 && hi > lo && hi.is_finite()) {
        return Err(bad());
    }
    Ok((lo, hi))
}

/// A channel description from the `daq` metadata.
#[derive(Debug, Clone, Default)]
pub(crate) struct ChannelMeta {
    kind: String,
    node: Option<i64>,
    pedestal: Option<String>,
    shaft: Option<String>,
    angle_deg: f64,
    /// Stated delay of the samples behind the motion, s (`filter_delay -
    /// sample_delay`).
    delay: Option<f64>,
    /// DC-coupled input (the gap voltage, so the shaft position, kept).
    pub(crate) dc: bool,
}

/// The `daq` metadata's channel table, by channel name (empty for logs
/// without one).
pub(crate) fn channel_meta(rec: &Recording) -> BTreeMap<String, ChannelMeta> {
    let mut out = BTreeMap::new();
    let Some(text) = rec.metadata.get("daq").and_then(|d| d.get("channels")) else {
        return out;
    };
    let Ok(Value::Array(list)) = serde_json::from_str::<Value>(text) else {
        return out;
    };
    for c in list {
        let Some(name) = c.get("name").and_then(Value::as_str) else {
            continue;
        };
        out.insert(
            name.to_string(),
            ChannelMeta {
                kind: c
                    .get("kind")
                    .and_then(Value::as_str)
                    .unwrap_or("unknown")
                    .to_string(),
                node: c.get("node").and_then(Value::as_i64),
                pedestal: c.get("pedestal").and_then(Value::as_str).map(String::from),
                shaft: c.get("shaft").and_then(Value::as_str).map(String::from),
                angle_deg: c.get("angle_deg").and_then(Value::as_f64).unwrap_or(0.0),
                delay: c
                    .get("filter_delay")
                    .and_then(Value::as_f64)
                    .map(|f| f - c.get("sample_delay").and_then(Value::as_f64).unwrap_or(0.0))
                    .filter(|d| d.is_finite()),
                dc: c.get("coupling").and_then(Value::as_str) == Some("dc"),
            },
        );
    }
    out
}

/// Guesses the kind of a channel without metadata from its unit.
fn kind_from_unit(unit: &str) -> &'static str {
    match unit {
        "m" | "mm" | "um" | "mil" => "proximity",
        "m/s" | "mm/s" | "in/s" => "velocity",
        "m/s^2" | "g" => "accelerometer",
        _ => "unknown",
    }
}

fn location_of(name: &str, m: &ChannelMeta) -> String {
    if let Some(n) = m.node {
        format!("node {n}")
    } else if let Some(p) = &m.pedestal {
        format!("pedestal {p}")
    } else {
        format!("channel {name}")
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Shaft order: `inner` first, then by name.
fn shaft_order(a: &str, b: &str) -> std::cmp::Ordering {
    (a != "inner", a).cmp(&(b != "inner", b))
}

fn speeds_from_keyphasors(rec: &Recording) -> BTreeMap<String, f64> {
    let mut out = BTreeMap::new();
    for (shaft, events) in rec.keyphasor_events() {
        let mut v: Vec<f64> = events
            .iter()
            .map(|e| e.speed_rpm)
            .filter(|x| x.is_finite() && *x > 0.0)
            .collect();
        if !v.is_empty() {
            out.insert(shaft.to_string(), median(&mut v));
        }
    }
    out
}

/// The bearings of the `rig` metadata (`bearings`, written by the import).
fn bearings_from_metadata(rec: &Recording) -> Vec<BearingInfo> {
    rec.metadata
        .get("rig")
        .and_then(|r| r.get("bearings"))
        .and_then(|t| serde_json::from_str(t).ok())
        .unwrap_or_default()
}

fn speeds_from_metadata(rec: &Recording) -> BTreeMap<String, f64> {
    rec.metadata
        .get("run")
        .and_then(|r| r.get("speeds_rpm"))
        .and_then(|t| serde_json::from_str::<BTreeMap<String, f64>>(t).ok())
        .map(|m| m.into_iter().filter(|(_, v)| *v > 0.0).collect())
        .unwrap_or_default()
}

/// The Welch amplitude stream per the config for a record of `len`
/// samples: segment `fs / target_resolution_hz`, capped by the length.
fn welch_stream(fs: f64, len: usize, cfg: &DiagnosisConfig) -> Result<WelchStream, String> {
    let want = (fs / cfg.spectrum.target_resolution_hz).round() as usize;
    let n = want.min(len).max(8);
    let overlap = ((n as f64 * cfg.spectrum.overlap).round() as usize).min(n - 1);
    let o = WelchOptions {
        window: Window::Hann,
        segment_len: n,
        overlap,
        detrend: Detrend::Constant,
        average: Average::Linear,
    };
    // f32 FFT: twice as fast, within 1e-4 of the f64 spectrum (see
    // `FftPrecision::F32`).
    WelchStream::with_precision(
        fs,
        &o,
        WelchOutput::Amplitude(Scaling::Peak),
        FftPrecision::F32,
    )
    .map_err(|e| e.to_string())
}

/// Samples per channel kept in memory for the time-domain analyses
/// (orbits, speed search, plots): the first 2^20 (41 s at 25.6 kS/s).
pub const TIME_DOMAIN_SAMPLES: usize = 1 << 20;

/// Per-channel state of the streaming pass.
struct ChannelStream {
    welch: WelchStream,
    shape: WaveformStream,
    head: Vec<f64>,
    /// The head reached TIME_DOMAIN_SAMPLES (it may have been sent away).
    head_done: bool,
    /// Where the full head goes, with the channel's index (the speed
    /// search started during the pass; it hands the head back).
    head_out: Option<(usize, HeadSender)>,
}

/// Hands a full head (channel index, samples) to the speed search.
type HeadSender = std::sync::mpsc::Sender<(usize, Vec<f64>)>;

impl ChannelStream {
    /// Takes one block: the time-domain head, the Welch segments and the
    /// waveform statistics. 16-bit codes give exact code counts instead of
    /// the value histogram, and a code ring (a quarter of the bytes) for
    /// the Welch segments; values only for the head.
    fn push(&mut self, b: &Block<'_>) {
        if !self.head_done {
            let k = b.len().min(TIME_DOMAIN_SAMPLES - self.head.len());
            b.values_into(0..k, &mut self.head);
            if self.head.len() == TIME_DOMAIN_SAMPLES {
                self.head_done = true;
                if let Some((i, tx)) = self.head_out.take() {
                    // A search gone (it failed) takes nothing: keep it.
                    if let Err(back) = tx.send((i, std::mem::take(&mut self.head))) {
                        self.head = back.0.1;
                    }
                }
            }
        }
        match b.codes {
            Some(c) => {
                self.welch.push_codes(c, b.scale, b.offset);
                self.shape.push_codes(c, b.scale, b.offset);
            }
            None => {
                let v = b.float_values().unwrap_or_default();
                self.welch.push(v);
                self.shape.push(v);
            }
        }
    }
}

/// The streaming pass on `threads` workers
/// ([`Recording::stream_blocks_split`]): channel `i` goes to worker
/// `i % threads`, which also decompresses its share of the chunks, so each
/// channel's stream gets its blocks in the same order as in one thread.
fn stream_parallel(
    rec: &Recording,
    names: &[&str],
    streams: &mut [ChannelStream],
    threads: usize,
) -> Result<(), crate::recording::RecordingError> {
    // Worker `w` owns channels w, w + threads, ...: channel i is its
    // (i / threads)-th.
    let mut owned: Vec<Vec<&mut ChannelStream>> = (0..threads).map(|_| Vec::new()).collect();
    for (i, s) in streams.iter_mut().enumerate() {
        owned[i % threads].push(s);
    }
    let sinks: Vec<_> = owned
        .into_iter()
        .map(|mut mine| {
            move |i: usize, b: Block<'_>| {
                mine[i / threads].push(&b);
                true
            }
        })
        .collect();
    rec.stream_blocks_split(names, sinks)
}

/// Amplitude of a tone near `f`: the largest bin within one bin of `f`,
/// refined by the window model if it is a local maximum; otherwise the
/// spectrum interpolated linearly at `f` (a noise reading).
pub fn amplitude_at(spec: &Spectrum, f: f64) -> f64 {
    let v = &spec.values;
    let df = spec.df();
    if !(df > 0.0) || v.len() < 3 || !(f > 0.0) {
        return f64::NAN;
    }
    let pos = f / df;
    if pos >= (v.len() - 1) as f64 {
        return f64::NAN;
    }
    let k0 = pos.round() as usize;
    let lo = k0.saturating_sub(1).max(1);
    let hi = (k0 + 1).min(v.len() - 2);
    let mut k = lo;
    for j in lo..=hi {
        if v[j] > v[k] {
            k = j;
        }
    }
    let top = v[k];
    if top > 0.0 && top >= v[k - 1] && top >= v[k + 1] {
        let r = v[k - 1].max(v[k + 1]) / top;
        let w = spec.window;
        // Offset delta in [0, 0.5] with W(1 - delta) / W(delta) = r.
        let g = |d: f64| w.response(1.0 - d) / w.response(d);
        let (mut a, mut b) = (0.0, 0.5);
        if r <= g(0.0) {
            b = 0.0;
        } else {
            for _ in 0..60 {
                let m = 0.5 * (a + b);
                if g(m) < r {
                    a = m;
                } else {
                    b = m;
                }
            }
        }
        return top / w.response(0.5 * (a + b));
    }
    let i = pos.floor() as usize;
    let t = pos - i as f64;
    v[i] * (1.0 - t) + v[i + 1] * t
}

struct Analysed {
    report: ChannelReport,
    meta: ChannelMeta,
    values: Vec<f64>,
    fs: f64,
}

/// Analyses a recording.
pub fn analyze(rec: &Recording, opts: &AnalyzeOptions) -> Result<Report, String> {
    let file = rec.path.display().to_string();
    let cfg = &opts.config;
    if rec.waveforms.is_empty() {
        return Err(format!("{file}: no waveform channels to analyse"));
    }
    for c in &opts.channels {
        if !rec.waveforms.iter().any(|w| &w.name == c) {
            let names: Vec<&str> = rec.waveforms.iter().map(|w| w.name.as_str()).collect();
            return Err(format!(
                "{file}: no channel `{c}` (channels: {})",
                names.join(", ")
            ));
        }
    }
    let metas = channel_meta(rec);
    let mut warnings = rec.warnings.clone();

    // Select analog channels.
    let mut selected = Vec::new();
    for w in &rec.waveforms {
        if !opts.channels.is_empty() && !opts.channels.contains(&w.name) {
            continue;
        }
        let mut meta = metas.get(&w.name).cloned().unwrap_or_default();
        if meta.kind.is_empty() {
            meta.kind = kind_from_unit(&w.unit).into();
        }
        if Quantity::from_kind(&meta.kind).is_none() {
            continue;
        }
        if w.samples < 64 {
            warnings.push(format!("{}: only {} samples, skipped", w.name, w.samples));
            continue;
        }
        selected.push((w.clone(), meta));
    }
    if selected.is_empty() {
        let list: Vec<String> = rec
            .waveforms
            .iter()
            .map(|w| {
                let k = metas.get(&w.name).map(|m| m.kind.as_str()).unwrap_or("");
                format!(
                    "{} ({}, {})",
                    w.name,
                    if k.is_empty() { "no kind" } else { k },
                    w.unit
                )
            })
            .collect();
        return Err(format!(
            "{file}: no proximity, velocity or accelerometer waveform channels to analyse \
             (channels: {}); a log imported without a mapping has generic channels: import it \
             again with `--kind accelerometer --unit m/s^2` (or proximity, velocity), or with a \
             mapping that gives each channel its kind (`--map`, docs/import.md)",
            list.join(", ")
        ));
    }

    // One streaming pass over the log: Welch spectra and waveform moments
    // of the whole record, and the first TIME_DOMAIN_SAMPLES samples kept
    // for orbits, the speed search and plots.
    let mut streams = Vec::with_capacity(selected.len());
    for (w, _) in &selected {
        let fs = w.sample_rate();
        streams.push(ChannelStream {
            welch: welch_stream(fs, w.samples as usize, cfg)?,
            shape: WaveformStream::new(None),
            head: Vec::with_capacity((w.samples as usize).min(TIME_DOMAIN_SAMPLES)),
            head_done: false,
            head_out: None,
        });
    }
    let names: Vec<&str> = selected.iter().map(|(w, _)| w.name.as_str()).collect();
    let threads = match opts.threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    };
    let workers = threads.min(streams.len());
    // Speeds (see `super::speeds`): the harmonic-family search runs over
    // the proximity probes when there are any, else over all channels, and
    // reads only their heads. With workers it starts on a thread of its
    // own once those heads are full (the first 41 s of the log), during
    // the rest of the pass; a full head is a channel the pass keeps
    // (>= 64 samples), so the search sees the same channels and samples as
    // after the pass. When a head stays short the search runs after it.
    let search_on: Vec<usize> = {
        let prox: Vec<usize> = (0..selected.len())
            .filter(|&i| selected[i].1.kind == "proximity")
            .collect();
        if prox.is_empty() {
            (0..selected.len()).collect()
        } else {
            prox
        }
    };
    let (kp, md) = (speeds_from_keyphasors(rec), speeds_from_metadata(rec));
    let (head_tx, head_rx) = std::sync::mpsc::channel::<(usize, Vec<f64>)>();
    if workers > 1 {
        for &i in &search_on {
            streams[i].head_out = Some((i, head_tx.clone()));
        }
    }
    drop(head_tx);
    let (sel, nms, on, file_name) = (&selected, &names, &search_on, &file);
    let (kp_early, md_early) = (kp.clone(), md.clone());
    let early_search = move || {
        let mut heads: Vec<(usize, Vec<f64>)> = Vec::with_capacity(on.len());
        while heads.len() < on.len() {
            match head_rx.recv() {
                Ok(h) => heads.push(h),
                // The pass ended with a head short.
                Err(_) => return (heads, None),
            }
        }
        heads.sort_by_key(|h| h.0);
        let chans: Vec<(&[f64], f64)> = heads
            .iter()
            .map(|(i, h)| (h.as_slice(), sel[*i].0.sample_rate()))
            .collect();
        let used_names: Vec<&str> = heads.iter().map(|(i, _)| nms[*i]).collect();
        let mut said = Vec::new();
        let r = super::speeds::resolve(
            file_name,
            kp_early,
            md_early,
            &opts.speeds,
            &chans,
            &used_names,
            sel[on[0]].1.shaft.clone().unwrap_or_else(|| "shaft".into()),
            &mut said,
            threads.max(1),
        );
        (heads, Some((r, said)))
    };
    let (streamed, early) = std::thread::scope(|scope| {
        let early = (workers > 1).then(|| scope.spawn(early_search));
        let streamed = if workers <= 1 {
            rec.stream_blocks(&names, |i, b| {
                streams[i].push(&b);
                true
            })
        } else {
            stream_parallel(rec, &names, &mut streams, workers)
        };
        // No more heads: a search still waiting gives up.
        for s in streams.iter_mut() {
            s.head_out = None;
        }
        let early = early.map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)));
        (streamed, early)
    });
    let mut early_resolved = None;
    if let Some((heads, r)) = early {
        for (i, h) in heads {
            streams[i].head = h;
        }
        early_resolved = r;
    }
    if let Err(e) = streamed {
        // A chunk indexed from the summary without being checked is
        // damaged: read the log again chunk by chunk, which skips it with
        // a warning, and analyse what is left.
        if let Some(again) = rec.rescan_after_failure() {
            return analyze(&again.map_err(|e| e.to_string())?, opts);
        }
        return Err(e.to_string());
    }
    let mut loaded = Vec::new();
    for ((w, meta), s) in selected.into_iter().zip(streams) {
        if s.welch.samples() < 64 {
            warnings.push(format!(
                "{}: only {} samples decoded, skipped",
                w.name,
                s.welch.samples()
            ));
            continue;
        }
        loaded.push((w, meta, s));
    }
    if loaded.is_empty() {
        return Err(format!("{file}: no waveform samples could be decoded"));
    }

    let resolved = match early_resolved {
        Some((r, said)) => {
            warnings.extend(said);
            r?
        }
        None => {
            let prox: Vec<_> = loaded
                .iter()
                .filter(|(_, m, _)| m.kind == "proximity")
                .collect();
            let used: Vec<_> = if prox.is_empty() {
                loaded.iter().collect()
            } else {
                prox
            };
            let chans: Vec<(&[f64], f64)> = used
                .iter()
                .map(|(w, _, s)| (s.head.as_slice(), w.sample_rate()))
                .collect();
            let used_names: Vec<&str> = used.iter().map(|(w, _, _)| w.name.as_str()).collect();
            super::speeds::resolve(
                &file,
                kp,
                md,
                &opts.speeds,
                &chans,
                &used_names,
                used[0].1.shaft.clone().unwrap_or_else(|| "shaft".into()),
                &mut warnings,
                threads.max(1),
            )?
        }
    };
    let mut speeds = resolved.speeds;
    if !speeds.values().any(|v| v.is_finite() && *v > 0.0) {
        return Err(format!("{file}: no usable shaft speed"));
    }
    speeds.retain(|_, v| v.is_finite() && *v > 0.0);
    let mut names: Vec<String> = speeds.keys().cloned().collect();
    names.sort_by(|a, b| shaft_order(a, b));
    let shafts: Vec<ShaftSpeed> = names
        .iter()
        .enumerate()
        .map(|(i, n)| ShaftSpeed {
            name: n.clone(),
            label: match i {
                0 => "X1".into(),
                1 => "X2".into(),
                _ => "-".into(),
            },
            rpm: speeds[n],
            hz: speeds[n] / 60.0,
        })
        .collect();
    let x1 = shafts[0].hz;
    let x2 = shafts.get(1).map(|s| s.hz);

    // Per channel (independent: in parallel, in channel order).
    let per_channel = |(info, meta, stream): (
        crate::recording::WaveformInfo,
        ChannelMeta,
        ChannelStream,
    )|
     -> Result<Analysed, String> {
        let fs = info.sample_rate();
        let total = stream.welch.samples();
        let segs = stream.welch.segments();
        let seg = stream.welch.segment_len();
        let spec = stream
            .welch
            .finish()
            .map_err(|e| format!("{}: {e}", info.name))?;
        let head = stream.head;
        let df = spec.df();
        let floor = median(&mut spec.values.clone());
        let unit = format!("{} {}", info.unit, spec.unit_suffix);
        let peaks = find_peaks(
            &spec,
            &PeakOptions {
                min_abs: None,
                min_rel_to_max: Some(cfg.spectrum.min_rel_to_max),
                min_over_median: Some(cfg.spectrum.min_over_median),
                max_peaks: Some(cfg.spectrum.max_peaks + 4),
                ..PeakOptions::default()
            },
        )
        .into_iter()
        .filter(|p| p.frequency_hz >= cfg.spectrum.min_frequency_hz)
        .map(|p| {
            let labels: Vec<String> = label_peak(
                p.frequency_hz,
                x1,
                x2,
                cfg.spectrum.label_tolerance_bins * df,
            )
            .into_iter()
            .map(|l| l.name)
            .collect();
            PeakReport {
                frequency_hz: p.frequency_hz,
                amplitude: p.amplitude,
                unit: unit.clone(),
                label: labels.first().cloned(),
                labels,
            }
        })
        .take(cfg.spectrum.max_peaks)
        .collect();
        let hw = cfg.lines.local_floor_halfwidth_bins;
        let mut orders = Vec::new();
        let mut omap = BTreeMap::new();
        for (si, s) in shafts.iter().take(2).enumerate() {
            let a1 = amplitude_at(&spec, s.hz);
            for (name, k) in ORDERS {
                let f = k * s.hz;
                let a = amplitude_at(&spec, f);
                let fl = local_floor(&spec, f, hw);
                let label = format!("{name}{}", si + 1);
                omap.insert(label.clone(), a);
                orders.push(OrderReport {
                    label,
                    shaft: Some(s.name.clone()),
                    frequency_hz: f,
                    amplitude: a,
                    ratio_to_1x: Some(a / a1),
                    local_floor: fl,
                    over_local_floor_db: 20.0 * (a / fl).log10(),
                });
            }
        }
        if let Some(x2) = x2 {
            let a1 = omap["1X1"];
            for (label, f) in [("X2-X1", (x2 - x1).abs()), ("X1+X2", x1 + x2)] {
                let a = amplitude_at(&spec, f);
                let fl = local_floor(&spec, f, hw);
                omap.insert(label.into(), a);
                orders.push(OrderReport {
                    label: label.into(),
                    shaft: None,
                    frequency_hz: f,
                    amplitude: a,
                    ratio_to_1x: Some(a / a1),
                    local_floor: fl,
                    over_local_floor_db: 20.0 * (a / fl).log10(),
                });
            }
        }
        let band = velocity_band(cfg, fs, shafts[0].rpm);
        let quantity = Quantity::from_kind(&meta.kind).unwrap_or(Quantity::Acceleration);
        let band_rms = band_velocity_ms(&spec, quantity, band).sqrt();
        // Exact features when the whole record is in memory, else the
        // streamed ones (exact moments; plateau shares exact for 16-bit
        // codes, from the value histogram otherwise).
        let wfx = if head.len() == total {
            waveform_features(&head, None)
        } else {
            stream.shape.finish()
        }
        .map_err(|e| e.to_string())?;
        let report = ChannelReport {
            name: info.name.clone(),
            kind: meta.kind.clone(),
            unit: info.unit.clone(),
            location: location_of(&info.name, &meta),
            shaft: meta.shaft.clone(),
            sample_rate_hz: fs,
            samples: total,
            time_domain_samples: head.len(),
            spectrum: SpectrumInfo {
                method: "welch_amplitude".into(),
                window: "hann".into(),
                scaling: "peak (0-pk)".into(),
                segment_len: seg,
                segments: segs,
                resolution_hz: df,
                noise_floor: floor,
                velocity_band_hz: [band.0, band.1],
                velocity_band_rms: band_rms,
            },
            peaks,
            orders,
            orbit: None,
            waveform: WaveformReport {
                mean: wfx.mean,
                rms: wfx.rms,
                peak_to_peak: wfx.peak_to_peak,
                crest_factor: wfx.crest_factor,
                skewness: wfx.skewness,
                kurtosis: wfx.kurtosis,
                positive_peak: wfx.positive_peak,
                negative_peak: wfx.negative_peak,
                peak_asymmetry: wfx.peak_asymmetry,
                plateau_share_low: wfx.plateau_share_low,
                plateau_share_high: wfx.plateau_share_high,
                tail_asymmetry: tail_asymmetry(&head, 0.001),
            },
            spectrum_data: Some(spec),
        };
        Ok(Analysed {
            report,
            meta,
            values: head,
            fs,
        })
    };
    let mut analysed = crate::analysis::par_map_owned(loaded, threads.max(1), per_channel)
        .into_iter()
        .collect::<Result<Vec<Analysed>, String>>()?;

    // Orbits: proximity pairs at the same node with distinct angles.
    let mut orbits = Vec::new();
    let mut by_loc: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for (i, a) in analysed.iter().enumerate() {
        by_loc.entry(a.report.location.clone()).or_default().push(i);
    }
    for (loc, idx) in &by_loc {
        let prox: Vec<usize> = idx
            .iter()
            .copied()
            .filter(|&i| analysed[i].meta.kind == "proximity")
            .collect();
        let pair = prox.iter().enumerate().find_map(|(n, &i)| {
            prox[n + 1..].iter().copied().find_map(|j| {
                let d = (analysed[i].meta.angle_deg - analysed[j].meta.angle_deg).rem_euclid(180.0);
                (d > 1.0 && d < 179.0).then_some((i, j))
            })
        });
        let Some((i, j)) = pair else { continue };
        let (a, b) = (&analysed[i], &analysed[j]);
        let n = a.values.len().min(b.values.len());
        let pp = ProbePair {
            angle_1_deg: a.meta.angle_deg,
            angle_2_deg: b.meta.angle_deg,
        };
        let (x, y) = pp
            .to_xy(&a.values[..n], &b.values[..n])
            .map_err(|e| e.to_string())?;
        let st = orbit_stats(&x, &y).map_err(|e| e.to_string())?;
        let mut filtered = Vec::new();
        for s in &shafts {
            if let Ok(f) = filtered_orbit(&x, &y, a.fs, s.hz) {
                filtered.push(FilteredOrbitReport {
                    shaft: s.name.clone(),
                    frequency_hz: s.hz,
                    semi_major: f.semi_major,
                    semi_minor: f.semi_minor,
                    ratio: f.ratio,
                    inclination_deg: f.inclination_deg,
                    whirl: format!("{:?}", f.whirl).to_lowercase(),
                });
            }
        }
        let o = OrbitReport {
            location: loc.clone(),
            x_channel: a.report.name.clone(),
            y_channel: b.report.name.clone(),
            angles_deg: [pp.angle_1_deg, pp.angle_2_deg],
            mean_x: st.mean_x,
            mean_y: st.mean_y,
            major: st.major,
            minor: st.minor,
            inclination_deg: st.inclination_deg,
            ratio: st.ratio,
            filtered,
        };
        analysed[i].report.orbit = Some(o.clone());
        analysed[j].report.orbit = Some(o.clone());
        orbits.push(o);
    }

    // Diagnosis per location and shaft.
    let mut diagnosis = Vec::new();
    for (loc, idx) in &by_loc {
        // The shafts examined here: the channels' shaft, the shafts named by
        // the pedestal, else every known shaft.
        let mut here: Vec<usize> = Vec::new();
        for &i in idx {
            let m = &analysed[i].meta;
            let named: Vec<usize> = match (&m.shaft, &m.pedestal) {
                (Some(s), _) => shafts
                    .iter()
                    .position(|x| &x.name == s)
                    .into_iter()
                    .collect(),
                (None, Some(p)) => (0..shafts.len().min(2))
                    .filter(|&k| p.contains(&shafts[k].name))
                    .collect(),
                _ => Vec::new(),
            };
            let named = if named.is_empty() {
                (0..shafts.len().min(2)).collect()
            } else {
                named
            };
            for k in named {
                if k < 2 && !here.contains(&k) {
                    here.push(k);
                }
            }
        }
        here.sort();
        let orbit_ratio = orbits.iter().find(|o| &o.location == loc).map(|o| o.ratio);
        for k in here {
            let n = k + 1;
            let chans: Vec<ChannelOrders> = idx
                .iter()
                .map(|&i| channel_orders(&analysed[i].report, n))
                .collect();
            let base: Vec<ChannelOrders> = opts
                .baseline
                .as_ref()
                .map(|b| {
                    b.channels
                        .iter()
                        .filter(|c| chans.iter().any(|x| x.channel == c.name))
                        .map(|c| channel_orders(c, n))
                        .collect()
                })
                .unwrap_or_default();
            let input = LocationInput {
                location: loc.clone(),
                shaft: shafts[k].name.clone(),
                speed_rpm: shafts[k].rpm,
                channels: chans,
                orbit_ratio,
                baseline: base,
            };
            diagnosis.extend(diagnose(&input, cfg));
        }
    }

    // Rolling-element bearings: envelope analysis where the metadata
    // places a bearing, `not_assessed` elsewhere.
    let bearings = bearings_from_metadata(rec);
    let mut bearing_reports = Vec::new();
    for (loc, idx) in &by_loc {
        let m = &analysed[idx[0]].meta;
        let Some(b) = bearings
            .iter()
            .find(|b| b.matches(m.node, m.pedestal.as_deref()))
        else {
            bearing_reports.push(BearingReport::not_assessed(
                loc,
                "no [[bearing]] at this measuring plane in the log's metadata (rig.bearings)",
            ));
            continue;
        };
        let accs: Vec<usize> = idx
            .iter()
            .copied()
            .filter(|&i| analysed[i].meta.kind == "accelerometer")
            .collect();
        if accs.is_empty() {
            bearing_reports.push(BearingReport::not_assessed(
                loc,
                "no accelerometer at this bearing (envelope analysis needs one)",
            ));
            continue;
        }
        let k = m
            .shaft
            .as_ref()
            .and_then(|s| shafts.iter().position(|x| &x.name == s))
            .unwrap_or(0);
        let shaft = &shafts[k];
        let bc = &cfg.bearing;
        let o = &b.orders;
        let min_band = bc.min_band_over_defect * o.bpfi.max(2.0 * o.bsf).max(o.bpfo) * shaft.hz;
        let mut envs = Vec::new();
        let mut notes = Vec::new();
        for &i in &accs {
            let a = &analysed[i];
            // The cage line's slip window, one bin of the fine spectrum.
            let fine = 2.0 * bc.slip_tolerance * o.ftf * shaft.hz;
            match envelope_analysis(
                &a.values,
                a.fs,
                &bc.sk_windows,
                min_band,
                bc.envelope_resolution_hz,
                (fine > 0.0).then_some(fine),
            ) {
                Ok(e) => envs.push((a.report.name.clone(), e)),
                Err(e) => notes.push(format!("{}: {e}", a.report.name)),
            }
        }
        if envs.is_empty() {
            bearing_reports.push(BearingReport::not_assessed(loc, &notes.join("; ")));
            continue;
        }
        let input = BearingInput {
            location: loc.clone(),
            shaft: shaft.name.clone(),
            shaft_hz: shaft.hz,
            bearing: b,
            channels: envs.iter().map(|(n, e)| (n.clone(), e)).collect(),
        };
        let found = diagnose_bearing(&input, bc);
        if !found.is_empty() {
            diagnosis.retain(|f| !(f.location == *loc && f.fault == "normal"));
        }
        let faults: Vec<String> = found.iter().map(|f| f.fault.clone()).collect();
        diagnosis.extend(found);
        bearing_reports.push(BearingReport::assessed(
            loc,
            &shaft.name,
            shaft.hz,
            b,
            &envs,
            faults,
            bc,
        ));
    }

    // Keyphasor-synchronous tests of 1/2 X and 1/3 X (period 2 and 3).
    let t0_of = |name: &str| {
        rec.waveforms
            .iter()
            .find(|w| w.name == name)
            .map_or(0.0, |w| w.t_start)
    };
    let sync_channels: Vec<(&str, &[f64], f64, f64)> = analysed
        .iter()
        .map(|a| {
            let n = a.report.name.as_str();
            (n, a.values.as_slice(), a.fs, t0_of(n))
        })
        .collect();
    let tol_hz = cfg.spectrum.label_tolerance_bins
        * analysed
            .first()
            .map_or(0.0, |a| a.report.spectrum.resolution_hz);
    let subharmonic_tests =
        super::subharmonic::subharmonic_tests(rec, &shafts, &sync_channels, tol_hz);
    let vector_channels: Vec<super::vectors::VectorChannel> = analysed
        .iter()
        .map(|a| super::vectors::VectorChannel {
            name: &a.report.name,
            unit: &a.report.unit,
            values: &a.values,
            fs: a.fs,
            t0: t0_of(&a.report.name),
            delay: a.meta.delay,
        })
        .collect();
    let vectors = super::vectors::vector_reports(
        rec,
        &shafts,
        &vector_channels,
        opts.slow_roll,
        &mut warnings,
    );
    let model_criticals = match super::vectors::model_criticals(rec, &vectors) {
        Some(Ok(m)) => Some(m),
        Some(Err(e)) => {
            warnings.push(format!("critical speeds not predicted: {e}"));
            None
        }
        None => None,
    };
    let waterfall = super::waterfall::speed_variation(rec);

    let channels: Vec<ChannelReport> = analysed.into_iter().map(|a| a.report).collect();
    let baseline = opts.baseline.as_ref().map(|b| {
        let mut r = baseline_report(b, &channels);
        r.compatibility =
            super::speeds::baseline_compatibility(b, &shafts, &channels, &mut warnings);
        r
    });
    Ok(Report {
        bearings: bearing_reports,
        subharmonic_tests,
        vectors,
        model_criticals,
        waterfall,
        report_version: 1,
        file,
        truncated: rec.truncated,
        warnings,
        speeds: SpeedsUsed {
            source: resolved.source.into(),
            note: resolved.note,
            shafts,
            declared_rpm: resolved.declared,
            estimate: resolved.estimate,
        },
        channels,
        orbits,
        diagnosis,
        baseline,
    })
}

/// The rule inputs of one channel for shaft `n` (1 or 2), from its report.
fn channel_orders(c: &ChannelReport, n: usize) -> ChannelOrders {
    let line = |l: &str, order: f64| {
        c.orders.iter().find(|o| o.label == l).map_or(
            OrderLine {
                order,
                amplitude: f64::NAN,
                floor: f64::NAN,
            },
            |o| OrderLine {
                order,
                amplitude: o.amplitude,
                floor: o.local_floor,
            },
        )
    };
    let shaft_hz = c
        .orders
        .iter()
        .find(|o| o.label == format!("1X{n}"))
        .map_or(f64::NAN, |o| o.frequency_hz);
    let w = &c.waveform;
    let quantity = Quantity::from_kind(&c.kind).unwrap_or(Quantity::Acceleration);
    ChannelOrders {
        channel: c.name.clone(),
        quantity,
        si_scale: si_scale(&c.unit),
        shaft_hz,
        harmonics: (1..=10)
            .map(|k| line(&format!("{k}X{n}"), k as f64))
            .collect(),
        half_orders: [("1/2", 0.5), ("3/2", 1.5), ("5/2", 2.5)]
            .into_iter()
            .map(|(p, k)| line(&format!("{p}X{n}"), k))
            .collect(),
        third: line(&format!("1/3X{n}"), 1.0 / 3.0),
        difference: line("X2-X1", f64::NAN).amplitude,
        sum: line("X1+X2", f64::NAN).amplitude,
        floor: c.spectrum.noise_floor,
        band_velocity_ms: c.spectrum.velocity_band_rms.powi(2),
        rms: w.rms,
        skewness: w.skewness,
        kurtosis: w.kurtosis,
        crest: w.crest_factor,
        tail_asymmetry: w.tail_asymmetry,
        shape: (quantity == Quantity::Displacement).then(|| {
            (
                w.peak_asymmetry,
                w.plateau_share_low.max(w.plateau_share_high),
            )
        }),
    }
}

/// Order lines of every shaft in the report: `1X..10X`, the half orders
/// of looseness and rub, `1/3X` (labels get the shaft's number).
const ORDERS: [(&str, f64); 14] = [
    ("1X", 1.0),
    ("2X", 2.0),
    ("3X", 3.0),
    ("4X", 4.0),
    ("5X", 5.0),
    ("6X", 6.0),
    ("7X", 7.0),
    ("8X", 8.0),
    ("9X", 9.0),
    ("10X", 10.0),
    ("1/2X", 0.5),
    ("1/3X", 1.0 / 3.0),
    ("3/2X", 1.5),
    ("5/2X", 2.5),
];

/// Metres, m/s or m/s^2 per unit of a channel; None for unknown units.
fn si_scale(unit: &str) -> Option<f64> {
    match unit {
        "m" | "m/s" | "m/s^2" => Some(1.0),
        "mm" | "mm/s" => Some(1e-3),
        "um" => Some(1e-6),
        "mil" => Some(25.4e-6),
        "in/s" => Some(0.0254),
        "g" => Some(9.80665),
        _ => None,
    }
}

/// Local floor at `f`: median of the bins within `hw` each side, the line's
/// own +-2 bins left out (NaN outside the spectrum).
fn local_floor(spec: &Spectrum, f: f64, hw: usize) -> f64 {
    let df = spec.df();
    let v = &spec.values;
    if !(df > 0.0) || !(f > 0.0) || v.len() < 8 {
        return f64::NAN;
    }
    let k = (f / df).round() as usize;
    if k + 2 >= v.len() {
        return f64::NAN;
    }
    let lo = k.saturating_sub(hw).max(1);
    let hi = (k + hw).min(v.len() - 1);
    let mut w: Vec<f64> = (lo..=hi)
        .filter(|&i| i + 2 < k || i > k + 2)
        .map(|i| v[i])
        .collect();
    if w.is_empty() {
        return f64::NAN;
    }
    median(&mut w)
}

/// The band of the velocity shares for a channel sampled at `fs` on a
/// machine at `rpm` (ISO 20816-1: from 2 Hz below 600 rpm).
fn velocity_band(cfg: &DiagnosisConfig, fs: f64, rpm: f64) -> (f64, f64) {
    let [lo, hi] = cfg.lines.velocity_band_hz;
    let lo = if rpm < 600.0 { lo.min(2.0) } else { lo };
    (lo, hi.min(0.4 * fs))
}

/// Mean-square velocity in `band` from a peak-scaled Hann amplitude
/// spectrum: each bin's amplitude turned into velocity, squared, halved,
/// and divided by the window's equivalent noise bandwidth (1.5 bins), so
/// that a tone of amplitude `A` sums to `A^2 / 2`. (The Welch average is
/// of amplitudes, which puts broadband noise about 1 dB under its mean
/// square: shares of lines over noise read slightly high.)
fn band_velocity_ms(spec: &Spectrum, q: Quantity, band: (f64, f64)) -> f64 {
    let enbw = 1.5;
    let mut ms = 0.0;
    for (&f, &a) in spec.freqs.iter().zip(&spec.values) {
        if f >= band.0 && f <= band.1 && f > 0.0 {
            let v = a * q.to_velocity(2.0 * std::f64::consts::PI * f);
            ms += 0.5 * v * v / enbw;
        }
    }
    if ms > 0.0 { ms } else { f64::NAN }
}

/// Order lines of each channel against the same channel of the baseline.
fn baseline_report(b: &Report, channels: &[ChannelReport]) -> BaselineReport {
    let mut out = Vec::new();
    for c in channels {
        let Some(bc) = b.channels.iter().find(|x| x.name == c.name) else {
            continue;
        };
        let lines = c
            .orders
            .iter()
            .filter_map(|o| {
                let base = bc.orders.iter().find(|x| x.label == o.label)?;
                Some(BaselineLine {
                    label: o.label.clone(),
                    current: o.amplitude,
                    baseline: base.amplitude,
                    ratio: o.amplitude / base.amplitude.max(bc.spectrum.noise_floor),
                })
            })
            .collect();
        out.push(BaselineChannel {
            channel: c.name.clone(),
            unit: c.unit.clone(),
            lines,
        });
    }
    let missing = channels
        .iter()
        .filter(|c| !b.channels.iter().any(|x| x.name == c.name))
        .map(|c| c.name.clone())
        .collect();
    BaselineReport {
        file: b.file.clone(),
        speeds: b.speeds.clone(),
        diagnosis: b.diagnosis.clone(),
        channels: out,
        missing,
        compatibility: String::new(),
    }
}
