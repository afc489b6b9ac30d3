//! The manifest of a dataset directory: one row per run, as JSON Lines
//! (`manifest.jsonl`, appended and fsynced after each run, the record that
//! resume trusts) and CSV (`manifest.csv`, written at the end with the same
//! rows). Columns are listed in `docs/datasets.md`.

use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

/// One run of the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Row {
    /// Stable run id.
    pub run_id: String,
    /// `ok` or `failed`.
    pub status: String,
    /// Why the run failed (empty when ok).
    pub error: String,
    /// What failed: `io` (reading or writing files, e.g. a full disk:
    /// retried on resume) or `model` (config, solver, divergence: kept as
    /// failed unless `--retry-failed`); empty when ok, and in manifests
    /// written before this field (taken as `model`).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub failure: String,
    /// `train`, `validation` or `test`.
    pub split: String,
    /// Derived label (`loose_active`, `loose_inactive`, `normal`,
    /// `normal_lifting`, and with a rub `rub`, `rub_inactive` or the
    /// pedestal's label with `+rub` / `+rub_inactive`; empty when failed).
    pub label: String,
    /// Configured pedestal state, `loose` or `normal`.
    pub configured_state: String,
    /// Loose side `A`/`B` (empty when normal).
    pub loose_side: String,
    /// The fault's pedestal (empty without `[fault]`).
    pub pedestal: String,
    /// Whether an edge of that pedestal left contact after the run-in.
    pub lifted_off: Option<bool>,
    /// Impacts after the run-in.
    pub impacts: Option<u64>,
    /// Largest lift of the pedestal's edges after the run-in, m (negative:
    /// pressed into the foundation throughout).
    pub max_lift_m: Option<f64>,
    /// The configured rub's disk (empty without a rub; absent in manifests
    /// written before it).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub rub: String,
    /// Entries of the rotor into rub contact after the run-in (None
    /// without a rub).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rub_contacts: Option<u64>,
    /// Fraction of the output time in rub contact.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rub_contact_fraction: Option<f64>,
    /// Largest rub penetration r - c after the run-in, m (negative: never
    /// touched).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rub_max_penetration_m: Option<f64>,
    /// Axis values by axis name.
    pub params: serde_json::Map<String, serde_json::Value>,
    /// The MCAP, relative to the dataset directory (empty when failed).
    pub path: String,
    /// sha256 of the MCAP (empty when failed).
    pub sha256: String,
    /// Size of the MCAP, bytes.
    pub bytes: u64,
    /// Simulation (noise) seed.
    pub seed: u64,
    /// Output duration, s.
    pub duration_s: f64,
    /// Run-in before the output, s.
    pub run_in_s: f64,
    /// Simulated time in all (run-in + output), s.
    pub simulated_s: f64,
    /// Solver steps taken.
    pub steps: u64,
    /// sha256 of the run and rig TOML simulated.
    pub config_sha256: String,
    /// The rotordaq that made the row: `VERSION (GIT_COMMIT)` (empty in
    /// manifests written before this field).
    #[serde(default)]
    pub rotordaq: String,
}

/// Reads `manifest.jsonl`; a line that does not parse (a torn last line
/// after a kill) is skipped and counted. Later rows of an id replace
/// earlier ones.
pub fn read_jsonl(path: &Path) -> std::io::Result<(Vec<Row>, usize)> {
    let (rows, bad) = read_jsonl_lines(path)?;
    Ok((rows.into_iter().map(|(_, r)| r).collect(), bad))
}

/// As [`read_jsonl`], each row with its 1-based line in the file.
pub fn read_jsonl_lines(path: &Path) -> std::io::Result<(Vec<(usize, Row)>, usize)> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((Vec::new(), 0)),
        Err(e) => return Err(e),
    };
    let mut rows: Vec<(usize, Row)> = Vec::new();
    let mut index = std::collections::HashMap::new();
    let mut bad = 0;
    for (k, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<Row>(line) {
            Ok(r) => {
                if let Some(&i) = index.get(&r.run_id) {
                    rows[i] = (k + 1, r);
                } else {
                    index.insert(r.run_id.clone(), rows.len());
                    rows.push((k + 1, r));
                }
            }
            Err(_) => bad += 1,
        }
    }
    Ok((rows, bad))
}

/// Checks the names a row gives to files in the dataset directory `dir`
/// (read from `manifest` at `line`): `path` (when set) must be a plain
/// relative path inside `dir`, `run_id` (which names `features/ID.json`) a
/// plain name. Returns the row's file, if any.
pub fn check_row(
    manifest: &Path,
    line: usize,
    dir: &Path,
    row: &Row,
) -> Result<Option<std::path::PathBuf>, String> {
    let at = format!("{} line {line}", manifest.display());
    crate::fsutil::check_safe_name(&row.run_id)
        .map_err(|e| format!("{at}: run_id {e} (expected a plain name)"))?;
    if row.path.is_empty() {
        if row.status == "ok" {
            return Err(format!(
                "{at} (run {}): an ok run without a path",
                row.run_id
            ));
        }
        return Ok(None);
    }
    crate::fsutil::check_relative(dir, &row.path, &format!("{at} (run {})", row.run_id)).map(Some)
}

/// A row as one JSON line (no newline).
pub fn json_line(row: &Row) -> String {
    serde_json::to_string(row).unwrap_or_default()
}

/// Appends rows to `manifest.jsonl`, each flushed and fsynced.
pub struct Appender {
    file: std::fs::File,
}

impl Appender {
    /// Opens for appending (creating the file).
    pub fn open(path: &Path) -> std::io::Result<Self> {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)?;
        Ok(Self { file })
    }

    /// Writes one row and syncs it to disk.
    pub fn append(&mut self, row: &Row) -> std::io::Result<()> {
        let mut line = json_line(row);
        line.push('\n');
        self.file.write_all(line.as_bytes())?;
        self.file.flush()?;
        self.file.sync_data()
    }
}

/// Records as CSV text through the `csv` crate: a field is quoted (RFC
/// 4180) when it holds `,`, `"` or a line break; lines end with `\n`.
pub fn csv_text<R, F>(records: impl IntoIterator<Item = R>) -> String
where
    R: IntoIterator<Item = F>,
    F: AsRef<[u8]>,
{
    let mut w = csv::WriterBuilder::new()
        .flexible(true)
        .from_writer(Vec::new());
    for r in records {
        // Writing to memory cannot fail (and `flexible` allows any width).
        w.write_record(r).expect("CSV to memory");
    }
    let bytes = w.into_inner().expect("CSV to memory");
    // Every field is UTF-8 text, and so is the quoting.
    String::from_utf8(bytes).expect("UTF-8 fields")
}

/// A float for CSV: shortest round-trip text, `NaN` for NaN.
pub fn csv_f64(x: f64) -> String {
    if x.is_nan() {
        "NaN".into()
    } else {
        format!("{x:?}")
    }
}

fn json_cell(v: Option<&serde_json::Value>) -> String {
    match v {
        None | Some(serde_json::Value::Null) => String::new(),
        Some(serde_json::Value::String(s)) => s.clone(),
        Some(serde_json::Value::Number(n)) => match n.as_f64() {
            Some(x) if n.is_f64() => csv_f64(x),
            _ => n.to_string(),
        },
        Some(other) => other.to_string(),
    }
}

/// CSV columns before the parameters.
pub const CSV_HEAD: &[&str] = &[
    "run_id",
    "status",
    "split",
    "label",
    "configured_state",
    "loose_side",
    "pedestal",
    "lifted_off",
    "impacts",
    "max_lift_m",
    "rub",
    "rub_contacts",
    "rub_contact_fraction",
    "rub_max_penetration_m",
];

/// CSV columns after the parameters.
pub const CSV_TAIL: &[&str] = &[
    "path",
    "sha256",
    "bytes",
    "seed",
    "duration_s",
    "run_in_s",
    "simulated_s",
    "steps",
    "config_sha256",
    "rotordaq",
    "error",
    "failure",
];

/// The manifest as CSV: [`CSV_HEAD`], `param.NAME` per axis (in `axes`
/// order), [`CSV_TAIL`].
pub fn to_csv(rows: &[Row], axes: &[String]) -> String {
    let mut head: Vec<String> = CSV_HEAD.iter().map(|s| s.to_string()).collect();
    head.extend(axes.iter().map(|a| format!("param.{a}")));
    head.extend(CSV_TAIL.iter().map(|s| s.to_string()));
    let lines = rows.iter().map(|r| {
        let opt = |v: Option<String>| v.unwrap_or_default();
        let mut cells = vec![
            r.run_id.clone(),
            r.status.clone(),
            r.split.clone(),
            r.label.clone(),
            r.configured_state.clone(),
            r.loose_side.clone(),
            r.pedestal.clone(),
            opt(r.lifted_off.map(|b| b.to_string())),
            opt(r.impacts.map(|b| b.to_string())),
            opt(r.max_lift_m.map(csv_f64)),
            r.rub.clone(),
            opt(r.rub_contacts.map(|b| b.to_string())),
            opt(r.rub_contact_fraction.map(csv_f64)),
            opt(r.rub_max_penetration_m.map(csv_f64)),
        ];
        for a in axes {
            cells.push(json_cell(r.params.get(a)));
        }
        cells.extend([
            r.path.clone(),
            r.sha256.clone(),
            r.bytes.to_string(),
            r.seed.to_string(),
            csv_f64(r.duration_s),
            csv_f64(r.run_in_s),
            csv_f64(r.simulated_s),
            r.steps.to_string(),
            r.config_sha256.clone(),
            r.rotordaq.clone(),
            r.error.clone(),
            r.failure.clone(),
        ]);
        cells
    });
    csv_text(std::iter::once(head).chain(lines))
}

/// The manifest as Parquet columns (`manifest.parquet`): the CSV's columns,
/// typed (strings, booleans, int64, double; an axis of numbers is double,
/// of integers int64, else string), empty strings and absent values null.
pub fn to_columns(rows: &[Row], axes: &[String]) -> Vec<super::table::Column> {
    use super::table::{Column, Values};
    let col = Column::new;
    let s = |f: fn(&Row) -> &String| {
        Values::Str(
            rows.iter()
                .map(|r| Some(f(r).clone()).filter(|x| !x.is_empty()))
                .collect(),
        )
    };
    let f = |f: fn(&Row) -> f64| Values::F64(rows.iter().map(|r| Some(f(r))).collect());
    let i =
        |f: fn(&Row) -> u64| Values::I64(rows.iter().map(|r| i64::try_from(f(r)).ok()).collect());
    let mut c = vec![
        col("run_id", "", s(|r| &r.run_id)),
        col("status", "", s(|r| &r.status)),
        col("split", "", s(|r| &r.split)),
        col("label", "", s(|r| &r.label)),
        col("configured_state", "", s(|r| &r.configured_state)),
        col("loose_side", "", s(|r| &r.loose_side)),
        col("pedestal", "", s(|r| &r.pedestal)),
        col(
            "lifted_off",
            "",
            Values::Bool(rows.iter().map(|r| r.lifted_off).collect()),
        ),
        col(
            "impacts",
            "",
            Values::I64(
                rows.iter()
                    .map(|r| r.impacts.and_then(|x| i64::try_from(x).ok()))
                    .collect(),
            ),
        ),
        col(
            "max_lift_m",
            "m",
            Values::F64(rows.iter().map(|r| r.max_lift_m).collect()),
        ),
        col("rub", "", s(|r| &r.rub)),
        col(
            "rub_contacts",
            "",
            Values::I64(
                rows.iter()
                    .map(|r| r.rub_contacts.and_then(|x| i64::try_from(x).ok()))
                    .collect(),
            ),
        ),
        col(
            "rub_contact_fraction",
            "",
            Values::F64(rows.iter().map(|r| r.rub_contact_fraction).collect()),
        ),
        col(
            "rub_max_penetration_m",
            "m",
            Values::F64(rows.iter().map(|r| r.rub_max_penetration_m).collect()),
        ),
    ];
    for a in axes {
        let vals: Vec<Option<&serde_json::Value>> = rows
            .iter()
            .map(|r| r.params.get(a).filter(|v| !v.is_null()))
            .collect();
        let all = |p: fn(&serde_json::Value) -> bool| vals.iter().flatten().all(|v| p(v));
        let values = if all(|v| v.is_i64()) {
            Values::I64(vals.iter().map(|v| v.and_then(|v| v.as_i64())).collect())
        } else if all(|v| v.is_number()) {
            Values::F64(vals.iter().map(|v| v.and_then(|v| v.as_f64())).collect())
        } else {
            Values::Str(vals.iter().map(|v| v.map(|v| json_cell(Some(v)))).collect())
        };
        c.push(col(&format!("param.{a}"), "", values));
    }
    c.extend([
        col("path", "", s(|r| &r.path)),
        col("sha256", "", s(|r| &r.sha256)),
        col("bytes", "B", i(|r| r.bytes)),
        col("seed", "", i(|r| r.seed)),
        col("duration_s", "s", f(|r| r.duration_s)),
        col("run_in_s", "s", f(|r| r.run_in_s)),
        col("simulated_s", "s", f(|r| r.simulated_s)),
        col("steps", "", i(|r| r.steps)),
        col("config_sha256", "", s(|r| &r.config_sha256)),
        col("rotordaq", "", s(|r| &r.rotordaq)),
        col("error", "", s(|r| &r.error)),
        col("failure", "", s(|r| &r.failure)),
    ]);
    c
}

/// Writes `bytes` to `path` atomically: a temporary name in the same
/// directory, fsync, rename, fsync of the directory.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)?;
    sync_dir(dir)
}

/// fsync of a directory (makes renames in it durable).
pub fn sync_dir(dir: &Path) -> std::io::Result<()> {
    std::fs::File::open(dir)?.sync_all()
}
