//! Speed of the paper's case 1 in full: 10 s of output (plus the 1 s
//! run-in), loose and normal, at dt = 1e-5 s with every contact event
//! located, by both methods: Newmark-beta (the default) and the
//! piecewise-exact modal method (`solver.method = "modal"`, more accurate:
//! see tests/modal_method.rs): the simulation alone, collecting the ground
//! truth of the output nodes at 10 kS/s (`run_trace`), loose and normal,
//! and the loose run acquired and recorded to MCAP on 1, 2 and 3 threads.
//! Each round runs each of the five once, so the rounds' medians and the
//! per-round ratios (recorded / alone) see the same host: it is shared,
//! and its speed drifts by up to 1.5x within minutes.
//!
//!     cargo bench --bench case1            # 3 rounds
//!     ROTORDAQ_BENCH_RUNS=5 cargo bench --bench case1
//!     ROTORDAQ_BENCH_METHOD=modal cargo bench --bench case1   # one method
//!
//! The reference is the dense NumPy prototype of the same rig
//! (`benches/python/prototype.py`: Newmark-beta at the same dt on the model
//! exported here, `benches/support/model_json.rs`). It runs when Python
//! with numpy is found (`ROTORDAQ_PYTHON`, else `.venv/bin/python`, else
//! `python3`), interleaved with the rotordaq runs (once first, then after
//! every round), `ROTORDAQ_BENCH_PROTO_STEPS` steps each (default 1e5,
//! 1 s simulated); the bench prints its median steps/s and the ratio of
//! each rotordaq run's steps/s to it.
//!
//!     ROTORDAQ_PYTHON=/work/scratch/venv/bin/python cargo bench --bench case1

#[path = "support/model_json.rs"]
mod model_json;

use rotordaq::config::{LoadedRun, Method};
use rotordaq::pipeline::{PipelineOptions, simulate_to_mcap};
use rotordaq::solver::transient::run_trace;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// One measured rotordaq run: label, steps, median wall and CPU times, s.
struct Measured {
    label: String,
    steps: u64,
    wall: f64,
    cpu: f64,
}

/// CPU time (user + system) of the whole process, s: every thread of the
/// run (the recording thread of a recorded one, the modal-basis helper),
/// including those that have ended. On a shared machine the wall time
/// also holds the time other processes held the cores.
fn process_cpu() -> f64 {
    // SAFETY: getrusage fills the struct we pass; nothing else is touched.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(u.ru_utime) + tv(u.ru_stime)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn range(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        })
}

/// One kind of run, measured once per round.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    /// The simulation alone (`run_trace`: the truth of the output nodes).
    Alone(&'static str),
    /// Acquired (7 channels: 4 proximity probes, a pedestal accelerometer,
    /// 2 keyphasors) and recorded to MCAP with ground truth, on `threads`
    /// threads: 1, the recording on the solver's thread; 2, acquisition and
    /// recording on one of their own; 3, one each (`--threads N` of
    /// `rotordaq simulate`); CPU of the process.
    Recorded { threads: u32 },
}

/// The rounds' figures of one kind of run.
struct Series {
    kind: Kind,
    label: String,
    walls: Vec<f64>,
    cpus: Vec<f64>,
    steps: u64,
    note: String,
}

impl Series {
    fn new(kind: Kind, method: Method) -> Self {
        let label = match kind {
            Kind::Alone(name) => format!("{name} {method:?}"),
            Kind::Recorded { threads } => format!(
                "paper_case1_loose.toml {method:?} recorded, {threads} thread{}",
                if threads > 1 { "s" } else { "" }
            ),
        };
        Series {
            kind,
            label,
            walls: Vec::new(),
            cpus: Vec::new(),
            steps: 0,
            note: String::new(),
        }
    }

    /// One run.
    fn run(&mut self, method: Method) {
        let name = match self.kind {
            Kind::Alone(name) => name,
            Kind::Recorded { .. } => "paper_case1_loose.toml",
        };
        let mut loaded = LoadedRun::embedded(name).expect("embedded config");
        loaded.run.solver.method = method;
        match self.kind {
            Kind::Alone(_) => {
                let (t, c) = (Instant::now(), process_cpu());
                let (_, s, _) = run_trace(&loaded).expect("run");
                self.walls.push(t.elapsed().as_secs_f64());
                self.cpus.push(process_cpu() - c);
                self.steps = s.steps;
                let st = s.stats;
                self.note = format!(
                    "{} contact events, {} event sub-steps, {} factorizations, {} location fallbacks",
                    st.regime_changes + s.impacts,
                    st.event_solves,
                    st.factorizations,
                    st.locate_fallbacks
                );
            }
            Kind::Recorded { threads } => {
                let path = std::env::temp_dir()
                    .join(format!("rotordaq-bench-{}.mcap", std::process::id()));
                let opts = PipelineOptions::default().with_threads(threads as usize);
                let (t, c) = (Instant::now(), process_cpu());
                let s = simulate_to_mcap(&loaded, &path, &opts).expect("recorded run");
                self.walls.push(t.elapsed().as_secs_f64());
                self.cpus.push(process_cpu() - c);
                let _ = std::fs::remove_file(&path);
                self.steps = s.run.steps;
                self.note = format!("{:.1} MB", s.record.bytes as f64 / 1e6);
            }
        }
    }

    fn print(&self) {
        let m = median(self.walls.clone());
        let (lo, hi) = range(&self.walls);
        println!(
            "{:<44} {} steps: median {m:.3} s wall ({lo:.3}-{hi:.3}; {:.3e} steps/s), {:.3} s CPU; {}",
            self.label,
            self.steps,
            self.steps as f64 / m,
            median(self.cpus.clone()),
            self.note
        );
    }

    fn measured(&self) -> Measured {
        Measured {
            label: self.label.clone(),
            steps: self.steps,
            wall: median(self.walls.clone()),
            cpu: median(self.cpus.clone()),
        }
    }
}

/// Median and range of the per-round ratios `a / b` (runs of the same
/// round are seconds apart, so the host's drift cancels).
fn paired(a: &Series, b: &Series) -> String {
    let r: Vec<f64> = a.walls.iter().zip(&b.walls).map(|(x, y)| x / y).collect();
    let (lo, hi) = range(&r);
    format!(
        "{:.3} ({lo:.3}-{hi:.3}, {} rounds)",
        median(r.clone()),
        r.len()
    )
}

/// Python with numpy for the prototype: `ROTORDAQ_PYTHON`, else
/// `.venv/bin/python` (in the crate), else `python3`.
fn python_with_numpy() -> Result<PathBuf, String> {
    let py = if let Ok(p) = std::env::var("ROTORDAQ_PYTHON") {
        PathBuf::from(p)
    } else {
        let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
        if venv.exists() {
            venv
        } else {
            PathBuf::from("python3")
        }
    };
    match Command::new(&py).args(["-c", "import numpy"]).output() {
        Ok(o) if o.status.success() => Ok(py),
        Ok(_) => Err(format!("{} has no numpy", py.display())),
        Err(e) => Err(format!("{}: {e}", py.display())),
    }
}

/// The NumPy prototype on an exported model.
struct Prototype {
    python: PathBuf,
    dir: PathBuf,
    steps: u64,
    /// Wall and CPU time of the stepping loop of each run, s.
    runs: Vec<(f64, f64)>,
}

impl Prototype {
    /// Exports the loose case 1 and finds Python; `None` (with a notice
    /// printed) when either fails.
    fn new() -> Option<Prototype> {
        let python = match python_with_numpy() {
            Ok(p) => p,
            Err(e) => {
                println!(
                    "NumPy prototype: skipped ({e}; set ROTORDAQ_PYTHON to a Python with numpy)"
                );
                return None;
            }
        };
        let dir = std::env::temp_dir().join(format!("rotordaq-proto-{}", std::process::id()));
        let exported = std::fs::create_dir_all(&dir)
            .map_err(|e| e.to_string())
            .and_then(|_| {
                model_json::write_model_json("paper_case1_loose.toml", &dir.join("model.json"))
            });
        if let Err(e) = exported {
            println!("NumPy prototype: skipped (exporting the model: {e})");
            return None;
        }
        let steps = std::env::var("ROTORDAQ_BENCH_PROTO_STEPS")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(100_000);
        Some(Prototype {
            python,
            dir,
            steps,
            runs: Vec::new(),
        })
    }

    /// One run of the prototype; prints its figures.
    fn run(&mut self) {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/python/prototype.py");
        let out = Command::new(&self.python)
            .arg(&script)
            .arg(self.dir.join("model.json"))
            .args(["--steps", &self.steps.to_string()])
            .env("OPENBLAS_NUM_THREADS", "1")
            .env("OMP_NUM_THREADS", "1")
            .env("MKL_NUM_THREADS", "1")
            .output();
        let text = match out {
            Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout).into_owned(),
            Ok(o) => {
                println!(
                    "NumPy prototype failed: {}",
                    String::from_utf8_lossy(&o.stderr).trim()
                );
                return;
            }
            Err(e) => {
                println!("NumPy prototype failed: {e}");
                return;
            }
        };
        let result = text
            .lines()
            .find_map(|l| l.strip_prefix("RESULT "))
            .and_then(|j| serde_json::from_str::<serde_json::Value>(j).ok());
        let (Some(wall), Some(cpu)) = (
            result.as_ref().and_then(|r| r["wall"].as_f64()),
            result.as_ref().and_then(|r| r["cpu"].as_f64()),
        ) else {
            println!("NumPy prototype: no RESULT line in its output:\n{text}");
            return;
        };
        let impacts = result.as_ref().and_then(|r| r["impacts"].as_u64());
        println!(
            "{:<34} {} steps, {} impacts: {wall:.3} s wall ({:.3e} steps/s), {cpu:.3} s CPU ({:.3e} steps/s)",
            "NumPy prototype (loose, dense)",
            self.steps,
            impacts.unwrap_or(0),
            self.steps as f64 / wall,
            self.steps as f64 / cpu,
        );
        self.runs.push((wall, cpu));
    }

    /// The ratio of each rotordaq run's steps/s to the prototype's median.
    fn report(&self, measured: &[Measured]) {
        if self.runs.is_empty() {
            return;
        }
        let wall = median(self.runs.iter().map(|r| r.0).collect());
        let cpu = median(self.runs.iter().map(|r| r.1).collect());
        let (pw, pc) = (self.steps as f64 / wall, self.steps as f64 / cpu);
        println!(
            "NumPy prototype: median of {} runs {pw:.3e} steps/s wall, {pc:.3e} steps/s CPU ({} steps, {wall:.3} s wall, {cpu:.3} s CPU)",
            self.runs.len(),
            self.steps
        );
        println!("rotordaq / prototype, steps per second (wall; CPU):");
        for m in measured {
            let (w, c) = (m.steps as f64 / m.wall, m.steps as f64 / m.cpu);
            println!(
                "  {:<42} {w:.3e} steps/s: {:.1}x wall; {:.1}x CPU",
                m.label,
                w / pw,
                c / pc
            );
        }
    }
}

impl Drop for Prototype {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn main() {
    // `cargo bench` passes --bench; `cargo test --benches` would pass nothing
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let runs: usize = std::env::var("ROTORDAQ_BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    println!(
        "paper case 1, 10 s output + 1 s run-in, dt 1e-5 s, one core (the recorded runs: 1, 2 and 3 threads)"
    );
    // ROTORDAQ_BENCH_METHOD=newmark|modal runs one method only
    let only = std::env::var("ROTORDAQ_BENCH_METHOD").ok();
    let mut proto = Prototype::new();
    if let Some(p) = proto.as_mut() {
        p.run();
    }
    let mut measured = Vec::new();
    for method in [Method::Newmark, Method::Modal] {
        if only
            .as_deref()
            .is_some_and(|m| !format!("{method:?}").eq_ignore_ascii_case(m))
        {
            continue;
        }
        // every kind once per round, the rounds one after the other, the
        // prototype after each: a change of the host's speed hits all alike
        let mut series: Vec<Series> = [
            Kind::Alone("paper_case1_loose.toml"),
            Kind::Alone("paper_case1_normal.toml"),
            Kind::Recorded { threads: 1 },
            Kind::Recorded { threads: 2 },
            Kind::Recorded { threads: 3 },
        ]
        .into_iter()
        .map(|k| Series::new(k, method))
        .collect();
        for _ in 0..runs {
            for s in &mut series {
                s.run(method);
            }
            if let Some(p) = proto.as_mut() {
                p.run();
            }
        }
        for s in &series {
            s.print();
            measured.push(s.measured());
        }
        let [loose, normal, one, two, three] = &series[..] else {
            unreachable!("five series")
        };
        println!(
            "{method:?}: loose / normal wall time, per round: {}",
            paired(loose, normal)
        );
        println!(
            "{method:?}: recorded (1 thread) / simulation alone (loose), per round: {}",
            paired(one, loose)
        );
        println!(
            "{method:?}: recorded (2 threads) / simulation alone (loose), per round: {}",
            paired(two, loose)
        );
        println!(
            "{method:?}: recorded (3 threads) / simulation alone (loose), per round: {}",
            paired(three, loose)
        );
        println!(
            "{method:?}: recorded, 3 threads / 2 threads, per round: {}",
            paired(three, two)
        );
    }
    if let Some(p) = &proto {
        p.report(&measured);
    }
}
