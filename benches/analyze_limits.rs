//! The floors under `rotordaq analyze` on the `analyze_stream` bench log:
//! zstd decompression of every chunk alone (one reused context, one
//! reused buffer, nothing else), the same with the chunks' CRC, and the
//! FFTs alone (one 51 200-point f32 complex FFT, rustfft, timed over many
//! calls, times the number the log needs: two Hann segments of 50 %
//! overlap per FFT; and the speed search's 2^22-point f64 FFTs).
//!
//!     cargo bench --bench analyze_stream   # writes the log once
//!     cargo bench --bench analyze_limits [-- FILE.mcap]
//!
//! Medians of `ROTORDAQ_BENCH_RUNS` (default 5) passes, their range, and
//! the sum of the two floors in seconds and MB/s of samples.

use rustfft::{FftPlanner, num_complex::Complex};
use std::io::Read;
use std::path::PathBuf;
use std::time::Instant;

const OP_CHUNK: u8 = 0x06;
const SEGMENT: usize = 51_200;
const SEARCH_FFT: usize = 1 << 22;

/// The compressed payloads of the file's zstd chunks and their sizes.
fn chunks(bytes: &[u8]) -> Vec<(&[u8], usize, u32)> {
    let u32_at = |p: usize| u32::from_le_bytes(bytes[p..p + 4].try_into().expect("4"));
    let u64_at = |p: usize| u64::from_le_bytes(bytes[p..p + 8].try_into().expect("8")) as usize;
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let op = bytes[at];
        let len = u64_at(at + 1);
        let body = at + 9;
        if op == OP_CHUNK {
            let size = u64_at(body + 16);
            let crc = u32_at(body + 24);
            let clen = u32_at(body + 28) as usize;
            let comp = &bytes[body + 32..body + 32 + clen];
            assert_eq!(comp, b"zstd", "the bench log's chunks are zstd");
            let data_len = u64_at(body + 32 + clen);
            let data = body + 40 + clen;
            out.push((&bytes[data..data + data_len], size, crc));
        }
        if op == 0x02 {
            break; // footer
        }
        at = body + len;
    }
    out
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn range(v: &[f64]) -> String {
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(0.0, f64::max);
    format!("{lo:.3}-{hi:.3}")
}

fn main() {
    let runs: usize = std::env::var("ROTORDAQ_BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let file = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with('-'))
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("analyze_stream.mcap"));
    let mut bytes = Vec::new();
    std::fs::File::open(&file)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .unwrap_or_else(|e| {
            panic!(
                "{}: {e} (run the analyze_stream bench first)",
                file.display()
            )
        });
    let list = chunks(&bytes);
    let out_total: usize = list.iter().map(|c| c.1).sum();
    let in_total: usize = list.iter().map(|c| c.0.len()).sum();
    let biggest = list.iter().map(|c| c.1).max().unwrap_or(0);
    // Samples: the chunks hold the blocks (s16) and little else.
    let samples = (in_total as f64, out_total as f64);
    println!(
        "{}: {} zstd chunks, {:.0} MB compressed, {:.0} MB decompressed",
        file.display(),
        list.len(),
        samples.0 / 1e6,
        samples.1 / 1e6
    );

    // zstd alone, then zstd + CRC (what the reader does per chunk).
    let mut d = zstd::bulk::Decompressor::new().expect("zstd");
    let mut buf = Vec::with_capacity(biggest);
    let (mut z, mut zc) = (Vec::new(), Vec::new());
    for _ in 0..runs {
        for with_crc in [false, true] {
            let t = Instant::now();
            let mut check = 0u32;
            for &(data, size, crc) in &list {
                buf.clear();
                d.decompress_to_buffer(data, &mut buf).expect("decompress");
                assert_eq!(buf.len(), size);
                if with_crc {
                    assert_eq!(crc32fast::hash(&buf), crc);
                }
                check ^= u32::from(buf[buf.len() / 2]);
            }
            std::hint::black_box(check);
            let s = t.elapsed().as_secs_f64();
            if with_crc { &mut zc } else { &mut z }.push(s);
        }
    }
    let zm = median(z.clone());
    println!(
        "zstd decompression alone: median {zm:.3} s (range {}), {:.0} MB/s out, {:.0} MB/s in; with CRC {:.3} s (range {})",
        range(&z),
        samples.1 / zm / 1e6,
        samples.0 / zm / 1e6,
        median(zc.clone()),
        range(&zc)
    );
    drop(bytes);

    // FFTs: the count the log needs, from the bench's layout (8 channels,
    // 25.6 kS/s, 51 200-point segments, step 25 600, two per FFT).
    let seconds: f64 = std::env::var("ROTORDAQ_BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3600.0);
    let per_channel = (seconds * 25_600.0) as usize;
    let segs = (per_channel - SEGMENT) / (SEGMENT / 2) + 1;
    let ffts = 8 * segs.div_ceil(2);
    let mut planner = FftPlanner::<f32>::new();
    let fft = planner.plan_fft_forward(SEGMENT);
    let mut data: Vec<Complex<f32>> = (0..SEGMENT)
        .map(|i| Complex::new((i as f32 * 0.37).sin(), (i as f32 * 0.11).cos()))
        .collect();
    let mut scratch = vec![Complex::new(0.0, 0.0); fft.get_inplace_scratch_len()];
    let reps = 400;
    let mut f = Vec::new();
    for _ in 0..runs {
        let t = Instant::now();
        for _ in 0..reps {
            fft.process_with_scratch(&mut data, &mut scratch);
            // Keep the values bounded (an FFT grows them by sqrt(N)).
            data[0] = Complex::new(1.0, 0.0);
            for z in data.iter_mut().step_by(97) {
                *z *= 1.0 / 256.0;
            }
        }
        f.push(t.elapsed().as_secs_f64() / reps as f64);
    }
    let one = median(f.clone());
    let fft_s = one * ffts as f64;
    let flops = 5.0 * SEGMENT as f64 * (SEGMENT as f64).log2();
    println!(
        "f32 FFT of {SEGMENT}: median {:.1} us (range {:.1}-{:.1}), {:.1} GFlop/s (5 N log2 N); {ffts} FFTs ({} segments) = {fft_s:.3} s",
        one * 1e6,
        f.iter().copied().fold(f64::INFINITY, f64::min) * 1e6,
        f.iter().copied().fold(0.0, f64::max) * 1e6,
        flops / one / 1e9,
        8 * segs
    );
    let mut p64 = FftPlanner::<f64>::new();
    let big = p64.plan_fft_forward(SEARCH_FFT);
    let mut x: Vec<Complex<f64>> = (0..SEARCH_FFT)
        .map(|i| Complex::new((i as f64 * 0.37).sin(), 0.0))
        .collect();
    let mut s64 = vec![Complex::new(0.0, 0.0); big.get_inplace_scratch_len()];
    let t = Instant::now();
    big.process_with_scratch(&mut x, &mut s64);
    let b = t.elapsed().as_secs_f64();
    std::hint::black_box(&x);
    println!("f64 FFT of 2^22 (the speed search, one per channel): {b:.3} s");
    let sample_mb = per_channel as f64 * 8.0 * 2.0 / 1e6;
    let floor = zm + fft_s;
    println!(
        "floor zstd + FFT: {floor:.3} s ({:.0} MB/s of samples) on one core",
        sample_mb / floor
    );
}
