//! `rotordaq demo`: the paper's case 1 end to end. Simulates the loosened
//! and the normal pedestal from the embedded configs, records both to MCAP,
//! analyses them as `analyze` does, prints both diagnoses and writes an HTML
//! report of each.

use super::analyze::write_html;
use super::common::CliResult;
use rotordaq::config::LoadedRun;
use rotordaq::pipeline::{PipelineOptions, simulate_to_mcap};
use rotordaq::recording::Recording;
use rotordaq::report::{AnalyzeOptions, analyze};
use std::path::PathBuf;

/// Arguments of `demo`.
#[derive(clap::Args)]
pub struct Args {
    /// Output duration of each run, s (after the configured 1 s run-in).
    #[arg(long, default_value_t = 2.0)]
    duration: f64,
    /// Directory for case1_loose/normal .mcap and .html (created if missing).
    #[arg(long, default_value = "demo_out")]
    out_dir: PathBuf,
    /// Also write the demo's summary as JSON (schemas/demo.summary.schema.json)
    /// to OUT (`-` or no value: stdout, which then carries the JSON only).
    #[arg(long, value_name = "OUT", num_args = 0..=1, default_missing_value = "-")]
    json: Option<PathBuf>,
}

/// Runs `demo`.
pub fn run(args: Args) -> CliResult {
    if !(args.duration > 0.0 && args.duration.is_finite()) {
        return Err(format!("--duration {}: must be positive", args.duration).into());
    }
    std::fs::create_dir_all(&args.out_dir)
        .map_err(|e| format!("{}: cannot create: {e}", args.out_dir.display()))?;
    let mut runs = Vec::new();
    let text = !args
        .json
        .as_deref()
        .is_some_and(super::common::json_to_stdout);
    for state in ["loose", "normal"] {
        let mut loaded = LoadedRun::embedded(&format!("paper_case1_{state}.toml"))?;
        loaded.run.solver.duration = args.duration;
        loaded.mark_override("solver.duration", "--duration");
        loaded.revalidate()?;
        let mcap = args.out_dir.join(format!("case1_{state}.mcap"));
        let html = args.out_dir.join(format!("case1_{state}.html"));
        let ui = super::common::ui();
        if !ui.quiet {
            eprintln!(
                "simulating {} ({} s run-in + {} s output)...",
                loaded.run.case, loaded.run.solver.run_in, loaded.run.solver.duration
            );
        }
        let opts = PipelineOptions {
            progress: rotordaq::progress::ProgressMode::auto(10.0, super::common::ui().quiet),
            ..PipelineOptions::default()
        };
        simulate_to_mcap(&loaded, &mcap, &opts)?;
        let rec = Recording::open(&mcap)?;
        for w in &rec.warnings {
            eprintln!("warning: {}: {w}", mcap.display());
        }
        let report = analyze(&rec, &AnalyzeOptions::default())?;
        write_html(&report, &rec, &html, &Default::default(), false)?;
        runs.push(rotordaq::summary::DemoRun::new(
            state, &mcap, &html, &report,
        ));
        if !text {
            continue;
        }
        println!("== case 1, {state} pedestal ==");
        if ui.verbose {
            print!("{}", report.render_text());
        } else {
            print!("{}", report.render_summary());
        }
        println!("wrote {} {}", mcap.display(), html.display());
        if ui.verbose {
            println!();
        }
    }
    if let Some(j) = &args.json {
        let summary = rotordaq::summary::DemoJson {
            summary_version: rotordaq::summary::SUMMARY_VERSION,
            command: "demo".into(),
            rotordaq: rotordaq::version_long(),
            runs,
        };
        super::common::emit_json(j, &serde_json::to_string_pretty(&summary)?)?;
    }
    if text && !super::common::ui().verbose {
        println!(
            "full detail: --verbose, the HTML pages, or `rotordaq analyze FILE.mcap --verbose`"
        );
    }
    Ok(())
}
