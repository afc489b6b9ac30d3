//! The whole virtual rig in one call: simulate a run, acquire it through the
//! DAQ chain and record every channel, the ground truth and the description
//! of rig, sensors and run to one MCAP file.

use crate::config::{LoadedRun, PedestalState};
use crate::daq::{Acquisition, Block, DaqError, KeyphasorEvent};
use crate::model::{Model, ModelError, Regime};
use crate::record::{
    ChannelId, JsonSchema, RecordError, RecordSummary, Recorder, RecorderOptions, SampleFormat,
    TRUTH_CONTACTS, TRUTH_NODES, TRUTH_PEDESTAL, WaveformChannel, waveform_topic,
};
use crate::solver::transient::{RunError, RunObserver, RunSummary, run_model};
use crate::solver::{Integrator, SpeedProfile, Watch};
use std::collections::BTreeMap;
use std::path::Path;

/// Impact events on `/truth/impacts`.
pub const TRUTH_IMPACTS: JsonSchema = JsonSchema {
    name: "rotordaq.TruthImpacts",
    json: include_str!("../schemas/truth_impacts.json"),
};

/// Errors of [`simulate_to_mcap`].
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The acquisition setup does not fit the model or the solver step.
    #[error("{file}: {source}")]
    Daq {
        /// The run config and the key's line (`run.toml:25`), or the
        /// command-line flag that set the key.
        file: String,
        /// Cause.
        source: DaqError,
    },
    /// Building the model failed.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The simulation failed (the file holds everything recorded until then).
    #[error("{0} (the recording up to that point was kept)")]
    Run(#[from] RunError),
    /// Writing the file failed.
    #[error(transparent)]
    Record(#[from] RecordError),
}

/// What a recorded run produced.
#[derive(Debug)]
pub struct PipelineSummary {
    /// The simulation.
    pub run: RunSummary,
    /// The file.
    pub record: RecordSummary,
    /// Clipped samples per analog channel: (name, count).
    pub clipped: Vec<(String, u64)>,
    /// The model that ran.
    pub model: Model,
}

/// Options of [`simulate_to_mcap`].
#[derive(Clone, Debug)]
pub struct PipelineOptions {
    /// Record `/truth/...` topics (default true).
    pub truth: bool,
    /// Ground-truth sample interval, s (default `None`: the run's
    /// `output.interval`, 1e-4 s in the shipped configs, as the CSV output).
    /// The truth is the solver's state sampled without a filter, so keep it
    /// fine enough for the response's bandwidth (see `docs/recording.md`).
    pub truth_interval: Option<f64>,
    /// Recorder settings.
    pub recorder: RecorderOptions,
    /// Print `progress: t = X s` to stderr every simulated second.
    pub progress: bool,
}

impl Default for PipelineOptions {
    fn default() -> Self {
        Self {
            truth: true,
            truth_interval: None,
            recorder: RecorderOptions::new(),
            progress: false,
        }
    }
}

struct Recording<'a> {
    rec: Recorder,
    acq: Acquisition,
    ids: Vec<ChannelId>,
    nodes: Vec<(u32, usize)>,
    model: &'a Model,
    truth_stride: u64,
    /// Anti-alias decimator of `/truth/nodes` and `/truth/pedestal`.
    decimator: Decimator,
    scratch: Vec<f64>,
    dt: f64,
    steps: u64,
    impacts_done: usize,
    truth: bool,
    acquire: bool,
    progress: bool,
    steps_per_second: u64,
}

impl Recording<'_> {
    fn write(&mut self, blocks: Vec<Block>, events: Vec<KeyphasorEvent>) -> Result<(), String> {
        for b in blocks {
            self.rec
                .write_block(self.ids[b.channel], b.t0, b.dt, b.first_index, &b.codes)
                .map_err(|e| e.to_string())?;
        }
        for e in events {
            self.rec
                .write_keyphasor(&e.shaft, e.t, e.revolution, e.speed_rpm)
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    }

    /// The decimator's input: x, y of every truth node, then Zx, Zy, theta
    /// of every pedestal.
    fn truth_state(&self, it: &Integrator, out: &mut Vec<f64>) {
        out.clear();
        for &(_, d) in &self.nodes {
            out.extend([it.u[d], it.u[d + 1]]);
        }
        for p in &self.model.pedestals {
            let d = p.geometry.dof;
            out.extend(&it.u[d..d + 3]);
        }
    }

    /// `/truth/nodes` and `/truth/pedestal` at time `t` from the decimated
    /// state `x` (layout of [`Recording::truth_state`]).
    fn write_truth_sample(&mut self, t: f64, x: &[f64]) -> Result<(), String> {
        // (fields in alphabetical order: the bytes of a `serde_json::Value`
        // map, as the schema's examples and earlier files have them)
        #[derive(serde::Serialize)]
        struct Node {
            node: u32,
            x: f64,
            y: f64,
        }
        #[derive(serde::Serialize)]
        struct Nodes {
            nodes: Vec<Node>,
            time: f64,
        }
        let nodes = Nodes {
            nodes: self
                .nodes
                .iter()
                .enumerate()
                .map(|(k, &(id, _))| Node {
                    node: id,
                    x: x[2 * k],
                    y: x[2 * k + 1],
                })
                .collect(),
            time: t,
        };
        let r = |e: RecordError| e.to_string();
        self.rec
            .write_json(
                "/truth/nodes",
                TRUTH_NODES.name,
                TRUTH_NODES.json,
                t,
                &nodes,
            )
            .map_err(r)?;
        let base = 2 * self.nodes.len();
        for (p, ped) in self.model.pedestals.iter().enumerate() {
            let q = &x[base + 3 * p..base + 3 * p + 3];
            #[derive(serde::Serialize)]
            struct Pedestal<'a> {
                pedestal: &'a str,
                theta: f64,
                time: f64,
                zx: f64,
                zy: f64,
            }
            let v = Pedestal {
                pedestal: &ped.name,
                theta: q[2],
                time: t,
                zx: q[0],
                zy: q[1],
            };
            self.rec
                .write_json(
                    "/truth/pedestal",
                    TRUTH_PEDESTAL.name,
                    TRUTH_PEDESTAL.json,
                    t,
                    &v,
                )
                .map_err(r)?;
        }
        Ok(())
    }

    /// `/truth/contacts` (exact samples) and the impacts since the last call.
    fn write_contacts(&mut self, t: f64, it: &Integrator) -> Result<(), String> {
        let r = |e: RecordError| e.to_string();
        let lifts = it.lifts();
        for (p, ped) in self.model.pedestals.iter().enumerate() {
            #[derive(serde::Serialize)]
            struct Edge {
                edge: String,
                lift: f64,
                regime: Regime,
            }
            #[derive(serde::Serialize)]
            struct Contacts<'a> {
                edges: Vec<Edge>,
                pedestal: &'a str,
                time: f64,
            }
            let v = Contacts {
                edges: self
                    .model
                    .edges
                    .iter()
                    .enumerate()
                    .filter(|(_, e)| e.pedestal == p)
                    .map(|(k, e)| Edge {
                        edge: format!("{:?}", e.side),
                        lift: lifts[k],
                        regime: it.regimes()[k],
                    })
                    .collect(),
                pedestal: &ped.name,
                time: t,
            };
            self.rec
                .write_json(
                    "/truth/contacts",
                    TRUTH_CONTACTS.name,
                    TRUTH_CONTACTS.json,
                    t,
                    &v,
                )
                .map_err(r)?;
        }
        while self.impacts_done < it.impacts.len() {
            let ev = &it.impacts[self.impacts_done];
            self.impacts_done += 1;
            if ev.t < 0.0 {
                continue;
            }
            let e = &self.model.edges[ev.edge];
            let v = serde_json::json!({
                "time": ev.t, "pedestal": self.model.pedestals[e.pedestal].name, "edge": format!("{:?}", e.side),
                "kind": ev.kind, "normal_velocity_before": ev.normal_velocity.0, "normal_velocity_after": ev.normal_velocity.1,
                "impulse": ev.impulse, "restitution": ev.restitution,
            });
            self.rec
                .write_json(
                    "/truth/impacts",
                    TRUTH_IMPACTS.name,
                    TRUTH_IMPACTS.json,
                    ev.t,
                    &v,
                )
                .map_err(r)?;
        }
        Ok(())
    }
}

impl RunObserver for Recording<'_> {
    fn dofs(&self) -> Option<Watch> {
        let mut w = if self.acquire {
            self.acq.state_dofs()
        } else {
            Watch::default()
        };
        if self.truth {
            for &(_, n) in &self.nodes {
                w.u.extend([n, n + 1]);
            }
            for p in &self.model.pedestals {
                let g = p.geometry.dof;
                w.u.extend(g..g + 3);
            }
        }
        Some(w)
    }
    fn run_in_from(&self, n: u64) -> Option<u64> {
        let acq = self.acquire.then(|| self.acq.run_in_from(n)).flatten();
        let truth = (self.truth && self.decimator.delay > 0)
            .then(|| n.saturating_sub(self.decimator.delay).max(1));
        match (acq, truth) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }
    fn run_in_step(&mut self, k: u64, n: u64, it: &Integrator) -> Result<(), String> {
        if self.acquire {
            self.acq.push_run_in(k, n, &it.u, &it.v, &it.a);
        }
        if self.truth && k + self.decimator.delay >= n {
            let mut x = std::mem::take(&mut self.scratch);
            self.truth_state(it, &mut x);
            self.decimator.push(&x);
            self.scratch = x;
        }
        Ok(())
    }
    fn step(&mut self, t: f64, it: &Integrator) -> Result<(), String> {
        if self.acquire {
            self.acq.push(t, &it.u, &it.v, &it.a);
        }
        if self.truth {
            let mut x = std::mem::take(&mut self.scratch);
            self.truth_state(it, &mut x);
            self.decimator.push(&x);
            self.scratch = x;
            // the decimated sample of step `steps - delay`, if on the grid
            if let Some(j) = self.steps.checked_sub(self.decimator.delay)
                && j.is_multiple_of(self.truth_stride)
            {
                let y = self.decimator.output();
                self.write_truth_sample(j as f64 * self.dt, &y)?;
            }
            if self.steps.is_multiple_of(self.truth_stride) {
                self.write_contacts(t, it)?;
            }
        }
        self.steps += 1;
        if self.progress && self.steps.is_multiple_of(self.steps_per_second) {
            eprintln!("progress: t = {t:.3} s");
        }
        if self.steps.is_multiple_of(256) {
            let (b, e) = self.acq.drain();
            self.write(b, e)?;
        }
        Ok(())
    }
}

impl Recording<'_> {
    /// The decimated truth samples of the last `delay` steps, the state held
    /// at its last value past the end.
    fn finish_truth(&mut self) -> Result<(), String> {
        let last = self.scratch.clone();
        for _ in 0..self.decimator.delay {
            self.decimator.push(&last);
            if let Some(j) = self.steps.checked_sub(self.decimator.delay)
                && j.is_multiple_of(self.truth_stride)
            {
                let y = self.decimator.output();
                self.write_truth_sample(j as f64 * self.dt, &y)?;
            }
            self.steps += 1;
        }
        Ok(())
    }
}

/// Linear-phase anti-alias FIR of the sampled truth, run at the solver rate
/// on every truth quantity: the ideal delta-sigma design of the DAQ
/// ([`crate::daq::filter::delta_sigma_taps`]) for a rate of 1 / (stride dt):
/// flat (8.5e-6 ripple) to 0.45 of it, >= 100 dB down from 0.55 of it; its
/// delay of `delay` steps is removed by writing each sample that many steps
/// late. A stride of 1 needs no filter.
struct Decimator {
    taps: Vec<f64>,
    delay: u64,
    /// Ring of the last `taps.len()` states, one `width` row per step.
    ring: Vec<f64>,
    width: usize,
    pushed: u64,
}

impl Decimator {
    fn new(stride: u64, dt: f64) -> Self {
        let taps = if stride > 1 {
            crate::daq::filter::delta_sigma_taps(1.0 / (stride as f64 * dt), dt)
        } else {
            vec![1.0]
        };
        Self {
            delay: (taps.len() as u64 - 1) / 2,
            taps,
            ring: Vec::new(),
            width: 0,
            pushed: 0,
        }
    }

    /// Adds the state of the next step (the first one also fills the past).
    fn push(&mut self, x: &[f64]) {
        let l = self.taps.len();
        if self.pushed == 0 {
            self.width = x.len();
            self.ring = x.repeat(l);
        } else {
            let slot = (self.pushed as usize % l) * self.width;
            self.ring[slot..slot + self.width].copy_from_slice(x);
        }
        self.pushed += 1;
    }

    /// The filtered state `delay` steps before the last push.
    fn output(&self) -> Vec<f64> {
        let l = self.taps.len();
        let mut y = vec![0.0; self.width];
        // the oldest row is the one after the newest
        let newest = (self.pushed as usize + l - 1) % l;
        for (i, h) in self.taps.iter().enumerate() {
            let row = (newest + 1 + i) % l;
            let x = &self.ring[row * self.width..(row + 1) * self.width];
            for (acc, v) in y.iter_mut().zip(x) {
                *acc += h * v;
            }
        }
        y
    }
}

/// MCAP Channel metadata of the sampled `/truth/...` topics: their rate,
/// filter and bandwidth (`contacts`: exact samples, regimes being discrete).
fn truth_metadata(
    dec: &Decimator,
    stride: u64,
    dt: f64,
    filtered: bool,
) -> BTreeMap<String, String> {
    // 6 significant digits, without float noise (1e-4, not 1.0000000000000001e-4)
    let short = |x: f64| format!("{x:.5e}").parse::<f64>().unwrap_or(x);
    let interval = short(stride as f64 * dt);
    let rate = short(1.0 / interval);
    let mut m = BTreeMap::new();
    m.insert("sample_interval_s".into(), format!("{interval:e}"));
    m.insert("sample_rate_hz".into(), format!("{rate}"));
    let (filter, bandwidth) = if !filtered {
        (
            format!("none: exact samples of the solver state every {stride} solver steps"),
            format!("0 to {} Hz (Nyquist), not band-limited", short(0.5 * rate)),
        )
    } else if dec.taps.len() == 1 {
        (
            "none: every solver step".to_string(),
            format!("0 to {} Hz (the solver's Nyquist)", short(0.5 * rate)),
        )
    } else {
        (
            format!(
                "anti-alias: linear-phase FIR of {} taps run at the solver rate ({} Hz), delay \
                 removed (zero phase), then every {stride}th step",
                dec.taps.len(),
                short(1.0 / dt)
            ),
            format!(
                "flat (ripple 1e-5) to {} Hz, -6 dB at {} Hz, >= 100 dB down from {} Hz",
                short(0.45 * rate),
                short(0.5 * rate),
                short(0.55 * rate)
            ),
        )
    };
    m.insert("filter".into(), filter);
    m.insert("bandwidth".into(), bandwidth);
    m
}

/// The `run` metadata entries.
fn run_metadata(loaded: &LoadedRun, seed: u64) -> BTreeMap<String, String> {
    let run = &loaded.run;
    let mut m = BTreeMap::new();
    m.insert("case".into(), run.case.clone());
    let state = match &run.fault {
        Some(f) if f.state == PedestalState::Loose => {
            format!("loose ({} side {:?})", f.pedestal, f.loose_side)
        }
        Some(f) => format!("normal ({})", f.pedestal),
        None => "normal".into(),
    };
    m.insert("fault_state".into(), state);
    m.insert("simulated".into(), "true".into());
    m.insert("source".into(), "rotordaq simulate".into());
    m.insert("software_version".into(), env!("CARGO_PKG_VERSION").into());
    m.insert("seed".into(), seed.to_string());
    m.insert(
        "speeds_rpm".into(),
        serde_json::to_string(&run.speeds).unwrap_or_default(),
    );
    m.insert(
        "config_file".into(),
        loaded.run_source.path.display().to_string(),
    );
    m.insert(
        "rig_file".into(),
        loaded.rig_source.path.display().to_string(),
    );
    m.insert(
        "json".into(),
        serde_json::to_string(run).unwrap_or_default(),
    );
    m
}

/// Simulates `loaded`, acquires it and records it to `out`.
///
/// The acquisition setup is checked against the model and the solver step
/// before the simulation starts. If the simulation fails midway, the file is
/// finished with what was recorded until then and the error is returned.
pub fn simulate_to_mcap(
    loaded: &LoadedRun,
    out: &Path,
    opts: &PipelineOptions,
) -> Result<PipelineSummary, PipelineError> {
    let model = Model::build(&loaded.rig, loaded.run.fault.as_ref())?;
    let speeds = SpeedProfile::from_run(&loaded.run, &model);
    let dt = loaded.run.solver.dt;
    let seed = loaded.run.seed;
    let acq = Acquisition::new(&loaded.run.daq, &model, &speeds, dt, seed).map_err(|source| {
        let DaqError::Invalid { key, .. } = &source;
        PipelineError::Daq {
            file: loaded.run_source.locate(key),
            source,
        }
    })?;
    let mut rec = Recorder::create(out, opts.recorder.clone())?;
    // Rolling-element bearings with a geometry: `rig.bearings` as the
    // import writes it (validated with the rig).
    let rolling: Vec<_> = loaded
        .rig
        .bearings
        .iter()
        .filter_map(|b| b.defect_info().ok().flatten())
        .collect();
    let rolling_text = serde_json::to_string(&rolling).unwrap_or_default();
    rec.add_metadata_json(
        "rig",
        &serde_json::to_value(&loaded.rig).unwrap_or_default(),
        &[("name", loaded.rig.name.as_str())]
            .into_iter()
            .chain((!rolling.is_empty()).then_some(("bearings", rolling_text.as_str())))
            .collect::<Vec<_>>(),
    )?;
    let channels = serde_json::to_value(acq.channels()).unwrap_or_default();
    let mut daq_meta = BTreeMap::new();
    daq_meta.insert("channels".to_string(), channels.to_string());
    daq_meta.insert(
        "config".to_string(),
        serde_json::to_string(&loaded.run.daq).unwrap_or_default(),
    );
    rec.add_metadata("daq", daq_meta)?;
    rec.add_metadata("run", run_metadata(loaded, seed))?;
    for src in [&loaded.run_source, &loaded.rig_source] {
        let name = src
            .path
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_else(|| "config.toml".into());
        rec.add_attachment(&name, "application/toml", src.text.as_bytes(), 0)?;
    }
    let mut ids = Vec::new();
    for ch in acq.channels().iter().filter(|_| loaded.run.daq.enabled) {
        let format = if ch.bits <= 16 {
            SampleFormat::S16Le
        } else {
            SampleFormat::S32Le
        };
        ids.push(rec.add_waveform_channel(&WaveformChannel {
            topic: waveform_topic(&ch.device, &ch.name),
            name: ch.name.clone(),
            unit: ch.unit.to_string(),
            scale: ch.scale,
            offset: ch.offset,
            format,
            sample_rate: ch.sample_rate,
        })?);
    }
    let truth_stride =
        ((opts.truth_interval.unwrap_or(loaded.run.output.interval) / dt).round() as u64).max(1);
    if opts.truth {
        let dec = Decimator::new(truth_stride, dt);
        for (topic, schema, filtered) in [
            ("/truth/nodes", TRUTH_NODES, true),
            ("/truth/pedestal", TRUTH_PEDESTAL, true),
            ("/truth/contacts", TRUTH_CONTACTS, false),
        ] {
            let meta = truth_metadata(&dec, truth_stride, dt, filtered);
            rec.add_json_channel(topic, schema.name, schema.json, &meta)?;
        }
    }
    let nodes = loaded
        .run
        .output
        .nodes
        .iter()
        .filter_map(|&n| model.node_dof(n).map(|d| (n, d)))
        .collect();
    let mut obs = Recording {
        rec,
        acq,
        ids,
        nodes,
        model: &model,
        truth_stride,
        decimator: Decimator::new(truth_stride, dt),
        scratch: Vec::new(),
        dt,
        steps: 0,
        impacts_done: 0,
        truth: opts.truth,
        acquire: loaded.run.daq.enabled,
        progress: opts.progress,
        steps_per_second: ((1.0 / dt).round() as u64).max(1),
    };
    let result = run_model(loaded, &model, &mut obs);
    let truth_tail = if obs.truth && result.is_ok() {
        obs.finish_truth()
    } else {
        Ok(())
    };
    let (blocks, events) = obs.acq.finish();
    let tail = obs.write(blocks, events).and(truth_tail);
    let clipped: Vec<(String, u64)> = obs
        .acq
        .channels()
        .iter()
        .map(|c| c.name.clone())
        .zip(obs.acq.clipped_counts())
        .collect();
    let mut acq_meta = BTreeMap::new();
    for (name, n) in &clipped {
        acq_meta.insert(format!("clipped_samples.{name}"), n.to_string());
    }
    acq_meta.insert("completed".into(), result.is_ok().to_string());
    let meta = obs.rec.add_metadata("acquisition", acq_meta);
    let record = match obs.rec.finish() {
        Ok(r) => r,
        // After a failed write the writer only says that a write failed
        // before: report that first failure (e.g. the disk full).
        Err(e) => {
            return Err(match (result, tail) {
                (Err(RunError::Output(first)), _) => PipelineError::Run(RunError::Output(first)),
                (_, Err(first)) => PipelineError::Record(RecordError::Io {
                    path: out.to_path_buf(),
                    source: std::io::Error::other(first),
                }),
                _ => e.into(),
            });
        }
    };
    let run = result?;
    tail.map_err(|e| {
        PipelineError::Record(RecordError::Io {
            path: out.to_path_buf(),
            source: std::io::Error::other(e),
        })
    })?;
    meta?;
    Ok(PipelineSummary {
        run,
        record,
        clipped,
        model,
    })
}
