//! A run-up recorded by somebody else's logger (CSV, imported with a
//! mapping): a once-per-turn keyphasor or a 2-pulse tachometer and one
//! displacement probe on a single-degree-of-freedom rotor driven by its
//! unbalance. The analyzer's Bode plot must find the analytic critical
//! speed and, with the keyphasor, the analytic phase lag.
//!
//! The response is quasi-steady (0.25 Hz/s through a 25 Hz, zeta 0.05
//! resonance: 10 s, 250 cycles, to cross its 2.5 Hz half-power band), so
//! `x = e r^2 / sqrt((1 - r^2)^2 + (2 zeta r)^2) cos(theta - phi)` with
//! `phi = atan2(2 zeta r, 1 - r^2)`, `r = Omega / omega_n`. The peak of
//! the displacement is at `r = 1 / sqrt(1 - 2 zeta^2)`; the lag is `phi`
//! (keyphasor at theta = 0, the next positive peak at theta = phi).

use rotordaq::import::{ImportOptions, Mapping, import_to_mcap};
use rotordaq::recording::Recording;
use rotordaq::report::vectors::is_transient;
use rotordaq::report::{AnalyzeOptions, analyze};
use std::f64::consts::TAU;
use std::path::{Path, PathBuf};

const FS: f64 = 5120.0;
const F0: f64 = 15.0;
const RAMP: f64 = 0.25; // Hz/s
const SECONDS: f64 = 80.0;
const FN: f64 = 25.0;
const ZETA: f64 = 0.05;
const E: f64 = 10e-6;

fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("runup_import")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Lag of the SDOF response at `hz`, deg in [0, 180].
fn phi_deg(hz: f64) -> f64 {
    let r = hz / FN;
    (2.0 * ZETA * r).atan2(1.0 - r * r).to_degrees()
}

/// Writes the CSV: time, pulse channel (`ppr` Gaussian pulses per turn,
/// each centred on theta = 2 pi k / ppr), probe (m).
fn write_csv(path: &Path, ppr: u32) {
    let n = (SECONDS * FS) as usize;
    let mut text = String::with_capacity(n * 40);
    text.push_str("time,kp (V),x (m)\n");
    for k in 0..n {
        let t = k as f64 / FS;
        let hz = F0 + RAMP * t;
        let theta = TAU * (F0 * t + 0.5 * RAMP * t * t);
        let r = hz / FN;
        let amp = E * r * r / ((1.0 - r * r).powi(2) + (2.0 * ZETA * r).powi(2)).sqrt();
        let x = amp * (theta - phi_deg(hz).to_radians()).cos();
        // distance in rad to the nearest pulse centre
        let a = theta * ppr as f64 / TAU;
        let d = (a - a.round()) * TAU / ppr as f64;
        let kp = 5.0 * (-(d / 0.1).powi(2)).exp();
        text.push_str(&format!("{t:.7},{kp:.5},{x:.6e}\n"));
    }
    std::fs::write(path, text).unwrap();
}

fn import(csv: &Path, kind: &str, ppr: u32) -> Recording {
    let map = format!(
        "[[channel]]\nsource = \"kp\"\nkind = \"{kind}\"\nshaft = \"rotor\"\n{}\
         [[channel]]\nsource = \"x\"\nname = \"prox\"\nkind = \"proximity\"\nshaft = \"rotor\"\n",
        if ppr > 1 {
            format!("pulses_per_rev = {ppr}\n")
        } else {
            String::new()
        }
    );
    let mp = csv.with_extension("toml");
    std::fs::write(&mp, map).unwrap();
    let m = Mapping::from_file(&mp).unwrap();
    let out = csv.with_extension("mcap");
    let s = import_to_mcap(csv, Some(&m), &out, &ImportOptions::default()).unwrap();
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    Recording::open(&out).unwrap()
}

/// The probe's 1X Bode critical from the analysis of an imported log.
fn critical(rec: &Recording) -> (f64, rotordaq::report::vectors::VectorReport) {
    let rep = analyze(rec, &AnalyzeOptions::default()).unwrap();
    let v = rep
        .vectors
        .iter()
        .find(|v| v.channel == "prox" && v.n == 1)
        .expect("a 1X vector of the probe")
        .clone();
    assert!(is_transient(&v), "a run-up");
    assert_eq!(v.criticals.len(), 1, "{:?}", v.criticals);
    (v.criticals[0].rpm, v)
}

#[test]
fn keyphasor_runup_gives_the_analytic_critical_and_phase() {
    let d = dir("kp");
    let csv = d.join("runup.csv");
    write_csv(&csv, 1);
    let rec = import(&csv, "keyphasor", 1);
    let (rpm, v) = critical(&rec);
    let want = 60.0 * FN / (1.0 - 2.0 * ZETA * ZETA).sqrt();
    eprintln!("critical {rpm:.1} rpm, analytic {want:.1} rpm");
    assert!((rpm / want - 1.0).abs() < 0.01, "{rpm} vs {want}");
    let c = &v.criticals[0];
    assert!(
        (60.0..=120.0).contains(&c.phase_change_deg),
        "about 90 deg across the half-power band: {c:?}"
    );
    // 1 / (2 zeta) = 10 at resonance, over the amplitude well below it
    assert!(c.amplification_factor > 5.0, "{c:?}");
    // The lag follows phi wherever it changes slowly (away from the band,
    // where a block's revolutions all see about one phase).
    let mut checked = 0;
    for p in &v.blocks {
        let hz = p.rpm / 60.0;
        if (hz / FN - 1.0).abs() < 0.12 {
            continue;
        }
        let want = phi_deg(hz);
        let err = (p.phase_deg - want + 540.0).rem_euclid(360.0) - 180.0;
        assert!(
            err.abs() < 2.0,
            "{:.0} rpm: lag {} vs {want}",
            p.rpm,
            p.phase_deg
        );
        checked += 1;
    }
    assert!(checked >= 20, "{checked} blocks checked");
    eprintln!("{checked} blocks within 2 deg of the analytic lag");
}

#[test]
fn tachometer_runup_gives_the_analytic_critical() {
    let d = dir("tach");
    let csv = d.join("runup.csv");
    write_csv(&csv, 2);
    let rec = import(&csv, "tachometer", 2);
    let (rpm, _) = critical(&rec);
    let want = 60.0 * FN / (1.0 - 2.0 * ZETA * ZETA).sqrt();
    eprintln!("critical {rpm:.1} rpm (2-pulse tachometer), analytic {want:.1} rpm");
    assert!((rpm / want - 1.0).abs() < 0.01, "{rpm} vs {want}");
}
