//! Unit tests of the chain's pieces on the reference rig.

use super::*;
use crate::config::LoadedRun;
use crate::model::Model;

pub(crate) fn model() -> Model {
    let run = LoadedRun::embedded("paper_case1_normal.toml").expect("embedded run");
    Model::build(&run.rig, run.run.fault.as_ref()).expect("model")
}

#[test]
fn default_setup_validates() {
    let m = model();
    let sp = SpeedProfile::constant(&[4200.0, 5400.0]);
    let acq = Acquisition::new(&DaqConfig::default(), &m, &sp, 1e-5, 1).expect("valid");
    let ch = acq.channels();
    assert_eq!(ch.len(), 7);
    assert_eq!(ch[0].unit, "m");
    assert!((ch[0].lsb - 20.0 / 65536.0).abs() < 1e-15);
    assert!((ch[0].scale - 20.0 / 65536.0 / 7870.0).abs() < 1e-18);
    assert_eq!(ch[4].unit, "m/s^2");
    assert_eq!(ch[5].unit, "V");
    assert!(ch[0].filter_delay > 0.0 && ch[0].filter_delay < 1e-3);
}

const DT: f64 = 1e-5;

/// A noise-free DC-coupled 32-bit device (+-24 V) with `sensors`.
fn clean(sensors: Vec<SensorConfig>) -> DaqConfig {
    DaqConfig {
        noise: false,
        devices: vec![DeviceConfig {
            bits: 32,
            input_range: 24.0,
            coupling: Coupling::Dc,
            ..DeviceConfig::default()
        }],
        sensors,
        ..DaqConfig::default()
    }
}

/// Pushes `steps` steps with `fill` and returns all blocks and events.
fn run(
    acq: &mut Acquisition,
    steps: u64,
    ndof: usize,
    mut fill: impl FnMut(f64, &mut [f64], &mut [f64], &mut [f64]),
) -> (Vec<Block>, Vec<KeyphasorEvent>) {
    let (mut u, mut v, mut a) = (vec![0.0; ndof], vec![0.0; ndof], vec![0.0; ndof]);
    for k in 0..=steps {
        let t = k as f64 * DT;
        fill(t, &mut u, &mut v, &mut a);
        acq.push(t, &u, &v, &a);
    }
    acq.finish()
}

/// (nominal time, value) of channel `ch`.
fn series(acq: &Acquisition, blocks: &[Block], ch: usize) -> Vec<(f64, f64)> {
    let info = &acq.channels()[ch];
    blocks
        .iter()
        .filter(|b| b.channel == ch)
        .flat_map(|b| {
            b.values(info)
                .into_iter()
                .enumerate()
                .map(move |(i, v)| (b.t0 + i as f64 * b.dt, v))
        })
        .collect()
}

fn sensor(name: &str, kind: SensorKind) -> SensorConfig {
    SensorConfig::new(name, kind)
}

#[test]
fn cubic_interpolation_is_exact_for_cubics() {
    let m = model();
    let x13 = m.node_dof(13).expect("node 13");
    let mut cfg = clean(vec![SensorConfig {
        node: Some(13),
        ..sensor("p", SensorKind::Proximity)
    }]);
    cfg.devices[0].anti_alias = AntiAlias::None;
    cfg.devices[0].clock_offset = 0.37 * DT;
    let sp = SpeedProfile::constant(&[0.0, 0.0]);
    let mut acq = Acquisition::new(&cfg, &m, &sp, DT, 1).expect("valid");
    let p = |t: f64| 1e-4 * (1.0 + 50.0 * t - 3000.0 * t * t + 1e5 * t * t * t);
    let (blocks, _) = run(&mut acq, 1000, m.ndof, |t, u, _, _| u[x13] = p(t));
    let s = series(&acq, &blocks, 0);
    assert!(s.len() >= 100);
    // the first sample leans on y(-dt), taken as the settled start value
    for (t, v) in s.into_iter().skip(1) {
        assert!((v - p(t + 0.37 * DT)).abs() < 1e-12, "{t}: {v} vs {}", p(t));
    }
}

#[test]
fn pedestal_kinematics_and_seismic_sensors() {
    let m = model();
    let x13 = m.node_dof(13).expect("node 13");
    let ped = &m.pedestals[0].geometry;
    let (pd, py) = (ped.dof, ped.bearing_height - ped.cg_height);
    let at = |name: &str, kind| SensorConfig {
        angle_deg: 30.0,
        ..sensor(name, kind)
    };
    let cfg = clean(vec![
        SensorConfig {
            node: Some(13),
            mount: Some(Mount::Pedestal),
            gap_voltage: Some(-10.0),
            ..at("rel", SensorKind::Proximity)
        },
        SensorConfig {
            node: Some(13),
            gap_voltage: Some(-10.0),
            ..at("abs", SensorKind::Proximity)
        },
        SensorConfig {
            pedestal: Some(m.pedestals[0].name.clone()),
            highpass_hz: Some(0.0),
            resonance_hz: Some(0.0),
            ..at("acc", SensorKind::Accelerometer)
        },
        SensorConfig {
            pedestal: Some(m.pedestals[0].name.clone()),
            highpass_hz: Some(0.0),
            ..at("vel", SensorKind::Velocity)
        },
    ]);
    let sp = SpeedProfile::constant(&[0.0, 0.0]);
    let mut acq = Acquisition::new(&cfg, &m, &sp, DT, 1).expect("valid");
    let q = [2e-6, 1e-6, 1e-4]; // Zx, Zy, theta
    // constant acceleration: the accelerometer differences the velocity
    let (blocks, _) = run(&mut acq, 2000, m.ndof, |t, u, v, a| {
        u[x13] = 10e-6;
        u[x13 + 1] = -5e-6;
        u[pd..pd + 3].copy_from_slice(&q);
        v[pd..pd + 3].copy_from_slice(&[0.1 + t, 0.2 + 2.0 * t, 1.0 + 10.0 * t]);
        a[pd..pd + 3].copy_from_slice(&[1.0, 2.0, 10.0]);
    });
    let (s, c) = 30f64.to_radians().sin_cos();
    // D moves by (Zx - theta (H - h), Zy)
    let along = |zx: f64, zy: f64, th: f64| c * (zx - th * py) + s * zy;
    let want = [
        c * 10e-6 - s * 5e-6 - along(q[0], q[1], q[2]),
        c * 10e-6 - s * 5e-6,
        along(1.0, 2.0, 10.0),
        along(0.1, 0.2, 1.0),
    ];
    for (ch, w) in want.iter().enumerate() {
        let (t, last) = series(&acq, &blocks, ch).last().copied().expect("samples");
        // the velocity ramps: read it a filter delay earlier
        let w = &if ch == 3 {
            w + along(1.0, 2.0, 10.0) * (t - acq.channels()[ch].filter_delay)
        } else {
            *w
        };
        let tol = 1e-9 * w.abs() + acq.channels()[ch].scale;
        assert!((last - w).abs() < tol, "channel {ch}: {last} vs {w}");
    }
    assert_eq!(
        acq.channels()[0].pedestal.as_deref(),
        Some("inner_roller_pedestal")
    );
}

#[test]
fn runout_turns_with_the_shaft() {
    let m = model();
    let probe = |name: &str, angle: f64| SensorConfig {
        node: Some(13),
        angle_deg: angle,
        gap_voltage: Some(0.0),
        runout: vec![RunoutHarmonic {
            order: 1,
            amplitude: 2e-6,
            phase_deg: 0.0,
        }],
        ..sensor(name, SensorKind::Proximity)
    };
    let cfg = clean(vec![probe("x", 0.0), probe("y", 90.0)]);
    let sp = SpeedProfile::constant(&[4200.0, 5400.0]);
    let mut acq = Acquisition::new(&cfg, &m, &sp, DT, 1).expect("valid");
    let (blocks, _) = run(&mut acq, 50_000, m.ndof, |_, _, _, _| {});
    let w = 4200.0 * PI / 30.0;
    let h = acq.filter_response(0, 70.0);
    let (hm, hp) = (h.0.hypot(h.1), h.1.atan2(h.0));
    for (ch, lag) in [(0, 0.0), (1, PI / 2.0)] {
        // a probe at angle a sees the track's high spot when phi = a
        for (t, v) in series(&acq, &blocks, ch).into_iter().skip(100) {
            let want = 2e-6 * hm * (w * t - lag + hp).cos();
            assert!(
                (v - want).abs() < 1e-12,
                "channel {ch} at {t}: {v} vs {want}"
            );
        }
    }
}

#[test]
fn negative_clock_offset_skips_samples_before_the_start() {
    let m = model();
    let mut cfg = clean(vec![SensorConfig {
        node: Some(13),
        ..sensor("p", SensorKind::Proximity)
    }]);
    cfg.devices[0].clock_offset = -1e-3;
    cfg.devices[0].samples_per_read = 100;
    let sp = SpeedProfile::constant(&[0.0, 0.0]);
    let mut acq = Acquisition::new(&cfg, &m, &sp, DT, 1).expect("valid");
    let (blocks, _) = run(&mut acq, 10_000, m.ndof, |_, _, _, _| {});
    assert_eq!(blocks[0].first_index, 11);
    assert!((blocks[0].t0 - 11.0 / 10240.0).abs() < 1e-15);
    let (last, full) = blocks.split_last().expect("blocks");
    assert!(full.iter().all(|b| b.codes.len() == 100) && last.codes.len() <= 100);
    assert_eq!(blocks[1].first_index, 111);
}

#[test]
fn tachometer_gives_n_pulses_per_revolution() {
    let m = model();
    let cfg = clean(vec![SensorConfig {
        shaft: Some("outer".into()),
        pulses_per_rev: Some(4),
        ..sensor("tach", SensorKind::Tachometer)
    }]);
    let sp = SpeedProfile::constant(&[4200.0, 5400.0]);
    let mut acq = Acquisition::new(&cfg, &m, &sp, DT, 1).expect("valid");
    let (blocks, events) = run(&mut acq, 100_000, m.ndof, |_, _, _, _| {});
    assert!(events.is_empty(), "tachometers emit no keyphasor events");
    let s = series(&acq, &blocks, 0);
    let rising = s
        .windows(2)
        .filter(|w| w[0].1 < 2.5 && w[1].1 >= 2.5)
        .count();
    // 5400 rpm x 4 = 360 pulses/s over 1 s
    assert!((359..=361).contains(&rising), "{rising} rising edges");
    // 50 % duty 0/5 V (the Butterworth rings ~16 % on the edges)
    let mean = s.iter().map(|p| p.1).sum::<f64>() / s.len() as f64;
    assert!((mean - 2.5).abs() < 0.02, "mean {mean}");
    let hi = s.iter().fold(0.0f64, |h, p| h.max(p.1));
    assert!(hi > 5.0 && hi < 6.0, "TTL high {hi}");
}

#[test]
fn reports_the_filter_group_delay() {
    let m = model();
    let sp = SpeedProfile::constant(&[4200.0, 5400.0]);
    let acq = Acquisition::new(&DaqConfig::default(), &m, &sp, DT, 1).expect("valid");
    // 8th-order Butterworth: sum of 1/Q over the sections / (2 pi fc), the
    // bilinear map scaling time near DC by x / tan(x), x = pi fc dt
    let sum: f64 = (0..4)
        .map(|i| 2.0 * (PI * (2 * i + 1) as f64 / 16.0).sin())
        .sum();
    let x = PI * 2560.0 * DT;
    let want = sum / (2.0 * PI * 2560.0) * x / x.tan();
    let got = acq.channels()[0].filter_delay;
    assert!((got / want - 1.0).abs() < 1e-6, "{got} vs {want}");
}

#[test]
fn accelerometer_response_is_in_filter_response_and_delay() {
    let m = model();
    let sp = SpeedProfile::constant(&[4200.0, 5400.0]);
    let acq = Acquisition::new(&DaqConfig::default(), &m, &sp, DT, 1).expect("valid");
    let (prox, acc) = (0, 4);
    assert!(
        acq.channels()[acc]
            .filter
            .contains("mounted resonance 25000 Hz")
    );
    let mag = |ch: usize, f: f64| {
        let h = acq.filter_response(ch, f);
        h.0.hypot(h.1)
    };
    // at the 0.5 Hz high-pass corner: -3 dB more than the probe
    let r = mag(acc, 0.5) / mag(prox, 0.5);
    assert!((r - 0.5f64.sqrt()).abs() < 1e-3, "0.5 Hz: {r}");
    // in band: the resonance's (1 - (f / fr)^2)^-1 and the box-car
    let r = mag(acc, 1000.0) / mag(prox, 1000.0);
    let want = 1.0 / (1.0 - (1000.0f64 / 25_000.0).powi(2));
    assert!((r / want - 1.0).abs() < 1e-3, "1 kHz: {r} vs {want}");
    // the box-car adds dt / 2, the resonance 1 / (2 pi fr Q), scaled near
    // DC by the bilinear map's x / tan(x), x = pi fr dt
    let extra = acq.channels()[acc].filter_delay - acq.channels()[prox].filter_delay;
    let x = PI * 25_000.0 * DT;
    let want = 0.5 * DT + 1.0 / (2.0 * PI * 25_000.0 * 20.0) * x / x.tan();
    assert!((extra / want - 1.0).abs() < 1e-2, "{extra} vs {want}");
}

#[test]
fn sensor_response_errors_name_the_key() {
    let m = model();
    let sp = SpeedProfile::constant(&[4200.0, 5400.0]);
    let acc = |f: fn(&mut SensorConfig)| {
        let mut s = SensorConfig {
            pedestal: Some(m.pedestals[0].name.clone()),
            ..sensor("acc", SensorKind::Accelerometer)
        };
        f(&mut s);
        clean(vec![s])
    };
    let cases: [(DaqConfig, &str); 4] = [
        (
            acc(|s| s.resonance_hz = Some(60_000.0)),
            "daq.sensors[0].resonance_hz",
        ),
        (
            acc(|s| s.highpass_order = Some(3)),
            "daq.sensors[0].highpass_order",
        ),
        (
            acc(|s| s.resonance_q = Some(-1.0)),
            "daq.sensors[0].resonance_q",
        ),
        (
            clean(vec![SensorConfig {
                node: Some(13),
                highpass_hz: Some(1.0),
                ..sensor("p", SensorKind::Proximity)
            }]),
            "daq.sensors[0].highpass_hz",
        ),
    ];
    for (cfg, key) in cases {
        let e = Acquisition::new(&cfg, &m, &sp, DT, 1)
            .expect_err(key)
            .to_string();
        assert!(e.starts_with(key), "{e}");
    }
}

#[test]
fn sensors_on_the_axes_read_one_direction_exactly() {
    for (a, want) in [
        (0.0, (0.0, 1.0)),
        (90.0, (1.0, 0.0)),
        (180.0, (0.0, -1.0)),
        (-90.0, (-1.0, 0.0)),
        (450.0, (1.0, 0.0)),
    ] {
        assert_eq!(super::build::sin_cos_deg(a), want, "{a} deg");
    }
    let (s, c) = super::build::sin_cos_deg(30.0);
    assert!((s - 0.5).abs() < 1e-15 && (c - 0.75f64.sqrt()).abs() < 1e-15);
    // the default accelerometer (pedestal, 90 deg) reads Zy's velocity
    // only; a 90 deg probe (on the foundation) the node's y only
    let m = model();
    let sp = SpeedProfile::constant(&[4200.0, 5400.0]);
    let acq = Acquisition::new(&DaqConfig::default(), &m, &sp, 1e-5, 1).expect("valid");
    let zy = m.pedestals[0].geometry.dof + 1;
    assert_eq!(acq.state_dofs().v, vec![zy]);
    let i = acq
        .channels()
        .iter()
        .position(|c| c.name == "prox13y")
        .expect("prox13y");
    let y = &acq.channels[i];
    let node13 = m.nodes.iter().find(|n| n.id == 13).expect("node 13").dof;
    let dofs: Vec<usize> = y.grad[..y.ngrad].iter().map(|g| g.0).collect();
    assert_eq!(dofs, vec![node13 + 1]);
}
