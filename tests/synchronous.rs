//! Keyphasor-synchronous test of period doubling and tripling
//! (`rotordaq::analysis::synchronous`): a genuine 1/2 X or 1/3 X component
//! locked to the shaft is found, a combination tone of a second shaft at
//! the same frequency is not, and the paper's case 1 gets the verdict its
//! data support.

use rotordaq::analysis::synchronous::{SyncOptions, order_track, subharmonic_test};
use rotordaq::recording::Recording;
use rotordaq::report::{AnalyzeOptions, analyze};
use std::f64::consts::PI;
use std::path::Path;
use std::process::Command;

const FS: f64 = 5120.0;
const T: f64 = 20.0;
/// Shaft 1 (X1), Hz; case 2's speed ratio puts 2X2 - 2X1 on 1/2 X1.
const X1: f64 = 70.0;
const X2: f64 = 1.25 * X1;

/// Deterministic noise: a sum of 40 incommensurate sines (rms `amp`).
fn noise(t: f64, amp: f64) -> f64 {
    (0..40)
        .map(|k| {
            let f = 13.7 + 61.3 * k as f64 * (1.0 + 0.013 * k as f64);
            (2.0 * PI * f * t + 0.7 * k as f64 * k as f64).sin()
        })
        .sum::<f64>()
        * amp
        / (20.0f64).sqrt()
}

fn keyphasors(hz: f64) -> Vec<f64> {
    (0..((T * hz) as usize)).map(|k| k as f64 / hz).collect()
}

/// 1X1 + 1X2 + noise + `extra(t)`, sampled at FS for T seconds.
fn signal(extra: impl Fn(f64) -> f64) -> Vec<f64> {
    (0..(FS * T) as usize)
        .map(|i| {
            let t = i as f64 / FS;
            (2.0 * PI * X1 * t + 0.3).cos()
                + 0.8 * (2.0 * PI * X2 * t + 1.1).cos()
                + 0.3 * (2.0 * PI * 2.0 * X1 * t).cos()
                + noise(t, 0.05)
                + extra(t)
        })
        .collect()
}

fn test(x: &[f64], p: usize) -> rotordaq::analysis::synchronous::SubharmonicStat {
    let o = SyncOptions::default();
    let revs = order_track(x, FS, 0.0, &keyphasors(X1), o.samples_per_rev).unwrap();
    subharmonic_test(&revs, p, &o).unwrap()
}

#[test]
fn genuine_half_order_is_locked() {
    // 0.05 at exactly 1/2 X1, locked to shaft 1's keyphasor.
    let x = signal(|t| 0.05 * (2.0 * PI * 0.5 * X1 * t + 0.4).cos());
    let s = test(&x, 2);
    assert_eq!(s.averages, 116);
    assert!(s.locked && s.ratio > 10.0, "{s:?}");
    assert!((s.amplitude - 0.05).abs() < 0.002, "{}", s.amplitude);
    assert!((s.amplitude_1x - 1.0).abs() < 0.01, "{}", s.amplitude_1x);
    // No 1/3 order in it.
    let s3 = test(&x, 3);
    assert!(!s3.locked && s3.ratio < 4.0, "{s3:?}");
}

#[test]
fn genuine_third_order_is_locked() {
    let x = signal(|t| 0.05 * (2.0 * PI * X1 / 3.0 * t - 0.9).cos());
    let s = test(&x, 3);
    assert!(s.locked && s.ratio > 10.0, "{s:?}");
    assert!((s.amplitude - 0.05).abs() < 0.002, "{}", s.amplitude);
    assert!(!test(&x, 2).locked);
}

/// The combination tone 2X2 - 2X1 of a second shaft running 0.1 Hz off the
/// exact case-2 ratio: 35.2 Hz, inside the label tolerance of 1/2 X1 =
/// 35 Hz, but not locked to shaft 1, so it averages out. At the exact ratio
/// (second test) the tone is periodic over two revolutions of shaft 1 and
/// the test cannot tell it from period doubling: it says locked, which is
/// why the report calls that case `ambiguous`.
#[test]
fn combination_tone_of_a_drifting_second_shaft_averages_out() {
    let x2 = X2 + 0.1;
    let x = signal(|t| 0.05 * (2.0 * PI * (2.0 * x2 - 2.0 * X1) * t + 0.2).cos());
    let s = test(&x, 2);
    assert!(!s.locked && s.ratio < 4.0, "{s:?}");
    // The line is there in each block, just not locked.
    assert!(s.block_rms > 0.03, "{s:?}");
    assert!(s.amplitude < 0.005, "{s:?}");

    let exact = signal(|t| 0.05 * (2.0 * PI * (2.0 * X2 - 2.0 * X1) * t + 0.2).cos());
    let s = test(&exact, 2);
    assert!(s.locked, "{s:?}");
}

/// Paper case 1 (4200 / 5400 rpm, loose), 2 s simulated: the 30 Hz line
/// is 1/3 X2 = 3X1 - 2X2.
#[test]
fn paper_case1_verdict() {
    let dir = std::env::temp_dir().join(format!("rotordaq_sync_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("case1.mcap");
    let cfg = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper_case1_loose.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_rotordaq"))
        .arg("simulate")
        .arg("--config")
        .arg(&cfg)
        .args(["--duration", "2", "--run-in", "0.5", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rec = Recording::open(&out).unwrap();
    let r = analyze(&rec, &AnalyzeOptions::default()).unwrap();
    // What the data support (2 s, 14 whole blocks of 12 revolutions of the outer
    // shaft): the 30 Hz line is not locked to the outer shaft's keyphasor
    // above the asynchronous residual at any probe: no period-3 motion is
    // shown, the line is read as the combination tone.
    let third: Vec<_> = r
        .subharmonic_tests
        .iter()
        .filter(|t| t.order == "1/3X2")
        .collect();
    assert_eq!(third.len(), 5, "one per channel");
    for t in &third {
        println!("{}", t.text);
        assert!(
            t.coincident.contains(&"3X1-2X2".to_string()),
            "{:?}",
            t.coincident
        );
        assert_eq!(t.verdict, "no_period_3", "{}", t.text);
        assert!(t.statistic < 4.0 && t.averages == 14, "{}", t.text);
        assert!(t.text.contains("line at 1/3X2 coincides with 3X1-2X2"));
    }
    assert!(r.waterfall.is_none(), "constant speed: no waterfall");
}
