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

/// Loose case 1 over 1 s: the modal method at the default step against
/// itself at a fifth of the step (the reference: it is exact between
/// events), and Newmark at both steps against that reference. The main
/// lines at nodes 13 and 14 agree within 0.15% (modal) and 1% (Newmark);
/// the combination lines, which depend on the exact impact sequence, within
/// 2% (modal) and 5% (Newmark). Figures in docs/model.md, section 3.
#[test]
fn loose_case1_lines_match_fine_newmark() {
    let modal = run("paper_case1_loose.toml", 1.0, 1e-5, Method::Modal);
    let reference = run("paper_case1_loose.toml", 1.0, 2e-6, Method::Modal);
    let coarse = run("paper_case1_loose.toml", 1.0, 1e-5, Method::Newmark);
    let fine = run("paper_case1_loose.toml", 1.0, 2e-6, Method::Newmark);
    assert!(
        modal.summary.impacts_in_output > 1000,
        "{:?}",
        modal.summary
    );
    let (x1, x2) = (modal.x1, modal.x2);
    let mut failures = Vec::new();
    for ch in ["node13_x", "node13_y", "node14_x", "node14_y"] {
        for (f, label, main) in [
            (x1, "1X1", true),
            (2.0 * x1, "2X1", true),
            (3.0 * x1, "3X1", true),
            (x2, "1X2", false),
            (x1 + x2, "X1+X2", false),
            (x2 - x1, "X2-X1", false),
        ] {
            let r = reference.amp(ch, f);
            let rel = |c: &Case| c.amp(ch, f) / r - 1.0;
            let (em, en, ef) = (rel(&modal), rel(&coarse), rel(&fine));
            eprintln!(
                "{ch} {label}: modal 2e-6 {r:.4e}; modal 1e-5 {:+.3}%, newmark 1e-5 {:+.3}%, newmark 2e-6 {:+.3}%",
                100.0 * em,
                100.0 * en,
                100.0 * ef
            );
            let (tm, tn) = if main { (0.0015, 0.01) } else { (0.02, 0.05) };
            for (name, e, tol) in [
                ("modal 1e-5", em, tm),
                ("newmark 1e-5", en, tn),
                ("newmark 2e-6", ef, tn),
            ] {
                if e.abs() >= tol {
                    failures.push(format!(
                        "{ch} {label}: {name} off by {:.3}% (tolerance {:.2}%)",
                        100.0 * e,
                        100.0 * tol
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Bounces (impacts with rebound) on the loose case 1 in 5 s of output
/// after the default 1 s run-in: the modal method finds every crossing
/// inside a step (a bounce and a landing within one step included), so its
/// bounce rate changes by less than 3% between the default step and a
/// fifth of it, and Newmark's at the default step agrees within 3%.
///
/// The impact sequence is chaotic: a change of the step by a few parts in
/// 1e9 (or of the rounding of one kernel) moves the 5 s count of a single
/// run by up to 3% (measured 2026-12-24 with the ensembles below:
/// 9313-9645 at dt 1e-5 s, 9007-9723 at 2e-6 s, standard deviations 1.5%
/// and 2.8%), so each rate is the mean of six runs (Newmark: four) whose
/// steps differ by such amounts, and the 3% tolerance is about two and a
/// half standard errors of the difference of two such means (measured:
/// +1.8% modal 1e-5 against 2e-6, +0.9% Newmark against modal 1e-5).
#[test]
fn modal_bounce_count_converges_with_the_step() {
    let mean_count = |dt: f64, method, runs: usize| {
        let counts: Vec<f64> = [0.0, 1e-9, -2e-9, 3e-9, -4e-9, 5e-9][..runs]
            .iter()
            .map(|e| {
                let mut l = config("paper_case1_loose.toml", 5.0, dt * (1.0 + e), method);
                l.run.solver.run_in = 1.0;
                l.run.output.interval = 1e-3;
                run_loaded(&l).summary.impacts_in_output as f64
            })
            .collect();
        let mean = counts.iter().sum::<f64>() / counts.len() as f64;
        (mean, counts)
    };
    let ((m1, c1), (m2, c2)) = (
        mean_count(1e-5, Method::Modal, 6),
        mean_count(2e-6, Method::Modal, 6),
    );
    let (n1, cn) = mean_count(1e-5, Method::Newmark, 4);
    let ch = m1 / m2 - 1.0;
    let nm = n1 / m1 - 1.0;
    eprintln!(
        "bounces in 5 s: modal dt 1e-5 {c1:?}, dt 2e-6 {c2:?} (means {:+.2}%); newmark dt 1e-5 {cn:?} ({:+.2}% from modal 1e-5, {:+.2}% from modal 2e-6)",
        100.0 * ch,
        100.0 * nm,
        100.0 * (n1 / m2 - 1.0)
    );
    assert!(m2 > 5000.0);
    assert!(ch.abs() < 0.03, "modal rate changed by {:.2}%", 100.0 * ch);
    assert!(
        nm.abs() < 0.03,
        "newmark and modal rates differ by {:.2}%",
        100.0 * nm
    );
}

/// The first impacts of the loose pedestal thrown up at rest (speeds zero):
/// the modal method at the default step gives the same sequence as at a
/// tenth of it, and Newmark approaches it as its step shrinks (at 5e-8 s
/// the first five impacts within 2 us and 5% in velocity).
#[test]
fn modal_impact_sequence_is_newmarks_limit() {
    use rotordaq::model::Model;
    use rotordaq::solver::{Integrator, NewmarkParams, SpeedProfile, static_equilibrium};
    let l = LoadedRun::embedded("paper_case1_loose.toml").unwrap();
    let model = Model::build(&l.rig, l.run.fault.as_ref()).unwrap();
    let eq = static_equilibrium(&model).unwrap();
    let seq = |method, dt: f64| {
        let ped = &model.pedestals[0];
        let d = ped.geometry.dof;
        let mut v = vec![0.0; model.ndof];
        let w = 0.05 / ped.geometry.width;
        v[d + 1] = 0.5 * w * ped.geometry.width;
        v[d + 2] = w;
        let p = NewmarkParams {
            method,
            dt,
            ..NewmarkParams::default()
        };
        let speeds = SpeedProfile::constant(&[0.0, 0.0]);
        let mut it =
            Integrator::new(&model, speeds, p, 0.0, eq.u.clone(), v, eq.regimes.clone()).unwrap();
        while it.impacts.iter().filter(|i| i.restitution > 0.0).count() < 5 && it.t < 0.01 {
            it.step().unwrap();
        }
        it.impacts
            .iter()
            .filter(|i| i.restitution > 0.0)
            .take(5)
            .map(|i| (i.t, i.normal_velocity.0))
            .collect::<Vec<_>>()
    };
    let modal = seq(Method::Modal, 1e-5);
    let modal_fine = seq(Method::Modal, 1e-6);
    let nm_coarse = seq(Method::Newmark, 1e-5);
    let nm_fine = seq(Method::Newmark, 5e-8);
    assert_eq!(modal.len(), 5);
    for k in 0..5 {
        eprintln!(
            "impact {k}: modal 1e-5 {:.6} ms {:.3e} m/s; modal 1e-6 {:.6} ms; newmark 1e-5 {:.6} ms {:.3e} m/s; newmark 5e-8 {:.6} ms {:.3e} m/s",
            1e3 * modal[k].0,
            modal[k].1,
            1e3 * modal_fine[k].0,
            1e3 * nm_coarse[k].0,
            nm_coarse[k].1,
            1e3 * nm_fine[k].0,
            nm_fine[k].1
        );
        assert!((modal[k].0 - modal_fine[k].0).abs() < 1e-7);
        assert!((modal[k].0 - nm_fine[k].0).abs() < 2e-6, "impact {k} time");
        assert!(
            (modal[k].1 / nm_fine[k].1 - 1.0).abs() < 0.05,
            "impact {k} velocity"
        );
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
