//! `rotordaq import INPUT [--map MAP.toml] -o OUT.mcap`: a recording from
//! another tool (CSV, WAV, NumPy, MATLAB, TDMS) as a rotordaq log.

use super::common::{CliResult, check_outputs};
use rotordaq::import::{ImportOptions, Mapping, import_to_mcap};
use std::path::PathBuf;

/// Arguments of `import`.
#[derive(clap::Args)]
pub struct Args {
    /// The recording: .csv, .wav, .npy, .npz, .mat or .tdms.
    input: PathBuf,
    /// Mapping file (TOML): names, sensor kinds, units, sensitivities,
    /// locations, keyphasor/tachometer channels, speeds. See docs/import.md.
    #[arg(long)]
    map: Option<PathBuf>,
    /// Input format (default: from the extension): csv, wav, npy, npz, mat,
    /// tdms.
    #[arg(long)]
    format: Option<String>,
    /// Sample rate of every channel, Hz (for files that give none, such as
    /// .npz; overrides the mapping and the file).
    #[arg(long)]
    rate: Option<f64>,
    /// Sensor kind of every channel the mapping does not name (all of them
    /// without --map): proximity, accelerometer, velocity or generic
    /// (default: generic, recorded but not analysed).
    #[arg(long, value_name = "KIND")]
    kind: Option<String>,
    /// Unit of those channels (e.g. m/s^2, g, um, V; default: the file's,
    /// else `unknown`).
    #[arg(long, value_name = "UNIT")]
    unit: Option<String>,
    /// Output MCAP log.
    #[arg(short, long)]
    out: PathBuf,
    /// Also write the import's summary as JSON
    /// (schemas/import.summary.schema.json) to OUT (`-` or no value:
    /// stdout, which then carries the JSON only).
    #[arg(long, value_name = "OUT", num_args = 0..=1, default_missing_value = "-")]
    json: Option<PathBuf>,
}

/// Runs `import`.
pub fn run(args: Args) -> CliResult {
    check_outputs(
        &[
            ("the input", Some(&args.input)),
            ("--map", args.map.as_deref()),
        ],
        &[("-o", Some(&args.out)), ("--json", args.json.as_deref())],
    )?;
    let mapping = args.map.as_deref().map(Mapping::from_file).transpose()?;
    let kind = args
        .kind
        .as_deref()
        .map(rotordaq::import::mapping::Kind::for_all)
        .transpose()?;
    if args.unit.as_deref().is_some_and(|u| u.trim().is_empty()) {
        return Err("--unit: empty; expected a unit such as m/s^2, g, um or V".into());
    }
    let opts = ImportOptions {
        format: args.format,
        sample_rate_hz: args.rate,
        kind,
        unit: args.unit,
        ..ImportOptions::default()
    };
    let s = import_to_mcap(&args.input, mapping.as_ref(), &args.out, &opts)?;
    for w in &s.warnings {
        eprintln!("warning: {w}");
    }
    if let Some(j) = &args.json {
        let summary = rotordaq::summary::ImportJson::new(&args.input, &args.out, &s);
        super::common::emit_json(j, &serde_json::to_string_pretty(&summary)?)?;
        if super::common::json_to_stdout(j) {
            return Ok(());
        }
    }
    println!(
        "rotordaq import: {} ({}, sha256 {})",
        args.input.display(),
        s.format.name(),
        s.sha256
    );
    for c in &s.channels {
        println!(
            "  {:<16} <- {:<16} {:<13} {:<8} {:>10} Hz {:>10} samples  {}",
            c.name,
            c.source,
            c.kind.name(),
            c.unit,
            c.sample_rate_hz,
            c.samples,
            c.format
        );
    }
    for (shaft, n) in &s.keyphasor_events {
        println!("  keyphasor {shaft}: {n} events");
    }
    println!(
        "  wrote {} ({:.2} MB)",
        args.out.display(),
        s.record.bytes as f64 / 1e6
    );
    Ok(())
}
