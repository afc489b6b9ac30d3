//! `rotordaq dataset SWEEP.toml -o DIR`: a labelled synthetic dataset, and
//! `rotordaq dataset merge DIR... -o DIR` (docs/datasets.md).

use super::common::CliResult;
use rotordaq::config::Kind;
use rotordaq::dataset::{DatasetOptions, Shard, Sweep, merge, run_sweep};
use rotordaq::progress::{ProgressMode, fmt_secs};
use std::path::PathBuf;

/// Arguments of `dataset`.
#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    #[command(subcommand)]
    command: Option<Sub>,
    /// The sweep file (TOML), or the name of an embedded sweep
    /// (`rotordaq configs list`) when no file has that name.
    #[arg(required = true)]
    sweep: Option<PathBuf>,
    /// Output directory (created; rerunning resumes it). Not needed with
    /// `--dry-run`.
    #[arg(long, short, required_unless_present = "dry_run")]
    out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Only shard i of N (0-based, e.g. 3/8): a deterministic share by run id.
    #[arg(long)]
    shard: Option<String>,
    /// Also store the analyzer's feature vector per run (features.csv).
    #[arg(long)]
    features: bool,
    /// Redo runs recorded as failed.
    #[arg(long)]
    retry_failed: bool,
    /// Also cut every run into waveform windows of LENGTH_S seconds every
    /// HOP_S (default LENGTH_S), with ground-truth labels per window:
    /// windows/ID.npy (float32, windows x channels x samples),
    /// windows/ID.json and windows.parquet.
    #[arg(long, value_name = "LENGTH_S[,HOP_S]")]
    windows: Option<String>,
    /// When stderr is not a terminal (batch logs), print a progress line
    /// (runs done, rate, ETA) every SECS seconds; 0: none. On a terminal a
    /// bar is drawn instead.
    #[arg(long, value_name = "SECS", default_value_t = 30.0)]
    progress_every: f64,
    /// Check the sweep and list the runs without simulating.
    #[arg(long)]
    dry_run: bool,
    /// Also write the sweep's summary as JSON
    /// (schemas/dataset.summary.schema.json) to OUT (`-` or no value:
    /// stdout, which then carries the JSON only).
    #[arg(long, value_name = "OUT", num_args = 0..=1, default_missing_value = "-")]
    json: Option<PathBuf>,
}

#[derive(clap::Subcommand)]
enum Sub {
    /// Join shard directories: checks that every run of the sweep is there
    /// exactly once, verifies checksums, writes one manifest.
    Merge(MergeArgs),
    /// How hard the dataset is: the best single-feature threshold and a
    /// logistic regression, fitted on train, scored on validation and test,
    /// with the confusion matrix and the class balance per split.
    Baseline(BaselineArgs),
}

/// Arguments of `dataset baseline`.
#[derive(clap::Args)]
pub struct BaselineArgs {
    /// Dataset directory (made with --features).
    dir: PathBuf,
    /// Label column to predict (e.g. `configured_state`).
    #[arg(long, default_value = "label")]
    label: String,
    /// Only these feature columns (comma-separated; default: every numeric
    /// column but ids, splits, labels and the analyzer's verdicts).
    #[arg(long, value_delimiter = ',')]
    features: Vec<String>,
    /// Only rows of these classes (comma-separated), e.g.
    /// `loose_active,normal`.
    #[arg(long, value_delimiter = ',')]
    classes: Vec<String>,
    /// Single-feature rules listed in the text output.
    #[arg(long, default_value_t = 5)]
    top: usize,
    /// Also write the result as JSON (schemas/dataset.baseline.schema.json)
    /// to OUT (`-` or no value: stdout, which then carries the JSON only).
    #[arg(long, value_name = "OUT", num_args = 0..=1, default_missing_value = "-")]
    json: Option<PathBuf>,
}

/// Arguments of `dataset merge`.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// Shard directories.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Output directory.
    #[arg(long, short)]
    out: PathBuf,
}

/// Runs `dataset`.
pub fn run(args: Args) -> CliResult {
    if let Some(Sub::Baseline(b)) = args.command {
        use rotordaq::dataset::baseline;
        let t = baseline::read_table(&b.dir)?;
        let opts = baseline::Options {
            label: b.label,
            features: b.features,
            classes: b.classes,
        };
        let r = baseline::baseline(&t, &opts)?;
        if let Some(j) = &b.json {
            super::common::emit_json(j, &serde_json::to_string_pretty(&r)?)?;
            if super::common::json_to_stdout(j) {
                return Ok(());
            }
        }
        print!("{}", baseline::render(&r, b.top));
        return Ok(());
    }
    if let Some(Sub::Merge(m)) = args.command {
        let s = merge(&m.dirs, &m.out)?;
        println!(
            "merged {} of {} runs ({} failed) into {}{}",
            s.rows,
            s.total,
            s.failed,
            m.out.display(),
            if s.features {
                ", with features.csv"
            } else {
                ""
            }
        );
        return Ok(());
    }
    let Some(sweep_path) = args.sweep else {
        return Err("usage: rotordaq dataset SWEEP.toml -o DIR".into());
    };
    let sweep_path = super::common::resolve(&sweep_path, Kind::Sweep)?.path();
    let sweep = Sweep::load(&sweep_path)?;
    let shard = args.shard.as_deref().map(Shard::parse).transpose()?;
    if args.dry_run {
        let plan = sweep.plan()?;
        let mine: Vec<_> = plan
            .iter()
            .filter(|r| shard.is_none_or(|s| s.contains(&r.id)))
            .collect();
        println!(
            "{}: {} runs ({} grid points x {} samples), {} in this shard; all configs valid",
            sweep_path.display(),
            plan.len(),
            sweep.grid_points(),
            sweep.samples,
            mine.len()
        );
        for r in mine {
            let p: Vec<String> = sweep
                .axes
                .iter()
                .map(|a| match r.params.iter().find(|(n, _)| n == &a.name) {
                    Some((n, v)) => format!("{n}={}", rotordaq::dataset::sweep::value_text(v)),
                    None => format!("{}=inactive", a.name),
                })
                .collect();
            println!("{} {} {}", r.id, r.split, p.join(" "));
        }
        return Ok(());
    }
    let Some(out) = args.out else {
        return Err("usage: rotordaq dataset SWEEP.toml -o DIR".into());
    };
    if !(args.progress_every >= 0.0 && args.progress_every.is_finite()) {
        return Err(format!(
            "--progress-every {}: expected seconds >= 0 (0: no progress lines)",
            args.progress_every
        )
        .into());
    }
    let jobs = match args.jobs {
        Some(0) => return Err("--jobs 0: expected at least 1 worker".into()),
        Some(n) => n,
        None => DatasetOptions::default().jobs,
    };
    let windows = args
        .windows
        .as_deref()
        .map(rotordaq::dataset::windows::WindowSpec::parse)
        .transpose()?;
    let opts = DatasetOptions {
        jobs,
        shard,
        features: args.features,
        retry_failed: args.retry_failed,
        windows,
        progress: ProgressMode::auto(args.progress_every, super::common::ui().quiet),
    };
    let s = run_sweep(&sweep, &out, &opts)?;
    for w in &s.warnings {
        eprintln!("warning: {w}");
    }
    if let Some(j) = &args.json {
        let summary = rotordaq::summary::DatasetJson::new(&out, shard.map(|sh| sh.to_string()), &s);
        super::common::emit_json(j, &serde_json::to_string_pretty(&summary)?)?;
        if super::common::json_to_stdout(j) {
            return Ok(());
        }
    }
    let mut labels = std::collections::BTreeMap::new();
    for r in &s.rows {
        let k = if r.status == "ok" {
            r.label.as_str()
        } else {
            "failed"
        };
        *labels.entry(k.to_string()).or_insert(0usize) += 1;
    }
    let l: Vec<String> = labels.iter().map(|(k, v)| format!("{k} {v}")).collect();
    println!(
        "{}: {} runs{}: {} done now, {} already done, {} redone; {} failed; {} wall, {:.1} s simulated",
        out.display(),
        s.planned,
        match shard {
            Some(sh) => format!(" (shard {sh} of {} runs)", s.total),
            None => String::new(),
        },
        s.ran,
        s.skipped,
        s.redone,
        s.failed,
        fmt_secs(s.wall),
        s.simulated
    );
    println!("  labels: {}", l.join(", "));
    for r in s.rows.iter().filter(|r| r.status != "ok").take(10) {
        println!("  failed {}: {}", r.run_id, r.error);
    }
    if let Some(c) = &s.confusion {
        println!("  analyzer (pedestal_looseness found) against labels:");
        print!("{}", c.render());
    }
    Ok(())
}
