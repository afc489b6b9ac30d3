//! Issue 14, findings 1, 2, 3, 8 and 9: well-formed logs with extreme
//! values in their waveform blocks, a channel too slow for WAV, a run that
//! failed, and a damaged first chunk; through the `rotordaq` binary, so
//! that an abort or a spin is contained (each run has a time limit).
//!
//! `ROTORDAQ_BIN=/path/to/rotordaq` runs them against another build (how
//! they were checked to fail before the fixes).

mod common;
use common::records;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use rotordaq::record::{Recorder, RecorderOptions, SampleFormat, WaveformChannel, waveform_topic};

fn out(name: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("extremes_{name}"))
}

fn bin() -> String {
    std::env::var("ROTORDAQ_BIN").unwrap_or_else(|_| env!("CARGO_BIN_EXE_rotordaq").to_string())
}

/// Runs the binary with `args`, killed after `limit`: (output, seconds).
fn run(args: &[&str], limit: Duration) -> (Output, f64) {
    let t = Instant::now();
    let mut child = Command::new(bin())
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if t.elapsed() > limit {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = child.wait_with_output().unwrap();
    (o, t.elapsed().as_secs_f64())
}

/// Exit status 0..=2, no panic, no abort, within the limit.
fn assert_clean(o: &Output, secs: f64, limit: Duration, what: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        secs < limit.as_secs_f64(),
        "{what}: still running after {secs:.0} s"
    );
    assert!(
        matches!(o.status.code(), Some(0..=2)),
        "{what}: status {:?}: {err}",
        o.status
    );
    assert!(!err.contains("panicked"), "{what}: {err}");
}

/// A 1 kHz proximity channel (unit m) of `blocks` blocks of 500 samples
/// (a 47 Hz sine), block `bad` written with `dt_bad` (None: all good),
/// the channel scaled by `scale`.
fn log(name: &str, bad: Option<(u64, f64)>, scale: f64) -> PathBuf {
    let path = out(name);
    let mut rec = Recorder::create(&path, RecorderOptions::new().chunk_size(8_000)).unwrap();
    let ch = rec
        .add_waveform_channel(&WaveformChannel {
            topic: waveform_topic("dev1", "x"),
            name: "x".into(),
            unit: "m".into(),
            scale,
            offset: 0.0,
            format: SampleFormat::S16Le,
            sample_rate: 1000.0,
        })
        .unwrap();
    for b in 0..20u64 {
        let first = b * 500;
        let codes: Vec<i32> = (0..500)
            .map(|i| {
                let t = (first + i) as f64 * 1e-3;
                (8000.0 * (2.0 * std::f64::consts::PI * 47.0 * t).sin()) as i32
                    + ((first + i) * 7919 % 61) as i32
            })
            .collect();
        let dt = match bad {
            Some((k, d)) if k == b => d,
            _ => 1e-3,
        };
        rec.write_block(ch, first as f64 * 1e-3, dt, first, &codes)
            .unwrap();
    }
    rec.finish().unwrap();
    path
}

/// Finding 1: one block with an extreme `dt` (first or middle block) used
/// to panic ("capacity overflow") or abort on a huge allocation in
/// `analyze` and `compare` when no speed is given; the block is skipped
/// with a warning naming the topic, the block and the field.
#[test]
fn extreme_dt_block_is_skipped_with_a_warning() {
    let limit = Duration::from_secs(60);
    let good = log("dt_good.mcap", None, 1e-6);
    for (i, &dt) in [1e-300, 1e-9, 1e-12, 1e3, 1e9, 10.0].iter().enumerate() {
        for k in [0, 7] {
            let p = log(&format!("dt_{i}_{k}.mcap"), Some((k, dt)), 1e-6);
            let ps = p.to_str().unwrap();
            let (o, secs) = run(&["analyze", ps], limit);
            assert_clean(&o, secs, limit, &format!("analyze dt={dt:e} block {k}"));
            assert_eq!(o.status.code(), Some(0), "dt={dt:e} block {k}");
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(
                err.contains("/daq/dev1/x")
                    && err.contains(&format!("waveform block {k} "))
                    && err.contains("dt ="),
                "dt={dt:e} block {k}: {err}"
            );
            let (o, secs) = run(&["compare", ps, good.to_str().unwrap()], limit);
            assert_clean(&o, secs, limit, &format!("compare dt={dt:e} block {k}"));
            let (o, secs) = run(&["info", ps], limit);
            assert_clean(&o, secs, limit, &format!("info dt={dt:e} block {k}"));
            assert_eq!(o.status.code(), Some(2), "info dt={dt:e} block {k}");
        }
    }
}

/// Like [`log`], written with the `mcap` crate so that one block (`bad`)
/// can have its own `scale`.
fn log_scale(name: &str, bad: u64, scale: f64) -> PathBuf {
    use prost::Message;
    let path = out(name);
    let f = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .chunk_size(Some(8_000))
        .create(f)
        .unwrap();
    let schema = w
        .add_schema(
            rotordaq::record::WAVEFORM_SCHEMA_NAME,
            "protobuf",
            rotordaq::record::WAVEFORM_DESCRIPTOR_SET,
        )
        .unwrap();
    let meta: BTreeMap<String, String> = [("sample_rate".to_string(), "1000".to_string())].into();
    let id = w
        .add_channel(schema, "/daq/dev1/x", "protobuf", &meta)
        .unwrap();
    for b in 0..20u64 {
        let first = b * 500;
        let codes: Vec<u8> = (0..500)
            .flat_map(|i| {
                let t = (first + i) as f64 * 1e-3;
                ((8000.0 * (2.0 * std::f64::consts::PI * 47.0 * t).sin()) as i16
                    + ((first + i) * 7919 % 61) as i16)
                    .to_le_bytes()
            })
            .collect();
        let block = rotordaq::record::WaveformBlock {
            t0: Some(prost_types::Timestamp {
                seconds: (first / 1000) as i64,
                nanos: ((first % 1000) * 1_000_000) as i32,
            }),
            dt: 1e-3,
            first_index: first,
            format: "s16le".into(),
            codes,
            scale: if b == bad { scale } else { 1e-6 },
            offset: 0.0,
            unit: "m".into(),
            channel: "x".into(),
        };
        let t = first * 1_000_000;
        let h = mcap::records::MessageHeader {
            channel_id: id,
            sequence: b as u32,
            log_time: t,
            publish_time: t,
        };
        w.write_to_known_channel(&h, &block.encode_to_vec())
            .unwrap();
    }
    w.finish().unwrap();
    path
}

/// Finding 2: codes scaled by a subnormal `scale` made `analyze` and
/// `compare` spin for minutes; the blocks are refused with a warning.
#[test]
fn subnormal_scale_is_refused_quickly() {
    let limit = Duration::from_secs(30);
    let good = log("scale_good.mcap", None, 1e-6);
    let p = log("scale_sub.mcap", None, 5e-324);
    let one = log_scale("scale_one.mcap", 5, 5e-324);
    let first = log_scale("scale_first.mcap", 0, 5e-324);
    let ps = p.to_str().unwrap();
    for args in [
        vec!["analyze", one.to_str().unwrap()],
        vec!["analyze", first.to_str().unwrap()],
        vec!["analyze", one.to_str().unwrap(), "--speed", "shaft=3000rpm"],
        vec!["compare", one.to_str().unwrap(), good.to_str().unwrap()],
        vec!["analyze", ps],
        vec!["analyze", ps, "--speed", "shaft=3000rpm"],
        vec!["compare", ps, good.to_str().unwrap()],
    ] {
        let (o, secs) = run(&args, limit);
        assert_clean(&o, secs, limit, &args.join(" "));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("scale ="), "{err}");
    }
}

/// Finding 3: `export --format wav` of a channel slower than 0.5 Hz
/// panicked inside hound and left `OUT.partial`; it is refused, naming the
/// channel and suggesting CSV, and leaves no file.
#[test]
fn wav_export_refuses_slow_channel() {
    let limit = Duration::from_secs(30);
    let path = out("slow.mcap");
    let mut rec = Recorder::create(&path, RecorderOptions::new()).unwrap();
    let ch = rec
        .add_waveform_channel(&WaveformChannel {
            topic: waveform_topic("dev1", "temp"),
            name: "temp".into(),
            unit: "V".into(),
            scale: 1.0,
            offset: 0.0,
            format: SampleFormat::F64Le,
            sample_rate: 0.1,
        })
        .unwrap();
    let v: Vec<f64> = (0..100).map(|i| i as f64 * 0.5).collect();
    rec.write_block_values(ch, 0.0, 10.0, 0, &v).unwrap();
    rec.finish().unwrap();
    for sample in ["float32", "int16", "int24"] {
        let wav = out(&format!("slow_{sample}.wav"));
        let mut partial = wav.clone().into_os_string();
        partial.push(".partial");
        let _ = std::fs::remove_file(&wav);
        let _ = std::fs::remove_file(&partial);
        let (o, secs) = run(
            &[
                "export",
                path.to_str().unwrap(),
                "--format",
                "wav",
                "--wav-sample",
                sample,
                "-o",
                wav.to_str().unwrap(),
            ],
            limit,
        );
        assert_clean(&o, secs, limit, "export wav");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains("`temp`") && err.contains("--format csv"),
            "{err}"
        );
        assert!(!Path::new(&partial).exists() && !wav.exists());
    }
    // CSV still works.
    let csv = out("slow.csv");
    let (o, secs) = run(
        &[
            "export",
            path.to_str().unwrap(),
            "--format",
            "csv",
            "-o",
            csv.to_str().unwrap(),
        ],
        limit,
    );
    assert_clean(&o, secs, limit, "export csv");
    assert_eq!(o.status.code(), Some(0));
}

/// Finding 8: a log whose metadata says the run failed
/// (`acquisition.completed = "false"`) is reported as incomplete by `info`
/// (exit status 2) and `analyze` warns.
#[test]
fn failed_run_is_reported_incomplete() {
    let limit = Duration::from_secs(30);
    let path = out("failed.mcap");
    let mut rec = Recorder::create(&path, RecorderOptions::new()).unwrap();
    let ch = rec
        .add_waveform_channel(&common::s16_channel("x", "m", 1e-6, 0.0, 1000.0))
        .unwrap();
    let codes: Vec<i32> = (0..4000)
        .map(|i| (5000.0 * (i as f64 * 0.3).sin()) as i32 + (i * 31 % 17))
        .collect();
    rec.write_block(ch, 0.0, 1e-3, 0, &codes).unwrap();
    let meta: BTreeMap<String, String> = [("completed".to_string(), "false".to_string())].into();
    rec.add_metadata("acquisition", meta).unwrap();
    rec.finish().unwrap();
    let ps = path.to_str().unwrap();
    let (o, secs) = run(&["info", ps], limit);
    assert_clean(&o, secs, limit, "info");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("incomplete"), "{err}");
    let (o, secs) = run(&["analyze", ps, "--speed", "shaft=1500rpm"], limit);
    assert_clean(&o, secs, limit, "analyze");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("warning") && err.contains("incomplete"),
        "{err}"
    );
}

/// Samples of channel x per `info --json` (None when it is gone).
fn samples(path: &Path) -> (Option<u64>, String, Option<i32>) {
    let limit = Duration::from_secs(30);
    let (o, secs) = run(&["info", "--json", path.to_str().unwrap()], limit);
    assert_clean(&o, secs, limit, "info --json");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let n = v["waveforms"]
        .as_array()
        .unwrap()
        .iter()
        .find(|w| w["name"] == "x")
        .and_then(|w| w["samples"].as_u64());
    (
        n,
        String::from_utf8_lossy(&o.stderr).into(),
        o.status.code(),
    )
}

/// Finding 9: one damaged byte in the first chunk lost the whole log (its
/// Channel and Schema records are in that chunk); the summary's copies are
/// used and the other chunks read, with a warning.
#[test]
fn damaged_first_chunk_keeps_the_other_chunks() {
    let limit = Duration::from_secs(30);
    let path = log("chunks.mcap", None, 1e-6);
    let bytes = std::fs::read(&path).unwrap();
    let recs = records(&bytes);
    let chunks: Vec<_> = recs.iter().filter(|r| r.1 == 0x06).collect();
    assert!(chunks.len() >= 4, "{}", chunks.len());
    let (full, _, code) = samples(&path);
    assert_eq!(code, Some(0));
    let full = full.unwrap();
    let (c0, _, n0) = *chunks[0];
    // At most the first chunk's samples may be lost (its share, generously).
    let keep = full - full * 2 / chunks.len() as u64;
    let mut hits = 0;
    let targets: Vec<usize> = (1..9)
        .map(|k| c0 + k)
        .chain((9..9 + n0 as usize).step_by(23).map(|k| c0 + k))
        .collect();
    for (i, &at) in targets.iter().enumerate() {
        let mut m = bytes.clone();
        m[at] ^= if at < c0 + 9 { 0x40 } else { 0x01 << (i % 8) };
        let p = out(&format!("chunks_flip_{i}.mcap"));
        std::fs::write(&p, &m).unwrap();
        let (n, err, code) = samples(&p);
        if n == Some(full) && code == Some(0) {
            continue; // a byte that does not matter (e.g. a time field)
        }
        hits += 1;
        let n = n.unwrap_or(0);
        assert!(
            n >= keep && n != u64::MAX,
            "flip at {at} (chunk at {c0}): {n} of {full} samples kept: {err}"
        );
        assert_eq!(code, Some(2), "flip at {at}: {err}");
        assert!(err.contains("warning"), "{err}");
        // The samples read back.
        let csv = out(&format!("chunks_flip_{i}.csv"));
        let (o, secs) = run(
            &[
                "export",
                p.to_str().unwrap(),
                "--format",
                "csv",
                "-o",
                csv.to_str().unwrap(),
            ],
            limit,
        );
        assert_clean(&o, secs, limit, "export csv");
        let lines = std::fs::read_to_string(&csv).unwrap().lines().count() as u64;
        assert!(lines > keep, "flip at {at}: {lines} lines");
    }
    assert!(hits > 3, "{hits} flips mattered");
}
