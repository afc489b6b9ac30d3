//! Speed of the TDMS reader: generates large TDMS files (default 512 MiB
//! each: 8 channels of f64 in contiguous segments, 8 channels of i16 in
//! interleaved segments, 8 channels of DAQmx i16 raw data with NI linear
//! scaling), then reads every channel to f64 through `open_source`, in
//! round-robin blocks of 65536 samples as the importer does, and prints the
//! median throughput in MB/s of file bytes (the file is in the page cache
//! after the first pass; one core).
//!
//!     cargo bench --bench import_tdms
//!     ROTORDAQ_BENCH_RUNS=7 ROTORDAQ_TDMS_BENCH_MB=1024 cargo bench --bench import_tdms

use rotordaq::import::tdms::open_source;
use std::hint::black_box;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::Instant;

const CHANNELS: usize = 8;
const META: u32 = 1 << 1;
const NEW_OBJ_LIST: u32 = 1 << 2;
const RAW: u32 = 1 << 3;
const INTERLEAVED: u32 = 1 << 5;
const DAQMX: u32 = 1 << 7;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn string(out: &mut Vec<u8>, s: &str) {
    out.extend((s.len() as u32).to_le_bytes());
    out.extend(s.as_bytes());
}

fn prop_f64(out: &mut Vec<u8>, name: &str, v: f64) {
    string(out, name);
    out.extend(10u32.to_le_bytes());
    out.extend(v.to_le_bytes());
}

fn prop_u32(out: &mut Vec<u8>, name: &str, v: u32) {
    string(out, name);
    out.extend(7u32.to_le_bytes());
    out.extend(v.to_le_bytes());
}

fn prop_str(out: &mut Vec<u8>, name: &str, v: &str) {
    string(out, name);
    out.extend(0x20u32.to_le_bytes());
    string(out, v);
}

fn segment(w: &mut impl Write, toc: u32, meta: &[u8], data: &[u8]) {
    let mut lead = b"TDSm".to_vec();
    lead.extend(toc.to_le_bytes());
    lead.extend(4713u32.to_le_bytes());
    lead.extend(((meta.len() + data.len()) as u64).to_le_bytes());
    lead.extend((meta.len() as u64).to_le_bytes());
    w.write_all(&lead).unwrap();
    w.write_all(meta).unwrap();
    w.write_all(data).unwrap();
}

#[derive(Clone, Copy, PartialEq)]
enum Layout {
    ContiguousF64,
    InterleavedI16,
    DaqmxI16,
}

/// Writes `bytes` of raw data in segments of `rows` samples per channel;
/// the first segment has the metadata, the rest reuse it (kTocMetaData
/// clear), as LabVIEW writes a long acquisition.
fn generate(path: &Path, layout: Layout, bytes: u64) -> u64 {
    let rows = 65536usize;
    let width = if layout == Layout::ContiguousF64 {
        8
    } else {
        2
    };
    let seg_bytes = rows * CHANNELS * width;
    let segments = (bytes / seg_bytes as u64).max(1);
    let mut meta = Vec::new();
    meta.extend(((CHANNELS + 2) as u32).to_le_bytes());
    for p in ["/", "/'Rig'"] {
        string(&mut meta, p);
        meta.extend(u32::MAX.to_le_bytes());
        meta.extend(0u32.to_le_bytes());
    }
    for c in 0..CHANNELS {
        string(&mut meta, &format!("/'Rig'/'ch{c}'"));
        match layout {
            Layout::ContiguousF64 | Layout::InterleavedI16 => {
                meta.extend(20u32.to_le_bytes());
                let code: u32 = if layout == Layout::ContiguousF64 {
                    10
                } else {
                    2
                };
                meta.extend(code.to_le_bytes());
                meta.extend(1u32.to_le_bytes());
                meta.extend((rows as u64).to_le_bytes());
                meta.extend(2u32.to_le_bytes());
            }
            Layout::DaqmxI16 => {
                meta.extend(0x1269u32.to_le_bytes());
                meta.extend(u32::MAX.to_le_bytes());
                meta.extend(1u32.to_le_bytes());
                meta.extend((rows as u64).to_le_bytes());
                meta.extend(1u32.to_le_bytes());
                for v in [3u32, 0, 2 * c as u32, 0, 0] {
                    meta.extend(v.to_le_bytes()); // i16, buffer 0, offset, bitmap, scale 0
                }
                meta.extend(1u32.to_le_bytes());
                meta.extend((2 * CHANNELS as u32).to_le_bytes());
                meta.extend(7u32.to_le_bytes());
                prop_u32(&mut meta, "NI_Number_Of_Scales", 2);
                prop_str(&mut meta, "NI_Scale[1]_Scale_Type", "Linear");
                prop_f64(&mut meta, "NI_Scale[1]_Linear_Slope", 3.0517578125e-4);
                prop_f64(&mut meta, "NI_Scale[1]_Linear_Y_Intercept", 0.01);
                prop_u32(&mut meta, "NI_Scale[1]_Linear_Input_Source", 0);
            }
        }
        prop_f64(&mut meta, "wf_increment", 1.0 / 51200.0);
        prop_str(&mut meta, "unit_string", "V");
    }
    let base = match layout {
        Layout::ContiguousF64 => META | NEW_OBJ_LIST | RAW,
        Layout::InterleavedI16 => META | NEW_OBJ_LIST | RAW | INTERLEAVED,
        Layout::DaqmxI16 => META | NEW_OBJ_LIST | RAW | DAQMX,
    };
    let mut w = BufWriter::with_capacity(1 << 20, std::fs::File::create(path).unwrap());
    let mut data = vec![0u8; seg_bytes];
    for s in 0..segments {
        for r in 0..rows {
            for c in 0..CHANNELS {
                let n = (s as usize * rows + r) as u64;
                let code = ((n.wrapping_mul(2654435761) >> 7) as u16 ^ c as u16) as i16;
                match layout {
                    Layout::ContiguousF64 => {
                        let at = (c * rows + r) * 8;
                        data[at..at + 8].copy_from_slice(&(code as f64 * 1e-3).to_le_bytes());
                    }
                    _ => {
                        let at = (r * CHANNELS + c) * 2;
                        data[at..at + 2].copy_from_slice(&code.to_le_bytes());
                    }
                }
            }
        }
        if s == 0 {
            segment(&mut w, base, &meta, &data);
        } else {
            segment(&mut w, base & !(META | NEW_OBJ_LIST), &[], &data);
        }
    }
    w.flush().unwrap();
    std::fs::metadata(path).unwrap().len()
}

fn bench(name: &str, layout: Layout, mb: u64, runs: usize) {
    let path =
        std::env::temp_dir().join(format!("rotordaq-bench-{}-{name}.tdms", std::process::id()));
    let size = generate(&path, layout, mb << 20);
    let mut walls = Vec::new();
    let mut samples = 0u64;
    for _ in 0..runs {
        let t = Instant::now();
        let mut src = open_source(&path).unwrap();
        let mut buf = Vec::with_capacity(65536);
        let mut sum = 0.0;
        samples = 0;
        loop {
            let mut any = false;
            for c in 0..src.channels().len() {
                buf.clear();
                src.read_next(c, 65536, &mut buf).unwrap();
                any |= !buf.is_empty();
                samples += buf.len() as u64;
                sum += buf[..buf.len().min(1)].iter().sum::<f64>();
            }
            if !any {
                break;
            }
        }
        black_box(sum);
        walls.push(t.elapsed().as_secs_f64());
    }
    let _ = std::fs::remove_file(&path);
    let m = median(walls.clone());
    println!(
        "{name:<28} {:.0} MB, {samples} samples: median {m:.3} s = {:.0} MB/s of file, runs {:?}",
        size as f64 / 1e6,
        size as f64 / 1e6 / m,
        walls.iter().map(|w| format!("{w:.3}")).collect::<Vec<_>>()
    );
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let runs: usize = std::env::var("ROTORDAQ_BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let mb: u64 = std::env::var("ROTORDAQ_TDMS_BENCH_MB")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(512);
    println!("TDMS read to f64, 8 channels, all channels round-robin, one core");
    bench("contiguous f64", Layout::ContiguousF64, mb, runs);
    bench("interleaved i16", Layout::InterleavedI16, mb, runs);
    bench("DAQmx i16 + linear scaling", Layout::DaqmxI16, mb, runs);
}
