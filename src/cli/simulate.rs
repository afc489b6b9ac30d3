//! `rotordaq simulate`: run a transient and write the ground truth.

use super::common::{CliResult, apply_speeds, check_outputs, emit_json, json_to_stdout, load};
use rotordaq::config::{LoadedRun, Method};
use rotordaq::fsutil::{OutputLock, io_error, remove_stale_partials, split_out};
use rotordaq::model::Model;
use rotordaq::pipeline::{PipelineOptions, simulate_to_mcap};
use rotordaq::progress::{ProgressMode, RunMeter};
use rotordaq::solver::transient::{RunSummary, Trace, run_reporting as transient_run};
use rotordaq::summary::SimulateSummary;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Arguments of `simulate`.
#[derive(clap::Args)]
pub struct Args {
    /// Run config (TOML), or an embedded one by name when no such file exists
    /// (`rotordaq configs list`); default: the embedded paper case 1, loose.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output duration, s (overrides solver.duration).
    #[arg(long)]
    duration: Option<f64>,
    /// Run-in time discarded before output, s (overrides solver.run_in).
    #[arg(long)]
    run_in: Option<f64>,
    /// Time step, s (overrides solver.dt).
    #[arg(long)]
    dt: Option<f64>,
    /// Integration method (overrides solver.method): `auto` (the default:
    /// `modal` when the speeds are constant, else `newmark`), `modal`
    /// (exact between contact events, several times faster; constant
    /// speeds) or `newmark` (Newmark-beta, any speed profile).
    #[arg(long, value_parser = parse_method)]
    method: Option<Method>,
    /// Output file: an MCAP recording (every DAQ channel, keyphasors, ground
    /// truth, rig/daq/run metadata), or, for a `.csv` name, the ground truth
    /// alone (time, node x/y, pedestal Zx/Zy/theta, edge lifts and states).
    #[arg(long, short, default_value = "run.mcap")]
    out: PathBuf,
    /// Seed of the sensor and ADC noise (overrides `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// Leave the `/truth/...` topics out of the MCAP file.
    #[arg(long)]
    no_truth: bool,
    /// Also write `<waveform topic>/preview`: each channel decimated by 8
    /// (1280 S/s from 10.24 kS/s) as one number per message, which
    /// Foxglove's Plot panel draws (message path `.../preview.value`).
    #[arg(long)]
    foxglove: bool,
    /// Shaft speeds, SHAFT=SPEED (rpm, or `hz`), as a comma list or
    /// repeated, as in `modes` and `analyze` (overrides `speeds`).
    #[arg(long = "speed", value_name = "SHAFT=SPEED[,...]")]
    speeds: Vec<String>,
    /// When stderr is not a terminal (batch logs), print a progress line
    /// (run-in or output time, %, elapsed, ETA) every SECS seconds; 0:
    /// none. On a terminal a bar is drawn instead; `--quiet`: neither.
    #[arg(long, value_name = "SECS", default_value_t = 10.0)]
    progress_every: f64,
    /// Also write the run's summary as JSON (schemas/simulate.summary.schema.json)
    /// to OUT (`-` or no value: stdout, which then carries the JSON only).
    #[arg(long, value_name = "OUT", num_args = 0..=1, default_missing_value = "-")]
    json: Option<PathBuf>,
    /// Same as `--progress-every 1` (kept for scripts).
    #[arg(long, hide = true)]
    progress: bool,
    /// Threads (0: every core): with 2, the acquisition and the recording
    /// run on a thread of their own beside the solver, and the modal
    /// method builds the bases of the contact states next to the first on
    /// a helper thread while it steps (for a `.csv` output, that helper
    /// only); with 3 or more, the acquisition and the recording (truth
    /// and writer) each have a thread. The file is the same for any
    /// number.
    #[arg(long, default_value_t = 0)]
    threads: usize,
}

impl Args {
    fn progress_mode(&self) -> Result<ProgressMode, String> {
        let every = if self.progress {
            1.0
        } else {
            self.progress_every
        };
        if !(every >= 0.0 && every.is_finite()) {
            return Err(format!(
                "--progress-every {}: expected seconds >= 0 (0: no progress lines)",
                self.progress_every
            ));
        }
        Ok(ProgressMode::auto(every, super::common::ui().quiet))
    }
}

fn parse_method(s: &str) -> Result<Method, String> {
    match s {
        "auto" => Ok(Method::Auto),
        "newmark" => Ok(Method::Newmark),
        "modal" => Ok(Method::Modal),
        _ => Err(format!(
            "expected `auto`, `newmark` or `modal`, found `{s}`"
        )),
    }
}

/// Runs `simulate`.
pub fn run(args: Args) -> CliResult {
    let mut loaded = load(&args.config)?;
    if let Some(d) = args.duration {
        loaded.run.solver.duration = d;
        loaded.mark_override("solver.duration", "--duration");
    }
    if let Some(r) = args.run_in {
        loaded.run.solver.run_in = r;
        loaded.mark_override("solver.run_in", "--run-in");
    }
    if let Some(dt) = args.dt {
        loaded.run.solver.dt = dt;
        loaded.mark_override("solver.dt", "--dt");
    }
    if let Some(seed) = args.seed {
        loaded.run.seed = seed;
        loaded.mark_override("seed", "--seed");
    }
    if let Some(m) = args.method {
        loaded.run.solver.method = m;
        loaded.mark_override("solver.method", "--method");
    }
    apply_speeds(&mut loaded, &args.speeds)?;
    loaded.revalidate()?;
    let progress = args.progress_mode()?;
    check_outputs(
        &[
            ("--config", Some(&loaded.run_source.path)),
            ("its rig config", Some(&loaded.rig_source.path)),
        ],
        &[("--out", Some(&args.out)), ("--json", args.json.as_deref())],
    )?;
    let is_csv = args
        .out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    // One writer per output: a second process is refused. The MCAP is
    // written in place (a killed run leaves a readable file holding what
    // was recorded); the CSV under a name of this process, renamed over
    // OUT at the end.
    let _lock = OutputLock::take(&args.out)?;
    if !is_csv {
        return run_mcap(&loaded, &args, progress);
    }
    let tmp = Partial::new(&args.out)?;
    let werr = |e: std::io::Error| {
        io_error(
            &args.out,
            &format!("cannot write (temporary {})", tmp.path.display()),
            &e,
        )
    };
    let file = std::fs::File::create(&tmp.path).map_err(werr)?;
    let mut w = std::io::BufWriter::new(file);
    let nodes = loaded.run.output.nodes.clone();
    let mut header_done = false;
    let mut row = String::new();
    let mut peaks: Vec<(f64, f64)> = Vec::new();
    let sv = &loaded.run.solver;
    let mut meter = RunMeter::new(progress, sv.run_in, sv.duration, sv.dt);
    let threads = match args.threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    };
    let (model, summary) = transient_run(
        &loaded,
        threads,
        |t, it| {
            let model = it.model();
            if !header_done {
                let names = Trace::channel_names(model, &nodes);
                writeln!(w, "time,{}", names.join(",")).map_err(werr)?;
                peaks = vec![(f64::INFINITY, f64::NEG_INFINITY); 2 * nodes.len()];
                header_done = true;
            }
            row.clear();
            row.push_str(&format!("{t:.7}"));
            for (k, &n) in nodes.iter().enumerate() {
                let d = model.node_dof(n).unwrap_or(0);
                for j in 0..2 {
                    let x = it.u[d + j];
                    let p = &mut peaks[2 * k + j];
                    p.0 = p.0.min(x);
                    p.1 = p.1.max(x);
                    row.push_str(&format!(",{x:.9e}"));
                }
            }
            for p in &model.pedestals {
                let d = p.geometry.dof;
                for x in &it.u[d..d + 3] {
                    row.push_str(&format!(",{x:.9e}"));
                }
            }
            let lifts = it.lifts();
            for (e, r) in it.regimes().iter().enumerate() {
                row.push_str(&format!(",{:.9e},{}", lifts[e], r.code()));
            }
            writeln!(w, "{row}").map_err(werr)
        },
        |done, _, run_in| meter.update(done, run_in),
    )?;
    drop(meter);
    w.flush().map_err(werr)?;
    drop(w);
    tmp.commit(&args.out)?;

    if let Some(j) = &args.json {
        let summary = SimulateSummary::new(&loaded, &model, &summary, &args.out, None);
        emit_json(j, &serde_json::to_string_pretty(&summary)?)?;
        if json_to_stdout(j) {
            return Ok(());
        }
    }
    print_header(&loaded, &model);
    print_summary(&model, &summary);
    for (k, n) in nodes.iter().enumerate() {
        let (x, y) = (peaks[2 * k], peaks[2 * k + 1]);
        println!(
            "  node {n:<3}      x {:+.3e} .. {:+.3e} m, y {:+.3e} .. {:+.3e} m",
            x.0, x.1, y.0, y.1
        );
    }
    println!("  wrote         {}", args.out.display());
    Ok(())
}

fn print_header(loaded: &LoadedRun, model: &Model) {
    let s = &loaded.run.solver;
    println!("rotordaq simulate: {}", loaded.run.case);
    println!("  config        {}", loaded.run_source.path.display());
    let speeds: Vec<String> = loaded
        .run
        .speeds
        .iter()
        .map(|(k, v)| format!("{k} {v} rpm"))
        .collect();
    println!("  speeds        {}", speeds.join(", "));
    println!(
        "  model         {} DOF, half-bandwidth {}",
        model.ndof,
        model.half_bandwidth()
    );
    println!(
        "  time          {} s run-in + {} s output, dt {:e} s, {}",
        s.run_in,
        s.duration,
        s.dt,
        {
            let how = match loaded.run.method() {
                Method::Modal => "piecewise-exact modal".to_string(),
                _ => format!("Newmark (gamma {}, beta {})", s.gamma, s.beta),
            };
            if s.method == Method::Auto {
                let why = if !loaded.run.speed_ramps.is_empty() {
                    "speed ramps"
                } else if loaded.run.active_rub().is_some() {
                    "a rub"
                } else {
                    "constant speeds"
                };
                format!("{how} (solver.method = \"auto\": {why})")
            } else {
                how
            }
        }
    );
}

fn print_summary(model: &Model, summary: &RunSummary) {
    println!(
        "  steps         {} in {:.2} s wall ({:.3e} steps/s)",
        summary.steps,
        summary.wall_time,
        summary.steps as f64 / summary.wall_time.max(1e-9)
    );
    println!(
        "  events        {} contact-state changes, {} impacts ({} after run-in), {} event solves",
        summary.stats.regime_changes,
        summary.impacts,
        summary.impacts_in_output,
        summary.stats.event_solves
    );
    for (e, edge) in model.edges.iter().enumerate() {
        let p = &model.pedestals[edge.pedestal];
        println!(
            "  edge {:?} of {}: max lift {:.3e} m, lifted off: {}",
            edge.side,
            p.name,
            summary.max_lift[e],
            if summary.lifted_off[e] { "yes" } else { "no" }
        );
    }
    if let Some(r) = &summary.rub {
        println!(
            "  rub           {} contacts, {:.4} of the time in contact, max penetration {:.3e} m",
            r.contacts,
            r.contact_fraction(),
            r.max_penetration
        );
    }
}

/// The hidden temporary `.NAME.PID.partial` next to the output, removed
/// unless renamed over it.
struct Partial {
    path: PathBuf,
    keep: bool,
}

impl Partial {
    fn new(out: &Path) -> Result<Self, String> {
        let (dir, name) = split_out(out)?;
        remove_stale_partials(&dir, &name);
        Ok(Self {
            path: dir.join(format!(".{name}.{}.partial", std::process::id())),
            keep: false,
        })
    }

    fn commit(mut self, out: &Path) -> Result<(), String> {
        std::fs::rename(&self.path, out)
            .map_err(|e| format!("{}: cannot rename into place: {e}", out.display()))?;
        self.keep = true;
        Ok(())
    }
}

impl Drop for Partial {
    fn drop(&mut self) {
        if !self.keep {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

fn run_mcap(loaded: &LoadedRun, args: &Args, progress: ProgressMode) -> CliResult {
    let opts = PipelineOptions {
        truth: !args.no_truth,
        foxglove: args.foxglove,
        progress,
        ..PipelineOptions::default()
    }
    .with_threads(args.threads);
    let model = Model::build(&loaded.rig, loaded.run.fault.as_ref())?;
    let text = !args.json.as_deref().is_some_and(json_to_stdout);
    if text {
        print_header(loaded, &model);
    }
    let out = simulate_to_mcap(loaded, &args.out, &opts)?;
    if let Some(j) = &args.json {
        let summary = SimulateSummary::new(loaded, &out.model, &out.run, &args.out, Some(&out));
        emit_json(j, &serde_json::to_string_pretty(&summary)?)?;
    }
    if !text {
        return Ok(());
    }
    print_summary(&out.model, &out.run);
    let r = &out.record;
    println!(
        "  recorded      {} waveform blocks ({} samples), {} truth blocks, {} JSON messages, {} chunks",
        r.waveform_blocks, r.samples, r.truth_blocks, r.json_messages, r.chunks
    );
    let clipped: u64 = out.clipped.iter().map(|c| c.1).sum();
    if clipped > 0 {
        let list: Vec<String> = out
            .clipped
            .iter()
            .filter(|c| c.1 > 0)
            .map(|c| format!("{} {}", c.0, c.1))
            .collect();
        println!("  clipped       {clipped} samples ({})", list.join(", "));
    }
    println!(
        "  wrote         {} ({:.2} MB)",
        args.out.display(),
        r.bytes as f64 / 1e6
    );
    Ok(())
}
