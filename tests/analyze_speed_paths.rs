//! The fast paths of `rotordaq analyze` against the general ones they
//! replace: waveform features from exact 16-bit code counts against the
//! batch features of the values, the f32 Welch FFT against f64, and the
//! scan that indexes chunks from the MCAP summary against the linear scan
//! that decompresses every chunk (plus its fallbacks: uneven blocks, a cut
//! file, a damaged chunk).

mod common;

use rotordaq::analysis::{
    Average, Detrend, FftPrecision, Scaling, WaveformStream, WelchOptions, WelchOutput,
    WelchStream, Window, waveform_features,
};
use rotordaq::record::{Recorder, RecorderOptions, SampleFormat, WaveformChannel, waveform_topic};
use rotordaq::recording::Recording;
use rotordaq::report::{AnalyzeOptions, analyze};
use std::path::{Path, PathBuf};

fn out(name: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("speed_paths_{name}"))
}

/// xorshift64: deterministic noise without a dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    /// Triangular noise in about (-1, 1).
    fn tri(&mut self) -> f64 {
        let s = self.next();
        ((s >> 56) as f64 + ((s >> 48) & 0xff) as f64 - 255.0) / 255.0
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// Codes fed through `push_codes` give the batch features of the values
/// `offset + scale * code`: moments to 1e-12, extremes and the plateau and
/// clipped shares exactly (the value histogram gives the shares only to
/// one of its bins).
#[test]
fn code_counts_equal_batch_features() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let (scale, offset) = (3.05e-7, 2.5e-3);
    let codes: Vec<i16> = (0..300_000)
        .map(|i| {
            let t = i as f64 / 25_600.0;
            let x = 9000.0 * (2.0 * std::f64::consts::PI * 66.7 * t).sin().max(-0.7)
                + 4000.0
                + 300.0 * rng.tri();
            x.round().clamp(-32768.0, 32767.0) as i16
        })
        .collect();
    let values: Vec<f64> = codes
        .iter()
        .map(|&c| offset + scale * f64::from(c))
        .collect();
    let adc = Some((offset + scale * -32768.0, offset + scale * 6300.0));
    let exact = waveform_features(&values, adc).unwrap();
    let mut s = WaveformStream::new(adc);
    for c in codes.chunks(2560) {
        s.push_codes(c, scale, offset);
    }
    assert_eq!(s.samples(), codes.len() as u64);
    let got = s.finish().unwrap();
    // The skewness is a small difference of large cubes: the batch sum of
    // 3e5 of them carries about 1e-12 of it, hence 1e-11 there.
    for (name, a, b, tol) in [
        ("mean", got.mean, exact.mean, 1e-12),
        ("rms", got.rms, exact.rms, 1e-12),
        ("skewness", got.skewness, exact.skewness, 1e-11),
        ("kurtosis", got.kurtosis, exact.kurtosis, 1e-12),
        ("crest", got.crest_factor, exact.crest_factor, 1e-12),
        ("asymmetry", got.peak_asymmetry, exact.peak_asymmetry, 1e-12),
    ] {
        assert!(rel(a, b) < tol, "{name}: {a} vs {b}");
    }
    assert_eq!(got.positive_peak, exact.positive_peak);
    assert_eq!(got.negative_peak, exact.negative_peak);
    assert_eq!(got.plateau_share_low, exact.plateau_share_low);
    assert_eq!(got.plateau_share_high, exact.plateau_share_high);
    assert_eq!(got.clipped_share, exact.clipped_share);
    assert!(exact.plateau_share_low > 0.05 && exact.clipped_share > 0.01);

    // A block with another scale (or values) moves the counts into the
    // value path: still the features of all samples, to its accuracy.
    let mut m = WaveformStream::new(None);
    m.push_codes(&codes[..100_000], scale, offset);
    m.push_codes(&codes[100_000..200_000], scale, offset + 0.0);
    let other: Vec<i16> = codes[200_000..].iter().map(|&c| c / 2).collect();
    m.push_codes(&other, 2.0 * scale, offset);
    assert_eq!(m.samples(), codes.len() as u64);
    let mixed = m.finish().unwrap();
    let mut vals = values[..200_000].to_vec();
    vals.extend(other.iter().map(|&c| offset + 2.0 * scale * f64::from(c)));
    let want = waveform_features(&vals, None).unwrap();
    assert!(rel(mixed.mean, want.mean) < 1e-9);
    assert!(rel(mixed.rms, want.rms) < 1e-9);
    assert!(rel(mixed.kurtosis, want.kurtosis) < 1e-7);
    assert_eq!(mixed.positive_peak, want.positive_peak);
    assert!((mixed.plateau_share_low - want.plateau_share_low).abs() < 2e-3);
}

/// The analyzer's Welch setup (Hann, 51200-sample segments, 50 % overlap,
/// mean removed, linear mean of amplitudes) on a bench-like 16-bit probe
/// signal: the f32 FFT gives every bin, the tone peaks and the noise floor
/// (median bin) within 1e-4 relative of the f64 FFT.
#[test]
fn f32_welch_matches_f64() {
    let fs = 25_600.0;
    let n = 51_200;
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    let w = 2.0 * std::f64::consts::PI / 384.0;
    let x: Vec<f64> = (0..30 * n / 2 + n / 2)
        .map(|k| {
            let k = k as f64;
            let code = (500.0 * (w * k + 0.3).sin()
                + 120.0 * (2.0 * w * k).sin()
                + 40.0 * (3.0 * w * k).sin()
                + 30.0 * (w / 3.0 * k).sin()
                + 20.0 * rng.tri())
            .round();
            1e-7 * code
        })
        .collect();
    let o = WelchOptions {
        window: Window::Hann,
        segment_len: n,
        overlap: n / 2,
        detrend: Detrend::Constant,
        average: Average::Linear,
    };
    let spec = |p: FftPrecision| {
        let mut s =
            WelchStream::with_precision(fs, &o, WelchOutput::Amplitude(Scaling::Peak), p).unwrap();
        for c in x.chunks(2560) {
            s.push(c);
        }
        assert_eq!(s.segments(), 30);
        s.finish().unwrap().values
    };
    // What `analyze` runs on 16-bit logs: the f32 FFT fed codes.
    let codes: Vec<i16> = x.iter().map(|v| (v / 1e-7).round() as i16).collect();
    let of_codes = |codes: &[i16], offset: f64| {
        let mut s = WelchStream::with_precision(
            fs,
            &o,
            WelchOutput::Amplitude(Scaling::Peak),
            FftPrecision::F32,
        )
        .unwrap();
        for c in codes.chunks(2560) {
            s.push_codes(c, 1e-7, offset);
        }
        s.finish().unwrap().values
    };
    let from_codes = of_codes(&codes, 0.0);
    // The same signal on a DC level of 20000 codes (a probe's gap
    // voltage), offset back out: detrending in f32 must not cost the AC
    // part its precision.
    let dc: Vec<i16> = codes.iter().map(|&c| c + 20_000).collect();
    let from_dc = of_codes(&dc, -2e-3);
    let (a, b) = (spec(FftPrecision::F32), spec(FftPrecision::F64));
    let worst_of = |v: &[f64], from: usize| {
        v.iter()
            .zip(&b)
            .skip(from)
            .map(|(a, b)| rel(*a, *b))
            .fold(0.0, f64::max)
    };
    let worst_codes = worst_of(&from_codes, 1);
    // Bins 0 and 1 carry the f32 rounding of the 20000-code mean (a
    // constant times the Hann window).
    let worst_dc = worst_of(&from_dc, 2);
    println!("f32 codes vs f64 values: worst bin {worst_codes:.2e}; on a DC level {worst_dc:.2e}");
    assert!(worst_codes < 1e-4, "{worst_codes}");
    assert!(worst_dc < 1e-4, "{worst_dc}");
    let worst = a
        .iter()
        .zip(&b)
        .skip(1)
        .map(|(a, b)| rel(*a, *b))
        .fold(0.0, f64::max);
    let median = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let floor = rel(median(&a), median(&b));
    // 1X = fs/384 = 66.67 Hz: bin 133.3; 3X lies on bin 400.
    let peaks: Vec<f64> = [400, 800, 133, 44]
        .iter()
        .map(|&k| rel(a[k], b[k]))
        .collect();
    println!("f32 vs f64: worst bin {worst:.2e}, floor {floor:.2e}, peaks {peaks:?}");
    assert!(worst < 1e-4, "{worst}");
    assert!(floor < 1e-5, "{floor}");
    assert!(peaks.iter().all(|&e| e < 1e-6), "{peaks:?}");
    assert!(
        (b[400] - 4e-6).abs() < 1e-8,
        "3X reads its 40 codes: {}",
        b[400]
    );
}

/// A log with waveform blocks of `len(block)` samples in many chunks and
/// one JSON message only at the start, so that the middle chunks hold
/// waveform blocks only.
fn write_log(path: &Path, blocks: usize, len: impl Fn(usize) -> usize) {
    let mut rec = Recorder::create(
        path,
        RecorderOptions::new().overall(false).chunk_size(20_000),
    )
    .unwrap();
    rec.add_metadata(
        "run",
        [
            ("simulated".to_string(), "false".to_string()),
            ("speeds_rpm".to_string(), r#"{"inner": 4000.0}"#.to_string()),
        ]
        .into(),
    )
    .unwrap();
    let chs: Vec<_> = [("px", SampleFormat::S16Le), ("py", SampleFormat::S32Le)]
        .iter()
        .map(|(name, format)| {
            rec.add_waveform_channel(&WaveformChannel {
                topic: waveform_topic("dev1", name),
                name: (*name).into(),
                unit: "m".into(),
                scale: 1e-7,
                offset: 1e-5,
                format: *format,
                sample_rate: 25_600.0,
            })
            .unwrap()
        })
        .collect();
    rec.write_json(
        "/note",
        "t.Note",
        r#"{"type":"object"}"#,
        0.0,
        &serde_json::json!({"start": true}),
    )
    .unwrap();
    let mut rng = Rng(77);
    let mut first = 0u64;
    for b in 0..blocks {
        let n = len(b);
        for (c, &ch) in chs.iter().enumerate() {
            let codes: Vec<i32> = (0..n)
                .map(|k| {
                    let t = (first + k as u64) as f64 / 25_600.0;
                    let x = 800.0 * (2.0 * std::f64::consts::PI * 66.7 * t + c as f64).sin();
                    (x + 30.0 * rng.tri()).round() as i32
                })
                .collect();
            rec.write_block(ch, first as f64 / 25_600.0, 1.0 / 25_600.0, first, &codes)
                .unwrap();
        }
        first += n as u64;
    }
    rec.finish().unwrap();
}

/// Everything a scan reports, as text, for comparing two scans.
fn table(r: &Recording) -> String {
    format!(
        "{:?}\n{:?}\n{:?}\n{:?}\n{:?}\n{:?}\n{} {} {}\n{:?} {:?}",
        r.topics,
        r.waveforms,
        r.metadata,
        r.attachments,
        r.json_topics()
            .map(|t| (t, r.json_messages(t).unwrap()))
            .collect::<Vec<_>>(),
        r.warnings,
        r.bytes,
        r.recovered_bytes,
        r.truncated,
        r.block_scale("px"),
        r.block_scale("py"),
    )
}

#[test]
fn summary_scan_matches_linear_scan() {
    let path = out("even.mcap");
    write_log(&path, 120, |b| if b == 119 { 700 } else { 2560 });
    let fast = Recording::open(&path).unwrap();
    let slow = Recording::open_linear(&path).unwrap();
    assert!(
        fast.summary_indexed_chunks >= 10,
        "{}",
        fast.summary_indexed_chunks
    );
    assert_eq!(slow.summary_indexed_chunks, 0);
    assert_eq!(table(&fast), table(&slow));
    assert_eq!(fast.waveforms[0].samples, 119 * 2560 + 700);
    for ch in ["px", "py"] {
        let a = fast.waveform(ch).unwrap().values;
        assert_eq!(a.len(), 119 * 2560 + 700);
        assert_eq!(a, slow.waveform(ch).unwrap().values);
    }
    let opts = AnalyzeOptions::default();
    let ra = serde_json::to_string(&analyze(&fast, &opts).unwrap()).unwrap();
    let rb = serde_json::to_string(&analyze(&slow, &opts).unwrap()).unwrap();
    assert_eq!(ra, rb);
}

/// Blocks of uneven length: the count cannot be inferred from the first
/// and last blocks, so the scan reads every chunk and agrees exactly.
#[test]
fn uneven_blocks_fall_back_to_the_linear_scan() {
    let path = out("uneven.mcap");
    write_log(&path, 150, |b| 1000 + (b * 7919) % 1500);
    let fast = Recording::open(&path).unwrap();
    let slow = Recording::open_linear(&path).unwrap();
    assert_eq!(fast.summary_indexed_chunks, 0);
    assert_eq!(table(&fast), table(&slow));
    let total: u64 = (0..150).map(|b| 1000 + (b * 7919) % 1500).sum();
    assert_eq!(fast.waveforms[1].samples, total);
}

/// A file cut before its summary reads through the linear scan, and what
/// it recovers matches the whole file's samples.
#[test]
fn cut_file_reads_without_summary() {
    let path = out("whole.mcap");
    write_log(&path, 120, |_| 2560);
    let whole = Recording::open(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let cut = out("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 4]).unwrap();
    let r = Recording::open(&cut).unwrap();
    assert!(r.truncated);
    assert_eq!(r.summary_indexed_chunks, 0);
    assert!(r.warnings.iter().any(|w| w.contains("recovered")));
    let a = r.waveform("px").unwrap().values;
    let all = whole.waveform("px").unwrap().values;
    assert!(a.len() > all.len() / 2 && a.len() < all.len());
    assert_eq!(a[..], all[..a.len()]);
}

/// A damaged chunk that the summary scan did not decompress: reading its
/// blocks fails with the chunk's offset, and `analyze` then reads the log
/// chunk by chunk, skips it with a warning and analyses the rest.
#[test]
fn damaged_indexed_chunk_is_found_when_read() {
    let path = out("damaged_src.mcap");
    write_log(&path, 120, |_| 2560);
    let good = Recording::open_linear(&path).unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    let off = common::damage_middle_chunk(&mut bytes);
    let bad = out("damaged.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let r = Recording::open(&bad).unwrap();
    assert!(r.summary_indexed_chunks > 0);
    let e = r.waveform("px").unwrap_err().to_string();
    assert!(
        e.contains("damaged.mcap") && e.contains(&format!("chunk at {off}")),
        "{e}"
    );
    let report = analyze(&r, &AnalyzeOptions::default()).unwrap();
    assert!(
        report
            .warnings
            .iter()
            .any(|w| w.contains(&format!("offset {off}")) && w.contains("chunk")),
        "{:?}",
        report.warnings
    );
    let lost = good.waveforms[0].samples - report.channels[0].samples as u64;
    assert!(lost > 0 && lost < good.waveforms[0].samples / 10, "{lost}");
    // `export` and `compare` do the same: a warning naming the chunk, and
    // the rest of the log.
    let bin = || std::process::Command::new(env!("CARGO_BIN_EXE_rotordaq"));
    let csv = out("damaged.csv");
    let o = bin()
        .arg("export")
        .arg(&bad)
        .args(["--format", "csv", "--channels", "px", "-o"])
        .arg(&csv)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains(&format!("offset {off}")), "{err}");
    // a header line, then the samples analyze kept
    let rows = std::fs::read_to_string(&csv).unwrap().lines().count() as u64;
    assert_eq!(rows - 1, good.waveforms[0].samples - lost);
    let o = bin()
        .arg("compare")
        .arg(&bad)
        .arg(&path)
        .args(["--json", "-"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains(&format!("offset {off}")), "{err}");
    let cmp: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(cmp.is_object(), "{cmp}");
    // the HTML report's plots read the head of the log, damaged chunk
    // included
    let page = out("damaged.html");
    let o = bin()
        .arg("analyze")
        .arg(&bad)
        .arg("--html")
        .arg(&page)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(
        html.contains(&format!("offset {off}")),
        "no warning on the page"
    );
}

/// Welch segments held as 16-bit codes (`push_codes`) against the values
/// pushed as f64, with and without detrending, and a stream that switches
/// from codes to values midway (a block of another scale).
#[test]
fn welch_on_codes_equals_welch_on_values() {
    let mut rng = Rng(5);
    let (scale, offset) = (2.5e-7, 1.5e-3);
    let codes: Vec<i16> = (0..40_000)
        .map(|k| (9000.0 * (k as f64 * 0.0123).sin() + 2000.0 + 50.0 * rng.tri()).round() as i16)
        .collect();
    let values: Vec<f64> = codes
        .iter()
        .map(|&c| offset + scale * f64::from(c))
        .collect();
    for detrend in [Detrend::Constant, Detrend::None] {
        let o = WelchOptions {
            segment_len: 4096,
            overlap: 2048,
            detrend,
            ..WelchOptions::default()
        };
        let out = WelchOutput::Amplitude(Scaling::Peak);
        let mut a = WelchStream::new(1000.0, &o, out).unwrap();
        let mut b = WelchStream::new(1000.0, &o, out).unwrap();
        let mut m = WelchStream::new(1000.0, &o, out).unwrap();
        for (k, (c, v)) in codes.chunks(777).zip(values.chunks(777)).enumerate() {
            a.push_codes(c, scale, offset);
            b.push(v);
            if k == 30 {
                // the same values through another scale: the switch path
                let half: Vec<i16> = c.iter().map(|&x| x / 2).collect();
                if c.iter().all(|x| x % 2 == 0) {
                    m.push_codes(&half, 2.0 * scale, offset);
                } else {
                    m.push(v);
                }
            } else {
                m.push_codes(c, scale, offset);
            }
        }
        let (a, b, m) = (
            a.finish().unwrap().values,
            b.finish().unwrap().values,
            m.finish().unwrap().values,
        );
        let top = b.iter().cloned().fold(0.0, f64::max);
        for k in 0..b.len() {
            assert!((a[k] - b[k]).abs() <= 1e-12 * top, "{detrend:?} bin {k}");
            assert!((m[k] - b[k]).abs() <= 1e-12 * top, "{detrend:?} bin {k}");
        }
    }
}

/// The analyzer's AVX2 loops and the baseline give the same report.
#[test]
fn simd_and_baseline_analysis_give_identical_reports() {
    let log = Path::new("sample_logs/paper_case1_loose.mcap");
    let run = |no_simd: bool| {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_rotordaq"));
        if no_simd {
            c.env("ROTORDAQ_NO_SIMD", "1");
        }
        let o = c
            .args(["analyze", "--json", "-"])
            .arg(log)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        o.stdout
    };
    let (a, b) = (run(false), run(true));
    assert!(a.len() > 1000);
    assert_eq!(a, b);
}
