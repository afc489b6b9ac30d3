//! `Recording::stream_blocks_split`, the streaming pass of `analyze
//! --threads N` (zstd shared by the workers): every sink gets exactly its
//! channels' samples, as written, in order, for any number of sinks; a
//! damaged chunk fails with the error of the one-thread pass after the
//! sinks had every block before it; a sink that stops or panics ends the
//! pass without hanging.

mod common;

use rotordaq::record::{Recorder, RecorderOptions, SampleFormat, WaveformChannel, waveform_topic};
use rotordaq::recording::{Block, Recording};
use std::path::{Path, PathBuf};

fn out(name: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("stream_split_{name}"))
}

const CHANNELS: usize = 5;
const SCALE: f64 = 1e-3;
const OFFSET: f64 = 0.25;

/// The code of sample `k` of channel `c` (distinct per channel and
/// sample, within 16 bits).
fn code(c: usize, k: u64) -> i32 {
    ((k * (2 * c as u64 + 3) + 1000 * c as u64) % 60_001) as i32 - 30_000
}

/// Block `b`'s length: uneven, so that blocks and chunks do not line up.
fn block_len(b: u64) -> usize {
    300 + (b * 7919 % 900) as usize
}

/// Five channels (s16, s32, f32, s16, f64) in small chunks, `blocks`
/// blocks each, block `b` of `len(b)` samples.
fn write_log(path: &Path, blocks: u64, len: impl Fn(u64) -> usize) -> Vec<u64> {
    let formats = [
        SampleFormat::S16Le,
        SampleFormat::S32Le,
        SampleFormat::F32Le,
        SampleFormat::S16Le,
        SampleFormat::F64Le,
    ];
    let mut rec = Recorder::create(
        path,
        RecorderOptions::new().overall(false).chunk_size(16_000),
    )
    .unwrap();
    let chs: Vec<_> = formats
        .iter()
        .enumerate()
        .map(|(c, &format)| {
            let name = format!("ch{c}");
            rec.add_waveform_channel(&WaveformChannel {
                topic: waveform_topic("dev1", &name),
                name,
                unit: "V".into(),
                scale: SCALE,
                offset: OFFSET,
                format,
                sample_rate: 10_000.0,
            })
            .unwrap()
        })
        .collect();
    let mut first = 0u64;
    let mut lens = Vec::new();
    for b in 0..blocks {
        let n = len(b);
        for (c, &ch) in chs.iter().enumerate() {
            let codes: Vec<i32> = (0..n as u64).map(|k| code(c, first + k)).collect();
            rec.write_block(ch, first as f64 / 1e4, 1e-4, first, &codes)
                .unwrap();
        }
        lens.push(n as u64);
        first += n as u64;
    }
    rec.finish().unwrap();
    lens
}

/// The same messages rewritten without chunks (another writer's layout).
fn unchunked(src: &Path, dst: &Path) {
    let bytes = std::fs::read(src).unwrap();
    let f = std::io::BufWriter::new(std::fs::File::create(dst).unwrap());
    let mut w = mcap::WriteOptions::new()
        .use_chunks(false)
        .create(f)
        .unwrap();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        w.write(&m.unwrap()).unwrap();
    }
    w.finish().unwrap();
}

/// What one channel received: its values and the block lengths.
#[derive(Default, Clone, Debug, PartialEq)]
struct Got {
    values: Vec<f64>,
    blocks: Vec<usize>,
}

fn take(got: &mut [Got], i: usize, b: Block<'_>) {
    let g = &mut got[i];
    g.blocks.push(b.len());
    b.values_into(0..b.len(), &mut g.values);
}

/// One sink per entry of `per`, each keeping every block it gets.
fn collectors(per: &mut [Vec<Got>]) -> Vec<impl FnMut(usize, Block<'_>) -> bool + '_> {
    per.iter_mut()
        .map(|got| {
            move |i: usize, b: Block<'_>| {
                take(got, i, b);
                true
            }
        })
        .collect()
}

/// Each channel's samples through `sinks` sinks (1: `stream_blocks`).
fn split(r: &Recording, names: &[&str], sinks: usize) -> Vec<Got> {
    let mut per: Vec<Vec<Got>> = vec![vec![Got::default(); names.len()]; sinks];
    r.stream_blocks_split(names, collectors(&mut per)).unwrap();
    // Channel i only ever reaches sink i % sinks.
    (0..names.len())
        .map(|i| {
            for (s, got) in per.iter().enumerate() {
                if s != i % sinks {
                    assert!(got[i].blocks.is_empty(), "channel {i} reached sink {s}");
                }
            }
            per[i % sinks][i].clone()
        })
        .collect()
}

#[test]
fn every_sink_gets_its_channels_as_written_for_any_count() {
    let path = out("log.mcap");
    let lens = write_log(&path, 400, block_len);
    let loose = out("loose.mcap");
    unchunked(&path, &loose);
    let total: u64 = lens.iter().sum();
    let names: Vec<String> = (0..CHANNELS).map(|c| format!("ch{c}")).collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    for file in [&path, &loose] {
        for r in [
            Recording::open(file).unwrap(),
            Recording::open_linear(file).unwrap(),
        ] {
            assert!(r.warnings.is_empty(), "{:?}", r.warnings);
            for sinks in [1, 2, 3, 5, 8] {
                let got = split(&r, &names, sinks);
                for (c, g) in got.iter().enumerate() {
                    let want_blocks: Vec<usize> = lens.iter().map(|&n| n as usize).collect();
                    assert_eq!(g.blocks, want_blocks, "{} ch{c} {sinks}", file.display());
                    assert_eq!(g.values.len() as u64, total);
                    for (k, &v) in g.values.iter().enumerate() {
                        let want = OFFSET + SCALE * f64::from(code(c, k as u64));
                        // f32 storage rounds the value; the integer formats
                        // and f64 are exact.
                        let tol = if c == 2 { 4e-8 * want.abs() } else { 0.0 };
                        assert!(
                            (v - want).abs() <= tol,
                            "{} ch{c} sample {k} with {sinks} sinks: {v} against {want}",
                            file.display()
                        );
                    }
                }
            }
        }
    }
    // A subset of channels, in another order: indexes into `names`.
    let r = Recording::open(&path).unwrap();
    let got = split(&r, &["ch3", "ch0"], 2);
    assert_eq!(got[0].values[7], OFFSET + SCALE * f64::from(code(3, 7)));
    assert_eq!(got[1].values[7], OFFSET + SCALE * f64::from(code(0, 7)));
}

/// A damaged chunk that the summary scan did not decompress: the split
/// pass fails with the same error as the one-thread pass, and each sink
/// had every block before the damaged chunk and none after it.
#[test]
fn damaged_chunk_fails_like_one_thread() {
    // Blocks of one length: the scan indexes the middle chunks from the
    // summary without decompressing them.
    let path = out("damaged_src.mcap");
    write_log(&path, 400, |_| 500);
    let mut bytes = std::fs::read(&path).unwrap();
    let off = common::damage_middle_chunk(&mut bytes);
    let bad = out("damaged.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let r = Recording::open(&bad).unwrap();
    assert!(r.summary_indexed_chunks > 0);
    let names = ["ch0", "ch1", "ch2", "ch3", "ch4"];
    let mut one = vec![Got::default(); names.len()];
    let e1 = r
        .stream_blocks(&names, |i, b| {
            take(&mut one, i, b);
            true
        })
        .unwrap_err()
        .to_string();
    assert!(e1.contains(&format!("chunk at {off}")), "{e1}");
    for sinks in [2, 3] {
        let mut per: Vec<Vec<Got>> = vec![vec![Got::default(); names.len()]; sinks];
        let e = r
            .stream_blocks_split(&names, collectors(&mut per))
            .unwrap_err()
            .to_string();
        assert_eq!(e, e1);
        for (i, g) in one.iter().enumerate() {
            // One thread stops inside the damaged chunk's first bad
            // block; the split pass hands on whole chunks only.
            let mine = &per[i % sinks][i];
            assert!(mine.blocks.len() <= g.blocks.len() && g.blocks.len() - mine.blocks.len() <= 1);
            assert_eq!(mine.values[..], g.values[..mine.values.len()]);
            assert!(!mine.blocks.is_empty());
        }
    }
}

/// A sink that stops after a few blocks ends the pass; a sink that
/// panics ends it too (the panic reaches the caller, nobody hangs).
#[test]
fn a_sink_that_stops_or_panics_ends_the_pass() {
    let path = out("stop.mcap");
    write_log(&path, 400, block_len);
    let r = Recording::open(&path).unwrap();
    let names = ["ch0", "ch1", "ch2", "ch3", "ch4"];
    let mut counts = [0usize; 2];
    let fns: Vec<_> = counts
        .iter_mut()
        .enumerate()
        .map(|(s, n)| {
            move |_: usize, _: Block<'_>| {
                *n += 1;
                s == 1 || *n < 10
            }
        })
        .collect();
    r.stream_blocks_split(&names, fns).unwrap();
    assert_eq!(counts[0], 10);
    assert!(counts[1] < 400 * 2, "{}", counts[1]);
    let fns: Vec<_> = (0..3)
        .map(|s| {
            let mut n = 0;
            move |_: usize, _: Block<'_>| {
                n += 1;
                assert!(s != 2 || n < 50, "sink {s} gives up");
                true
            }
        })
        .collect();
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        r.stream_blocks_split(&names, fns)
    }));
    assert!(r.is_err());
}
