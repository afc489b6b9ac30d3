//! Running a sweep into a dataset directory: a work queue over std threads
//! (each run single-threaded), atomic writes, the manifest as the commit
//! record, resume by checksum, progress on a terminal. Workers only compute
//! (simulate, hash, features); the main thread makes each file durable
//! (fsync, rename, fsync of the directory) and then appends its row.
//!
//! Layout of a dataset directory:
//!
//! ```text
//! DIR/sweep.json         the plan: sweep name, run ids, shard, digests
//! DIR/manifest.jsonl     one row per finished run (appended, fsynced)
//! DIR/manifest.csv       the same rows as CSV (written at the end)
//! DIR/features.csv       with --features: one row per ok run
//! DIR/runs/ID.mcap       one recording per run
//! DIR/features/ID.json   with --features: the run's feature vector
//! ```

use super::card::{self, CardInfo};
use super::features::{Features, features};
use super::hash::{file_sha256, sha256_hex};
use super::manifest::{self, Appender, Row, csv_f64, csv_text, sync_dir, write_atomic};
use super::shard::Shard;
use super::sweep::{PlannedRun, Sweep, value_text};
use super::table::{self, Column};
use crate::pipeline::{PipelineError, PipelineOptions, simulate_to_mcap};
use crate::progress::{Meter, Unit};
use crate::recording::Recording;
use crate::report::{AnalyzeOptions, analyze};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Options of [`run_sweep`].
#[derive(Clone, Debug)]
pub struct DatasetOptions {
    /// Worker threads (default: all cores).
    pub jobs: usize,
    /// Only this shard's runs.
    pub shard: Option<Shard>,
    /// Also compute and store the analyzer's feature vector per run.
    pub features: bool,
    /// Redo runs recorded as failed (default: keep them as failed).
    pub retry_failed: bool,
    /// Progress on stderr (the CLI draws a bar on a terminal, plain lines
    /// elsewhere).
    pub progress: ProgressMode,
    /// Also cut every run into waveform windows with labels
    /// ([`super::windows`]).
    pub windows: Option<super::windows::WindowSpec>,
}

pub use crate::progress::{ProgressMode, fmt_secs, stderr_is_terminal};

impl Default for DatasetOptions {
    fn default() -> Self {
        Self {
            jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
            shard: None,
            features: false,
            retry_failed: false,
            progress: ProgressMode::Off,
            windows: None,
        }
    }
}

/// Analyzer against ground truth: counts per (label, analyzer verdict).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Confusion {
    /// label -> (analyzer found looseness, analyzer did not).
    pub counts: BTreeMap<String, (usize, usize)>,
}

impl Confusion {
    /// Whether a label should show looseness: the pedestal moved
    /// (`loose_active`, `normal_lifting`).
    pub fn expects_loose(label: &str) -> bool {
        label == "loose_active" || label == "normal_lifting"
    }

    /// Share of runs where the analyzer's verdict matches the label.
    pub fn accuracy(&self) -> f64 {
        let (mut ok, mut n) = (0, 0);
        for (l, &(yes, no)) in &self.counts {
            n += yes + no;
            ok += if Self::expects_loose(l) { yes } else { no };
        }
        ok as f64 / n.max(1) as f64
    }

    /// A small text table.
    pub fn render(&self) -> String {
        let mut s = format!("  {:<16} {:>10} {:>10}\n", "label", "loose", "not loose");
        for (l, (y, n)) in &self.counts {
            s.push_str(&format!("  {l:<16} {y:>10} {n:>10}\n"));
        }
        s.push_str(&format!("  accuracy {:.3}\n", self.accuracy()));
        s
    }
}

/// What [`run_sweep`] did.
#[derive(Clone, Debug)]
pub struct DatasetSummary {
    /// Runs in the whole sweep.
    pub total: usize,
    /// Runs of this shard (all runs without `--shard`).
    pub planned: usize,
    /// Runs already finished and verified, not redone.
    pub skipped: usize,
    /// Runs simulated now.
    pub ran: usize,
    /// Manifest rows redone because the file was missing, its checksum or
    /// its config did not match.
    pub redone: usize,
    /// Failed runs among this shard's rows.
    pub failed: usize,
    /// Every row of this directory, by run id.
    pub rows: Vec<Row>,
    /// Wall time, s.
    pub wall: f64,
    /// Simulated seconds of the runs done now.
    pub simulated: f64,
    /// Analyzer against labels (with features).
    pub confusion: Option<Confusion>,
    /// Warnings (dropped manifest rows, torn lines, analysis failures).
    pub warnings: Vec<String>,
}

/// The plan record `sweep.json` of a dataset directory.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PlanFile {
    /// Format tag.
    pub format: String,
    /// Sweep name.
    pub sweep: String,
    /// sha256 of the sweep file text.
    pub sweep_sha256: String,
    /// sha256 over every run's `id config_sha256` line of the whole sweep.
    pub plan_sha256: String,
    /// Runs in the whole sweep.
    pub total_runs: usize,
    /// `i/N`, or null for the whole sweep.
    pub shard: Option<String>,
    /// Axis names (the manifest's `param.` columns), in order.
    pub axes: Vec<String>,
    /// Every run id of the whole sweep, in plan order.
    pub runs: Vec<String>,
    /// The rotordaq that planned it: `VERSION (GIT_COMMIT)`.
    #[serde(default)]
    pub rotordaq: String,
    /// What the dataset card says about the sweep.
    #[serde(default)]
    pub card: CardInfo,
}

const FORMAT: &str = "rotordaq-dataset 1";

/// Exclusive lock on `DIR/.lock` (released when the process ends, even on
/// a kill).
struct DirLock {
    _file: std::fs::File,
}

impl DirLock {
    fn take(dir: &Path) -> Result<Self, String> {
        let p = dir.join(".lock");
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&p)
            .map_err(|e| format!("{}: cannot open: {e}", p.display()))?;
        #[cfg(unix)]
        {
            use std::os::fd::AsRawFd;
            // SAFETY: flock on a descriptor we own; no memory is involved.
            let r = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
            if r != 0 {
                return Err(format!(
                    "{}: another `rotordaq dataset` is writing this directory",
                    dir.display()
                ));
            }
        }
        Ok(Self { _file: file })
    }
}

fn remove_stale_temps(dir: &Path) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let n = e.file_name().to_string_lossy().to_string();
        if n.starts_with('.') && n.contains(".tmp-") {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

fn plan_file(sweep: &Sweep, plan: &[PlannedRun], shard: Option<Shard>) -> PlanFile {
    let mut s = String::new();
    for r in plan {
        s.push_str(&format!("{} {}\n", r.id, r.config_sha256));
    }
    PlanFile {
        format: FORMAT.into(),
        sweep: sweep.name.clone(),
        sweep_sha256: sweep.text_sha256(),
        plan_sha256: sha256_hex(s.as_bytes()),
        total_runs: plan.len(),
        shard: shard.map(|s| s.to_string()),
        axes: sweep.axes.iter().map(|a| a.name.clone()).collect(),
        runs: plan.iter().map(|r| r.id.clone()).collect(),
        rotordaq: crate::version_long(),
        card: card::info(sweep),
    }
}

/// Writes the dataset card `DIR/README.md` for `rows`.
fn write_card(dir: &Path, pf: &PlanFile, rows: &[Row]) -> Result<(), String> {
    let text = card::render(
        &pf.sweep,
        &pf.rotordaq,
        &pf.sweep_sha256,
        &pf.plan_sha256,
        pf.total_runs,
        pf.shard.as_deref(),
        &pf.card,
        rows,
    );
    let p = dir.join("README.md");
    write_atomic(&p, text.as_bytes()).map_err(io(&p))
}

fn base_row(sweep: &Sweep, p: &PlannedRun) -> Row {
    let mut params = serde_json::Map::new();
    for a in &sweep.axes {
        let v = p.params.iter().find(|(n, _)| n == &a.name).map(|(_, v)| v);
        params.insert(
            a.name.clone(),
            match v {
                Some(v) => {
                    serde_json::to_value(v).unwrap_or(serde_json::Value::String(value_text(v)))
                }
                None => serde_json::Value::Null,
            },
        );
    }
    Row {
        run_id: p.id.clone(),
        status: "failed".into(),
        error: String::new(),
        failure: String::new(),
        split: p.split.into(),
        label: String::new(),
        configured_state: p.configured.state.into(),
        loose_side: p.configured.side.clone(),
        pedestal: p.configured.pedestal.clone(),
        lifted_off: None,
        impacts: None,
        max_lift_m: None,
        rub: p.configured.rub.clone(),
        rub_contacts: None,
        rub_contact_fraction: None,
        rub_max_penetration_m: None,
        params,
        path: String::new(),
        sha256: String::new(),
        bytes: 0,
        seed: p.seed,
        duration_s: p.duration,
        run_in_s: p.run_in,
        simulated_s: p.duration + p.run_in,
        steps: 0,
        config_sha256: p.config_sha256.clone(),
        rotordaq: crate::version_long(),
    }
}

/// Sidecar `features/ID.json`.
#[derive(Serialize, Deserialize)]
struct FeatureFile {
    run_id: String,
    error: String,
    names: Vec<String>,
    values: Vec<Option<f64>>,
    /// Unit of each value (absent in files written before it).
    #[serde(default)]
    units: Vec<String>,
    faults: Vec<String>,
    loose_detected: bool,
}

impl FeatureFile {
    /// The `analyzer_faults` cell: the findings, or why the analysis failed.
    fn faults_text(&self) -> String {
        if self.error.is_empty() {
            self.faults.join(";")
        } else {
            format!("error: {}", self.error)
        }
    }
}

fn analyze_file(path: &Path) -> Result<Features, String> {
    let rec = Recording::open(path).map_err(|e| e.to_string())?;
    let report = analyze(&rec, &AnalyzeOptions::default())?;
    Ok(features(&report))
}

fn write_features(dir: &Path, id: &str, mcap: &Path) -> Result<(), String> {
    let f = analyze_file(mcap);
    let file = match f {
        Ok(f) => FeatureFile {
            run_id: id.into(),
            error: String::new(),
            names: f.values.iter().map(|v| v.0.clone()).collect(),
            values: f
                .values
                .iter()
                .map(|v| v.1.is_finite().then_some(v.1))
                .collect(),
            units: f.units,
            faults: f.faults,
            loose_detected: f.loose_detected,
        },
        Err(e) => FeatureFile {
            run_id: id.into(),
            error: e,
            names: Vec::new(),
            values: Vec::new(),
            units: Vec::new(),
            faults: Vec::new(),
            loose_detected: false,
        },
    };
    let text = serde_json::to_string(&file).map_err(|e| e.to_string())?;
    let p = dir.join("features").join(format!("{id}.json"));
    write_atomic(&p, text.as_bytes()).map_err(io(&p))
}

/// A finished run's file waiting to be made durable: `tmp` is fsynced and
/// renamed to `fin` (and the directory fsynced) before its row is appended.
struct Pending {
    tmp: PathBuf,
    fin: PathBuf,
}

impl Pending {
    /// fsync, rename, fsync the directory: on the main thread, so that the
    /// workers never wait for the disk (on a network file system an fsync
    /// takes milliseconds).
    fn commit(self, row: &mut Row) {
        let runs = self.fin.parent().map(Path::to_path_buf).unwrap_or_default();
        let r = std::fs::File::open(&self.tmp)
            .and_then(|f| f.sync_all())
            .map_err(io(&self.tmp))
            .and_then(|_| {
                std::fs::rename(&self.tmp, &self.fin)
                    .and_then(|_| sync_dir(&runs))
                    .map_err(|e| crate::fsutil::io_error(&self.fin, "cannot rename", &e))
            });
        if let Err(e) = r {
            let _ = std::fs::remove_file(&self.tmp);
            *row = Row {
                status: "failed".into(),
                error: e,
                failure: FAILURE_IO.into(),
                label: String::new(),
                lifted_off: None,
                impacts: None,
                max_lift_m: None,
                rub_contacts: None,
                rub_contact_fraction: None,
                rub_max_penetration_m: None,
                path: String::new(),
                sha256: String::new(),
                bytes: 0,
                steps: 0,
                ..row.clone()
            };
        }
    }
}

/// `failure` of a row whose files could not be read or written (retried on
/// resume).
pub const FAILURE_IO: &str = "io";
/// `failure` of a row whose run itself failed (kept on resume).
pub const FAILURE_MODEL: &str = "model";

/// What kind of failure a pipeline error is: [`FAILURE_IO`] for the
/// recording's file (a write, e.g. on a full disk), [`FAILURE_MODEL`] for
/// the config, the model or the solver.
pub fn failure_kind(e: &PipelineError) -> &'static str {
    use crate::solver::transient::RunError;
    match e {
        PipelineError::Record(_) | PipelineError::Run(RunError::Output(_)) => FAILURE_IO,
        _ => FAILURE_MODEL,
    }
}

/// Simulates one run into `DIR/runs/ID.mcap` (temporary name; the caller
/// commits it with fsync and rename) and returns its manifest row; failures
/// become `failed` rows.
fn execute(
    sweep: &Sweep,
    p: &PlannedRun,
    dir: &Path,
    with_features: bool,
) -> (Row, Option<Pending>) {
    let mut row = base_row(sweep, p);
    let runs = dir.join("runs");
    let fin = runs.join(format!("{}.mcap", p.id));
    let tmp = runs.join(format!(".{}.mcap.tmp-{}", p.id, std::process::id()));
    let fail = |mut row: Row, kind: &str, e: String| {
        let _ = std::fs::remove_file(&tmp);
        row.error = e;
        row.failure = kind.into();
        (row, None)
    };
    let loaded = match sweep.load_run(p) {
        Ok(l) => l,
        Err(e) => return fail(row, FAILURE_MODEL, e),
    };
    // one thread per run: the workers already take every core
    let opts = PipelineOptions {
        record_thread: false,
        ..PipelineOptions::default()
    };
    let res = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        simulate_to_mcap(&loaded, &tmp, &opts)
    }));
    let s = match res {
        Ok(Ok(s)) => s,
        // (the partial recording the pipeline keeps is removed with the
        // temporary file)
        Ok(Err(e)) => return fail(row, failure_kind(&e), e.to_string()),
        Err(pa) => {
            return fail(
                row,
                FAILURE_MODEL,
                format!("panic: {}", crate::panic_text(pa.as_ref())),
            );
        }
    };
    let sha = match file_sha256(&tmp) {
        Ok(h) => h,
        Err(e) => {
            return fail(
                row,
                FAILURE_IO,
                crate::fsutil::io_error(&tmp, "cannot read", &e),
            );
        }
    };
    if with_features && let Err(e) = write_features(dir, &p.id, &tmp) {
        return fail(row, FAILURE_IO, e);
    }
    // Ground truth of the fault's pedestal (every pedestal without a fault).
    let m = &s.model;
    let edges: Vec<usize> = (0..m.edges.len())
        .filter(|&e| {
            p.configured.pedestal.is_empty()
                || m.pedestals[m.edges[e].pedestal].name == p.configured.pedestal
        })
        .collect();
    let lifted = edges.iter().any(|&e| s.run.lifted_off[e]);
    let max_lift = edges
        .iter()
        .map(|&e| s.run.max_lift[e])
        .fold(f64::NEG_INFINITY, f64::max);
    let impacts = s.run.impacts_in_output;
    let rub = s.run.rub.as_ref();
    row.status = "ok".into();
    row.label = sweep.labels.label_with_rub(
        p.configured.state == "loose",
        lifted,
        impacts,
        rub.map(|t| t.contacts),
    );
    row.rub_contacts = rub.map(|t| t.contacts);
    row.rub_contact_fraction = rub.map(|t| t.contact_fraction());
    row.rub_max_penetration_m = rub.map(|t| t.max_penetration);
    row.lifted_off = Some(lifted);
    row.impacts = Some(impacts);
    row.max_lift_m = max_lift.is_finite().then_some(max_lift);
    row.path = format!("runs/{}.mcap", p.id);
    row.sha256 = sha;
    row.bytes = s.record.bytes;
    row.steps = s.run.steps;
    (row, Some(Pending { tmp, fin }))
}

/// Maps `f` over `items` on `jobs` scoped threads, results in item order.
pub fn par_map<T: Sync, R: Send>(items: &[T], jobs: usize, f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let out: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|sc| {
        for _ in 0..jobs.max(1).min(items.len().max(1)) {
            sc.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= items.len() {
                        break;
                    }
                    let r = f(&items[i]);
                    if let Ok(mut o) = out.lock() {
                        o[i] = Some(r);
                    }
                }
            });
        }
    });
    out.into_inner()
        .unwrap_or_default()
        .into_iter()
        .flatten()
        .collect()
}

/// `2 failed`, or nothing.
fn failed_note(failed: usize) -> String {
    if failed > 0 {
        format!("{failed} failed")
    } else {
        String::new()
    }
}

fn io(p: &Path) -> impl Fn(std::io::Error) -> String + '_ {
    move |e| format!("{}: {}", p.display(), crate::fsutil::io_text(&e))
}

/// Keeps freed memory in the process (glibc): every run allocates and frees
/// megabytes (compressor workspaces, sample blocks, matrices); by default
/// glibc returns such blocks to the kernel at once (mmap threshold 128 kB,
/// trim threshold 128 kB), so each run page-faults them back in, and in a
/// multi-threaded process every unmap also interrupts the other cores (TLB
/// shootdown). Raising both thresholds lets the workers reuse their memory.
/// `ROTORDAQ_NO_MALLOPT=1` keeps glibc's defaults (to measure the effect).
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    if std::env::var_os("ROTORDAQ_NO_MALLOPT").is_none() {
        // SAFETY: mallopt only changes allocator parameters; called before
        // the workers start. 32 MiB is glibc's largest mmap threshold.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
            libc::mallopt(libc::M_TRIM_THRESHOLD, 256 << 20);
            libc::mallopt(libc::M_TOP_PAD, 16 << 20);
        }
    }
}

/// Files (and directories) of a dataset directory `dir` that a run of the
/// sweep writes or replaces; an input among them would be overwritten.
const WRITTEN: [&str; 15] = [
    "sweep.json",
    "sweep.toml",
    "manifest.jsonl",
    "manifest.csv",
    "manifest.parquet",
    "features.csv",
    "features.parquet",
    "windows.parquet",
    "README.md",
    ".lock",
    "runs",
    "features",
    "windows",
    "config",
    "",
];

/// Refuses a sweep whose file or base configs are files the dataset writes
/// in `dir`: the directory itself, its plan, manifests, tables, card,
/// lock, copied configs, or a file in `runs/`, `features/`, `windows/` or
/// `config/`. Nothing is written then. (Embedded configs have no file.)
pub fn refuse_inputs_in_output(sweep: &Sweep, dir: &Path) -> Result<(), String> {
    use crate::fsutil::same_file;
    let inputs = [
        ("the sweep file", sweep.file.as_path()),
        ("the base run config", sweep.base.run_source.path.as_path()),
        ("the base rig config", sweep.base.rig_source.path.as_path()),
    ];
    let written: Vec<PathBuf> = WRITTEN.iter().map(|n| dir.join(n)).collect();
    let is_dir = |w: &Path| {
        ["runs", "features", "windows", "config"]
            .iter()
            .any(|d| w.ends_with(d))
    };
    for (what, p) in inputs {
        let parent = p.parent().filter(|d| !d.as_os_str().is_empty());
        let clash = written
            .iter()
            .find(|w| same_file(p, w) || (is_dir(w) && parent.is_some_and(|d| same_file(d, w))));
        if let Some(w) = clash {
            return Err(format!(
                "{}: {what} {} is a file the dataset writes ({}); refusing to overwrite it (nothing written)",
                dir.display(),
                p.display(),
                w.display()
            ));
        }
    }
    Ok(())
}

/// Runs (this shard of) a sweep into `dir`, resuming what is there.
///
/// Every run is planned and validated before the first starts. Runs whose
/// manifest row is `ok`, whose config is unchanged and whose file matches
/// the recorded sha256 are skipped; failed runs are kept as failed unless
/// `retry_failed`. Each finished run is renamed into place, then its row is
/// appended to `manifest.jsonl` and fsynced; `manifest.csv` (and
/// `features.csv`) are rewritten at the end, all rows sorted by run id.
pub fn run_sweep(
    sweep: &Sweep,
    dir: &Path,
    opts: &DatasetOptions,
) -> Result<DatasetSummary, String> {
    let t0 = Instant::now();
    refuse_inputs_in_output(sweep, dir)?;
    keep_freed_memory();
    let plan = sweep.plan().map_err(|e| e.to_string())?;
    let mine: Vec<&PlannedRun> = plan
        .iter()
        .filter(|r| opts.shard.is_none_or(|s| s.contains(&r.id)))
        .collect();
    for sub in ["", "runs", "features"] {
        let d = dir.join(sub);
        std::fs::create_dir_all(&d).map_err(|e| format!("{}: cannot create: {e}", d.display()))?;
    }
    let _lock = DirLock::take(dir)?;
    for sub in ["", "runs", "features"] {
        remove_stale_temps(&dir.join(sub));
    }
    let pf = plan_file(sweep, &plan, opts.shard);
    let plan_path = dir.join("sweep.json");
    if let Ok(text) = std::fs::read_to_string(&plan_path)
        && let Ok(old) = serde_json::from_str::<PlanFile>(&text)
        && old.shard != pf.shard
    {
        return Err(format!(
            "{}: this directory holds shard {} of a sweep; give the same --shard or another directory",
            dir.display(),
            old.shard.as_deref().unwrap_or("(none: the whole sweep)")
        ));
    }
    let pj = serde_json::to_string_pretty(&pf).map_err(|e| e.to_string())?;
    write_atomic(&plan_path, pj.as_bytes()).map_err(io(&plan_path))?;
    card::write_provenance(dir, sweep, &pf.card)?;

    // Resume: keep verified rows.
    let mpath = dir.join("manifest.jsonl");
    let (old, torn) = manifest::read_jsonl_lines(&mpath).map_err(io(&mpath))?;
    for (line, r) in &old {
        manifest::check_row(&mpath, *line, dir, r)?;
    }
    let old: Vec<Row> = old.into_iter().map(|(_, r)| r).collect();
    let mut warnings = Vec::new();
    if torn > 0 {
        warnings.push(format!(
            "{}: {torn} unreadable line(s) (an interrupted write) dropped",
            mpath.display()
        ));
    }
    let by_id: HashMap<&str, &PlannedRun> = mine.iter().map(|r| (r.id.as_str(), *r)).collect();
    let mut kept: BTreeMap<String, Row> = BTreeMap::new();
    let (mut dropped, mut redone) = (0, 0);
    let checks: Vec<(Row, bool)> = par_map(&old, opts.jobs, |r| {
        let Some(p) = by_id.get(r.run_id.as_str()) else {
            return (r.clone(), false);
        };
        if r.config_sha256 != p.config_sha256 {
            return (r.clone(), false);
        }
        if r.status == "failed" {
            // I/O failures (a full disk, ...) are retried; run failures
            // are deterministic and kept unless asked.
            return (r.clone(), !opts.retry_failed && r.failure != FAILURE_IO);
        }
        let f = dir.join(&r.path);
        let good = r.status == "ok" && file_sha256(&f).is_ok_and(|h| h == r.sha256);
        (r.clone(), good)
    });
    for (r, good) in checks {
        if !by_id.contains_key(r.run_id.as_str()) {
            dropped += 1;
        } else if good {
            kept.insert(r.run_id.clone(), r);
        } else {
            redone += 1;
        }
    }
    if dropped > 0 {
        warnings.push(format!(
            "{dropped} manifest row(s) of runs not in this sweep{} dropped (their files stay in runs/)",
            if opts.shard.is_some() { " shard" } else { "" }
        ));
    }
    let rows_text: String = kept
        .values()
        .map(|r| manifest::json_line(r) + "\n")
        .collect();
    write_atomic(&mpath, rows_text.as_bytes()).map_err(io(&mpath))?;

    // Finished runs without features get them from their file.
    if opts.features {
        let need: Vec<&Row> = kept
            .values()
            .filter(|r| {
                r.status == "ok"
                    && !dir
                        .join("features")
                        .join(format!("{}.json", r.run_id))
                        .exists()
            })
            .collect();
        for e in par_map(&need, opts.jobs, |r| {
            write_features(dir, &r.run_id, &dir.join(&r.path))
        }) {
            e?;
        }
    }

    let todo: Vec<&PlannedRun> = mine
        .iter()
        .copied()
        .filter(|r| !kept.contains_key(&r.id))
        .collect();
    let skipped = kept.len();
    let mut app = Appender::open(&mpath).map_err(io(&mpath))?;
    let mut prog = Meter::new(
        opts.progress,
        "dataset",
        Unit::Items("runs"),
        todo.len() as u64,
    );
    let (mut done, mut failed) = (0usize, 0usize);
    let mut simulated = 0.0;
    let mut write_err = None;
    let (tx, rx) = std::sync::mpsc::channel::<(Row, Option<Pending>)>();
    let next = AtomicUsize::new(0);
    std::thread::scope(|sc| {
        for _ in 0..opts.jobs.max(1).min(todo.len().max(1)) {
            let tx = tx.clone();
            let (next, todo) = (&next, &todo);
            sc.spawn(move || {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= todo.len() {
                        break;
                    }
                    let done = execute(sweep, todo[i], dir, opts.features);
                    if tx.send(done).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        prog.line_now();
        for (mut row, pending) in rx {
            if let Some(p) = pending {
                p.commit(&mut row);
            }
            if write_err.is_none()
                && let Err(e) = app.append(&row)
            {
                write_err = Some(format!("{}: {e}", mpath.display()));
                // Stop handing out work; runs in flight finish.
                next.store(usize::MAX / 2, Ordering::Relaxed);
            }
            done += 1;
            if row.status != "ok" {
                failed += 1;
            } else {
                simulated += row.simulated_s;
            }
            kept.insert(row.run_id.clone(), row);
            prog.set(done as u64, &failed_note(failed));
        }
    });
    prog.line_now();
    prog.finish();
    if let Some(e) = write_err {
        return Err(e);
    }
    let ran = done;
    let rows: Vec<Row> = kept.into_values().collect();
    finish_dir(dir, &rows, &pf.axes)?;
    if let Some(spec) = opts.windows {
        super::windows::write_all(dir, &rows, spec, opts.jobs)?;
    }
    write_card(dir, &pf, &rows)?;
    let confusion = if opts.features {
        let (c, w) = write_features_csv(dir, &rows)?;
        warnings.extend(w);
        Some(c)
    } else {
        None
    };
    Ok(DatasetSummary {
        total: plan.len(),
        planned: mine.len(),
        skipped,
        ran,
        redone,
        failed: rows.iter().filter(|r| r.status != "ok").count(),
        rows,
        wall: t0.elapsed().as_secs_f64(),
        simulated,
        confusion,
        warnings,
    })
}

/// Rewrites `manifest.jsonl` and `manifest.csv` with `rows` (sorted).
fn finish_dir(dir: &Path, rows: &[Row], axes: &[String]) -> Result<(), String> {
    let mpath = dir.join("manifest.jsonl");
    let text: String = rows.iter().map(|r| manifest::json_line(r) + "\n").collect();
    write_atomic(&mpath, text.as_bytes()).map_err(io(&mpath))?;
    let cpath = dir.join("manifest.csv");
    write_atomic(&cpath, manifest::to_csv(rows, axes).as_bytes()).map_err(io(&cpath))?;
    table::write_parquet(
        &dir.join("manifest.parquet"),
        &manifest::to_columns(rows, axes),
        "run_id",
    )
}

/// Writes `DIR/features.csv` from the `features/ID.json` of every ok row
/// and returns the analyzer's agreement with the labels.
///
/// Columns: `run_id`, `split`, `label`, `configured_state`, the feature
/// columns (the union over runs, in the order first met), `analyzer_loose`
/// (1/0), `analyzer_faults` (`location/shaft:fault;...`). Missing values
/// are `NaN`.
pub fn write_features_csv(dir: &Path, rows: &[Row]) -> Result<(Confusion, Vec<String>), String> {
    let mut warnings = Vec::new();
    let mut cols: Vec<String> = Vec::new();
    let mut seen: HashSet<String> = HashSet::new();
    type Values = HashMap<String, Option<f64>>;
    let mut table: Vec<(&Row, Values, FeatureFile)> = Vec::new();
    let mut conf = Confusion::default();
    for r in rows.iter().filter(|r| r.status == "ok") {
        let p = dir.join("features").join(format!("{}.json", r.run_id));
        let text = std::fs::read_to_string(&p).map_err(io(&p))?;
        let f: FeatureFile =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))?;
        if !f.error.is_empty() {
            warnings.push(format!("{}: analysis failed: {}", r.run_id, f.error));
        }
        for n in &f.names {
            if seen.insert(n.clone()) {
                cols.push(n.clone());
            }
        }
        let map = f
            .names
            .iter()
            .cloned()
            .zip(f.values.iter().copied())
            .collect();
        let e = conf.counts.entry(r.label.clone()).or_default();
        if f.loose_detected {
            e.0 += 1;
        } else {
            e.1 += 1;
        }
        table.push((r, map, f));
    }
    let mut head: Vec<String> = ["run_id", "split", "label", "configured_state"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    head.extend(cols.iter().cloned());
    head.extend(["analyzer_loose".into(), "analyzer_faults".into()]);
    let lines = table.iter().map(|(r, map, f)| {
        let mut cells = vec![
            r.run_id.clone(),
            r.split.clone(),
            r.label.clone(),
            r.configured_state.clone(),
        ];
        cells.extend(
            cols.iter()
                .map(|c| csv_f64(map.get(c).copied().flatten().unwrap_or(f64::NAN))),
        );
        cells.push(u8::from(f.loose_detected).to_string());
        cells.push(f.faults_text());
        cells
    });
    let out = csv_text(std::iter::once(head).chain(lines));
    let p = dir.join("features.csv");
    write_atomic(&p, out.as_bytes()).map_err(io(&p))?;
    // The same table as Parquet, units from the feature files.
    let mut unit_of: HashMap<&str, &str> = HashMap::new();
    for (_, _, f) in &table {
        for (n, u) in f.names.iter().zip(&f.units) {
            unit_of.entry(n.as_str()).or_insert(u.as_str());
        }
    }
    let text = |g: fn(&Row) -> &String| {
        table::Values::Str(table.iter().map(|(r, _, _)| Some(g(r).clone())).collect())
    };
    let mut columns = vec![
        Column::new("run_id", "", text(|r| &r.run_id)),
        Column::new("split", "", text(|r| &r.split)),
        Column::new("label", "", text(|r| &r.label)),
        Column::new("configured_state", "", text(|r| &r.configured_state)),
    ];
    for c in &cols {
        let unit = unit_of.get(c.as_str()).copied().unwrap_or("");
        let v = table
            .iter()
            .map(|(_, map, _)| map.get(c).map(|v| v.unwrap_or(f64::NAN)))
            .collect();
        columns.push(Column::new(c, unit, table::Values::F64(v)));
    }
    let loose = table
        .iter()
        .map(|(_, _, f)| Some(f.loose_detected))
        .collect();
    columns.push(Column::new(
        "analyzer_loose",
        "",
        table::Values::Bool(loose),
    ));
    let faults = table
        .iter()
        .map(|(_, _, f)| Some(f.faults_text()))
        .collect();
    columns.push(Column::new(
        "analyzer_faults",
        "",
        table::Values::Str(faults),
    ));
    table::write_parquet(&dir.join("features.parquet"), &columns, "run_id")?;
    Ok((conf, warnings))
}

/// What [`merge`] joined.
#[derive(Clone, Debug)]
pub struct MergeSummary {
    /// Runs of the sweep.
    pub total: usize,
    /// Rows joined.
    pub rows: usize,
    /// Failed runs among them.
    pub failed: usize,
    /// Whether `features.csv` was written (every ok run had features).
    pub features: bool,
}

/// Joins shard directories into `out`: checks they come from the same
/// sweep plan, that every run id of the sweep is present exactly once and
/// none is foreign, verifies each file's sha256, hard-links (or copies) the
/// files into `out/runs/` and writes the joined manifest.
pub fn merge(inputs: &[PathBuf], out: &Path) -> Result<MergeSummary, String> {
    if inputs.is_empty() {
        return Err("merge: no input directories".into());
    }
    let mut plan: Option<(PathBuf, PlanFile)> = None;
    let mut rows: Vec<(PathBuf, Row)> = Vec::new();
    for d in inputs {
        if crate::fsutil::same_file(d, out) {
            return Err(format!(
                "merge: the output {} is also an input",
                out.display()
            ));
        }
        let pp = d.join("sweep.json");
        let text = std::fs::read_to_string(&pp).map_err(|e| {
            format!(
                "{}: cannot read ({e}); is it a dataset directory?",
                pp.display()
            )
        })?;
        let pf: PlanFile =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", pp.display()))?;
        if pf.format != FORMAT {
            return Err(format!(
                "{}: format `{}`, expected `{FORMAT}`",
                pp.display(),
                pf.format
            ));
        }
        match &plan {
            Some((first, p0)) if p0.plan_sha256 != pf.plan_sha256 => {
                return Err(format!(
                    "{} and {} come from different sweep plans (plan sha256 {} vs {})",
                    first.display(),
                    d.display(),
                    &p0.plan_sha256[..12],
                    &pf.plan_sha256[..12]
                ));
            }
            Some(_) => {}
            None => plan = Some((d.clone(), pf)),
        }
        let mp = d.join("manifest.jsonl");
        let (rs, torn) = manifest::read_jsonl_lines(&mp).map_err(io(&mp))?;
        if torn > 0 {
            return Err(format!(
                "{}: {torn} unreadable line(s); rerun that shard to finish it",
                mp.display()
            ));
        }
        for (line, r) in rs {
            manifest::check_row(&mp, line, d, &r)?;
            rows.push((d.clone(), r));
        }
    }
    let Some((first, pf)) = plan else {
        return Err("merge: no input directories".into());
    };
    let expected: HashSet<&str> = pf.runs.iter().map(String::as_str).collect();
    let mut where_: HashMap<String, Vec<PathBuf>> = HashMap::new();
    for (d, r) in &rows {
        where_.entry(r.run_id.clone()).or_default().push(d.clone());
    }
    let mut problems = Vec::new();
    let list = |v: &[String]| {
        let mut s = v.iter().take(20).cloned().collect::<Vec<_>>().join(", ");
        if v.len() > 20 {
            s.push_str(&format!(", ... ({} in all)", v.len()));
        }
        s
    };
    let mut doubled: Vec<String> = where_
        .iter()
        .filter(|(_, d)| d.len() > 1)
        .map(|(id, d)| {
            let ds: Vec<String> = d.iter().map(|p| p.display().to_string()).collect();
            format!("{id} (in {})", ds.join(" and "))
        })
        .collect();
    doubled.sort();
    if !doubled.is_empty() {
        problems.push(format!(
            "{} run(s) doubled: {}",
            doubled.len(),
            list(&doubled)
        ));
    }
    let mut foreign: Vec<String> = where_
        .keys()
        .filter(|id| !expected.contains(id.as_str()))
        .cloned()
        .collect();
    foreign.sort();
    if !foreign.is_empty() {
        problems.push(format!(
            "{} run(s) not in the sweep: {}",
            foreign.len(),
            list(&foreign)
        ));
    }
    let missing: Vec<String> = pf
        .runs
        .iter()
        .filter(|id| !where_.contains_key(id.as_str()))
        .cloned()
        .collect();
    if !missing.is_empty() {
        problems.push(format!(
            "{} of {} run(s) missing: {}",
            missing.len(),
            pf.total_runs,
            list(&missing)
        ));
    }
    if !problems.is_empty() {
        return Err(format!("merge: {}", problems.join("; ")));
    }
    for sub in ["", "runs", "features"] {
        let d = out.join(sub);
        std::fs::create_dir_all(&d).map_err(|e| format!("{}: cannot create: {e}", d.display()))?;
    }
    let _lock = DirLock::take(out)?;
    let jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
    let results = par_map(&rows, jobs, |(d, r)| -> Result<bool, String> {
        if r.status != "ok" {
            return Ok(false);
        }
        let src = d.join(&r.path);
        let h = file_sha256(&src).map_err(io(&src))?;
        if h != r.sha256 {
            return Err(format!(
                "{}: sha256 {h} does not match the manifest ({}); rerun that shard",
                src.display(),
                r.sha256
            ));
        }
        let dst = out.join(&r.path);
        place(&src, &dst)?;
        for ext in ["npy", "json"] {
            let w = d.join("windows").join(format!("{}.{ext}", r.run_id));
            if w.exists() {
                let wd = out.join("windows");
                std::fs::create_dir_all(&wd)
                    .map_err(|e| format!("{}: cannot create: {e}", wd.display()))?;
                place(&w, &wd.join(format!("{}.{ext}", r.run_id)))?;
            }
        }
        let fs = d.join("features").join(format!("{}.json", r.run_id));
        let has = fs.exists();
        if has {
            place(
                &fs,
                &out.join("features").join(format!("{}.json", r.run_id)),
            )?;
        }
        Ok(has)
    });
    let mut all_features = true;
    for (res, (_, r)) in results.into_iter().zip(&rows) {
        let has = res?;
        if r.status == "ok" && !has {
            all_features = false;
        }
    }
    let mut joined: Vec<Row> = rows.into_iter().map(|(_, r)| r).collect();
    joined.sort_by(|a, b| a.run_id.cmp(&b.run_id));
    finish_dir(out, &joined, &pf.axes)?;
    let merged = PlanFile {
        shard: None,
        ..pf.clone()
    };
    let pj = serde_json::to_string_pretty(&merged).map_err(|e| e.to_string())?;
    let pp = out.join("sweep.json");
    write_atomic(&pp, pj.as_bytes()).map_err(io(&pp))?;
    card::copy_provenance(&first, out, &merged.card)?;
    let windowed = joined.iter().filter(|r| r.status == "ok").all(|r| {
        out.join("windows")
            .join(format!("{}.json", r.run_id))
            .exists()
    });
    if windowed && out.join("windows").exists() {
        super::windows::write_index(out, &joined)?;
    }
    write_card(out, &merged, &joined)?;
    if all_features {
        write_features_csv(out, &joined)?;
    }
    Ok(MergeSummary {
        total: pf.total_runs,
        rows: joined.len(),
        failed: joined.iter().filter(|r| r.status != "ok").count(),
        features: all_features,
    })
}

/// Hard-links `src` to `dst` (copying across file systems), atomically.
/// A `dst` that already is `src` (a merge rerun into the same output) is
/// left alone: renaming a second link of one inode over the other is a
/// no-op for rename(2), which would leave the temporary link behind.
fn place(src: &Path, dst: &Path) -> Result<(), String> {
    if crate::fsutil::same_file(src, dst) {
        return Ok(());
    }
    let dir = dst.parent().unwrap_or(Path::new("."));
    let name = dst
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let _ = std::fs::remove_file(&tmp);
    if std::fs::hard_link(src, &tmp).is_err() {
        std::fs::copy(src, &tmp).map_err(io(src))?;
        std::fs::File::open(&tmp)
            .and_then(|f| f.sync_all())
            .map_err(io(&tmp))?;
    }
    let renamed = std::fs::rename(&tmp, dst).map_err(io(dst));
    // Still there when rename(2) found both names on one inode (a `dst`
    // linked to `src` meanwhile) or failed: never leave it.
    let _ = std::fs::remove_file(&tmp);
    renamed
}
