//! The piecewise-exact modal method (`solver.method = "modal"`) against the
//! Newmark path, an independent integrator: in the linear state from a
//! transient start, and on the loose case 1 with its impacts, against a
//! Newmark run at a fifth of the default step. Also: step independence,
//! determinism, the recorded pipeline and the speed-ramp error.

use rotordaq::config::{LoadedRun, Method, SpeedRampConfig, StartMode};
use rotordaq::pipeline::{PipelineOptions, simulate_to_mcap};
use rotordaq::recording::Recording;
use rotordaq::solver::transient::{RunSummary, Trace, run_trace};
use rotordaq::spectrum::line;

struct Case {
    summary: RunSummary,
    trace: Trace,
    x1: f64,
    x2: f64,
}

fn config(name: &str, duration: f64, dt: f64, method: Method) -> LoadedRun {
    let mut loaded = LoadedRun::embedded(name).unwrap();
    loaded.run.solver.duration = duration;
    loaded.run.solver.run_in = 0.5;
    loaded.run.solver.dt = dt;
    loaded.run.solver.method = method;
    loaded.run.output.interval = 1e-4;
    loaded.revalidate().unwrap();
    loaded
}

fn run_loaded(loaded: &LoadedRun) -> Case {
    let x1 = loaded.run.speeds["inner"] / 60.0;
    let x2 = loaded.run.speeds["outer"] / 60.0;
    let (_, summary, mut trace) = run_trace(loaded).unwrap();
    // whole periods of the 10 Hz fundamental
    trace.t.pop();
    for c in &mut trace.data {
        c.pop();
    }
    Case {
        summary,
        trace,
        x1,
        x2,
    }
}

fn run(name: &str, duration: f64, dt: f64, method: Method) -> Case {
    run_loaded(&config(name, duration, dt, method))
}

impl Case {
    fn ch(&self, name: &str) -> &[f64] {
        self.trace.channel(name).unwrap()
    }
    fn amp(&self, name: &str, f: f64) -> f64 {
        line(self.ch(name), 1e4, f)
    }
}

/// Linear state, transient start (at rest in static equilibrium with the
/// shafts at speed, no run-in): the free response of every mode plus the
/// forced response. Newmark at 1e-6 s has a phase error of about
/// (w dt)^2 / 12 per radian, 3e-6 at 100 Hz; the two must agree to 1e-4 of
/// the peak.
#[test]
fn linear_transient_matches_fine_newmark() {
    let mk = |dt, method| {
        let mut l = config("paper_case1_normal.toml", 0.05, dt, method);
        l.run.solver.run_in = 0.0;
        l.run.solver.start = StartMode::Static;
        l.revalidate().unwrap();
        run_loaded(&l)
    };
    let modal = mk(1e-5, Method::Modal);
    let fine = mk(1e-6, Method::Newmark);
    for ch in ["node13_x", "node13_y", "node14_x", "node14_y"] {
        let (a, b) = (modal.ch(ch), fine.ch(ch));
        assert_eq!(a.len(), b.len());
        // the motion about the start (the static deflection is common)
        let peak = b.iter().fold(0.0f64, |m, x| m.max((x - b[0]).abs()));
        let err = a
            .iter()
            .zip(b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        eprintln!("{ch}: peak motion {peak:.3e} m, max |modal - newmark 1e-6| {err:.2e} m");
        assert!(peak > 1e-7, "{ch}: no response");
        assert!(err < 1e-4 * peak, "{ch}: {err:e} against peak {peak:e}");
    }
}

/// Loose case 1: the main lines at node 13 and 14 agree with Newmark at
/// dt = 2e-6 s within 0.15%, closer than Newmark at the default step does;
/// the combination lines, which depend on the exact impact sequence, within
/// 1.5%.
#[test]
fn loose_case1_lines_match_fine_newmark() {
    let modal = run("paper_case1_loose.toml", 1.0, 1e-5, Method::Modal);
    let coarse = run("paper_case1_loose.toml", 1.0, 1e-5, Method::Newmark);
    let fine = run("paper_case1_loose.toml", 1.0, 2e-6, Method::Newmark);
    assert!(
        modal.summary.impacts_in_output > 1000,
        "{:?}",
        modal.summary
    );
    let (x1, x2) = (modal.x1, modal.x2);
    for ch in ["node13_x", "node13_y", "node14_x", "node14_y"] {
        for (f, label, tol) in [
            (x1, "1X1", 0.0015),
            (2.0 * x1, "2X1", 0.0015),
            (3.0 * x1, "3X1", 0.0015),
            (x2, "1X2", 0.015),
            (x1 + x2, "X1+X2", 0.015),
            (x2 - x1, "X2-X1", 0.015),
        ] {
            let (a, b, c) = (modal.amp(ch, f), coarse.amp(ch, f), fine.amp(ch, f));
            let (em, en) = ((a / c - 1.0).abs(), (b / c - 1.0).abs());
            eprintln!(
                "{ch} {label}: modal {a:.4e} ({:+.3}%), newmark 1e-5 {b:.4e} ({:+.3}%), newmark 2e-6 {c:.4e}",
                100.0 * (a / c - 1.0),
                100.0 * (b / c - 1.0)
            );
            assert!(em < tol, "{ch} {label}: modal off by {:.3}%", 100.0 * em);
            if tol < 0.01 && en > 1e-5 {
                assert!(
                    em < en,
                    "{ch} {label}: modal {:.4}% not closer than newmark 1e-5 {:.4}%",
                    100.0 * em,
                    100.0 * en
                );
            }
        }
    }
}

/// The step only sets the grid on which events are looked for: halving it
/// changes the main lines by less than 0.1%, and the run is bit-identical
/// when repeated.
#[test]
fn modal_step_independence_and_determinism() {
    let a = run("paper_case1_loose.toml", 0.5, 1e-5, Method::Modal);
    let b = run("paper_case1_loose.toml", 0.5, 5e-6, Method::Modal);
    let again = run("paper_case1_loose.toml", 0.5, 1e-5, Method::Modal);
    for (x, y) in a.trace.data.iter().zip(&again.trace.data) {
        assert!(x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()));
    }
    for ch in ["node13_x", "node13_y"] {
        for (f, label) in [(a.x1, "1X1"), (2.0 * a.x1, "2X1"), (3.0 * a.x1, "3X1")] {
            let (p, q) = (a.amp(ch, f), b.amp(ch, f));
            eprintln!("{ch} {label}: dt 1e-5 {p:.5e}, dt 5e-6 {q:.5e}");
            assert!((p / q - 1.0).abs() < 1e-3, "{ch} {label}: {p:e} vs {q:e}");
        }
    }
}

/// The recorded pipeline reads the sensors' DOFs from the modal state:
/// the probe and accelerometer lines agree with a Newmark recording.
#[test]
fn recorded_channels_match_newmark() {
    let dir = std::env::temp_dir().join(format!("rotordaq-modal-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut lines = Vec::new();
    for method in [Method::Modal, Method::Newmark] {
        let mut l = config("paper_case1_normal.toml", 0.5, 1e-5, method);
        l.run.solver.run_in = 0.2;
        l.revalidate().unwrap();
        let out = dir.join(format!("{method:?}.mcap"));
        simulate_to_mcap(&l, &out, &PipelineOptions::default()).unwrap();
        let rec = Recording::open(&out).unwrap();
        let mut v = Vec::new();
        for ch in ["prox13x", "prox13y", "prox14x", "prox14y", "acc_ped_y"] {
            let w = rec.waveform(ch).unwrap();
            v.push((
                ch,
                line(&w.values, 1.0 / w.dt, 70.0),
                line(&w.values, 1.0 / w.dt, 90.0),
            ));
        }
        lines.push(v);
    }
    let _ = std::fs::remove_dir_all(&dir);
    for (m, n) in lines[0].iter().zip(&lines[1]) {
        eprintln!(
            "{}: 1X1 {:.4e} / {:.4e}, 1X2 {:.4e} / {:.4e}",
            m.0, m.1, n.1, m.2, n.2
        );
        assert!((m.1 / n.1 - 1.0).abs() < 2e-3, "{} 1X1", m.0);
        assert!((m.2 / n.2 - 1.0).abs() < 2e-3, "{} 1X2", m.0);
    }
}

/// A speed ramp with the modal method is refused when the config is
/// validated, naming the key; the solver refuses it too.
#[test]
fn speed_ramp_is_a_clear_error() {
    let mut l = config("paper_case1_normal.toml", 0.1, 1e-5, Method::Modal);
    l.run.speed_ramps.push(SpeedRampConfig {
        shaft: "inner".into(),
        to_rpm: 4300.0,
        start: 0.0,
        end: 0.05,
    });
    let err = l.revalidate().unwrap_err().to_string();
    assert!(
        err.contains("solver.method") && err.contains("newmark"),
        "{err}"
    );
    let err = match run_trace(&l) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("a speed ramp with the modal method ran"),
    };
    assert!(
        err.contains("solver.method") && err.contains("newmark"),
        "{err}"
    );
}

/// Profiling aid: `cargo test --release --test modal_method profile_run -- --ignored`.
#[test]
#[ignore]
fn profile_run() {
    let name = std::env::var("ROTORDAQ_PROFILE_CASE").unwrap_or("paper_case1_normal.toml".into());
    let c = run(&name, 3.0, 1e-5, Method::Modal);
    eprintln!("{:?}", c.summary.stats);
}
