//! `rotordaq compare A.mcap B.mcap`: two logs side by side with agreement
//! scores per feature family (see docs/validation.md).

use rotordaq::compare::{CompareOptions, compare, html::render_html, parse_pair};
use rotordaq::config::Kind;
use rotordaq::diagnosis::DiagnosisConfig;
use rotordaq::recording::Recording;
use rotordaq::report::parse_speeds;
use std::path::{Path, PathBuf};

/// Arguments of `compare`.
#[derive(clap::Args)]
pub struct Args {
    /// Log A (typically the simulation).
    a: PathBuf,
    /// Log B (typically the experiment).
    b: PathBuf,
    /// Pair these channels (A_CHANNEL=B_CHANNEL; repeatable) before the
    /// automatic pairing by location, then by name, then by sensor kind and
    /// role (shaft, bearing housing, foundation). With no pair at all the
    /// command fails and lists the channels.
    #[arg(long = "pair")]
    pairs: Vec<String>,
    /// Shaft speeds of log A when it has no keyphasor events, in the
    /// `--speed` syntax of `analyze` (a comma list or repeated; e.g.
    /// inner=4200rpm,outer=5400rpm).
    #[arg(long = "speed-a", value_name = "SHAFT=SPEED[,...]")]
    speeds_a: Vec<String>,
    /// The same for log B.
    #[arg(long = "speed-b", value_name = "SHAFT=SPEED[,...]")]
    speeds_b: Vec<String>,
    /// Write the comparison as JSON (schemas/compare.schema.json) to this
    /// file (`-` or no value: stdout, which then carries the JSON only).
    #[arg(long, value_name = "OUT", num_args = 0..=1, default_missing_value = "-")]
    json: Option<PathBuf>,
    /// Also write a self-contained HTML page with the overlays.
    #[arg(long)]
    html: Option<PathBuf>,
    /// Analysis settings and thresholds (TOML, replaces the embedded
    /// configs/diagnosis.toml), used for both logs.
    #[arg(long)]
    config: Option<PathBuf>,
}

fn open(p: &Path) -> Result<Recording, Box<dyn std::error::Error>> {
    let rec = Recording::open(p)?;
    for w in &rec.warnings {
        eprintln!("warning: {}: {w}", p.display());
    }
    if rec.truncated {
        eprintln!(
            "warning: {}: truncated or unfinished file, comparing the data present",
            p.display()
        );
    }
    Ok(rec)
}

/// Runs `compare`.
pub fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    super::common::check_outputs(
        &[
            ("log A", Some(&args.a)),
            ("log B", Some(&args.b)),
            ("--config", args.config.as_deref()),
        ],
        &[
            ("--json", args.json.as_deref()),
            ("--html", args.html.as_deref()),
        ],
    )?;
    let config = match &args.config {
        Some(p) => {
            let r = super::common::resolve(p, Kind::Diagnosis)?;
            DiagnosisConfig::from_toml(&r.text()?, &r.path().display().to_string())?
        }
        None => DiagnosisConfig::default(),
    };
    let mut opts = CompareOptions {
        config,
        ..CompareOptions::default()
    };
    for p in &args.pairs {
        opts.pairs.push(parse_pair(p)?);
    }
    for s in &args.speeds_a {
        opts.speeds_a
            .extend(parse_speeds(s).map_err(|e| e.replace("--speed", "--speed-a"))?);
    }
    for s in &args.speeds_b {
        opts.speeds_b
            .extend(parse_speeds(s).map_err(|e| e.replace("--speed", "--speed-b"))?);
    }
    let ra = open(&args.a)?;
    let rb = open(&args.b)?;
    let run = |ra: &Recording, rb: &Recording| -> Result<_, String> {
        let (cmp, an) = compare(ra, rb, &opts)?;
        let html = match &args.html {
            Some(_) => Some(render_html(&cmp, &an, ra, rb, &opts.config)?),
            None => None,
        };
        Ok((cmp, html))
    };
    let (cmp, html) = match run(&ra, &rb) {
        Ok(x) => x,
        Err(e) => {
            // A damaged chunk the summary scan did not check: read the
            // logs that have such chunks again chunk by chunk, which skips
            // it with a warning, and compare again.
            let again = |r: &Recording, p: &Path| -> Result<Option<Recording>, String> {
                let Some(x) = r.rescan_after_failure() else {
                    return Ok(None);
                };
                let x = x.map_err(|e| e.to_string())?;
                for w in r.new_warnings(&x) {
                    eprintln!("warning: {}: {w}", p.display());
                }
                Ok(Some(x))
            };
            let (a2, b2) = (again(&ra, &args.a)?, again(&rb, &args.b)?);
            if a2.is_none() && b2.is_none() {
                return Err(e.into());
            }
            run(a2.as_ref().unwrap_or(&ra), b2.as_ref().unwrap_or(&rb))?
        }
    };
    if let (Some(p), Some(html)) = (&args.html, html) {
        std::fs::write(p, html).map_err(|e| format!("{}: cannot write: {e}", p.display()))?;
    }
    let json = serde_json::to_string_pretty(&cmp)?;
    if args.json.as_deref() == Some(Path::new("-")) {
        println!("{json}");
        return Ok(());
    }
    print!("{}", cmp.render_text());
    if let Some(p) = &args.json {
        super::common::write_json_file(p, &json)?;
    }
    Ok(())
}
