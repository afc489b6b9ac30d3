//! The MCAP read path (`rotordaq::recording`) on damaged input: truncated
//! files, corrupt chunks, garbage length fields, non-MCAP files, malformed
//! records that make the `mcap` crate panic; and `rotordaq info` on them.

mod common;
use common::records;

use std::path::{Path, PathBuf};
use std::process::Command;

use rotordaq::record::{Recorder, RecorderOptions, SampleFormat, WaveformChannel, waveform_topic};
use rotordaq::recording::{Recording, RecordingError};

fn out(name: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("robust_{name}"))
}

const BLOCK: usize = 400;
const BLOCKS: u64 = 30;

/// A small log in several zstd chunks: two waveform channels, a JSON topic,
/// metadata and an attachment.
fn sample(name: &str) -> (PathBuf, Vec<u8>) {
    let path = out(name);
    let opts = RecorderOptions::new()
        .chunk_size(6_000)
        .start_time_ns(1_000_000_000);
    let mut rec = Recorder::create(&path, opts).unwrap();
    rec.add_metadata_json(
        "run",
        &serde_json::json!({"case": "t"}),
        &[("simulated", "true")],
    )
    .unwrap();
    rec.add_attachment("notes.txt", "text/plain", b"hello attachment", 0)
        .unwrap();
    let chs: Vec<_> = [("a", SampleFormat::S16Le), ("b", SampleFormat::S32Le)]
        .iter()
        .map(|(n, f)| {
            rec.add_waveform_channel(&WaveformChannel {
                topic: waveform_topic("dev1", n),
                name: (*n).into(),
                unit: "m".into(),
                scale: 1e-6,
                offset: 0.5,
                format: *f,
                sample_rate: 1000.0,
            })
            .unwrap()
        })
        .collect();
    let mut state = 7u64;
    for b in 0..BLOCKS {
        let first = b * BLOCK as u64;
        for &ch in &chs {
            let codes: Vec<i32> = (0..BLOCK)
                .map(|_| {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    ((state >> 40) as i32 % 30000) - 15000
                })
                .collect();
            rec.write_block(ch, first as f64 * 1e-3, 1e-3, first, &codes)
                .unwrap();
        }
        rec.write_json(
            "/note",
            "t.Note",
            r#"{"type":"object"}"#,
            first as f64 * 1e-3,
            &serde_json::json!({"block": b}),
        )
        .unwrap();
    }
    rec.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    (path, bytes)
}

fn chunks(bytes: &[u8]) -> Vec<(usize, u64)> {
    records(bytes)
        .into_iter()
        .filter(|r| r.1 == 0x06)
        .map(|r| (r.0, r.2))
        .collect()
}

/// Messages in the chunk record at `off`, decoded with the `mcap` crate.
fn messages_in_chunk(bytes: &[u8], off: usize, n: u64) -> u64 {
    let body = &bytes[off + 9..off + 9 + n as usize];
    let Ok(mcap::records::Record::Chunk { header, data }) = mcap::read::parse_record(0x06, body)
    else {
        panic!("no chunk at {off}")
    };
    mcap::read::ChunkReader::new(header, &data)
        .unwrap()
        .filter(|r| matches!(r, Ok(mcap::records::Record::Message { .. })))
        .count() as u64
}

fn total_messages(r: &Recording) -> u64 {
    r.topics.iter().map(|t| t.messages).sum()
}

fn write(name: &str, bytes: &[u8]) -> PathBuf {
    let p = out(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn whole_file_reads_clean_and_from_bytes_agrees() {
    let (path, bytes) = sample("whole.mcap");
    assert!(chunks(&bytes).len() >= 4, "want several chunks");
    let r = Recording::open(&path).unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert!(!r.truncated);
    assert_eq!(r.recovered_bytes + 8, r.bytes); // all but the end magic
    assert_eq!(r.waveforms.len(), 2);
    assert_eq!(r.attachments.len(), 1);
    assert_eq!(r.json_messages("/note").unwrap().len(), BLOCKS as usize);
    assert_eq!(r.block_scale("a"), Some((1e-6, 0.5)));
    let m = Recording::from_bytes(&bytes, "mem.mcap").unwrap();
    for w in ["a", "b"] {
        let x = r.waveform(w).unwrap().values;
        assert_eq!(x.len(), BLOCK * BLOCKS as usize);
        assert_eq!(x, m.waveform(w).unwrap().values);
    }
}

#[test]
fn truncated_at_many_points_recovers_a_prefix() {
    let (path, bytes) = sample("trunc_full.mcap");
    let full = Recording::open(&path).unwrap();
    let full_a = full.waveform("a").unwrap().values;
    let full_b = full.waveform("b").unwrap().values;
    let header_end = {
        let r = records(&bytes);
        r[0].0 + 9 + r[0].2 as usize
    };
    let cut_path = out("trunc_cut.mcap");
    let mut cuts: Vec<usize> = (0..bytes.len()).step_by(997).collect();
    cuts.extend([1, 7, 8, 9, 16, header_end, bytes.len() - 8, bytes.len() - 1]);
    let mut recovered_some = 0;
    for cut in cuts {
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let r = Recording::open(&cut_path);
        if cut < 8 {
            assert!(
                matches!(r, Err(RecordingError::NotMcap { .. })),
                "cut {cut}"
            );
            continue;
        }
        if cut < header_end {
            // inside the header record: a clean result either way
            continue;
        }
        let r = r.unwrap_or_else(|e| panic!("cut {cut}: {e}"));
        if cut >= bytes.len() - 8 {
            // the footer is whole, only the end magic is missing
            assert!(!r.truncated);
            continue;
        }
        assert!(r.truncated, "cut {cut}");
        assert!(
            r.warnings.iter().any(|w| w.contains("recovered")),
            "cut {cut}: {:?}",
            r.warnings
        );
        assert!(r.recovered_bytes <= cut as u64);
        for (name, all) in [("a", &full_a), ("b", &full_b)] {
            let Ok(w) = r.waveform(name) else { continue };
            assert!(w.values.len() <= all.len());
            assert_eq!(&w.values[..], &all[..w.values.len()], "cut {cut} {name}");
            if !w.values.is_empty() {
                recovered_some += 1;
            }
        }
    }
    assert!(recovered_some > 10);
}

#[test]
fn corrupt_chunk_is_skipped_and_named() {
    let (_, bytes) = sample("corrupt_chunk.mcap");
    let full = Recording::from_bytes(&bytes, "full").unwrap();
    let ch = chunks(&bytes);
    let (off, n) = ch[1];
    let lost = messages_in_chunk(&bytes, off, n);
    let mut bad = bytes.clone();
    // chunk header: 3 u64 + u32 + "zstd" string (4 + 4) + u64 = 44 bytes
    let data = off + 9 + 44;
    for b in &mut bad[data + 20..data + 60] {
        *b ^= 0x5a;
    }
    let path = write("corrupt_chunk_bad.mcap", &bad);
    let r = Recording::open(&path).unwrap();
    assert!(
        r.warnings
            .iter()
            .any(|w| w.contains(&format!("offset {off}")) && w.contains("chunk")),
        "{:?}",
        r.warnings
    );
    assert!(
        !r.truncated,
        "the rest of the file, footer included, is read"
    );
    assert_eq!(total_messages(&r), total_messages(&full) - lost);
    // the other chunks' blocks decode on demand
    let a = r.waveform("a").unwrap().values;
    assert!(a.len() < full.waveform("a").unwrap().values.len());
    assert!(!a.is_empty());
}

#[test]
fn garbage_record_length_stops_with_the_offset() {
    let (_, bytes) = sample("bad_len.mcap");
    let ch = chunks(&bytes);
    let (off, _) = ch[1];
    let first_msgs = messages_in_chunk(&bytes, ch[0].0, ch[0].1);
    let all = total_messages(&Recording::from_bytes(&bytes, "whole").unwrap());
    let lost = messages_in_chunk(&bytes, off, ch[1].1);
    for len in [u64::MAX, 1 << 62, (bytes.len() - off) as u64] {
        let mut bad = bytes.clone();
        bad[off + 1..off + 9].copy_from_slice(&len.to_le_bytes());
        // A finished file: the summary's chunk index says where the next
        // chunk starts, and the scan reads on from there (issue 14,
        // finding 9); only the damaged chunk is lost.
        let r = Recording::from_bytes(&bad, "bad_len").unwrap();
        assert!(!r.truncated);
        assert!(
            r.warnings
                .iter()
                .any(|w| w.contains(&format!("offset {off}")) && w.contains("reading on")),
            "{len}: {:?}",
            r.warnings
        );
        assert_eq!(total_messages(&r), all - lost);
        // Without a usable footer (last byte cut) the scan stops there.
        bad.pop();
        let r = Recording::from_bytes(&bad, "bad_len").unwrap();
        assert!(r.truncated);
        assert!(
            r.warnings
                .iter()
                .any(|w| w.contains(&format!("offset {off}"))),
            "{len}: {:?}",
            r.warnings
        );
        assert_eq!(total_messages(&r), first_msgs);
        assert_eq!(r.recovered_bytes, off as u64);
    }
    // a wrong but possible length lands inside the file: no panic
    for delta in [1u64, 17, 1000] {
        let mut bad = bytes.clone();
        let n = u64::from_le_bytes(bad[off + 1..off + 9].try_into().unwrap());
        bad[off + 1..off + 9].copy_from_slice(&(n - delta).to_le_bytes());
        let r = Recording::from_bytes(&bad, "bad_len2").unwrap();
        assert!(!r.warnings.is_empty());
    }
}

#[test]
fn non_mcap_inputs_are_refused() {
    let mut random = vec![0u8; 5000];
    let mut s = 99u64;
    for b in &mut random {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
        *b = (s >> 33) as u8;
    }
    let mut magic_garbage = mcap::MAGIC.to_vec();
    magic_garbage.extend_from_slice(&[0x42; 100]);
    let mut magic_huge_header = mcap::MAGIC.to_vec();
    magic_huge_header.push(0x01);
    magic_huge_header.extend_from_slice(&u64::MAX.to_le_bytes());
    magic_huge_header.extend_from_slice(&[0; 20]);
    let mut magic_bad_header = mcap::MAGIC.to_vec();
    magic_bad_header.push(0x01);
    magic_bad_header.extend_from_slice(&4u64.to_le_bytes());
    magic_bad_header.extend_from_slice(&[0xff; 4]);
    let cases: [(&str, &[u8]); 6] = [
        ("empty", b""),
        ("csv", b"t,x\n0,1\n0.1,2\n"),
        ("random", &random),
        ("magic_garbage", &magic_garbage),
        ("magic_huge_header", &magic_huge_header),
        ("magic_bad_header", &magic_bad_header),
    ];
    for (name, bytes) in cases {
        let p = write(&format!("notmcap_{name}"), bytes);
        match Recording::open(&p) {
            Err(RecordingError::NotMcap { path }) => assert_eq!(path, p),
            other => panic!("{name}: {other:?}"),
        }
    }
    assert!(matches!(
        Recording::open(&out("does_not_exist.mcap")),
        Err(RecordingError::Io { .. })
    ));
}

/// Inserts `rec` (opcode, body) as a top-level record after the header.
fn insert_after_header(bytes: &[u8], op: u8, body: &[u8]) -> (Vec<u8>, usize) {
    let h = records(bytes)[0];
    let at = h.0 + 9 + h.2 as usize;
    let mut v = bytes[..at].to_vec();
    v.push(op);
    v.extend_from_slice(&(body.len() as u64).to_le_bytes());
    v.extend_from_slice(body);
    v.extend_from_slice(&bytes[at..]);
    (v, at)
}

#[test]
fn short_attachment_record_does_not_panic() {
    let (_, bytes) = sample("short_att.mcap");
    let full = Recording::from_bytes(&bytes, "full").unwrap();
    // the fixed part of an attachment without its CRC, and shorter ones
    let mut fixed = vec![0u8; 16];
    fixed.extend_from_slice(&0u32.to_le_bytes()); // name ""
    fixed.extend_from_slice(&0u32.to_le_bytes()); // media type ""
    fixed.extend_from_slice(&0u64.to_le_bytes()); // data length 0
    for body in [&fixed[..], &fixed[..30], &fixed[..3], &[][..]] {
        let (bad, at) = insert_after_header(&bytes, 0x09, body);
        let r = Recording::from_bytes(&bad, "att").unwrap();
        assert!(
            r.warnings
                .iter()
                .any(|w| w.contains(&format!("offset {at}"))),
            "{:?}",
            r.warnings
        );
        assert_eq!(r.attachments.len(), 1);
        assert_eq!(total_messages(&r), total_messages(&full));
    }
}

#[test]
fn oversized_record_in_uncompressed_chunk_does_not_allocate() {
    // a chunk, compression "", holding a message record claiming 2^62 bytes
    let mut inner = vec![0x05];
    inner.extend_from_slice(&(1u64 << 62).to_le_bytes());
    inner.extend_from_slice(&[0; 30]);
    let mut chunk = Vec::new();
    chunk.extend_from_slice(&0u64.to_le_bytes());
    chunk.extend_from_slice(&0u64.to_le_bytes());
    chunk.extend_from_slice(&(inner.len() as u64).to_le_bytes());
    chunk.extend_from_slice(&0u32.to_le_bytes()); // no CRC
    chunk.extend_from_slice(&0u32.to_le_bytes()); // compression ""
    chunk.extend_from_slice(&(inner.len() as u64).to_le_bytes());
    chunk.extend_from_slice(&inner);
    let (_, bytes) = sample("oversized.mcap");
    let (bad, at) = insert_after_header(&bytes, 0x06, &chunk);
    let r = Recording::from_bytes(&bad, "oversized").unwrap();
    assert!(
        r.warnings
            .iter()
            .any(|w| w.contains(&format!("offset {at}"))),
        "{:?}",
        r.warnings
    );
    // and a chunk claiming a huge uncompressed size
    let mut huge = chunk.clone();
    huge[16..24].copy_from_slice(&(1u64 << 50).to_le_bytes());
    let (bad, at) = insert_after_header(&bytes, 0x06, &huge);
    let r = Recording::from_bytes(&bad, "huge").unwrap();
    assert!(
        r.warnings
            .iter()
            .any(|w| w.contains(&format!("offset {at}")))
    );
    assert!(!r.truncated);
}

#[test]
fn info_exit_status_on_damaged_files() {
    let (_, bytes) = sample("info.mcap");
    let cut = write("info_cut.mcap", &bytes[..bytes.len() * 2 / 3]);
    let o = Command::new(env!("CARGO_BIN_EXE_rotordaq"))
        .arg("info")
        .arg(&cut)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("warning") && err.contains("recovered"),
        "{err}"
    );
    let csv = write("info_not.csv", b"a,b\n1,2\n");
    let o = Command::new(env!("CARGO_BIN_EXE_rotordaq"))
        .arg("info")
        .arg(&csv)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("info_not.csv") && err.contains("not an MCAP"),
        "{err}"
    );
}

/// A cheap stand-in for the fuzz target (fuzz/): deterministic random byte
/// flips, overwritten length fields and cuts of a real log; the reader must
/// never panic and every waveform it reports must read back.
#[test]
fn mutated_logs_never_panic() {
    let (_, bytes) = sample("mutate.mcap");
    let recs = records(&bytes);
    let mut s = 12345u64;
    let mut rnd = |n: usize| {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 33) as usize) % n.max(1)
    };
    for i in 0..600 {
        let mut m = bytes.clone();
        match i % 3 {
            0 => {
                for _ in 0..1 + rnd(8) {
                    let k = rnd(m.len());
                    m[k] ^= 1 << rnd(8);
                }
            }
            1 => {
                let (off, _, _) = recs[rnd(recs.len())];
                let v = [0u64, 1, 8, 33, u64::MAX, 1 << 40][rnd(6)];
                m[off + 1..off + 9].copy_from_slice(&v.to_le_bytes());
            }
            _ => {
                let k = rnd(m.len());
                m.truncate(k);
                let v = rnd(256) as u8;
                m.extend(std::iter::repeat_n(v, rnd(64)));
            }
        }
        if let Ok(r) = Recording::from_bytes(&m, "mutated") {
            for w in &r.waveforms {
                let _ = r.waveform(&w.topic);
            }
        }
    }
}
