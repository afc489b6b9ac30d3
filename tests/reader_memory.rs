//! Issue 14, finding 6: the reader's memory must not grow with the log.
//! JSON topics past a small size are indexed, not held, and read back
//! chunk by chunk with the same messages; channels are exported row by row
//! with bounded queues, also when a log's channels are not interleaved in
//! time. (Peak memory against the log's length: `cargo bench --bench
//! peak_memory`.)

mod common;

use rotordaq::record::{Recorder, RecorderOptions};
use rotordaq::recording::{JSON_HOLD_TOPIC, JSON_HOLD_TOTAL, Recording};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn out(name: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("reader_memory_{name}"))
}

/// One message of the big topic: about 140 bytes of JSON.
fn big_message(k: u64) -> serde_json::Value {
    serde_json::json!({"k": k, "x": [k as f64 * 1e-3, -(k as f64) * 2e-3, 0.125],
        "label": format!("sample {k:08} of a topic too big to hold in memory"),
        "ok": k.is_multiple_of(3)})
}

const BIG: u64 = 25_000; // ~3.5 MB of JSON: past JSON_HOLD_TOPIC
const SMALL: u64 = 500;

/// A log with one waveform channel, a big JSON topic (with one message that
/// is not JSON) and a small one, in chunks of 64 kB.
fn json_log(name: &str) -> PathBuf {
    let path = out(name);
    let opts = RecorderOptions::new().chunk_size(64 << 10);
    let mut rec = Recorder::create(&path, opts).unwrap();
    let ch = rec
        .add_waveform_channel(&common::s16_channel("a", "m", 1e-6, 0.0, 1000.0))
        .unwrap();
    let schema = r#"{"type":"object"}"#;
    for k in 0..BIG {
        let t = k as f64 * 1e-3;
        if k % 100 == 0 {
            let codes: Vec<i32> = (0..100).map(|i| ((k + i) % 200) as i32 - 100).collect();
            rec.write_block(ch, t, 1e-3, k, &codes).unwrap();
        }
        if k == 777 {
            rec.write_json_bytes("/truth/big", "t.Big", schema, t, b"{not json")
                .unwrap();
        }
        rec.write_json("/truth/big", "t.Big", schema, t, &big_message(k))
            .unwrap();
        if k % (BIG / SMALL) == 0 {
            rec.write_json(
                "/events",
                "t.Event",
                schema,
                t,
                &serde_json::json!({"n": k / (BIG / SMALL)}),
            )
            .unwrap();
        }
    }
    rec.finish().unwrap();
    path
}

#[test]
fn a_big_json_topic_is_read_back_not_held() {
    let path = json_log("json.mcap");
    for r in [
        Recording::open(&path).unwrap(),
        Recording::open_linear(&path).unwrap(),
    ] {
        assert!(!r.json_held("/truth/big"));
        assert!(r.json_held("/events"));
        let bad: Vec<_> = r
            .warnings
            .iter()
            .filter(|w| w.contains("/truth/big: bad JSON message"))
            .collect();
        assert_eq!(bad.len(), 1, "{:?}", r.warnings);
        let big = r.json_messages("/truth/big").unwrap();
        assert_eq!(big.len() as u64, BIG);
        for (k, (t, v)) in big.iter().enumerate() {
            assert_eq!(*v, big_message(k as u64), "message {k}");
            assert!((t - k as f64 * 1e-3).abs() < 1e-9, "message {k} at {t}");
        }
        let small = r.json_messages("/events").unwrap();
        assert_eq!(small.len() as u64, SMALL);
        assert_eq!(small[17].1["n"], 17);
        // stopping early reads no further
        let mut seen = 0;
        r.for_each_json("/truth/big", |_, _| {
            seen += 1;
            seen < 10
        })
        .unwrap();
        assert_eq!(seen, 10);
        assert!(r.json_messages("/absent").unwrap().is_empty());
        let topic = r.topics.iter().find(|t| t.topic == "/truth/big").unwrap();
        assert_eq!(topic.messages, BIG + 1);
    }
}

/// Ten topics of 1.4 MB each: no more than JSON_HOLD_TOTAL stays held.
#[test]
fn held_json_is_bounded_in_total() {
    let path = out("many.mcap");
    let mut rec = Recorder::create(&path, RecorderOptions::new()).unwrap();
    let per = 10_000u64; // ~140 B each: 1.4 MB per topic
    for k in 0..per {
        for j in 0..10 {
            rec.write_json(
                &format!("/t{j}"),
                "t.Big",
                "{}",
                k as f64 * 1e-3,
                &big_message(k),
            )
            .unwrap();
        }
    }
    rec.finish().unwrap();
    let r = Recording::open(&path).unwrap();
    let one = serde_json::to_vec(&big_message(per / 2)).unwrap().len() as u64 * per;
    assert!(one < JSON_HOLD_TOPIC && 10 * one > JSON_HOLD_TOTAL);
    let held = (0..10).filter(|j| r.json_held(&format!("/t{j}"))).count() as u64;
    assert!(held * one <= JSON_HOLD_TOTAL + one, "{held} topics held");
    assert!(held >= 1);
    for j in 0..10 {
        let m = r.json_messages(&format!("/t{j}")).unwrap();
        assert_eq!(m.len() as u64, per, "/t{j}");
        assert_eq!(m[1234].1, big_message(1234), "/t{j}");
    }
}

/// Messages outside chunks (another writer's unchunked file) are read back
/// one record at a time.
#[test]
fn unchunked_json_messages_are_read_back() {
    let path = out("unchunked.mcap");
    let f = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .use_chunks(false)
        .create(f)
        .unwrap();
    let schema = w.add_schema("t.Big", "jsonschema", b"{}").unwrap();
    let id = w
        .add_channel(schema, "/truth/big", "json", &BTreeMap::new())
        .unwrap();
    for k in 0..BIG {
        let t = k * 1_000_000;
        let h = mcap::records::MessageHeader {
            channel_id: id,
            sequence: k as u32,
            log_time: t,
            publish_time: t,
        };
        w.write_to_known_channel(&h, &serde_json::to_vec(&big_message(k)).unwrap())
            .unwrap();
    }
    w.finish().unwrap();
    let r = Recording::open(&path).unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert!(!r.json_held("/truth/big"));
    let m = r.json_messages("/truth/big").unwrap();
    assert_eq!(m.len() as u64, BIG);
    assert_eq!(m[BIG as usize - 1].1, big_message(BIG - 1));
    assert!((m[500].0 - 0.5).abs() < 1e-12);
}

/// Three channels written one after the other (not interleaved in time),
/// the last one block shorter.
fn sequential_log(name: &str) -> PathBuf {
    let path = out(name);
    let mut rec = Recorder::create(&path, RecorderOptions::new().chunk_size(32 << 10)).unwrap();
    let chs: Vec<_> = ["p", "q", "r"]
        .iter()
        .map(|n| {
            rec.add_waveform_channel(&common::s16_channel(n, "V", 0.5, 1.0, 2000.0))
                .unwrap()
        })
        .collect();
    for (c, &ch) in chs.iter().enumerate() {
        let blocks = if c == 2 { 39 } else { 40 };
        for b in 0..blocks {
            let first = b * 500;
            let codes: Vec<i32> = (0..500)
                .map(|i| ((first + i) * (c as u64 + 3) % 4001) as i32 - 2000)
                .collect();
            rec.write_block(ch, first as f64 / 2000.0, 1.0 / 2000.0, first, &codes)
                .unwrap();
        }
    }
    rec.finish().unwrap();
    path
}

#[test]
fn rows_of_channels_written_one_after_the_other() {
    let path = sequential_log("sequential.mcap");
    let r = Recording::open(&path).unwrap();
    let names = ["p", "q", "r"];
    let cols: Vec<Vec<f64>> = names
        .iter()
        .map(|n| r.waveform(n).unwrap().values)
        .collect();
    assert_eq!(cols[2].len(), 39 * 500);
    // queues of 3 x 1000 samples: a channel's 20 000 samples take 20 passes
    for queue in [3000, 30_000, usize::MAX / 2] {
        let mut rows = Vec::new();
        let n = r
            .stream_rows_within(&names, usize::MAX, queue, |k, row| {
                assert_eq!(k, rows.len());
                rows.push(row.to_vec());
                true
            })
            .unwrap();
        assert_eq!(n, 39 * 500, "queue {queue}");
        assert_eq!(rows.len(), n);
        for (k, row) in rows.iter().enumerate() {
            for c in 0..3 {
                assert_eq!(row[c], cols[c][k], "queue {queue}, row {k}, channel {c}");
            }
        }
    }
    // a row count asked for, and a stop
    assert_eq!(r.stream_rows(&names, 1234, |_, _| true).unwrap(), 1234);
    assert_eq!(r.stream_rows(&names, usize::MAX, |k, _| k < 9).unwrap(), 9);
}

/// The CLI's CSV of that log holds the same numbers as the channels.
#[test]
fn export_csv_of_a_sequential_log() {
    let path = sequential_log("sequential_cli.mcap");
    let csv = out("sequential.csv");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_rotordaq"))
        .args(["export", "--format", "csv", "-o"])
        .arg(&csv)
        .arg(&path)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "time (s),p (V),q (V),r (V)");
    assert_eq!(lines.len(), 1 + 39 * 500);
    let r = Recording::open(&path).unwrap();
    let q = r.waveform("q").unwrap().values;
    for k in [0usize, 777, 19_499] {
        let cells: Vec<f64> = lines[k + 1]
            .split(',')
            .map(|c| c.parse().unwrap())
            .collect();
        assert!((cells[0] - k as f64 / 2000.0).abs() < 1e-9);
        assert!(
            (cells[2] - q[k]).abs() <= 1e-8 * q[k].abs().max(1.0),
            "row {k}"
        );
    }
}

/// Keyphasor topics too big to hold (40 000 revolutions a shaft, 3.3 MB
/// each) are read in one pass for both shafts, with the events as written;
/// and `for_each_json_of` gives each topic's messages as `for_each_json`.
#[test]
fn keyphasor_events_of_a_long_log() {
    let path = out("keyphasors.mcap");
    let mut rec = Recorder::create(&path, RecorderOptions::new().chunk_size(256 << 10)).unwrap();
    let revs = 40_000u64;
    let (f_in, f_out) = (70.0, 90.0);
    let (mut k_in, mut k_out) = (0u64, 0u64);
    while k_in < revs || k_out < revs {
        let (t_in, t_out) = (k_in as f64 / f_in, k_out as f64 / f_out);
        if k_out >= revs || (k_in < revs && t_in <= t_out) {
            rec.write_keyphasor("inner", t_in, k_in, 4200.0 + (k_in % 7) as f64)
                .unwrap();
            k_in += 1;
        } else {
            rec.write_keyphasor("outer", t_out, k_out, 5400.0).unwrap();
            k_out += 1;
        }
    }
    rec.finish().unwrap();
    let r = Recording::open(&path).unwrap();
    assert!(!r.json_held("/daq/keyphasor/inner") && !r.json_held("/daq/keyphasor/outer"));
    let ev = r.keyphasor_events();
    assert_eq!(ev.keys().collect::<Vec<_>>(), ["inner", "outer"]);
    assert_eq!(ev["inner"].len() as u64, revs);
    assert_eq!(ev["outer"].len() as u64, revs);
    for k in [0usize, 1, 12_345, 39_999] {
        let e = ev["inner"][k];
        assert!((e.at() - k as f64 / f_in).abs() < 1e-12, "{k}: {e:?}");
        assert_eq!(e.speed_rpm, 4200.0 + (k % 7) as f64);
        assert!((ev["outer"][k].at() - k as f64 / f_out).abs() < 1e-12);
    }
    let topics = ["/daq/keyphasor/outer", "/daq/keyphasor/inner"];
    let mut both: Vec<Vec<(f64, serde_json::Value)>> = vec![Vec::new(), Vec::new()];
    r.for_each_json_of(&topics, |k, t, v| {
        both[k].push((t, v.clone()));
        true
    })
    .unwrap();
    for (k, t) in topics.iter().enumerate() {
        assert_eq!(both[k], r.json_messages(t).unwrap(), "{t}");
    }
}
