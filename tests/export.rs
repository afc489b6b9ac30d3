//! `rotordaq export`: CSV and WAV carry exactly the recorded samples.

use rotordaq::recording::Recording;
use std::path::PathBuf;
use std::process::Command;

fn rotordaq(args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_rotordaq"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// One short recording shared by the tests (made once, whatever the order).
fn recorded() -> (PathBuf, Recording) {
    static MADE: std::sync::OnceLock<(PathBuf, PathBuf)> = std::sync::OnceLock::new();
    let (dir, mcap) = MADE.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("rotordaq-export-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mcap = dir.join("run.mcap");
        let m = mcap.to_str().unwrap();
        rotordaq(&[
            "simulate",
            "--duration",
            "0.3",
            "--run-in",
            "0.1",
            "--no-truth",
            "--out",
            m,
        ]);
        (dir, mcap)
    });
    (dir.clone(), Recording::open(mcap).unwrap())
}

#[test]
fn csv_holds_the_engineering_values_with_a_time_column() {
    let (dir, rec) = recorded();
    let out = dir.join("x.csv");
    let (m, o) = (rec.path.to_str().unwrap(), out.to_str().unwrap());
    rotordaq(&[
        "export",
        m,
        "--format",
        "csv",
        "--channels",
        "prox13x,acc_ped_y",
        "-o",
        o,
    ]);
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "time (s),prox13x (m),acc_ped_y (m/s^2)"
    );
    let (a, b) = (
        rec.waveform("prox13x").unwrap(),
        rec.waveform("acc_ped_y").unwrap(),
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), a.values.len());
    for (k, r) in rows.iter().enumerate() {
        assert!((r[0] - (a.t0 + k as f64 * a.dt)).abs() < 1e-9);
        assert!((r[1] - a.values[k]).abs() <= 1e-9 * a.values[k].abs().max(1e-12));
        assert!((r[2] - b.values[k]).abs() <= 1e-9 * b.values[k].abs().max(1e-12));
    }
}

#[test]
fn wav_float32_and_int16_carry_values_and_codes() {
    let (dir, rec) = recorded();
    let m = rec.path.to_str().unwrap().to_string();
    let f32_path = dir.join("x.wav");
    let i16_path = dir.join("codes.wav");
    rotordaq(&[
        "export",
        &m,
        "--format",
        "wav",
        "-o",
        f32_path.to_str().unwrap(),
    ]);
    rotordaq(&[
        "export",
        &m,
        "--format",
        "wav",
        "--wav-sample",
        "int16",
        "-o",
        i16_path.to_str().unwrap(),
    ]);
    let n_ch = rec.waveforms.len();
    let mut r = hound::WavReader::open(&f32_path).unwrap();
    let spec = r.spec();
    assert_eq!(spec.channels as usize, n_ch);
    assert_eq!(
        spec.sample_rate as f64,
        rec.waveforms[0].sample_rate().round()
    );
    let samples: Vec<f32> = r.samples::<f32>().map(|s| s.unwrap()).collect();
    let mut r16 = hound::WavReader::open(&i16_path).unwrap();
    let codes: Vec<i16> = r16.samples::<i16>().map(|s| s.unwrap()).collect();
    for (c, info) in rec.waveforms.iter().enumerate() {
        let w = rec.waveform(&info.name).unwrap();
        let (scale, offset) = rec.block_scale(&info.name).unwrap();
        for k in (0..w.values.len()).step_by(37) {
            assert_eq!(
                samples[k * n_ch + c],
                w.values[k] as f32,
                "{} sample {k}",
                info.name
            );
            let code = ((w.values[k] - offset) / scale).round() as i64;
            assert_eq!(codes[k * n_ch + c] as i64, code, "{} code {k}", info.name);
        }
    }
}

#[test]
fn unknown_channel_is_a_clear_error() {
    let (dir, rec) = recorded();
    let out = dir.join("none.csv");
    let o = Command::new(env!("CARGO_BIN_EXE_rotordaq"))
        .args([
            "export",
            rec.path.to_str().unwrap(),
            "--format",
            "csv",
            "--channels",
            "nope",
            "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("no waveform channel `nope`") && err.contains("prox13x"),
        "{err}"
    );
    assert!(!out.exists());
}
