//! `rotordaq._rotordaq`: the native half of the Python package.
//!
//! Every function goes through the rotordaq library's public API, the same
//! calls as the CLI: `simulate` runs [`simulate_to_mcap`] into a temporary
//! MCAP and reads it back with [`Recording`] (so the arrays are what
//! `rotordaq simulate` records, bit for bit), `read` opens a log (other
//! formats through [`import_to_mcap`], as `rotordaq import`), `analyze` and
//! `dataset` return the library's serde JSON, which the Python layer
//! parses. The work runs with the GIL released; the Python layer
//! (`rotordaq/__init__.py`) turns the plain dicts built here into its
//! dataclasses. Errors become the exception classes of `rotordaq._errors`.

use numpy::{IntoPyArray, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rotordaq::config::{ConfigError, DEFAULT_RUN, Kind as ConfigKind, LoadedRun, Method, Source};
use rotordaq::dataset::{DatasetOptions, Shard, Sweep, SweepError, merge, run_sweep};
use rotordaq::import::{ImportError, ImportOptions, Mapping, import_to_mcap};
use rotordaq::model::Regime;
use rotordaq::pipeline::{PipelineError, PipelineOptions, simulate_to_mcap};
use rotordaq::progress::ProgressMode;
use rotordaq::recording::{Recording, RecordingError};
use rotordaq::report::{AnalyzeOptions, analyze as analyze_report, parse_slow_roll, parse_speeds};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------- errors

/// A failure, by the Python exception class it becomes (`rotordaq._errors`).
#[derive(Debug)]
enum Failure {
    /// `NotFoundError` (a `FileNotFoundError`).
    NotFound(String),
    /// `FileError` (an `OSError`): a file that exists but cannot be read or
    /// written.
    Os(String),
    /// `ConfigError` (a `ValueError`): a config, sweep or option value.
    Config(String),
    /// `DataError` (a `ValueError`): the content of a log or recording.
    Data(String),
    /// `SimulationError` (a `RuntimeError`): the solver failed.
    Simulation(String),
    /// `Error`: anything else the library reports.
    Other(String),
}

type Res<T> = Result<T, Failure>;

impl Failure {
    fn io(kind: std::io::ErrorKind, message: String) -> Self {
        if kind == std::io::ErrorKind::NotFound {
            Failure::NotFound(message)
        } else {
            Failure::Os(message)
        }
    }

    fn into_py(self, py: Python<'_>) -> PyErr {
        let (class, message) = match self {
            Failure::NotFound(m) => ("NotFoundError", m),
            Failure::Os(m) => ("FileError", m),
            Failure::Config(m) => ("ConfigError", m),
            Failure::Data(m) => ("DataError", m),
            Failure::Simulation(m) => ("SimulationError", m),
            Failure::Other(m) => ("Error", m),
        };
        match py
            .import("rotordaq._errors")
            .and_then(|m| m.getattr(class))
            .and_then(|c| c.cast_into::<pyo3::types::PyType>().map_err(PyErr::from))
        {
            Ok(cls) => PyErr::from_type(cls, message),
            // The package is incomplete (the module imported alone):
            // the message still gets through.
            Err(_) => pyo3::exceptions::PyRuntimeError::new_err(message),
        }
    }
}

impl From<ConfigError> for Failure {
    fn from(e: ConfigError) -> Self {
        let m = e.to_string();
        match &e {
            ConfigError::Io { source, .. } | ConfigError::NotFound { source, .. } => {
                Failure::io(source.kind(), m)
            }
            _ => Failure::Config(m),
        }
    }
}

impl From<RecordingError> for Failure {
    fn from(e: RecordingError) -> Self {
        let m = e.to_string();
        match &e {
            RecordingError::Io { source, .. } => Failure::io(source.kind(), m),
            _ => Failure::Data(m),
        }
    }
}

impl From<ImportError> for Failure {
    fn from(e: ImportError) -> Self {
        let m = e.to_string();
        match &e {
            ImportError::Io { source, .. } => Failure::io(source.kind(), m),
            _ => Failure::Data(m),
        }
    }
}

impl From<PipelineError> for Failure {
    fn from(e: PipelineError) -> Self {
        let m = e.to_string();
        match e {
            PipelineError::Config(c) => c.into(),
            PipelineError::Daq { .. } | PipelineError::Model(_) => Failure::Config(m),
            PipelineError::Run(_) => Failure::Simulation(m),
            PipelineError::Record(_) => Failure::Os(m),
        }
    }
}

impl From<SweepError> for Failure {
    fn from(e: SweepError) -> Self {
        Failure::Config(e.to_string())
    }
}

impl From<serde_json::Error> for Failure {
    fn from(e: serde_json::Error) -> Self {
        Failure::Other(format!("cannot write the JSON: {e}"))
    }
}

/// Runs `work` with the GIL released and turns its failure into the
/// Python exception.
fn detached<T: Send>(py: Python<'_>, work: impl FnOnce() -> Res<T> + Send) -> PyResult<T> {
    py.detach(work).map_err(|e| e.into_py(py))
}

// ---------------------------------------------------------- temporary files

/// A directory of this process under the system temporary directory,
/// removed with everything in it when dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new() -> Res<Self> {
        use std::sync::atomic::{AtomicU64, Ordering};
        static N: AtomicU64 = AtomicU64::new(0);
        let base = std::env::temp_dir();
        for _ in 0..1000 {
            let k = N.fetch_add(1, Ordering::Relaxed);
            let p = base.join(format!("rotordaq-py-{}-{k}", std::process::id()));
            match std::fs::create_dir(&p) {
                Ok(()) => return Ok(TempDir(p)),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(e) => {
                    return Err(Failure::io(
                        e.kind(),
                        format!("{}: cannot create a temporary directory: {e}", p.display()),
                    ));
                }
            }
        }
        Err(Failure::Os(format!(
            "{}: cannot create a temporary directory (1000 names taken)",
            base.display()
        )))
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

// ------------------------------------------------------------- log reading

/// One waveform channel read back.
struct ChannelData {
    name: String,
    unit: String,
    topic: String,
    format: String,
    dt: f64,
    t0: f64,
    values: Vec<f64>,
    /// The 16-bit ADC codes, when every block holds them.
    codes: Option<Vec<i16>>,
    scale: f64,
    offset: f64,
}

/// `/truth/pedestal` of one pedestal.
#[derive(Default)]
struct PedestalTruth {
    time: Vec<f64>,
    zx: Vec<f64>,
    zy: Vec<f64>,
    theta: Vec<f64>,
}

/// `/truth/contacts` of one pedestal (`lift` and `regime` row-major,
/// one row per sample, one column per edge).
#[derive(Default)]
struct ContactTruth {
    edges: Vec<String>,
    time: Vec<f64>,
    lift: Vec<f64>,
    regime: Vec<i8>,
}

/// `/truth/impacts`, as columns.
#[derive(Default)]
struct Impacts {
    time: Vec<f64>,
    pedestal: Vec<String>,
    edge: Vec<String>,
    kind: Vec<String>,
    normal_velocity_before: Vec<f64>,
    normal_velocity_after: Vec<f64>,
    impulse: Vec<f64>,
    restitution: Vec<f64>,
}

#[derive(Default)]
struct TruthData {
    time: Vec<f64>,
    /// (node number, x, y), in the order of the messages.
    nodes: Vec<(u64, Vec<f64>, Vec<f64>)>,
    pedestals: BTreeMap<String, PedestalTruth>,
    contacts: BTreeMap<String, ContactTruth>,
    impacts: Impacts,
}

struct LogData {
    path: String,
    channels: Vec<ChannelData>,
    truth: Option<TruthData>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    keyphasors: BTreeMap<String, (Vec<f64>, Vec<f64>)>,
    attachments: Vec<(String, String, Vec<u8>)>,
    warnings: Vec<String>,
    truncated: bool,
    start_time_ns: u64,
    /// The import's source format (`None`: an MCAP log read as it is).
    imported_from: Option<String>,
}

/// How to bring a file that is not MCAP in (the `rotordaq import` options).
#[derive(Default, Clone)]
struct ImportArgs {
    format: Option<String>,
    map: Option<PathBuf>,
    rate: Option<f64>,
    kind: Option<String>,
    unit: Option<String>,
}

/// An opened log; `_tmp` holds the imported MCAP for as long as it is read.
struct Opened {
    rec: Recording,
    _tmp: Option<TempDir>,
    warnings: Vec<String>,
    imported_from: Option<String>,
}

/// Opens `path`: an MCAP log as it is (`rotordaq analyze`, `info`), any
/// other recording (CSV, WAV, NumPy, MATLAB, TDMS, by extension or
/// `format`) imported into a temporary MCAP first, as `rotordaq import`.
fn open_log(path: &Path, imp: &ImportArgs) -> Res<Opened> {
    let ext_mcap = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
    let format = match &imp.format {
        Some(f) if f.eq_ignore_ascii_case("mcap") => None,
        Some(f) => Some(f.clone()),
        None if ext_mcap => None,
        None => rotordaq::import::Format::from_path(path).map(|f| f.name().to_string()),
    };
    let Some(format) = format else {
        let rec = Recording::open(path)?;
        let mut warnings = rec.warnings.clone();
        if rec.truncated {
            warnings.push("truncated or unfinished file, reading the data present".into());
        }
        return Ok(Opened {
            rec,
            _tmp: None,
            warnings,
            imported_from: None,
        });
    };
    let mapping = imp.map.as_deref().map(Mapping::from_file).transpose()?;
    let kind = imp
        .kind
        .as_deref()
        .map(rotordaq::import::mapping::Kind::for_all)
        .transpose()
        .map_err(Failure::Config)?;
    let tmp = TempDir::new()?;
    let out = tmp.0.join("imported.mcap");
    let opts = ImportOptions {
        format: Some(format.clone()),
        sample_rate_hz: imp.rate,
        kind,
        unit: imp.unit.clone(),
        ..ImportOptions::default()
    };
    let s = import_to_mcap(path, mapping.as_ref(), &out, &opts)?;
    let rec = Recording::open(&out)?;
    let mut warnings = s.warnings;
    warnings.extend(rec.warnings.iter().cloned());
    Ok(Opened {
        rec,
        _tmp: Some(tmp),
        warnings,
        imported_from: Some(format),
    })
}

fn num(v: &serde_json::Value, key: &str, topic: &str, k: usize) -> Res<f64> {
    v[key].as_f64().ok_or_else(|| {
        Failure::Data(format!(
            "{topic}: message {k}: `{key}` is not a number ({})",
            v[key]
        ))
    })
}

fn text(v: &serde_json::Value, key: &str, topic: &str, k: usize) -> Res<String> {
    v[key].as_str().map(str::to_string).ok_or_else(|| {
        Failure::Data(format!(
            "{topic}: message {k}: `{key}` is not a string ({})",
            v[key]
        ))
    })
}

/// One edge's `/truth/contacts` columns: (edge, lifts, regime codes).
type EdgeColumns = (String, Vec<f64>, Vec<f64>);

/// The `/truth/...` topics of `rec`, `None` when it has none: the sampled
/// ones (blocks, or the JSON messages of older files) through
/// [`Recording::truth_series`], the impact events from their JSON.
fn read_truth(rec: &Recording, file: &str) -> Res<Option<TruthData>> {
    const IMPACTS: &str = "/truth/impacts";
    if rec.truth_topics().is_empty() && !rec.topics.iter().any(|t| t.topic == IMPACTS) {
        return Ok(None);
    }
    let mut t = TruthData::default();
    if let Some(s) = rec.truth_series("/truth/nodes")? {
        t.time = s.time;
        let mut nodes: Vec<(u64, Vec<f64>, Vec<f64>)> = Vec::new();
        for sig in s.signals {
            let id = u64::from(sig.node);
            let at = match nodes.iter().position(|n| n.0 == id) {
                Some(i) => i,
                None => {
                    nodes.push((id, Vec::new(), Vec::new()));
                    nodes.len() - 1
                }
            };
            match sig.quantity.as_str() {
                "x" => nodes[at].1 = sig.values,
                "y" => nodes[at].2 = sig.values,
                q => {
                    return Err(Failure::Data(format!(
                        "{file}: /truth/nodes: signal `{}` has quantity `{q}`, expected x or y",
                        sig.name
                    )));
                }
            }
        }
        t.nodes = nodes;
    }
    if let Some(s) = rec.truth_series("/truth/pedestal")? {
        for sig in s.signals {
            let p = t.pedestals.entry(sig.pedestal.clone()).or_default();
            if p.time.is_empty() {
                p.time = s.time.clone();
            }
            match sig.quantity.as_str() {
                "zx" => p.zx = sig.values,
                "zy" => p.zy = sig.values,
                "theta" => p.theta = sig.values,
                q => {
                    return Err(Failure::Data(format!(
                        "{file}: /truth/pedestal: signal `{}` has quantity `{q}`, expected zx, zy \
                         or theta",
                        sig.name
                    )));
                }
            }
        }
    }
    if let Some(s) = rec.truth_series("/truth/contacts")? {
        // per pedestal: its edges' (lift, regime) columns
        let mut columns: BTreeMap<String, Vec<EdgeColumns>> = BTreeMap::new();
        for sig in s.signals {
            let edges = columns.entry(sig.pedestal.clone()).or_default();
            let at = match edges.iter().position(|e| e.0 == sig.edge) {
                Some(i) => i,
                None => {
                    edges.push((sig.edge.clone(), Vec::new(), Vec::new()));
                    edges.len() - 1
                }
            };
            match sig.quantity.as_str() {
                "lift" => edges[at].1 = sig.values,
                "regime" => {
                    // as Regime codes, whatever order the levels have
                    let codes: Vec<f64> = sig
                        .values
                        .iter()
                        .map(|&v| {
                            let level = sig.levels.get(v as usize).map(String::as_str);
                            level
                                .and_then(Regime::from_name)
                                .map_or(-1.0, |r| f64::from(r.code()))
                        })
                        .collect();
                    edges[at].2 = codes;
                }
                q => {
                    return Err(Failure::Data(format!(
                        "{file}: /truth/contacts: signal `{}` has quantity `{q}`, expected lift \
                         or regime",
                        sig.name
                    )));
                }
            }
        }
        for (pedestal, edges) in columns {
            let n = s.time.len();
            if let Some(e) = edges.iter().find(|e| e.1.len() != n || e.2.len() != n) {
                return Err(Failure::Data(format!(
                    "{file}: /truth/contacts: pedestal {pedestal} edge {}: {} lifts and {} \
                     regimes for {n} sample times",
                    e.0,
                    e.1.len(),
                    e.2.len()
                )));
            }
            let c = ContactTruth {
                edges: edges.iter().map(|e| e.0.clone()).collect(),
                time: s.time.clone(),
                // row-major: one row per sample, one column per edge
                lift: (0..n)
                    .flat_map(|k| edges.iter().map(move |e| e.1[k]))
                    .collect(),
                regime: (0..n)
                    .flat_map(|k| edges.iter().map(move |e| e.2[k] as i8))
                    .collect(),
            };
            t.contacts.insert(pedestal, c);
        }
    }
    let mut count = 0usize;
    let mut failure: Option<Failure> = None;
    let mut each = |v: &serde_json::Value| -> Res<()> {
        let (topic, k) = (IMPACTS, count);
        count += 1;
        let m = &mut t.impacts;
        m.time.push(num(v, "time", topic, k)?);
        m.pedestal.push(text(v, "pedestal", topic, k)?);
        m.edge.push(text(v, "edge", topic, k)?);
        m.kind.push(text(v, "kind", topic, k)?);
        m.normal_velocity_before
            .push(num(v, "normal_velocity_before", topic, k)?);
        m.normal_velocity_after
            .push(num(v, "normal_velocity_after", topic, k)?);
        m.impulse.push(num(v, "impulse", topic, k)?);
        m.restitution.push(num(v, "restitution", topic, k)?);
        Ok(())
    };
    rec.for_each_json(IMPACTS, |_, v| match each(v) {
        Ok(()) => true,
        Err(e) => {
            failure = Some(e);
            false
        }
    })?;
    if let Some(Failure::Data(m)) = failure {
        return Err(Failure::Data(format!("{file}: {m}")));
    }
    if let Some(f) = failure {
        return Err(f);
    }
    Ok(Some(t))
}

/// Reads the channels `only` (all when empty) and, with `truth`, the
/// ground truth of an opened log.
fn read_log(o: Opened, only: &[String], truth: bool) -> Res<LogData> {
    let rec = &o.rec;
    let file = rec.path.display().to_string();
    let infos: Vec<_> = if only.is_empty() {
        rec.waveforms.iter().collect()
    } else {
        only.iter()
            .map(|n| rec.channel(n))
            .collect::<Result<_, _>>()
            // a name the caller gave: an argument error
            .map_err(|e| Failure::Config(e.to_string()))?
    };
    let mut channels: Vec<ChannelData> = infos
        .iter()
        .map(|w| ChannelData {
            name: w.name.clone(),
            unit: w.unit.clone(),
            topic: w.topic.clone(),
            format: w.format.clone(),
            dt: w.dt,
            t0: w.t_start,
            values: Vec::with_capacity(w.samples.min(1 << 27) as usize),
            codes: Some(Vec::new()),
            scale: f64::NAN,
            offset: f64::NAN,
        })
        .collect();
    let names: Vec<&str> = infos.iter().map(|w| w.topic.as_str()).collect();
    let mut scratch = Vec::new();
    let stream = |rec: &Recording, channels: &mut Vec<ChannelData>, scratch: &mut Vec<f64>| {
        for c in channels.iter_mut() {
            c.values.clear();
            c.codes = Some(Vec::new());
        }
        rec.stream_blocks(&names, |i, b| {
            let c = &mut channels[i];
            if let Some(v) = b.float_values() {
                c.values.extend_from_slice(v);
            } else {
                scratch.clear();
                b.values_into(0..b.len(), scratch);
                c.values.extend_from_slice(scratch);
            }
            match (b.codes, &mut c.codes) {
                (Some(k), Some(codes)) => codes.extend_from_slice(k),
                _ => c.codes = None,
            }
            if c.scale.is_nan() {
                (c.scale, c.offset) = (b.scale, b.offset);
            }
            true
        })
    };
    let mut warnings = o.warnings.clone();
    let rescanned;
    let rec = match stream(rec, &mut channels, &mut scratch) {
        Ok(()) => rec,
        // A damaged chunk that the summary scan did not check: read the
        // log chunk by chunk, skipping it with a warning (as `analyze`).
        Err(e) => match rec.rescan_after_failure() {
            Some(again) => {
                rescanned = again?;
                warnings.extend(rec.new_warnings(&rescanned).into_iter().map(str::to_string));
                stream(&rescanned, &mut channels, &mut scratch)?;
                &rescanned
            }
            None => return Err(e.into()),
        },
    };
    let truth = if truth { read_truth(rec, &file)? } else { None };
    let keyphasors = rec
        .keyphasor_events()
        .iter()
        .map(|(shaft, ev)| {
            (
                shaft.clone(),
                (
                    ev.iter().map(|e| e.at()).collect(),
                    ev.iter().map(|e| e.speed_rpm).collect(),
                ),
            )
        })
        .collect();
    Ok(LogData {
        path: file,
        channels,
        truth,
        metadata: rec.metadata.clone(),
        keyphasors,
        attachments: rec.attachments.clone(),
        warnings,
        truncated: rec.truncated,
        start_time_ns: rec.start_time_ns,
        imported_from: o.imported_from.clone(),
    })
}

// ------------------------------------------------------ to Python objects

fn log_to_py<'py>(py: Python<'py>, log: LogData) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("path", &log.path)?;
    let chans = PyList::empty(py);
    for c in log.channels {
        let cd = PyDict::new(py);
        cd.set_item("name", c.name)?;
        cd.set_item("unit", c.unit)?;
        cd.set_item("topic", c.topic)?;
        cd.set_item("format", c.format)?;
        cd.set_item("sample_rate", 1.0 / c.dt)?;
        cd.set_item("dt", c.dt)?;
        cd.set_item("t0", c.t0)?;
        cd.set_item("values", c.values.into_pyarray(py))?;
        match c.codes {
            Some(k) if !k.is_empty() => cd.set_item("codes", k.into_pyarray(py))?,
            _ => cd.set_item("codes", py.None())?,
        }
        cd.set_item("scale", c.scale)?;
        cd.set_item("offset", c.offset)?;
        chans.append(cd)?;
    }
    d.set_item("channels", chans)?;
    match log.truth {
        None => d.set_item("truth", py.None())?,
        Some(t) => {
            let td = PyDict::new(py);
            td.set_item("time", t.time.into_pyarray(py))?;
            let nodes = PyDict::new(py);
            for (id, x, y) in t.nodes {
                let nd = PyDict::new(py);
                nd.set_item("x", x.into_pyarray(py))?;
                nd.set_item("y", y.into_pyarray(py))?;
                nodes.set_item(id, nd)?;
            }
            td.set_item("nodes", nodes)?;
            let peds = PyDict::new(py);
            for (name, p) in t.pedestals {
                let pd = PyDict::new(py);
                pd.set_item("time", p.time.into_pyarray(py))?;
                pd.set_item("zx", p.zx.into_pyarray(py))?;
                pd.set_item("zy", p.zy.into_pyarray(py))?;
                pd.set_item("theta", p.theta.into_pyarray(py))?;
                peds.set_item(name, pd)?;
            }
            td.set_item("pedestals", peds)?;
            let contacts = PyDict::new(py);
            for (name, c) in t.contacts {
                let cd = PyDict::new(py);
                let (n, e) = (c.time.len(), c.edges.len());
                cd.set_item("edges", c.edges)?;
                cd.set_item("time", c.time.into_pyarray(py))?;
                cd.set_item("lift", c.lift.into_pyarray(py).reshape([n, e])?)?;
                cd.set_item("regime", c.regime.into_pyarray(py).reshape([n, e])?)?;
                contacts.set_item(name, cd)?;
            }
            td.set_item("contacts", contacts)?;
            let m = t.impacts;
            let id = PyDict::new(py);
            id.set_item("time", m.time.into_pyarray(py))?;
            id.set_item("pedestal", m.pedestal)?;
            id.set_item("edge", m.edge)?;
            id.set_item("kind", m.kind)?;
            id.set_item(
                "normal_velocity_before",
                m.normal_velocity_before.into_pyarray(py),
            )?;
            id.set_item(
                "normal_velocity_after",
                m.normal_velocity_after.into_pyarray(py),
            )?;
            id.set_item("impulse", m.impulse.into_pyarray(py))?;
            id.set_item("restitution", m.restitution.into_pyarray(py))?;
            td.set_item("impacts", id)?;
            d.set_item("truth", td)?;
        }
    }
    d.set_item("metadata", log.metadata)?;
    let kp = PyDict::new(py);
    for (shaft, (t, rpm)) in log.keyphasors {
        let kd = PyDict::new(py);
        kd.set_item("time", t.into_pyarray(py))?;
        kd.set_item("speed_rpm", rpm.into_pyarray(py))?;
        kp.set_item(shaft, kd)?;
    }
    d.set_item("keyphasors", kp)?;
    let att = PyList::empty(py);
    for (name, media, data) in log.attachments {
        att.append((name, media, pyo3::types::PyBytes::new(py, &data)))?;
    }
    d.set_item("attachments", att)?;
    d.set_item("warnings", log.warnings)?;
    d.set_item("truncated", log.truncated)?;
    d.set_item("start_time_ns", log.start_time_ns)?;
    d.set_item("imported_from", log.imported_from)?;
    Ok(d)
}

// --------------------------------------------------------------- functions

/// Loads the run config `value` as `kind` says: `default` (the embedded
/// default run, as `rotordaq simulate` without `--config`), `arg` (a file,
/// else an embedded config of that name, as `--config`), `path` (a file
/// only) or `text` (TOML in memory; its `rig` is relative to the current
/// directory).
fn load_config(kind: &str, value: &str) -> Res<LoadedRun> {
    Ok(match kind {
        "default" => LoadedRun::embedded(DEFAULT_RUN)?,
        "arg" => LoadedRun::from_arg(Path::new(value))?.0,
        "path" => LoadedRun::from_file(Path::new(value))?,
        "text" => LoadedRun::from_source(Source {
            path: PathBuf::from("<string>"),
            text: value.to_string(),
            overrides: Vec::new(),
        })?,
        _ => return Err(Failure::Other(format!("config kind `{kind}`"))),
    })
}

fn parse_method(s: &str) -> Res<Method> {
    [Method::Auto, Method::Newmark, Method::Modal]
        .into_iter()
        .find(|m| m.name() == s)
        .ok_or_else(|| {
            Failure::Config(format!(
                "method=`{s}`: expected `auto`, `newmark` or `modal`"
            ))
        })
}

/// Simulates a run into an MCAP (`out`, or a temporary one) and reads it
/// back; returns the log dict with `summary` (the `rotordaq simulate
/// --json` summary, JSON text) and `config` (the run config's path).
#[pyfunction]
#[pyo3(signature = (kind, value, duration=None, run_in=None, dt=None, seed=None, method=None, speeds=Vec::new(), truth=true, truth_interval=None, out=None, channels=Vec::new(), threads=0))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    kind: String,
    value: String,
    duration: Option<f64>,
    run_in: Option<f64>,
    dt: Option<f64>,
    seed: Option<u64>,
    method: Option<String>,
    speeds: Vec<String>,
    truth: bool,
    truth_interval: Option<f64>,
    out: Option<PathBuf>,
    channels: Vec<String>,
    threads: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let (log, summary, config) = detached(py, move || {
        let mut loaded = load_config(&kind, &value)?;
        if let Some(d) = duration {
            loaded.run.solver.duration = d;
            loaded.mark_override("solver.duration", "duration=");
        }
        if let Some(r) = run_in {
            loaded.run.solver.run_in = r;
            loaded.mark_override("solver.run_in", "run_in=");
        }
        if let Some(dt) = dt {
            loaded.run.solver.dt = dt;
            loaded.mark_override("solver.dt", "dt=");
        }
        if let Some(s) = seed {
            loaded.run.seed = s;
            loaded.mark_override("seed", "seed=");
        }
        if let Some(m) = &method {
            loaded.run.solver.method = parse_method(m)?;
            loaded.mark_override("solver.method", "method=");
        }
        loaded
            .apply_speed_overrides(&speeds, "speeds=")
            .map_err(|e| match e.downcast::<ConfigError>() {
                Ok(c) => Failure::from(*c),
                Err(e) => Failure::Config(e.to_string()),
            })?;
        loaded.revalidate()?;
        if let Some(ti) = truth_interval
            && !(ti > 0.0 && ti.is_finite())
        {
            return Err(Failure::Config(format!(
                "truth_interval={ti}: expected a positive number of seconds"
            )));
        }
        // as `simulate --threads`
        let opts = PipelineOptions {
            truth,
            truth_interval,
            ..PipelineOptions::default()
        }
        .with_threads(threads);
        let tmp;
        let _lock;
        let path = match &out {
            Some(p) => {
                rotordaq::fsutil::check_outputs(
                    &[
                        ("the config", loaded.run_source.path.as_path()),
                        ("its rig config", loaded.rig_source.path.as_path()),
                    ],
                    &[("out=", p.as_path())],
                )
                .map_err(Failure::Config)?;
                _lock = rotordaq::fsutil::OutputLock::take(p).map_err(Failure::Os)?;
                p.clone()
            }
            None => {
                tmp = TempDir::new()?;
                tmp.0.join("run.mcap")
            }
        };
        let s = simulate_to_mcap(&loaded, &path, &opts)?;
        let summary = rotordaq::summary::SimulateSummary::new(
            &loaded,
            &s.model,
            &s.run,
            out.as_deref().unwrap_or(Path::new("")),
            Some(&s),
        );
        let summary = serde_json::to_string(&summary)?;
        let opened = open_log(&path, &ImportArgs::default())?;
        let mut log = read_log(opened, &channels, truth)?;
        // the temporary file is gone once this returns
        log.path = out
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default();
        Ok((log, summary, loaded.run_source.path.display().to_string()))
    })?;
    let d = log_to_py(py, log)?;
    d.set_item("summary_json", summary)?;
    d.set_item("config", config)?;
    Ok(d)
}

/// Reads a log (MCAP, or any format `rotordaq import` takes).
#[pyfunction]
#[pyo3(signature = (path, channels=Vec::new(), truth=true, format=None, map=None, rate=None, kind=None, unit=None))]
#[allow(clippy::too_many_arguments)]
fn read<'py>(
    py: Python<'py>,
    path: PathBuf,
    channels: Vec<String>,
    truth: bool,
    format: Option<String>,
    map: Option<PathBuf>,
    rate: Option<f64>,
    kind: Option<String>,
    unit: Option<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let imp = ImportArgs {
        format,
        map,
        rate,
        kind,
        unit,
    };
    let log = detached(py, move || {
        let mut log = read_log(open_log(&path, &imp)?, &channels, truth)?;
        // an imported file: its own name, not the temporary MCAP's
        log.path = path.display().to_string();
        Ok(log)
    })?;
    log_to_py(py, log)
}

/// `rotordaq analyze --json`: the report as JSON text, and the warnings.
#[pyfunction]
#[pyo3(signature = (path, channels=Vec::new(), speeds=Vec::new(), config=None, baseline=None, threads=0, slow_roll=None, format=None, map=None, rate=None, kind=None, unit=None))]
#[allow(clippy::too_many_arguments)]
fn analyze(
    py: Python<'_>,
    path: PathBuf,
    channels: Vec<String>,
    speeds: Vec<String>,
    config: Option<PathBuf>,
    baseline: Option<PathBuf>,
    threads: usize,
    slow_roll: Option<String>,
    format: Option<String>,
    map: Option<PathBuf>,
    rate: Option<f64>,
    kind: Option<String>,
    unit: Option<String>,
) -> PyResult<(String, Vec<String>)> {
    let imp = ImportArgs {
        format,
        map,
        rate,
        kind,
        unit,
    };
    detached(py, move || {
        let config = match &config {
            Some(p) => {
                let r = rotordaq::config::resolve(p, ConfigKind::Diagnosis)?;
                rotordaq::diagnosis::DiagnosisConfig::from_toml(
                    &r.text()?,
                    &r.path().display().to_string(),
                )
                .map_err(Failure::Config)?
            }
            None => rotordaq::diagnosis::DiagnosisConfig::default(),
        };
        let mut sp = Vec::new();
        for s in &speeds {
            sp.extend(parse_speeds(s).map_err(Failure::Config)?);
        }
        let slow_roll = slow_roll
            .as_deref()
            .map(parse_slow_roll)
            .transpose()
            .map_err(Failure::Config)?;
        let o = open_log(&path, &imp)?;
        let mut warnings = o.warnings.clone();
        let mut opts = AnalyzeOptions {
            channels,
            speeds: sp,
            config,
            baseline: None,
            threads,
            slow_roll,
        };
        if let Some(b) = &baseline {
            let bo = open_log(b, &ImportArgs::default())?;
            warnings.extend(bo.warnings.iter().map(|w| format!("baseline: {w}")));
            let bopts = AnalyzeOptions {
                speeds: Vec::new(),
                channels: Vec::new(),
                ..opts.clone()
            };
            let base = analyze_report(&bo.rec, &bopts)
                .map_err(|e| Failure::Data(format!("baseline: {e}")))?;
            opts.baseline = Some(Box::new(base));
        }
        let report = analyze_report(&o.rec, &opts).map_err(Failure::Data)?;
        Ok((serde_json::to_string(&report)?, warnings))
    })
}

/// `rotordaq dataset SWEEP -o OUT --json`: the summary as JSON text, and
/// the warnings.
#[pyfunction]
#[pyo3(signature = (sweep, out, jobs=None, shard=None, features=false, retry_failed=false, windows=None, progress_every=0.0))]
#[allow(clippy::too_many_arguments)]
fn dataset(
    py: Python<'_>,
    sweep: PathBuf,
    out: PathBuf,
    jobs: Option<usize>,
    shard: Option<String>,
    features: bool,
    retry_failed: bool,
    windows: Option<String>,
    progress_every: f64,
) -> PyResult<(String, Vec<String>)> {
    detached(py, move || {
        let sweep_path = rotordaq::config::resolve(&sweep, ConfigKind::Sweep)?.path();
        let sw = Sweep::load(&sweep_path)?;
        let shard = shard
            .as_deref()
            .map(Shard::parse)
            .transpose()
            .map_err(|e| Failure::Config(e.to_string()))?;
        let jobs = match jobs {
            Some(0) => {
                return Err(Failure::Config("workers=0: expected at least 1".into()));
            }
            Some(n) => n,
            None => DatasetOptions::default().jobs,
        };
        if !(progress_every >= 0.0 && progress_every.is_finite()) {
            return Err(Failure::Config(format!(
                "progress_every={progress_every}: expected seconds >= 0 (0: none)"
            )));
        }
        let windows = windows
            .as_deref()
            .map(rotordaq::dataset::windows::WindowSpec::parse)
            .transpose()
            .map_err(|e| Failure::Config(e.to_string()))?;
        let opts = DatasetOptions {
            jobs,
            shard,
            features,
            retry_failed,
            windows,
            progress: ProgressMode::auto(progress_every, progress_every == 0.0),
        };
        let s = run_sweep(&sw, &out, &opts).map_err(|e| Failure::Other(e.to_string()))?;
        let summary = rotordaq::summary::DatasetJson::new(&out, shard.map(|sh| sh.to_string()), &s);
        Ok((serde_json::to_string(&summary)?, s.warnings.clone()))
    })
}

/// `rotordaq dataset merge DIRS -o OUT`: (total, rows, failed, features).
#[pyfunction]
fn dataset_merge(
    py: Python<'_>,
    dirs: Vec<PathBuf>,
    out: PathBuf,
) -> PyResult<(usize, usize, usize, bool)> {
    detached(py, move || {
        let s = merge(&dirs, &out).map_err(Failure::Other)?;
        Ok((s.total, s.rows, s.failed, s.features))
    })
}

/// The embedded configs: (name, kind, description).
#[pyfunction]
fn configs() -> Vec<(String, String, String)> {
    rotordaq::config::EMBEDDED
        .iter()
        .map(|e| {
            (
                e.name.to_string(),
                e.kind.name().to_string(),
                e.description(200),
            )
        })
        .collect()
}

/// The native module.
#[pymodule]
fn _rotordaq(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("VERSION", rotordaq::VERSION)?;
    m.add("GIT_COMMIT", rotordaq::GIT_COMMIT)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(analyze, m)?)?;
    m.add_function(wrap_pyfunction!(dataset, m)?)?;
    m.add_function(wrap_pyfunction!(dataset_merge, m)?)?;
    m.add_function(wrap_pyfunction!(configs, m)?)?;
    Ok(())
}
