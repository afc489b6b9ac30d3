//! Streaming analysis of a long log: a 1-hour, 8-channel, 25.6 kS/s, 16-bit
//! recording (generated here, about 1.3 GB) analysed by the `rotordaq
//! analyze` binary, timed, with its peak resident memory (from `wait4`),
//! and, in the same run, Python's `mcap` reader plus `scipy.signal.welch`
//! on the same file (`benches/python/welch_mcap.py`) for the ratio.
//!
//!     cargo build --release && cargo bench --bench analyze_stream
//!     ROTORDAQ_BENCH_SECONDS=600 ROTORDAQ_BENCH_RUNS=3 cargo bench --bench analyze_stream
//!
//! Each run analyses with `--threads 1` and `--threads 2` in turn
//! (`ROTORDAQ_BENCH_THREADS`, e.g. `1,2`), checks the reports are
//! byte-identical, and prints each setting's median and their ratio.
//!
//! The Python part runs when `ROTORDAQ_PYTHON` (or `.venv/bin/python`)
//! has mcap, mcap-protobuf-support, numpy and scipy.

#[path = "support/child.rs"]
mod child;

use child::{median, timed};
use rotordaq::record::{Recorder, RecorderOptions, SampleFormat, WaveformChannel, waveform_topic};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const FS: f64 = 25_600.0;
const CHANNELS: usize = 8;
const BLOCK: usize = 2560;
const PERIOD: usize = 1152;

/// Writes the log: 4 X-Y probe pairs at 66.67 Hz (1X) with 2X, 3X and
/// 1/3 X lines, plus noise, as s16 codes of 0.1 um.
fn generate(path: &Path, seconds: f64) -> u64 {
    let mut rec = Recorder::create(path, RecorderOptions::new().overall(false)).expect("create");
    let mut chans = Vec::new();
    let mut table = Vec::new();
    for c in 0..CHANNELS {
        let name = format!("prox{}{}", 10 + c / 2, if c % 2 == 0 { "x" } else { "y" });
        chans.push(
            rec.add_waveform_channel(&WaveformChannel {
                topic: waveform_topic("dev1", &name),
                name: name.clone(),
                unit: "m".into(),
                scale: 1e-7,
                offset: 0.0,
                format: SampleFormat::S16Le,
                sample_rate: FS,
            })
            .expect("channel"),
        );
        table.push(serde_json::json!({
            "name": name, "kind": "proximity", "node": 10 + c / 2,
            "angle_deg": if c % 2 == 0 { 45.0 } else { 135.0 }, "shaft": "inner",
        }));
    }
    rec.add_metadata(
        "daq",
        [(
            "channels".to_string(),
            serde_json::Value::Array(table).to_string(),
        )]
        .into(),
    )
    .expect("metadata");
    rec.add_metadata(
        "run",
        [
            ("simulated".to_string(), "false".to_string()),
            ("speeds_rpm".to_string(), r#"{"inner": 4000.0}"#.to_string()),
        ]
        .into(),
    )
    .expect("metadata");
    let total = (seconds * FS) as u64;
    // 1X = fs/384 = 66.67 Hz (4000 rpm): one period of 1/3 X is 1152
    // samples, so each channel's deterministic part is a table.
    let w = 2.0 * std::f64::consts::PI / 384.0;
    let tables: Vec<Vec<f64>> = (0..CHANNELS)
        .map(|c| {
            let ph = c as f64 * 0.7;
            (0..PERIOD)
                .map(|k| {
                    let k = k as f64;
                    500.0 * (w * k + ph).sin()
                        + 120.0 * (2.0 * w * k).sin()
                        + 40.0 * (3.0 * w * k + ph).sin()
                        + 30.0 * (w / 3.0 * k).sin()
                })
                .collect()
        })
        .collect();
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut codes = vec![0i32; BLOCK];
    let mut first = 0u64;
    while first < total {
        let n = BLOCK.min((total - first) as usize);
        for (c, &id) in chans.iter().enumerate() {
            let table = &tables[c];
            let mut k = (first % PERIOD as u64) as usize;
            for code in codes[..n].iter_mut() {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                // Sum of two uniform bytes: triangular noise of +-20 codes.
                let noise =
                    ((state >> 56) as i32 + ((state >> 48) & 0xff) as i32 - 255) as f64 / 12.75;
                *code = (table[k] + noise).round() as i32;
                k += 1;
                if k == PERIOD {
                    k = 0;
                }
            }
            rec.write_block(id, first as f64 / FS, 1.0 / FS, first, &codes[..n])
                .expect("block");
        }
        first += n as u64;
    }
    rec.finish().expect("finish").bytes
}

fn python() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("ROTORDAQ_PYTHON") {
        return Some(p.into());
    }
    let venv = Path::new(".venv/bin/python");
    venv.exists().then(|| venv.to_path_buf())
}

fn main() {
    let seconds: f64 = std::env::var("ROTORDAQ_BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3600.0);
    let runs: usize = std::env::var("ROTORDAQ_BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let file = dir.join("analyze_stream.mcap");
    let t = Instant::now();
    // The log is deterministic: one written for the same duration (its
    // stamp file says which) is reused; ROTORDAQ_BENCH_REGENERATE=1 writes
    // it again.
    let stamp = dir.join("analyze_stream.seconds");
    let cached = std::env::var_os("ROTORDAQ_BENCH_REGENERATE").is_none()
        && std::fs::read_to_string(&stamp).ok().as_deref() == Some(&seconds.to_string())
        && file.exists();
    let bytes = if cached {
        std::fs::metadata(&file).map(|m| m.len()).unwrap_or(0)
    } else {
        let _ = std::fs::remove_file(&stamp);
        let b = generate(&file, seconds);
        std::fs::write(&stamp, seconds.to_string()).expect("stamp");
        b
    };
    let sample_bytes = seconds * FS * CHANNELS as f64 * 2.0;
    println!(
        "log: {seconds} s, {CHANNELS} channels at {FS} S/s, 16-bit: {:.0} MB of samples, file {:.0} MB, {} in {:.1} s",
        sample_bytes / 1e6,
        bytes as f64 / 1e6,
        if cached { "reused" } else { "written" },
        t.elapsed().as_secs_f64()
    );
    let exe = child::release_binary();
    let json = dir.join("analyze_stream.json");
    // `--threads` settings, run interleaved (1, 2, 1, 2, ...) so that a
    // slow minute of the host hits both.
    let settings: Vec<usize> = std::env::var("ROTORDAQ_BENCH_THREADS")
        .unwrap_or_else(|_| "1,2".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let mut took: Vec<Vec<child::Took>> = settings.iter().map(|_| Vec::new()).collect();
    let mut reports: Vec<Vec<u8>> = Vec::new();
    for _ in 0..runs {
        for (k, &threads) in settings.iter().enumerate() {
            let t = child::run(
                Command::new(&exe)
                    .arg("analyze")
                    .arg(&file)
                    .arg("--threads")
                    .arg(threads.to_string())
                    .arg("--json")
                    .arg(&json)
                    .stdout(std::process::Stdio::null()),
            );
            assert!(t.ok, "rotordaq analyze --threads {threads} failed");
            took[k].push(t);
            reports.push(std::fs::read(&json).expect("report"));
        }
    }
    let same = reports.windows(2).all(|w| w[0] == w[1]);
    let mut medians = Vec::new();
    for (k, &threads) in settings.iter().enumerate() {
        let walls: Vec<f64> = took[k].iter().map(|t| t.wall).collect();
        let m = median(walls.clone());
        medians.push(m);
        println!(
            "rotordaq analyze --threads {threads}: median {m:.2} s ({:.0} MB/s of samples), CPU {:.2} s, peak RSS {:.0} MB, runs {:?}",
            sample_bytes / m / 1e6,
            median(took[k].iter().map(|t| t.cpu).collect()),
            took[k].iter().map(|t| t.rss_mb).fold(0.0, f64::max),
            walls.iter().map(|w| format!("{w:.2}")).collect::<Vec<_>>()
        );
    }
    if medians.len() > 1 {
        println!(
            "ratio --threads {} / --threads {}: {:.2}x; reports identical: {same}",
            settings[0],
            settings[settings.len() - 1],
            medians[0] / medians[medians.len() - 1]
        );
    }
    let rust = medians.iter().copied().fold(f64::INFINITY, f64::min);
    let Some(py) = python() else {
        println!("python: skipped (set ROTORDAQ_PYTHON or make .venv)");
        return;
    };
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/python/welch_mcap.py");
    let (w, m, ok) = timed(Command::new(&py).arg(&script).arg(&file));
    if !ok {
        println!(
            "python: {} failed (needs mcap, mcap-protobuf-support, numpy, scipy)",
            py.display()
        );
        return;
    }
    println!(
        "python mcap + scipy.signal.welch: {w:.2} s ({:.0} MB/s), peak RSS {m:.0} MB; ratio {:.1}x",
        sample_bytes / w / 1e6,
        w / rust
    );
}
