//! Filtered vectors and the Bode critical speeds of `rotordaq analyze`
//! against the model (issue 16): the 1X phase a probe's channel gives,
//! with the stated filter delay removed, is the phase of the simulated
//! displacement (the ground truth, which has no delay) within 2 degrees;
//! the critical speeds the shipped slow run-up shows in its Bode plots and
//! its cascades are the Campbell diagram's within 2 %.

use rotordaq::analysis::vectors::{VectorOptions, block_revs_for, filtered_vectors, wrap_deg};
use rotordaq::config::{LoadedRun, Method};
use rotordaq::model::Model;
use rotordaq::pipeline::{PipelineOptions, simulate_to_mcap};
use rotordaq::recording::Recording;
use rotordaq::report::cascade::{full_cascade, min_line_gap, order_peak, rpm_cascade};
use rotordaq::report::waterfall::speed_history;
use rotordaq::report::{AnalyzeOptions, analyze};
use rotordaq::solver::modal::{CampbellSweep, campbell_criticals};
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotordaq-vec-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Paper case 1, normal: the probes' 1X1 and 1X2 vectors against the
/// ground truth's at nodes 13 and 14, through the same keyphasor events,
/// wherever the line is 0.1 um or more (the outer shaft's 1X at node 13 is
/// 5 nm, below the ADC step of 0.04 um). The probe
/// at angle a reads `x cos a + y sin a`; its anti-alias filter delays it by
/// 318 us (8.0 deg of 1X1 at 4200 rpm, 10.3 deg of 1X2), which the report
/// removes with the delay the log's `daq` metadata states.
#[test]
fn probe_phase_is_the_simulated_phase_once_the_filter_delay_is_removed() {
    let mut l = LoadedRun::embedded("paper_case1_normal.toml").unwrap();
    l.run.solver.duration = 3.0;
    l.run.solver.method = Method::Modal;
    l.revalidate().unwrap();
    let out = tmp("normal.mcap");
    simulate_to_mcap(&l, &out, &PipelineOptions::default()).unwrap();
    let rec = Recording::open(&out).unwrap();
    let report = analyze(&rec, &AnalyzeOptions::default()).unwrap();
    // the truth at nodes 13 and 14, 10 kS/s
    let nodes = rec.truth_series("/truth/nodes").unwrap().unwrap();
    let series = |node: u32, axis: &str| -> Vec<f64> {
        nodes
            .signal(&format!("{node}.{axis}"))
            .unwrap()
            .values
            .clone()
    };
    let t0 = nodes.time[0];
    let fs = 1.0 / (nodes.time[1] - t0);
    let mut checked = 0;
    for (shaft, other) in [("inner", "outer"), ("outer", "inner")] {
        let mut kp: Vec<f64> = rec.keyphasor_events()[shaft]
            .iter()
            .map(|e| e.at())
            .collect();
        kp.sort_by(f64::total_cmp);
        let speed = |s: &str| {
            report
                .speeds
                .shafts
                .iter()
                .find(|x| x.name == s)
                .unwrap()
                .rpm
        };
        let (block_revs, _) = block_revs_for(&[speed(other) / speed(shaft)]);
        let o = VectorOptions {
            block_revs,
            ..VectorOptions::default()
        };
        for (ch, node, angle) in [
            ("prox13x", 13, 0f64),
            ("prox13y", 13, 90.0),
            ("prox14x", 14, 0.0),
            ("prox14y", 14, 90.0),
        ] {
            let (c, s) = (angle.to_radians().cos(), angle.to_radians().sin());
            let truth: Vec<f64> = series(node, "x")
                .iter()
                .zip(&series(node, "y"))
                .map(|(x, y)| c * x + s * y)
                .collect();
            let tv = filtered_vectors(&truth, fs, t0, &kp, 0.0, &o).unwrap();
            let (ta, tp, _) = rotordaq::analysis::vectors::mean_vector(&tv[0].points).unwrap();
            if ta < 1e-7 {
                continue;
            }
            let v = report
                .vectors
                .iter()
                .find(|v| v.channel == ch && v.shaft == shaft && v.n == 1)
                .unwrap();
            assert_eq!(v.delay_source, "daq metadata");
            assert!((v.delay_s - 318e-6).abs() < 5e-6, "{}", v.delay_s);
            let dp = wrap_deg(v.phase_deg - tp + 180.0) - 180.0;
            eprintln!(
                "{ch} 1X {shaft}: probe {:.4e} m at {:.2} deg, truth {ta:.4e} m at {tp:.2} deg \
                 (difference {dp:.2} deg, delay {:.1} us removed)",
                v.amplitude,
                v.phase_deg,
                v.delay_s * 1e6
            );
            assert!(dp.abs() < 2.0, "{ch} {shaft}: {dp} deg");
            assert!((v.amplitude / ta - 1.0).abs() < 0.01, "{ch} {shaft}");
            // without the delay removed, the phase is off by n Omega delay
            let lag = (360.0 * speed(shaft) / 60.0 * v.delay_s).abs();
            assert!(lag > 7.0, "{lag}");
            checked += 1;
        }
    }
    assert!(checked >= 5, "{checked} lines of 0.1 um or more");
    let _ = std::fs::remove_file(&out);
}

/// The shipped slow run-up (`configs/paper_case1_runup_normal.toml`,
/// 110 rpm/s): every probe's 1X Bode plot of each shaft shows one critical
/// speed between the run's limits, within 2 % of where that shaft's 1X
/// line crosses the Campbell diagram's forward branch, and with the phase
/// lag growing through it by 60 to 140 deg across the half-power band (90
/// for one mode).
#[test]
fn runup_bode_critical_speeds_agree_with_the_campbell_diagram() {
    let l = LoadedRun::embedded("paper_case1_runup_normal.toml").unwrap();
    let rpms: Vec<f64> = (0..=40).map(|i| 1800.0 + 40.0 * i as f64).collect();
    let model = Model::build(&l.rig, l.run.fault.as_ref()).unwrap();
    let sweep = CampbellSweep::new(&model, &l.run, "inner", &rpms, 6).unwrap();
    let ratio = l.run.speeds["outer"] / l.run.speeds["inner"];
    let inner = campbell_criticals(&sweep.points, 1.0, 1.0);
    let outer = campbell_criticals(&sweep.points, ratio, 1.0);
    assert_eq!((inner.len(), outer.len()), (1, 1), "{inner:?} {outer:?}");
    let want = [
        ("inner", inner[0].swept_rpm),
        ("outer", outer[0].exciting_rpm),
    ];
    let out = tmp("runup.mcap");
    let opts = PipelineOptions {
        truth: false,
        ..PipelineOptions::default()
    };
    simulate_to_mcap(&l, &out, &opts).unwrap();
    let rec = Recording::open(&out).unwrap();
    let report = analyze(&rec, &AnalyzeOptions::default()).unwrap();
    let mut checked = 0;
    for v in report
        .vectors
        .iter()
        .filter(|v| v.n == 1 && v.channel.starts_with("prox"))
    {
        let &(_, w) = want.iter().find(|(s, _)| *s == v.shaft).unwrap();
        assert!(rotordaq::report::vectors::is_transient(v), "{}", v.channel);
        assert_eq!(
            v.criticals.len(),
            1,
            "{} {}: {:?}",
            v.channel,
            v.order,
            v.criticals
        );
        let c = &v.criticals[0];
        eprintln!(
            "{} {}: Bode {:.0} rpm, Campbell {w:.0} rpm ({:+.2} %), AF {:.1}, phase {:.0} deg",
            v.channel,
            v.order,
            c.rpm,
            100.0 * (c.rpm / w - 1.0),
            c.amplification_factor,
            c.phase_change_deg
        );
        assert!(
            (c.rpm / w - 1.0).abs() < 0.02,
            "{} {}: {c:?} vs {w}",
            v.channel,
            v.order
        );
        assert!(
            (60.0..140.0).contains(&c.phase_change_deg),
            "{} {}: {c:?}",
            v.channel,
            v.order
        );
        checked += 1;
    }
    assert_eq!(checked, 8, "4 probes x 2 shafts");
    // the report makes the same comparison from the log's own rig and run
    let m = report.model_criticals.as_ref().expect("a simulated run-up");
    for (shaft, w) in want {
        let p = m.predicted.iter().find(|p| p.shaft == shaft).unwrap();
        assert!((p.rpm / w - 1.0).abs() < 2e-3, "{shaft}: {} vs {w}", p.rpm);
    }
    assert!(m.comparisons.len() >= 8, "{:?}", m.comparisons);
    assert!(
        m.comparisons.iter().all(|c| c.deviation_pct.abs() < 2.0),
        "{:?}",
        m.comparisons
    );
    // The cascade: each probe's 1X line of each shaft peaks (in its own
    // shaft's rpm) within 2 % of the same Campbell crossing.
    let hist = |shaft: &str| -> Vec<(f64, f64)> {
        speed_history(&rec, shaft).into_iter().skip(1).collect()
    };
    let (hi, ho) = (hist("inner"), hist("outer"));
    let gap = min_line_gap(&[&hi, &ho]);
    for ch in ["prox13x", "prox13y", "prox14x", "prox14y"] {
        let rows = rpm_cascade(&rec, ch, &hi, 250.0, gap).unwrap();
        assert!(rows.len() >= 12, "{ch}: {} rows", rows.len());
        for (shaft, own, other, w) in [
            ("inner", &hi, &ho, want[0].1),
            ("outer", &ho, &hi, want[1].1),
        ] {
            let p = order_peak(&rows, own, 1.0, &[other.as_slice()])
                .unwrap_or_else(|| panic!("{ch} 1X {shaft}: no cascade peak"));
            eprintln!(
                "{ch} 1X {shaft}: cascade {:.0} rpm, Campbell {w:.0} rpm ({:+.2} %)",
                p.shaft_rpm,
                100.0 * (p.shaft_rpm / w - 1.0)
            );
            assert!(
                (p.shaft_rpm / w - 1.0).abs() < 0.02,
                "{ch} {shaft}: {p:?} vs {w}"
            );
        }
    }
    // The full-spectrum cascade: unbalance whirls forward, so in every row
    // the inner rotor's +1X circle is larger than its -1X one at node 13.
    let pair = report
        .orbits
        .iter()
        .find(|o| o.x_channel == "prox13x")
        .unwrap();
    let rows = full_cascade(&rec, pair, &hi, 250.0, gap).unwrap();
    assert!(rows.len() >= 12);
    for r in &rows {
        let f = r.rpm / 60.0;
        let at = |g: f64| {
            r.freqs
                .iter()
                .zip(&r.amplitude)
                .filter(|(x, _)| (**x - g).abs() < 3.0)
                .map(|(_, a)| *a)
                .fold(0.0f64, f64::max)
        };
        assert!(
            at(f) > 3.0 * at(-f),
            "{:.0} rpm: +1X {} -1X {}",
            r.rpm,
            at(f),
            at(-f)
        );
    }
    let _ = std::fs::remove_file(&out);
}
