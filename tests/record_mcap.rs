//! The MCAP recorder (`rotordaq::record`): round trip through the `mcap`
//! crate's reader and prost, bit-identical output, bytes per sample, loss
//! after SIGKILL, and (ignored, needs a venv) the Python interop reader.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use mcap::read::Options;
use prost::Message as _;
use rotordaq::record::{
    ChannelId, KEYPHASOR, OVERALL, RecordSummary, Recorder, RecorderOptions, SampleFormat,
    TRUTH_DESCRIPTOR_SET, TRUTH_SCHEMA_NAME, TruthBlock, TruthSignal, WAVEFORM_DESCRIPTOR_SET,
    WAVEFORM_SCHEMA_NAME, WaveformBlock, WaveformChannel, waveform_topic,
};

/// Where tests leave their files (`target/tmp`).
fn out(name: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(name)
}

/// Deterministic noise: splitmix64 and Box-Muller.
struct Noise(u64);
impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let u = 1.0 - self.uniform();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * self.uniform()).cos()
    }
}

/// Sine of `amp` codes at `f` Hz plus white noise of `sigma` codes, rounded
/// and clipped to 16 bits: samples `first..first + n` at `rate`.
fn sine_codes(
    noise: &mut Noise,
    rate: f64,
    f: f64,
    amp: f64,
    sigma: f64,
    first: u64,
    n: usize,
) -> Vec<i32> {
    (0..n)
        .map(|k| {
            let t = (first + k as u64) as f64 / rate;
            let x = amp * (std::f64::consts::TAU * f * t).sin() + sigma * noise.gauss();
            x.round().clamp(-32768.0, 32767.0) as i32
        })
        .collect()
}

fn channel(
    device: &str,
    name: &str,
    unit: &str,
    scale: f64,
    format: SampleFormat,
    rate: f64,
) -> WaveformChannel {
    WaveformChannel {
        topic: waveform_topic(device, name),
        name: name.into(),
        unit: unit.into(),
        scale,
        offset: 0.25,
        format,
        sample_rate: rate,
    }
}

const RATE: f64 = 10_000.0;
const BLOCK: usize = 1000;
const BLOCKS: u64 = 25;
const CONFIG: &str = "configs/paper_case1_loose.toml";

/// The round-trip recording: two channels (s16le, s32le), keyphasor and
/// truth topics, three metadata records and a config attachment.
/// Returns the summary and the codes written per channel.
fn write_sample(path: &Path) -> (RecordSummary, Vec<Vec<i32>>) {
    let opts = RecorderOptions::new().start_time_ns(1_700_000_000_000_000_000);
    let mut rec = Recorder::create(path, opts).unwrap();
    let run = serde_json::json!({"case": "paper_case1_loose", "duration": 2.5, "simulated": true});
    rec.add_metadata_json("run", &run, &[("simulated", "true")])
        .unwrap();
    rec.add_metadata_json("rig", &serde_json::json!({"name": "reference_rig"}), &[])
        .unwrap();
    rec.add_metadata_json("daq", &serde_json::json!({"rate": RATE}), &[])
        .unwrap();
    let toml = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join(CONFIG)).unwrap();
    rec.add_attachment("paper_case1_loose.toml", "application/toml", &toml, 0)
        .unwrap();
    let chs: Vec<ChannelId> = [
        channel("dev1", "disk1_x", "m", 1e-7, SampleFormat::S16Le, RATE),
        channel("dev1", "ped_acc", "m/s^2", 1e-4, SampleFormat::S32Le, RATE),
    ]
    .iter()
    .map(|c| rec.add_waveform_channel(c).unwrap())
    .collect();
    let truth_meta = BTreeMap::from([("sample_interval_s".to_string(), "0.2".to_string())]);
    let truth_topic = rec.add_truth_channel("/truth/nodes", &truth_meta).unwrap();
    let mut noise = Noise(1);
    let mut all = vec![Vec::new(), Vec::new()];
    let dt = 1.0 / RATE;
    for b in 0..BLOCKS {
        let first = b * BLOCK as u64;
        let t0 = first as f64 * dt;
        for (k, &ch) in chs.iter().enumerate() {
            let mut codes = sine_codes(&mut noise, RATE, 70.0, 9000.0, 20.0, first, BLOCK);
            if k == 1 {
                codes.iter_mut().for_each(|c| *c *= 1000); // beyond 16 bits
            }
            rec.write_block(ch, t0, dt, first, &codes).unwrap();
            all[k].extend(codes);
        }
        if b % 4 == 0 {
            rec.write_keyphasor("inner", t0, b / 4, 4200.0).unwrap();
            // two truth samples per block, 0.2 s apart
            let k = b as f64;
            let signal = |q: &str, values: Vec<f64>| TruthSignal {
                name: format!("5.{q}"),
                unit: "m".into(),
                values,
                node: 5,
                quantity: q.into(),
                ..TruthSignal::default()
            };
            let block = TruthBlock {
                t0,
                dt: 0.2,
                first_index: b / 2,
                count: 2,
                signals: vec![
                    signal("x", vec![1e-6 * k, 1e-6 * k + 0.5e-6]),
                    signal("y", vec![-2e-6 * k, f64::MIN_POSITIVE]),
                ],
            };
            rec.write_truth_block(truth_topic, &block).unwrap();
        }
    }
    (rec.finish().unwrap(), all)
}

#[test]
fn round_trip() {
    let path = out("record_round_trip.mcap");
    let (summary, written) = write_sample(&path);
    let keyphasors = BLOCKS.div_ceil(4);
    assert_eq!(summary.waveform_blocks, 2 * BLOCKS);
    assert_eq!(summary.samples, 2 * BLOCKS * BLOCK as u64);
    // overall per block, keyphasor and truth every 4th block
    assert_eq!(summary.json_messages, 2 * BLOCKS + keyphasors);
    assert_eq!(summary.truth_blocks, keyphasors);
    assert_eq!(summary.messages, 4 * BLOCKS + 2 * keyphasors);
    assert_eq!((summary.metadata, summary.attachments), (3, 1));
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(summary.bytes, bytes.len() as u64);

    let s = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("summary section");
    let stats = s.stats.as_ref().unwrap();
    assert_eq!(stats.message_count, summary.messages);
    assert_eq!(stats.channel_count, 6);
    assert_eq!(stats.schema_count, 4); // waveform, overall, keyphasor, truth
    // zstd chunks, closed at each 1 s flush of the 2.5 s run
    assert_eq!(s.chunk_indexes.len(), 3);
    assert!(s.chunk_indexes.iter().all(|c| c.compression == "zstd"));
    let schemas: BTreeMap<&str, &str> = s
        .schemas
        .values()
        .map(|x| (x.name.as_str(), x.encoding.as_str()))
        .collect();
    assert_eq!(schemas[WAVEFORM_SCHEMA_NAME], "protobuf");
    assert_eq!(schemas[OVERALL.name], "jsonschema");
    assert_eq!(schemas[KEYPHASOR.name], "jsonschema");
    let wf_schema = s
        .schemas
        .values()
        .find(|x| x.name == WAVEFORM_SCHEMA_NAME)
        .unwrap();
    assert_eq!(&wf_schema.data[..], WAVEFORM_DESCRIPTOR_SET);
    assert_eq!(schemas[TRUTH_SCHEMA_NAME], "protobuf");
    let truth_schema = s.schemas.values().find(|x| x.name == TRUTH_SCHEMA_NAME);
    assert_eq!(&truth_schema.unwrap().data[..], TRUTH_DESCRIPTOR_SET);
    let topics: BTreeMap<&str, &str> = s
        .channels
        .values()
        .map(|c| (c.topic.as_str(), c.message_encoding.as_str()))
        .collect();
    assert_eq!(
        topics.keys().copied().collect::<Vec<_>>(),
        [
            "/daq/dev1/disk1_x",
            "/daq/dev1/disk1_x/overall",
            "/daq/dev1/ped_acc",
            "/daq/dev1/ped_acc/overall",
            "/daq/keyphasor/inner",
            "/truth/nodes"
        ]
    );
    assert_eq!(topics["/daq/dev1/disk1_x"], "protobuf");
    assert_eq!(topics["/truth/nodes"], "protobuf");
    let disk = s
        .channels
        .values()
        .find(|c| c.topic == "/daq/dev1/disk1_x")
        .unwrap();
    assert_eq!(disk.metadata["format"], "s16le");
    assert_eq!(disk.metadata["sample_rate"], "10000");

    // Metadata and attachments.
    let mut meta = BTreeMap::new();
    for idx in &s.metadata_indexes {
        let m = mcap::read::metadata(&bytes, idx).unwrap();
        meta.insert(m.name.clone(), m.metadata);
    }
    assert_eq!(meta.keys().collect::<Vec<_>>(), ["daq", "rig", "run"]);
    assert_eq!(meta["run"]["case"], "paper_case1_loose");
    assert_eq!(meta["run"]["simulated"], "true");
    assert_eq!(meta["run"]["software_version"], env!("CARGO_PKG_VERSION"));
    let run: serde_json::Value = serde_json::from_str(&meta["run"]["json"]).unwrap();
    assert_eq!(run["duration"], 2.5);
    assert_eq!(s.attachment_indexes.len(), 1);
    let a = mcap::read::attachment(&bytes, &s.attachment_indexes[0]).unwrap();
    assert_eq!(
        (a.name.as_str(), a.media_type.as_str()),
        ("paper_case1_loose.toml", "application/toml")
    );
    let toml = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join(CONFIG)).unwrap();
    assert_eq!(&a.data[..], &toml[..]);

    // Messages: codes, times, scale; overall agrees with the codes.
    let start = 1_700_000_000_000_000_000u64;
    let mut got: BTreeMap<String, Vec<i32>> = BTreeMap::new();
    let mut sequences: BTreeMap<String, u32> = BTreeMap::new();
    let mut overall_count = 0;
    let mut truth_blocks = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.clone();
        assert_eq!(m.log_time, m.publish_time);
        let seq = sequences.entry(topic.clone()).or_insert(0);
        assert_eq!(m.sequence, *seq, "{topic}");
        *seq += 1;
        if topic == "/truth/nodes" {
            let b = TruthBlock::decode(&m.data[..]).unwrap();
            assert_eq!(m.log_time - start, (b.t0 * 1e9).round() as u64);
            let k = (b.first_index / 2) as f64;
            assert_eq!(
                b.signals[0].values,
                [1e-6 * 4.0 * k, 1e-6 * 4.0 * k + 0.5e-6]
            );
            assert_eq!(b.signals[1].values, [-2e-6 * 4.0 * k, f64::MIN_POSITIVE]);
            truth_blocks += 1;
        } else if m.channel.message_encoding == "protobuf" {
            let b = WaveformBlock::decode(&m.data[..]).unwrap();
            let codes = b.decode_codes().unwrap();
            let have = got.entry(topic.clone()).or_default();
            assert_eq!(b.first_index, have.len() as u64);
            assert_eq!(b.dt, 1.0 / RATE);
            assert_eq!(b.offset, 0.25);
            let t0 = b.t0.unwrap();
            let ns = t0.seconds as u64 * 1_000_000_000 + t0.nanos as u64;
            assert_eq!(ns, m.log_time);
            assert_eq!(
                ns - start,
                (b.first_index as f64 / RATE * 1e9).round() as u64
            );
            if topic.ends_with("disk1_x") {
                assert_eq!(
                    (
                        b.scale,
                        b.unit.as_str(),
                        b.format.as_str(),
                        b.channel.as_str()
                    ),
                    (1e-7, "m", "s16le", "disk1_x")
                );
                assert_eq!(b.codes.len(), 2 * BLOCK);
            } else {
                assert_eq!(
                    (b.scale, b.unit.as_str(), b.format.as_str()),
                    (1e-4, "m/s^2", "s32le")
                );
                assert_eq!(b.codes.len(), 4 * BLOCK);
            }
            have.extend(codes);
        } else if topic.ends_with("/overall") {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            let parent = topic.trim_end_matches("/overall");
            let k = if parent.ends_with("disk1_x") { 0 } else { 1 };
            let scale = if k == 0 { 1e-7 } else { 1e-4 };
            let t0 = v["t0"].as_f64().unwrap();
            let first = (t0 * RATE).round() as usize;
            let block = &written[k][first..first + BLOCK];
            let mean = block.iter().map(|&c| c as f64).sum::<f64>() / BLOCK as f64;
            let lo = *block.iter().min().unwrap() as f64;
            let hi = *block.iter().max().unwrap() as f64;
            assert!((v["mean"].as_f64().unwrap() - (0.25 + scale * mean)).abs() < 1e-12);
            assert!((v["peak_to_peak"].as_f64().unwrap() - scale * (hi - lo)).abs() < 1e-9);
            // a sine of amplitude A has RMS A / sqrt(2)
            let a = if k == 0 { 9000.0 } else { 9e6 };
            let rms = v["rms"].as_f64().unwrap() / scale;
            assert!((rms / (a / 2f64.sqrt()) - 1.0).abs() < 0.01, "{rms}");
            overall_count += 1;
        } else {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert_eq!(
                m.log_time - start,
                (v["time"].as_f64().unwrap() * 1e9).round() as u64
            );
        }
    }
    assert_eq!(overall_count, 2 * BLOCKS);
    assert_eq!(truth_blocks, keyphasors);
    assert_eq!(got["/daq/dev1/disk1_x"], written[0]);
    assert_eq!(got["/daq/dev1/ped_acc"], written[1]);

    // The reader joins the truth blocks into one series per signal.
    let rec = rotordaq::recording::Recording::open(&path).unwrap();
    assert_eq!(rec.truth_topics(), ["/truth/nodes"]);
    let t = rec.truth_series("/truth/nodes").unwrap().unwrap();
    let n = 2 * keyphasors as usize;
    assert_eq!((t.len(), t.dt, t.signals.len()), (n, 0.2, 2));
    for (j, &time) in t.time.iter().enumerate() {
        assert!((time - 0.2 * j as f64).abs() < 1e-12, "{j}: {time}");
        let k = (j / 2) as f64;
        let x = 1e-6 * 4.0 * k + if j % 2 == 1 { 0.5e-6 } else { 0.0 };
        assert_eq!(t.signal("5.x").unwrap().values[j], x);
    }
    let y = t.signal("5.y").unwrap();
    assert_eq!(
        (y.node, y.quantity.as_str(), y.unit.as_str()),
        (5, "y", "m")
    );
    assert!(rec.truth_series("/truth/pedestal").unwrap().is_none());
}

/// A log written before the truth blocks (one JSON message per sample, and
/// on `/truth/pedestal` and `/truth/contacts` per pedestal) reads into the
/// same series: times, values, the regime as codes of its levels.
#[test]
fn legacy_json_truth_reads_as_series() {
    let path = out("record_legacy_truth.mcap");
    let mut rec = Recorder::create(&path, RecorderOptions::new()).unwrap();
    let schema = r#"{"title": "legacy"}"#;
    let meta = BTreeMap::from([("sample_interval_s".to_string(), "1e-4".to_string())]);
    for topic in ["/truth/nodes", "/truth/pedestal", "/truth/contacts"] {
        rec.add_json_channel(topic, "rotordaq.Legacy", schema, &meta)
            .unwrap();
    }
    let regimes = ["contact", "lifted", "capped"];
    for k in 0..5u32 {
        let t = f64::from(k) * 1e-4;
        let v = f64::from(k);
        let nodes = serde_json::json!({"nodes": [{"node": 13, "x": v, "y": -v}], "time": t});
        rec.write_json("/truth/nodes", "rotordaq.Legacy", schema, t, &nodes)
            .unwrap();
        for (p, name) in ["p1", "p2"].iter().enumerate() {
            let q = v + 10.0 * p as f64;
            let ped =
                serde_json::json!({"pedestal": name, "theta": q, "time": t, "zx": q, "zy": -q});
            rec.write_json("/truth/pedestal", "rotordaq.Legacy", schema, t, &ped)
                .unwrap();
        }
        let contacts = serde_json::json!({"edges": [
            {"edge": "A", "lift": v, "regime": regimes[k as usize % 3]},
            {"edge": "B", "lift": -v, "regime": "contact"}
        ], "pedestal": "p1", "time": t});
        rec.write_json("/truth/contacts", "rotordaq.Legacy", schema, t, &contacts)
            .unwrap();
    }
    rec.finish().unwrap();
    let r = rotordaq::recording::Recording::open(&path).unwrap();
    assert_eq!(r.truth_topics().len(), 3);
    let nodes = r.truth_series("/truth/nodes").unwrap().unwrap();
    assert_eq!(nodes.dt, 1e-4);
    // the messages' own `time`s
    let times: Vec<f64> = (0..5u32).map(|k| f64::from(k) * 1e-4).collect();
    assert_eq!(nodes.time, times);
    assert_eq!(
        nodes.signal("13.x").unwrap().values,
        [0.0, 1.0, 2.0, 3.0, 4.0]
    );
    assert_eq!(nodes.signal("13.y").unwrap().node, 13);
    let ped = r.truth_series("/truth/pedestal").unwrap().unwrap();
    assert_eq!(ped.len(), 5, "one time per sample of the first pedestal");
    assert_eq!(ped.signals.len(), 6);
    assert_eq!(
        ped.signal("p2.zy").unwrap().values,
        [-10.0, -11.0, -12.0, -13.0, -14.0]
    );
    assert_eq!(ped.signal("p1.theta").unwrap().unit, "rad");
    let c = r.truth_series("/truth/contacts").unwrap().unwrap();
    let regime = c.signal("p1.A.regime").unwrap();
    assert_eq!(regime.values, [0.0, 1.0, 2.0, 0.0, 1.0]);
    assert_eq!(regime.levels, regimes);
    assert_eq!(c.signal("p1.B.lift").unwrap().values[4], -4.0);
}

#[test]
fn bit_identical_output() {
    let (a, b) = (out("record_det_a.mcap"), out("record_det_b.mcap"));
    write_sample(&a);
    write_sample(&b);
    let (a, b) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    assert!(a == b, "two recordings of the same data differ");
}

#[test]
fn bad_input_is_an_error_naming_the_file() {
    let path = out("record_bad.mcap");
    let mut rec = Recorder::create(&path, RecorderOptions::new()).unwrap();
    let ch = rec
        .add_waveform_channel(&channel("d", "c", "V", 1.0, SampleFormat::S16Le, 100.0))
        .unwrap();
    for e in [
        rec.write_block(ch, 0.0, 0.01, 0, &[1, 40_000]).unwrap_err(),
        rec.write_block(ch, f64::NAN, 0.01, 0, &[1]).unwrap_err(),
        rec.write_block(ch, 0.0, 0.0, 0, &[1]).unwrap_err(),
        rec.add_waveform_channel(&channel("d", "c", "V", 1.0, SampleFormat::S16Le, 100.0))
            .unwrap_err(),
        rec.write_json("/x", "A", "not json", 0.0, &serde_json::json!({}))
            .unwrap_err(),
    ] {
        assert!(
            e.to_string().starts_with(&path.display().to_string()),
            "{e}"
        );
    }
    rec.write_json("/x", "A", "{}", 0.0, &serde_json::json!({}))
        .unwrap();
    assert!(
        rec.write_json("/x", "B", "{}", 0.0, &serde_json::json!({}))
            .is_err()
    );
    let no_dir = out("no/such/dir/x.mcap");
    let e = Recorder::create(&no_dir, RecorderOptions::new())
        .err()
        .unwrap();
    assert!(e.to_string().contains("no/such/dir"), "{e}");
    rec.finish().unwrap();
    // Dropping an unfinished recorder still leaves a complete file.
    let dropped = out("record_dropped.mcap");
    {
        let mut rec = Recorder::create(&dropped, RecorderOptions::new()).unwrap();
        let ch = rec
            .add_waveform_channel(&channel("d", "c", "V", 1.0, SampleFormat::S16Le, 100.0))
            .unwrap();
        rec.write_block(ch, 0.0, 0.01, 0, &[1, 2, 3]).unwrap();
    }
    let bytes = std::fs::read(&dropped).unwrap();
    assert_eq!(mcap::MessageStream::new(&bytes).unwrap().count(), 2);
}

/// A 16-bit channel at 25.6 kS/s for 10 s, sine plus white noise, blocks of
/// 2560 samples, overall topic on: whole file size per sample.
#[test]
fn bytes_per_sample_16_bit() {
    let rate = 25_600.0;
    let n = 2560;
    let cases = [
        // (amplitude, noise sigma) in codes; the first is asserted
        (8000.0, 8.0),
        (8000.0, 2.0),
        (20000.0, 30.0),
        (0.0, 10000.0), // nearly incompressible
    ];
    for (i, &(amp, sigma)) in cases.iter().enumerate() {
        let path = out(&format!("record_size_{i}.mcap"));
        let mut rec = Recorder::create(&path, RecorderOptions::new()).unwrap();
        let ch = rec
            .add_waveform_channel(&channel(
                "dev1",
                "disk1_x",
                "m",
                1e-7,
                SampleFormat::S16Le,
                rate,
            ))
            .unwrap();
        let mut noise = Noise(7);
        for b in 0..100u64 {
            let first = b * n as u64;
            let codes = sine_codes(&mut noise, rate, 70.0, amp, sigma, first, n);
            rec.write_block(ch, first as f64 / rate, 1.0 / rate, first, &codes)
                .unwrap();
        }
        let s = rec.finish().unwrap();
        let per = s.bytes as f64 / s.samples as f64;
        println!(
            "16-bit, sine {amp} codes + noise sigma {sigma} codes, 25.6 kS/s x 10 s: {} bytes, {per:.3} bytes/sample ({} chunks)",
            s.bytes, s.chunks
        );
        if i == 0 {
            assert!(per <= 2.2, "{per} bytes/sample");
        }
    }
}

/// The writer half of `sigkill_loses_at_most_one_flush_interval`: runs only
/// in the child process (env `ROTORDAQ_CRASH_WRITER`=file). Two 16-bit
/// channels at 25.6 kS/s, acquisition time 0.2 s per 10 ms of wall time;
/// writes `<file>.flushed` (acquisition time of the last flush) and
/// `<file>.reached` (acquisition time written) atomically as it goes.
/// Ignored by default so that a normal run does not count it as a passed
/// test that did nothing; the parent runs it with `--ignored`.
#[test]
#[ignore = "writer half of sigkill_loses_at_most_one_flush_interval, run by it in a child process"]
fn crash_writer_child() {
    let Some(path) = std::env::var_os("ROTORDAQ_CRASH_WRITER") else {
        return;
    };
    let path = PathBuf::from(path);
    let note = |ext: &str, t: f64| {
        let tmp = path.with_extension(format!("{ext}.tmp"));
        std::fs::write(&tmp, t.to_string()).unwrap();
        std::fs::rename(&tmp, path.with_extension(ext)).unwrap();
    };
    let rate = 25_600.0;
    let n = 2560; // 0.1 s blocks
    let mut rec = Recorder::create(&path, RecorderOptions::new()).unwrap();
    let chs = [
        rec.add_waveform_channel(&channel("dev1", "a", "V", 1e-3, SampleFormat::S16Le, rate))
            .unwrap(),
        rec.add_waveform_channel(&channel("dev1", "b", "V", 1e-3, SampleFormat::S16Le, rate))
            .unwrap(),
    ];
    let mut noise = Noise(3);
    let wall = Instant::now();
    let mut flushes = 0;
    for b in 0u64.. {
        assert!(
            wall.elapsed() < Duration::from_secs(60),
            "parent never killed us"
        );
        let first = b * n as u64;
        let t0 = first as f64 / rate;
        for &ch in &chs {
            let codes = sine_codes(&mut noise, rate, 70.0, 8000.0, 8.0, first, n);
            rec.write_block(ch, t0, 1.0 / rate, first, &codes).unwrap();
        }
        if rec.flushes() != flushes {
            flushes = rec.flushes();
            note("flushed", rec.flushed_until().unwrap());
        }
        note("reached", t0 + n as f64 / rate);
        if b % 2 == 1 {
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

#[test]
fn sigkill_loses_at_most_one_flush_interval() {
    let path = out("record_crash.mcap");
    let read_f64 = |ext: &str| -> Option<f64> {
        std::fs::read_to_string(path.with_extension(ext))
            .ok()?
            .parse()
            .ok()
    };
    for ext in ["mcap", "flushed", "reached"] {
        let _ = std::fs::remove_file(path.with_extension(ext));
    }
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "crash_writer_child",
            "--exact",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("ROTORDAQ_CRASH_WRITER", &path)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let wall = Instant::now();
    while read_f64("flushed").is_none_or(|t| t < 5.0) {
        assert!(
            wall.elapsed() < Duration::from_secs(50),
            "child made no progress"
        );
        assert!(child.try_wait().unwrap().is_none(), "child exited");
        std::thread::sleep(Duration::from_millis(2));
    }
    // Land between two flushes (about 0.7 s of acquisition after one).
    std::thread::sleep(Duration::from_millis(35));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let flushed = read_f64("flushed").unwrap();
    let reached = read_f64("reached").unwrap();

    let bytes = std::fs::read(&path).unwrap();
    assert!(mcap::Summary::read(&bytes).is_err() || mcap::Summary::read(&bytes).unwrap().is_none());
    let mut end: BTreeMap<String, f64> = BTreeMap::new();
    let mut stream_error = None;
    for m in mcap::MessageStream::new_with_options(&bytes, Options::IgnoreEndMagic.into()).unwrap()
    {
        match m {
            Ok(m) if m.channel.message_encoding != "protobuf" => {}
            Ok(m) => {
                let b = WaveformBlock::decode(&m.data[..]).unwrap();
                let e = end.entry(m.channel.topic.clone()).or_insert(0.0);
                assert_eq!(b.first_index, (*e * 25_600.0).round() as u64, "gap");
                *e = (b.first_index + b.decode_codes().unwrap().len() as u64) as f64 / 25_600.0;
            }
            Err(e) => {
                stream_error = Some(e.to_string());
                break;
            }
        }
    }
    let recovered = end.get("/daq/dev1/b").copied().unwrap_or(0.0);
    println!(
        "SIGKILL at acquisition time {reached:.2} s ({} bytes on disk, reader stopped at: {stream_error:?}): \
         recovered {recovered:.2} s of both channels, last flush at {flushed:.2} s, lost {:.2} s",
        bytes.len(),
        reached - recovered
    );
    assert!(end.len() == 2 && end["/daq/dev1/a"] >= recovered);
    assert!(
        recovered >= flushed - 1e-9,
        "data before the last flush lost"
    );
    // One flush interval plus one write (0.1 s) at most.
    assert!(
        reached - recovered <= 1.1 + 1e-9,
        "lost {} s",
        reached - recovered
    );
}

/// A file cut anywhere reads linearly up to the cut: whole chunks before it
/// decode, nothing panics, and more file never means fewer messages.
#[test]
fn truncated_file_reads_prefix() {
    let path = out("record_cut.mcap");
    let (summary, _) = write_sample(&path);
    let bytes = std::fs::read(&path).unwrap();
    let mut last = 0;
    for cut in (0..bytes.len()).step_by(997).chain([bytes.len()]) {
        let Ok(stream) =
            mcap::MessageStream::new_with_options(&bytes[..cut], Options::IgnoreEndMagic.into())
        else {
            continue;
        };
        let n = stream.take_while(|m| m.is_ok()).count();
        assert!(n >= last, "cut at {cut}: {n} < {last} messages");
        last = n;
    }
    assert_eq!(last as u64, summary.messages);
}

/// Runs `tests/interop/read_mcap.py` on a fresh sample file with the Python
/// at `ROTORDAQ_INTEROP_PYTHON` (default `/tmp/venv_interop/bin/python`; make
/// it with `python3 -m venv /tmp/venv_interop && /tmp/venv_interop/bin/pip
/// install -r tests/interop/requirements.txt`).
#[test]
#[ignore = "needs a Python venv with tests/interop/requirements.txt"]
fn interop_python_reader() {
    let path = out("interop_sample.mcap");
    write_sample(&path);
    let python =
        std::env::var("ROTORDAQ_INTEROP_PYTHON").unwrap_or("/tmp/venv_interop/bin/python".into());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/read_mcap.py");
    let status = std::process::Command::new(&python)
        .arg(&script)
        .arg(&path)
        .args([
            "--expect",
            "/daq/dev1/disk1_x",
            "--expect",
            "/daq/dev1/ped_acc",
        ])
        .status()
        .unwrap_or_else(|e| panic!("{python}: {e}"));
    assert!(status.success(), "{} failed", script.display());
}
