//! Dataset throughput with 1 and 2 worker threads on a small sweep (32 runs
//! of the reference rig, 0.05 s run-in + 0.2 s output, loose and normal,
//! each to its own MCAP; `ROTORDAQ_BENCH_SAMPLES` sets the draws per state),
//! and the ratio, with controls measured in the same repeats (two
//! processes; an arithmetic loop; a loop over an L1-resident buffer). Prints medians of the per-repeat
//! ratios, the CPU time per run and the cores the process actually got
//! (CPU / wall): on a loaded machine the ratio is bounded by those.
//!
//!     cargo bench --bench dataset            # 5 repeats
//!     ROTORDAQ_BENCH_RUNS=9 cargo bench --bench dataset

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

/// A loop over a 32 KiB buffer (it stays in L1), s of wall time: memory
/// traffic that never leaves the core, to show what co-running costs
/// code that loads and stores at all, next to `spin`, which never does.
fn stream(threads: usize) -> f64 {
    let t = Instant::now();
    std::thread::scope(|sc| {
        for k in 0..threads {
            sc.spawn(move || {
                let mut a: Vec<f64> = (0..4096).map(|i| (i + k) as f64 * 1e-9).collect();
                let mut s = 0.0;
                for _ in 0..40_000 {
                    for i in (0..a.len()).step_by(4) {
                        s += a[i] * 1.000_000_1;
                        a[i + 1] += s * 1e-20;
                    }
                }
                std::hint::black_box((s, a))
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
        .unwrap_or(5);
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
    // The machine's speed drifts by tens of percent over a minute (a
    // shared host), so each repeat runs every configuration back to back
    // and the ratios are taken within a repeat, then their median: 1 and 2
    // worker threads; the same single-worker sweep in one process, then in
    // two processes at once (nothing shared but the machine: the ceiling
    // for this workload); and a lock-free arithmetic loop on 1 and 2
    // threads.
    let exe = std::env::current_exe().expect("bench executable");
    let child = |k: usize| {
        std::process::Command::new(&exe)
            .arg("--bench")
            .env("ROTORDAQ_BENCH_CHILD", root.join(format!("child{k}")))
            .env("ROTORDAQ_BENCH_SAMPLES", samples.to_string())
            .spawn()
            .expect("child process")
    };
    let sweep_with = |jobs: usize, k: usize| {
        let dir = root.join(format!("j{jobs}-{k}"));
        let opts = DatasetOptions {
            jobs,
            ..DatasetOptions::default()
        };
        let (t, c) = (Instant::now(), cpu_seconds());
        let s = run_sweep(&sweep, &dir, &opts).expect("sweep run");
        let out = (t.elapsed().as_secs_f64(), cpu_seconds() - c);
        assert_eq!(s.ran, runs);
        let _ = std::fs::remove_dir_all(&dir);
        out
    };
    let mut wall = [Vec::new(), Vec::new()];
    let mut cpu = [Vec::new(), Vec::new()];
    let (mut ratio, mut proc_ratio) = (Vec::new(), Vec::new());
    let (mut spin_ratio, mut stream_ratio) = (Vec::new(), Vec::new());
    let (mut solo, mut pair) = (Vec::new(), Vec::new());
    for k in 0..repeats {
        for (i, jobs) in [1usize, 2].into_iter().enumerate() {
            let (w, c) = sweep_with(jobs, k);
            wall[i].push(w);
            cpu[i].push(c);
        }
        ratio.push(wall[0][k] / wall[1][k]);
        let t = Instant::now();
        assert!(child(0).wait().expect("child").success());
        solo.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let (mut a, mut b) = (child(1), child(2));
        assert!(a.wait().expect("child").success() && b.wait().expect("child").success());
        pair.push(t.elapsed().as_secs_f64());
        proc_ratio.push(2.0 * solo[k] / pair[k]);
        for c in 0..3 {
            let _ = std::fs::remove_dir_all(root.join(format!("child{c}")));
        }
        let (one, two) = (spin(1), spin(2));
        spin_ratio.push(2.0 * one / two);
        let (one, two) = (stream(1), stream(2));
        stream_ratio.push(2.0 * one / two);
    }
    let fmt = |v: &[f64]| v.iter().map(|w| format!("{w:.3}")).collect::<Vec<_>>();
    for (i, jobs) in [1usize, 2].into_iter().enumerate() {
        let m = median(wall[i].clone());
        let util: Vec<f64> = cpu[i].iter().zip(&wall[i]).map(|(c, w)| c / w).collect();
        println!(
            "{jobs} worker(s): {runs} runs, median {m:.3} s wall = {:.2} runs/s, repeats {:?}; \
             CPU {:.3} s/run, cores in use (CPU / wall) {:?}",
            runs as f64 / m,
            fmt(&wall[i]),
            median(cpu[i].clone()) / runs as f64,
            util.iter().map(|u| format!("{u:.2}")).collect::<Vec<_>>()
        );
    }
    println!(
        "throughput 2 workers / 1 worker: median {:.2}x, per repeat {:?}",
        median(ratio.clone()),
        fmt(&ratio)
    );
    println!(
        "control, two processes: one single-worker sweep median {:.3} s, two at once {:.3} s: \
         throughput ratio median {:.2}x, per repeat {:?} (the ceiling for this workload \
         without any sharing)",
        median(solo),
        median(pair),
        median(proc_ratio.clone()),
        fmt(&proc_ratio)
    );
    println!(
        "control, an arithmetic loop (registers only) on 1 and 2 threads: ratio median {:.2}x, \
         per repeat {:?}",
        median(spin_ratio.clone()),
        fmt(&spin_ratio)
    );
    println!(
        "control, a loop over 32 KiB (L1) on 1 and 2 threads: ratio median {:.2}x, per repeat {:?}",
        median(stream_ratio.clone()),
        fmt(&stream_ratio)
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
