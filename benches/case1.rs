//! Speed of the paper's case 1 in full: 10 s of output (plus the 1 s
//! run-in), loose and normal, at dt = 1e-5 s with every contact event
//! located, by both methods: Newmark-beta (the default) and the
//! piecewise-exact modal method (`solver.method = "modal"`, more accurate:
//! see tests/modal_method.rs). Each run collects the ground truth of the
//! output nodes at 10 kS/s (`run_trace`). Prints the median of several runs.
//!
//!     cargo bench --bench case1            # 3 runs each
//!     ROTORDAQ_BENCH_RUNS=5 cargo bench --bench case1
//!     ROTORDAQ_BENCH_METHOD=modal cargo bench --bench case1   # one method

use rotordaq::config::{LoadedRun, Method};
use rotordaq::pipeline::{PipelineOptions, simulate_to_mcap};
use rotordaq::solver::transient::run_trace;
use std::time::Instant;

/// CPU time (user + system) of the calling thread, s: on a shared machine
/// the wall time includes the time other processes held the core.
fn thread_cpu() -> f64 {
    // SAFETY: getrusage fills the struct we pass; nothing else is touched.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut u) };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(u.ru_utime) + tv(u.ru_stime)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn bench(name: &str, method: Method, runs: usize) -> f64 {
    let mut loaded = LoadedRun::embedded(name).expect("embedded config");
    loaded.run.solver.method = method;
    let mut walls = Vec::new();
    let mut cpus = Vec::new();
    let mut steps = 0;
    let mut events = 0;
    let mut stats = rotordaq::solver::Stats::default();
    for _ in 0..runs {
        let (t, c) = (Instant::now(), thread_cpu());
        let (_, s, _) = run_trace(&loaded).expect("run");
        walls.push(t.elapsed().as_secs_f64());
        cpus.push(thread_cpu() - c);
        steps = s.steps;
        events = s.stats.regime_changes + s.impacts;
        stats = s.stats;
    }
    let m = median(walls.clone());
    let name = format!("{name} {method:?}");
    println!(
        "{name:<34} {steps} steps, {events} contact events: median {m:.3} s wall ({:.3e} steps/s), {:.3} s CPU, runs {:?}",
        steps as f64 / m,
        median(cpus),
        walls.iter().map(|w| format!("{w:.3}")).collect::<Vec<_>>()
    );
    println!(
        "{:<34} {} event sub-steps, {} factorizations, {} location fallbacks",
        "", stats.event_solves, stats.factorizations, stats.locate_fallbacks
    );
    m
}

/// The same run acquired (7 channels: 4 proximity probes, a pedestal
/// accelerometer, 2 keyphasors) and recorded to MCAP with ground truth.
fn bench_recorded(name: &str, method: Method, runs: usize) -> f64 {
    let mut loaded = LoadedRun::embedded(name).expect("embedded config");
    loaded.run.solver.method = method;
    let out = std::env::temp_dir().join(format!("rotordaq-bench-{}.mcap", std::process::id()));
    let mut walls = Vec::new();
    let mut cpus = Vec::new();
    let mut bytes = 0;
    for _ in 0..runs {
        let (t, c) = (Instant::now(), thread_cpu());
        let s = simulate_to_mcap(&loaded, &out, &PipelineOptions::default()).expect("recorded run");
        walls.push(t.elapsed().as_secs_f64());
        cpus.push(thread_cpu() - c);
        bytes = s.record.bytes;
    }
    let _ = std::fs::remove_file(&out);
    let m = median(walls.clone());
    println!(
        "{:<34} recorded to MCAP ({:.1} MB): median {m:.3} s wall, {:.3} s CPU, runs {:?}",
        format!("{name} {method:?}"),
        bytes as f64 / 1e6,
        median(cpus),
        walls.iter().map(|w| format!("{w:.3}")).collect::<Vec<_>>()
    );
    m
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
    println!("paper case 1, 10 s output + 1 s run-in, dt 1e-5 s, one core");
    // ROTORDAQ_BENCH_METHOD=newmark|modal runs one method only
    let only = std::env::var("ROTORDAQ_BENCH_METHOD").ok();
    for method in [Method::Newmark, Method::Modal] {
        if only
            .as_deref()
            .is_some_and(|m| !format!("{method:?}").eq_ignore_ascii_case(m))
        {
            continue;
        }
        let loose = bench("paper_case1_loose.toml", method, runs);
        let normal = bench("paper_case1_normal.toml", method, runs);
        println!(
            "{method:?}: loose / normal wall-time ratio: {:.2}",
            loose / normal
        );
        let recorded = bench_recorded("paper_case1_loose.toml", method, runs);
        println!(
            "{method:?}: recorded / simulation-only wall-time ratio (loose): {:.3}",
            recorded / loose
        );
    }
}
