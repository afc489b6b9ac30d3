//! CSV import speed: a ~200 MB CSV (time column + 4 channels, 9-digit
//! exponent notation as `rotordaq export` writes it) generated here, then
//! imported to MCAP through the library; median of 3 runs, in MB/s of
//! input (target: at least 50 MB/s). Also prints the CPU time (the
//! checksum runs on a second thread), since this machine is shared and
//! noisy, and the peak resident memory, which stays bounded whatever the
//! input size.
//!
//! `cargo bench --bench import_csv` (ROTORDAQ_BENCH_MB sets the size).

use rotordaq::import::{ImportOptions, Mapping, import_to_mcap};
use std::io::Write;
use std::path::Path;
use std::time::Instant;

fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map(|kb| kb / 1024.0)
        .unwrap_or(f64::NAN)
}

/// CPU time of this process (all threads), s, from /proc/self/stat
/// (utime + stime, in clock ticks of 1/100 s).
fn cpu_s() -> f64 {
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            let rest = s.rsplit_once(')')?.1;
            let f: Vec<&str> = rest.split_whitespace().collect();
            Some((f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?) / 100.0)
        })
        .unwrap_or(f64::NAN)
}

fn main() {
    let mb: f64 = std::env::var("ROTORDAQ_BENCH_MB")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200.0);
    let dir = std::env::temp_dir().join(format!("rotordaq-bench-import-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("big.csv");
    let fs = 25_600.0;
    let rows = {
        let mut w =
            std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(&csv).unwrap());
        writeln!(w, "time (s),a (m/s^2),b (m/s^2),c (m),d (m)").unwrap();
        let mut k = 0u64;
        let mut bytes = 0usize;
        let mut line = String::new();
        while (bytes as f64) < mb * 1e6 {
            let t = k as f64 / fs;
            let p = 2.0 * std::f64::consts::PI * 29.5 * t;
            line.clear();
            use std::fmt::Write as _;
            writeln!(
                line,
                "{t:.9},{:.9e},{:.9e},{:.9e},{:.9e}",
                p.sin() * 3.2 + (7.0 * p).cos() * 0.1,
                (2.0 * p).cos() * 1.7,
                p.sin() * 4.1e-5,
                p.cos() * 3.9e-5
            )
            .unwrap();
            w.write_all(line.as_bytes()).unwrap();
            bytes += line.len();
            k += 1;
        }
        w.flush().unwrap();
        k
    };
    let size = std::fs::metadata(&csv).unwrap().len() as f64;
    let map_path = dir.join("map.toml");
    std::fs::write(
        &map_path,
        "[[channel]]\nsource = \"a\"\nkind = \"accelerometer\"\n[[channel]]\nsource = \"b\"\n\
         kind = \"accelerometer\"\n[[channel]]\nsource = \"c\"\nkind = \"proximity\"\nangle_deg = 0.0\n\
         node = 1\n[[channel]]\nsource = \"d\"\nkind = \"proximity\"\nangle_deg = 90.0\nnode = 1\n",
    )
    .unwrap();
    let map = Mapping::from_file(&map_path).unwrap();
    let out = dir.join("big.mcap");
    let mut times = Vec::new();
    let mut cpu = Vec::new();
    for _ in 0..3 {
        let (t, c) = (Instant::now(), cpu_s());
        let s = import_to_mcap(&csv, Some(&map), &out, &ImportOptions::default()).unwrap();
        times.push(t.elapsed().as_secs_f64());
        cpu.push(cpu_s() - c);
        assert_eq!(s.channels.len(), 4);
    }
    times.sort_by(f64::total_cmp);
    cpu.sort_by(f64::total_cmp);
    let med = times[1];
    println!(
        "import_csv: {:.1} MB CSV ({} rows), median {:.3} s of {:?} -> {:.1} MB/s (CPU time, both \
         threads: median {:.2} s); MCAP {:.1} MB; peak RSS {:.0} MB",
        size / 1e6,
        rows,
        med,
        times
            .iter()
            .map(|t| (t * 1000.0).round() / 1000.0)
            .collect::<Vec<_>>(),
        size / 1e6 / med,
        cpu[1],
        std::fs::metadata(&out).unwrap().len() as f64 / 1e6,
        peak_rss_mb()
    );
    let _ = std::fs::remove_dir_all(Path::new(&dir));
}
