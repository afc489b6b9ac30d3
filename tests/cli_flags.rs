//! One flag syntax across the commands: `--speed` as a comma list or
//! repeated, in rpm or hz, in every command that takes it; `--json [OUT]`
//! to stdout or a file; negative numbers as values; `--version` on every
//! subcommand; `--quiet` and `--verbose` anywhere on the line.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rotordaq"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(args: &[&str]) -> String {
    let o = bin(args);
    assert!(
        o.status.success(),
        "{args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).to_string()
}

fn json(args: &[&str]) -> serde_json::Value {
    let out = ok(args);
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{args:?}: not JSON ({e}): {out}"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotordaq-flags-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// The same speeds written four ways: comma list in rpm, repeated, in hz,
/// and `--speed=...`. 5400 rpm = 90 Hz, 4200 rpm = 70 Hz.
const FORMS: [&[&str]; 4] = [
    &["--speed", "inner=4200rpm,outer=5400rpm"],
    &["--speed", "inner=4200", "--speed", "outer=5400"],
    &["--speed", "inner=70hz,outer=90Hz"],
    &["--speed=inner=4200rpm", "--speed=outer=90hz"],
];

fn with<'a>(base: &[&'a str], extra: &[&'a str]) -> Vec<&'a str> {
    base.iter().chain(extra).copied().collect()
}

#[test]
fn modes_take_every_speed_form() {
    let first = json(&with(&["modes", "--count", "4", "--json"], FORMS[0]));
    assert_eq!(first["speeds_rpm"]["inner"], 4200.0);
    assert_eq!(first["speeds_rpm"]["outer"], 5400.0);
    for f in &FORMS[1..] {
        let v = json(&with(&["modes", "--count", "4", "--json"], f));
        assert_eq!(v, first, "{f:?}");
    }
    // a shaft at rest is a model speed; a negative one is refused as a
    // value (not taken for a flag)
    let rest = json(&[
        "modes",
        "--count",
        "2",
        "--json",
        "--speed",
        "inner=0,outer=0",
    ]);
    assert_eq!(rest["speeds_rpm"]["inner"], 0.0);
    let o = bin(&["modes", "--speed", "inner=-5"]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("--speed `inner=-5`: the speed must be zero or positive"),
        "{e}"
    );
    // a negative number is a value, `--x -1` as well as `--x=-1`
    for args in [&["modes", "--count", "-1"][..], &["modes", "--count=-1"]] {
        let e = String::from_utf8_lossy(&bin(args).stderr).to_string();
        assert!(
            e.contains("invalid value '-1' for '--count <COUNT>'"),
            "{e}"
        );
    }
    let o = bin(&["modes", "--speed", "rotor=4200"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("no shaft `rotor` (shafts: inner, outer)"), "{e}");
}

#[test]
fn unbalance_response_and_campbell_take_every_speed_form() {
    let first = json(&with(&["unbalance-response", "--json"], FORMS[0]));
    let rpm = first["responses"][0]["speed_rpm"].as_f64().unwrap();
    assert!((rpm - 4200.0).abs() < 1e-9, "{rpm}");
    for f in &FORMS[1..] {
        assert_eq!(
            json(&with(&["unbalance-response", "--json"], f)),
            first,
            "{f:?}"
        );
    }
    // campbell sweeps one shaft and keeps the others' ratio to it: the
    // ratio comes from the --speed values, 5400/4200 however written
    let args = [
        "campbell", "--shaft", "inner", "--to", "6000", "--steps", "3", "--json",
    ];
    let first = json(&with(&args, FORMS[0]));
    let r = first["speed_ratios"]["outer"].as_f64().unwrap();
    assert!((r - 5400.0 / 4200.0).abs() < 1e-12, "{r}");
    for f in &FORMS[1..] {
        assert_eq!(json(&with(&args, f)), first, "{f:?}");
    }
}

/// A log without keyphasors (a CSV tone, imported as an accelerometer):
/// analyze and compare take the speeds in every form.
#[test]
fn analyze_and_compare_take_every_speed_form() {
    let csv = tmp("tone.csv");
    let fs = 5120.0;
    let mut text = String::from("t,acc\n");
    for k in 0..(2.0 * fs) as usize {
        let t = k as f64 / fs;
        text += &format!("{t},{}\n", (2.0 * std::f64::consts::PI * 70.0 * t).sin());
    }
    std::fs::write(&csv, text).unwrap();
    let log = tmp("tone.mcap");
    let s = tmp("tone.summary.json");
    ok(&[
        "import",
        csv.to_str().unwrap(),
        "--kind",
        "accelerometer",
        "--unit",
        "m/s^2",
        "-o",
        log.to_str().unwrap(),
        "--json",
        s.to_str().unwrap(),
    ]);
    let summary: serde_json::Value = serde_json::from_slice(&std::fs::read(&s).unwrap()).unwrap();
    assert_eq!(summary["command"], "import");
    assert_eq!(summary["channels"][0]["samples"], 2 * 5120);
    let l = log.to_str().unwrap();
    let speeds = |f: &[&str]| {
        let r = json(&with(&["analyze", l, "--json"], f));
        assert_eq!(r["speeds"]["source"], "command_line");
        r["speeds"]["shafts"].clone()
    };
    let first = speeds(FORMS[0]);
    assert_eq!(first[0]["name"], "inner");
    assert_eq!(first[0]["rpm"], 4200.0);
    assert_eq!(first[1]["rpm"], 5400.0);
    for f in &FORMS[1..] {
        assert_eq!(speeds(f), first, "{f:?}");
    }
    // compare: --speed-a/--speed-b in the same syntax
    let cmp = |a: &[&str], b: &[&str]| {
        let mut args: Vec<String> = ["compare", l, l, "--json"].map(String::from).into();
        args.extend(a.iter().map(|x| x.replace("--speed", "--speed-a")));
        args.extend(b.iter().map(|x| x.replace("--speed", "--speed-b")));
        json(&args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let c0 = cmp(FORMS[0], FORMS[1]);
    for (a, b) in [(FORMS[2], FORMS[3]), (FORMS[3], FORMS[0])] {
        assert_eq!(cmp(a, b), c0, "{a:?} {b:?}");
    }
}

/// `--version` works on every subcommand and names the commit.
#[test]
fn every_subcommand_has_the_version() {
    let top = ok(&["--version"]);
    let version = top.trim().strip_prefix("rotordaq ").unwrap().to_string();
    assert!(
        version.contains(" (") && version.ends_with(')'),
        "{version}"
    );
    for sub in [
        "simulate", "analyze", "modes", "dataset", "import", "demo", "compare",
    ] {
        let out = ok(&[sub, "--version"]);
        assert_eq!(out.trim(), format!("rotordaq-{sub} {version}"), "{sub}");
    }
}

/// `--json` alone writes to stdout, `--json FILE` to the file, the same
/// object; `--quiet` and `--verbose` go before or after the subcommand.
#[test]
fn json_to_stdout_or_file_and_global_flags_anywhere() {
    let stdout = json(&["modes", "--count", "3", "--json"]);
    let f = tmp("modes.json");
    let out = ok(&["modes", "--count", "3", "--json", f.to_str().unwrap()]);
    assert!(!out.contains('{'), "{out}");
    let file: serde_json::Value = serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap();
    assert_eq!(stdout, file);
    for args in [
        &["--quiet", "modes", "--count", "1"][..],
        &["modes", "-q", "--count", "1"],
        &["modes", "--count", "1", "--verbose"],
    ] {
        ok(args);
    }
    // `--json` takes an optional value, so a recording named after it is
    // refused, not overwritten
    let log = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/sample_logs/paper_case1_loose.mcap"
    );
    let victim = tmp("victim.mcap");
    std::fs::copy(log, &victim).unwrap();
    let before = std::fs::read(&victim).unwrap();
    let o = bin(&["analyze", "--json", victim.to_str().unwrap(), log]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("exists and is not JSON"), "{e}");
    assert_eq!(std::fs::read(&victim).unwrap(), before);
    // `info --json FILE` reads FILE (its --json is a switch)
    let v = json(&["info", "--json", log]);
    assert!(v["waveforms"].as_array().is_some_and(|w| !w.is_empty()));
    let o = bin(&["modes", "--quiet", "--verbose"]);
    assert!(
        !o.status.success(),
        "--quiet with --verbose must be refused"
    );
    assert!(Path::new(&f).exists());
}

/// `simulate --json -` puts the run's summary alone on stdout; its numbers
/// are those of the file written (the recording read back).
#[test]
fn simulate_json_summary_matches_the_file() {
    let out = tmp("short.mcap");
    let v = json(&[
        "simulate",
        "--duration",
        "0.2",
        "--speed",
        "inner=3000rpm,outer=60hz",
        "-o",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(v["command"], "simulate");
    assert_eq!(v["speeds_rpm"]["inner"], 3000.0);
    assert_eq!(v["speeds_rpm"]["outer"], 3600.0);
    assert_eq!(v["duration_s"], 0.2);
    let bytes = std::fs::metadata(&out).unwrap().len();
    assert_eq!(v["record"]["bytes"], bytes);
    let rec = rotordaq::recording::Recording::open(&out).unwrap();
    let samples: u64 = rec.waveforms.iter().map(|w| w.samples).sum();
    assert_eq!(v["record"]["samples"], samples);
    assert_eq!(v["edges"].as_array().unwrap().len(), 2);
}
