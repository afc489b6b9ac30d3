//! Numerical checks of `rotordaq::analysis` against closed forms, a direct
//! DFT and `scipy.signal.welch` (fixture made by
//! `tests/fixtures/make_welch_reference.py`).

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{RngCore, SeedableRng};
use rotordaq::analysis::*;
use std::f64::consts::PI;

fn tone(n: usize, fs: f64, f: f64, a: f64, phase: f64) -> Vec<f64> {
    (0..n)
        .map(|k| a * (2.0 * PI * f * k as f64 / fs + phase).cos())
        .collect()
}

fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// Standard normal by Box-Muller.
fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = 1.0 - uniform(rng);
    let u2 = uniform(rng);
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}

#[test]
fn off_bin_sine_amplitude_and_frequency() {
    let (fs, f, a) = (10240.0, 70.37, 2.5);
    let x = tone(102_400, fs, f, a, 0.4);
    let opts = PeakOptions {
        max_peaks: Some(1),
        ..PeakOptions::default()
    };
    // Flat-top: the raw highest bin is within 0.1 %, the window model better.
    let s = amplitude_spectrum(&x, fs, Window::FlatTop, Scaling::Peak, Detrend::Constant).unwrap();
    assert_eq!(s.unit_suffix, "0-pk");
    let raw = find_peaks(
        &s,
        &PeakOptions {
            interpolation: Interpolation::None,
            ..opts
        },
    );
    let e_raw = (raw[0].amplitude - a).abs() / a;
    assert!(e_raw < 1e-3, "flat-top raw amplitude error {e_raw}");
    let p = find_peaks(&s, &opts)[0];
    let (ea, ef) = ((p.amplitude - a).abs() / a, (p.frequency_hz - f).abs());
    println!("flat-top: raw amp err {e_raw:.2e}, model amp err {ea:.2e}, freq err {ef:.2e} Hz");
    assert!(ea < 1e-4 && ef < 1e-3, "flat-top {ea} {ef}");
    // Hann: window model (Grandke) and Gaussian interpolation.
    let s = amplitude_spectrum(&x, fs, Window::Hann, Scaling::Rms, Detrend::Constant).unwrap();
    let p = find_peaks(&s, &opts)[0];
    let (ea, ef) = (
        (p.amplitude - a / 2f64.sqrt()).abs() / a,
        (p.frequency_hz - f).abs(),
    );
    println!("hann model: amp err {ea:.2e}, freq err {ef:.2e} Hz");
    assert!(ea < 1e-3 && ef < 1e-3);
    let g = find_peaks(
        &s,
        &PeakOptions {
            interpolation: Interpolation::Gaussian,
            ..opts
        },
    )[0];
    let ef = (g.frequency_hz - f).abs();
    println!("hann gaussian: freq err {ef:.2e} Hz");
    assert!(ef < 0.01);
    // Every window with the window model.
    for w in [Window::Rectangular, Window::Hamming, Window::BlackmanHarris] {
        let s = amplitude_spectrum(&x, fs, w, Scaling::PeakToPeak, Detrend::None).unwrap();
        let p = find_peaks(&s, &opts)[0];
        let (ea, ef) = (
            (p.amplitude - 2.0 * a).abs() / (2.0 * a),
            (p.frequency_hz - f).abs(),
        );
        println!("{w:?}: amp err {ea:.2e}, freq err {ef:.2e} Hz");
        assert!(ea < 2e-3 && ef < 0.01, "{w:?}");
    }
}

#[test]
fn white_noise_psd_integrates_to_variance() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let sigma = 2.0;
    let x: Vec<f64> = (0..1 << 18)
        .map(|_| 0.5 + sigma * gauss(&mut rng))
        .collect();
    let fs = 1000.0;
    for window in [Window::Hann, Window::FlatTop, Window::Rectangular] {
        let o = WelchOptions {
            window,
            ..WelchOptions::default()
        };
        let p = welch_psd(&x, fs, &o).unwrap();
        let var: f64 = p.values.iter().sum::<f64>() * p.df();
        let e = (var - sigma * sigma).abs() / (sigma * sigma);
        println!("{window:?}: integrated variance {var:.5}, rel err {e:.2e}");
        assert!(e < 0.02, "{window:?} {var}");
    }
    // Peak hold lies above the mean everywhere.
    let mean = welch_psd(&x, fs, &WelchOptions::default()).unwrap();
    let o = WelchOptions {
        average: Average::PeakHold,
        ..WelchOptions::default()
    };
    let hold = welch_psd(&x, fs, &o).unwrap();
    assert!(hold.values.iter().zip(&mean.values).all(|(h, m)| h >= m));
}

#[test]
fn welch_matches_scipy() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/welch_reference.json"
    ))
    .unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let arr = |k: &str| -> Vec<f64> {
        v[k].as_array()
            .unwrap()
            .iter()
            .map(|e| e.as_f64().unwrap())
            .collect()
    };
    assert_eq!(v["window"], "hann");
    assert_eq!(v["detrend"], "constant");
    assert_eq!(v["scaling"], "density");
    assert_eq!(v["average"], "mean");
    let o = WelchOptions {
        window: Window::Hann,
        segment_len: v["nperseg"].as_u64().unwrap() as usize,
        overlap: v["noverlap"].as_u64().unwrap() as usize,
        detrend: Detrend::Constant,
        average: Average::Linear,
    };
    let p = welch_psd(&arr("x"), v["fs"].as_f64().unwrap(), &o).unwrap();
    let (f, pxx) = (arr("f"), arr("pxx"));
    assert_eq!(p.values.len(), pxx.len());
    let peak = pxx.iter().copied().fold(0.0, f64::max);
    let mut worst = 0.0f64;
    for k in 0..pxx.len() {
        assert!((p.freqs[k] - f[k]).abs() < 1e-9);
        // Relative per bin, floored at 1e-12 of the peak for near-zero bins.
        let e = (p.values[k] - pxx[k]).abs() / pxx[k].max(1e-12 * peak);
        worst = worst.max(e);
    }
    println!("welch vs scipy: worst relative error {worst:.2e}");
    assert!(worst < 1e-6, "{worst}");
}

#[test]
fn amplitude_spectrum_matches_direct_dft() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for n in [300usize, 301] {
        let x: Vec<f64> = (0..n).map(|_| uniform(&mut rng) - 0.3).collect();
        for window in [Window::Rectangular, Window::Hann, Window::BlackmanHarris] {
            let s = amplitude_spectrum(&x, 50.0, window, Scaling::Peak, Detrend::None).unwrap();
            let w = window.periodic(n);
            let sw: f64 = w.iter().sum();
            assert_eq!(s.values.len(), n / 2 + 1);
            let mut worst = 0.0f64;
            for k in 0..=n / 2 {
                let (mut re, mut im) = (0.0, 0.0);
                for j in 0..n {
                    let th = -2.0 * PI * (k * j) as f64 / n as f64;
                    re += w[j] * x[j] * th.cos();
                    im += w[j] * x[j] * th.sin();
                }
                let edge = k == 0 || 2 * k == n;
                let want = (if edge { 1.0 } else { 2.0 }) * re.hypot(im) / sw;
                worst = worst.max((s.values[k] - want).abs());
                assert!((s.freqs[k] - k as f64 * 50.0 / n as f64).abs() < 1e-12);
            }
            assert!(worst < 1e-12, "n={n} {window:?}: {worst}");
        }
    }
}

fn names(l: &[Label]) -> Vec<&str> {
    l.iter().map(|l| l.name.as_str()).collect()
}

#[test]
fn peak_labels_with_coincidences() {
    let l = label_peak(30.0, 70.0, Some(90.0), 0.05);
    assert_eq!(names(&l), ["1/3X2", "3X1-2X2"]);
    assert_eq!((l[1].m, l[1].n, l[0].fraction), (3, -2, Some((1, 3))));
    // X1 : X2 = 4 : 5 here, so 3X1-2X2 (43.335 Hz) coincides as well.
    let l = label_peak(43.333, 86.667, Some(108.333), 0.01);
    assert_eq!(names(&l), ["1/2X1", "2X2-2X1", "3X1-2X2"]);
    assert!((l[0].error_hz - (43.333 - 43.3335)).abs() < 1e-9);
    assert!((l[1].error_hz - (43.333 - 43.332)).abs() < 1e-9);
    assert!((l[2].error_hz - (43.333 - 43.335)).abs() < 1e-9);
    let l = label_peak(160.2, 70.0, Some(90.0), 0.5);
    assert_eq!(names(&l), ["X1+X2"]);
    assert!((l[0].error_hz - 0.2).abs() < 1e-9 && l[0].frequency_hz == 160.0);
    assert_eq!(names(&label_peak(20.0, 70.0, Some(90.0), 0.1)), ["X2-X1"]);
    assert_eq!(names(&label_peak(70.0, 70.0, Some(90.0), 0.1)), ["1X1"]);
    assert!(label_peak(1.0, 70.0, Some(90.0), 0.1).is_empty());
}

#[test]
fn sine_waveform_features() {
    // Whole cycles, many samples per cycle: sample statistics ~ exact.
    let x: Vec<f64> = tone(200_000, 100_000.0, 50.0, 3.0, 0.1)
        .iter()
        .map(|v| v + 1.0)
        .collect();
    let w = waveform_features(&x, None).unwrap();
    let band = 0.9f64.acos() / PI;
    println!("sine plateau share {} (exact {band})", w.plateau_share_low);
    assert!((w.mean - 1.0).abs() < 1e-9 && (w.rms - 3.0 / 2f64.sqrt()).abs() < 1e-6);
    assert!((w.crest_factor - 2f64.sqrt()).abs() < 1e-6);
    assert!(w.skewness.abs() < 1e-6 && (w.kurtosis - 1.5).abs() < 1e-6);
    assert!((w.peak_asymmetry - 1.0).abs() < 1e-6 && (w.peak_to_peak - 6.0).abs() < 1e-6);
    assert!((w.plateau_share_low - band).abs() < 0.01 * band);
    assert!((w.plateau_share_high - band).abs() < 0.01 * band);
    assert_eq!(w.clipped_share, 0.0);
    // Clip the positive half at 0.5 (and flag it as the ADC's top code).
    let c: Vec<f64> = tone(200_000, 100_000.0, 50.0, 1.0, 0.0)
        .iter()
        .map(|v| v.min(0.5))
        .collect();
    let w = waveform_features(&c, Some((-10.0, 0.5))).unwrap();
    println!(
        "clipped: asymmetry {}, high plateau {}",
        w.peak_asymmetry, w.plateau_share_high
    );
    assert!(w.peak_asymmetry < 0.8 && w.skewness < -0.1);
    assert!(w.plateau_share_high > 0.3 && w.clipped_share > 0.3);
    assert!(waveform_features(&[], None).is_err());
}

#[test]
fn orbits() {
    let (fs, f, n) = (2048.0, 32.0, 4096);
    let t = |k: usize| 2.0 * PI * f * k as f64 / fs;
    let ellipse = |a: f64, b: f64, th: f64, dir: f64| -> (Vec<f64>, Vec<f64>) {
        (0..n)
            .map(|k| {
                let (u, v) = (a * t(k).cos(), dir * b * t(k).sin());
                (
                    1.0 + u * th.cos() - v * th.sin(),
                    -2.0 + u * th.sin() + v * th.cos(),
                )
            })
            .unzip()
    };
    // Forward circle.
    let (x, y) = ellipse(1.0, 1.0, 0.0, 1.0);
    let o = filtered_orbit(&x, &y, fs, f).unwrap();
    assert_eq!(o.whirl, Whirl::Forward);
    assert!((o.ratio - 1.0).abs() < 1e-9 && o.backward < 1e-9);
    let s = orbit_stats(&x, &y).unwrap();
    assert!((s.ratio - 1.0).abs() < 1e-9 && (s.mean_x - 1.0).abs() < 1e-12);
    assert!((s.mean_y + 2.0).abs() < 1e-12);
    let fsp = full_spectrum(&x, &y, fs, Window::Hann).unwrap();
    let k = (f * n as f64 / fs) as usize;
    assert!((fsp.forward[k] - 1.0).abs() < 1e-12 && fsp.reverse[k] < 1e-12);
    assert!(fsp.reverse.iter().all(|&r| r < 1e-12));
    // x = a cos, y = b sin: semi-axes a, b, inclination 0.
    let (x, y) = ellipse(2.0, 0.5, 0.0, 1.0);
    let o = filtered_orbit(&x, &y, fs, f).unwrap();
    let s = orbit_stats(&x, &y).unwrap();
    assert!((o.semi_major - 2.0).abs() < 1e-9 && (o.semi_minor - 0.5).abs() < 1e-9);
    assert!((s.major - 2.0).abs() < 1e-9 && (s.minor - 0.5).abs() < 1e-9);
    assert!(o.inclination_deg.abs() < 1e-6 && s.inclination_deg.abs() < 1e-6);
    assert!((o.x_amplitude - 2.0).abs() < 1e-9 && (o.y_phase_deg + 90.0).abs() < 1e-6);
    // Rotated by 30 deg, backward.
    let (x, y) = ellipse(2.0, 0.5, 30f64.to_radians(), -1.0);
    let o = filtered_orbit(&x, &y, fs, f).unwrap();
    let s = orbit_stats(&x, &y).unwrap();
    assert_eq!(o.whirl, Whirl::Backward);
    assert!((o.inclination_deg - 30.0).abs() < 1e-6 && (s.inclination_deg - 30.0).abs() < 1e-6);
    assert!((o.ratio - 0.25).abs() < 1e-9 && (s.ratio - 0.25).abs() < 1e-9);
    let fsp = full_spectrum(&x, &y, fs, Window::Rectangular).unwrap();
    assert!((fsp.reverse[k] - 1.25).abs() < 1e-9 && (fsp.forward[k] - 0.75).abs() < 1e-9);
    // Probes at 45/135 deg read the same orbit once resolved.
    let (a, b) = (45f64.to_radians(), 135f64.to_radians());
    let p1: Vec<f64> = x
        .iter()
        .zip(&y)
        .map(|(u, v)| u * a.cos() + v * a.sin())
        .collect();
    let p2: Vec<f64> = x
        .iter()
        .zip(&y)
        .map(|(u, v)| u * b.cos() + v * b.sin())
        .collect();
    let pair = ProbePair {
        angle_1_deg: 45.0,
        angle_2_deg: 135.0,
    };
    let (rx, ry) = pair.to_xy(&p1, &p2).unwrap();
    assert!(
        rx.iter()
            .zip(&x)
            .chain(ry.iter().zip(&y))
            .all(|(r, o)| (r - o).abs() < 1e-12)
    );
    // Short input is an error, not a panic.
    assert!(filtered_orbit(&[1.0], &[1.0], fs, f).is_err());
    assert!(full_spectrum(&[], &[], fs, Window::Hann).is_err());
}
