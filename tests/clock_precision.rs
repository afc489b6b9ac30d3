//! The step loops close each step on the time grid however far the clock
//! is from t = 0. A run longer than 128 s (dt = 1e-5 s) used to spin
//! forever after a contact event: the step's remainder lay between
//! 1e-9 dt (the loop's floor) and half an ulp of t (1.4e-14 s from 128 s
//! on), so `t + h` rounded back to `t` and the step never ended. The
//! default `simulate --duration 300` stopped at t = 128 s, 286 MB into its
//! file.

use rotordaq::config::{LoadedRun, Method};
use rotordaq::model::Model;
use rotordaq::solver::{Integrator, NewmarkParams, SpeedProfile, static_equilibrium};
use std::sync::mpsc;
use std::time::Duration;

/// Steps the loose case 1 from rest at `t0` for `steps` steps; returns the
/// impacts met and the final time, or panics if a step does not return
/// within the watchdog's minute.
fn steps_far_from_zero(method: Method, t0: f64, steps: u64) -> (u64, f64) {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let l = LoadedRun::embedded("paper_case1_loose.toml").unwrap();
        let model = Model::build(&l.rig, l.run.fault.as_ref()).unwrap();
        let eq = static_equilibrium(&model).unwrap();
        let speeds = SpeedProfile::from_run(&l.run, &model);
        let p = NewmarkParams {
            method,
            ..NewmarkParams::default()
        };
        let n = model.ndof;
        let mut it = Integrator::new(
            &model,
            speeds,
            p,
            t0,
            eq.u.clone(),
            vec![0.0; n],
            eq.regimes,
        )
        .unwrap();
        for k in 0..steps {
            it.step().unwrap();
            if k % 1000 == 0 {
                let _ = tx.send(None);
            }
        }
        let _ = tx.send(Some((it.stats.impacts, it.t)));
    });
    loop {
        match rx.recv_timeout(Duration::from_secs(60)) {
            Ok(Some(done)) => return done,
            Ok(None) => {}
            Err(e) => panic!("{method:?} from t0 = {t0} s: no progress for 60 s ({e})"),
        }
    }
}

#[test]
fn newmark_steps_on_far_from_t_zero() {
    for t0 in [300.0, 3600.0] {
        let steps = 60_000;
        let (impacts, t) = steps_far_from_zero(Method::Newmark, t0, steps);
        assert!(
            impacts > 50,
            "t0 {t0}: {impacts} impacts: the test needs events"
        );
        let want = t0 + steps as f64 * 1e-5;
        assert!(
            (t - want).abs() < 1e-9,
            "t0 {t0}: ended at {t}, want {want}"
        );
    }
}

#[test]
fn modal_steps_on_far_from_t_zero() {
    let (impacts, t) = steps_far_from_zero(Method::Modal, 300.0, 60_000);
    assert!(impacts > 50, "{impacts} impacts");
    assert!((t - 300.6).abs() < 1e-9, "ended at {t}");
}
