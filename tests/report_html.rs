//! The HTML report through the binary: `analyze --html` on a sample log and
//! `demo` end to end.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rotordaq"))
}

fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotordaq_html_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The checks every report page must pass.
fn check_page(path: &Path) -> String {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    assert!(
        bytes.len() < 2_000_000,
        "{path:?} is {} bytes (limit 2 MB)",
        bytes.len()
    );
    let html = String::from_utf8(bytes).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"), "{path:?}: no doctype");
    assert!(html.contains("<svg"), "{path:?}: no SVG");
    let lower = html.to_ascii_lowercase();
    assert!(!lower.contains("<script"), "{path:?}: has a script");
    // No external resources: the only URL allowed is the SVG namespace.
    let stripped = lower.replace("xmlns=\"http://www.w3.org/2000/svg\"", "");
    for scheme in ["http://", "https://"] {
        assert!(
            !stripped.contains(scheme),
            "{path:?}: references an external resource ({scheme})"
        );
    }
    html
}

#[test]
fn analyze_writes_a_self_contained_page() {
    let dir = tmp_dir("analyze");
    let out = dir.join("loose.html");
    let log = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("sample_logs")
        .join("paper_case1_loose.mcap");
    let o = bin()
        .arg("analyze")
        .arg(&log)
        .arg("--html")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "analyze failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(out.exists());
    let html = check_page(&out);
    assert!(html.contains(">2X1<"), "no 2X1 peak label");
    assert!(html.contains("pedestal_looseness"), "no looseness finding");
    for ch in ["prox13x", "prox13y", "acc_ped_y"] {
        assert!(html.contains(ch), "no channel {ch}");
    }
    assert!(html.contains("full spectrum"), "no full spectrum");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn demo_records_analyses_and_renders_both_cases() {
    let dir = tmp_dir("demo");
    let summary = dir.join("demo.json");
    std::fs::create_dir_all(&dir).unwrap();
    let o = bin()
        .args(["demo", "--duration", "0.5", "--out-dir"])
        .arg(&dir)
        .arg("--json")
        .arg(&summary)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "demo failed: {}\n{stdout}",
        String::from_utf8_lossy(&o.stderr)
    );
    for state in ["loose", "normal"] {
        let mcap = dir.join(format!("case1_{state}.mcap"));
        assert!(mcap.exists(), "{mcap:?} missing");
        let html = dir.join(format!("case1_{state}.html"));
        assert!(html.exists(), "{html:?} missing");
        check_page(&html);
        assert!(
            stdout.contains(&html.display().to_string()),
            "path not printed"
        );
    }
    assert!(stdout.contains("pedestal_looseness"), "{stdout}");
    // one screen: per case its header, the summary of its analysis, its
    // files; the verdicts are those of the JSON summary
    let lines: Vec<&str> = stdout.lines().collect();
    assert!(lines.len() <= 30, "{} lines:\n{stdout}", lines.len());
    assert!(!stdout.contains("subharmonic tests"), "{stdout}");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&summary).unwrap()).unwrap();
    assert_eq!(v["command"], "demo");
    let runs = v["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    let verdicts: Vec<&str> = lines
        .iter()
        .filter(|l| l.starts_with("pedestal looseness: "))
        .copied()
        .collect();
    assert_eq!(verdicts.len(), 2, "{stdout}");
    for (run, (state, verdict)) in runs.iter().zip(["loose", "normal"].iter().zip(&verdicts)) {
        assert_eq!(run["state"], *state);
        let found = run["looseness_found"].as_bool().unwrap();
        assert_eq!(
            verdict.starts_with("pedestal looseness: yes"),
            found,
            "{verdict}"
        );
        assert!(
            dir.join(format!("case1_{state}.mcap"))
                .ends_with(run["mcap"].as_str().unwrap())
        );
        for f in run["findings"].as_array().unwrap() {
            let loc = f["location"].as_str().unwrap();
            assert!(
                lines.iter().any(|l| l.trim_start().starts_with(loc)),
                "{loc}"
            );
        }
    }
    assert!(
        runs[0]["looseness_found"].as_bool().unwrap(),
        "the loose case"
    );
    assert!(
        !runs[1]["looseness_found"].as_bool().unwrap(),
        "the normal case"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The spectrum on the page is the analysis's, over the whole record, not
/// that of the first samples kept for the time-domain plots: a log longer
/// than that head (2^20 samples at 2560 S/s, 410 s), with a 173 Hz tone
/// that starts after it, shows the tone in the plotted spectrum.
#[test]
fn html_spectrum_covers_the_whole_record() {
    use rotordaq::record::{Recorder, RecorderOptions, SampleFormat, WaveformChannel};
    let d = tmp_dir("long");
    let log = d.join("long.mcap");
    let fs = 2560.0;
    let mut rec = Recorder::create(&log, RecorderOptions::new()).unwrap();
    let id = rec
        .add_waveform_channel(&WaveformChannel {
            topic: "/daq/dev1/prox13x".into(),
            name: "prox13x".into(),
            unit: "m".into(),
            scale: 1e-7,
            offset: 0.0,
            format: SampleFormat::S16Le,
            sample_rate: fs,
        })
        .unwrap();
    rec.add_metadata(
        "run",
        [("speeds_rpm".to_string(), r#"{"inner": 3000.0}"#.to_string())].into(),
    )
    .unwrap();
    let (total, start_b, block) = (1000 * 2560u64, 500 * 2560u64, 2560usize);
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut first = 0u64;
    while first < total {
        let codes: Vec<i32> = (first..first + block as u64)
            .map(|k| {
                let t = k as f64 / fs;
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let noise = ((state >> 58) as f64) - 31.5;
                let b = if k >= start_b {
                    2000.0 * (2.0 * std::f64::consts::PI * 173.0 * t).sin()
                } else {
                    0.0
                };
                (1000.0 * (2.0 * std::f64::consts::PI * 50.0 * t).sin() + b + noise / 6.0).round()
                    as i32
            })
            .collect();
        rec.write_block(id, first as f64 / fs, 1.0 / fs, first, &codes)
            .unwrap();
        first += block as u64;
    }
    rec.finish().unwrap();
    let page = d.join("long.html");
    let o = bin()
        .arg("analyze")
        .arg(&log)
        .arg("--html")
        .arg(&page)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = check_page(&page);
    let at = html
        .find("<title>spectrum (linear)</title>")
        .expect("a linear spectrum plot");
    let from = at
        + html[at..]
            .find("<polyline class=\"trace\" points=\"")
            .unwrap()
        + 33;
    let pts: Vec<(f64, f64)> = html[from..from + html[from..].find('"').unwrap()]
        .split_whitespace()
        .map(|p| {
            let (x, y) = p.split_once(',').unwrap();
            (x.parse().unwrap(), y.parse().unwrap())
        })
        .collect();
    // Points in the top half of the plotted range, grouped where they are
    // more than 5 px apart: one group per line.
    let top = pts.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let base = pts.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    let high: Vec<f64> = pts
        .iter()
        .filter(|p| p.1 < top + 0.5 * (base - top))
        .map(|p| p.0)
        .collect();
    let groups = 1 + high.windows(2).filter(|w| w[1] - w[0] > 5.0).count();
    assert_eq!(groups, 2, "lines plotted at x = {high:?}");
    let _ = std::fs::remove_dir_all(&d);
}
