//! `rotordaq import`: simulated logs exported to CSV and WAV come back with
//! the same peaks, speeds and diagnosis; NumPy and MATLAB files written here
//! by small independent writers come back with their exact values; every
//! class of bad input is a clear error, with no output file left behind.

use rotordaq::config::{DEFAULT_RUN, LoadedRun};
use rotordaq::import::{ImportOptions, Mapping, import_to_mcap};
use rotordaq::pipeline::{PipelineOptions, simulate_to_mcap};
use rotordaq::recording::Recording;
use rotordaq::report::{AnalyzeOptions, Report, analyze};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("import")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn bin(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rotordaq"))
        .args(args)
        .output()
        .unwrap()
}

/// A 1 s simulated log of the paper's case 1 (loose), made once.
fn simulated() -> &'static (PathBuf, Recording, Report) {
    static S: std::sync::OnceLock<(PathBuf, Recording, Report)> = std::sync::OnceLock::new();
    S.get_or_init(|| {
        let d = dir("sim");
        let mut loaded = LoadedRun::embedded(DEFAULT_RUN).unwrap();
        loaded.run.solver.duration = 1.0;
        loaded.run.solver.run_in = 0.2;
        let out = d.join("sim.mcap");
        let opts = PipelineOptions {
            truth: false,
            ..PipelineOptions::default()
        };
        simulate_to_mcap(&loaded, &out, &opts).unwrap();
        let rec = Recording::open(&out).unwrap();
        let rep = analyze(&rec, &AnalyzeOptions::default()).unwrap();
        (out, rec, rep)
    })
}

/// A mapping that restores the original's sensor table; `source(k, name)`
/// gives the column/channel of the k-th waveform.
fn mapping_from(rec: &Recording, source: impl Fn(usize, &str) -> String, extra: &str) -> String {
    let table: Vec<serde_json::Value> =
        serde_json::from_str(&rec.metadata["daq"]["channels"]).unwrap();
    let mut m = String::from(extra);
    for (k, w) in rec.waveforms.iter().enumerate() {
        let c = table.iter().find(|c| c["name"] == w.name.as_str()).unwrap();
        m += &format!(
            "\n[[channel]]\nsource = \"{}\"\nname = \"{}\"\nkind = \"{}\"\nunit = \"{}\"\nangle_deg = {:?}\n",
            source(k, &w.name),
            w.name,
            c["kind"].as_str().unwrap(),
            w.unit,
            c["angle_deg"].as_f64().unwrap_or(0.0),
        );
        if let Some(n) = c["node"].as_u64() {
            m += &format!("node = {n}\n");
        }
        if let Some(p) = c["pedestal"].as_str() {
            m += &format!("plane = \"{p}\"\n");
        }
        if let Some(s) = c["shaft"].as_str() {
            m += &format!("shaft = \"{s}\"\n");
        }
    }
    m
}

fn faults(r: &Report) -> Vec<(String, String, String)> {
    r.diagnosis
        .iter()
        .map(|f| (f.location.clone(), f.shaft.clone(), f.fault.clone()))
        .collect()
}

/// Same peaks (frequency exactly, amplitude to `rel`), same orders to
/// `order_rel`, same diagnosis, speeds to 0.05 %.
fn assert_same_analysis(a: &Report, b: &Report, rel: f64, order_rel: f64) {
    assert_eq!(a.speeds.shafts.len(), b.speeds.shafts.len());
    for (x, y) in a.speeds.shafts.iter().zip(&b.speeds.shafts) {
        assert_eq!(x.name, y.name);
        assert!(
            (x.rpm / y.rpm - 1.0).abs() < 5e-4,
            "{}: {} vs {} rpm",
            x.name,
            x.rpm,
            y.rpm
        );
    }
    assert_eq!(b.speeds.source, "keyphasor");
    assert_eq!(a.channels.len(), b.channels.len());
    for (ca, cb) in a.channels.iter().zip(&b.channels) {
        assert_eq!(ca.name, cb.name);
        assert_eq!(ca.kind, cb.kind);
        assert_eq!(ca.location, cb.location);
        assert_eq!(ca.samples, cb.samples);
        assert_eq!(ca.peaks.len(), cb.peaks.len(), "{}", ca.name);
        for (p, q) in ca.peaks.iter().zip(&cb.peaks) {
            assert!(
                (p.frequency_hz - q.frequency_hz).abs() < 1e-6,
                "{}: {} vs {} Hz",
                ca.name,
                p.frequency_hz,
                q.frequency_hz
            );
            assert!(
                (p.amplitude - q.amplitude).abs() <= rel * p.amplitude.abs(),
                "{}: {} vs {}",
                ca.name,
                p.amplitude,
                q.amplitude
            );
        }
        // Orders are read at each log's own speeds (keyphasor events
        // simulated vs detected), so lines well above the noise floor agree
        // to `order_rel`; readings near the floor are noise and may not.
        let floor = ca.spectrum.noise_floor;
        for (p, q) in ca.orders.iter().zip(&cb.orders) {
            assert_eq!(p.label, q.label);
            if !(p.amplitude > 10.0 * floor) {
                continue;
            }
            assert!(
                (p.amplitude - q.amplitude).abs() <= order_rel * p.amplitude.abs(),
                "{} {}: {} vs {}",
                ca.name,
                p.label,
                p.amplitude,
                q.amplitude
            );
        }
    }
    assert_eq!(a.orbits.len(), b.orbits.len());
    assert!(!a.diagnosis.is_empty());
    assert_eq!(faults(a), faults(b));
}

/// The imported keyphasor events lie within a sample of the simulated ones
/// once the keyphasor channel's DAQ delay (anti-alias filter group delay
/// plus multiplex delay, from the simulated sensor table) is allowed for:
/// the simulated events are the true notch instants, the waveform shows
/// the notch that much later.
fn assert_keyphasors_match(a: &Recording, b: &Recording) {
    let fs = a.waveforms[0].sample_rate();
    let table: Vec<serde_json::Value> =
        serde_json::from_str(&a.metadata["daq"]["channels"]).unwrap();
    for shaft in ["inner", "outer"] {
        let kp = table
            .iter()
            .find(|c| c["kind"] == "keyphasor" && c["shaft"] == shaft)
            .unwrap();
        let delay = kp["filter_delay"].as_f64().unwrap() + kp["sample_delay"].as_f64().unwrap();
        let topic = format!("/daq/keyphasor/{shaft}");
        let ta: Vec<f64> = a
            .json_messages(&topic)
            .unwrap()
            .iter()
            .map(|(_, v)| v["time"].as_f64().unwrap())
            .collect();
        let tb: Vec<f64> = b
            .json_messages(&topic)
            .unwrap()
            .iter()
            .map(|(_, v)| v["time"].as_f64().unwrap())
            .collect();
        assert!(
            tb.len() + 2 >= ta.len(),
            "{shaft}: {} vs {}",
            tb.len(),
            ta.len()
        );
        for t in &tb {
            let d = ta
                .iter()
                .map(|x| (x + delay - t).abs())
                .fold(f64::INFINITY, f64::min);
            assert!(
                d < 1.0 / fs,
                "{shaft}: event at {t} s is {d} s from any simulated one"
            );
        }
    }
}

fn import(input: &Path, map_text: &str, out: &Path) -> (Recording, Report) {
    let map_path = input.with_extension("toml");
    std::fs::write(&map_path, map_text).unwrap();
    let m = Mapping::from_file(&map_path).unwrap();
    let s = import_to_mcap(input, Some(&m), out, &ImportOptions::default()).unwrap();
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    let rec = Recording::open(out).unwrap();
    let rep = analyze(&rec, &AnalyzeOptions::default()).unwrap();
    (rec, rep)
}

#[test]
fn csv_round_trip_same_peaks_speeds_and_diagnosis() {
    let (mcap, orig, rep) = simulated();
    let d = dir("csv_rt");
    let csv = d.join("run.csv");
    let o = bin(&[
        "export",
        mcap.to_str().unwrap(),
        "--format",
        "csv",
        "-o",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let map = mapping_from(orig, |_, n| n.to_string(), "");
    let (rec, back) = import(&csv, &map, &d.join("back.mcap"));
    // The log says what it is.
    assert_eq!(rec.is_simulated(), Some(false));
    let run = &rec.metadata["run"];
    assert_eq!(run["experimental"], "true");
    assert_eq!(run["source_format"], "csv");
    assert_eq!(run["source_sha256"].len(), 64);
    assert!(run["source_file"].ends_with("run.csv"));
    // CSV keeps 10 significant digits: values to 5e-10 relative.
    for w in &orig.waveforms {
        let (a, b) = (
            orig.waveform(&w.name).unwrap(),
            rec.waveform(&w.name).unwrap(),
        );
        assert_eq!(a.values.len(), b.values.len());
        assert!((a.dt - b.dt).abs() < 1e-15, "{} vs {}", a.dt, b.dt);
        let peak = a.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (x, y) in a.values.iter().zip(&b.values) {
            assert!(
                (x - y).abs() <= 5e-10 * x.abs() + 1e-12 * peak,
                "{x} vs {y}"
            );
        }
        let info = rec.waveforms.iter().find(|x| x.name == w.name).unwrap();
        assert_eq!(info.format, "f64le");
    }
    assert_keyphasors_match(orig, &rec);
    assert_same_analysis(rep, &back, 1e-6, 2e-3);
}

#[test]
fn wav_float32_round_trip_same_peaks_speeds_and_diagnosis() {
    let (mcap, orig, rep) = simulated();
    let d = dir("wav_rt");
    let wav = d.join("run.wav");
    let o = bin(&[
        "export",
        mcap.to_str().unwrap(),
        "--format",
        "wav",
        "-o",
        wav.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let map = mapping_from(orig, |k, _| format!("ch{k}"), "");
    let (rec, back) = import(&wav, &map, &d.join("back.mcap"));
    for w in &orig.waveforms {
        let (a, b) = (
            orig.waveform(&w.name).unwrap(),
            rec.waveform(&w.name).unwrap(),
        );
        // float32 WAV: each value is the f32 nearest the original
        for (x, y) in a.values.iter().zip(&b.values) {
            assert_eq!(*y, *x as f32 as f64);
        }
        let info = rec.waveforms.iter().find(|x| x.name == w.name).unwrap();
        assert_eq!(info.format, "f32le");
    }
    assert_keyphasors_match(orig, &rec);
    assert_same_analysis(rep, &back, 1e-5, 2e-3);
}

#[test]
fn wav_int16_round_trip_keeps_the_adc_codes() {
    let (mcap, orig, rep) = simulated();
    let d = dir("wav16_rt");
    let wav = d.join("run16.wav");
    let o = bin(&[
        "export",
        mcap.to_str().unwrap(),
        "--format",
        "wav",
        "--wav-sample",
        "int16",
        "-o",
        wav.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The codes are ADC codes: sensitivity = codes per engineering unit.
    let mut map = mapping_from(orig, |k, _| format!("ch{k}"), "");
    for w in &orig.waveforms {
        let (scale, offset) = orig.block_scale(&w.name).unwrap();
        map = map.replacen(
            &format!("name = \"{}\"\n", w.name),
            &format!(
                "name = \"{}\"\nsensitivity = {:e}\nbias = {:e}\n",
                w.name,
                1.0 / scale,
                -offset / scale
            ),
            1,
        );
    }
    let (rec, back) = import(&wav, &map, &d.join("back.mcap"));
    for w in &orig.waveforms {
        let info = rec.waveforms.iter().find(|x| x.name == w.name).unwrap();
        assert_eq!(info.format, "s16le");
        let (a, b) = (
            orig.waveform(&w.name).unwrap(),
            rec.waveform(&w.name).unwrap(),
        );
        let (scale, _) = orig.block_scale(&w.name).unwrap();
        for (x, y) in a.values.iter().zip(&b.values) {
            assert!(
                (x - y).abs() <= 1e-9 * scale.abs(),
                "{}: {x} vs {y}",
                w.name
            );
        }
    }
    assert_same_analysis(rep, &back, 1e-9, 2e-3);
}

#[test]
fn european_csv_semicolons_decimal_commas_and_ms_time() {
    let d = dir("euro");
    let csv = d.join("logger.csv");
    let mut text = String::from("# exported by a logger\nZeit [ms];Kanal 1 [V];Kanal 2 [V]\n");
    for k in 0..2000 {
        let t = k as f64 * 0.5; // 2 kHz
        let a = (k as f64 * 0.01).sin();
        text += &format!("{};{};{}\n", t, a, -(k as f64) * 1e-3).replace('.', ",");
    }
    std::fs::write(&csv, text).unwrap();
    let map = "[source]\ntime_column = \"Zeit\"\n[[channel]]\nsource = \"Kanal 1\"\nname = \"k1\"\n\
               kind = \"accelerometer\"\nsensitivity = 0.1\nunit = \"g\"\n[[channel]]\nsource = \"Kanal 2\"\nname = \"k2\"\n";
    std::fs::write(d.join("m.toml"), map).unwrap();
    let m = Mapping::from_file(&d.join("m.toml")).unwrap();
    let out = d.join("out.mcap");
    let s = import_to_mcap(&csv, Some(&m), &out, &ImportOptions::default()).unwrap();
    assert_eq!(s.channels[0].sample_rate_hz, 2000.0);
    assert_eq!(s.channels[0].unit, "g");
    assert_eq!(s.channels[1].unit, "V");
    let rec = Recording::open(&out).unwrap();
    let k1 = rec.waveform("k1").unwrap();
    let k2 = rec.waveform("k2").unwrap();
    assert_eq!(k1.values.len(), 2000);
    for k in 0..2000 {
        // value / sensitivity, exactly as printed (Rust prints the shortest
        // round-tripping decimal)
        let a = (k as f64 * 0.01).sin();
        assert!((k1.values[k] - a / 0.1).abs() <= 1e-15 * (a / 0.1).abs().max(1.0));
        assert_eq!(k2.values[k], -(k as f64) * 1e-3);
    }
}

#[test]
fn tachometer_pulse_train_becomes_keyphasor_events() {
    // 4 pulses per revolution at 1800 rpm (30 rev/s), 20 kHz, 25 % duty,
    // plus a 1X vibration.
    let d = dir("tach");
    let csv = d.join("tach.csv");
    let fs = 20_000.0;
    let mut text = String::from("time,tach (V),acc (g)\n");
    for k in 0..40_000 {
        let t = k as f64 / fs;
        let ph = (t * 30.0 * 4.0).fract();
        let tach = if ph < 0.25 { 5.0 } else { 0.0 };
        let acc = (2.0 * std::f64::consts::PI * 30.0 * t).sin();
        text += &format!("{t:.6},{tach},{acc:.6}\n");
    }
    std::fs::write(&csv, text).unwrap();
    let map = "[[channel]]\nsource = \"tach\"\nkind = \"tachometer\"\npulses_per_rev = 4\nshaft = \"motor\"\n\
               [[channel]]\nsource = \"acc\"\nkind = \"accelerometer\"\nshaft = \"motor\"\n";
    let (rec, rep) = import(&csv, map, &d.join("tach.mcap"));
    let ev = &rec.json_messages("/daq/keyphasor/motor").unwrap();
    // 2 s = 60 revolutions; the first marks the start (no speed yet)
    assert!((58..=59).contains(&ev.len()), "{}", ev.len());
    // Square edges are placed to within half a sample, so one revolution
    // (666.7 samples) is timed to +-1 sample: +-2.7 rpm per event.
    for (k, (_, v)) in ev.iter().enumerate() {
        let rpm = v["speed_rpm"].as_f64().unwrap();
        assert!((rpm - 1800.0).abs() < 3.0, "{rpm}");
        assert_eq!(v["revolution"].as_u64().unwrap(), k as u64 + 1);
        // every 4th pulse centre: t = (j + 0.125) / 120 s for j = 4 (k + 1) + j0
        let t = v["time"].as_f64().unwrap();
        let j = t * 120.0 - 0.125;
        assert!((j - j.round()).abs() < 0.02, "{t}");
    }
    assert_eq!(rep.speeds.source, "keyphasor");
    assert!((rep.speeds.shafts[0].rpm - 1800.0).abs() < 3.0);
    // Over all revolutions the timing errors cancel.
    let (t0, t1) = (
        ev[0].1["time"].as_f64().unwrap(),
        ev[ev.len() - 1].1["time"].as_f64().unwrap(),
    );
    let mean_rpm = 60.0 * (ev.len() - 1) as f64 / (t1 - t0);
    assert!((mean_rpm - 1800.0).abs() < 0.05, "{mean_rpm}");
}

#[test]
fn no_mapping_gives_generic_channels_and_a_warning() {
    let d = dir("nomap");
    let csv = d.join("plain.csv");
    let mut text = String::from("t,a,b (mm)\n");
    for k in 0..100 {
        text += &format!("{},{},{}\n", k as f64 * 1e-3, k, -k);
    }
    std::fs::write(&csv, text).unwrap();
    let out = d.join("plain.mcap");
    let s = import_to_mcap(&csv, None, &out, &ImportOptions::default()).unwrap();
    assert_eq!(s.warnings.len(), 1);
    assert!(s.warnings[0].contains("no mapping"), "{}", s.warnings[0]);
    assert_eq!(s.channels.len(), 2);
    assert_eq!(s.channels[0].unit, "unknown");
    assert_eq!(s.channels[1].unit, "mm");
    assert_eq!(s.channels[0].sample_rate_hz, 1000.0);
    let rec = Recording::open(&out).unwrap();
    let table: Vec<serde_json::Value> =
        serde_json::from_str(&rec.metadata["daq"]["channels"]).unwrap();
    assert_eq!(table[0]["kind"], "generic");
    assert_eq!(rec.waveform("b").unwrap().values[7], -7.0);
    // The CLI prints the warning and succeeds.
    let o = bin(&["import", csv.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("warning:"));
}

/// A log imported without a mapping cannot be analysed, and `analyze` says
/// how to fix it (listing the channels with their kinds); `import --kind
/// accelerometer --unit m/s^2` makes the same CSV analysable, and the 1X of
/// its 25 Hz tone comes out at the written amplitude. Pulse kinds and
/// unknown kinds are refused, naming what is expected.
#[test]
fn import_kind_makes_an_unmapped_log_analysable() {
    let d = dir("kind");
    let csv = d.join("acc.csv");
    let fs = 5120.0;
    let mut text = String::from("t,acc\n");
    for k in 0..(4.0 * fs) as usize {
        let t = k as f64 / fs;
        text += &format!(
            "{t},{}\n",
            2.0 * (2.0 * std::f64::consts::PI * 25.0 * t).sin()
        );
    }
    std::fs::write(&csv, text).unwrap();
    let plain = d.join("plain.mcap");
    assert!(
        bin(&[
            "import",
            csv.to_str().unwrap(),
            "-o",
            plain.to_str().unwrap()
        ])
        .status
        .success()
    );
    let o = bin(&[
        "analyze",
        plain.to_str().unwrap(),
        "--speed",
        "shaft=1500rpm",
    ]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("acc (generic, unknown)") && e.contains("--kind accelerometer"),
        "{e}"
    );

    let acc = d.join("acc.mcap");
    let o = bin(&[
        "import",
        csv.to_str().unwrap(),
        "--kind",
        "accelerometer",
        "--unit",
        "m/s^2",
        "-o",
        acc.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let js = d.join("r.json");
    let o = bin(&[
        "analyze",
        acc.to_str().unwrap(),
        "--speed",
        "shaft=1500rpm",
        "--json",
        js.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&js).unwrap()).unwrap();
    let ch = &r["channels"][0];
    assert_eq!(ch["kind"], "accelerometer");
    assert_eq!(ch["unit"], "m/s^2");
    let x1 = ch["orders"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["label"].as_str().is_some_and(|l| l.starts_with("1X")))
        .unwrap();
    let a = x1["amplitude"].as_f64().unwrap();
    assert!((a - 2.0).abs() < 0.02, "1X amplitude {a} (written 2.0)");

    for (k, want) in [
        ("keyphasor", "needs a mapping"),
        ("seismic", "expected proximity"),
    ] {
        let o = bin(&[
            "import",
            csv.to_str().unwrap(),
            "--kind",
            k,
            "-o",
            d.join("x.mcap").to_str().unwrap(),
        ]);
        assert!(!o.status.success());
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(want), "{k}: {e}");
    }
}

// ---------------------------------------------------------------- writers

/// A `.npy` (version 1) of `descr`, `shape`, raw little- or big-endian
/// `data`, padded to 64 bytes as numpy does.
fn npy(descr: &str, fortran: bool, shape: &[usize], data: &[u8]) -> Vec<u8> {
    let shape_txt = match shape {
        [n] => format!("({n},)"),
        s => format!(
            "({})",
            s.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut h = format!(
        "{{'descr': '{descr}', 'fortran_order': {}, 'shape': {shape_txt}, }}",
        if fortran { "True" } else { "False" }
    );
    while (10 + h.len() + 1) % 64 != 0 {
        h.push(' ');
    }
    h.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(h.len() as u16).to_le_bytes());
    out.extend_from_slice(h.as_bytes());
    out.extend_from_slice(data);
    out
}

/// A zip of `(name, bytes)` members, stored or raw-deflated.
fn zip(members: &[(&str, Vec<u8>)], deflate: bool) -> Vec<u8> {
    let mut out = Vec::new();
    let mut central = Vec::new();
    for (name, data) in members {
        let crc = crc32fast::hash(data);
        let body = if deflate {
            let mut e = flate2::write::DeflateEncoder::new(Vec::new(), flate2::Compression::new(6));
            e.write_all(data).unwrap();
            e.finish().unwrap()
        } else {
            data.clone()
        };
        let method: u16 = if deflate { 8 } else { 0 };
        let off = out.len() as u32;
        let head = |sig: u32, central: bool| {
            let mut h = sig.to_le_bytes().to_vec();
            if central {
                h.extend_from_slice(&20u16.to_le_bytes());
            }
            h.extend_from_slice(&20u16.to_le_bytes());
            h.extend_from_slice(&0u16.to_le_bytes());
            h.extend_from_slice(&method.to_le_bytes());
            h.extend_from_slice(&[0, 0, 0x21, 0]); // time, date
            h.extend_from_slice(&crc.to_le_bytes());
            h.extend_from_slice(&(body.len() as u32).to_le_bytes());
            h.extend_from_slice(&(data.len() as u32).to_le_bytes());
            h.extend_from_slice(&(name.len() as u16).to_le_bytes());
            h.extend_from_slice(&0u16.to_le_bytes());
            if central {
                h.extend_from_slice(&[0; 6]); // comment length, disk, internal attrs
                h.extend_from_slice(&0u32.to_le_bytes()); // external attrs
                h.extend_from_slice(&off.to_le_bytes());
            }
            h.extend_from_slice(name.as_bytes());
            h
        };
        out.extend(head(0x0403_4b50, false));
        out.extend_from_slice(&body);
        central.extend(head(0x0201_4b50, true));
    }
    let cd_off = out.len() as u32;
    out.extend_from_slice(&central);
    out.extend_from_slice(&0x0605_4b50u32.to_le_bytes());
    out.extend_from_slice(&[0; 4]);
    out.extend_from_slice(&(members.len() as u16).to_le_bytes());
    out.extend_from_slice(&(members.len() as u16).to_le_bytes());
    out.extend_from_slice(&(central.len() as u32).to_le_bytes());
    out.extend_from_slice(&cd_off.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out
}

fn le<T: Copy>(v: &[T], f: impl Fn(T) -> Vec<u8>) -> Vec<u8> {
    v.iter().flat_map(|&x| f(x)).collect()
}

fn values(out: &Path, name: &str) -> Vec<f64> {
    Recording::open(out).unwrap().waveform(name).unwrap().values
}

fn format_of(out: &Path, name: &str) -> String {
    let r = Recording::open(out).unwrap();
    r.waveforms
        .iter()
        .find(|w| w.name == name)
        .unwrap()
        .format
        .clone()
}

fn rate(hz: f64) -> ImportOptions {
    ImportOptions {
        sample_rate_hz: Some(hz),
        ..ImportOptions::default()
    }
}

#[test]
fn npy_files_import_with_their_exact_values() {
    let d = dir("npy");
    let n = 500;
    let a: Vec<f64> = (0..n * 3).map(|i| (i as f64 * 0.37).sin() * 1e-3).collect();
    // (n, 3) C order: rows are samples
    std::fs::write(
        d.join("m.npy"),
        npy(
            "<f8",
            false,
            &[n, 3],
            &le(&a, |x: f64| x.to_le_bytes().to_vec()),
        ),
    )
    .unwrap();
    let out = d.join("m.mcap");
    import_to_mcap(&d.join("m.npy"), None, &out, &rate(1000.0)).unwrap();
    for c in 0..3 {
        let v = values(&out, &format!("m[{c}]"));
        assert_eq!(v.len(), n);
        for k in 0..n {
            assert_eq!(v[k], a[k * 3 + c]);
        }
    }
    assert_eq!(format_of(&out, "m[0]"), "f64le");
    // (3, n) Fortran order, big-endian f4: rows are channels by the longer axis
    let b: Vec<f32> = (0..n * 3).map(|i| i as f32 * 0.25 - 7.0).collect();
    std::fs::write(
        d.join("f.npy"),
        npy(
            ">f4",
            true,
            &[3, n],
            &le(&b, |x: f32| x.to_be_bytes().to_vec()),
        ),
    )
    .unwrap();
    let out = d.join("f.mcap");
    import_to_mcap(&d.join("f.npy"), None, &out, &rate(1000.0)).unwrap();
    for r in 0..3 {
        let v = values(&out, &format!("f[{r}]"));
        for k in 0..n {
            // element (r, k) of a Fortran array sits at k * 3 + r
            assert_eq!(v[k], b[k * 3 + r] as f64);
        }
    }
    assert_eq!(format_of(&out, "f[1]"), "f32le");
    // int16 vector: codes kept as s16le
    let c: Vec<i16> = (0..n as i32)
        .map(|i| (i * 131 % 65536 - 32768) as i16)
        .collect();
    std::fs::write(
        d.join("c.npy"),
        npy(
            "<i2",
            false,
            &[n],
            &le(&c, |x: i16| x.to_le_bytes().to_vec()),
        ),
    )
    .unwrap();
    let out = d.join("c.mcap");
    import_to_mcap(&d.join("c.npy"), None, &out, &rate(1000.0)).unwrap();
    let v = values(&out, "c");
    assert_eq!(v, c.iter().map(|&x| x as f64).collect::<Vec<_>>());
    assert_eq!(format_of(&out, "c"), "s16le");
}

#[test]
fn npz_stored_and_deflated_import_with_their_exact_values() {
    let d = dir("npz");
    let n = 3000;
    let de: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos()).collect();
    let fe: Vec<i32> = (0..n as i32).map(|i| i * 1000 - 7).collect();
    let members = [
        (
            "DE.npy",
            npy(
                "<f8",
                false,
                &[n, 1],
                &le(&de, |x: f64| x.to_le_bytes().to_vec()),
            ),
        ),
        (
            "FE.npy",
            npy(
                "<i4",
                false,
                &[n],
                &le(&fe, |x: i32| x.to_le_bytes().to_vec()),
            ),
        ),
        ("RPM.npy", npy("<f8", false, &[1], &1797.0f64.to_le_bytes())),
    ];
    for deflate in [false, true] {
        let p = d.join(format!("x{deflate}.npz"));
        std::fs::write(&p, zip(&members, deflate)).unwrap();
        let map = "[source]\nsample_rate_hz = 12000.0\n[[channel]]\nsource = \"DE\"\nkind = \"accelerometer\"\nunit = \"g\"\n\
                   [[channel]]\nsource = \"FE\"\n";
        std::fs::write(d.join("m.toml"), map).unwrap();
        let m = Mapping::from_file(&d.join("m.toml")).unwrap();
        let out = d.join(format!("x{deflate}.mcap"));
        let s = import_to_mcap(&p, Some(&m), &out, &ImportOptions::default()).unwrap();
        // RPM (one element) is not a waveform
        assert_eq!(s.channels.len(), 2, "{:?}", s.channels);
        assert_eq!(s.channels[0].sample_rate_hz, 12000.0);
        assert_eq!(values(&out, "DE"), de);
        assert_eq!(
            values(&out, "FE"),
            fe.iter().map(|&x| x as f64).collect::<Vec<_>>()
        );
        assert_eq!(format_of(&out, "FE"), "s32le");
    }
}

/// MAT level-5 writer: header, then elements.
struct Mat(Vec<u8>);

fn tag(t: u32, n: usize) -> Vec<u8> {
    [t.to_le_bytes(), (n as u32).to_le_bytes()].concat()
}

fn padded(mut v: Vec<u8>) -> Vec<u8> {
    while !v.len().is_multiple_of(8) {
        v.push(0);
    }
    v
}

/// A miMATRIX element: class, dims, name, real part (type, bytes).
fn mi_matrix(class: u8, dims: &[u32], name: &str, data_type: u32, data: &[u8]) -> Vec<u8> {
    let mut body = tag(6, 8);
    body.extend_from_slice(&(class as u32).to_le_bytes());
    body.extend_from_slice(&0u32.to_le_bytes());
    body.extend(tag(5, 4 * dims.len()));
    body.extend(padded(dims.iter().flat_map(|d| d.to_le_bytes()).collect()));
    if name.len() <= 4 {
        // small data element format
        body.extend_from_slice(&(1u32 | (name.len() as u32) << 16).to_le_bytes());
        let mut b = name.as_bytes().to_vec();
        b.resize(4, 0);
        body.extend(b);
    } else {
        body.extend(tag(1, name.len()));
        body.extend(padded(name.as_bytes().to_vec()));
    }
    body.extend(tag(data_type, data.len()));
    body.extend(padded(data.to_vec()));
    let mut e = tag(14, body.len());
    e.extend(body);
    e
}

impl Mat {
    fn new() -> Self {
        let mut h = b"MATLAB 5.0 MAT-file, written by rotordaq tests".to_vec();
        h.resize(116, b' ');
        h.extend_from_slice(&[0; 8]);
        h.extend_from_slice(&0x0100u16.to_le_bytes());
        h.extend_from_slice(b"IM");
        Mat(h)
    }
    fn add(mut self, element: Vec<u8>, compress: bool) -> Self {
        if compress {
            let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::new(6));
            e.write_all(&element).unwrap();
            let z = e.finish().unwrap();
            self.0.extend(tag(15, z.len()));
            self.0.extend(z);
        } else {
            self.0.extend(element);
        }
        self
    }
}

#[test]
fn mat_level5_plain_and_compressed_import_with_their_exact_values() {
    let d = dir("mat");
    let n = 2000usize;
    // 2 columns of doubles, column-major: column c is contiguous
    let x: Vec<f64> = (0..2 * n).map(|i| (i as f64 * 0.013).sin()).collect();
    let y: Vec<f32> = (0..n).map(|i| i as f32 * -0.5).collect();
    let z: Vec<i16> = (0..n as i32).map(|i| (i % 200 - 100) as i16).collect();
    let mat = Mat::new()
        .add(
            mi_matrix(
                6,
                &[n as u32, 2],
                "X097_DE_time",
                9,
                &le(&x, |v: f64| v.to_le_bytes().to_vec()),
            ),
            false,
        )
        .add(
            mi_matrix(
                7,
                &[1, n as u32],
                "fe",
                7,
                &le(&y, |v: f32| v.to_le_bytes().to_vec()),
            ),
            true,
        )
        // a double array stored as int16, as MATLAB does to save space
        .add(
            mi_matrix(
                6,
                &[n as u32, 1],
                "ba",
                3,
                &le(&z, |v: i16| v.to_le_bytes().to_vec()),
            ),
            true,
        )
        .add(
            mi_matrix(6, &[1, 1], "RPM", 9, &1797.0f64.to_le_bytes()),
            true,
        );
    let p = d.join("x.mat");
    std::fs::write(&p, &mat.0).unwrap();
    let out = d.join("x.mcap");
    let s = import_to_mcap(&p, None, &out, &rate(12000.0)).unwrap();
    let names: Vec<&str> = s.channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["X097_DE_time[0]", "X097_DE_time[1]", "fe", "ba"]);
    assert_eq!(values(&out, "X097_DE_time[0]"), x[..n]);
    assert_eq!(values(&out, "X097_DE_time[1]"), x[n..]);
    assert_eq!(
        values(&out, "fe"),
        y.iter().map(|&v| v as f64).collect::<Vec<_>>()
    );
    assert_eq!(
        values(&out, "ba"),
        z.iter().map(|&v| v as f64).collect::<Vec<_>>()
    );
    assert_eq!(format_of(&out, "fe"), "f32le");
    assert_eq!(format_of(&out, "ba"), "s16le");
}

/// MAT-files written by `scipy.io.savemat` (plain and compressed; script
/// `tests/interop/write_mat.py`, run with the interop venv's Python that
/// `.ci/run` makes, `ROTORDAQ_PYTHON`): every variable's values come back
/// exactly, in its own storage format, and the scalar is skipped.
#[test]
fn scipy_savemat_files_import_with_their_exact_values() {
    let py = match std::env::var("ROTORDAQ_PYTHON") {
        Ok(p) => p,
        Err(_) if std::env::var_os("CI").is_some() => {
            panic!("CI: ROTORDAQ_PYTHON must point to the interop venv's python")
        }
        Err(_) => {
            eprintln!("ROTORDAQ_PYTHON not set: the scipy cross-check is skipped outside CI");
            return;
        }
    };
    let d = dir("scipy_mat");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/write_mat.py");
    let o = Command::new(&py).arg(&script).arg(&d).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m = |k: usize, j: usize| (((7919 * k + 104_729 * j) % 2001) as f64 - 1000.0) / 64.0;
    for name in ["plain", "compressed"] {
        let p = d.join(format!("scipy_{name}.mat"));
        let out = d.join(format!("scipy_{name}.mcap"));
        let s = import_to_mcap(&p, None, &out, &rate(1000.0)).unwrap();
        let names: Vec<&str> = s.channels.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["m[0]", "m[1]", "m[2]", "i", "f"], "{name}");
        for j in 0..3 {
            let want: Vec<f64> = (0..1000).map(|k| m(k, j)).collect();
            assert_eq!(values(&out, &format!("m[{j}]")), want, "{name} m[{j}]");
            assert_eq!(format_of(&out, &format!("m[{j}]")), "f64le");
        }
        let want: Vec<f64> = (0..3000)
            .map(|k| ((37 * k) % 65536 - 32768) as f64)
            .collect();
        assert_eq!(values(&out, "i"), want, "{name} i");
        assert_eq!(format_of(&out, "i"), "s16le");
        let want: Vec<f64> = (0..1500).map(|k| (k % 1024 - 512) as f64 / 8.0).collect();
        assert_eq!(values(&out, "f"), want, "{name} f");
        assert_eq!(format_of(&out, "f"), "f32le");
    }
}

// ------------------------------------------------------------- bad input

/// Runs the CLI expecting failure; returns stderr. No panic, no output and
/// no temporary left in the directory.
fn fails(args: &[&str], out_dir: &Path) -> String {
    let before: Vec<_> = std::fs::read_dir(out_dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    let o = bin(args);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    let after: Vec<_> = std::fs::read_dir(out_dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(before, after, "the failed import left files behind");
    err
}

fn csv_with(d: &Path, name: &str, bad_line: usize, bad: &str) -> PathBuf {
    let p = d.join(name);
    let mut text = String::from("time,a,b\n");
    for k in 0..20_000 {
        if k + 2 == bad_line {
            text += bad;
            text += "\n";
        } else {
            text += &format!("{},{},{}\n", k as f64 / 1000.0, k, k % 7);
        }
    }
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn ragged_csv_row_names_the_line() {
    let d = dir("bad_ragged");
    // far enough down that the output has been written to for a while
    let p = csv_with(&d, "r.csv", 15_000, "14.998,1");
    let out = d.join("r.mcap");
    let err = fails(
        &["import", p.to_str().unwrap(), "-o", out.to_str().unwrap()],
        &d,
    );
    assert!(
        err.contains("r.csv: line 15000: 2 fields, expected 3"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn non_numeric_csv_cell_names_line_and_column() {
    let d = dir("bad_cell");
    let p = csv_with(&d, "n.csv", 9_001, "8.999,12,oops");
    let out = d.join("n.mcap");
    let err = fails(
        &["import", p.to_str().unwrap(), "-o", out.to_str().unwrap()],
        &d,
    );
    assert!(
        err.contains("n.csv: line 9001: column 3 (`b`): `oops` is not a number"),
        "{err}"
    );
}

#[test]
fn non_numeric_mat_variable_is_named() {
    let d = dir("bad_mat");
    let text: Vec<u8> = "hello"
        .encode_utf16()
        .flat_map(|c| c.to_le_bytes())
        .collect();
    let mat = Mat::new()
        .add(mi_matrix(6, &[100, 1], "x", 9, &[0u8; 800]), false)
        .add(mi_matrix(4, &[1, 5], "label", 4, &text), true);
    let p = d.join("c.mat");
    std::fs::write(&p, &mat.0).unwrap();
    let out = d.join("c.mcap");
    let err = fails(
        &[
            "import",
            p.to_str().unwrap(),
            "--rate",
            "1000",
            "-o",
            out.to_str().unwrap(),
        ],
        &d,
    );
    assert!(
        err.contains("c.mat: variable `label`: a char array (class 4), expected a numeric array"),
        "{err}"
    );
    // Selecting the numeric variable imports it.
    std::fs::write(
        d.join("m.toml"),
        "[source]\nvariables = [\"x\"]\nsample_rate_hz = 1000.0\n",
    )
    .unwrap();
    let m = Mapping::from_file(&d.join("m.toml")).unwrap();
    import_to_mcap(&p, Some(&m), &out, &ImportOptions::default()).unwrap();
    assert_eq!(values(&out, "x"), vec![0.0; 100]);
}

#[test]
fn truncated_npy_is_reported() {
    let d = dir("bad_npy");
    let data: Vec<u8> = (0..1000).flat_map(|i| (i as f64).to_le_bytes()).collect();
    let full = npy("<f8", false, &[1000], &data);
    let p = d.join("t.npy");
    std::fs::write(&p, &full[..full.len() - 3000]).unwrap();
    let out = d.join("t.mcap");
    let err = fails(
        &[
            "import",
            p.to_str().unwrap(),
            "--rate",
            "100",
            "-o",
            out.to_str().unwrap(),
        ],
        &d,
    );
    assert!(
        err.contains("t.npy: array: shape [1000] of `<f8` needs 8000 bytes of data, only 5000 present: the file is truncated"),
        "{err}"
    );
    // A cut .npz loses its central directory.
    let z = zip(&[("a.npy", full.clone())], true);
    let p = d.join("t.npz");
    std::fs::write(&p, &z[..z.len() - 30]).unwrap();
    let err = fails(
        &[
            "import",
            p.to_str().unwrap(),
            "--rate",
            "100",
            "-o",
            out.to_str().unwrap(),
        ],
        &d,
    );
    assert!(
        err.contains("t.npz: zip directory: no end-of-central-directory record"),
        "{err}"
    );
}

#[test]
fn unknown_format_is_refused() {
    let d = dir("bad_format");
    let p = d.join("x.dat");
    std::fs::write(&p, "1,2\n").unwrap();
    let out = d.join("x.mcap");
    let err = fails(
        &[
            "import",
            p.to_str().unwrap(),
            "--format",
            "xlsx",
            "-o",
            out.to_str().unwrap(),
        ],
        &d,
    );
    assert!(
        err.contains("x.dat: unknown format `xlsx`, expected one of csv, wav, npy, npz, mat, tdms"),
        "{err}"
    );
    let err = fails(
        &["import", p.to_str().unwrap(), "-o", out.to_str().unwrap()],
        &d,
    );
    assert!(
        err.contains("cannot tell the format from the extension"),
        "{err}"
    );
}

#[test]
fn mapping_errors_name_file_line_and_key() {
    let d = dir("bad_map");
    let p = csv_with(&d, "ok.csv", 0, "");
    let out = d.join("ok.mcap");
    let cases = [
        (
            "[[channel]]\nsource = \"a\"\nkind = \"accelerometer\"\nsensitivty = 0.1\n",
            "m.toml: line 4: unknown field `sensitivty`",
        ),
        (
            "[source]\nrate = 10.0\n",
            "m.toml: line 2: unknown field `rate`",
        ),
        (
            "[[channel]]\nsource = \"a\"\nkind = \"laser\"\n",
            "m.toml: line 3: unknown variant `laser`",
        ),
        (
            "\n[[channel]]\nsource = \"zz\"\n",
            "m.toml: line 3: key `channel[0].source`: `zz` is not a channel of",
        ),
        (
            "[[channel]]\nsource = \"a\"\nkind = \"keyphasor\"\n",
            "m.toml: line 2: key `channel[0].shaft`: a keyphasor channel needs the shaft",
        ),
        (
            "[speeds]\ninner = -5.0\n",
            "m.toml: line 2: key `speeds.inner`: -5: expected a positive speed",
        ),
    ];
    for (text, want) in cases {
        let m = d.join("m.toml");
        std::fs::write(&m, text).unwrap();
        let err = fails(
            &[
                "import",
                p.to_str().unwrap(),
                "--map",
                m.to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
            ],
            &d,
        );
        assert!(err.contains(want), "{text:?}: {err}");
    }
}

#[test]
fn same_input_gives_bit_identical_logs() {
    let d = dir("determinism");
    let p = csv_with(&d, "a.csv", 0, "");
    std::fs::write(
        d.join("m.toml"),
        "[[channel]]\nsource = \"a\"\nkind = \"accelerometer\"\n",
    )
    .unwrap();
    let m = Mapping::from_file(&d.join("m.toml")).unwrap();
    let (x, y) = (d.join("x.mcap"), d.join("y.mcap"));
    let small = ImportOptions {
        block_len: 1000,
        ..ImportOptions::default()
    };
    import_to_mcap(&p, Some(&m), &x, &small).unwrap();
    import_to_mcap(&p, Some(&m), &y, &small).unwrap();
    assert_eq!(std::fs::read(&x).unwrap(), std::fs::read(&y).unwrap());
    let rec = Recording::open(&x).unwrap();
    assert!(
        !rec.truncated && rec.warnings.is_empty(),
        "{:?}",
        rec.warnings
    );
    let a = rec.waveform("a").unwrap();
    assert_eq!(a.values.len(), 20_000);
    assert_eq!(a.values[12_345], 12_345.0);
    let info = rec.waveforms.iter().find(|w| w.name == "a").unwrap();
    assert_eq!(info.blocks, 20);
    // unmapped `b` came in as generic, with the file's (unknown) unit
    assert_eq!(rec.waveform("b").unwrap().values[9], 2.0);
}

#[test]
fn non_uniform_time_column_names_the_line() {
    let d = dir("bad_time");
    let p = csv_with(&d, "g.csv", 5_002, "5.0004,1,2");
    let out = d.join("g.mcap");
    let err = fails(
        &["import", p.to_str().unwrap(), "-o", out.to_str().unwrap()],
        &d,
    );
    assert!(
        err.contains(
            "g.csv: line 5002: time 5.0004 s, expected 5 s: samples must be uniform at 1000 Hz"
        ),
        "{err}"
    );
}

/// Cut and damaged files of every format give errors (or fewer samples),
/// never a panic or a hang: every prefix length on a grid, and single
/// corrupted bytes at deterministic positions.
#[test]
fn damaged_files_never_panic() {
    use rotordaq::import::{Format, OpenOptions, open_source};
    let d = dir("damaged");
    let n = 300;
    let x: Vec<f64> = (0..2 * n).map(|i| i as f64 * 0.5).collect();
    let xb = le(&x, |v: f64| v.to_le_bytes().to_vec());
    let npy_file = npy("<f8", false, &[n, 2], &xb);
    let mut csv = String::from("time;a;b\n");
    for k in 0..n {
        csv += &format!("{},{};{};{}\n", k / 1000, k % 1000, k, -(k as i64));
    }
    let wav = {
        let p = d.join("w.wav");
        let spec = hound::WavSpec {
            channels: 2,
            sample_rate: 1000,
            bits_per_sample: 16,
            sample_format: hound::SampleFormat::Int,
        };
        let mut w = hound::WavWriter::create(&p, spec).unwrap();
        for k in 0..2 * n as i32 {
            w.write_sample((k * 37 % 1000) as i16).unwrap();
        }
        w.finalize().unwrap();
        std::fs::read(&p).unwrap()
    };
    let mat = Mat::new()
        .add(mi_matrix(6, &[n as u32, 2], "a", 9, &xb), false)
        .add(mi_matrix(6, &[n as u32, 2], "bb", 9, &xb), true)
        .0;
    let files: Vec<(&str, Format, Vec<u8>)> = vec![
        ("f.csv", Format::Csv, csv.into_bytes()),
        ("f.npy", Format::Npy, npy_file.clone()),
        (
            "s.npz",
            Format::Npz,
            zip(&[("a.npy", npy_file.clone())], false),
        ),
        (
            "z.npz",
            Format::Npz,
            zip(&[("a.npy", npy_file.clone())], true),
        ),
        ("f.mat", Format::Mat, mat),
        ("f.wav", Format::Wav, wav),
    ];
    let mut outcomes = [0usize; 2];
    for (name, format, bytes) in &files {
        let mut variants: Vec<Vec<u8>> = Vec::new();
        let len = bytes.len();
        for cut in (0..len)
            .step_by((len / 60).max(1))
            .chain(len.saturating_sub(16)..len)
        {
            variants.push(bytes[..cut].to_vec());
        }
        let mut state: u64 = 12345;
        for _ in 0..60 {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let mut v = bytes.clone();
            let at = (state >> 33) as usize % len;
            v[at] ^= 0x5a | (state as u8 & 0x81);
            variants.push(v);
        }
        let p = d.join(name);
        for v in variants {
            std::fs::write(&p, &v).unwrap();
            let ok = match open_source(&p, *format, &OpenOptions::default()) {
                Err(_) => false,
                Ok(mut src) => {
                    let mut fine = true;
                    for c in 0..src.channels().len() {
                        let mut got = 0;
                        for _ in 0..10_000 {
                            let mut out = Vec::new();
                            match src.read_next(c, 1000, &mut out) {
                                Err(_) => {
                                    fine = false;
                                    break;
                                }
                                Ok(()) if out.is_empty() => break,
                                Ok(()) => got += out.len(),
                            }
                        }
                        assert!(got <= 2 * n, "{name}: {got} samples");
                    }
                    fine
                }
            };
            outcomes[ok as usize] += 1;
        }
    }
    // Both outcomes occur (a corrupted sample byte is just another value).
    assert!(outcomes[0] > 100 && outcomes[1] > 10, "{outcomes:?}");
}
