//! Fidelity of the recorded log against the solver's ground truth (issue 12):
//! the pedestal accelerometer reads the impacts (its 1X1, 2X1, 3X1 lines are
//! (2 pi f)^2 times the pedestal displacement's, with both solver methods),
//! the AC-coupled probes start in the steady state of the running signal
//! (the chain runs through the run-in), and the `/truth/...` topics are
//! sampled finely enough that their weak lines are not aliased.

use rotordaq::config::{LoadedRun, Method};
use rotordaq::pipeline::{PipelineOptions, simulate_to_mcap};
use rotordaq::recording::Recording;
use rotordaq::solver::transient::run_trace;
use rotordaq::spectrum::line;
use std::f64::consts::PI;
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotordaq-fid-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Paper case 1, loose, as shipped (run-in 1 s, output interval 1e-4 s),
/// with `duration` and `method`.
fn loose(duration: f64, method: Method) -> LoadedRun {
    let mut l = LoadedRun::embedded("paper_case1_loose.toml").unwrap();
    l.run.solver.duration = duration;
    l.run.solver.method = method;
    l.revalidate().unwrap();
    l
}

/// Records `l` to a temporary file (removed when the `Log` drops).
fn record(l: &LoadedRun, name: &str) -> Log {
    let out = tmp(name);
    simulate_to_mcap(l, &out, &PipelineOptions::default()).unwrap();
    Log(Recording::open(&out).unwrap(), out)
}

struct Log(Recording, PathBuf);

impl Drop for Log {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.1);
    }
}

/// The first `seconds` of channel `ch` and its sample rate.
fn head(rec: &Recording, ch: &str, seconds: f64) -> (Vec<f64>, f64) {
    let w = rec.waveform(ch).unwrap();
    let fs = 1.0 / w.dt;
    let n = (seconds * fs).round() as usize;
    assert!(w.values.len() >= n, "{ch}: {} samples", w.values.len());
    (w.values[..n].to_vec(), fs)
}

/// The pedestal accelerometer's 1X1, 2X1 and 3X1 lines (70, 140, 210 Hz)
/// are (2 pi f)^2 times those of the pedestal's vertical displacement Zy in
/// a ground truth sampled every 1e-4 s, within 5 %, with either solver
/// method; its waveform shows the impact spikes (kurtosis and crest factor
/// far above a sine's, 1.5 and 1.41). The old accelerometer, which read only
/// the smooth acceleration between impacts, was 7.3, 1.6 and 1.7 times too
/// high on these lines.
#[test]
fn accelerometer_reads_the_impacts() {
    for method in [Method::Modal, Method::Newmark] {
        let l = loose(2.0, method);
        let log = record(&l, &format!("acc-{method:?}.mcap"));
        let rec = &log.0;
        // 1.9 s: whole periods of the 10 Hz fundamental in both records
        let (acc, fs) = head(rec, "acc_ped_y", 1.9);
        let (_, _, trace) = run_trace(&l).unwrap();
        let zy = &trace.channel("inner_roller_pedestal_Zy").unwrap()[..19_000];
        for (label, f) in [("1X1", 70.0), ("2X1", 140.0), ("3X1", 210.0)] {
            let a = line(&acc, fs, f);
            let z = (2.0 * PI * f).powi(2) * line(zy, 1e4, f);
            let r = a / z;
            eprintln!(
                "{method:?} {label} {f} Hz: acc_ped_y {a:.4e} m/s^2, (2 pi f)^2 Zy {z:.4e} m/s^2, \
                 ratio {r:.4}"
            );
            assert!((r - 1.0).abs() < 0.05, "{method:?} {label}: ratio {r}");
        }
        let n = acc.len() as f64;
        let mean = acc.iter().sum::<f64>() / n;
        let m2 = acc.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        let m4 = acc.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n;
        let peak = acc.iter().fold(0.0f64, |m, x| m.max((x - mean).abs()));
        let (kurtosis, crest) = (m4 / (m2 * m2), peak / m2.sqrt());
        eprintln!(
            "{method:?} acc_ped_y: rms {:.4e} m/s^2, peak {peak:.4e} m/s^2, crest factor \
             {crest:.2}, kurtosis {kurtosis:.2} (sine 1.41, 1.5)",
            m2.sqrt()
        );
        assert!(kurtosis > 10.0, "{method:?}: kurtosis {kurtosis}");
        assert!(crest > 5.0, "{method:?}: crest factor {crest}");
    }
}

/// Every AC-coupled probe of the default run starts in the steady state of
/// its signal: the mean of the first second is that of the last two within
/// 1 % of the peak-to-peak. The old chain settled the 0.1 Hz high-pass on the
/// first sample, leaving an offset that decayed with tau = 1.59 s (44 % of
/// the peak-to-peak on prox13y).
#[test]
fn ac_coupled_probes_start_settled() {
    let l = loose(3.0, Method::Newmark);
    let log = record(&l, "settled.mcap");
    let rec = &log.0;
    for ch in ["prox13x", "prox13y", "prox14x", "prox14y"] {
        let (x, fs) = head(rec, ch, 3.0);
        let n1 = fs.round() as usize;
        let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
        let (first, last) = (mean(&x[..n1]), mean(&x[n1..]));
        let lo = x.iter().fold(f64::INFINITY, |m, &v| m.min(v));
        let hi = x.iter().fold(f64::NEG_INFINITY, |m, &v| m.max(v));
        let rel = (first - last).abs() / (hi - lo);
        eprintln!(
            "{ch}: mean first 1 s {first:+.4e} m, last 2 s {last:+.4e} m, peak-to-peak \
             {:.4e} m, |difference| {:.3} % of it",
            hi - lo,
            100.0 * rel
        );
        assert!(
            rel <= 0.01,
            "{ch}: offset {:.3} % of peak-to-peak",
            100.0 * rel
        );
    }
}

/// `/truth/nodes` carries the weak lines of node 13 unaliased: its 1X2
/// (90 Hz) and X2-X1 (20 Hz) lines agree within 2 % with a ground truth of
/// the same run sampled every 1e-4 s (the CSV output's), and its 2X2 line
/// (180 Hz, 1e-8 m), which even that truth folds by 8 to 17 %, within 2 %
/// with the truth sampled at every solver step. The old truth, sampled
/// every 1 ms without a filter, had 1X2 and X2-X1 17 % low. The topics'
/// MCAP channel metadata give their rate and bandwidth.
#[test]
fn truth_topics_carry_the_weak_lines() {
    let l = loose(2.0, Method::Modal);
    let log = record(&l, "truth.mcap");
    let rec = &log.0;
    let (_, _, csv) = run_trace(&l).unwrap();
    let mut fine = l.clone();
    fine.run.output.interval = fine.run.solver.dt;
    fine.revalidate().unwrap();
    let (_, _, fine) = run_trace(&fine).unwrap();
    let nodes = rec.truth_series("/truth/nodes").unwrap().unwrap();
    let fs = 1.0 / (nodes.time[1] - nodes.time[0]);
    assert!(
        (fs - 1.0 / nodes.dt).abs() < 1e-6 * fs,
        "{fs} vs dt {}",
        nodes.dt
    );
    let n = (1.9 * fs).round() as usize;
    for (k, axis) in ["x", "y"].iter().enumerate() {
        let signal = nodes.signal(&format!("13.{axis}")).unwrap();
        assert_eq!(
            (signal.node, signal.quantity.as_str(), signal.unit.as_str()),
            (13, *axis, "m")
        );
        let mcap = &signal.values[..n];
        let name = ["node13_x", "node13_y"][k];
        let csv = &csv.channel(name).unwrap()[..19_000];
        let fine = &fine.channel(name).unwrap()[..190_000];
        for (label, f) in [("1X2", 90.0), ("X2-X1", 20.0), ("2X2", 180.0)] {
            let (a, b, c) = (line(mcap, fs, f), line(csv, 1e4, f), line(fine, 1e5, f));
            eprintln!(
                "node 13 {axis} {label}: /truth/nodes ({fs} S/s) {a:.4e} m, 1e-4 s truth \
                 {b:.4e} m (ratio {:.4}), 1e-5 s truth {c:.4e} m (ratio {:.4})",
                a / b,
                a / c
            );
            let want = if label == "2X2" { c } else { b };
            assert!(
                (a / want - 1.0).abs() < 0.02,
                "node 13 {axis} {label}: {a} vs {want}"
            );
        }
    }
    let bytes = std::fs::read(&log.1).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    for topic in ["/truth/nodes", "/truth/pedestal"] {
        let ch = summary
            .channels
            .values()
            .find(|c| c.topic == topic)
            .unwrap();
        eprintln!("{topic}: {:?}", ch.metadata);
        assert_eq!(ch.metadata["sample_rate_hz"], "10000", "{topic}");
        assert!(ch.metadata["filter"].contains("FIR"), "{topic}");
    }
}
