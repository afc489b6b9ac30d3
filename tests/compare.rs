//! `rotordaq compare`: a log against itself, against another noise seed,
//! against a 0.5 % faster run, loose against normal, unit conversion on
//! synthetic logs with known lines, the real Brito healthy and imbalance
//! recordings, the JSON against schemas/compare.schema.json, and errors.
//!
//! Simulated runs are 0.5 s of output after a 0.2 s run-in (one 5120-sample
//! Welch segment, df 2 Hz), each made once per test binary.

use rotordaq::compare::{CompareOptions, Comparison, compare};
use rotordaq::config::LoadedRun;
use rotordaq::pipeline::{PipelineOptions, simulate_to_mcap};
use rotordaq::record::{Recorder, RecorderOptions, SampleFormat, WaveformChannel, waveform_topic};
use rotordaq::recording::Recording;
use rotordaq::report::parse_speeds;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rotordaq"))
}

fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("compare");
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Simulates an embedded case for 0.5 s with `seed` and the shaft speeds
/// scaled by `speed_factor`.
fn simulate(name: &str, case: &str, seed: u64, speed_factor: f64) -> PathBuf {
    let out = tmp(name);
    let mut l = LoadedRun::embedded(case).unwrap();
    l.run.solver.duration = 0.5;
    l.run.solver.run_in = 0.2;
    l.run.seed = seed;
    for v in l.run.speeds.values_mut() {
        *v *= speed_factor;
    }
    l.revalidate().unwrap();
    let opts = PipelineOptions {
        truth: false,
        ..PipelineOptions::default()
    };
    simulate_to_mcap(&l, &out, &opts).unwrap();
    out
}

fn loose() -> &'static Path {
    static P: OnceLock<PathBuf> = OnceLock::new();
    P.get_or_init(|| simulate("loose.mcap", "paper_case1_loose.toml", 1, 1.0))
}
fn normal() -> &'static Path {
    static P: OnceLock<PathBuf> = OnceLock::new();
    P.get_or_init(|| simulate("normal.mcap", "paper_case1_normal.toml", 1, 1.0))
}

fn run(a: &Path, b: &Path, opts: &CompareOptions) -> Comparison {
    let ra = Recording::open(a).unwrap();
    let rb = Recording::open(b).unwrap();
    let (c, _) = compare(&ra, &rb, opts).unwrap();
    eprintln!("{}", c.render_text());
    c
}

fn family(c: &Comparison, name: &str) -> Option<f64> {
    c.scores
        .families
        .iter()
        .find(|f| f.family == name)
        .unwrap()
        .score
}

fn pair<'a>(c: &'a Comparison, a: &str) -> &'a rotordaq::compare::PairComparison {
    c.pairs.iter().find(|p| p.channel_a == a).unwrap()
}

#[test]
fn a_log_against_itself_scores_one() {
    let c = run(loose(), loose(), &CompareOptions::default());
    assert_eq!(c.pairs.len(), 5);
    assert!(c.unpaired_a.is_empty() && c.unpaired_b.is_empty());
    for p in &c.pairs {
        assert_eq!(p.paired_by, "location");
        assert_eq!(p.channel_a, p.channel_b);
        assert!(!p.lines.is_empty());
        for r in &p.lines {
            assert_eq!(r.status, "matched", "{} {:?}", p.channel_a, r.label);
            assert_eq!(r.ratio, 1.0);
            assert_eq!(r.frequency_a_hz, r.frequency_b_hz);
        }
        for o in &p.orders {
            assert_eq!(o.ratio, 1.0, "{}", o.label);
        }
        assert_eq!(p.scores.lines, Some(1.0));
        assert_eq!(p.scores.orders, Some(1.0));
        assert_eq!(p.scores.waveform, Some(1.0));
    }
    assert_eq!(c.orbits.len(), 2);
    for f in &c.scores.families {
        assert_eq!(f.score, Some(1.0), "{}", f.family);
    }
    assert!(c.scores.basically_same);
}

/// Only the sensor and ADC noise differ (the seed draws nothing else).
/// A reported line is at least 10x the median bin, so a new noise draw moves
/// its amplitude by about 10 % at worst and the strong lines (which carry
/// the amplitude weight) by well under 1 %: lines and orders stay above
/// 0.95 (measured 0.996 and 0.996). Orbit and waveform features include
/// noise-sensitive shape numbers of the small node-13 motion (kurtosis,
/// plateau share, unfiltered inclination): above 0.9 (measured 0.97).
#[test]
fn another_noise_seed_scores_near_one() {
    static P: OnceLock<PathBuf> = OnceLock::new();
    let b = P.get_or_init(|| simulate("normal_seed2.mcap", "paper_case1_normal.toml", 2, 1.0));
    let c = run(normal(), b, &CompareOptions::default());
    for (name, min) in [
        ("lines", 0.95),
        ("orders", 0.95),
        ("orbit", 0.9),
        ("waveform", 0.9),
        ("diagnosis", 1.0),
    ] {
        let s = family(&c, name).unwrap();
        assert!(s >= min, "{name} {s} < {min}");
    }
    assert!(c.scores.basically_same, "{}", c.scores.verdict);
    // The dominant lines agree within 2 %.
    for p in &c.pairs {
        // The seated pedestal's accelerometer has no line above the floor.
        let Some(top) = p.lines.iter().max_by(|x, y| x.weight.total_cmp(&y.weight)) else {
            assert_eq!(p.channel_a, "acc_ped_y");
            assert_eq!(p.scores.orders, None);
            continue;
        };
        assert_eq!(top.status, "matched");
        assert!((top.ratio - 1.0).abs() < 0.02, "{} {top:?}", p.channel_a);
    }
}

/// The loose pedestal adds 2X/3X and the combination lines at node 13 and
/// the pedestal: they are unmatched in the normal log (ratio < 0.1), the
/// line and order scores drop, and the diagnoses differ at node 13.
#[test]
fn loose_against_normal_differs() {
    let c = run(loose(), normal(), &CompareOptions::default());
    assert!(!c.scores.basically_same);
    let lines = family(&c, "lines").unwrap();
    assert!(lines < 0.5, "lines {lines}");
    for ch in ["prox13x", "prox13y", "acc_ped_y"] {
        let p = pair(&c, ch);
        let s = p.scores.lines.unwrap();
        assert!(s < 0.1, "{ch}: lines {s}");
        for label in ["2X1", "3X1"] {
            let Some(r) = p.lines.iter().find(|r| r.label.as_deref() == Some(label)) else {
                // The accelerometer reads the impacts: its strongest lines
                // are their response near 2 kHz (weighted by f^2), so 3X1
                // may not be among its top lines; its order says the same.
                assert_eq!(ch, "acc_ped_y", "{ch}: no {label} row");
                let o = p.orders.iter().find(|o| o.label == label).unwrap();
                assert!(o.ratio < 0.05, "{ch} {label} order ratio {}", o.ratio);
                continue;
            };
            assert_eq!(r.status, "only_a", "{ch} {label}");
            assert!(r.ratio < 0.1, "{ch} {label} ratio {}", r.ratio);
        }
        let o = p.orders.iter().find(|o| o.label == "2X1").unwrap();
        assert!(o.ratio < 0.05, "{ch} 2X1 order ratio {}", o.ratio);
    }
    // Combination lines of the two shafts are in the loose log only.
    let combos: Vec<_> = pair(&c, "prox13x")
        .lines
        .iter()
        .filter(|r| {
            r.label
                .as_deref()
                .is_some_and(|l| l.contains('+') || l.contains('-'))
        })
        .collect();
    assert!(!combos.is_empty());
    for r in combos {
        assert_eq!(r.status, "only_a", "{:?}", r.label);
        assert!(r.ratio < 0.1, "{:?} {}", r.label, r.ratio);
    }
    let d = c
        .diagnosis
        .iter()
        .find(|d| d.location_a == "node 13")
        .unwrap();
    assert!(d.faults_a.contains(&"pedestal_looseness".to_string()));
    assert!(!d.faults_b.contains(&"pedestal_looseness".to_string()));
    assert_eq!(d.score, Some(0.0));
    assert!(family(&c, "diagnosis").unwrap() < 1.0);
    // The outer rotor (node 14) hardly changes: its 1X lines agree.
    let p = pair(&c, "prox14x");
    let r = p
        .lines
        .iter()
        .find(|r| r.label.as_deref() == Some("1X2"))
        .unwrap();
    assert_eq!(r.status, "matched");
    assert!((r.ratio - 1.0).abs() < 0.05, "{}", r.ratio);
}

/// Both shafts 0.5 % faster: lines are matched through their order labels
/// at each log's own keyphasor speeds. The loose case has harmonics up to
/// 12X, where the shift (12 x 0.35 Hz) exceeds the 2-bin (4 Hz) tolerance,
/// so matching in Hz alone would lose them.
#[test]
fn a_slightly_faster_run_still_matches_orders() {
    static P: OnceLock<PathBuf> = OnceLock::new();
    let b = P.get_or_init(|| simulate("loose_fast.mcap", "paper_case1_loose.toml", 1, 1.005));
    let c = run(loose(), b, &CompareOptions::default());
    for s in &c.speeds {
        assert!((s.ratio - 1.005).abs() < 2e-4, "{} {}", s.label, s.ratio);
    }
    let mut beyond = 0;
    for p in &c.pairs {
        let strongest = p.lines.iter().map(|r| r.weight).fold(0.0f64, f64::max);
        for r in &p.lines {
            // Every line above 5 % of the strongest is matched.
            if r.weight > 0.05 * strongest {
                assert_eq!(r.status, "matched", "{} {:?} {r:?}", p.channel_a, r.label);
            }
            if r.status == "matched"
                && (r.frequency_b_hz - r.frequency_a_hz).abs() > p.band.tolerance_hz
            {
                beyond += 1;
            }
        }
        let o = p.orders.iter().find(|o| o.label == "1X1").unwrap();
        assert!((o.frequency_b_hz / o.frequency_a_hz - 1.005).abs() < 2e-4);
    }
    assert!(
        beyond > 0,
        "no matched line shifted by more than the tolerance"
    );
    let lines = family(&c, "lines").unwrap();
    let orders = family(&c, "orders").unwrap();
    assert!(lines > 0.8 && orders > 0.8, "lines {lines} orders {orders}");
}

/// A synthetic log: every channel sees the same motion, 10 um at 50 Hz
/// (1X of a 3000 rpm shaft), 2 um at 100 Hz and 0.5 um at 150 Hz, all on
/// bins of the 0.5 Hz Welch spectrum; accelerometers record its second
/// derivative. `(name, kind, node/pedestal, unit)`; units m, um, m/s^2, g
/// or V (then the displacement in m, labelled V). 4 s at `fs` (a multiple
/// of 2 Hz keeps the tones on bins).
fn synthetic(name: &str, fs: f64, chans: &[(&str, &str, &str, &str)]) -> PathBuf {
    let path = tmp(name);
    let n = (4.0 * fs) as usize;
    let tones = [(50.0, 10e-6), (100.0, 2e-6), (150.0, 0.5e-6)];
    let mut rec = Recorder::create(&path, RecorderOptions::new()).unwrap();
    let list: Vec<Value> = chans
        .iter()
        .map(|(n, kind, loc, _)| {
            let mut v = serde_json::json!({"name": n, "kind": kind, "angle_deg": 90.0});
            match loc.strip_prefix("node ") {
                Some(k) => v["node"] = k.parse::<i64>().unwrap().into(),
                None => v["pedestal"] = (*loc).into(),
            }
            v
        })
        .collect();
    let mut daq = BTreeMap::new();
    daq.insert("channels".to_string(), Value::Array(list).to_string());
    rec.add_metadata("daq", daq).unwrap();
    for (ch, _, _, unit) in chans {
        let (deriv, si) = match *unit {
            "m" | "V" => (0, 1.0),
            "um" => (0, 1e-6),
            "m/s^2" => (2, 1.0),
            "g" => (2, 9.80665),
            u => panic!("{u}"),
        };
        let x: Vec<f64> = (0..n)
            .map(|k| {
                let t = k as f64 / fs;
                tones
                    .iter()
                    .map(|(f, a)| {
                        let w = std::f64::consts::TAU * f;
                        a * w.powi(deriv) * (w * t).sin() * if deriv == 2 { -1.0 } else { 1.0 }
                    })
                    .sum::<f64>()
                    / si
            })
            .collect();
        let peak = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let scale = peak / 1e8;
        let id = rec
            .add_waveform_channel(&WaveformChannel {
                topic: waveform_topic("syn", ch),
                name: ch.to_string(),
                unit: unit.to_string(),
                scale,
                offset: 0.0,
                format: SampleFormat::S32Le,
                sample_rate: fs,
            })
            .unwrap();
        let codes: Vec<i32> = x.iter().map(|v| (v / scale).round() as i32).collect();
        for (b, c) in codes.chunks(2048).enumerate() {
            let first = (b * 2048) as u64;
            rec.write_block(id, first as f64 / fs, 1.0 / fs, first, c)
                .unwrap();
        }
    }
    rec.finish().unwrap();
    path
}

fn shaft_opts() -> CompareOptions {
    CompareOptions {
        speeds_a: parse_speeds("shaft=3000rpm").unwrap(),
        speeds_b: parse_speeds("shaft=3000rpm").unwrap(),
        ..CompareOptions::default()
    }
}

/// m against um and m/s^2 against g pair by location and read the same
/// lines after the scale conversion; an accelerometer and a proximity probe
/// at the same node pair by location across kinds (B differentiated); a
/// displacement probe paired by `--pair` with an accelerometer integrates
/// B twice at each line; a `V` channel at a paired location (no defined
/// conversion) is compared by pattern only, with a warning; B's lower sample
/// rate sets the band.
#[test]
fn units_are_converted_or_compared_by_pattern() {
    let a = synthetic(
        "syn_a.mcap",
        5000.0,
        &[
            ("disp", "proximity", "node 5", "m"),
            ("acc", "accelerometer", "ped", "m/s^2"),
            ("disp6", "proximity", "node 6", "m"),
            ("acc7", "accelerometer", "node 7", "m/s^2"),
        ],
    );
    // B at another sample rate: the band ends at B's Nyquist.
    let b = synthetic(
        "syn_b.mcap",
        4096.0,
        &[
            ("d_um", "proximity", "node 5", "um"),
            ("acc_g", "accelerometer", "ped", "g"),
            ("volts", "proximity", "node 6", "V"),
            ("prox7", "proximity", "node 7", "um"),
        ],
    );
    let c = run(&a, &b, &shaft_opts());
    assert_eq!(c.pairs.len(), 4);
    for p in &c.pairs {
        assert_eq!(p.band.fmax_hz, 2048.0);
        assert_eq!(p.band.limited_by, "Nyquist of B");
    }
    // Same location, different kinds: B's displacement differentiated twice.
    let p = pair(&c, "acc7");
    assert_eq!(p.channel_b, "prox7");
    assert_eq!(p.paired_by, "location (different sensor kind)");
    assert!(
        p.conversion.starts_with("differentiate twice"),
        "{}",
        p.conversion
    );
    assert_eq!(p.lines.len(), 3);
    for r in &p.lines {
        assert_eq!(r.status, "matched");
        assert!(
            (r.ratio - 1.0).abs() < 1e-4,
            "acc7 {:?} {}",
            r.label,
            r.ratio
        );
    }
    // `m` against `V`: pattern only. The same motion in both, so every
    // pattern score is 1 and no absolute score is given.
    let p = pair(&c, "disp6");
    assert_eq!(p.channel_b, "volts");
    assert!(!p.absolute);
    assert_eq!(p.scores.lines, None);
    assert_eq!(p.scores.orders, None);
    assert_eq!(p.scores.waveform, None);
    assert!(p.scores.harmonics.unwrap() > 1.0 - 1e-6, "{:?}", p.scores);
    assert!(
        p.scores.lines_pattern.unwrap() > 1.0 - 1e-6,
        "{:?}",
        p.scores
    );
    assert!(
        c.warnings.iter().any(|w| w.contains("disp6 <-> volts")
            && w.contains("`m` and `V`")
            && w.contains("pattern only")),
        "{:?}",
        c.warnings
    );
    for (ch, conv) in [("disp", "scale x 1e-6"), ("acc", "scale x 9.80665e0")] {
        let p = pair(&c, ch);
        assert_eq!(p.paired_by, "location");
        assert_eq!(p.conversion, conv);
        assert_eq!(p.lines.len(), 3, "{ch}");
        for r in &p.lines {
            assert_eq!(r.status, "matched");
            assert!(
                (r.ratio - 1.0).abs() < 1e-6,
                "{ch} {:?} {}",
                r.label,
                r.ratio
            );
        }
        assert!(p.scores.lines.unwrap() > 1.0 - 1e-6);
        let rms = p.waveform.iter().find(|f| f.name == "rms").unwrap();
        assert!((rms.b / rms.a - 1.0).abs() < 1e-6, "{rms:?}");
    }
    // Displacement (A) against acceleration in g (B): 10 um at 50 Hz.
    let mut o = shaft_opts();
    o.pairs = vec![("disp".into(), "acc_g".into())];
    let c = run(&a, &b, &o);
    let p = pair(&c, "disp");
    assert_eq!(p.paired_by, "--pair");
    assert!(
        p.conversion.starts_with("integrate twice"),
        "{}",
        p.conversion
    );
    for (label, amp) in [("1X1", 10e-6), ("2X1", 2e-6), ("3X1", 0.5e-6)] {
        let r = p
            .lines
            .iter()
            .find(|r| r.label.as_deref() == Some(label))
            .unwrap();
        assert_eq!(r.status, "matched");
        assert!(
            (r.amplitude_a / amp - 1.0).abs() < 1e-4,
            "{label} {}",
            r.amplitude_a
        );
        assert!((r.ratio - 1.0).abs() < 1e-4, "{label} {}", r.ratio);
    }
    // Different quantities: waveform amplitudes are listed, not scored.
    assert!(p.waveform.iter().all(|f| f.score.is_none()));
    // An explicit pair with no conversion is compared by pattern only.
    o.pairs = vec![("disp6".into(), "volts".into())];
    let c = run(&a, &b, &o);
    let p = pair(&c, "disp6");
    assert_eq!(p.paired_by, "--pair");
    assert!(!p.absolute && p.scores.lines.is_none());
}

const BRITO: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../shared/real/mendeley_mechanical_faults_brito2023/"
);

/// A Brito CSV imported by `rotordaq import` with its committed mapping
/// (`configs/import/brito2023_*.toml`); None (with a notice) when
/// `../shared/real` is not there.
fn brito_mcap(file: &str) -> Option<PathBuf> {
    if !Path::new(BRITO).join(file).exists() {
        eprintln!("notice: {BRITO}{file} not found: skipping the real-recording part");
        return None;
    }
    let map = match file {
        "real-healthy.csv" => "brito2023_healthy.toml",
        _ => "brito2023_imbalance.toml",
    };
    let path = tmp(&file.replace(".csv", ".mcap"));
    let o = bin()
        .arg("import")
        .arg(Path::new(BRITO).join(file))
        .arg("--map")
        .arg(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("configs/import")
                .join(map),
        )
        .arg("-o")
        .arg(&path)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    Some(path)
}

/// Real recordings of the same rig: the unbalance raises 1X 4.6 to 16 times
/// on every channel (PROVENANCE.md table: 0.71-1.76e-3 healthy, 8.1-13.8e-3
/// imbalance), each log's 1X estimated from its own data (21.6-21.7 Hz).
#[test]
fn brito_healthy_against_imbalance_shows_the_1x_change() {
    let (Some(a), Some(b)) = (
        brito_mcap("real-healthy.csv"),
        brito_mcap("real-imbalance.csv"),
    ) else {
        return;
    };
    let c = run(&a, &b, &CompareOptions::default());
    assert_eq!(c.pairs.len(), 4);
    for s in &c.speeds {
        assert!((s.rpm_a / 60.0 / 21.65 - 1.0).abs() < 0.01, "{}", s.rpm_a);
        assert!((s.rpm_b / 60.0 / 21.65 - 1.0).abs() < 0.01, "{}", s.rpm_b);
    }
    for p in &c.pairs {
        assert_eq!(p.paired_by, "name");
        let o = p.orders.iter().find(|o| o.label == "1X1").unwrap();
        assert!(
            (3.0..30.0).contains(&o.ratio),
            "{}: 1X B/A {}",
            p.channel_a,
            o.ratio
        );
        assert!(o.ratio_db > 9.5);
        let r = p
            .lines
            .iter()
            .find(|r| r.label.as_deref() == Some("1X1"))
            .unwrap_or_else(|| panic!("{}: no 1X1 line", p.channel_a));
        assert!(r.ratio > 3.0, "{}: 1X line ratio {}", p.channel_a, r.ratio);
    }
    let orders = family(&c, "orders").unwrap();
    assert!(orders < 0.5, "orders {orders}");
    assert!(!c.scores.basically_same);
    let unb = |f: &[String]| f.iter().any(|x| x == "unbalance");
    assert!(
        c.diagnosis
            .iter()
            .any(|d| unb(&d.faults_b) && !unb(&d.faults_a))
    );
}

/// A minimal structural JSON Schema check: `type`, `required`,
/// `properties`, `items`, `enum`, `const`, `minimum`/`maximum`,
/// `minItems`/`maxItems` and local `$ref`s. Returns the failures.
fn check(schema: &Value, root: &Value, v: &Value, at: &str, out: &mut Vec<String>) {
    if let Some(r) = schema.get("$ref").and_then(Value::as_str) {
        let mut s = root;
        for part in r.trim_start_matches("#/").split('/') {
            s = &s[part];
        }
        assert!(!s.is_null(), "bad $ref {r}");
        check(s, root, v, at, out);
    }
    if let Some(t) = schema.get("type") {
        let types: Vec<&str> = match t {
            Value::String(s) => vec![s.as_str()],
            Value::Array(a) => a.iter().filter_map(Value::as_str).collect(),
            _ => vec![],
        };
        let ok = types.iter().any(|t| match *t {
            "object" => v.is_object(),
            "array" => v.is_array(),
            "string" => v.is_string(),
            "number" => v.is_number(),
            "integer" => v.is_u64() || v.is_i64(),
            "boolean" => v.is_boolean(),
            "null" => v.is_null(),
            _ => false,
        });
        if !ok {
            out.push(format!("{at}: {v} is not {types:?}"));
            return;
        }
    }
    if let Some(e) = schema.get("enum").and_then(Value::as_array)
        && !e.contains(v)
    {
        out.push(format!("{at}: {v} not in {e:?}"));
    }
    if let Some(c) = schema.get("const")
        && c != v
    {
        out.push(format!("{at}: {v} != {c}"));
    }
    if let Some(x) = v.as_f64() {
        if schema
            .get("minimum")
            .and_then(Value::as_f64)
            .is_some_and(|m| x < m)
        {
            out.push(format!("{at}: {x} below minimum"));
        }
        if schema
            .get("maximum")
            .and_then(Value::as_f64)
            .is_some_and(|m| x > m)
        {
            out.push(format!("{at}: {x} above maximum"));
        }
    }
    if let (Some(o), Some(req)) = (
        v.as_object(),
        schema.get("required").and_then(Value::as_array),
    ) {
        for k in req.iter().filter_map(Value::as_str) {
            if !o.contains_key(k) {
                out.push(format!("{at}: missing `{k}`"));
            }
        }
    }
    if let (Some(o), Some(props)) = (
        v.as_object(),
        schema.get("properties").and_then(Value::as_object),
    ) {
        for (k, s) in props {
            if let Some(x) = o.get(k) {
                check(s, root, x, &format!("{at}.{k}"), out);
            }
        }
    }
    if let Some(a) = v.as_array() {
        if let Some(items) = schema.get("items") {
            for (i, x) in a.iter().enumerate() {
                check(items, root, x, &format!("{at}[{i}]"), out);
            }
        }
        if schema
            .get("minItems")
            .and_then(Value::as_u64)
            .is_some_and(|m| (a.len() as u64) < m)
            || schema
                .get("maxItems")
                .and_then(Value::as_u64)
                .is_some_and(|m| (a.len() as u64) > m)
        {
            out.push(format!("{at}: {} items", a.len()));
        }
    }
}

fn schema() -> Value {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/schemas/compare.schema.json"
    ))
    .unwrap();
    serde_json::from_str(&text).unwrap()
}

#[test]
fn schema_checker_catches_violations() {
    let s = schema();
    let mut e = Vec::new();
    check(
        &s,
        &s,
        &serde_json::json!({"compare_version": 1, "a": 1}),
        "$",
        &mut e,
    );
    assert!(e.iter().any(|x| x.contains("missing `pairs`")), "{e:?}");
    assert!(e.iter().any(|x| x.contains("!= 2")), "{e:?}");
    assert!(e.iter().any(|x| x.contains("$.a: 1 is not")), "{e:?}");
}

/// The binary: terminal summary, JSON that validates against the schema,
/// a self-contained HTML page, explicit `--pair`s.
#[test]
fn cli_writes_json_html_and_summary() {
    let json = tmp("cli.json");
    let html = tmp("cli.html");
    let o = bin()
        .arg("compare")
        .arg(loose())
        .arg(normal())
        .args([
            "--pair",
            "prox13x=prox13y",
            "--pair",
            "prox13y=prox13x",
            "--json",
        ])
        .arg(&json)
        .arg("--html")
        .arg(&html)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("verdict: different"), "{stdout}");
    assert!(
        stdout.contains("prox13x <-> prox13y (by --pair"),
        "{stdout}"
    );
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let s = schema();
    let mut errors = Vec::new();
    check(&s, &s, &v, "$", &mut errors);
    assert!(errors.is_empty(), "{errors:#?}");
    assert_eq!(v["pairs"][0]["paired_by"], "--pair");
    assert_eq!(v["pairs"].as_array().unwrap().len(), 5);
    // Explicitly paired X/Y swapped: orbits are not compared (x must pair with x).
    assert!(v["orbits"].as_array().unwrap().len() == 1);
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(page.starts_with("<!DOCTYPE html>"));
    assert!(!page.contains("<script") && !page.contains(" src=") && !page.contains(" href="));
    assert!(
        page.matches("<svg").count() > 5 * 3,
        "{}",
        page.matches("<svg").count()
    );
    assert!(page.contains("orbits A and B"));
    let size = page.len();
    eprintln!("HTML {size} bytes");
    assert!(size < 2_000_000, "{size}");
    // `--json -` prints the JSON only.
    let o = bin()
        .arg("compare")
        .arg(normal())
        .arg(normal())
        .args(["--json", "-"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["scores"]["basically_same"], true);
    // Deterministic: the same inputs give the same bytes.
    let again = bin()
        .arg("compare")
        .arg(normal())
        .arg(normal())
        .args(["--json", "-"])
        .output()
        .unwrap();
    assert_eq!(o.stdout, again.stdout);
}

fn fails(args: &[&std::ffi::OsStr]) -> String {
    let o = bin().arg("compare").args(args).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    e
}

#[test]
fn bad_input_is_a_clear_error() {
    let n = normal().as_os_str();
    let missing = tmp("does_not_exist.mcap");
    let e = fails(&[missing.as_os_str(), n]);
    assert!(e.contains("does_not_exist.mcap"), "{e}");
    let text = tmp("not_mcap.mcap");
    std::fs::write(&text, "timestamp,a\n0,1\n").unwrap();
    let e = fails(&[n, text.as_os_str()]);
    assert!(e.contains("not_mcap.mcap"), "{e}");
    let e = fails(&[n, n, "--pair".as_ref(), "nope=prox13x".as_ref()]);
    assert!(
        e.contains("no channel `nope`") && e.contains("log A") && e.contains("normal.mcap"),
        "{e}"
    );
    let e = fails(&[n, n, "--pair".as_ref(), "prox13x=kp_inner".as_ref()]);
    assert!(
        e.contains("`kp_inner` is not a vibration channel") && e.contains("log B"),
        "{e}"
    );
    let e = fails(&[n, n, "--pair".as_ref(), "prox13x".as_ref()]);
    assert!(e.contains("expected A_CHANNEL=B_CHANNEL"), "{e}");
    let e = fails(&[n, n, "--speed-a".as_ref(), "inner=fast".as_ref()]);
    assert!(e.contains("--speed-a"), "{e}");
}

// ---------------------------------------------------------------------
// Simulation against a real rig (issue 12, part 7): an order axis when the
// speeds differ, pattern scores normalized to 1X, pairing by sensor kind
// and role, units without a conversion by pattern only, verdict agreement
// only where both logs were assessed, no lines of a shaft a log lacks.
// ---------------------------------------------------------------------

/// One channel of a tone log: name, kind, location (`node N`, `pedestal
/// P`, or "" for none), unit, tones (Hz, 0-pk amplitude in the unit; sines
/// in phase at t = 0) and the rms of white noise added.
struct Chan<'a> {
    name: &'a str,
    kind: &'a str,
    loc: &'a str,
    unit: &'a str,
    tones: Vec<(f64, f64)>,
    noise: f64,
}

/// Deterministic noise in [-1, 1) x sqrt(3) (unit rms), xorshift64*.
fn noise_source(seed: u64) -> impl FnMut() -> f64 {
    let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    move || {
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        let u = (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        (2.0 * u - 1.0) * 3f64.sqrt()
    }
}

fn signal(c: &Chan, fs: f64, n: usize, seed: u64) -> Vec<f64> {
    let mut noise = noise_source(seed);
    (0..n)
        .map(|k| {
            let t = k as f64 / fs;
            c.tones
                .iter()
                .map(|(f, a)| a * (std::f64::consts::TAU * f * t).sin())
                .sum::<f64>()
                + c.noise * noise()
        })
        .collect()
}

/// A log of `secs` s at `fs` with the channels `chans` (no keyphasor: the
/// speeds are given to `compare`).
fn tone_log(name: &str, fs: f64, secs: f64, chans: &[Chan]) -> PathBuf {
    let path = tmp(name);
    let n = (secs * fs) as usize;
    let mut rec = Recorder::create(&path, RecorderOptions::new()).unwrap();
    let list: Vec<Value> = chans
        .iter()
        .map(|c| {
            let mut v = serde_json::json!({"name": c.name, "kind": c.kind, "angle_deg": 90.0});
            if let Some(k) = c.loc.strip_prefix("node ") {
                v["node"] = k.parse::<i64>().unwrap().into();
            } else if let Some(p) = c.loc.strip_prefix("pedestal ") {
                v["pedestal"] = p.into();
            }
            v
        })
        .collect();
    let mut daq = BTreeMap::new();
    daq.insert("channels".to_string(), Value::Array(list).to_string());
    rec.add_metadata("daq", daq).unwrap();
    for (i, c) in chans.iter().enumerate() {
        let x = signal(c, fs, n, 7 + i as u64);
        let peak = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let scale = peak / 1e8;
        let id = rec
            .add_waveform_channel(&WaveformChannel {
                topic: waveform_topic("syn", c.name),
                name: c.name.to_string(),
                unit: c.unit.to_string(),
                scale,
                offset: 0.0,
                format: SampleFormat::S32Le,
                sample_rate: fs,
            })
            .unwrap();
        let codes: Vec<i32> = x.iter().map(|v| (v / scale).round() as i32).collect();
        for (b, chunk) in codes.chunks(2048).enumerate() {
            let first = (b * 2048) as u64;
            rec.write_block(id, first as f64 / fs, 1.0 / fs, first, chunk)
                .unwrap();
        }
    }
    rec.finish().unwrap();
    path
}

/// A "real-like" recording: a CSV (`timestamp,sensor_1,...`) of
/// accelerometer-like signals in `unit` (e.g. `unknown`), imported with
/// `rotordaq import` and a mapping that gives each column kind
/// `accelerometer` and no location, as the Brito mapping does.
fn real_like(name: &str, fs: f64, secs: f64, unit: &str, sensors: &[Chan]) -> PathBuf {
    let csv = tmp(&format!("{name}.csv"));
    let n = (secs * fs) as usize;
    let cols: Vec<Vec<f64>> = sensors
        .iter()
        .enumerate()
        .map(|(i, c)| signal(c, fs, n, 101 + i as u64))
        .collect();
    let mut text = String::from("timestamp");
    for c in sensors {
        text.push(',');
        text.push_str(c.name);
    }
    text.push('\n');
    for k in 0..n {
        text.push_str(&format!("{:.8}", k as f64 / fs));
        for col in &cols {
            text.push_str(&format!(",{:.9e}", col[k]));
        }
        text.push('\n');
    }
    std::fs::write(&csv, text).unwrap();
    let map = tmp(&format!("{name}.toml"));
    let mut m = String::from(
        "[source]\ntime_column = \"timestamp\"\ndevice = \"rig\"\n\n[run]\nfault_state = \"looseness\"\n",
    );
    for c in sensors {
        m.push_str(&format!(
            "\n[[channel]]\nsource = \"{}\"\nkind = \"accelerometer\"\nunit = \"{unit}\"\n",
            c.name
        ));
    }
    std::fs::write(&map, m).unwrap();
    let out = tmp(&format!("{name}.mcap"));
    let o = bin()
        .arg("import")
        .arg(&csv)
        .arg("--map")
        .arg(&map)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

/// Harmonic pattern of the tone logs: 1X, 2X/1X 0.5, 3X/1X 0.3, 4X/1X 0.1.
const PATTERN: [(f64, f64); 4] = [(1.0, 1.0), (2.0, 0.5), (3.0, 0.3), (4.0, 0.1)];

fn harmonics(x1_hz: f64, level: f64) -> Vec<(f64, f64)> {
    PATTERN
        .iter()
        .map(|(n, r)| (n * x1_hz, r * level))
        .collect()
}

/// "Simulation": a pedestal accelerometer (m/s^2) with the harmonic pattern
/// at X1 = 50 Hz (3000 rpm), 4 s at 5120 Hz, and a proximity probe.
fn sim_like() -> &'static Path {
    static P: OnceLock<PathBuf> = OnceLock::new();
    P.get_or_init(|| {
        tone_log(
            "sim_like.mcap",
            5120.0,
            4.0,
            &[
                Chan {
                    name: "acc_ped_y",
                    kind: "accelerometer",
                    loc: "pedestal inner_roller_pedestal",
                    unit: "m/s^2",
                    tones: harmonics(50.0, 6.0),
                    noise: 0.01,
                },
                Chan {
                    name: "prox13x",
                    kind: "proximity",
                    loc: "node 13",
                    unit: "m",
                    tones: harmonics(50.0, 20e-6),
                    noise: 0.05e-6,
                },
            ],
        )
    })
}

/// "Real rig": 4 accelerometers in `unknown` units at X1 = 21.5 Hz
/// (1290 rpm), 4 s at 5120 Hz: sensor_1 and sensor_2 with the same harmonic
/// pattern 60 times weaker (1X 0.1); sensor_3 and sensor_4 with the same 1X
/// but every harmonic 5 times weaker (2X/1X 0.1, 3X/1X 0.06, 4X/1X 0.02).
fn rig_like() -> &'static Path {
    static P: OnceLock<PathBuf> = OnceLock::new();
    P.get_or_init(|| {
        let s = |name, weaker: f64| Chan {
            name,
            kind: "accelerometer",
            loc: "",
            unit: "unknown",
            tones: harmonics(21.5, 0.1)
                .into_iter()
                .enumerate()
                .map(|(k, (f, a))| (f, if k == 0 { a } else { a / weaker }))
                .collect(),
            noise: 0.01 / 60.0,
        };
        real_like(
            "rig_like",
            5120.0,
            4.0,
            "unknown",
            &[
                s("sensor_1", 1.0),
                s("sensor_2", 1.0),
                s("sensor_3", 5.0),
                s("sensor_4", 5.0),
            ],
        )
    })
}

fn sim_rig_opts() -> CompareOptions {
    CompareOptions {
        speeds_a: parse_speeds("shaft=3000rpm").unwrap(),
        speeds_b: parse_speeds("shaft=1290rpm").unwrap(),
        ..CompareOptions::default()
    }
}

fn line<'a>(
    p: &'a rotordaq::compare::PairComparison,
    label: &str,
) -> &'a rotordaq::compare::lines::LineRow {
    p.lines
        .iter()
        .find(|r| r.label.as_deref() == Some(label))
        .unwrap_or_else(|| panic!("{} <-> {}: no {label} row", p.channel_a, p.channel_b))
}

/// Point 1: 50 Hz against 21.5 Hz (B/A 0.43): the spectra are compared in
/// orders of each log's X1 (the report says so), the band is common in
/// orders, and 2X/3X of both logs sit at orders 2 and 3 although 100 Hz
/// and 43 Hz never meet in Hz; the same speeds keep the Hz axis.
#[test]
fn the_order_axis_is_used_when_the_speeds_differ() {
    let c = run(sim_like(), rig_like(), &sim_rig_opts());
    assert_eq!(c.axis.kind, "order");
    assert!(
        (c.axis.speed_ratio - 0.43).abs() < 1e-9,
        "{}",
        c.axis.speed_ratio
    );
    assert!(
        c.axis.reason.contains("differ by 57.0 %"),
        "{}",
        c.axis.reason
    );
    assert!(c.render_text().contains("axis: orders of X1"));
    let p = pair(&c, "acc_ped_y");
    // Both at 5120 Hz: A's Nyquist is the lower in orders (2560 / 50 = 51.2
    // orders of A, 2560 / 21.5 = 119 of B): the common band is 51.2 orders,
    // 1100.8 Hz in B.
    assert_eq!(p.band.limited_by, "Nyquist of A");
    assert!(
        (p.band.fmax_orders - 51.2).abs() < 1e-9,
        "{}",
        p.band.fmax_orders
    );
    assert!(
        (p.band.fmax_b_hz - 1100.8).abs() < 1e-6,
        "{}",
        p.band.fmax_b_hz
    );
    for (label, n) in [("1X1", 1.0), ("2X1", 2.0), ("3X1", 3.0), ("4X1", 4.0)] {
        let r = line(p, label);
        assert_eq!(r.status, "matched", "{label}");
        assert!(
            (r.order - n).abs() < 1e-3 && (r.order_b - n).abs() < 1e-3,
            "{r:?}"
        );
        assert!((r.frequency_b_hz / r.frequency_a_hz - 0.43).abs() < 1e-3);
    }
    // The HTML overlays are drawn in orders.
    let ra = Recording::open(sim_like()).unwrap();
    let rb = Recording::open(rig_like()).unwrap();
    let opts = sim_rig_opts();
    let (c2, an) = compare(&ra, &rb, &opts).unwrap();
    let page = rotordaq::compare::html::render_html(&c2, &an, &ra, &rb, &opts.config).unwrap();
    assert!(page.contains("order of X1 (A 50.00 Hz, B 21.50 Hz)"));
    assert!(!page.contains(">frequency (Hz)<"));
    // Within 3 %: Hz.
    let mut o = sim_rig_opts();
    o.speeds_b = parse_speeds("shaft=3060rpm").unwrap();
    let c = run(sim_like(), sim_like(), &o);
    assert_eq!(c.axis.kind, "hz", "{}", c.axis.reason);
    assert!(c.render_text().contains("axis: Hz"));
}

/// Point 2: the same harmonic ratios (2X/1X 0.5, 3X/1X 0.3, 4X/1X 0.1) at
/// 60 times lower level and 0.43 times the speed, both in m/s^2 (so the
/// absolute scores are defined): every pattern score is near 1, every
/// absolute score near 1/60; each family is labelled in text, JSON, HTML.
#[test]
fn pattern_scores_see_the_same_harmonics_at_another_level_and_speed() {
    static B: OnceLock<PathBuf> = OnceLock::new();
    let b = B.get_or_init(|| {
        tone_log(
            "rig_like_si.mcap",
            5120.0,
            4.0,
            &[Chan {
                name: "brg_acc",
                kind: "accelerometer",
                loc: "pedestal bearing_housing_de",
                unit: "m/s^2",
                tones: harmonics(21.5, 0.1),
                noise: 0.01 / 60.0,
            }],
        )
    });
    let c = run(sim_like(), b, &sim_rig_opts());
    let p = pair(&c, "acc_ped_y");
    assert_eq!(p.channel_b, "brg_acc");
    assert!(p.absolute);
    let sc = &p.scores;
    eprintln!("{sc:?}");
    for (name, v) in [
        ("lines_pattern", sc.lines_pattern),
        ("harmonics", sc.harmonics),
    ] {
        let v = v.unwrap();
        assert!(v > 0.98, "{name} {v}");
    }
    let shape = sc.waveform_shape.unwrap();
    assert!(shape > 0.95, "waveform_shape {shape}");
    for (name, v) in [
        ("lines", sc.lines),
        ("orders", sc.orders),
        ("waveform", sc.waveform),
    ] {
        let v = v.unwrap();
        assert!((v - 1.0 / 60.0).abs() < 0.005, "{name} {v}");
    }
    // The harmonic ratios themselves.
    for o in p
        .orders
        .iter()
        .filter(|o| ["2X1", "3X1"].contains(&o.label.as_str()))
    {
        let (ra, rb) = (o.relative_a.unwrap(), o.relative_b.unwrap());
        assert!((ra / rb - 1.0).abs() < 0.01, "{} {ra} {rb}", o.label);
    }
    let fam = |n: &str| c.scores.families.iter().find(|f| f.family == n).unwrap();
    for (n, basis) in [
        ("lines", "absolute"),
        ("orders", "absolute"),
        ("waveform", "absolute"),
        ("lines_pattern", "pattern"),
        ("harmonics", "pattern"),
        ("waveform_shape", "pattern"),
        ("diagnosis", "verdict"),
    ] {
        assert_eq!(fam(n).basis, basis, "{n}");
    }
    assert!(fam("harmonics").same && !fam("lines").same);
    assert!(c.scores.pattern.unwrap() > 0.95 && c.scores.absolute.unwrap() < 0.05);
    let text = c.render_text();
    assert!(text.contains("harmonics      pattern"), "{text}");
    assert!(text.contains("lines          absolute"), "{text}");
    // JSON and HTML carry the labels.
    let v: Value = serde_json::to_value(&c).unwrap();
    let f = v["scores"]["families"].as_array().unwrap();
    assert!(
        f.iter()
            .any(|x| x["family"] == "harmonics" && x["basis"] == "pattern")
    );
    let w = v["pairs"][0]["waveform"].as_array().unwrap();
    assert!(
        w.iter()
            .any(|x| x["name"] == "kurtosis" && x["basis"] == "pattern")
    );
    assert!(
        w.iter()
            .any(|x| x["name"] == "rms" && x["basis"] == "absolute")
    );
    let ra = Recording::open(sim_like()).unwrap();
    let rb = Recording::open(b).unwrap();
    let opts = sim_rig_opts();
    let (c2, an) = compare(&ra, &rb, &opts).unwrap();
    let page = rotordaq::compare::html::render_html(&c2, &an, &ra, &rb, &opts.config).unwrap();
    assert!(page.contains("<td>harmonics</td><td>pattern</td>"));
    assert!(page.contains("<td>lines</td><td>absolute</td>"));
    assert!(page.contains("harmonics (pattern)"));
    assert!(page.contains("normalized: pattern") && page.contains("amplitude / own 1X1 (pattern)"));
}

/// Point 3: a pedestal accelerometer pairs with the rig's accelerometers
/// that state no location (taken to be on the bearing housings), whatever
/// the names; the proximity probe has no partner. One channel of a role
/// against four pairs with each.
#[test]
fn channels_pair_by_sensor_kind_and_role() {
    let c = run(sim_like(), rig_like(), &sim_rig_opts());
    assert_eq!(c.pairs.len(), 4);
    for (p, b) in c
        .pairs
        .iter()
        .zip(["sensor_1", "sensor_2", "sensor_3", "sensor_4"])
    {
        assert_eq!(p.channel_a, "acc_ped_y");
        assert_eq!(p.channel_b, b);
        assert_eq!(p.paired_by, "role");
        assert!(
            p.pairing_note
                .contains("accelerometer on the bearing housing in both")
        );
        assert!(p.pairing_note.contains("B: no location stated"));
        assert!(p.pairing_note.contains("one of 4 such channels in B"));
    }
    assert_eq!(c.unpaired_a, vec!["prox13x".to_string()]);
    assert!(c.unpaired_b.is_empty());
}

/// Point 3: nothing pairs (a proximity probe against accelerometers):
/// non-zero exit, and the error lists the channels and says how to use
/// `--pair A=B`; with that `--pair` the same logs compare.
#[test]
fn nothing_to_compare_is_an_error_that_explains_pair() {
    static A: OnceLock<PathBuf> = OnceLock::new();
    let a = A.get_or_init(|| {
        tone_log(
            "prox_only.mcap",
            5120.0,
            4.0,
            &[Chan {
                name: "prox13x",
                kind: "proximity",
                loc: "node 13",
                unit: "m",
                tones: harmonics(50.0, 20e-6),
                noise: 0.05e-6,
            }],
        )
    });
    let args = |extra: &[&str]| {
        let mut cmd = bin();
        cmd.arg("compare")
            .arg(a)
            .arg(rig_like())
            .args(["--speed-a", "shaft=3000rpm", "--speed-b", "shaft=1290rpm"])
            .args(extra);
        cmd.output().unwrap()
    };
    let o = args(&[]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    assert!(e.contains("nothing to compare"), "{e}");
    assert!(e.contains("--pair A_CHANNEL=B_CHANNEL"), "{e}");
    assert!(e.contains("e.g. --pair prox13x=sensor_1"), "{e}");
    assert!(e.contains("prox13x (proximity, shaft, node 13)"), "{e}");
    assert!(
        e.contains("sensor_1 (accelerometer, bearing housing, channel sensor_1)"),
        "{e}"
    );
    assert!(o.stdout.is_empty());
    let o = args(&["--pair", "prox13x=sensor_1"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("prox13x <-> sensor_1 (by --pair"), "{out}");
}

/// Point 4: `unknown` against `m/s^2` is compared by pattern only, with a
/// warning: no absolute score; the pattern scores are near 1 for the same
/// harmonic ratios (sensor_1, 2) and about 0.2 where every harmonic is 5
/// times weaker against 1X (sensor_3, 4: min/max 1/5 on each ratio);
/// `--pair acc_ped_y=sensor_1` is accepted.
#[test]
fn units_without_a_conversion_are_compared_by_pattern() {
    let c = run(sim_like(), rig_like(), &sim_rig_opts());
    for p in &c.pairs {
        assert!(!p.absolute);
        assert!(p.conversion.contains("pattern only"), "{}", p.conversion);
        assert_eq!(p.scores.lines, None);
        assert_eq!(p.scores.orders, None);
        assert_eq!(p.scores.waveform, None);
        assert!(p.lines.iter().all(|r| r.score.is_none()));
        assert!(
            c.warnings.iter().any(|w| w.starts_with(&format!(
                "acc_ped_y <-> {}: units `m/s^2` and `unknown`",
                p.channel_b
            )) && w.contains("compared by pattern only")),
            "{:?}",
            c.warnings
        );
    }
    for b in ["sensor_1", "sensor_2"] {
        let p = c.pairs.iter().find(|p| p.channel_b == b).unwrap();
        let h = p.scores.harmonics.unwrap();
        assert!(h > 0.98, "{b} harmonics {h}");
        assert!(p.scores.lines_pattern.unwrap() > 0.98);
        assert!(p.scores.waveform_shape.unwrap() > 0.95);
    }
    for b in ["sensor_3", "sensor_4"] {
        let p = c.pairs.iter().find(|p| p.channel_b == b).unwrap();
        let h = p.scores.harmonics.unwrap();
        assert!((h - 0.2).abs() < 0.03, "{b} harmonics {h}");
        let l = p.scores.lines_pattern.unwrap();
        assert!(l < 0.3, "{b} lines_pattern {l}");
    }
    for f in &c.scores.families {
        if f.basis == "absolute" {
            assert_eq!(f.score, None, "{}", f.family);
        }
    }
    assert!(
        c.scores.verdict.contains("by pattern only"),
        "{}",
        c.scores.verdict
    );
    let o = bin()
        .arg("compare")
        .arg(sim_like())
        .arg(rig_like())
        .args(["--speed-a", "shaft=3000rpm", "--speed-b", "shaft=1290rpm"])
        .args(["--pair", "acc_ped_y=sensor_1"])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("acc_ped_y <-> sensor_1 (by --pair"), "{out}");
    assert!(out.contains("compared by pattern only"), "{out}");
}

/// Point 5: A has a clean 1X (assessed: `normal` at node 13, `unbalance`
/// at the pedestal); B records noise only
/// (no 1X line above the floor), so its own report says `not_assessed`
/// (no shaft-order line over its local floor): the rows are
/// `not_assessed` with no score (the old Jaccard gave `normal`/`normal`
/// 1.00) and the diagnosis family is null; A against itself is assessed
/// and scores 1.
#[test]
fn verdict_agreement_needs_both_logs_assessed() {
    static B: OnceLock<PathBuf> = OnceLock::new();
    let b = B.get_or_init(|| {
        let quiet = |name, kind, loc, unit, noise| Chan {
            name,
            kind,
            loc,
            unit,
            tones: Vec::new(),
            noise,
        };
        tone_log(
            "quiet.mcap",
            5120.0,
            4.0,
            &[
                quiet(
                    "acc_ped_y",
                    "accelerometer",
                    "pedestal inner_roller_pedestal",
                    "m/s^2",
                    0.01,
                ),
                quiet("prox13x", "proximity", "node 13", "m", 0.05e-6),
            ],
        )
    });
    static A: OnceLock<PathBuf> = OnceLock::new();
    let a = A.get_or_init(|| {
        let clean = |name, kind, loc, unit, amp: f64| Chan {
            name,
            kind,
            loc,
            unit,
            tones: vec![(50.0, amp)],
            noise: amp * 1e-3,
        };
        tone_log(
            "one_x.mcap",
            5120.0,
            4.0,
            &[
                clean(
                    "acc_ped_y",
                    "accelerometer",
                    "pedestal inner_roller_pedestal",
                    "m/s^2",
                    6.0,
                ),
                clean("prox13x", "proximity", "node 13", "m", 20e-6),
            ],
        )
    });
    let o = shaft_opts();
    let c = run(a, b, &o);
    assert_eq!(c.diagnosis.len(), 2);
    // At node 13 both say `normal` (the case the old score called 1.00);
    // at the pedestal A's pure 1X is `unbalance`.
    let d = c
        .diagnosis
        .iter()
        .find(|d| d.location_a == "node 13")
        .unwrap();
    assert_eq!(d.faults_a, vec!["normal".to_string()], "{d:?}");
    for d in &c.diagnosis {
        // B's own report says so: no shaft line stands out of its noise.
        assert_eq!(d.faults_b, vec!["not_assessed".to_string()], "{d:?}");
        assert_eq!(d.status, "not_assessed", "{d:?}");
        assert_eq!(d.score, None);
        assert!(d.note.starts_with("B: not assessed"), "{}", d.note);
    }
    assert_eq!(family(&c, "diagnosis"), None);
    assert!(c.render_text().contains("agreement not_assessed"));
    let v: Value = serde_json::to_value(&c).unwrap();
    assert_eq!(v["diagnosis"][0]["status"], "not_assessed");
    assert!(v["diagnosis"][0]["score"].is_null());
    // Both assessed: scored.
    let c = run(a, a, &o);
    for d in &c.diagnosis {
        assert_eq!(d.status, "assessed", "{d:?}");
        assert_eq!(d.score, Some(1.0));
    }
    assert_eq!(family(&c, "diagnosis"), Some(1.0));
}

/// Point 6: A has two shafts (X1 50 Hz, X2 65 Hz: lines 1X1, 1X2, X2-X1,
/// 2X1, X1+X2), B one (21.5 Hz: 1X, 2X, and a line at 28 Hz, where A's 1X2
/// lands when scaled with X1). A's lines of X2 and its combinations are
/// `shaft_not_in_b`: not read in B (frequency and amplitude null), not
/// scored, and B's 28 Hz line is not matched on A's 1X2; the order table has
/// no X2 orders.
#[test]
fn a_single_shaft_log_gets_no_second_shaft_lines() {
    static A: OnceLock<PathBuf> = OnceLock::new();
    static B: OnceLock<PathBuf> = OnceLock::new();
    let a = A.get_or_init(|| {
        tone_log(
            "two_shafts.mcap",
            5120.0,
            4.0,
            &[Chan {
                name: "acc_ped_y",
                kind: "accelerometer",
                loc: "pedestal inner_roller_pedestal",
                unit: "m/s^2",
                tones: vec![
                    (15.0, 1.0),
                    (50.0, 4.0),
                    (65.0, 3.0),
                    (100.0, 2.0),
                    (115.0, 1.0),
                ],
                noise: 0.01,
            }],
        )
    });
    let b = B.get_or_init(|| {
        tone_log(
            "one_shaft.mcap",
            5120.0,
            4.0,
            &[Chan {
                name: "brg_acc",
                kind: "accelerometer",
                loc: "pedestal drive_end",
                unit: "m/s^2",
                tones: vec![(21.5, 4.0), (28.0, 3.0), (43.0, 2.0)],
                noise: 0.01,
            }],
        )
    });
    let o = CompareOptions {
        speeds_a: parse_speeds("inner=3000rpm,outer=3900rpm").unwrap(),
        speeds_b: parse_speeds("shaft=1290rpm").unwrap(),
        ..CompareOptions::default()
    };
    let c = run(a, b, &o);
    let p = pair(&c, "acc_ped_y");
    assert_eq!(p.paired_by, "role");
    let x2: Vec<_> = p
        .lines
        .iter()
        .filter(|r| r.label.as_deref().is_some_and(|l| l.contains("X2")))
        .collect();
    let labels: Vec<&str> = x2.iter().filter_map(|r| r.label.as_deref()).collect();
    for want in ["1X2", "X2-X1", "X1+X2"] {
        assert!(labels.contains(&want), "{labels:?}");
    }
    for r in &x2 {
        assert_eq!(r.status, "shaft_not_in_b", "{r:?}");
        assert!(r.frequency_b_hz.is_nan() && r.amplitude_b.is_nan(), "{r:?}");
        assert_eq!(r.score, None);
        assert_eq!(r.pattern_score, None);
    }
    // B's 28 Hz line (65.1 Hz in A's orders: on A's 1X2) is B's alone.
    let r = p
        .lines
        .iter()
        .find(|r| (r.frequency_b_hz - 28.0).abs() < 0.5)
        .unwrap();
    assert_eq!(r.status, "only_b", "{r:?}");
    assert_eq!(r.score, Some(0.0));
    // 1X1 and 2X1 are matched in orders.
    for l in ["1X1", "2X1"] {
        assert_eq!(line(p, l).status, "matched", "{l}");
    }
    assert!(p.orders.iter().all(|o| !o.label.contains("X2")));
    let matched = p.lines.iter().filter(|r| r.status == "matched").count();
    assert_eq!(matched, 2, "{:?}", p.lines);
    assert!(
        c.warnings
            .iter()
            .any(|w| w.contains("log A has 2 shaft(s), log B 1"))
    );
    // Scores without the X2 lines: 1X1 (4, equal), 2X1 (2, equal) and B's
    // 28 Hz line (3, unmatched): absolute (4 + 2) / (4 + 2 + 3) = 0.667;
    // pattern (1X1 left out) 2X1 0.5/0.5 and 28 Hz 0/0.75: 0.5 / 1.25 = 0.4.
    let (l, lp) = (p.scores.lines.unwrap(), p.scores.lines_pattern.unwrap());
    assert!((l - 2.0 / 3.0).abs() < 1e-3, "lines {l}");
    assert!((lp - 0.4).abs() < 1e-3, "lines_pattern {lp}");
}

/// The use end to end: the simulated paper case 1 loose (inner
/// 4200, outer 5400 rpm; `simulate` output) against the real-like
/// single-shaft rig (4 accelerometers in `unknown` units, imported): the
/// pedestal accelerometer pairs by role with each sensor, by pattern only,
/// on the order axis; no line of the outer shaft is read in, or matched on,
/// the rig's log; the binary exits 0.
#[test]
fn simulation_against_a_real_like_single_shaft_rig() {
    let o = CompareOptions {
        speeds_b: parse_speeds("shaft=1290rpm").unwrap(),
        ..CompareOptions::default()
    };
    let c = run(loose(), rig_like(), &o);
    assert_eq!(c.axis.kind, "order");
    assert!((c.axis.speed_ratio - 1290.0 / 4200.0).abs() < 1e-3);
    let names: Vec<(&str, &str, &str)> = c
        .pairs
        .iter()
        .map(|p| {
            (
                p.channel_a.as_str(),
                p.channel_b.as_str(),
                p.paired_by.as_str(),
            )
        })
        .collect();
    assert_eq!(
        names,
        vec![
            ("acc_ped_y", "sensor_1", "role"),
            ("acc_ped_y", "sensor_2", "role"),
            ("acc_ped_y", "sensor_3", "role"),
            ("acc_ped_y", "sensor_4", "role"),
        ]
    );
    for p in &c.pairs {
        assert!(!p.absolute);
        assert!(p.scores.lines.is_none() && p.scores.harmonics.is_some());
        for r in &p.lines {
            if r.label.as_deref().is_some_and(|l| l.contains("X2")) {
                assert_eq!(r.status, "shaft_not_in_b", "{r:?}");
            }
        }
        assert!(p.orders.iter().all(|o| !o.label.contains("X2")));
        eprintln!(
            "{} <-> {}: harmonics {:?} lines_pattern {:?} waveform_shape {:?}",
            p.channel_a,
            p.channel_b,
            p.scores.harmonics,
            p.scores.lines_pattern,
            p.scores.waveform_shape
        );
    }
    for d in &c.diagnosis {
        assert!(d.score.is_none() == (d.status == "not_assessed"), "{d:?}");
    }
    // The JSON of a pattern-only, order-axis comparison validates.
    let v: Value = serde_json::to_value(&c).unwrap();
    let sch = schema();
    let mut errors = Vec::new();
    check(&sch, &sch, &v, "$", &mut errors);
    assert!(errors.is_empty(), "{errors:#?}");
    assert_eq!(v["axis"]["kind"], "order");
    assert_eq!(v["pairs"][0]["absolute"], false);
    assert!(v["pairs"][0]["scores"]["lines"].is_null());
    let out = bin()
        .arg("compare")
        .arg(loose())
        .arg(rig_like())
        .args(["--speed-b", "shaft=1290rpm"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The real Brito healthy recording, when present: the same pairing.
    let Some(real) = brito_mcap("real-healthy.csv") else {
        return;
    };
    let c = run(loose(), &real, &CompareOptions::default());
    assert_eq!(c.axis.kind, "order");
    assert_eq!(c.pairs.len(), 4);
    for p in &c.pairs {
        assert_eq!(
            (p.channel_a.as_str(), p.paired_by.as_str()),
            ("acc_ped_y", "role")
        );
        assert!(!p.absolute);
        assert!(
            p.lines
                .iter()
                .filter(|r| r.label.as_deref().is_some_and(|l| l.contains("X2")))
                .all(|r| r.status == "shaft_not_in_b")
        );
    }
}

/// The overlay's peak labels (A above, B below their markers) do not
/// overlap: boxes of 7.4 px per character (11 px bold, measured on
/// Chromium's rendering) by 11 px, on every spectrum of the HTML page of
/// the loose log against the normal one.
#[test]
fn overlay_peak_labels_do_not_overlap() {
    let out = tmp("labels.html");
    let o = bin()
        .arg("compare")
        .arg(loose())
        .arg(normal())
        .arg("--html")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let page = std::fs::read_to_string(&out).unwrap();
    let mut labels_seen = 0;
    for svg in page.split("<svg").skip(1) {
        let svg = &svg[..svg.find("</svg>").unwrap()];
        let mut boxes: Vec<(f64, f64, f64, String)> = Vec::new();
        for t in svg.split("<text ").skip(1) {
            let head = &t[..t.find('>').unwrap()];
            if !(head.contains("class=\"la\"") || head.contains("class=\"lb\""))
                || !head.contains("text-anchor=\"middle\"")
            {
                continue;
            }
            let attr = |k: &str| -> f64 {
                let i = head.find(&format!("{k}=\"")).unwrap() + k.len() + 2;
                head[i..i + head[i..].find('"').unwrap()].parse().unwrap()
            };
            let text = t[t.find('>').unwrap() + 1..t.find("</text>").unwrap()].to_string();
            let w = 7.4 * text.chars().count() as f64;
            boxes.push((attr("x"), attr("y"), w, text));
        }
        labels_seen += boxes.len();
        for (i, a) in boxes.iter().enumerate() {
            for b in &boxes[i + 1..] {
                let apart = (a.0 - b.0).abs() >= 0.5 * (a.2 + b.2) || (a.1 - b.1).abs() >= 11.0;
                assert!(apart, "labels overlap: {a:?} {b:?}");
            }
        }
    }
    assert!(labels_seen > 20, "{labels_seen} labels");
}
