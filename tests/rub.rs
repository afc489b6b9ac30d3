//! The rotor-stator rub (`[rub]`, `solver::rub`, docs/model.md,
//! "Rotor-stator rub"): a rub that never touches changes nothing, the
//! static penetration matches the force balance, friction opposes forward
//! whirl, the contact truth converges with the step, and bad configs name
//! their key.

use rotordaq::config::{LoadedRun, Method, RubConfig, StartMode};
use rotordaq::model::Model;
use rotordaq::pipeline::{PipelineOptions, simulate_to_mcap};
use rotordaq::solver::transient::{RunObserver, RunSummary, run_model, run_trace};
use rotordaq::solver::{Integrator, Rub, static_equilibrium};
use std::path::PathBuf;

/// The LP turbine disk (node 11), whose orbit in paper case 1 is tens of um.
const DISK: &str = "LP turbine";

fn rub(clearance: f64, friction: f64) -> RubConfig {
    RubConfig {
        enabled: true,
        disk: DISK.into(),
        clearance,
        contact_stiffness: 1e7,
        friction,
        offset_x: 0.0,
        offset_y: 0.0,
        radius: 0.1,
        casing_mass: 0.0,
        casing_stiffness: 0.0,
        casing_damping: 0.0,
    }
}

/// Paper case 1, normal pedestal, Newmark, a short run.
fn case(duration: f64) -> LoadedRun {
    let mut l = LoadedRun::embedded("paper_case1_normal.toml").unwrap();
    l.run.solver.method = Method::Newmark;
    l.run.solver.run_in = 0.05;
    l.run.solver.duration = duration;
    l
}

fn out(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotordaq-rub-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Every message: (topic, log time, data).
fn messages(bytes: &[u8]) -> Vec<(String, u64, Vec<u8>)> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.data.to_vec())
        })
        .collect()
}

/// Disk node's (x, y) DOF index.
fn disk_dof(l: &LoadedRun, model: &Model) -> usize {
    let node = l.rig.disks.iter().find(|d| d.name == DISK).unwrap().node;
    model.node_dof(node).unwrap()
}

#[test]
fn a_rub_that_never_touches_changes_no_recorded_sample() {
    let plain = case(0.05);
    let mut far = case(0.05);
    // 1 m: far beyond any orbit
    far.run.rub = Some(rub(1.0, 0.3));
    far.revalidate().unwrap();
    let (_, s0, t0) = run_trace(&plain).unwrap();
    let (_, s1, t1) = run_trace(&far).unwrap();
    assert_eq!(t0.names, t1.names);
    for (a, b) in t0.data.iter().zip(&t1.data) {
        let (a, b): (Vec<u64>, Vec<u64>) = (
            a.iter().map(|x| x.to_bits()).collect(),
            b.iter().map(|x| x.to_bits()).collect(),
        );
        assert_eq!(a, b, "ground truth differs bit for bit");
    }
    assert!(s0.rub.is_none());
    let r = s1.rub.unwrap();
    assert_eq!((r.contacts, r.contact_steps), (0, 0));
    assert!(r.max_penetration < -0.99, "{}", r.max_penetration);
    // the recordings: every message (waveforms, keyphasors, truth topics)
    // the same bytes at the same times; only the config (which holds the
    // `[rub]` section) and the `truth_rub` metadata differ
    let (p0, p1) = (out("plain.mcap"), out("far.mcap"));
    let opts = PipelineOptions::default();
    simulate_to_mcap(&plain, &p0, &opts).unwrap();
    simulate_to_mcap(&far, &p1, &opts).unwrap();
    let (b0, b1) = (std::fs::read(&p0).unwrap(), std::fs::read(&p1).unwrap());
    let (m0, m1) = (messages(&b0), messages(&b1));
    let truth = m0.iter().filter(|m| m.0.starts_with("/truth/")).count();
    assert!(
        m0.len() > 20 && truth >= 3,
        "{} messages, {truth} truth",
        m0.len()
    );
    assert_eq!(m0.len(), m1.len());
    assert!(m0 == m1, "a recorded message differs");
    let _ = std::fs::remove_file(p0);
    let _ = std::fs::remove_file(p1);
}

/// Runs `l` on its model and returns the summary, the disk's final
/// (x, y) and the casing ring's final displacement (zero when rigid).
fn run_final(l: &LoadedRun) -> (RunSummary, (f64, f64), [f64; 2]) {
    struct Last(usize, (f64, f64), [f64; 2]);
    impl RunObserver for Last {
        fn sample(&mut self, _t: f64, it: &Integrator) -> Result<(), String> {
            self.1 = (it.u[self.0], it.u[self.0 + 1]);
            if let Some(c) = it.rub.as_ref().and_then(|r| r.casing.as_ref()) {
                self.2 = c.x;
            }
            Ok(())
        }
        fn observes_steps(&self) -> bool {
            false
        }
    }
    let model = Model::build(&l.rig, l.run.fault.as_ref()).unwrap();
    let mut obs = Last(disk_dof(l, &model), (0.0, 0.0), [0.0; 2]);
    let s = run_model(l, &model, &mut obs).unwrap();
    (s, obs.1, obs.2)
}

/// At rest (0 rpm: no unbalance force, no spin), a ring offset upward by
/// less than the disk's sag, so that gravity presses the disk onto its
/// lower side, no friction (at rest the sliding direction is undefined),
/// on a casing of support stiffness `ks` (0: rigid): the penetration and
/// the casing's deflection against the force balance of the springs in
/// series (the disk node on the shaft, the contact, the casing support).
fn static_rub_balance(ks: f64) {
    let mut l = case(0.4);
    for w in l.run.speeds.values_mut() {
        *w = 0.0;
    }
    l.run.solver.start = StartMode::Static;
    l.run.solver.run_in = 0.0;
    // heavy damping (which leaves every static deflection as it is) so
    // that the drop onto the ring settles within the run
    for sh in &mut l.rig.shafts {
        sh.damping_stiffness_factor = 2e-3;
    }
    for b in &mut l.rig.bearings {
        b.cxx = 2e4;
        b.cyy = 2e4;
    }
    let model = Model::build(&l.rig, l.run.fault.as_ref()).unwrap();
    let d = disk_dof(&l, &model);
    // static sag y0 and compliance a = dy/dF of the disk node (linear:
    // the seated pedestal keeps its regimes under 1 N)
    let eq = static_equilibrium(&model).unwrap();
    let y0 = eq.u[d + 1];
    let mut pushed = model.clone();
    pushed.gravity[d + 1] += 1.0;
    let a = static_equilibrium(&pushed).unwrap().u[d + 1] - y0;
    assert!(y0 < 0.0 && a > 0.0, "sag {y0}, compliance {a}");
    let kr = 1e7;
    let c = 20e-6;
    let free = 30e-6; // penetration without the ring's stiffness
    let oy = y0 + c + free;
    let ms = 5.0;
    l.run.rub = Some(RubConfig {
        offset_y: oy,
        contact_stiffness: kr,
        casing_mass: ms,
        casing_stiffness: ks,
        // critically damped casing, so that it settles too
        casing_damping: 2.0 * (ks * ms).sqrt(),
        ..rub(c, 0.0)
    });
    l.revalidate().unwrap();
    let ring = if ks > 0.0 { kr / ks } else { 0.0 };
    let want = free / (1.0 + a * kr + ring);
    let (s, (x, y), xs) = run_final(&l);
    // the penetration is measured from the ring where it has moved to
    let got = ((x - xs[0]).powi(2) + (y - oy - xs[1]).powi(2)).sqrt() - c;
    let r = s.rub.unwrap();
    assert!(r.contact_fraction() > 0.9, "{r:?}");
    assert!(
        (got - want).abs() < 0.01 * want,
        "penetration {got:e} m, force balance {want:e} m (a k_r = {:.3}, k_r / k_s = {ring})",
        a * kr
    );
    // the ring is pushed down by the contact force k_r * penetration
    let want_xs = if ks > 0.0 { -kr * want / ks } else { 0.0 };
    assert!(
        (xs[1] - want_xs).abs() <= 0.01 * want_xs.abs() && xs[0].abs() < 1e-3 * want,
        "casing deflection {xs:?}, force balance {want_xs:e} m"
    );
}

#[test]
fn static_penetration_matches_the_force_balance() {
    static_rub_balance(0.0);
}

#[test]
fn a_compliant_casing_shares_the_static_deflection() {
    // k_s = k_r: the casing takes as much deflection as the contact
    static_rub_balance(1e7);
}

#[test]
fn friction_on_the_contact_opposes_forward_whirl() {
    // One contact point, forward spin, no whirl: the friction on the disk
    // is along -t, t = (-y, x) / r the direction of positive spin.
    let l = case(0.1);
    let model = Model::build(&l.rig, l.run.fault.as_ref()).unwrap();
    let d = disk_dof(&l, &model);
    let r = Rub::new(&model, &l.rig, &rub(10e-6, 0.2)).unwrap();
    let mut u = vec![0.0; model.ndof];
    let v = vec![0.0; model.ndof];
    u[d] = 12e-6; // on +x, 2 um in
    let (f, pen) = r.force_at(&u, &v, 400.0);
    assert!((pen - 2e-6).abs() < 1e-15);
    assert!((f[0] + 1e7 * 2e-6).abs() < 1e-9, "normal {f:?}");
    assert!((f[1] + 0.2 * 1e7 * 2e-6).abs() < 1e-9, "friction {f:?}");
    // reversed spin reverses the friction
    let (g, _) = r.force_at(&u, &v, -400.0);
    assert!((g[1] - 0.2 * 1e7 * 2e-6).abs() < 1e-9, "{g:?}");

    // Full annular rub in paper case 1 (forward synchronous whirl of the
    // unbalance): the friction's tangential force is backward whenever in
    // contact and its work on the whirl negative.
    struct Work {
        d: usize,
        rub: Rub,
        omega: f64,
        dt: f64,
        ft_sum: f64,
        work: f64,
        whirl: f64,
        contact: usize,
    }
    impl RunObserver for Work {
        fn step(&mut self, _t: f64, it: &Integrator) -> Result<(), String> {
            // relative to the ring's centre
            let (x, y) = (
                it.u[self.d] - self.rub.offset.0,
                it.u[self.d + 1] - self.rub.offset.1,
            );
            let (vx, vy) = (it.v[self.d], it.v[self.d + 1]);
            let (f, pen) = self.rub.force_at(&it.u, &it.v, self.omega);
            let r = x.hypot(y);
            self.whirl += x * vy - y * vx;
            if pen > 0.0 {
                let ft = (-y * f[0] + x * f[1]) / r;
                assert!(ft < 0.0, "forward tangential friction {ft}");
                self.ft_sum += ft;
                self.work += ft * (x * vy - y * vx) / r * self.dt;
                self.contact += 1;
            }
            Ok(())
        }
    }
    let mut l = case(0.1);
    let model = Model::build(&l.rig, l.run.fault.as_ref()).unwrap();
    let d = disk_dof(&l, &model);
    // ring centred on the static position, clearance below the orbit
    // (radius 0.27 to 0.30 mm) all round; light friction (at mu 0.3 and
    // k_r 1e7 N/m the friction's backward drive wins over the rig's
    // damping: dry whip grows until the run diverges, at any dt)
    let y0 = static_equilibrium(&model).unwrap().u[d + 1];
    let cfg = RubConfig {
        offset_y: y0,
        ..rub(2e-4, 0.05)
    };
    l.run.rub = Some(cfg.clone());
    l.revalidate().unwrap();
    let omega = l.run.speeds["inner"] * std::f64::consts::PI / 30.0;
    let mut w = Work {
        d,
        rub: Rub::new(&model, &l.rig, &cfg).unwrap(),
        omega,
        dt: l.run.solver.dt,
        ft_sum: 0.0,
        work: 0.0,
        whirl: 0.0,
        contact: 0,
    };
    let s = run_model(&l, &model, &mut w).unwrap();
    let t = s.rub.unwrap();
    assert!(t.contact_fraction() > 0.9, "annular: {t:?}");
    assert!(w.contact > 1000 && w.ft_sum < 0.0);
    assert!(w.work < 0.0, "friction work on the whirl {:e} J", w.work);
    assert!(w.whirl > 0.0, "the unbalance whirl stays forward");
}

/// (contact fraction, max penetration) of a rubbing run at step `dt`.
fn truth_at(dt: f64) -> (f64, f64) {
    truth_of(dt, rub(4e-4, 0.2))
}

/// (contact fraction, max penetration) of a 0.1 s run at step `dt` with
/// the rub `cfg`.
fn truth_of(dt: f64, cfg: RubConfig) -> (f64, f64) {
    let mut l = case(0.1);
    l.run.solver.dt = dt;
    l.run.output.interval = 1e-4;
    // a ring on the bearing line, the rotor sagging 0.11 mm below it and
    // whirling at 0.27 to 0.30 mm: partial rub on the lower side
    l.run.rub = Some(cfg);
    l.revalidate().unwrap();
    let (_, s, _) = run_trace(&l).unwrap();
    let t = s.rub.unwrap();
    (t.contact_fraction(), t.max_penetration)
}

#[test]
fn contact_truth_converges_with_the_time_step() {
    let (f1, p1) = truth_at(1e-5);
    let (f2, p2) = truth_at(5e-6);
    eprintln!("dt 1e-5: fraction {f1}, max penetration {p1:e}; dt 5e-6: {f2}, {p2:e}");
    assert!(f1 > 0.01 && f1 < 0.5, "partial rub: fraction {f1}");
    assert!(p1 > 1e-7, "penetration {p1:e}");
    // measured: 0.0244 / 0.02435 and 4.555 / 4.542 um
    assert!((f1 - f2).abs() < 0.05 * f2, "contact fraction {f1} vs {f2}");
    assert!(
        (p1 - p2).abs() < 0.02 * p2,
        "max penetration {p1:e} vs {p2:e}"
    );
}

#[test]
fn a_stiff_casing_acts_as_the_rigid_ring() {
    // a 5 kg ring on a support 1e4 times stiffer than the contact moves by
    // 1e-4 of the penetration: the partial rub's truth as on a fixed ring
    let (f0, p0) = truth_at(1e-5);
    let (f1, p1) = truth_of(
        1e-5,
        RubConfig {
            casing_mass: 5.0,
            casing_stiffness: 1e11,
            casing_damping: 1e3,
            ..rub(4e-4, 0.2)
        },
    );
    eprintln!("rigid: fraction {f0}, max penetration {p0:e}; stiff casing: {f1}, {p1:e}");
    assert!((f1 - f0).abs() < 0.02 * f0, "contact fraction {f1} vs {f0}");
    assert!(
        (p1 - p0).abs() < 0.02 * p0,
        "max penetration {p1:e} vs {p0:e}"
    );
}

#[test]
fn a_damped_casing_holds_the_backward_whirl_a_rigid_ring_lets_grow() {
    // Paper case 1 normal, the LP turbine over a ring 0.1 mm low with 0.25
    // mm clearance, mu 0.1: on a rigid ring the friction's backward drive
    // beats the rig's damping (first backward mode zeta 0.0014) and the
    // whirl grows until the run diverges (at t = 0.63 s, measured); on a
    // 5 kg casing ring, 1e7 N/m and 5000 N s/m support (226 Hz, zeta 0.35)
    // the ring's damping dissipates the whirl: a lasting full annular rub.
    let run = |casing: bool| {
        let mut l = case(1.0);
        l.run.solver.run_in = 0.2;
        let mut cfg = RubConfig {
            offset_y: -1e-4,
            ..rub(2.5e-4, 0.1)
        };
        if casing {
            cfg.casing_mass = 5.0;
            cfg.casing_stiffness = 1e7;
            cfg.casing_damping = 5e3;
        }
        l.run.rub = Some(cfg);
        l.revalidate().unwrap();
        run_trace(&l).map(|(_, s, _)| s.rub.unwrap())
    };
    let rigid = run(false);
    assert!(
        rigid
            .as_ref()
            .is_err_and(|e| e.to_string().contains("diverged")),
        "rigid ring: {rigid:?}"
    );
    let held = run(true).unwrap();
    eprintln!("damped casing: {held:?}");
    assert!(held.contact_fraction() > 0.5, "{held:?}");
    // bounded well inside the clearance's scale
    assert!(held.max_penetration < 2e-3, "{held:?}");
}

fn error_of(f: impl FnOnce(&mut LoadedRun)) -> String {
    let mut l = case(0.1);
    f(&mut l);
    l.revalidate().unwrap_err().to_string()
}

#[test]
fn bad_rub_configs_name_their_key() {
    let e = error_of(|l| l.run.rub = Some(rub(-1e-6, 0.2)));
    assert!(
        e.contains("rub.clearance") && e.contains("non-negative"),
        "{e}"
    );
    let e = error_of(|l| {
        l.run.rub = Some(RubConfig {
            disk: "HP fan".into(),
            ..rub(1e-5, 0.2)
        })
    });
    assert!(e.contains("rub.disk") && e.contains("LP turbine"), "{e}");
    let e = error_of(|l| {
        l.run.rub = Some(RubConfig {
            disk: "node:12".into(),
            ..rub(1e-5, 0.2)
        })
    });
    assert!(e.contains("rub.disk"), "{e}");
    let e = error_of(|l| {
        l.run.rub = Some(rub(1e-5, 0.2));
        l.run.solver.method = Method::Modal;
    });
    assert!(e.contains("solver.method") && e.contains("rub"), "{e}");
    let e = error_of(|l| l.run.rub = Some(rub(1e-5, 1.5)));
    assert!(e.contains("rub.friction"), "{e}");
    // 3 kg at 1e-5 s: omega dt = 0.2 at 1.2e9 N/m
    let e = error_of(|l| {
        l.run.rub = Some(RubConfig {
            contact_stiffness: 2e9,
            ..rub(1e-5, 0.2)
        })
    });
    assert!(
        e.contains("rub.contact_stiffness") && e.contains("0.2"),
        "{e}"
    );
    // a moving casing needs a mass, one heavy enough for the lagged force
    let e = error_of(|l| {
        l.run.rub = Some(RubConfig {
            casing_stiffness: 1e7,
            ..rub(1e-5, 0.2)
        })
    });
    assert!(
        e.contains("rub.casing_mass") && e.contains("positive"),
        "{e}"
    );
    // 1e7 N/m at 1e-5 s: omega dt = 0.2 at 0.025 kg
    let e = error_of(|l| {
        l.run.rub = Some(RubConfig {
            casing_mass: 0.01,
            casing_stiffness: 1e7,
            ..rub(1e-5, 0.2)
        })
    });
    assert!(
        e.contains("rub.casing_mass") && e.contains("2.500e-2"),
        "{e}"
    );
    let e = error_of(|l| {
        l.run.rub = Some(RubConfig {
            casing_damping: -1.0,
            ..rub(1e-5, 0.2)
        })
    });
    assert!(e.contains("rub.casing_damping"), "{e}");
    // a disk by node, `auto` resolving to Newmark
    let mut l = case(0.1);
    l.run.solver.method = Method::Auto;
    l.run.rub = Some(RubConfig {
        disk: "node:11".into(),
        ..rub(1e-5, 0.2)
    });
    l.revalidate().unwrap();
    assert_eq!(l.run.method(), Method::Newmark);
    l.run.rub.as_mut().unwrap().enabled = false;
    assert_eq!(l.run.method(), Method::Modal);
}

#[test]
fn a_rub_section_parses_with_its_defaults() {
    let t: RubConfig = toml::from_str("disk = \"LP turbine\"").unwrap();
    assert!(t.enabled);
    assert_eq!(
        (t.clearance, t.contact_stiffness, t.friction, t.radius),
        (1e-4, 1e7, 0.2, 0.1)
    );
    assert_eq!((t.offset_x, t.offset_y), (0.0, 0.0));
    let e = toml::from_str::<RubConfig>("disk = \"x\"\nclearence = 1e-5").unwrap_err();
    assert!(e.to_string().contains("clearence"), "{e}");
}
