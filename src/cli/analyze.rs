//! `rotordaq analyze FILE.mcap`: spectra, orders, orbits and a fault
//! diagnosis of a log (see docs/diagnosis.md).

use rotordaq::config::Kind;
use rotordaq::diagnosis::DiagnosisConfig;
use rotordaq::recording::Recording;
use rotordaq::report::html::{HtmlOptions, SpectrumMax, render_html_with};
use rotordaq::report::units::DisplayUnits;
use rotordaq::report::{AnalyzeOptions, analyze, parse_slow_roll, parse_speeds};
use std::path::PathBuf;

/// Arguments of `analyze`.
#[derive(clap::Args)]
pub struct Args {
    /// The MCAP log.
    file: PathBuf,
    /// Only these channels (comma-separated names).
    #[arg(long, value_delimiter = ',')]
    channels: Vec<String>,
    /// Shaft speeds when the log has no keyphasor events, SHAFT=SPEED (rpm,
    /// or `hz`) as a comma list or repeated: e.g. `--speed
    /// inner=4200rpm,outer=5400rpm` or `--speed inner=70hz --speed outer=90hz`.
    #[arg(long = "speed", value_name = "SHAFT=SPEED[,...]")]
    speeds: Vec<String>,
    /// Write the report as JSON (schemas/report.schema.json) to this file
    /// (`-` or no value: stdout, which then carries the JSON only).
    #[arg(long, value_name = "OUT", num_args = 0..=1, default_missing_value = "-")]
    json: Option<PathBuf>,
    /// Also write a self-contained HTML report (plots and diagnosis) to this file.
    #[arg(long)]
    html: Option<PathBuf>,
    /// With --html: an interactive page instead (zoom, pan, harmonic and
    /// sideband cursors; uPlot inlined, works offline).
    #[arg(long)]
    interactive: bool,
    /// Diagnosis thresholds (TOML, replaces the embedded configs/diagnosis.toml;
    /// `diagnosis.toml` with no such file here: the embedded one).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Healthy recording of the same machine: every channel's order lines
    /// are compared with the same channel there (growth adds evidence).
    #[arg(long)]
    baseline: Option<PathBuf>,
    /// Threads for the spectra and waveform statistics (0: every core).
    /// The report is the same for any number.
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Slow-roll compensation, LO-HI in rpm (e.g. 300-600): the mean 1X and
    /// 2X vectors of the blocks in that speed range (each shaft's own rpm)
    /// are subtracted from the filtered vectors (runout removed).
    #[arg(long = "slow-roll", value_name = "RPM-RANGE")]
    slow_roll: Option<String>,
    /// Display units of the HTML page: a preset, `metric` (the default: µm
    /// pk-pk, mm/s RMS, m/s² 0-pk), `imperial` (mil pk-pk, in/s 0-pk, g
    /// 0-pk) or `si` (the channels' own units, 0-pk, as in the JSON), and/or
    /// per-quantity units, e.g. `imperial,mm/s-rms` or `um-pp,g`.
    #[arg(long, value_name = "UNITS")]
    units: Option<String>,
    /// Upper end of the HTML page's spectra: `aa` (the default: the
    /// alias-free band, fs/2.56), a frequency (`500`, `500hz`) or orders of
    /// the fastest shaft (`12x`).
    #[arg(long, value_name = "FMAX")]
    fmax: Option<String>,
    /// Also write the diagnosis findings as foxglove.Log messages on
    /// `/diagnosis` to this MCAP file, on the log's timeline (open both
    /// files together in Foxglove; docs/recording.md).
    #[arg(long = "foxglove-log", value_name = "OUT.mcap")]
    foxglove_log: Option<PathBuf>,
}

/// Runs `analyze`.
pub fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    if args.interactive && args.html.is_none() {
        return Err("--interactive needs --html OUT.html (the page it writes)".into());
    }
    super::common::check_outputs(
        &[
            ("the input", Some(&args.file)),
            ("--baseline", args.baseline.as_deref()),
            ("--config", args.config.as_deref()),
        ],
        &[
            ("--json", args.json.as_deref()),
            ("--html", args.html.as_deref()),
            ("--foxglove-log", args.foxglove_log.as_deref()),
        ],
    )?;
    let config = match &args.config {
        Some(p) => {
            let r = super::common::resolve(p, Kind::Diagnosis)?;
            DiagnosisConfig::from_toml(&r.text()?, &r.path().display().to_string())?
        }
        None => DiagnosisConfig::default(),
    };
    let mut speeds = Vec::new();
    for s in &args.speeds {
        speeds.extend(parse_speeds(s)?);
    }
    let slow_roll = args.slow_roll.as_deref().map(parse_slow_roll).transpose()?;
    let html_opts = HtmlOptions {
        units: match &args.units {
            Some(u) => DisplayUnits::parse(u)?,
            None => DisplayUnits::default(),
        },
        spectrum_max: match &args.fmax {
            Some(f) => SpectrumMax::parse(f)?,
            None => SpectrumMax::default(),
        },
    };
    if args.html.is_none() && (args.units.is_some() || args.fmax.is_some()) {
        return Err("--units and --fmax set the HTML page: give --html OUT.html too".into());
    }
    let rec = Recording::open(&args.file)?;
    for w in &rec.warnings {
        eprintln!("warning: {}: {w}", args.file.display());
    }
    if rec.truncated {
        eprintln!(
            "warning: {}: truncated or unfinished file, analysing the data present",
            args.file.display()
        );
    }
    let mut opts = AnalyzeOptions {
        channels: args.channels.clone(),
        speeds,
        config,
        baseline: None,
        threads: args.threads,
        slow_roll,
    };
    if let Some(b) = &args.baseline {
        let brec = Recording::open(b)?;
        for w in &brec.warnings {
            eprintln!("warning: {}: {w}", b.display());
        }
        // The baseline at its own speeds (keyphasors, metadata or estimate;
        // --speed applies to the log analysed, not to the baseline).
        let bopts = AnalyzeOptions {
            speeds: Vec::new(),
            channels: Vec::new(),
            ..opts.clone()
        };
        let base = analyze(&brec, &bopts).map_err(|e| format!("baseline: {e}"))?;
        let shared = base
            .channels
            .iter()
            .filter(|c| rec.waveforms.iter().any(|w| w.name == c.name))
            .count();
        if shared == 0 {
            return Err(format!(
                "{}: no channel of the baseline has the name of a channel of {}",
                b.display(),
                args.file.display()
            )
            .into());
        }
        opts.baseline = Some(Box::new(base));
    }
    let report = analyze(&rec, &opts)?;
    if let Some(p) = &args.html {
        write_html(&report, &rec, p, &html_opts, args.interactive)?;
    }
    if let Some(p) = &args.foxglove_log {
        rotordaq::report::foxglove::write_diagnosis_log(&report, &rec, p)?;
    }
    let to_stdout = args.json.as_deref() == Some(std::path::Path::new("-"));
    if to_stdout {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    let verbose = super::common::ui().verbose;
    if verbose {
        print!("{}", report.render_text());
    } else {
        print!("{}", report.render_summary());
    }
    if let Some(p) = &args.json {
        super::common::write_json_file(p, &serde_json::to_string_pretty(&report)?)?;
    }
    let written: Vec<String> = [&args.html, &args.json, &args.foxglove_log]
        .into_iter()
        .flatten()
        .map(|p| p.display().to_string())
        .collect();
    if !written.is_empty() {
        println!("wrote {}", written.join(", "));
    }
    if !verbose {
        println!(
            "full detail (spectra, orders, orbits, vectors): --verbose, --html OUT.html or --json OUT.json"
        );
    }
    Ok(())
}

/// Renders the HTML report of `report` (the static page with `opts`, or
/// the interactive one) and writes it to `path`.
pub fn write_html(
    report: &rotordaq::report::Report,
    rec: &Recording,
    path: &std::path::Path,
    opts: &HtmlOptions,
    interactive: bool,
) -> Result<(), Box<dyn std::error::Error>> {
    let render = |rec: &Recording| {
        if interactive {
            rotordaq::report::interactive::render_interactive(report, rec, &opts.units)
        } else {
            render_html_with(report, rec, opts)
        }
    };
    let html = match render(rec) {
        Ok(h) => h,
        // A damaged chunk the summary scan did not check (the analysis has
        // already warned about it): plot from the log read chunk by chunk.
        Err(e) => match rec.rescan_after_failure() {
            Some(again) => render(&again?)?,
            None => return Err(e.into()),
        },
    };
    std::fs::write(path, html).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    Ok(())
}
