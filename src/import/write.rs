//! From a [`SampleSource`] and a [`Mapping`] to an MCAP log of the same
//! layout as a simulated one: waveform topics `/daq/<device>/<channel>`,
//! the sensor table (`daq` metadata `channels`), keyphasor topics, and
//! `rig`/`daq`/`run` metadata with `run.simulated = "false"`.
//!
//! The output is written to a hidden temporary file in the output's
//! directory and renamed over the output only when complete, so a failed
//! import never leaves a file that looks finished.

use super::mapping::{ChannelMap, Kind, Mapping, Unmapped};
use super::pulses::{PulseDetector, PulseLevels};
use super::source::{ImportError, SampleSource};
use super::{Format, SAMPLE_FORMAT_PROPERTY, open_source};
use crate::record::{
    ChannelId, RecordError, RecordSummary, Recorder, RecorderOptions, SampleFormat,
    WaveformChannel, waveform_topic,
};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

/// Options of [`import_to_mcap`].
#[derive(Clone, Debug)]
pub struct ImportOptions {
    /// `--format` (default: the mapping's `[source] format`, else the
    /// extension).
    pub format: Option<String>,
    /// `--rate`: samples per second of every channel, Hz (overrides the
    /// mapping and the file).
    pub sample_rate_hz: Option<f64>,
    /// Samples per waveform block (default 4096).
    pub block_len: usize,
    /// Recorder settings (default: zstd level 1, since float samples
    /// compress little and level 1 keeps the import fast).
    pub recorder: RecorderOptions,
    /// `--kind`: sensor kind of every channel no `[[channel]]` names
    /// (default generic: recorded, not analysed).
    pub kind: Option<Kind>,
    /// `--unit`: unit of every channel no `[[channel]]` names (default: the
    /// file's, else `unknown`).
    pub unit: Option<String>,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions {
            format: None,
            sample_rate_hz: None,
            block_len: 4096,
            recorder: RecorderOptions::new().compression_level(1),
            kind: None,
            unit: None,
        }
    }
}

/// One imported channel.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportedChannel {
    /// Name in the log.
    pub name: String,
    /// Name in the file.
    pub source: String,
    pub kind: Kind,
    pub unit: String,
    pub sample_rate_hz: f64,
    pub samples: u64,
    /// Stored sample format (`s16le`, `s32le`, `f32le`, `f64le`).
    pub format: String,
}

/// What [`import_to_mcap`] did.
#[derive(Clone, Debug)]
pub struct ImportSummary {
    pub format: Format,
    pub channels: Vec<ImportedChannel>,
    /// Keyphasor events written per shaft.
    pub keyphasor_events: BTreeMap<String, u64>,
    /// SHA-256 of the input, hex.
    pub sha256: String,
    /// Things the user should know (no mapping, unmapped channels, a rate
    /// that overrides the file's, a pulse channel without pulses).
    pub warnings: Vec<String>,
    pub record: RecordSummary,
}

/// One channel to write.
struct Plan {
    index: usize,
    name: String,
    source: String,
    map: ChannelMap,
    unit: String,
    sens: f64,
    bias: f64,
    fs: f64,
    format: SampleFormat,
}

fn other(path: &Path, message: String) -> ImportError {
    ImportError::Other {
        path: path.to_path_buf(),
        message,
    }
}

fn rec_err(e: RecordError) -> ImportError {
    match e {
        RecordError::Io { path, source } => ImportError::Io { path, source },
        RecordError::Mcap { path, message } | RecordError::Invalid { path, message } => {
            ImportError::Other { path, message }
        }
    }
}

/// Hex SHA-256 of a file, read in 1 MiB pieces.
pub fn sha256_file(path: &Path) -> Result<String, ImportError> {
    let io = |source| ImportError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut f = std::fs::File::open(path).map_err(io)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf).map_err(io)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// A default channel map for a file channel no `[[channel]]` names.
fn default_map(source: &str) -> ChannelMap {
    ChannelMap {
        source: toml::Spanned::new(0..0, source.to_string()),
        name: None,
        kind: Kind::Generic,
        unit: None,
        sensitivity: None,
        bias: None,
        shaft: None,
        node: None,
        plane: None,
        angle_deg: None,
        pulses_per_rev: None,
        threshold: None,
        sample_rate_hz: None,
    }
}

/// [`default_map`] with `--kind` and `--unit` applied.
fn default_map_with(source: &str, opts: &ImportOptions) -> ChannelMap {
    let mut m = default_map(source);
    if let Some(k) = opts.kind {
        m.kind = k;
    }
    m.unit = opts.unit.clone();
    m
}

/// A channel name usable in a topic.
fn clean_name(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c == '/' || c.is_whitespace() {
                '_'
            } else {
                c
            }
        })
        .collect()
}

/// Removes the temporary output unless disarmed.
struct TempFile(Option<PathBuf>);

impl Drop for TempFile {
    fn drop(&mut self) {
        if let Some(p) = self.0.take() {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// Imports `input` (with `mapping`, if any) into the MCAP log `out`.
pub fn import_to_mcap(
    input: &Path,
    mapping: Option<&Mapping>,
    out: &Path,
    opts: &ImportOptions,
) -> Result<ImportSummary, ImportError> {
    let given = opts
        .format
        .as_deref()
        .or(mapping.and_then(|m| m.source.format.as_deref()));
    let format = Format::resolve(input, given)?;
    let open_opts = mapping.map(Mapping::open_options).unwrap_or_default();
    let src = open_source(input, format, &open_opts)?;
    if src.channels().len() > super::MAX_CHANNELS {
        return Err(other(
            input,
            format!(
                "{} channels; an import takes at most {} (docs/import.md)",
                src.channels().len(),
                super::MAX_CHANNELS
            ),
        ));
    }
    let mut warnings = Vec::new();
    let plans = plan(input, mapping, src.as_ref(), opts, &mut warnings)?;
    if plans.is_empty() {
        return Err(other(input, "no channels to import".into()));
    }
    // The checksum is computed on a second thread while the data is
    // converted; the `run` metadata that holds it is written at the end.
    let hasher = {
        let p = input.to_path_buf();
        std::thread::spawn(move || sha256_file(&p))
    };
    let input_bytes = std::fs::metadata(input).map(|m| m.len()).unwrap_or(0);

    // Pulse channels: levels from a first pass over a second cursor.
    let mut detectors: BTreeMap<usize, PulseDetector> = BTreeMap::new();
    if plans.iter().any(|p| p.map.kind.is_pulse()) {
        let mut pre = open_source(input, format, &open_opts)?;
        for (k, p) in plans.iter().enumerate() {
            if !p.map.kind.is_pulse() {
                continue;
            }
            let levels = levels(pre.as_mut(), p.index, opts.block_len)?;
            let ppr = match p.map.kind {
                Kind::Tachometer => p.map.pulses_per_rev.unwrap_or(1),
                _ => 1,
            };
            detectors.insert(k, PulseDetector::new(p.fs, levels, p.map.threshold, ppr));
        }
    }

    // Output: a hidden temporary next to `out`, renamed when complete.
    let dir = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let file_name = out
        .file_name()
        .ok_or_else(|| other(out, "not a file name".into()))?
        .to_string_lossy()
        .to_string();
    crate::fsutil::remove_stale_partials(&dir, &file_name);
    let tmp = dir.join(format!(".{file_name}.{}.partial", std::process::id()));
    let guard = TempFile(Some(tmp.clone()));
    let mut rec = Recorder::create(&tmp, opts.recorder.clone()).map_err(rec_err)?;
    write_metadata(&mut rec, mapping, format, &plans).map_err(rec_err)?;
    let device = mapping
        .and_then(|m| m.source.device.clone())
        .unwrap_or_else(|| "import".into());
    let mut ids: Vec<ChannelId> = Vec::new();
    for p in &plans {
        ids.push(
            rec.add_waveform_channel(&WaveformChannel {
                topic: waveform_topic(&device, &p.name),
                name: p.name.clone(),
                unit: p.unit.clone(),
                scale: 1.0 / p.sens,
                offset: -p.bias / p.sens,
                format: p.format,
                sample_rate: p.fs,
            })
            .map_err(rec_err)?,
        );
    }

    // Channels in step, one block each per round, read on a second thread
    // (its own cursor) and handed over through a bounded queue, so that
    // parsing and compression overlap and memory stays bounded.
    let n = plans.len();
    let block = opts
        .block_len
        .min(super::MAX_ROUND_SAMPLES / n.max(1))
        .max(1);
    drop(src);
    let (tx, rx) = std::sync::mpsc::sync_channel::<Result<(usize, Vec<f64>), ImportError>>(2 * n);
    let reader = {
        let (path, oo) = (input.to_path_buf(), open_opts.clone());
        let indices: Vec<usize> = plans.iter().map(|p| p.index).collect();
        std::thread::spawn(move || {
            let mut src = match open_source(&path, format, &oo) {
                Ok(s) => s,
                Err(e) => {
                    let _ = tx.send(Err(e));
                    return;
                }
            };
            let mut done = vec![false; indices.len()];
            while done.iter().any(|d| !d) {
                for (k, &index) in indices.iter().enumerate() {
                    if done[k] {
                        continue;
                    }
                    let mut buf = Vec::with_capacity(block);
                    let r = src.read_next(index, block, &mut buf);
                    let stop = r.is_err();
                    done[k] = buf.is_empty();
                    if tx.send(r.map(|()| (k, buf))).is_err() || stop {
                        return; // the writer stopped, or this is an error
                    }
                }
            }
        })
    };
    let mut counts = vec![0u64; n];
    let mut events: BTreeMap<String, u64> = BTreeMap::new();
    let mut finished = 0;
    while finished < n {
        let Ok(msg) = rx.recv() else {
            return Err(other(input, "the reading thread stopped".into()));
        };
        let (k, buf) = msg?;
        if buf.is_empty() {
            finished += 1;
            continue;
        }
        let p = &plans[k];
        let first = counts[k];
        let dt = 1.0 / p.fs;
        let t0 = first as f64 * dt;
        if let Err(e) = rec.write_block_values(ids[k], t0, dt, first, &buf) {
            // name the sample that does not fit
            let bad = buf.iter().position(|v| !v.is_finite()).map(|i| {
                format!(
                    "sample {}: {} is not a finite number",
                    first + i as u64,
                    buf[i]
                )
            });
            return Err(match bad {
                Some(m) => ImportError::Format {
                    path: input.to_path_buf(),
                    at: format!("channel `{}`", p.source),
                    message: m,
                },
                None => rec_err(e),
            });
        }
        counts[k] += buf.len() as u64;
        if let Some(d) = detectors.get_mut(&k) {
            let shaft = p.map.shaft.clone().unwrap_or_default();
            for (t, rev, rpm) in d.feed(&buf, first) {
                rec.write_keyphasor(&shaft, t, rev, rpm).map_err(rec_err)?;
                *events.entry(shaft.clone()).or_default() += 1;
            }
        }
    }
    if reader.join().is_err() {
        return Err(other(input, "the reading thread failed".into()));
    }
    for (k, d) in &detectors {
        let p = &plans[*k];
        if d.pulses() < 2 {
            warnings.push(format!(
                "{}: {} channel `{}`: {} pulses found, no keyphasor events (check `threshold`)",
                input.display(),
                p.map.kind.name(),
                p.name,
                d.pulses()
            ));
        }
    }
    let sha256 = hasher
        .join()
        .map_err(|_| other(input, "the checksum thread failed".into()))??;
    write_run_metadata(&mut rec, input, mapping, format, &sha256, input_bytes).map_err(rec_err)?;
    let mut acq = BTreeMap::new();
    acq.insert("completed".to_string(), "true".to_string());
    for (p, c) in plans.iter().zip(&counts) {
        acq.insert(format!("samples.{}", p.name), c.to_string());
    }
    rec.add_metadata("acquisition", acq).map_err(rec_err)?;
    let record = rec.finish().map_err(rec_err)?;
    std::fs::rename(&tmp, out).map_err(|source| ImportError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    std::mem::forget(guard);
    let channels = plans
        .iter()
        .zip(&counts)
        .map(|(p, &c)| ImportedChannel {
            name: p.name.clone(),
            source: p.source.clone(),
            kind: p.map.kind,
            unit: p.unit.clone(),
            sample_rate_hz: p.fs,
            samples: c,
            format: p.format.name().to_string(),
        })
        .collect();
    Ok(ImportSummary {
        format,
        channels,
        keyphasor_events: events,
        sha256,
        warnings,
        record: RecordSummary {
            path: out.to_path_buf(),
            ..record
        },
    })
}

/// Min, max and (from the mean) the share of samples above the midpoint.
fn levels(
    src: &mut dyn SampleSource,
    index: usize,
    block: usize,
) -> Result<PulseLevels, ImportError> {
    let (mut lo, mut hi, mut sum, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0u64);
    let mut buf = Vec::new();
    loop {
        buf.clear();
        src.read_next(index, block.max(1), &mut buf)?;
        if buf.is_empty() {
            break;
        }
        for &v in &buf {
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
                sum += v;
                n += 1;
            }
        }
    }
    let mean = if n > 0 { sum / n as f64 } else { 0.0 };
    let above = if hi > lo {
        (mean - lo) / (hi - lo)
    } else {
        0.5
    };
    Ok(PulseLevels {
        min: lo,
        max: hi,
        above,
    })
}

/// Matches the mapping's channels to the file's and settles names, units,
/// rates and sample formats.
fn plan(
    input: &Path,
    mapping: Option<&Mapping>,
    src: &dyn SampleSource,
    opts: &ImportOptions,
    warnings: &mut Vec<String>,
) -> Result<Vec<Plan>, ImportError> {
    let chans = src.channels();
    let available = || {
        chans
            .iter()
            .map(|c| c.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut picked: Vec<(usize, ChannelMap)> = Vec::new();
    match mapping {
        None => {
            match opts.kind {
                None | Some(Kind::Generic) => warnings.push(format!(
                    "{}: no mapping (--map): {} channels imported as generic sensors (recorded, not \
                     analysed) with the file's units, else `unknown`; give --kind (e.g. \
                     accelerometer) or a mapping, see docs/import.md",
                    input.display(),
                    chans.len()
                )),
                Some(k) => warnings.push(format!(
                    "{}: no mapping (--map): {} channels imported as {} sensors (--kind), no \
                     location, speeds from keyphasors only if a mapping names them",
                    input.display(),
                    chans.len(),
                    k.name()
                )),
            }
            for (i, c) in chans.iter().enumerate() {
                picked.push((i, default_map_with(&c.name, opts)));
            }
        }
        Some(m) => {
            for (i, cm) in m.channels.iter().enumerate() {
                let s = cm.source.get_ref();
                let idx = chans.iter().position(|c| &c.name == s).ok_or_else(|| {
                    m.channel_error(
                        i,
                        "source",
                        format!(
                            "`{s}` is not a channel of {} (channels: {})",
                            input.display(),
                            available()
                        ),
                    )
                })?;
                if picked.iter().any(|(j, _)| *j == idx) {
                    return Err(m.channel_error(
                        i,
                        "source",
                        format!("`{s}` is mapped by an earlier [[channel]] too"),
                    ));
                }
                picked.push((idx, cm.clone()));
            }
            if m.unmapped == Unmapped::Import {
                let rest: Vec<usize> = (0..chans.len())
                    .filter(|i| !picked.iter().any(|(j, _)| j == i))
                    .collect();
                if !rest.is_empty() {
                    warnings.push(format!(
                        "{}: channels not in the mapping imported as generic sensors: {} (set \
                         `unmapped = \"skip\"` to leave them out)",
                        m.path.display(),
                        rest.iter()
                            .map(|&i| chans[i].name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ));
                }
                for i in rest {
                    picked.push((i, default_map_with(&chans[i].name, opts)));
                }
            }
        }
    }
    let mut plans = Vec::new();
    let mut names = BTreeMap::new();
    for (index, map) in picked {
        let c = &chans[index];
        let name = clean_name(map.name.as_deref().unwrap_or(&c.name));
        if let Some(prev) = names.insert(name.clone(), c.name.clone()) {
            return Err(other(
                input,
                format!(
                    "channels `{prev}` and `{}` would both be named `{name}`; name them in the \
                     mapping",
                    c.name
                ),
            ));
        }
        let map_rate = map
            .sample_rate_hz
            .or(mapping.and_then(|m| m.source.sample_rate_hz));
        let fs = match (opts.sample_rate_hz, map_rate, c.sample_rate_hz) {
            (Some(r), _, f) | (None, Some(r), f) => {
                if let Some(f) = f
                    && (f - r).abs() > 1e-9 * r
                {
                    warnings.push(format!(
                        "{}: channel `{}`: sample rate {r} Hz given, the file says {f} Hz",
                        input.display(),
                        c.name
                    ));
                }
                r
            }
            (None, None, Some(f)) => f,
            (None, None, None) => {
                return Err(other(
                    input,
                    format!(
                        "channel `{}`: no sample rate: the {} file gives none; give --rate or \
                         `sample_rate_hz` in the mapping's [source]",
                        c.name,
                        Format::from_path(input)
                            .map(Format::name)
                            .unwrap_or("input")
                    ),
                ));
            }
        };
        if !(fs > 0.0 && fs.is_finite()) {
            return Err(other(
                input,
                format!("channel `{}`: sample rate {fs} Hz is not positive", c.name),
            ));
        }
        let format = c
            .properties
            .get(SAMPLE_FORMAT_PROPERTY)
            .and_then(|f| SampleFormat::from_name(f))
            .unwrap_or(SampleFormat::F64Le);
        let unit = map
            .unit
            .clone()
            .or_else(|| c.unit.clone())
            .unwrap_or_else(|| "unknown".into());
        plans.push(Plan {
            index,
            name,
            source: c.name.clone(),
            unit,
            sens: map.sensitivity.unwrap_or(1.0),
            bias: map.bias.unwrap_or(0.0),
            fs,
            format,
            map,
        });
    }
    Ok(plans)
}

/// `rig` and `daq` (with the sensor table) metadata, and the mapping as an
/// attachment.
fn write_metadata(
    rec: &mut Recorder,
    mapping: Option<&Mapping>,
    format: Format,
    plans: &[Plan],
) -> Result<(), RecordError> {
    let rig = mapping.map(|m| m.rig.clone()).unwrap_or_default();
    let rig_name = rig.name.clone().unwrap_or_else(|| "unknown".into());
    // Checked when the mapping was parsed.
    let bearings = mapping
        .and_then(|m| m.bearing_infos().ok())
        .unwrap_or_default();
    let mut rig_json = serde_json::json!({
        "name": rig_name,
        "description": rig.description,
        "source": "imported recording",
    });
    let bearings_text = serde_json::to_string(&bearings).unwrap_or_default();
    if !bearings.is_empty() {
        rig_json["bearings"] = serde_json::to_value(&bearings).unwrap_or_default();
    }
    rec.add_metadata_json(
        "rig",
        &rig_json,
        &[("name", rig_name.as_str())]
            .into_iter()
            .chain((!bearings.is_empty()).then_some(("bearings", bearings_text.as_str())))
            .collect::<Vec<_>>(),
    )?;
    let device = mapping
        .and_then(|m| m.source.device.clone())
        .unwrap_or_else(|| "import".into());
    let table: Vec<serde_json::Value> = plans
        .iter()
        .map(|p| {
            let m = &p.map;
            serde_json::json!({
                "name": p.name,
                "device": device,
                "kind": m.kind.name(),
                "node": m.node,
                "pedestal": m.plane,
                "shaft": m.shaft,
                "angle_deg": m.angle_deg.unwrap_or(0.0),
                "unit": p.unit,
                "sensitivity": p.sens,
                "bias": p.bias,
                "sample_rate": p.fs,
                "scale": 1.0 / p.sens,
                "offset": -p.bias / p.sens,
                "format": p.format.name(),
                "pulses_per_rev": m.kind.is_pulse().then(|| m.pulses_per_rev.unwrap_or(1)),
                "source_channel": p.source,
            })
        })
        .collect();
    let mut daq = BTreeMap::new();
    daq.insert(
        "channels".to_string(),
        serde_json::Value::Array(table).to_string(),
    );
    daq.insert(
        "config".to_string(),
        serde_json::json!({"imported_from": format.name(), "device": device}).to_string(),
    );
    rec.add_metadata("daq", daq)?;
    if let Some(mp) = mapping {
        let name = mp
            .path
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_else(|| "mapping.toml".into());
        rec.add_attachment(&name, "application/toml", mp.text.as_bytes(), 0)?;
    }
    Ok(())
}

/// The `run` metadata: what the recording is and where it came from.
fn write_run_metadata(
    rec: &mut Recorder,
    input: &Path,
    mapping: Option<&Mapping>,
    format: Format,
    sha256: &str,
    bytes: u64,
) -> Result<(), RecordError> {
    let run = mapping.map(|m| m.run.clone()).unwrap_or_default();
    let case = run.case.clone().unwrap_or_else(|| {
        input
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default()
    });
    let mut m = BTreeMap::new();
    m.insert("case".to_string(), case);
    m.insert(
        "fault_state".to_string(),
        run.fault_state.clone().unwrap_or_else(|| "unknown".into()),
    );
    m.insert("simulated".into(), "false".into());
    m.insert("experimental".into(), "true".into());
    m.insert("source".into(), "rotordaq import".into());
    m.insert("source_file".into(), input.display().to_string());
    m.insert("source_format".into(), format.name().into());
    m.insert("source_sha256".into(), sha256.into());
    m.insert("source_bytes".into(), bytes.to_string());
    m.insert(
        "software_version".into(),
        env!("CARGO_PKG_VERSION").to_string(),
    );
    if let Some(d) = &run.description {
        m.insert("description".into(), d.clone());
    }
    if let Some(t) = &run.start_time {
        m.insert("start_time".into(), t.clone());
    }
    if let Some(mp) = mapping {
        m.insert("mapping_file".into(), mp.path.display().to_string());
        if !mp.speeds.is_empty() {
            m.insert(
                "speeds_rpm".into(),
                serde_json::to_string(&mp.speeds).unwrap_or_default(),
            );
        }
    }
    let json = serde_json::to_string(&m).unwrap_or_default();
    m.insert("json".into(), json);
    rec.add_metadata("run", m)
}
