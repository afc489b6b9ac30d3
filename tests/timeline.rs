//! The run's `start_time` puts a simulated log on a real timeline: every
//! message's log time (and every timestamp inside the messages) is the
//! configured instant plus the run time, and the reader takes it back off in
//! integer ns, so that the analysis of the log is the same as from 0.

use rotordaq::config::{LoadedRun, Method};
use rotordaq::pipeline::{PipelineOptions, simulate_to_mcap};
use rotordaq::record::WaveformBlock;
use rotordaq::recording::Recording;
use rotordaq::report::{AnalyzeOptions, analyze};
use std::path::PathBuf;

fn out(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotordaq-timeline-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// 1 s of the loose case 1 with `start_time`, with /log and previews.
fn simulate(start_time: &str, name: &str) -> PathBuf {
    let mut l = LoadedRun::embedded("paper_case1_loose.toml").unwrap();
    l.run.solver.duration = 1.0;
    l.run.solver.method = Method::Modal;
    l.run.start_time = start_time.into();
    l.revalidate().unwrap();
    let path = out(name);
    let opts = PipelineOptions {
        foxglove: true,
        ..PipelineOptions::default()
    };
    simulate_to_mcap(&l, &path, &opts).unwrap();
    path
}

/// Every message: (topic, log time, publish time, data).
fn messages(bytes: &[u8]) -> Vec<(String, u64, u64, Vec<u8>)> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (
                m.channel.topic.clone(),
                m.log_time,
                m.publish_time,
                m.data.to_vec(),
            )
        })
        .collect()
}

#[test]
fn log_times_start_at_the_configured_start_and_the_analysis_does_not_move() {
    // 2031-05-17T12:34:56.789Z by `date -u -d ... +%s%N`
    let start: u64 = 1_936_787_696_789_000_000;
    let a = simulate("1970-01-01T00:00:00Z", "zero.mcap");
    let b = simulate("2031-05-17T12:34:56.789Z", "dated.mcap");
    let (ba, bb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let (ma, mb) = (messages(&ba), messages(&bb));
    assert_eq!(ma.len(), mb.len());
    assert!(ma.len() > 10_000, "{} messages", ma.len());
    // the same messages, each `start` later; the earliest at `start` itself
    // (the first waveform block, the run-start /log message and truth at t = 0)
    assert_eq!(mb.iter().map(|m| m.1).min(), Some(start));
    let mut logs = 0;
    for (x, y) in ma.iter().zip(&mb) {
        assert_eq!(x.0, y.0);
        assert_eq!(y.1, x.1 + start, "{}", x.0);
        assert_eq!(y.1, y.2, "{}: publish time", x.0);
        if x.0.starts_with("/daq/Dev1/") && !x.0.contains("/overall") && !x.0.contains("/preview") {
            // the protobuf t0 is the log time; the samples are the same
            use prost::Message as _;
            let (wx, wy) = (
                WaveformBlock::decode(&x.3[..]).unwrap(),
                WaveformBlock::decode(&y.3[..]).unwrap(),
            );
            let t0 = wy.t0.unwrap();
            assert_eq!(
                t0.seconds as u64 * 1_000_000_000 + t0.nanos as u64,
                y.1,
                "{}",
                x.0
            );
            assert_eq!(wx.codes, wy.codes);
        } else if x.0 == "/log" {
            // foxglove.Log's timestamp is the log time; the text is the same
            let (jx, jy): (serde_json::Value, serde_json::Value) = (
                serde_json::from_slice(&x.3).unwrap(),
                serde_json::from_slice(&y.3).unwrap(),
            );
            let ts = &jy["timestamp"];
            let ns = ts["sec"].as_u64().unwrap() * 1_000_000_000 + ts["nsec"].as_u64().unwrap();
            assert_eq!(ns, y.1);
            assert_eq!(jx["message"], jy["message"]);
            logs += 1;
        } else {
            // payload times (JSON, truth blocks) are s since the run start:
            // unchanged
            assert_eq!(x.3, y.3, "{}", x.0);
        }
    }
    assert!(logs >= 3, "{logs} /log messages");

    let (ra, rb) = (Recording::open(&a).unwrap(), Recording::open(&b).unwrap());
    assert_eq!(ra.start_time_ns, 0);
    assert_eq!(rb.start_time_ns, start);
    assert_eq!(rb.metadata["run"]["start_time"], "2031-05-17T12:34:56.789Z");
    assert_eq!(rb.metadata["run"]["start_time_ns"], start.to_string());
    assert!(rb.warnings.is_empty(), "{:?}", rb.warnings);
    // times as s from the run start, bit for bit
    for (x, y) in ra.topics.iter().zip(&rb.topics) {
        assert_eq!(
            x.first_time.to_bits(),
            y.first_time.to_bits(),
            "{}",
            x.topic
        );
        assert_eq!(x.last_time.to_bits(), y.last_time.to_bits(), "{}", x.topic);
    }
    for (x, y) in ra.waveforms.iter().zip(&rb.waveforms) {
        assert_eq!(x.t_start.to_bits(), y.t_start.to_bits(), "{}", x.name);
        assert!(x.t_start >= 0.0 && x.t_start < 1e-3, "{}", x.t_start);
    }
    assert_eq!(ra.keyphasor_events(), rb.keyphasor_events());
    assert!(ra.keyphasor_events()["inner"].len() > 60);
    // the whole report (keyphasor speeds, every channel's rms and spectrum,
    // orbits, diagnosis) is the same but for the file name
    let opts = AnalyzeOptions::default();
    let (pa, pb) = (analyze(&ra, &opts).unwrap(), analyze(&rb, &opts).unwrap());
    assert!(
        (pb.speeds.shafts[0].rpm - 4200.0).abs() < 1.0
            || (pb.speeds.shafts[0].rpm - 5400.0).abs() < 1.0
    );
    assert!(pb.channels.iter().all(|c| c.waveform.rms > 0.0));
    let strip = |r: &rotordaq::report::Report| {
        let mut v = serde_json::to_value(r).unwrap();
        v["file"] = serde_json::Value::Null;
        v
    };
    assert_eq!(strip(&pa), strip(&pb));
    for p in [a, b] {
        let _ = std::fs::remove_file(p);
    }
}

/// The default `start_time` (2026-01-01T00:00:00Z = 1767225600 s) dates a
/// run whose config does not set one.
#[test]
fn default_start_time_is_2026() {
    let l = LoadedRun::embedded("paper_case1_normal.toml").unwrap();
    assert_eq!(l.run.start_time, "2026-01-01T00:00:00Z");
    assert_eq!(l.run.start_time_ns(), Ok(1_767_225_600 * 1_000_000_000));
}

/// `analyze --foxglove-log`'s sidecar, read back: one foxglove.Log message
/// per finding on `/diagnosis`, at the analysed span's start on the log's
/// timeline, the loose pedestal at ERROR (severe).
#[test]
fn diagnosis_sidecar_is_on_the_log_timeline() {
    let log =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sample_logs/paper_case1_loose.mcap");
    let rec = Recording::open(&log).unwrap();
    assert_eq!(rec.start_time_ns, 1_767_225_600 * 1_000_000_000);
    let report = analyze(&rec, &AnalyzeOptions::default()).unwrap();
    let side = out("side.mcap");
    rotordaq::report::foxglove::write_diagnosis_log(&report, &rec, &side).unwrap();
    let t0 = rotordaq::report::foxglove::span_start(&report, &rec);
    let first = rec
        .waveforms
        .iter()
        .map(|w| w.t_start)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(t0, first);
    // raw: log times on the log's timeline
    let bytes = std::fs::read(&side).unwrap();
    let want_ns = rec.start_time_ns + (t0 * 1e9).round() as u64;
    let raw = messages(&bytes);
    assert_eq!(raw.len(), report.diagnosis.len());
    assert!(
        raw.iter()
            .all(|m| m.0 == "/diagnosis" && m.1 == want_ns && m.2 == want_ns)
    );
    // through the reader: the same origin, the findings in order
    let s = Recording::open(&side).unwrap();
    assert_eq!(s.start_time_ns, rec.start_time_ns);
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    assert_eq!(s.topics[0].schema, "foxglove.Log");
    let msgs = s.json_messages("/diagnosis").unwrap();
    for ((t, v), f) in msgs.iter().zip(&report.diagnosis) {
        assert_eq!(*t, t0);
        let ts = &v["timestamp"];
        let ns = ts["sec"].as_u64().unwrap() * 1_000_000_000 + ts["nsec"].as_u64().unwrap();
        assert_eq!(ns, want_ns);
        let text = v["message"].as_str().unwrap();
        assert!(text.starts_with(&format!("{} ({} shaft): {}", f.location, f.shaft, f.fault)));
        let level = v["level"].as_u64().unwrap();
        match f.fault.as_str() {
            "normal" | "not_assessed" => assert_eq!(level, 2, "{text}"),
            _ if f.severity.as_deref() == Some("severe") => assert_eq!(level, 4, "{text}"),
            _ => assert_eq!(level, 3, "{text}"),
        }
    }
    let ped = msgs
        .iter()
        .find(|(_, v)| {
            v["message"].as_str().unwrap().starts_with(
                "pedestal inner_roller_pedestal (inner shaft): pedestal_looseness, severe",
            )
        })
        .expect("the loose pedestal's finding");
    assert_eq!(ped.1["level"], 4);
    assert!(
        ped.1["message"]
            .as_str()
            .unwrap()
            .contains("key evidence: 2X/1X")
    );
    assert_eq!(
        s.metadata["diagnosis"]["start_time"],
        "2026-01-01T00:00:00Z"
    );
    let _ = std::fs::remove_file(&side);
}
