//! Dataset throughput with 1 and 2 worker threads on a small sweep (8 runs
//! of the reference rig, 0.05 s run-in + 0.2 s output, loose and normal,
//! each to its own MCAP), and the ratio. Prints medians of several repeats.
//!
//!     cargo bench --bench dataset            # 3 repeats each
//!     ROTORDAQ_BENCH_RUNS=5 cargo bench --bench dataset

use rotordaq::dataset::{DatasetOptions, Sweep, run_sweep};
use std::path::PathBuf;
use std::time::Instant;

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
    let base = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs/paper_case1_loose.toml");
    let text = format!(
        r#"[sweep]
name = "bench"
base = "{}"
seed = 5
samples = 4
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
    let runs = sweep.run_count();
    let mut rate = Vec::new();
    for jobs in [1usize, 2] {
        let mut walls = Vec::new();
        for k in 0..repeats {
            let dir = root.join(format!("j{jobs}-{k}"));
            let opts = DatasetOptions {
                jobs,
                ..DatasetOptions::default()
            };
            let t = Instant::now();
            let s = run_sweep(&sweep, &dir, &opts).expect("sweep run");
            walls.push(t.elapsed().as_secs_f64());
            assert_eq!(s.ran, runs);
            let _ = std::fs::remove_dir_all(&dir);
        }
        let m = median(walls.clone());
        println!(
            "{jobs} worker(s): {runs} runs, median {m:.3} s wall = {:.2} runs/s, repeats {:?}",
            runs as f64 / m,
            walls.iter().map(|w| format!("{w:.3}")).collect::<Vec<_>>()
        );
        rate.push(runs as f64 / m);
    }
    println!("throughput 2 workers / 1 worker: {:.2}x", rate[1] / rate[0]);
    let _ = std::fs::remove_dir_all(&root);
}
