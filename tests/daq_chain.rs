//! The acquisition chain end to end, fed synthetic states on the reference
//! rig's model: transfer function, quantization, saturation, multiplexing,
//! clocks, aliasing, keyphasors, noise and determinism, and config errors.
//! Expected responses are computed here from the analog prototypes, not from
//! the chain's biquads.

use rotordaq::config::LoadedRun;
use rotordaq::daq::{
    Acquisition, AntiAlias, ChannelInfo, Coupling, DaqConfig, DeviceConfig, KeyphasorEvent,
    Sampling, SensorConfig, SensorKind,
};
use rotordaq::model::Model;
use rotordaq::solver::SpeedProfile;
use rotordaq::solver::excitation::ShaftSpeed;
use std::f64::consts::PI;

const DT: f64 = 1e-5;

fn model() -> Model {
    let run = LoadedRun::embedded("paper_case1_normal.toml").expect("embedded run");
    Model::build(&run.rig, run.run.fault.as_ref()).expect("model")
}

fn speeds() -> SpeedProfile {
    SpeedProfile::constant(&[4200.0, 5400.0])
}

/// A proximity probe on `node` at `angle` deg.
fn prox(name: &str, node: u32, angle: f64) -> SensorConfig {
    SensorConfig {
        node: Some(node),
        angle_deg: angle,
        ..SensorConfig::new(name, SensorKind::Proximity)
    }
}

/// One noise-free, DC-coupled, 32-bit device with the given sensors (gap
/// voltage 0 so the signal is centred in the range).
fn clean(sensors: Vec<SensorConfig>) -> DaqConfig {
    DaqConfig {
        noise: false,
        devices: vec![DeviceConfig {
            bits: 32,
            coupling: Coupling::Dc,
            ..DeviceConfig::default()
        }],
        sensors: sensors
            .into_iter()
            .map(|s| SensorConfig {
                gap_voltage: Some(0.0),
                ..s
            })
            .collect(),
        ..DaqConfig::default()
    }
}

/// Samples of one channel, concatenated over its blocks.
#[derive(Default)]
struct Record {
    t: Vec<f64>,
    codes: Vec<i32>,
    values: Vec<f64>,
    volts: Vec<f64>,
}

/// Pushes `duration` s of states with `fill(t, u, v, a)` and collects every
/// channel (checking that blocks are contiguous and sized as configured).
fn run(
    acq: Acquisition,
    duration: f64,
    mut fill: impl FnMut(f64, &mut [f64], &mut [f64], &mut [f64]),
) -> (Acquisition, Vec<Record>, Vec<KeyphasorEvent>) {
    let mut acq = acq.with_analog_monitor();
    let n = model().ndof;
    let (mut u, mut v, mut a) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut recs: Vec<Record> = acq.channels().iter().map(|_| Record::default()).collect();
    let mut events = Vec::new();
    let steps = (duration / DT).round() as u64;
    let mut collect = |acq: &Acquisition, blocks: Vec<rotordaq::daq::Block>| {
        for b in blocks {
            let info = &acq.channels()[b.channel];
            let r = &mut recs[b.channel];
            assert_eq!(b.first_index, r.t.len() as u64, "contiguous blocks");
            assert!(b.codes.len() <= info.samples_per_read);
            for (i, &c) in b.codes.iter().enumerate() {
                r.t.push(b.t0 + i as f64 * b.dt);
                r.codes.push(c);
            }
            r.values.extend(b.values(info));
            r.volts.extend(&b.volts);
        }
    };
    for k in 0..=steps {
        let t = k as f64 * DT;
        fill(t, &mut u, &mut v, &mut a);
        acq.push(t, &u, &v, &a);
        if k % 5000 == 0 {
            let (b, e) = acq.drain();
            collect(&acq, b);
            events.extend(e);
        }
    }
    let (b, e) = acq.finish();
    collect(&acq, b);
    events.extend(e);
    (acq, recs, events)
}

/// Least-squares fit of `c + a sin(w t) + b cos(w t)` to the samples with
/// t >= t_min; returns (amplitude, phase) of `A sin(w t + phase)`.
fn fit(t: &[f64], x: &[f64], f: f64, t_min: f64) -> (f64, f64) {
    let w = 2.0 * PI * f;
    let mut m = [[0.0; 3]; 3];
    let mut r = [0.0; 3];
    for (&ti, &xi) in t.iter().zip(x) {
        if ti < t_min {
            continue;
        }
        let b = [1.0, (w * ti).sin(), (w * ti).cos()];
        for i in 0..3 {
            r[i] += b[i] * xi;
            for j in 0..3 {
                m[i][j] += b[i] * b[j];
            }
        }
    }
    let s = solve3(m, r);
    (s[1].hypot(s[2]), s[2].atan2(s[1]))
}

fn solve3(mut m: [[f64; 3]; 3], mut r: [f64; 3]) -> [f64; 3] {
    for c in 0..3 {
        let p = (c..3)
            .max_by(|&i, &j| m[i][c].abs().total_cmp(&m[j][c].abs()))
            .unwrap_or(c);
        m.swap(c, p);
        r.swap(c, p);
        for i in c + 1..3 {
            let f = m[i][c] / m[c][c];
            for j in c..3 {
                m[i][j] -= f * m[c][j];
            }
            r[i] -= f * r[c];
        }
    }
    let mut x = [0.0; 3];
    for i in (0..3).rev() {
        x[i] = (r[i] - (i + 1..3).map(|j| m[i][j] * x[j]).sum::<f64>()) / m[i][i];
    }
    x
}

type C = (f64, f64);
fn cmul(a: C, b: C) -> C {
    (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0)
}
fn cdiv(a: C, b: C) -> C {
    let d = b.0 * b.0 + b.1 * b.1;
    ((a.0 * b.0 + a.1 * b.1) / d, (a.1 * b.0 - a.0 * b.1) / d)
}

/// Digital Butterworth response at f: the analog prototype `prod -p_k / (s -
/// p_k)` (poles on the unit circle) at the bilinear-warped frequency
/// `s = j tan(pi f dt) / tan(pi fc dt)`.
fn butterworth(order: u32, fc: f64, f: f64) -> C {
    let s = (0.0, (PI * f * DT).tan() / (PI * fc * DT).tan());
    let n = order as f64;
    (0..order).fold((1.0, 0.0), |h, k| {
        let a = PI * (2.0 * k as f64 + n + 1.0) / (2.0 * n);
        let p = (a.cos(), a.sin());
        cmul(h, cdiv((-p.0, -p.1), (s.0 - p.0, s.1 - p.1)))
    })
}

/// Digital first-order high-pass (AC coupling) at f.
fn highpass(fc: f64, f: f64) -> C {
    let s = (0.0, (PI * f * DT).tan() / (PI * fc * DT).tan());
    cdiv(s, (s.0 + 1.0, s.1))
}

fn mag_phase(h: C) -> (f64, f64) {
    (h.0.hypot(h.1), h.1.atan2(h.0))
}

fn wrap(x: f64) -> f64 {
    (x + PI).rem_euclid(2.0 * PI) - PI
}

fn node_x(m: &Model, node: u32) -> usize {
    m.node_dof(node).expect("node")
}

#[test]
fn sine_through_the_chain_matches_the_transfer_function() {
    let m = model();
    let x13 = node_x(&m, 13);
    let amp = 1e-4; // m
    // DC-coupled device, default Butterworth (order 8, corner 0.25 fs)
    let cfg = clean(vec![prox("p", 13, 0.0)]);
    let acq = Acquisition::new(&cfg, &m, &speeds(), DT, 1).expect("valid");
    let f = 500.0;
    let (acq, recs, _) = run(acq, 0.5, |t, u, _, _| {
        u[x13] = amp * (2.0 * PI * f * t).sin()
    });
    let info = &acq.channels()[0];
    let (hm, hp) = mag_phase(butterworth(8, 2560.0, f));
    let (a, p) = fit(&recs[0].t, &recs[0].values, f, 0.05);
    let volts: Vec<f64> = recs[0].codes.iter().map(|&c| c as f64 * info.lsb).collect();
    let (av, _) = fit(&recs[0].t, &volts, f, 0.05);
    println!(
        "500 Hz, DC: |H| {hm:.9} measured {:.9}; phase {hp:.9} measured {p:.9} rad",
        a / amp
    );
    assert!((a / (amp * hm) - 1.0).abs() < 1e-7);
    assert!(
        (av / (7870.0 * amp * hm) - 1.0).abs() < 1e-7,
        "sensitivity 7.87 V/mm"
    );
    assert!(wrap(p - hp).abs() < 1e-8);
    // the chain's own response agrees with the independent one
    let (cm, cp) = mag_phase(acq.filter_response(0, f));
    assert!((cm / hm - 1.0).abs() < 1e-9 && wrap(cp - hp).abs() < 1e-9);

    // AC coupling at 1 Hz, 3 Hz tone: high-pass lead plus Butterworth lag
    let mut cfg = clean(vec![prox("p", 13, 0.0)]);
    cfg.devices[0].coupling = Coupling::Ac;
    cfg.devices[0].ac_corner_hz = 1.0;
    let acq = Acquisition::new(&cfg, &m, &speeds(), DT, 1).expect("valid");
    let f = 3.0;
    let (_, recs, _) = run(acq, 4.0, |t, u, _, _| {
        u[x13] = amp * (2.0 * PI * f * t).sin()
    });
    let (hm, hp) = mag_phase(cmul(highpass(1.0, f), butterworth(8, 2560.0, f)));
    let (a, p) = fit(&recs[0].t, &recs[0].values, f, 2.0);
    println!(
        "3 Hz, AC 1 Hz: |H| {hm:.9} measured {:.9}; phase {hp:.9} measured {p:.9} rad",
        a / amp
    );
    assert!((a / (amp * hm) - 1.0).abs() < 1e-6);
    assert!(wrap(p - hp).abs() < 1e-7);
}

#[test]
fn quantization_error_stays_within_half_an_lsb() {
    let m = model();
    let x13 = node_x(&m, 13);
    // the default 16-bit +-10 V AC-coupled device, noise off
    let cfg = DaqConfig {
        noise: false,
        sensors: vec![prox("p", 13, 0.0)],
        ..DaqConfig::default()
    };
    let acq = Acquisition::new(&cfg, &m, &speeds(), DT, 1).expect("valid");
    let (acq, recs, _) = run(acq, 1.0, |t, u, _, _| {
        u[x13] = 5e-4 * (2.0 * PI * 97.0 * t).sin() + 2e-4 * (2.0 * PI * 1234.0 * t).sin()
    });
    let lsb = acq.channels()[0].lsb;
    let r = &recs[0];
    assert_eq!(r.codes.len(), r.volts.len());
    assert!(r.codes.len() >= 10239);
    let errs: Vec<f64> = r
        .codes
        .iter()
        .zip(&r.volts)
        .map(|(&c, &v)| c as f64 * lsb - v)
        .collect();
    let max = errs.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    println!(
        "quantization: max |e| = {:.4} lsb, rms = {:.4} lsb (uniform: 0.2887)",
        max / lsb,
        rms / lsb
    );
    assert!(max <= 0.5 * lsb * (1.0 + 1e-9));
    assert!((rms / lsb / (1.0 / 12f64.sqrt()) - 1.0).abs() < 0.05);
    assert_eq!(acq.clipped_counts(), vec![0]);
}

#[test]
fn saturation_clips_and_is_counted() {
    let m = model();
    let x13 = node_x(&m, 13);
    // (a) the probe's linear range (+-1 mm about the gap) saturates a 1.5 mm
    // swing; a DC-coupled +-24 V input sees the whole -10 V +- 7.87 V
    let cfg = DaqConfig {
        noise: false,
        devices: vec![DeviceConfig {
            coupling: Coupling::Dc,
            input_range: 24.0,
            bits: 24,
            ..DeviceConfig::default()
        }],
        sensors: vec![prox("p", 13, 0.0)],
        ..DaqConfig::default()
    };
    let acq = Acquisition::new(&cfg, &m, &speeds(), DT, 1).expect("valid");
    let (acq, recs, _) = run(acq, 0.5, |t, u, _, _| {
        u[x13] = 1.5e-3 * (2.0 * PI * 50.0 * t).sin()
    });
    let (lo, hi) = recs[0]
        .values
        .iter()
        .fold((f64::MAX, f64::MIN), |(l, h), &v| (l.min(v), h.max(v)));
    println!("probe saturation: values within [{lo:.4e}, {hi:.4e}] m for a 1.5 mm swing");
    assert!(hi > 0.99e-3 && hi < 1.02e-3 && lo < -0.99e-3 && lo > -1.02e-3);
    assert_eq!(
        acq.clipped_counts(),
        vec![0],
        "the ADC itself does not clip"
    );

    // (b) the ADC: +-1 V range, 0.25 mm = 1.97 V amplitude
    let cfg = DaqConfig {
        noise: false,
        devices: vec![DeviceConfig {
            input_range: 1.0,
            ..DeviceConfig::default()
        }],
        sensors: vec![prox("p", 13, 0.0)],
        ..DaqConfig::default()
    };
    let acq = Acquisition::new(&cfg, &m, &speeds(), DT, 1).expect("valid");
    let (acq, recs, _) = run(acq, 1.0, |t, u, _, _| {
        u[x13] = 2.5e-4 * (2.0 * PI * 50.0 * t).sin()
    });
    let r = &recs[0];
    let lsb = acq.channels()[0].lsb;
    let expected = r
        .volts
        .iter()
        .filter(|&&v| (v / lsb).round() > 32767.0 || (v / lsb).round() < -32768.0)
        .count() as u64;
    let clipped = acq.clipped_counts()[0];
    let rail = r
        .codes
        .iter()
        .filter(|&&c| c == 32767 || c == -32768)
        .count() as u64;
    let ratio: f64 = 7870.0 * 2.5e-4;
    let predicted = 1.0 - 2.0 / PI * (1.0 / ratio).asin();
    let fraction = clipped as f64 / r.codes.len() as f64;
    println!(
        "ADC clipping: {clipped} of {} samples ({fraction:.4}; sine predicts {predicted:.4})",
        r.codes.len()
    );
    assert!(clipped > 0);
    assert_eq!(clipped, expected);
    assert_eq!(rail, clipped);
    assert!((fraction - predicted).abs() < 0.005);
}

#[test]
fn multiplexed_delay_is_a_phase_shift() {
    let m = model();
    let x13 = node_x(&m, 13);
    let delay = 20e-6;
    let mut cfg = clean(vec![prox("a", 13, 0.0), prox("b", 13, 0.0)]);
    cfg.devices[0].sampling = Sampling::Multiplexed {
        inter_channel_delay: delay,
    };
    let acq = Acquisition::new(&cfg, &m, &speeds(), DT, 1).expect("valid");
    assert_eq!(acq.channels()[1].sample_delay, delay);
    let f = 500.0;
    let (_, recs, _) = run(acq, 0.5, |t, u, _, _| {
        u[x13] = 1e-4 * (2.0 * PI * f * t).sin()
    });
    let (_, p0) = fit(&recs[0].t, &recs[0].values, f, 0.05);
    let (_, p1) = fit(&recs[1].t, &recs[1].values, f, 0.05);
    let want = 2.0 * PI * f * delay;
    println!(
        "multiplexed: phase shift {:.9} rad, 2 pi f delay = {want:.9}",
        p1 - p0
    );
    assert!(wrap(p1 - p0 - want).abs() < 1e-7);
}

#[test]
fn clock_offset_and_drift_move_the_sampling_instants() {
    let m = model();
    let x13 = node_x(&m, 13);
    let (off, ppm) = (37e-6, 100.0);
    let mut cfg = clean(vec![prox("p", 13, 0.0)]);
    cfg.devices[0].clock_offset = off;
    cfg.devices[0].clock_drift_ppm = ppm;
    let acq = Acquisition::new(&cfg, &m, &speeds(), DT, 1).expect("valid");
    let (f, amp) = (200.0, 1e-4);
    let (_, recs, _) = run(acq, 1.0, |t, u, _, _| {
        u[x13] = amp * (2.0 * PI * f * t).sin()
    });
    let (hm, hp) = mag_phase(butterworth(8, 2560.0, f));
    let r = &recs[0];
    let mut worst = 0.0f64;
    for (&tk, &x) in r.t.iter().zip(&r.values) {
        if tk < 0.05 {
            continue;
        }
        let t_true = tk * (1.0 + ppm * 1e-6) + off;
        let want = amp * hm * (2.0 * PI * f * t_true + hp).sin();
        worst = worst.max((x - want).abs());
    }
    println!(
        "clock offset + drift: worst deviation {:.3e} of the amplitude",
        worst / amp
    );
    assert!(worst < 1e-6 * amp);
}

#[test]
fn tone_above_nyquist_is_attenuated() {
    let m = model();
    let x13 = node_x(&m, 13);
    let fs = 10240.0;
    let amp = 5e-4;
    // default Butterworth (order 8 at 0.25 fs): images fs - f of in-band
    // tones f <= 0.2 fs are >= 80 dB down
    for f0 in [500.0, 1000.0, 2048.0] {
        let fin = fs - f0;
        let acq = Acquisition::new(&clean(vec![prox("p", 13, 0.0)]), &m, &speeds(), DT, 1)
            .expect("valid");
        let (_, recs, _) = run(acq, 0.25, |t, u, _, _| {
            u[x13] = amp * (2.0 * PI * fin * t).sin()
        });
        let (a, _) = fit(&recs[0].t, &recs[0].values, f0, 0.02);
        let att = -20.0 * (a / amp).log10();
        let want = -20.0 * mag_phase(butterworth(8, 2560.0, fin)).0.log10();
        println!("alias of {fin} Hz at {f0} Hz: {att:.2} dB down (filter {want:.2} dB)");
        assert!(att >= 80.0);
        assert!((att - want).abs() < 0.2);
    }
    // ideal delta-sigma: flat and zero-phase to 0.45 fs, >= 99 dB from 0.55 fs
    let mut cfg = clean(vec![prox("p", 13, 0.0)]);
    cfg.devices[0].anti_alias = AntiAlias::IdealDeltaSigma;
    for (fin, f0) in [
        (0.4 * fs, 0.4 * fs),
        (0.55 * fs, 0.45 * fs),
        (0.7 * fs, 0.3 * fs),
    ] {
        let acq = Acquisition::new(&cfg, &m, &speeds(), DT, 1).expect("valid");
        let (_, recs, _) = run(acq, 0.25, |t, u, _, _| {
            u[x13] = amp * (2.0 * PI * fin * t).sin()
        });
        let (a, p) = fit(&recs[0].t, &recs[0].values, f0, 0.02);
        let db = 20.0 * (a / amp).log10();
        println!("delta-sigma: {fin} Hz in, {f0} Hz out: {db:.2} dB, phase {p:.2e} rad");
        if fin == f0 {
            assert!((a / amp - 1.0).abs() < 1e-4 && p.abs() < 1e-4);
        } else {
            assert!(db <= -99.0);
        }
    }
}

#[test]
fn keyphasor_marks_each_revolution() {
    let m = model();
    let cfg = DaqConfig {
        noise: false,
        ..DaqConfig::default()
    };
    let acq = Acquisition::new(&cfg, &m, &speeds(), DT, 1).expect("valid");
    let (acq, recs, events) = run(acq, 1.0, |_, _, _, _| {});
    for (shaft, rpm, ch) in [("inner", 4200.0, 5usize), ("outer", 5400.0, 6usize)] {
        let w: f64 = rpm * 2.0 * PI / 60.0;
        let ev: Vec<&KeyphasorEvent> = events.iter().filter(|e| e.shaft == shaft).collect();
        // default probe at 90 deg, notch at 0 deg: phi = pi/2 + 2 pi k
        let n = ((w * 1.0 - PI / 2.0) / (2.0 * PI)).floor() as usize + 1;
        assert_eq!(ev.len(), n, "{shaft}: one event per revolution");
        let mut worst_t = 0.0f64;
        let mut worst_rpm = 0.0f64;
        for (k, e) in ev.iter().enumerate() {
            assert_eq!(e.revolution, k as u64);
            worst_t = worst_t.max((e.t - (PI / 2.0 + 2.0 * PI * k as f64) / w).abs());
            worst_rpm = worst_rpm.max((e.speed_rpm - rpm).abs());
        }
        println!(
            "{shaft}: {} events, worst time error {worst_t:.2e} s, speed {worst_rpm:.2e} rpm",
            ev.len()
        );
        assert!(worst_t < 1e-12 && worst_rpm < 1e-6);
        // the analog notch: its minimum follows each event by the filter delay
        let info = &acq.channels()[ch];
        let r = &recs[ch];
        let fs = info.sample_rate;
        for e in &ev[1..ev.len() - 1] {
            let (mut best, mut tmin) = (f64::MAX, 0.0);
            for (&t, &v) in r.t.iter().zip(&r.values) {
                if (t - e.t).abs() < 2e-3 && v < best {
                    best = v;
                    tmin = t;
                }
            }
            assert!(
                (tmin - e.t - info.filter_delay).abs() <= 1.0 / fs,
                "{shaft} pulse at {tmin}"
            );
            assert!(best < -6.0, "a saturated 1 mm notch, about -7.9 V: {best}");
        }
    }

    // another mounting: probe at 45 deg, notch at 30 deg: phi = 15 deg; a
    // speed ramp: the events sit where the exact angle says, speeds are
    // 60 / period
    let mut kp = SensorConfig::new("kp", SensorKind::Keyphasor);
    kp.shaft = Some("inner".into());
    kp.angle_deg = 45.0;
    kp.notch_angle_deg = Some(30.0);
    let cfg = DaqConfig {
        noise: false,
        sensors: vec![kp],
        ..DaqConfig::default()
    };
    let ramp = ShaftSpeed {
        omega0: 2000.0 * PI / 30.0,
        ramps: vec![(0.1, 0.6, 6000.0 * PI / 30.0)],
    };
    let sp = SpeedProfile {
        shafts: vec![ramp.clone(), ShaftSpeed::constant_rpm(5400.0)],
    };
    let acq = Acquisition::new(&cfg, &m, &sp, DT, 1).expect("valid");
    let (_, _, events) = run(acq, 1.0, |_, _, _, _| {});
    let base = 15f64.to_radians();
    let mut prev = (base - 2.0 * PI) / ramp.omega0; // the crossing before t = 0
    for (k, e) in events.iter().enumerate() {
        let ang = ramp.at(e.t).2;
        assert!((ang - base - 2.0 * PI * k as f64).abs() < 1e-9, "event {k}");
        assert!((e.speed_rpm - 60.0 / (e.t - prev)).abs() < 1e-6 * e.speed_rpm);
        prev = e.t;
    }
    let total = ramp.at(1.0).2;
    assert_eq!(
        events.len(),
        ((total - base) / (2.0 * PI)).floor() as usize + 1
    );
}

#[test]
fn same_seed_same_codes_other_seed_other_noise() {
    let m = model();
    let x13 = node_x(&m, 13);
    let cfg = DaqConfig::default();
    let go = |seed: u64| {
        let acq = Acquisition::new(&cfg, &m, &speeds(), DT, seed).expect("valid");
        run(acq, 0.3, |t, u, _, _| {
            u[x13] = 1e-5 * (2.0 * PI * 70.0 * t).sin()
        })
        .1
    };
    let (a, b, c) = (go(1), go(1), go(2));
    let mut differ = 0usize;
    let mut total = 0usize;
    for ch in 0..a.len() {
        assert_eq!(
            a[ch].codes, b[ch].codes,
            "channel {ch}: same seed, same codes"
        );
        total += a[ch].codes.len();
        differ += a[ch]
            .codes
            .iter()
            .zip(&c[ch].codes)
            .filter(|(x, y)| x != y)
            .count();
    }
    println!("seed 1 vs 2: {differ} of {total} codes differ");
    assert!(differ as f64 > 0.5 * total as f64);
}

#[test]
fn noise_floor_matches_the_noise_model() {
    let m = model();
    let cfg = DaqConfig {
        sensors: vec![prox("p", 13, 0.0)],
        ..DaqConfig::default()
    };
    let acq = Acquisition::new(&cfg, &m, &speeds(), DT, 3).expect("valid");
    let (acq, recs, _) = run(acq, 2.0, |_, _, _, _| {});
    let info = &acq.channels()[0];
    let v: Vec<f64> = recs[0].codes.iter().map(|&c| c as f64 * info.lsb).collect();
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let rms = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
    // sensor 1e-5 V/sqrt(Hz) over the Butterworth's noise bandwidth
    // fc (pi / 2n) / sin(pi / 2n), device 3e-4 V rms, quantization lsb^2/12
    let n = 8.0;
    let enbw = 2560.0 * (PI / (2.0 * n)) / (PI / (2.0 * n)).sin();
    let want = ((1e-5f64).powi(2) * enbw + 3e-4f64.powi(2) + info.lsb.powi(2) / 12.0).sqrt();
    println!("noise floor: {rms:.4e} V rms, model {want:.4e} V rms");
    assert!((rms / want - 1.0).abs() < 0.05);
}

#[test]
fn bad_configs_are_rejected_before_simulation() {
    let m = model();
    let sp = speeds();
    let err = |cfg: &DaqConfig| match Acquisition::new(cfg, &m, &sp, DT, 1) {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    };
    let base = || DaqConfig {
        sensors: vec![prox("prox13x", 13, 0.0)],
        ..DaqConfig::default()
    };
    let check = |cfg: DaqConfig, parts: &[&str]| {
        let msg = err(&cfg);
        println!("{msg}");
        for p in parts {
            assert!(msg.contains(p), "`{msg}` lacks `{p}`");
        }
    };
    let mut c = base();
    c.sensors[0].node = Some(99);
    check(
        c,
        &["daq.sensors[0].node", "prox13x", "node 99 does not exist"],
    );
    let mut c = base();
    c.devices[0].sample_rate = 25600.0;
    check(c, &["daq.devices[0].sample_rate", "Dev1", "25000"]);
    for bits in [7, 33] {
        let mut c = base();
        c.devices[0].bits = bits;
        check(c, &["daq.devices[0].bits", "8 to 32 bits"]);
    }
    for r in [0.0, -1.0, f64::NAN] {
        let mut c = base();
        c.devices[0].input_range = r;
        check(c, &["daq.devices[0].input_range", "positive input range"]);
    }
    let mut c = base();
    c.sensors.push(prox("prox13x", 14, 90.0));
    check(
        c,
        &["daq.sensors[1].name", "duplicate channel name `prox13x`"],
    );
    let mut c = base();
    c.sensors[0].device = Some("Dev9".into());
    check(
        c,
        &["daq.sensors[0].device", "device `Dev9` does not exist"],
    );
    let mut c = base();
    c.sensors[0].notch_depth = Some(1e-3);
    check(
        c,
        &[
            "daq.sensors[0].notch_depth",
            "does not apply to a proximity",
        ],
    );
    let mut c = base();
    c.sensors[0].sensitivity = Some(-7870.0);
    check(c, &["daq.sensors[0].sensitivity"]);
    let mut c = base();
    c.sensors[0].node = None;
    check(c, &["daq.sensors[0].node", "needs the rotor `node`"]);
    let mut c = DaqConfig::default();
    c.sensors[5].shaft = Some("middle".into());
    check(
        c,
        &["daq.sensors[5].shaft", "shaft `middle` does not exist"],
    );
    let mut c = base();
    c.sensors.push(prox("b", 13, 90.0));
    c.devices[0].sampling = Sampling::Multiplexed {
        inter_channel_delay: 1e-4,
    };
    check(
        c,
        &[
            "daq.devices[0].sampling.inter_channel_delay",
            "one sample period",
        ],
    );
    let mut c = base();
    c.devices[0].anti_alias = AntiAlias::Butterworth {
        order: 0,
        corner_hz: None,
    };
    check(c, &["daq.devices[0].anti_alias.order"]);
    // TOML: unknown keys fail at parse time
    assert!(toml::from_str::<DaqConfig>("[[devices]]\nbitz = 16").is_err());
}

/// One 0.5 s solver run of paper case 1 (normal) through the default chain,
/// noise on or off: node 13 x's 1X (amplitude, phase) in the truth and in
/// channel 0's values, the channel's response and sensitivity at 1X, the
/// record length (s), the sample rate and the inner keyphasor's events.
struct EndToEnd {
    truth: (f64, f64),
    daq: (f64, f64),
    h: (f64, f64),
    info: ChannelInfo,
    length: f64,
    inner_events: usize,
}

fn end_to_end(noise: bool, seed: Option<u64>) -> EndToEnd {
    // the wiring the simulate command needs: push the integrator's state
    // every solver step (here via an output interval of one step)
    let mut loaded = LoadedRun::embedded("paper_case1_normal.toml").expect("run");
    loaded.run.solver.run_in = 0.05;
    loaded.run.solver.duration = 0.5;
    loaded.run.output.interval = loaded.run.solver.dt;
    let m = model();
    let sp = SpeedProfile::from_run(&loaded.run, &m);
    let dt = loaded.run.solver.dt;
    let cfg = DaqConfig {
        noise,
        ..DaqConfig::default()
    };
    let seed = seed.unwrap_or(loaded.run.seed);
    let mut acq = Acquisition::new(&cfg, &m, &sp, dt, seed).expect("valid");
    let x13 = node_x(&m, 13);
    let (mut ts, mut truth) = (Vec::new(), Vec::new());
    let mut blocks = Vec::new();
    let mut events = Vec::new();
    rotordaq::solver::transient::run(&loaded, |t, it| {
        acq.push(t, &it.u, &it.v, &it.a);
        ts.push(t);
        truth.push(it.u[x13]);
        let (b, e) = acq.drain();
        blocks.extend(b);
        events.extend(e);
        Ok(())
    })
    .expect("run");
    let (b, e) = acq.finish();
    blocks.extend(b);
    events.extend(e);
    let info = acq.channels()[0].clone();
    let (mut t, mut x) = (Vec::new(), Vec::new());
    for b in blocks.iter().filter(|b| b.channel == 0) {
        for (i, v) in b.values(&info).into_iter().enumerate() {
            t.push(b.t0 + i as f64 * b.dt);
            x.push(v);
        }
    }
    let f = 4200.0 / 60.0;
    EndToEnd {
        truth: fit(&ts, &truth, f, 0.0),
        daq: fit(&t, &x, f, 0.0),
        h: mag_phase(acq.filter_response(0, f)),
        length: t.last().copied().unwrap_or(0.0) - t.first().copied().unwrap_or(0.0),
        info,
        inner_events: events.iter().filter(|e| e.shaft == "inner").count(),
    }
}

/// Spread of a 1X estimate (relative amplitude, phase in rad) from white
/// noise of one-sided PSD S0 at 1X: sqrt(S0 / T) / A. S0 is the sensor's
/// density^2 (1e-5 V/sqrt(Hz), the proximity default; the anti-alias filter
/// passes 70 Hz at 1) plus the device noise and quantization, each a
/// variance spread over fs / 2.
fn one_x_sigma(r: &EndToEnd) -> f64 {
    let d = DaqConfig::default();
    let density = d.sensors[0].noise_density.unwrap_or(1e-5);
    let device = d.devices[0].noise_v_rms.powi(2) + r.info.lsb.powi(2) / 12.0;
    let s0 = density.powi(2) + 2.0 * device / r.info.sample_rate;
    (s0 / r.length).sqrt() / (r.daq.0 * r.info.sensitivity)
}

/// The 1X errors over 16 seeds, in units of `one_x_sigma`, from those of
/// the noise-free run: their rms should be about 1 (slow: 17 solver runs;
/// `cargo test --release --test daq_chain -- --ignored --nocapture`).
#[test]
#[ignore]
fn end_to_end_noise_spread_over_seeds() {
    let r0 = end_to_end(false, None);
    let err = |r: &EndToEnd| {
        let ((a_true, p_true), (a, p), (hm, hp)) = (r.truth, r.daq, r.h);
        (a / (a_true * hm) - 1.0, wrap(p - p_true - hp))
    };
    let (ea0, ep0) = err(&r0);
    let (mut sa, mut sp) = (0.0, 0.0);
    let n = 16;
    for seed in 1..=n {
        let r = end_to_end(true, Some(seed));
        let (ea, ep) = err(&r);
        let s = one_x_sigma(&r);
        let (za, zp) = ((ea - ea0) / s, (ep - ep0) / s);
        println!("seed {seed}: amplitude {za:+.2} sigma, phase {zp:+.2} sigma");
        sa += za * za;
        sp += zp * zp;
    }
    let (ra, rp) = ((sa / n as f64).sqrt(), (sp / n as f64).sqrt());
    println!("rms over {n} seeds: amplitude {ra:.2}, phase {rp:.2} sigma");
    // chi-square with 16 dof: 0.5 % and 99.5 % quantiles 5.14 and 34.27
    assert!(
        sa > 5.14 && sa < 34.27 && sp > 5.14 && sp < 34.27,
        "{sa} {sp}"
    );
}

#[test]
fn end_to_end_with_the_solver() {
    // Noise off: the chain's own error at 1X (quantization, interpolation,
    // the fit's leakage on two time grids) within 1 % and 0.01 rad.
    let r = end_to_end(false, None);
    let ((a_true, p_true), (a, p), (hm, hp)) = (r.truth, r.daq, r.h);
    let (ea, ep) = (a / (a_true * hm) - 1.0, wrap(p - p_true - hp));
    println!(
        "solver run, noise off, node 13 x at 1X: truth {a_true:.4e} m, DAQ {a:.4e} m \
         (|H| {hm:.6}), amplitude error {ea:.2e}, phase error {ep:.2e} rad"
    );
    assert!(ea.abs() < 0.01 && ep.abs() < 0.01);
    assert_eq!(r.inner_events, 35);
    // Noise on: the 1X estimate's spread from white noise of one-sided PSD
    // S0 at 1X is sqrt(S0 / T) / A, relative in amplitude and in rad: the
    // sensor's density^2 (the anti-alias filter passes 70 Hz at 1) plus
    // the device noise and quantization, variance over fs / 2. Allowed:
    // the noise-free bound plus 4 sigma.
    let r = end_to_end(true, None);
    let ((a_true, p_true), (a, p), (hm, hp)) = (r.truth, r.daq, r.h);
    let (en, pn) = (a / (a_true * hm) - 1.0, wrap(p - p_true - hp));
    let sigma = one_x_sigma(&r);
    println!(
        "solver run, noise on: DAQ {a:.4e} m, amplitude error {en:.2e}, phase error \
         {pn:.2e} rad; noise spread sigma {sigma:.2e}"
    );
    assert!(en.abs() < 0.01 + 4.0 * sigma && pn.abs() < 0.01 + 4.0 * sigma);
    assert_eq!(r.inner_events, 35);
}

#[test]
fn push_cost_per_step() {
    let m = model();
    let n = m.ndof;
    let (u, v, a) = (vec![1e-6; n], vec![0.0; n], vec![0.0; n]);
    let mut delta_sigma = DaqConfig::default();
    delta_sigma.devices[0].anti_alias = AntiAlias::IdealDeltaSigma;
    for (what, cfg) in [
        ("Butterworth", DaqConfig::default()),
        ("delta-sigma", delta_sigma),
    ] {
        let mut acq = Acquisition::new(&cfg, &m, &speeds(), DT, 1).expect("valid");
        let steps = 200_000u64;
        let start = std::time::Instant::now();
        for k in 0..steps {
            acq.push(k as f64 * DT, &u, &v, &a);
            if k % 10_000 == 0 {
                let _ = acq.drain();
            }
        }
        let per = start.elapsed().as_secs_f64() / steps as f64;
        println!(
            "push ({what}): {:.0} ns per solver step for {} channels",
            per * 1e9,
            acq.channels().len()
        );
        assert!(per < 50e-6);
    }
}
