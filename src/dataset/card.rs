//! The dataset card: `DIR/README.md`, generated from the plan record
//! (`sweep.json`) and the manifest rows, so that a shard, a resumed run and
//! a merge of shards all write the same card for the same runs. Beside it
//! the sweep file (`DIR/sweep.toml`, verbatim) and the base run and rig
//! configs (`DIR/config/`) the runs were derived from.

use super::manifest::Row;
use super::split::{Method, SPLITS};
use super::sweep::{ActiveRule, CardText, Sweep};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// What the card says about the sweep (kept in `sweep.json`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CardInfo {
    /// Description, license and citation from the sweep file.
    #[serde(default)]
    pub text: CardText,
    /// File names of the base run and rig configs (in `config/`).
    #[serde(default)]
    pub base_run: String,
    /// See `base_run`.
    #[serde(default)]
    pub base_rig: String,
    /// Sweep seed.
    #[serde(default)]
    pub seed: u64,
    /// Grid points and runs per grid point.
    #[serde(default)]
    pub grid_points: usize,
    /// See `grid_points`.
    #[serde(default)]
    pub samples: u64,
    /// Per axis: (name, key paths, how its values are made).
    #[serde(default)]
    pub axes: Vec<(String, String, String)>,
    /// The label rule, in words.
    #[serde(default)]
    pub labels: String,
    /// The split method, in words.
    #[serde(default)]
    pub split: String,
    /// Requested train, validation and test fractions.
    #[serde(default)]
    pub fractions: [f64; 3],
}

/// The card's facts about `sweep`.
pub fn info(sweep: &Sweep) -> CardInfo {
    let name = |p: &Path| {
        p.file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default()
    };
    let active = match sweep.labels.active {
        ActiveRule::LiftOff => {
            "an edge of the fault's pedestal left contact after the run-in".to_string()
        }
        ActiveRule::Impacts => format!(
            "at least {} impact(s) of the fault's pedestal after the run-in",
            sweep.labels.min_impacts
        ),
        ActiveRule::LiftOffOrImpacts => format!(
            "an edge of the fault's pedestal left contact, or at least {} impact(s), after the run-in",
            sweep.labels.min_impacts
        ),
    };
    let split = match &sweep.split.method {
        Method::Stratified => "stratified: exact counts per grid point (every grid axis, e.g. the \
                               configured state, balanced across the splits), runs ordered by a hash \
                               of the sweep seed and run id"
            .to_string(),
        Method::Grouped { axis, bins: 0 } => format!(
            "grouped by the value of axis `{axis}`: all runs of one value are in one split (unseen \
             values in validation and test)"
        ),
        Method::Grouped { axis, bins } => format!(
            "grouped by axis `{axis}` in {bins} equal-width bins: all runs of one bin are in one split \
             (unseen operating ranges in validation and test)"
        ),
        Method::Hash => "hash: each run from a hash of its id (stable when runs are added; \
                         binomial counts)"
            .to_string(),
    };
    CardInfo {
        text: sweep.card.clone(),
        base_run: name(&sweep.base.run_source.path),
        base_rig: name(&sweep.base.rig_source.path),
        seed: sweep.seed,
        grid_points: sweep.grid_points(),
        samples: sweep.samples,
        axes: sweep.axis_descriptions(),
        labels: active,
        split,
        fractions: [sweep.split.train, sweep.split.validation, sweep.split.test],
    }
}

/// Writes `DIR/sweep.toml` and `DIR/config/{run,rig}` from `sweep`.
pub fn write_provenance(dir: &Path, sweep: &Sweep, info: &CardInfo) -> Result<(), String> {
    let cfg = dir.join("config");
    std::fs::create_dir_all(&cfg).map_err(|e| format!("{}: cannot create: {e}", cfg.display()))?;
    let files = [
        (dir.join("sweep.toml"), sweep.text()),
        (
            cfg.join(&info.base_run),
            sweep.base.run_source.text.as_str(),
        ),
        (
            cfg.join(&info.base_rig),
            sweep.base.rig_source.text.as_str(),
        ),
    ];
    for (p, text) in files {
        super::manifest::write_atomic(&p, text.as_bytes())
            .map_err(|e| format!("{}: cannot write: {e}", p.display()))?;
    }
    Ok(())
}

/// Copies the provenance files of dataset directory `from` into `to`
/// (merge); absent files (shards written before the card) are skipped.
pub fn copy_provenance(from: &Path, to: &Path, info: &CardInfo) -> Result<(), String> {
    let mut names = vec![std::path::PathBuf::from("sweep.toml")];
    for n in [&info.base_run, &info.base_rig] {
        if !n.is_empty() {
            names.push(Path::new("config").join(n));
        }
    }
    for n in names {
        let src = from.join(&n);
        let Ok(bytes) = std::fs::read(&src) else {
            continue;
        };
        let dst = to.join(&n);
        if let Some(d) = dst.parent() {
            std::fs::create_dir_all(d)
                .map_err(|e| format!("{}: cannot create: {e}", d.display()))?;
        }
        super::manifest::write_atomic(&dst, &bytes)
            .map_err(|e| format!("{}: cannot write: {e}", dst.display()))?;
    }
    Ok(())
}

/// Counts of one split.
#[derive(Default)]
struct Tally {
    runs: usize,
    failed: usize,
    by_state: BTreeMap<String, usize>,
    by_label: BTreeMap<String, usize>,
}

/// The card's Markdown for the plan record fields and `rows`.
#[allow(clippy::too_many_arguments)]
pub fn render(
    sweep_name: &str,
    rotordaq: &str,
    sweep_sha256: &str,
    plan_sha256: &str,
    total_runs: usize,
    shard: Option<&str>,
    info: &CardInfo,
    rows: &[Row],
) -> String {
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(w, "# Dataset `{sweep_name}`\n");
    if !info.text.description.is_empty() {
        let _ = writeln!(w, "{}\n", info.text.description.trim());
    }
    let _ = writeln!(
        w,
        "Simulated runs of the dual-rotor rig with a bearing pedestal that may be loose, each \
         recorded by the virtual DAQ to an MCAP file, labelled from the simulation's ground truth. \
         Generated by `rotordaq dataset` (rotordaq {rotordaq}); this file is generated too.\n"
    );
    let _ = writeln!(w, "| | |\n|---|---|");
    let _ = writeln!(
        w,
        "| runs | {} of {total_runs}{} |",
        rows.len(),
        match shard {
            Some(s) => format!(" (shard {s})"),
            None => String::new(),
        }
    );
    let _ = writeln!(
        w,
        "| grid | {} grid point(s) x {} run(s) |",
        info.grid_points, info.samples
    );
    let _ = writeln!(w, "| sweep seed | {} |", info.seed);
    let _ = writeln!(w, "| sweep file | `sweep.toml`, sha256 `{sweep_sha256}` |");
    let _ = writeln!(
        w,
        "| plan | sha256 `{plan_sha256}` (every run id and config digest) |"
    );
    let _ = writeln!(
        w,
        "| base configs | `config/{}`, `config/{}` |",
        info.base_run, info.base_rig
    );
    let _ = writeln!(w, "| made by | rotordaq {rotordaq} |\n");

    let _ = writeln!(w, "## Parameters\n");
    let _ = writeln!(
        w,
        "Every run is the base config with these axes applied (values per run in the manifest's \
         `param.NAME` columns). An axis that does not act on a run (the loosened side's \
         parameters when the pedestal is tight) is not drawn for it: its value is null (CSV: \
         empty).\n"
    );
    let _ = writeln!(w, "| axis | sets | values |\n|---|---|---|");
    for (n, k, how) in &info.axes {
        let _ = writeln!(w, "| `{n}` | {k} | {how} |");
    }

    let _ = writeln!(w, "\n## Labels\n");
    let _ = writeln!(
        w,
        "`configured_state` is the fault as configured (`loose` or `normal`). The pedestal counts \
         as active when {}. `label` is then `loose_active`, `loose_inactive` (loosened but never \
         moved: it behaves as a tight one), `normal`, or `normal_lifting` (tight yet lifted). \
         `lifted_off`, `impacts` and `max_lift_m` give the ground truth behind it. `impacts` \
         counts impacts with rebound after the run-in; arrivals that seat without rebound are \
         not counted there, but every event is in the MCAP's `/truth/impacts` (an arrival with \
         `restitution` 0). A run with a rotor-stator rub (`rub` names its disk) is `rub` when \
         the rotor touched the casing after the run-in and `rub_inactive` when it never did; \
         with a pedestal label other than `normal` the rub's part is appended (`loose_active+rub`). \
         `rub_contacts`, `rub_contact_fraction` and `rub_max_penetration_m` give its ground truth.\n",
        info.labels
    );

    let _ = writeln!(w, "## Splits\n");
    let [ft, fv, fe] = info.fractions;
    let _ = writeln!(
        w,
        "Requested train / validation / test: {ft} / {fv} / {fe}. Method: {}.\n",
        info.split
    );
    let mut tallies: BTreeMap<&str, Tally> = BTreeMap::new();
    let mut labels: Vec<String> = Vec::new();
    let mut states: Vec<String> = Vec::new();
    for r in rows {
        let t = tallies.entry(r.split.as_str()).or_default();
        t.runs += 1;
        if r.status != "ok" {
            t.failed += 1;
        }
        *t.by_state.entry(r.configured_state.clone()).or_default() += 1;
        if !r.label.is_empty() {
            *t.by_label.entry(r.label.clone()).or_default() += 1;
            if !labels.contains(&r.label) {
                labels.push(r.label.clone());
            }
        }
        if !states.contains(&r.configured_state) {
            states.push(r.configured_state.clone());
        }
    }
    labels.sort();
    states.sort();
    let mut head = "| split | runs | share | failed |".to_string();
    let mut rule = "|---|---:|---:|---:|".to_string();
    for st in &states {
        let _ = write!(head, " configured {st} |");
        rule.push_str("---:|");
    }
    for l in &labels {
        let _ = write!(head, " `{l}` |");
        rule.push_str("---:|");
    }
    let _ = writeln!(w, "{head}\n{rule}");
    let n = rows.len().max(1) as f64;
    for sp in SPLITS {
        let Some(t) = tallies.get(sp) else {
            continue;
        };
        let mut line = format!(
            "| {sp} | {} | {:.3} | {} |",
            t.runs,
            t.runs as f64 / n,
            t.failed
        );
        for st in &states {
            let _ = write!(line, " {} |", t.by_state.get(st).copied().unwrap_or(0));
        }
        for l in &labels {
            let _ = write!(line, " {} |", t.by_label.get(l).copied().unwrap_or(0));
        }
        let _ = writeln!(w, "{line}");
    }

    let _ = writeln!(w, "\n## Files\n");
    let _ = writeln!(
        w,
        "- `manifest.parquet` (and `manifest.csv`, `manifest.jsonl`): one row per run (id, split, \
         label, ground truth, parameters, file, sha256, seed, the rotordaq that made it); columns \
         and units in rotordaq's `docs/datasets.md` and in the Parquet schema's metadata.\n\
         - `runs/ID.mcap`: the recording (every DAQ channel, keyphasors, ground truth, the exact \
         run and rig TOML as attachments); any MCAP reader decodes it.\n\
         - `features.parquet`, `features.csv`, `features/ID.json` (with `--features`): the \
         analyzer's features, one row per run.\n\
         - `windows/ID.npy`, `windows/ID.json`, `windows.parquet` (with `--windows`): fixed-length \
         waveform windows per channel and each window's ground-truth labels.\n\
         - `sweep.json`: the plan (every run id), `sweep.toml` and `config/`: what it was made from.\n"
    );
    let _ = writeln!(w, "## First steps\n");
    let _ = writeln!(
        w,
        "- Load the table: `pandas.read_parquet(\"features.parquet\")` (or `manifest.parquet` for \
         the labels and parameters alone); train on `split == \"train\"`, report on \
         `split == \"test\"`.\n\
         - Baselines to beat: `rotordaq dataset baseline DIR` prints, on the test split, the best \
         single-feature threshold and a logistic regression's accuracy with its confusion matrix \
         (`--json` for the figures).\n\
         - Raw signals: `rotordaq.load_windows(DIR, run_id)` in Python (`pip install ./python` \
         from the rotordaq repository), or any MCAP reader on `runs/ID.mcap`.\n"
    );
    let _ = writeln!(w, "## Reproducing\n");
    let _ = writeln!(
        w,
        "With rotordaq {rotordaq}: put `config/{}` where `sweep.toml`'s `base` points (or edit \
         `base`), then `rotordaq dataset sweep.toml -o DIR`. Runs are deterministic: the same \
         sweep gives byte-identical files, on any number of workers or shards.\n",
        info.base_run
    );
    let _ = writeln!(w, "## License and citation\n");
    if info.text.license.is_empty() {
        let _ = writeln!(
            w,
            "License: not stated (the sweep file has no `license` key in `[sweep]`).\n"
        );
    } else {
        let _ = writeln!(w, "License: {}\n", info.text.license.trim());
    }
    if info.text.citation.is_empty() {
        let _ = writeln!(
            w,
            "Cite as: `{sweep_name}`, a dataset generated with rotordaq {rotordaq} (sweep sha256 \
             `{}`).",
            &sweep_sha256[..sweep_sha256.len().min(12)]
        );
    } else {
        let _ = writeln!(w, "Cite as: {}", info.text.citation.trim());
    }
    s
}
