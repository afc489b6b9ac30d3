//! `rotordaq analyze` through the binary: the diagnosis of the paper's loose
//! and normal cases, the JSON report's structure, the speeds used, errors.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rotordaq"))
}

fn sample(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("sample_logs")
        .join(name)
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotordaq_analyze_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Runs `analyze FILE --json OUT`: (stdout, report).
fn analyze(file: &Path) -> (String, Value) {
    analyze_with(file, &[])
}

/// Runs `analyze FILE --json OUT EXTRA...`: (stdout, report).
fn analyze_with(file: &Path, extra: &[&str]) -> (String, Value) {
    let out = tmp(&format!(
        "{}{}.json",
        file.file_stem().unwrap().to_string_lossy(),
        extra.join("")
    ));
    let o = bin()
        .arg("analyze")
        .arg(file)
        .arg("--json")
        .arg(&out)
        .args(extra)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        o.status.success(),
        "analyze {file:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let report = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    (stdout, report)
}

fn simulate(config: &str, out: &Path) {
    let cfg = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs")
        .join(config);
    let o = bin()
        .arg("simulate")
        .arg("--config")
        .arg(&cfg)
        .args(["--duration", "2", "--run-in", "0.5", "--out"])
        .arg(out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "simulate {config}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Findings at a location.
fn at<'a>(r: &'a Value, location: &str) -> Vec<&'a Value> {
    r["diagnosis"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["location"] == location)
        .collect()
}

fn faults(r: &Value, location: &str) -> Vec<String> {
    at(r, location)
        .iter()
        .map(|f| f["fault"].as_str().unwrap().to_string())
        .collect()
}

fn assert_loose(r: &Value, what: &str) {
    let f = at(r, "node 13");
    let loose = f
        .iter()
        .find(|f| f["fault"] == "pedestal_looseness")
        .unwrap_or_else(|| {
            panic!(
                "{what}: no looseness at node 13: {:?}",
                faults(r, "node 13")
            )
        });
    assert_eq!(loose["shaft"], "inner", "{what}");
    let c = loose["confidence"].as_f64().unwrap();
    assert!((0.6..=1.0).contains(&c), "{what}: confidence {c}");
    assert!(
        ["slight", "moderate", "severe"].contains(&loose["severity"].as_str().unwrap()),
        "{what}"
    );
    eprintln!(
        "{what}: node 13 looseness score {} confidence {c} severity {} (index {})",
        loose["score"], loose["severity"], loose["severity_index"]
    );
    // The outer rotor's node hardly changes.
    assert!(
        !faults(r, "node 14").contains(&"pedestal_looseness".to_string()),
        "{what}: node 14 {:?}",
        faults(r, "node 14")
    );
}

fn assert_healthy(r: &Value, what: &str) {
    for f in r["diagnosis"].as_array().unwrap() {
        assert_ne!(f["fault"], "pedestal_looseness", "{what}: {f}");
    }
    let f = faults(r, "node 13");
    assert!(
        !f.is_empty() && f.iter().all(|x| x == "normal" || x == "unbalance"),
        "{what}: node 13 {f:?}"
    );
    eprintln!(
        "{what}: node 13 {:?} confidence {}",
        f,
        at(r, "node 13")[0]["confidence"]
    );
}

#[test]
fn case1_loose_is_diagnosed_at_node_13() {
    let (_, r) = analyze(&sample("paper_case1_loose.mcap"));
    assert_loose(&r, "case 1 loose");
}

#[test]
fn case1_normal_has_no_looseness() {
    let (_, r) = analyze(&sample("paper_case1_normal.mcap"));
    assert_healthy(&r, "case 1 normal");
}

#[test]
fn case2_loose_and_normal() {
    let (l, n) = (tmp("c2_loose.mcap"), tmp("c2_normal.mcap"));
    simulate("paper_case2_loose.toml", &l);
    simulate("paper_case2_normal.toml", &n);
    let (_, rl) = analyze(&l);
    assert_loose(&rl, "case 2 loose");
    let (_, rn) = analyze(&n);
    assert_healthy(&rn, "case 2 normal");
}

/// Required keys of the report (schemas/report.schema.json), and the loose
/// log's peaks include 2X1.
#[test]
fn json_report_structure() {
    let (_, r) = analyze(&sample("paper_case1_loose.mcap"));
    for k in [
        "report_version",
        "file",
        "truncated",
        "warnings",
        "speeds",
        "channels",
        "orbits",
        "diagnosis",
    ] {
        assert!(r.get(k).is_some(), "missing {k}");
    }
    let chans = r["channels"].as_array().unwrap();
    let names: Vec<&str> = chans.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        ["prox13x", "prox13y", "prox14x", "prox14y", "acc_ped_y"],
        "keyphasor channels are skipped"
    );
    for c in chans {
        for k in [
            "peaks", "orders", "orbit", "waveform", "spectrum", "kind", "unit",
        ] {
            assert!(c.get(k).is_some(), "{}: missing {k}", c["name"]);
        }
        for p in c["peaks"].as_array().unwrap() {
            assert!(p["frequency_hz"].as_f64().unwrap() > 0.0);
            assert!(p["amplitude"].as_f64().unwrap() > 0.0);
            assert!(p["unit"].as_str().unwrap().ends_with("0-pk"));
            assert!(p.get("label").is_some());
        }
        for k in ["peak_asymmetry", "plateau_share_low", "rms"] {
            assert!(c["waveform"].get(k).is_some());
        }
        assert!(!c["orders"].as_array().unwrap().is_empty());
    }
    let p13y = &chans[1];
    let two_x1 = p13y["peaks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["label"] == "2X1")
        .expect("2X1 among the peaks of prox13y");
    assert!((two_x1["frequency_hz"].as_f64().unwrap() - 140.0).abs() < 1.0);
    assert!(p13y["orbit"]["ratio"].as_f64().unwrap() < 0.3);
    assert_eq!(p13y["orbit"]["filtered"].as_array().unwrap().len(), 2);
    for f in r["diagnosis"].as_array().unwrap() {
        for k in ["location", "fault", "severity", "confidence", "evidence"] {
            assert!(f.get(k).is_some(), "finding without {k}: {f}");
        }
        for e in f["evidence"].as_array().unwrap() {
            for k in ["signature", "measured", "threshold", "pass"] {
                assert!(e.get(k).is_some(), "evidence without {k}: {e}");
            }
        }
    }
}

#[test]
fn speeds_come_from_the_keyphasors_and_are_printed() {
    let (out, r) = analyze_with(&sample("paper_case1_loose.mcap"), &["--verbose"]);
    assert!(out.contains("speeds used:"), "{out}");
    assert!(out.contains("source: keyphasor"), "{out}");
    assert_eq!(r["speeds"]["source"], "keyphasor");
    let s = r["speeds"]["shafts"].as_array().unwrap();
    assert_eq!(s[0]["name"], "inner");
    assert_eq!(s[1]["name"], "outer");
    for (x, want) in [(&s[0], 4200.0), (&s[1], 5400.0)] {
        let rpm = x["rpm"].as_f64().unwrap();
        assert!((rpm / want - 1.0).abs() < 1e-3, "{rpm} vs {want}");
    }
}

/// `--speed` on a log with keyphasors: the keyphasors are used, and the
/// report says the given speeds were ignored.
#[test]
fn speed_option_yields_to_keyphasors_with_a_warning() {
    let json = tmp("speed_given.json");
    let o = bin()
        .arg("analyze")
        .arg(sample("paper_case1_loose.mcap"))
        .args(["--speed", "inner=3000rpm", "--json"])
        .arg(&json)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let r: Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(r["speeds"]["source"], "keyphasor");
    let rpm = r["speeds"]["shafts"][0]["rpm"].as_f64().unwrap();
    assert!((rpm / 4200.0 - 1.0).abs() < 1e-3, "{rpm}");
    let said = r["warnings"].as_array().unwrap().iter().any(|w| {
        w.as_str()
            .unwrap()
            .starts_with("--speed ignored: the log's keyphasors give inner=4")
    });
    assert!(said, "{}", r["warnings"]);
}

#[test]
fn non_mcap_input_fails_naming_the_file() {
    let p = tmp("not_a_log.mcap");
    std::fs::write(&p, b"hello, this is not MCAP\n").unwrap();
    let o = bin().arg("analyze").arg(&p).output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not_a_log.mcap"), "{err}");
}

/// `--units` and `--fmax` name what they expect, and need `--html`.
#[test]
fn bad_display_options_are_named() {
    let log = sample("paper_case1_loose.mcap");
    let html = tmp("units.html");
    for (args, want) in [
        (vec!["--units", "furlong"], "unknown unit `furlong`"),
        (vec!["--fmax=-3"], "--fmax `-3`: expected `aa`"),
        (vec!["--fmax", "lots"], "--fmax `lots`"),
    ] {
        let o = bin()
            .arg("analyze")
            .arg(&log)
            .args(&args)
            .arg("--html")
            .arg(&html)
            .output()
            .unwrap();
        assert!(!o.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!html.exists(), "{args:?}: no page on bad options");
    }
    let o = bin()
        .arg("analyze")
        .arg(&log)
        .args(["--units", "imperial"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("give --html"));
}

#[test]
fn truncated_file_is_analysed_with_a_warning() {
    let bytes = std::fs::read(sample("paper_case1_loose.mcap")).unwrap();
    let p = tmp("cut.mcap");
    std::fs::write(&p, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let o = bin().arg("analyze").arg(&p).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("warning"), "{err}");
}

/// Runs `analyze FILE --baseline BASE --json OUT`: the report.
fn analyze_against(file: &Path, base: &Path) -> Value {
    let out = tmp(&format!(
        "{}_vs_{}.json",
        file.file_stem().unwrap().to_string_lossy(),
        base.file_stem().unwrap().to_string_lossy()
    ));
    let o = bin()
        .arg("analyze")
        .arg(file)
        .arg("--baseline")
        .arg(base)
        .arg("--json")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap()
}

fn line_ratio(r: &Value, channel: &str, label: &str) -> f64 {
    r["baseline"]["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["channel"] == channel)
        .unwrap()["lines"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["label"] == label)
        .unwrap()["ratio"]
        .as_f64()
        .unwrap()
}

/// Loose against the healthy (bolted) recording of the same rig: the
/// looseness lines at node 13 have grown many times, node 14's outer 1X
/// has not, and the growth rows join the evidence. The healthy log
/// against itself: every ratio 1 (below 1 for lines under the noise floor,
/// which count from the floor), no growth, still normal.
#[test]
fn baseline_shows_the_growth_of_the_looseness_lines() {
    let (loose, normal) = (
        sample("paper_case1_loose.mcap"),
        sample("paper_case1_normal.mcap"),
    );
    let r = analyze_against(&loose, &normal);
    for label in ["2X1", "3X1", "X2-X1", "X1+X2"] {
        let g = line_ratio(&r, "prox13y", label);
        assert!(g > 10.0, "{label} grew only x{g}");
    }
    let outer = line_ratio(&r, "prox14x", "1X2");
    assert!((outer - 1.0).abs() < 0.05, "outer 1X changed x{outer}");
    assert_loose(&r, "loose vs normal baseline");
    let rows: Vec<&Value> = at(&r, "node 13")
        .iter()
        .flat_map(|f| f["evidence"].as_array().unwrap())
        .filter(|e| e["signature"].as_str().unwrap().ends_with("vs baseline"))
        .collect();
    assert!(
        rows.len() >= 4 && rows.iter().any(|e| e["pass"] == true),
        "{rows:?}"
    );
    assert_eq!(r["baseline"]["diagnosis"][0]["fault"], "normal");

    let same = analyze_against(&normal, &normal);
    for c in same["baseline"]["channels"].as_array().unwrap() {
        for l in c["lines"].as_array().unwrap() {
            // 1 exactly, or below 1 for a line under the noise floor
            // (counted from the floor).
            assert_eq!(l["current"], l["baseline"]);
            if let Some(x) = l["ratio"].as_f64() {
                assert!(x <= 1.0, "{c} {l}");
            }
        }
    }
    assert_healthy(&same, "normal vs itself");
}

#[test]
fn baseline_without_shared_channels_is_an_error() {
    let dir = tmp("nochan");
    let other = dir.with_extension("mcap");
    // A log whose channels have other names.
    let mut rec =
        rotordaq::record::Recorder::create(&other, rotordaq::record::RecorderOptions::new())
            .unwrap();
    let id = rec
        .add_waveform_channel(&rotordaq::record::WaveformChannel {
            topic: "/daq/dev9/other".into(),
            name: "other".into(),
            unit: "m".into(),
            scale: 1e-7,
            offset: 0.0,
            format: rotordaq::record::SampleFormat::S16Le,
            sample_rate: 1000.0,
        })
        .unwrap();
    let codes: Vec<i32> = (0..4000)
        .map(|i| ((i as f64 * 0.3).sin() * 1000.0) as i32)
        .collect();
    rec.write_block(id, 0.0, 1e-3, 0, &codes).unwrap();
    rec.finish().unwrap();
    let o = bin()
        .arg("analyze")
        .arg(sample("paper_case1_loose.mcap"))
        .arg("--baseline")
        .arg(&other)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no channel of the baseline") && err.contains("nochan.mcap"),
        "{err}"
    );
}

/// `analyze LOG --threads N --json` for each N: the JSON reports' bytes
/// (temporary files named after `tag`, removed).
fn reports_by_threads(log: &Path, tag: &str, threads: &[&str]) -> Vec<Vec<u8>> {
    threads
        .iter()
        .map(|n| {
            let json = tmp(&format!("{tag}_{n}.json"));
            let o = bin()
                .arg("analyze")
                .arg(log)
                .args(["--threads", n, "--json"])
                .arg(&json)
                .output()
                .unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            let r = std::fs::read(&json).unwrap();
            let _ = std::fs::remove_file(&json);
            r
        })
        .collect()
}

/// `--threads` splits the streaming pass among workers; every channel gets
/// its blocks in the same order, so the report is byte-identical.
#[test]
fn report_does_not_depend_on_threads() {
    let log = sample("paper_case1_loose.mcap");
    let reports = reports_by_threads(&log, "threads", &["1", "2", "3", "0"]);
    assert!(reports[0].len() > 1000);
    for (k, r) in reports.iter().enumerate().skip(1) {
        assert!(*r == reports[0], "report {k} differs from --threads 1");
    }
}

/// Without `--verbose`, `analyze` prints one screen: the file, channel count
/// and speeds with their source, one line per finding of the JSON report
/// (location, shaft, fault, confidence) and under it up to three figures,
/// then the verdict on looseness and where the detail is. `--verbose` gives
/// the full text (spectra, orders, subharmonic tests, vectors).
#[test]
fn analyze_prints_a_one_screen_summary_unless_verbose() {
    for (name, loose) in [
        ("paper_case1_loose.mcap", true),
        ("paper_case1_normal.mcap", false),
    ] {
        let (out, r) = analyze(&sample(name));
        let lines: Vec<&str> = out.lines().collect();
        assert!(lines.len() <= 24, "{} lines:\n{out}", lines.len());
        // paths (the file, what was written) are as long as they are
        let text = lines
            .iter()
            .filter(|l| !l.contains("/tmp/") && !l.contains("sample_logs/"));
        assert!(text.clone().all(|l| l.chars().count() <= 100), "{out}");
        assert!(lines[0].ends_with(name), "{out}");
        assert!(lines[1].ends_with("(keyphasor)"), "{out}");
        assert!(lines[1].contains("inner 4200 rpm, outer 5400 rpm"), "{out}");
        let n = r["channels"].as_array().unwrap().len();
        assert!(lines[1].contains(&format!("{n} channels")), "{out}");
        let findings = r["diagnosis"].as_array().unwrap();
        for f in findings {
            let head = format!(
                "{:<30} {:<6} {}",
                f["location"].as_str().unwrap(),
                f["shaft"].as_str().unwrap(),
                f["fault"].as_str().unwrap()
            );
            let i = lines
                .iter()
                .position(|l| l.trim_start().starts_with(&head))
                .unwrap_or_else(|| panic!("no line `{head}`:\n{out}"));
            let conf = format!("confidence {:.2}", f["confidence"].as_f64().unwrap());
            assert!(lines[i].ends_with(&conf), "{}", lines[i]);
            if f["fault"] == "not_assessed" {
                // the reason instead of figures (e.g. no order line 10 dB
                // over the floor: a tight pedestal's accelerometer can sit
                // there, depending on the noise realisation)
                assert!(lines[i + 1].trim().len() > 20, "{}", lines[i + 1]);
                continue;
            }
            // the figures: `name value >= threshold` (or `<` when failed)
            let figs: Vec<&str> = lines[i + 1].trim().split("; ").collect();
            assert!((1..=3).contains(&figs.len()), "{}", lines[i + 1]);
            for g in figs {
                assert!(
                    [" >= ", " < ", " <= ", " > "].iter().any(|c| g.contains(c)),
                    "{g}"
                );
            }
        }
        let verdict = lines
            .iter()
            .find(|l| l.starts_with("pedestal looseness: "))
            .unwrap_or_else(|| panic!("no verdict:\n{out}"));
        let declared = findings.iter().any(|f| f["fault"] == "pedestal_looseness");
        assert_eq!(declared, loose, "{name}");
        assert_eq!(
            verdict.starts_with("pedestal looseness: yes, at node 13"),
            loose,
            "{out}"
        );
        assert!(out.contains("--verbose"), "{out}");
        assert!(!out.contains("subharmonic tests"), "{out}");
        let (full, _) = analyze_with(&sample(name), &["--verbose"]);
        assert!(full.lines().count() > 3 * lines.len(), "{full}");
        assert!(full.contains("subharmonic tests") && full.contains("orbit node 13"));
    }
}

/// Writes a `seconds`-long log at 25.6 kS/s: an X-Y proximity pair at
/// node 3 (1X = 50 Hz with 2X and 3X) and a velocity channel, s16 codes
/// with noise; `speeds_rpm` metadata when `declared`.
fn long_log(path: &Path, seconds: f64, declared: bool) {
    use rotordaq::record::{
        Recorder, RecorderOptions, SampleFormat, WaveformChannel, waveform_topic,
    };
    let fs = 25_600.0;
    let mut rec = Recorder::create(path, RecorderOptions::new().overall(false)).unwrap();
    let specs = [
        ("px", "proximity", "m", 45.0),
        ("py", "proximity", "m", 135.0),
        ("vel", "velocity", "m/s", 0.0),
    ];
    let mut ids = Vec::new();
    let mut table = Vec::new();
    for (name, kind, unit, angle) in specs {
        ids.push(
            rec.add_waveform_channel(&WaveformChannel {
                topic: waveform_topic("dev1", name),
                name: name.into(),
                unit: unit.into(),
                scale: 1e-7,
                offset: 0.0,
                format: SampleFormat::S16Le,
                sample_rate: fs,
            })
            .unwrap(),
        );
        table.push(serde_json::json!({
            "name": name, "kind": kind, "node": 3, "angle_deg": angle, "shaft": "inner",
        }));
    }
    rec.add_metadata(
        "daq",
        [("channels".to_string(), Value::Array(table).to_string())].into(),
    )
    .unwrap();
    let mut run = vec![("simulated".to_string(), "false".to_string())];
    if declared {
        run.push(("speeds_rpm".to_string(), r#"{"inner": 3000.0}"#.to_string()));
    }
    rec.add_metadata("run", run.into_iter().collect()).unwrap();
    let total = (seconds * fs) as u64;
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut first = 0u64;
    let block = 2560usize;
    let mut codes = vec![0i32; block];
    while first < total {
        let n = block.min((total - first) as usize);
        for (c, &id) in ids.iter().enumerate() {
            for (k, code) in codes[..n].iter_mut().enumerate() {
                let w = std::f64::consts::TAU * 50.0 * (first + k as u64) as f64 / fs;
                let ph = c as f64 * 1.3;
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let noise = ((state >> 56) as f64 - 127.5) / 12.0;
                *code = (400.0 * (w + ph).sin()
                    + 90.0 * (2.0 * w).sin()
                    + 30.0 * (3.0 * w + ph).sin()
                    + noise)
                    .round() as i32;
            }
            rec.write_block(id, first as f64 / fs, 1.0 / fs, first, &codes[..n])
                .unwrap();
        }
        first += n as u64;
    }
    rec.finish().unwrap();
}

/// With workers the speed search starts during the streaming pass, once
/// the heads it reads are full (2^20 samples, 41 s at 25.6 kS/s): on a log
/// longer than that, declared speed or none, the report is byte-identical
/// for any `--threads`, and the speed is the tone's 50 Hz.
#[test]
fn long_log_report_does_not_depend_on_threads() {
    for declared in [true, false] {
        let log = tmp(&format!("long_{declared}.mcap"));
        long_log(&log, 44.0, declared);
        let reports = reports_by_threads(&log, &format!("long_{declared}"), &["1", "2", "3"]);
        let _ = std::fs::remove_file(&log);
        for (k, r) in reports.iter().enumerate().skip(1) {
            assert!(
                *r == reports[0],
                "declared {declared}: report {k} differs from --threads 1"
            );
        }
        let v: Value = serde_json::from_slice(&reports[0]).unwrap();
        let ch = &v["channels"][0];
        assert_eq!(ch["time_domain_samples"], 1 << 20, "the head filled");
        assert_eq!(ch["samples"], 44 * 25_600);
        let want = if declared { "metadata" } else { "estimated" };
        assert_eq!(v["speeds"]["source"], want);
        assert!(v["speeds"]["estimate"].is_object(), "the search ran");
        let rpm = v["speeds"]["shafts"][0]["rpm"].as_f64().unwrap();
        assert!(
            (rpm / 3000.0 - 1.0).abs() < 1e-3,
            "declared {declared}: {rpm} rpm"
        );
    }
}
