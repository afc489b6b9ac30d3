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
}

/// Runs `demo`.
pub fn run(args: Args) -> CliResult {
    if !(args.duration > 0.0 && args.duration.is_finite()) {
        return Err(format!("--duration {}: must be positive", args.duration).into());
    }
    std::fs::create_dir_all(&args.out_dir)
        .map_err(|e| format!("{}: cannot create: {e}", args.out_dir.display()))?;
    let mut written = Vec::new();
    for state in ["loose", "normal"] {
        let mut loaded = LoadedRun::embedded(&format!("paper_case1_{state}.toml"))?;
        loaded.run.solver.duration = args.duration;
        loaded.mark_override("solver.duration", "--duration");
        loaded.revalidate()?;
        let mcap = args.out_dir.join(format!("case1_{state}.mcap"));
        let html = args.out_dir.join(format!("case1_{state}.html"));
        eprintln!(
            "simulating {} ({} s run-in + {} s output)...",
            loaded.run.case, loaded.run.solver.run_in, loaded.run.solver.duration
        );
        simulate_to_mcap(&loaded, &mcap, &PipelineOptions::default())?;
        let rec = Recording::open(&mcap)?;
        for w in &rec.warnings {
            eprintln!("warning: {}: {w}", mcap.display());
        }
        let report = analyze(&rec, &AnalyzeOptions::default())?;
        println!("== case 1, {state} pedestal ==");
        print!("{}", report.render_text());
        println!();
        write_html(&report, &rec, &html, &Default::default(), false)?;
        written.push(mcap);
        written.push(html);
    }
    println!("wrote");
    for p in &written {
        println!("  {}", p.display());
    }
    Ok(())
}
