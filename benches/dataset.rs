//! Dataset throughput with 1 and 2 worker threads on a small sweep (32 runs
//! of the reference rig, 0.05 s run-in + 0.2 s output, loose and normal,
//! each to its own MCAP; `ROTORDAQ_BENCH_SAMPLES` sets the draws per state),
//! and the ratio. Prints medians of several repeats,
//! the CPU time per run and the cores the process actually got (CPU / wall):
//! on a loaded machine the ratio is bounded by those.
//!
//!     cargo bench --bench dataset            # 3 repeats each
//!     ROTORDAQ_BENCH_RUNS=5 cargo bench --bench dataset

use rotordaq::dataset::{DatasetOptions, Sweep, run_sweep};
use std::path::PathBuf;
use std::time::Instant;

/// User + system CPU time of this process, s.
fn cpu_seconds() -> f64 {
    // SAFETY: getrusage fills the struct we pass; no other memory is touched.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(u.ru_utime) + tv(u.ru_stime)
}

/// A CPU-bound loop (no memory traffic, no locks), s of wall time.
fn spin(threads: usize) -> f64 {
    let t = Instant::now();
    std::thread::scope(|sc| {
        for k in 0..threads {
            sc.spawn(move || {
                let mut x = 1.0 + k as f64 * 1e-9;
                for _ in 0..300_000_000u64 {
                    x = x * 1.000_000_001 + 1e-12;
                }
                std::hint::black_box(x)
            });
        }
    });
    t.elapsed().as_secs_f64()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let repeats: usize = std::env::var("ROTORDAQ_BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let root = std::env::temp_dir().join(format!("rotordaq-bench-dataset-{}", std::process::id()));
    std::fs::create_dir_all(&root).expect("temp dir");
    let samples: usize = std::env::var("ROTORDAQ_BENCH_SAMPLES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(16);
    let base = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs/paper_case1_loose.toml");
    let text = format!(
        r#"[sweep]
name = "bench"
base = "{}"
seed = 5
samples = {samples}
[set]
"run.solver.duration" = 0.2
"run.solver.run_in" = 0.05
[[axis]]
name = "state"
key = "run.fault.state"
values = ["loose", "normal"]
[[axis]]
name = "unbalance"
keys = ["rig.disks[0].unbalance", "rig.disks[1].unbalance"]
draw = "log_uniform"
from = 1e-3
to = 3e-3
"#,
        base.display()
    );
    let path = root.join("bench.toml");
    std::fs::write(&path, &text).expect("sweep file");
    let sweep = Sweep::load(&path).expect("sweep");
    // child mode (see below): one single-worker sweep, then exit
    if let Some(out) = std::env::var_os("ROTORDAQ_BENCH_CHILD") {
        let opts = DatasetOptions {
            jobs: 1,
            ..DatasetOptions::default()
        };
        run_sweep(&sweep, std::path::Path::new(&out), &opts).expect("sweep run");
        let _ = std::fs::remove_dir_all(&root);
        return;
    }
    let runs = sweep.run_count();
    let mut rate = Vec::new();
    for jobs in [1usize, 2] {
        let mut walls = Vec::new();
        let mut cpus = Vec::new();
        for k in 0..repeats {
            let dir = root.join(format!("j{jobs}-{k}"));
            let opts = DatasetOptions {
                jobs,
                ..DatasetOptions::default()
            };
            let (t, c) = (Instant::now(), cpu_seconds());
            let s = run_sweep(&sweep, &dir, &opts).expect("sweep run");
            walls.push(t.elapsed().as_secs_f64());
            cpus.push(cpu_seconds() - c);
            assert_eq!(s.ran, runs);
            let _ = std::fs::remove_dir_all(&dir);
        }
        let m = median(walls.clone());
        let util: Vec<f64> = cpus.iter().zip(&walls).map(|(c, w)| c / w).collect();
        println!(
            "{jobs} worker(s): {runs} runs, median {m:.3} s wall = {:.2} runs/s, repeats {:?}; \
             CPU {:.2} s/run, cores in use (CPU / wall) {:?}",
            runs as f64 / m,
            walls.iter().map(|w| format!("{w:.3}")).collect::<Vec<_>>(),
            median(cpus.clone()) / runs as f64,
            util.iter().map(|u| format!("{u:.2}")).collect::<Vec<_>>()
        );
        rate.push(runs as f64 / m);
    }
    println!("throughput 2 workers / 1 worker: {:.2}x", rate[1] / rate[0]);
    // On a shared machine the ratio is bounded by the cores the scheduler
    // gives the process: compare with the `cores in use` figures and with
    // the same ratio for a lock-free arithmetic loop, measured right after.
    let (one, two) = (spin(1), spin(2));
    println!(
        "control, a CPU-bound loop: 1 thread {one:.2} s, 2 threads (twice the work) {two:.2} s: \
         throughput ratio {:.2}x (the machine's ceiling now)",
        2.0 * one / two
    );
    // Second control: the same single-worker sweep in one process, then in
    // two processes at once (nothing shared but the machine). If two
    // processes scale no better than two workers, the ceiling is the
    // hardware (e.g. vCPUs that are hyperthreads of one core), not rotordaq.
    let exe = std::env::current_exe().expect("bench executable");
    let child = |k: usize| {
        std::process::Command::new(&exe)
            .arg("--bench")
            .env("ROTORDAQ_BENCH_CHILD", root.join(format!("child{k}")))
            .env("ROTORDAQ_BENCH_SAMPLES", samples.to_string())
            .spawn()
            .expect("child process")
    };
    let mut solo = Vec::new();
    let mut pair = Vec::new();
    for _ in 0..repeats {
        let t = Instant::now();
        assert!(child(0).wait().expect("child").success());
        solo.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let (mut a, mut b) = (child(1), child(2));
        assert!(a.wait().expect("child").success() && b.wait().expect("child").success());
        pair.push(t.elapsed().as_secs_f64());
        for k in 0..3 {
            let _ = std::fs::remove_dir_all(root.join(format!("child{k}")));
        }
    }
    let (s1, s2) = (median(solo), median(pair));
    println!(
        "control, two processes: one single-worker sweep {s1:.3} s, two at once {s2:.3} s: \
         throughput ratio {:.2}x (the ceiling for this workload without any sharing)",
        2.0 * s1 / s2
    );
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "load average (1, 5, 15 min): {}",
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
    let _ = std::fs::remove_dir_all(&root);
}
