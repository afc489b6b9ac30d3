//! Peak memory of `info`, `analyze` and `export` (CSV and WAV) on
//! simulated logs with ground truth, against the log's length: the
//! default `simulate` (paper case 1, loose; truth at the solver's 100 kHz
//! decimated to the DAQ rate, about 2.2 MB of file per simulated second)
//! run for each duration, then each command timed with its peak resident
//! memory (`wait4`). The readers hold no JSON message of a large topic and
//! no waveform (see `docs/recording.md`), so the figures should not grow
//! with the duration.
//!
//!     cargo build --release && cargo bench --bench peak_memory
//!     ROTORDAQ_BENCH_DURATIONS=10,60 cargo bench --bench peak_memory
//!
//! The 300 s log takes about 4 minutes to simulate (one core) and 670 MB
//! of disk; the logs are kept in the target's tmp dir
//! (`target/tmp/peak_memory_*s.mcap`) between runs: delete them to
//! simulate again.

#[path = "support/child.rs"]
mod child;

use child::timed;
use std::path::Path;
use std::process::{Command, Stdio};

fn main() {
    let durations: Vec<u32> = std::env::var("ROTORDAQ_BENCH_DURATIONS")
        .unwrap_or_else(|_| "10,60,300".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let exe = child::release_binary();
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"));
    println!("| log | file | info | analyze | export csv | export wav |");
    println!("|---|---|---|---|---|---|");
    for d in durations {
        let log = dir.join(format!("peak_memory_{d}s.mcap"));
        if !log.exists() {
            let (w, m, ok) = timed(
                Command::new(&exe)
                    .args(["simulate", "--duration", &d.to_string(), "-o"])
                    .arg(&log)
                    .stdout(Stdio::null())
                    .stderr(Stdio::null()),
            );
            assert!(ok, "simulate --duration {d} failed");
            eprintln!("simulated {d} s in {w:.0} s ({m:.0} MB)");
        }
        let mb = std::fs::metadata(&log).map_or(0.0, |m| m.len() as f64 / 1e6);
        let csv = dir.join("peak_memory.csv");
        let wav = dir.join("peak_memory.wav");
        let json = dir.join("peak_memory.json");
        let mut cells = Vec::new();
        let runs: [Vec<&std::ffi::OsStr>; 4] = [
            vec!["info".as_ref(), log.as_os_str()],
            vec![
                "analyze".as_ref(),
                log.as_os_str(),
                "--json".as_ref(),
                json.as_os_str(),
            ],
            vec![
                "export".as_ref(),
                log.as_os_str(),
                "--format".as_ref(),
                "csv".as_ref(),
                "-o".as_ref(),
                csv.as_os_str(),
            ],
            vec![
                "export".as_ref(),
                log.as_os_str(),
                "--format".as_ref(),
                "wav".as_ref(),
                "-o".as_ref(),
                wav.as_os_str(),
            ],
        ];
        for args in runs {
            let (w, m, ok) = timed(
                Command::new(&exe)
                    .args(&args)
                    .stdout(Stdio::null())
                    .stderr(Stdio::null()),
            );
            assert!(ok, "rotordaq {args:?} failed");
            cells.push(format!("{m:.0} MB, {w:.1} s"));
        }
        let _ = (std::fs::remove_file(&csv), std::fs::remove_file(&wav));
        println!("| {d} s | {mb:.0} MB | {} |", cells.join(" | "));
    }
}
