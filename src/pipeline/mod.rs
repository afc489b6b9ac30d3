//! The whole virtual rig in one call: simulate a run, acquire it through the
//! DAQ chain and record every channel, the ground truth and the description
//! of rig, sensors and run to one MCAP file.

use crate::config::{LoadedRun, PedestalState};
use crate::daq::{Acquisition, Block, DaqError, KeyphasorEvent};
use crate::model::{Model, ModelError, Regime};
use crate::record::{
    ChannelId, JsonSchema, JsonText, LogLevel, PREVIEW, RecordError, RecordSummary, Recorder,
    RecorderOptions, SampleFormat, TRUTH_PREVIEW, TruthBlock, TruthSignal, TruthTopicId,
    WaveformChannel, quoted, waveform_topic,
};
use crate::solver::transient::{RunError, RunObserver, RunSummary, run_model};
use crate::solver::{Integrator, SpeedProfile, Watch};
use relay::{Relay, StateView};
use std::collections::BTreeMap;
use std::path::Path;

mod relay;

/// Impact events on `/truth/impacts`.
pub const TRUTH_IMPACTS: JsonSchema = JsonSchema {
    name: "rotordaq.TruthImpacts",
    json: include_str!("../../schemas/truth_impacts.json"),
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
    /// A config value changed after validation does not hold.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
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
    /// Progress of the run on stderr (default off).
    pub progress: crate::progress::ProgressMode,
    /// Also write `<waveform topic>/preview`: every channel decimated by
    /// [`PREVIEW_DECIMATION`] as one JSON number per message, for plotters
    /// such as Foxglove's Plot panel (default false).
    pub foxglove: bool,
    /// Acquire and record on a second thread while the solver steps
    /// (default: when the machine has more than one core). The file is
    /// the same either way; dataset workers, already one per core, keep
    /// it off.
    pub record_thread: bool,
    /// With `record_thread`, also run the acquisition on a thread of its
    /// own, between the solver's and the recording's (default: when the
    /// machine has 3 cores or more; on 2 the three threads measured no
    /// faster than two, docs/performance.md, session 23). The file is the
    /// same either way.
    pub acquire_thread: bool,
}

/// Decimation of the `/preview` topics: 1280 S/s from 10.24 kS/s, flat to
/// 576 Hz (8X of the inner shaft at the paper's 4200 rpm).
pub const PREVIEW_DECIMATION: u64 = 8;

impl PipelineOptions {
    /// The threads of `simulate --threads N`: 0, every core (the default);
    /// 1, the solver's only; 2, the solver's and one for the acquisition
    /// and the recording; 3 or more, one for each.
    pub fn with_threads(mut self, threads: usize) -> Self {
        if threads > 0 {
            self.record_thread = threads > 1;
            self.acquire_thread = threads > 2;
        }
        self
    }
}

impl Default for PipelineOptions {
    fn default() -> Self {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        Self {
            truth: true,
            truth_interval: None,
            recorder: RecorderOptions::new(),
            progress: crate::progress::ProgressMode::Off,
            foxglove: false,
            record_thread: cores > 1,
            acquire_thread: cores > 2,
        }
    }
}

struct Recording<'a> {
    rec: Recorder,
    acq: Acquisition,
    ids: Vec<ChannelId>,
    nodes: Vec<(u32, usize)>,
    model: &'a Model,
    /// Every `truth_stride` steps: a `/truth/contacts` sample.
    contacts_due: Every,
    /// Anti-alias decimator of `/truth/nodes` and `/truth/pedestal`.
    decimator: Decimator,
    scratch: Vec<f64>,
    /// The decimator's last output.
    decimated: Vec<f64>,
    dt: f64,
    steps: u64,
    impacts_done: usize,
    /// The truth blocks being filled (`None` without the truth).
    truth_blocks: Option<TruthBlocks>,
    /// Solver steps per truth sample.
    truth_stride: u64,
    /// `/truth/preview` (`--foxglove`), `None` without it.
    truth_preview: Option<TruthPreview>,
    /// Reused text of a `/truth/impacts` message.
    json_scratch: Vec<u8>,
    /// Per channel: its preview topic and decimator (empty: no preview).
    previews: Vec<(String, Decimator)>,
    /// `/log` (foxglove.Log): impact events summarised so far (None: no
    /// log), and how many of them were at t >= 0.
    log_impacts: Option<usize>,
    logged_impacts: usize,
    truth: bool,
    acquire: bool,
    progress: crate::progress::RunMeter,
    /// Every second of steps: the `/log` of the impacts.
    log_due: Every,
    /// When the acquisition runs on a thread of its own (`relay`): the
    /// blocks and events it drained, in order, one entry per drain this
    /// recording would have made; `acq` then only describes the channels
    /// until the run ends and the acquisition is handed back.
    drained: Option<std::collections::VecDeque<Drained>>,
}

/// The blocks and keyphasor events of one [`Acquisition::drain`].
type Drained = (Vec<Block>, Vec<KeyphasorEvent>);

impl Recording<'_> {
    fn write(&mut self, blocks: Vec<Block>, events: Vec<KeyphasorEvent>) -> Result<(), String> {
        for b in &blocks {
            self.write_preview(b)?;
        }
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

    /// A foxglove.Log message on `/log` at `t`.
    fn log(&mut self, t: f64, level: LogLevel, message: String) -> Result<(), String> {
        self.rec
            .write_log("/log", t.max(0.0), level, "rotordaq simulate", &message)
            .map_err(|e| e.to_string())
    }

    /// One `/log` message per edge with impacts since the last call (level
    /// WARNING: a loose pedestal), at `t`.
    fn log_impacts(&mut self, t: f64, it: &impl StateView) -> Result<(), String> {
        let Some(done) = self.log_impacts else {
            return Ok(());
        };
        let impacts = it.impacts();
        let new = &impacts[done.min(impacts.len())..];
        self.log_impacts = Some(impacts.len());
        let mut per_edge: BTreeMap<usize, (usize, f64, f64)> = BTreeMap::new();
        let t_from = (t - 1.0).max(0.0);
        for ev in new.iter().filter(|e| e.t >= 0.0) {
            self.logged_impacts += 1;
            let e = per_edge.entry(ev.edge).or_insert((0, 0.0, 0.0));
            e.0 += 1;
            e.1 = e.1.max(ev.impulse.abs());
            e.2 = e.2.max(ev.normal_velocity.0.abs());
        }
        for (edge, (n, impulse, speed)) in per_edge {
            let e = &self.model.edges[edge];
            let msg = format!(
                "pedestal {} edge {:?}: {n} impact events in {t_from:.3}-{t:.3} s (largest impulse {impulse:.3e} N s, \
                 largest approach speed {speed:.3e} m/s)",
                self.model.pedestals[e.pedestal].name, e.side
            );
            self.log(t, LogLevel::Warning, msg)?;
        }
        Ok(())
    }

    /// The preview samples block `b` completes.
    fn write_preview(&mut self, b: &Block) -> Result<(), String> {
        let Some((topic, dec)) = self.previews.get_mut(b.channel) else {
            return Ok(());
        };
        let ch = &self.acq.channels()[b.channel];
        let (scale, offset) = (ch.scale, ch.offset);
        #[derive(serde::Serialize)]
        struct Preview {
            value: f64,
        }
        let mut y = Vec::with_capacity(1);
        for (k, &code) in b.codes.iter().enumerate() {
            let x = offset + scale * code as f64;
            if let Some(j) = dec.push(b.first_index as i64 + k as i64, &[x], &mut y)
                && j >= 0
            {
                self.rec
                    .write_json(
                        topic,
                        PREVIEW.name,
                        PREVIEW.json,
                        j as f64 * b.dt,
                        &Preview { value: y[0] },
                    )
                    .map_err(|e| e.to_string())?;
            }
        }
        Ok(())
    }

    /// The decimator's input: x, y of every truth node, then Zx, Zy, theta
    /// of every pedestal.
    fn truth_state(&self, it: &impl StateView, out: &mut Vec<f64>) {
        out.clear();
        let u = it.u();
        for &(_, d) in &self.nodes {
            out.extend([u[d], u[d + 1]]);
        }
        for p in &self.model.pedestals {
            let d = p.geometry.dof;
            out.extend(&u[d..d + 3]);
        }
    }

    /// Sample `j` of `/truth/nodes` and `/truth/pedestal` from the
    /// decimated state `x` (layout of [`Recording::truth_state`]).
    fn write_truth_sample(&mut self, j: u64, x: &[f64]) -> Result<(), String> {
        let Some(tb) = &mut self.truth_blocks else {
            return Ok(());
        };
        let t = (j * self.truth_stride) as f64 * self.dt;
        tb.nodes.push(j, t, x.iter().copied());
        tb.pedestal
            .push(j, t, x[2 * self.nodes.len()..].iter().copied());
        tb.write_full(&mut self.rec).map_err(|e| e.to_string())?;
        let Some(p) = &mut self.truth_preview else {
            return Ok(());
        };
        match p.decimator.push(j as i64, x, &mut p.y) {
            Some(k) if k >= 0 => {
                let sample: BTreeMap<&str, f64> = p
                    .keys
                    .iter()
                    .map(String::as_str)
                    .zip(p.y.iter().copied())
                    .collect();
                let t = k as f64 * p.interval;
                self.rec
                    .write_json(
                        TRUTH_PREVIEW_TOPIC,
                        TRUTH_PREVIEW.name,
                        TRUTH_PREVIEW.json,
                        t,
                        &sample,
                    )
                    .map_err(|e| e.to_string())
            }
            _ => Ok(()),
        }
    }

    /// `/truth/contacts` (exact samples) and the impacts since the last call.
    fn write_contacts(&mut self, t: f64, it: &impl StateView) -> Result<(), String> {
        let r = |e: RecordError| e.to_string();
        let Some(tb) = &mut self.truth_blocks else {
            return Ok(());
        };
        let lifts = it.lifts();
        let regimes = it.regimes();
        let j = tb.contacts.next_index;
        // per edge of each pedestal in turn: lift, regime (as registered)
        let values = tb
            .edge_order
            .iter()
            .flat_map(|&k| [lifts[k], f64::from(regimes[k].code())]);
        tb.contacts.push(j, t, values);
        tb.write_full(&mut self.rec).map_err(r)?;
        let tb: &TruthBlocks = tb;
        let impacts = it.impacts();
        while self.impacts_done < impacts.len() {
            let ev = &impacts[self.impacts_done];
            self.impacts_done += 1;
            if ev.t < 0.0 {
                continue;
            }
            let e = &self.model.edges[ev.edge];
            let side = &tb.sides[e.side as usize];
            let ped = &tb.pedestal_names[e.pedestal];
            let mut text = std::mem::take(&mut self.json_scratch);
            text.clear();
            impact_json(&mut JsonText(&mut text), side, ped, ev);
            let written = self.rec.write_json_bytes(
                "/truth/impacts",
                TRUTH_IMPACTS.name,
                TRUTH_IMPACTS.json,
                ev.t,
                &text,
            );
            self.json_scratch = text;
            written.map_err(r)?;
        }
        Ok(())
    }
}

/// Topic of the decimated truth for plotters (`--foxglove`).
pub const TRUTH_PREVIEW_TOPIC: &str = "/truth/preview";

/// `/truth/preview`: the `/truth/nodes` and `/truth/pedestal` samples
/// decimated by [`PREVIEW_DECIMATION`] (as the channels' previews), one
/// JSON object of numbers per sample.
struct TruthPreview {
    /// Per entry of the truth state: its key, `node13_x`, `<pedestal>_zy`.
    keys: Vec<String>,
    decimator: Decimator,
    /// Truth sample interval, s.
    interval: f64,
    y: Vec<f64>,
}

/// MCAP Channel metadata of a preview topic decimating `rate` (S/s).
fn preview_metadata(rate: f64) -> BTreeMap<String, String> {
    let out = rate / PREVIEW_DECIMATION as f64;
    [
        ("sample_rate_hz", out.to_string()),
        ("decimation", PREVIEW_DECIMATION.to_string()),
        ("bandwidth_hz", (0.45 * out).to_string()),
        (
            "filter",
            "linear-phase FIR, delay removed; ripple within 2e-5 to 0.45 of the preview rate, >= 100 dB down from 0.55".to_string(),
        ),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

/// Samples per ground-truth block: 0.1 s of samples, 1 to [`TRUTH_BLOCK_MAX`].
const TRUTH_BLOCK_S: f64 = 0.1;
/// Most samples per signal in one ground-truth block (512 KiB of f64).
const TRUTH_BLOCK_MAX: u64 = 65_536;

/// The ground-truth topics' blocks being filled, and the text of the
/// `/truth/impacts` messages' fixed members.
struct TruthBlocks {
    nodes: TruthTopic,
    pedestal: TruthTopic,
    contacts: TruthTopic,
    /// The model's edges in the order of the contact signals.
    edge_order: Vec<usize>,
    /// Per pedestal: its name, quoted.
    pedestal_names: Vec<Vec<u8>>,
    /// `"A"`, `"B"`, by [`crate::config::Side`] value.
    sides: [Vec<u8>; 2],
}

/// One ground-truth topic: its handle and its block being filled.
struct TruthTopic {
    id: TruthTopicId,
    block: TruthBlock,
    /// Samples per block.
    len: u32,
    /// Index of the next sample.
    next_index: u64,
}

impl TruthTopic {
    fn new(id: TruthTopicId, dt: f64, len: u32, signals: Vec<TruthSignal>) -> Self {
        let block = TruthBlock {
            dt,
            signals: signals
                .into_iter()
                .map(|mut s| {
                    s.values = Vec::with_capacity(len as usize);
                    s
                })
                .collect(),
            ..TruthBlock::default()
        };
        Self {
            id,
            block,
            len,
            next_index: 0,
        }
    }

    /// Appends sample `j` at time `t`: one value per signal, in order.
    fn push(&mut self, j: u64, t: f64, values: impl Iterator<Item = f64>) {
        if self.block.count == 0 {
            self.block.t0 = t;
            self.block.first_index = j;
        }
        for (s, v) in self.block.signals.iter_mut().zip(values) {
            s.values.push(v);
        }
        self.block.count += 1;
        self.next_index = j + 1;
    }

    /// Writes the block if it holds `min` samples or more (and at least
    /// one, and a signal) and starts the next one.
    fn write_if(&mut self, rec: &mut Recorder, min: u32) -> Result<(), RecordError> {
        if self.block.count < min.max(1) {
            return Ok(());
        }
        let written = match self.block.signals.is_empty() {
            true => Ok(()),
            false => rec.write_truth_block(self.id, &self.block),
        };
        self.block.count = 0;
        for s in &mut self.block.signals {
            s.values.clear();
        }
        written
    }
}

impl TruthBlocks {
    /// The truth topics of `model` registered in `rec` with their Channel
    /// `meta`data (`[nodes, pedestal, contacts]`), their signals, in
    /// blocks of [`TRUTH_BLOCK_S`] at sample interval `interval`.
    fn new(
        rec: &mut Recorder,
        model: &Model,
        nodes: &[(u32, usize)],
        interval: f64,
        meta: [BTreeMap<String, String>; 3],
    ) -> Result<Self, RecordError> {
        let side = |s: crate::config::Side| serde_json::to_vec(&s).unwrap_or_default();
        let sides = [side(crate::config::Side::A), side(crate::config::Side::B)];
        let side_name = |s: crate::config::Side| format!("{s:?}");
        let len = ((TRUTH_BLOCK_S / interval).round() as u64).clamp(1, TRUTH_BLOCK_MAX) as u32;
        let signal = |name: String, unit: &str, quantity: &str| TruthSignal {
            name,
            unit: unit.into(),
            quantity: quantity.into(),
            ..TruthSignal::default()
        };
        let node_signals = nodes
            .iter()
            .flat_map(|&(id, _)| {
                ["x", "y"].map(|q| TruthSignal {
                    node: id,
                    ..signal(format!("{id}.{q}"), "m", q)
                })
            })
            .collect();
        let pedestal_signals = model
            .pedestals
            .iter()
            .flat_map(|p| {
                [("zx", "m"), ("zy", "m"), ("theta", "rad")].map(|(q, unit)| TruthSignal {
                    pedestal: p.name.clone(),
                    ..signal(format!("{}.{q}", p.name), unit, q)
                })
            })
            .collect();
        let mut edge_order = Vec::new();
        let mut contact_signals = Vec::new();
        for (p, ped) in model.pedestals.iter().enumerate() {
            for (k, e) in model
                .edges
                .iter()
                .enumerate()
                .filter(|(_, e)| e.pedestal == p)
            {
                edge_order.push(k);
                let edge = side_name(e.side);
                let of = |s: TruthSignal| TruthSignal {
                    pedestal: ped.name.clone(),
                    edge: edge.clone(),
                    ..s
                };
                contact_signals.push(of(signal(format!("{}.{edge}.lift", ped.name), "m", "lift")));
                contact_signals.push(of(TruthSignal {
                    levels: Regime::ALL.iter().map(|r| r.name().to_string()).collect(),
                    ..signal(format!("{}.{edge}.regime", ped.name), "", "regime")
                }));
            }
        }
        let [m_nodes, m_pedestal, m_contacts] = meta;
        Ok(Self {
            nodes: TruthTopic::new(
                rec.add_truth_channel("/truth/nodes", &m_nodes)?,
                interval,
                len,
                node_signals,
            ),
            pedestal: TruthTopic::new(
                rec.add_truth_channel("/truth/pedestal", &m_pedestal)?,
                interval,
                len,
                pedestal_signals,
            ),
            contacts: TruthTopic::new(
                rec.add_truth_channel("/truth/contacts", &m_contacts)?,
                interval,
                len,
                contact_signals,
            ),
            edge_order,
            pedestal_names: model.pedestals.iter().map(|p| quoted(&p.name)).collect(),
            sides,
        })
    }

    /// Writes the blocks that are full.
    fn write_full(&mut self, rec: &mut Recorder) -> Result<(), RecordError> {
        for t in [&mut self.nodes, &mut self.pedestal, &mut self.contacts] {
            t.write_if(rec, t.len)?;
        }
        Ok(())
    }

    /// Writes every block that holds samples (at the end of the run, or
    /// after a failure: nothing sampled is lost).
    fn write_partial(&mut self, rec: &mut Recorder) -> Result<(), RecordError> {
        let mut first = Ok(());
        for t in [&mut self.nodes, &mut self.pedestal, &mut self.contacts] {
            let r = t.write_if(rec, 1);
            first = first.and(r);
        }
        first
    }
}

/// A `/truth/impacts` message (keys sorted, as the `serde_json::Value` map
/// it used to be built as) from the edge's quoted `side` and the
/// pedestal's quoted `name`.
fn impact_json(j: &mut JsonText, side: &[u8], name: &[u8], ev: &crate::solver::ImpactEvent) {
    let kind = match ev.kind {
        crate::solver::ImpactKind::Foundation => &b"\"foundation\""[..],
        crate::solver::ImpactKind::Cap => b"\"cap\"",
    };
    j.raw(b"{\"edge\":")
        .raw(side)
        .raw(b",\"impulse\":")
        .f64(ev.impulse)
        .raw(b",\"kind\":")
        .raw(kind)
        .raw(b",\"normal_velocity_after\":")
        .f64(ev.normal_velocity.1)
        .raw(b",\"normal_velocity_before\":")
        .f64(ev.normal_velocity.0)
        .raw(b",\"pedestal\":")
        .raw(name)
        .raw(b",\"restitution\":")
        .f64(ev.restitution)
        .raw(b",\"time\":")
        .f64(ev.t)
        .raw(b"}");
}

impl RunObserver for Recording<'_> {
    fn progress(&mut self, done: u64, _total: u64, run_in: bool) {
        self.progress.update(done, run_in);
    }
    fn dofs(&self) -> Option<Watch> {
        Some(self.watch())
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
        self.run_in_state(k, n, it)
    }
    fn step(&mut self, t: f64, it: &Integrator) -> Result<(), String> {
        self.state(t, it)
    }
    /// Recording on the solver's thread means one thread (`--threads 1`,
    /// or a dataset worker beside others): no helper either.
    fn prebuild_bases(&self) -> bool {
        false
    }
}

impl Recording<'_> {
    /// The DOFs the acquisition and the truth read.
    fn watch(&self) -> Watch {
        let mut w = if self.acquire {
            self.acq.state_dofs()
        } else {
            Watch::default()
        };
        w.u.extend(self.truth_dofs());
        w
    }

    /// The displacements the truth reads (none without the truth).
    fn truth_dofs(&self) -> Vec<usize> {
        let mut u = Vec::new();
        if self.truth {
            for &(_, n) in &self.nodes {
                u.extend([n, n + 1]);
            }
            for p in &self.model.pedestals {
                let g = p.geometry.dof;
                u.extend(g..g + 3);
            }
        }
        u
    }

    /// [`RunObserver::run_in_step`] from any view of the state.
    fn run_in_state(&mut self, k: u64, n: u64, it: &impl StateView) -> Result<(), String> {
        if self.acquire && self.drained.is_none() {
            self.acq.push_run_in(k, n, it.u(), it.v(), it.a());
        }
        if self.truth && k + self.decimator.delay >= n {
            let mut x = std::mem::take(&mut self.scratch);
            self.truth_state(it, &mut x);
            // an output index < 0 is before t = 0: not written
            self.decimator
                .push(k as i64 - n as i64, &x, &mut self.decimated);
            self.scratch = x;
        }
        Ok(())
    }

    /// [`RunObserver::step`] from any view of the state.
    fn state(&mut self, t: f64, it: &impl StateView) -> Result<(), String> {
        // (ticks every step, the truth on or off)
        let contacts_due = self.contacts_due.hit();
        if self.acquire && self.drained.is_none() {
            self.acq.push(t, it.u(), it.v(), it.a());
        }
        if self.truth {
            let mut x = std::mem::take(&mut self.scratch);
            self.truth_state(it, &mut x);
            let done = self.push_truth(&x);
            self.scratch = x;
            done?;
            if contacts_due {
                self.write_contacts(t, it)?;
            }
        }
        self.steps += 1;
        if self.log_due.hit() {
            self.log_impacts(t, it)?;
        }
        if self.steps.is_multiple_of(256) {
            let (b, e) = match &mut self.drained {
                Some(q) => q.pop_front().unwrap_or_default(),
                None => self.acq.drain(),
            };
            self.write(b, e)?;
        }
        Ok(())
    }
}

impl Recording<'_> {
    /// The decimated truth samples of the last `delay` steps, the state held
    /// at its last value past the end (`complete`: the run reached its end),
    /// then every block that holds samples.
    fn finish_truth(&mut self, complete: bool) -> Result<(), String> {
        let last = self.scratch.clone();
        let tail = (0..self.decimator.delay * u64::from(complete)).try_for_each(|_| {
            self.push_truth(&last)?;
            self.steps += 1;
            Ok::<_, String>(())
        });
        let partial = match &mut self.truth_blocks {
            Some(tb) => tb.write_partial(&mut self.rec).map_err(|e| e.to_string()),
            None => Ok(()),
        };
        tail.and(partial)
    }

    /// Pushes the truth state of step `steps` and writes the decimated
    /// sample it completes, if any (the sample `delay` steps before).
    fn push_truth(&mut self, x: &[f64]) -> Result<(), String> {
        let mut y = std::mem::take(&mut self.decimated);
        let done = self.decimator.push(self.steps as i64, x, &mut y);
        let written = match done {
            Some(j) if j >= 0 => self.write_truth_sample(j as u64 / self.truth_stride, &y),
            _ => Ok(()),
        };
        self.decimated = y;
        written
    }
}

/// `k % n == 0` for a count `k` that goes up by one per call, without a
/// division per step.
struct Every {
    n: u64,
    /// `k % n` of the next call.
    phase: u64,
}

impl Every {
    /// Counting from `k = first`.
    fn new(n: u64, first: u64) -> Self {
        Self {
            n,
            phase: first % n,
        }
    }

    /// Whether the current `k` is a multiple of `n`; then counts one.
    #[inline]
    fn hit(&mut self) -> bool {
        let hit = self.phase == 0;
        self.phase += 1;
        if self.phase == self.n {
            self.phase = 0;
        }
        hit
    }
}

/// Anti-alias decimation of the sampled truth (`/truth/nodes`,
/// `/truth/pedestal`): linear-phase FIR stages, each run at its own input
/// rate. For a stride `a b` (a, b >= 2) the first stage filters the solver
/// rate and keeps every `a`th step (flat to 0.45 of the truth rate, >= 100
/// dB down from where its images fold onto that band), the second is the
/// ideal delta-sigma design of the DAQ
/// ([`crate::daq::filter::delta_sigma_taps`]) for the truth rate at the
/// first stage's rate; a prime stride has the one stage at the solver rate.
/// Together: ripple within 2e-5 to 0.45 of the truth rate, >= 100 dB down
/// from 0.55 of it, like the one long filter they replace at a fraction
/// of its cost (2 x 67 + 133 multiplications per output and quantity
/// instead of 657 for the default 10 kS/s at dt 1e-5 s). Their delay of
/// `delay` steps is removed by writing each sample that many steps late.
/// A stride of 1 needs no filter.
struct Decimator {
    stages: Vec<FirStage>,
    /// Output of each stage but the last (the next one's input).
    mid: Vec<Vec<f64>>,
    /// Total delay, solver steps.
    delay: u64,
}

/// One FIR stage of a [`Decimator`], decimating by `factor`.
struct FirStage {
    taps: Vec<f64>,
    factor: u64,
    /// Delay, input samples: `(taps.len() - 1) / 2`.
    delay: i64,
    /// Per quantity, a doubled ring of its last `taps.len()` inputs
    /// (`2 len` values, entries `r` and `r + len` equal), so that a window
    /// is one contiguous slice.
    ring: Vec<f64>,
    width: usize,
    /// Next entry to write, in `0..taps.len()`.
    next: usize,
    /// The last input's `index - delay` and its remainder by `factor`
    /// (the next one's follows without a division).
    phase: Option<(i64, i64)>,
}

impl FirStage {
    fn new(taps: Vec<f64>, factor: u64) -> Self {
        Self {
            delay: (taps.len() as i64 - 1) / 2,
            taps,
            factor,
            ring: Vec::new(),
            width: 0,
            next: 0,
            phase: None,
        }
    }

    /// Adds input `index` (the first one also fills the past); returns the
    /// index of the output sample now complete, if it is one to keep.
    fn push(&mut self, index: i64, x: &[f64]) -> Option<i64> {
        let l = self.taps.len();
        if self.ring.is_empty() {
            self.width = x.len();
            self.ring = x
                .iter()
                .flat_map(|&v| std::iter::repeat_n(v, 2 * l))
                .collect();
        } else {
            for (q, &v) in x.iter().enumerate() {
                self.ring[2 * l * q + self.next] = v;
                self.ring[2 * l * q + self.next + l] = v;
            }
        }
        self.next += 1;
        if self.next == l {
            self.next = 0;
        }
        let c = index - self.delay;
        let f = self.factor as i64;
        let r = match self.phase {
            Some((last, r)) if last + 1 == c => {
                if r + 1 == f {
                    0
                } else {
                    r + 1
                }
            }
            _ => c.rem_euclid(f),
        };
        self.phase = Some((c, r));
        (r == 0).then(|| c.div_euclid(f))
    }

    /// The filtered input `delay` samples before the newest, into `y`.
    fn output(&self, y: &mut Vec<f64>) {
        let l = self.taps.len();
        y.clear();
        // entries next .. next + len: oldest to newest
        let window = |q: usize| {
            let start = 2 * l * q + self.next;
            &self.ring[start..start + l]
        };
        // four quantities at a time, the last quad repeating its last one
        for q0 in (0..self.width).step_by(4) {
            let last = self.width - 1;
            let s =
                crate::linalg::dots(&self.taps, [0, 1, 2, 3].map(|i| window((q0 + i).min(last))));
            y.extend(&s[..(self.width - q0).min(4)]);
        }
    }
}

impl Decimator {
    fn new(stride: u64, dt: f64) -> Self {
        use crate::daq::filter::{delta_sigma_taps, lowpass_taps};
        let fs = 1.0 / (stride as f64 * dt);
        // the split a * b with the fewest multiplications per output
        let split = (2..stride)
            .filter(|a| stride.is_multiple_of(*a) && stride / a >= 2)
            .map(|a| {
                let b = stride / a;
                let fs1 = b as f64 * fs;
                let first = lowpass_taps(0.45 * fs, fs1 - 0.55 * fs, dt);
                let second = delta_sigma_taps(fs, a as f64 * dt);
                let cost = b as usize * first.len() + second.len();
                (cost, a, first, second)
            })
            .min_by_key(|s| s.0);
        let stages = match split {
            _ if stride == 1 => vec![FirStage::new(vec![1.0], 1)],
            Some((_, a, first, second)) => {
                vec![FirStage::new(first, a), FirStage::new(second, stride / a)]
            }
            None => vec![FirStage::new(delta_sigma_taps(fs, dt), stride)],
        };
        let mut delay = 0;
        let mut scale = 1;
        for s in &stages {
            delay += s.delay as u64 * scale;
            scale *= s.factor;
        }
        let mid = vec![Vec::new(); stages.len() - 1];
        Self { stages, mid, delay }
    }

    /// Adds the state at step `index` (t = index dt); returns the step of
    /// the decimated sample now complete, if any, with its value in `y`.
    fn push(&mut self, index: i64, x: &[f64], y: &mut Vec<f64>) -> Option<i64> {
        let (mut k, mut scale) = (index, 1);
        for (i, s) in self.stages.iter_mut().enumerate() {
            let input = if i == 0 { x } else { &self.mid[i - 1] };
            k = s.push(k, input)?;
            scale *= s.factor as i64;
            if i == self.mid.len() {
                s.output(y);
            } else {
                s.output(&mut self.mid[i]);
            }
        }
        Some(k * scale)
    }

    /// Filter taps of every stage.
    fn taps(&self) -> usize {
        self.stages.iter().map(|s| s.taps.len()).sum()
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
    } else if dec.taps() == 1 {
        (
            "none: every solver step".to_string(),
            format!("0 to {} Hz (the solver's Nyquist)", short(0.5 * rate)),
        )
    } else {
        let mut rate_in = 1.0 / dt;
        let stages: Vec<String> = dec
            .stages
            .iter()
            .map(|s| {
                let text = format!(
                    "{} taps at {} Hz, every {}th sample kept",
                    s.taps.len(),
                    short(rate_in),
                    s.factor
                );
                rate_in /= s.factor as f64;
                text
            })
            .collect();
        (
            format!(
                "anti-alias: linear-phase FIR stages ({}), delay removed (zero phase)",
                stages.join("; ")
            ),
            format!(
                "flat (ripple 2e-5) to {} Hz, -6 dB at {} Hz, >= 100 dB down from {} Hz",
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

/// The pedestal state in words, e.g. `loose (inner_roller_pedestal side B)`.
fn fault_state(run: &crate::config::RunConfig) -> String {
    match &run.fault {
        Some(f) if f.state == PedestalState::Loose => {
            format!("loose ({} side {:?})", f.pedestal, f.loose_side)
        }
        Some(f) => format!("normal ({})", f.pedestal),
        None => "normal".into(),
    }
}

/// The `run` metadata entries.
fn run_metadata(loaded: &LoadedRun, seed: u64, start_ns: u64) -> BTreeMap<String, String> {
    let run = &loaded.run;
    let mut m = BTreeMap::new();
    // t = 0 of the message times (`docs/recording.md`, "Timeline")
    m.insert("start_time".into(), run.start_time.clone());
    m.insert("start_time_ns".into(), start_ns.to_string());
    m.insert("case".into(), run.case.clone());
    m.insert("fault_state".into(), fault_state(run));
    m.insert("simulated".into(), "true".into());
    m.insert("source".into(), "rotordaq simulate".into());
    m.insert("software_version".into(), env!("CARGO_PKG_VERSION").into());
    m.insert("seed".into(), seed.to_string());
    m.insert("solver_method".into(), run.method().name().into());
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
    let start_ns = loaded.run.start_time_ns().map_err(|e| {
        loaded.run_source.invalid(
            "start_time",
            format!("{} ({e})", crate::config::timestamp::EXPECTED),
        )
    })?;
    let mut rec = Recorder::create(out, opts.recorder.clone().start_time_ns(start_ns))?;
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
    rec.add_metadata("run", run_metadata(loaded, seed, start_ns))?;
    for src in [&loaded.run_source, &loaded.rig_source] {
        let name = src
            .path
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_else(|| "config.toml".into());
        rec.add_attachment(&name, "application/toml", src.text.as_bytes(), start_ns)?;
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
    // designed once: the metadata describes the filter that runs
    let decimator = Decimator::new(truth_stride, dt);
    let mut previews = Vec::new();
    if opts.foxglove && loaded.run.daq.enabled {
        for ch in acq.channels() {
            let topic = format!("{}/preview", waveform_topic(&ch.device, &ch.name));
            let mut meta = preview_metadata(ch.sample_rate);
            meta.insert("channel".into(), ch.name.clone());
            meta.insert("unit".into(), ch.unit.to_string());
            rec.add_json_channel(&topic, PREVIEW.name, PREVIEW.json, &meta)?;
            previews.push((
                topic,
                Decimator::new(PREVIEW_DECIMATION, 1.0 / ch.sample_rate),
            ));
        }
    }
    let nodes = loaded
        .run
        .output
        .nodes
        .iter()
        .filter_map(|&n| model.node_dof(n).map(|d| (n, d)))
        .collect::<Vec<_>>();
    let truth_preview = match opts.foxglove && opts.truth {
        true => {
            let interval = truth_stride as f64 * dt;
            let mut keys: Vec<String> = nodes
                .iter()
                .flat_map(|&(id, _)| ["x", "y"].map(|q| format!("node{id}_{q}")))
                .collect();
            for p in &model.pedestals {
                keys.extend(["zx", "zy", "theta"].map(|q| format!("{}_{q}", p.name)));
            }
            let meta = preview_metadata(1.0 / interval);
            rec.add_json_channel(
                TRUTH_PREVIEW_TOPIC,
                TRUTH_PREVIEW.name,
                TRUTH_PREVIEW.json,
                &meta,
            )?;
            Some(TruthPreview {
                keys,
                decimator: Decimator::new(PREVIEW_DECIMATION, interval),
                interval,
                y: Vec::new(),
            })
        }
        false => None,
    };
    let truth_blocks = match opts.truth {
        true => {
            let meta = [true, true, false].map(|f| truth_metadata(&decimator, truth_stride, dt, f));
            let interval = truth_stride as f64 * dt;
            Some(TruthBlocks::new(&mut rec, &model, &nodes, interval, meta)?)
        }
        false => None,
    };
    let mut obs = Recording {
        rec,
        acq,
        ids,
        nodes,
        model: &model,
        contacts_due: Every::new(truth_stride, 0),
        decimator,
        scratch: Vec::new(),
        decimated: Vec::new(),
        dt,
        steps: 0,
        impacts_done: 0,
        truth_blocks,
        truth_stride,
        truth_preview,
        json_scratch: Vec::new(),
        previews,
        log_impacts: opts.foxglove.then_some(0),
        logged_impacts: 0,
        truth: opts.truth,
        acquire: loaded.run.daq.enabled,
        progress: crate::progress::RunMeter::new(
            opts.progress,
            loaded.run.solver.run_in,
            loaded.run.solver.duration,
            dt,
        ),
        // due after steps that are whole seconds (the first after 1 s)
        log_due: Every::new(((1.0 / dt).round() as u64).max(1), 1),
        drained: None,
    };
    if opts.foxglove {
        let msg = format!(
            "run start: {} ({} solver; {})",
            loaded.run.case,
            loaded.run.method().name(),
            fault_state(&loaded.run)
        );
        obs.log(0.0, LogLevel::Info, msg)
            .map_err(|e| PipelineError::Run(RunError::Output(e)))?;
    }
    let (result, mut obs) = if opts.record_thread {
        let (result, back) = std::thread::scope(|scope| {
            let mut relay = Relay::start(scope, obs, &model, opts.acquire_thread);
            let result = run_model(loaded, &model, &mut relay);
            (result, relay.finish())
        });
        let (obs, recorded) = back.map_err(|e| PipelineError::Run(RunError::Output(e)))?;
        // an error of the recording's last batch
        let result = match (result, recorded) {
            (Ok(_), Err(e)) => Err(RunError::Output(e)),
            (r, _) => r,
        };
        (result, obs)
    } else {
        let result = run_model(loaded, &model, &mut obs);
        (result, obs)
    };
    let truth_tail = if obs.truth {
        obs.finish_truth(result.is_ok())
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
    let log_end = if obs.log_impacts.is_some() {
        let msg = match &result {
            Ok(_) => format!(
                "run end: {} pedestal impact events in the output",
                obs.logged_impacts
            ),
            Err(e) => format!("run failed: {e}"),
        };
        let level = if result.is_ok() {
            LogLevel::Info
        } else {
            LogLevel::Error
        };
        obs.log(loaded.run.solver.duration, level, msg)
    } else {
        Ok(())
    };
    let tail = tail.and(log_end);
    let mut acq_meta = BTreeMap::new();
    for (name, n) in &clipped {
        acq_meta.insert(format!("clipped_samples.{name}"), n.to_string());
    }
    acq_meta.insert("completed".into(), result.is_ok().to_string());
    let meta = obs.rec.add_metadata("acquisition", acq_meta);
    // the rub's ground truth over the output (`docs/recording.md`), only
    // for a run with a rub
    let meta = match &result {
        Ok(RunSummary { rub: Some(t), .. }) => meta.and_then(|_| {
            let mut m = BTreeMap::new();
            m.insert("contacts".into(), t.contacts.to_string());
            m.insert("contact_fraction".into(), t.contact_fraction().to_string());
            m.insert("max_penetration_m".into(), t.max_penetration.to_string());
            m.insert("steps".into(), t.steps.to_string());
            obs.rec.add_metadata("truth_rub", m)
        }),
        _ => meta,
    };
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

#[cfg(test)]
mod tests {
    use super::Decimator;
    use std::f64::consts::PI;

    /// Values that exercise serde_json's float formatting (signed zeros,
    /// subnormals, exponent switches, integer values, non-finite ones).
    const AWKWARD: [f64; 16] = [
        -0.0,
        0.0,
        1e-300,
        -5e-324,
        2.2250738585072014e-308 / 7.0,
        1e21,
        -1e22,
        1e15,
        4200.0,
        -1.0,
        1.0 / 3.0,
        -2.718281828459045e-7,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        123456.789,
    ];

    /// The hand-written `/truth/impacts` messages have the bytes
    /// serde_json gives for the `json!` map they replace.
    #[test]
    fn impact_json_is_serde_json_bytes() {
        use super::{JsonText, impact_json, quoted};
        use crate::config::Side;
        use crate::solver::{ImpactEvent, ImpactKind};
        let text = |f: &dyn Fn(&mut JsonText)| {
            let mut v = Vec::new();
            f(&mut JsonText(&mut v));
            String::from_utf8(v).unwrap()
        };
        let name = "inner \"roller\" pedestal";
        let qname = quoted(name);
        let n = AWKWARD.len();
        for i in 0..n {
            let v = |k: usize| AWKWARD[(i + 5 * k) % n];
            let t = v(7);
            let ev = ImpactEvent {
                t,
                edge: 1,
                kind: [ImpactKind::Foundation, ImpactKind::Cap][i % 2],
                normal_velocity: (v(8), v(9)),
                zy_dot: (0.0, 0.0),
                theta_dot: (0.0, 0.0),
                impulse: v(10),
                held_impulse: None,
                restitution: v(11),
                lift: v(12),
            };
            let want = serde_json::json!({
                "time": ev.t, "pedestal": name, "edge": format!("{:?}", Side::B),
                "kind": ev.kind, "normal_velocity_before": ev.normal_velocity.0,
                "normal_velocity_after": ev.normal_velocity.1,
                "impulse": ev.impulse, "restitution": ev.restitution,
            });
            let side = quoted("B");
            let got = text(&|j| impact_json(j, &side, &qname, &ev));
            assert_eq!(got, serde_json::to_string(&want).unwrap());
        }
    }

    /// Largest |output - expected| over the settled outputs of a unit cosine
    /// at `f` Hz through the decimator, `expected` being the cosine itself
    /// (`pass`) or zero.
    fn worst(stride: u64, dt: f64, f: f64, pass: bool) -> f64 {
        let mut d = Decimator::new(stride, dt);
        let mut y = Vec::new();
        let mut worst = 0.0f64;
        let settle = 2 * d.delay as i64;
        for n in 0..(settle + 200 * stride as i64) {
            let x = [(2.0 * PI * f * n as f64 * dt).cos(), 0.5];
            if let Some(j) = d.push(n, &x, &mut y)
                && j >= settle
            {
                let want = if pass {
                    (2.0 * PI * f * j as f64 * dt).cos()
                } else {
                    0.0
                };
                worst = worst.max((y[0] - want).abs());
                // DC passes exactly (unit DC gain of each stage)
                assert!((y[1] - 0.5).abs() < 1e-12, "DC {}", y[1]);
                assert_eq!(j % stride as i64, 0);
            }
        }
        worst
    }

    #[test]
    fn truth_decimator_meets_its_stated_band() {
        // 10 kS/s truth of a 100 kHz run (the default), a prime and another
        // composite stride
        for (stride, dt) in [(10u64, 1e-5), (7, 1e-5), (12, 2e-5)] {
            let rate = 1.0 / (stride as f64 * dt);
            for r in [0.01, 0.2, 0.33, 0.449] {
                let e = worst(stride, dt, r * rate, true);
                assert!(e < 2e-5, "stride {stride}: {r} x rate passes within {e}");
            }
            // >= 100 dB down from 0.55 of the rate, images included
            for r in [0.551, 0.7, 1.0, 1.45, 1.6, 2.3, 3.7, 4.5] {
                let f = r * rate;
                if f < 0.5 / dt {
                    let e = worst(stride, dt, f, false);
                    assert!(e < 1e-5, "stride {stride}: {r} x rate leaks {e}");
                }
            }
        }
    }

    #[test]
    fn truth_decimator_is_cheap_and_its_delay_is_whole_steps() {
        let d = Decimator::new(10, 1e-5);
        assert_eq!(d.stages.len(), 2);
        // multiplications per output: 2 x 67 + 133, against 657 for one
        // filter at the solver rate
        let per_output: usize = d.stages[0].taps.len() * 2 + d.stages[1].taps.len();
        let single = crate::daq::filter::delta_sigma_taps(1e4, 1e-5).len();
        assert_eq!((d.stages[0].taps.len(), d.stages[1].taps.len()), (67, 133));
        assert!(per_output * 2 < single, "{per_output} vs {single}");
        let want = d.stages[0].delay as u64 + 5 * d.stages[1].delay as u64;
        assert_eq!(d.delay, want);
        let one = Decimator::new(1, 1e-5);
        assert_eq!((one.delay, one.taps()), (0, 1));
    }
}
