//! Structure-aware fuzzing of the read paths (issue 14): MCAP files with
//! valid framing (written with the `mcap` crate) whose waveform blocks and
//! channel records carry extreme field values (dt, scale, offset,
//! first_index, t0, sample counts, string lengths, format codes, sample
//! values), sometimes with a few bytes flipped on top, driven through the
//! library paths of `info`, `analyze`, `export` (CSV and WAV) and `compare`.
//!
//! Each input is deterministic from (seed, input number). A panic on any
//! path, a path slower than [`SLOW`], or an allocation larger than
//! [`ALLOC_CAP`] is a finding; an allocation over [`ALLOC_HARD`] (or an
//! input still running after [`HANG`]) aborts the run after printing the
//! input (no recovering from those in-process).
//!
//! Used by `tests/fuzz_structured.rs` (short run in the suite, long run
//! `#[ignore]`d) and `examples/fuzz_mcap.rs` (`--minutes M --seed N`).

#![allow(dead_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::collections::BTreeMap;
use std::io::Cursor;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use prost::Message;
use rotordaq::record::{WAVEFORM_DESCRIPTOR_SET, WAVEFORM_SCHEMA_NAME, WaveformBlock};
use rotordaq::recording::ExportError;
use rotordaq::recording::Recording;
use rotordaq::recording::csv::write_csv;
use rotordaq::recording::wav::{WavSample, write_wav};

/// One allocation above this is a finding (the inputs are < 1 MB).
pub const ALLOC_CAP: usize = 512 << 20;
/// One allocation above this aborts the run (after a message).
pub const ALLOC_HARD: usize = 4 << 30;
/// A path slower than this on one input is a finding.
pub const SLOW: Duration = Duration::from_secs(10);
/// An input still running after this aborts the run.
pub const HANG: Duration = Duration::from_secs(120);

static LARGEST: AtomicU64 = AtomicU64::new(0);
static CURRENT: AtomicU64 = AtomicU64::new(u64::MAX);
static STARTED_MS: AtomicU64 = AtomicU64::new(0);
static WATCHDOG: AtomicBool = AtomicBool::new(false);
/// Where the last panic was.
static WHERE: std::sync::Mutex<String> = std::sync::Mutex::new(String::new());

/// The allocator of the fuzz binaries: the system one, recording the
/// largest request and refusing those over [`ALLOC_HARD`].
pub struct Capped;

unsafe impl GlobalAlloc for Capped {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if !note(l.size()) {
            return std::ptr::null_mut();
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        if !note(l.size()) {
            return std::ptr::null_mut();
        }
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        if !note(new) {
            return std::ptr::null_mut();
        }
        unsafe { System.realloc(p, l, new) }
    }
}

/// Records a request; false (with a message, no allocation) above the
/// hard cap.
fn note(n: usize) -> bool {
    LARGEST.fetch_max(n as u64, Ordering::Relaxed);
    if n > ALLOC_HARD {
        let mut buf = [0u8; 96];
        let msg = fmt_u64(
            &mut buf,
            b"fuzz_mcap: allocation over the hard cap on input ",
            CURRENT.load(Ordering::Relaxed),
        );
        unsafe { libc::write(2, msg.as_ptr().cast(), msg.len()) };
        return false;
    }
    true
}

/// `prefix` + decimal `v` + newline in `buf`, without allocating.
fn fmt_u64<'a>(buf: &'a mut [u8; 96], prefix: &[u8], v: u64) -> &'a [u8] {
    let n = prefix.len().min(70);
    buf[..n].copy_from_slice(&prefix[..n]);
    let mut digits = [0u8; 20];
    let mut k = 0;
    let mut x = v;
    loop {
        digits[k] = b'0' + (x % 10) as u8;
        k += 1;
        x /= 10;
        if x == 0 {
            break;
        }
    }
    for i in 0..k {
        buf[n + i] = digits[k - 1 - i];
    }
    buf[n + k] = b'\n';
    &buf[..n + k + 1]
}

/// Deterministic generator (SplitMix64).
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    pub fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
    pub fn chance(&mut self, p: f64) -> bool {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64 > 1.0 - p
    }
    pub fn pick<T: Copy>(&mut self, v: &[T]) -> T {
        v[self.below(v.len() as u64) as usize]
    }
}

const DTS: &[f64] = &[
    1e-300,
    5e-324,
    0.0,
    -1e-3,
    f64::NAN,
    f64::INFINITY,
    1e-9,
    1e-12,
    1e-8,
    1e3,
    1e9,
    10.0,
    2.5,
    999.0,
    1.0 / 25600.0,
    1e-3 * (1.0 + 1e-5),
];
const SCALES: &[f64] = &[
    5e-324,
    0.0,
    -0.0,
    f64::NAN,
    f64::INFINITY,
    -1e308,
    1e308,
    1e-300,
    2.2250738585072014e-308,
    -1e-6,
    1.0,
];
const OFFSETS: &[f64] = &[f64::NAN, f64::NEG_INFINITY, 1e308, -1e300, 5e-324, 0.5];
const FORMATS: &[&str] = &["s16le", "s32le", "f32le", "f64le", "", "s24le", "S16LE"];
const RATES: &[&str] = &[
    "1000", "0", "-5", "NaN", "inf", "1e-300", "1e300", "0.1", "abc",
];

/// One input: a finished (or cut) MCAP log of 1-3 waveform channels,
/// every field of one or more blocks possibly extreme.
pub fn make_input(seed: u64, index: u64) -> Vec<u8> {
    let mut r = Rng::new(seed ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03));
    let chunk = r.pick(&[2_000u64, 8_000, 64_000, 1 << 20]);
    let opts = mcap::WriteOptions::new()
        .chunk_size(Some(chunk))
        .compression(if r.chance(0.2) {
            None
        } else {
            Some(mcap::Compression::Zstd)
        });
    let mut w = match opts.create(Cursor::new(Vec::new())) {
        Ok(w) => w,
        Err(_) => return Vec::new(),
    };
    let schema = w
        .add_schema(WAVEFORM_SCHEMA_NAME, "protobuf", WAVEFORM_DESCRIPTOR_SET)
        .unwrap_or(1);
    if r.chance(0.3) {
        let m: BTreeMap<String, String> = [(
            "completed".to_string(),
            r.pick(&["true", "false"]).to_string(),
        )]
        .into();
        let _ = w.write_metadata(&mcap::records::Metadata {
            name: "acquisition".into(),
            metadata: m,
        });
    }
    let nch = 1 + r.below(3);
    let mut chans = Vec::new();
    for c in 0..nch {
        let name = if r.chance(0.05) {
            "n".repeat(1 + r.below(20_000) as usize)
        } else {
            format!("ch{c}")
        };
        let unit = r.pick(&["m", "um", "m/s", "g", "V", ""]).to_string();
        let fs = if r.chance(0.8) {
            r.pick(&[1000.0, 25600.0, 0.1, 0.4, 2.0, 1e6])
        } else {
            1.0 / r.pick(DTS)
        };
        let mut meta: BTreeMap<String, String> = BTreeMap::new();
        meta.insert("channel".into(), name.clone());
        meta.insert(
            "sample_rate".into(),
            if r.chance(0.85) {
                fs.to_string()
            } else {
                r.pick(RATES).to_string()
            },
        );
        let topic = format!("/daq/dev1/{}", if name.len() < 50 { &name } else { "long" });
        let id = match w.add_channel(schema, &topic, "protobuf", &meta) {
            Ok(id) => id,
            Err(_) => continue,
        };
        let format = if r.chance(0.9) {
            r.pick(&FORMATS[..4])
        } else {
            r.pick(FORMATS)
        };
        chans.push((id, name, unit, fs, format.to_string()));
    }
    let blocks = 1 + r.below(40);
    let len = r.pick(&[16u64, 100, 500, 1024, 4096]);
    let shared_scale = r.pick(&[1e-6, 1e-3, 1.0]);
    let mut seq = 0u32;
    for b in 0..blocks {
        for (id, name, unit, fs, format) in &chans {
            let mut dt = 1.0 / fs;
            let mut scale = shared_scale;
            let mut offset = 0.0;
            let mut first = b * len;
            let mut n = len;
            let mut format = format.clone();
            let mut unit = unit.clone();
            let mut channel = name.clone();
            let mut t0 = (first as f64 * dt).clamp(0.0, 1e9);
            // one block in eight (and sometimes the first) gets an extreme field
            if r.chance(0.12) || (b == 0 && r.chance(0.3)) {
                match r.below(10) {
                    0 => dt = r.pick(DTS),
                    1 => scale = r.pick(SCALES),
                    2 => offset = r.pick(OFFSETS),
                    3 => {
                        let any = r.next();
                        first = r.pick(&[u64::MAX, u64::MAX - 3, 1 << 63, any])
                    }
                    4 => n = r.pick(&[0, 1, 3, 65_537]),
                    5 => format = r.pick(FORMATS).to_string(),
                    6 => unit = "u".repeat(r.below(100_000) as usize),
                    7 => channel = String::new(),
                    8 => t0 = r.pick(&[1e300, -1.0, f64::NAN, 9.2e18]),
                    _ => {
                        dt = r.pick(DTS);
                        scale = r.pick(SCALES);
                    }
                }
            }
            let width = match format.as_str() {
                "s16le" => 2,
                "s32le" | "f32le" => 4,
                "f64le" => 8,
                _ => 1 + r.below(8) as usize,
            };
            let mut codes = Vec::with_capacity(n as usize * width);
            for i in 0..n {
                let x = ((first.wrapping_add(i)) as f64 * 0.37).sin();
                match format.as_str() {
                    "s16le" => codes.extend(((x * 12000.0) as i16).to_le_bytes()),
                    "s32le" => {
                        let v = if r.chance(0.01) {
                            r.pick(&[i32::MAX, i32::MIN])
                        } else {
                            (x * 1e6) as i32
                        };
                        codes.extend(v.to_le_bytes())
                    }
                    "f32le" => {
                        let v = if r.chance(0.01) {
                            r.pick(&[f32::NAN, f32::INFINITY, f32::MAX, 1e-45])
                        } else {
                            x as f32
                        };
                        codes.extend(v.to_le_bytes())
                    }
                    "f64le" => {
                        let v = if r.chance(0.01) {
                            r.pick(&[f64::NAN, f64::NEG_INFINITY, f64::MAX, 5e-324])
                        } else {
                            x
                        };
                        codes.extend(v.to_le_bytes())
                    }
                    _ => codes.extend((0..width).map(|_| r.next() as u8)),
                }
            }
            if r.chance(0.03) {
                codes.push(0); // not a whole number of samples
            }
            let secs = if t0.is_finite() { t0.max(0.0) } else { 0.0 };
            let block = WaveformBlock {
                t0: Some(prost_types::Timestamp {
                    seconds: if r.chance(0.02) {
                        i64::MAX
                    } else {
                        secs as i64
                    },
                    nanos: if r.chance(0.02) {
                        -5
                    } else {
                        (secs.fract() * 1e9) as i32
                    },
                }),
                dt,
                first_index: first,
                format,
                codes,
                scale,
                offset,
                unit,
                channel,
            };
            let log_time = if r.chance(0.02) {
                u64::MAX
            } else {
                (secs * 1e9) as u64
            };
            let header = mcap::records::MessageHeader {
                channel_id: *id,
                sequence: seq,
                log_time,
                publish_time: log_time,
            };
            seq = seq.wrapping_add(1);
            let _ = w.write_to_known_channel(&header, &block.encode_to_vec());
        }
    }
    let _ = w.finish();
    let mut bytes = w.into_inner().into_inner();
    // Sometimes a few flipped bytes or a cut on top of the structure.
    if r.chance(0.15) && bytes.len() > 16 {
        for _ in 0..1 + r.below(4) {
            let k = 8 + r.below(bytes.len() as u64 - 8) as usize;
            bytes[k] ^= 1 << r.below(8);
        }
    }
    if r.chance(0.05) && bytes.len() > 16 {
        let k = 8 + r.below(bytes.len() as u64 - 8) as usize;
        bytes.truncate(k);
    }
    bytes
}

/// A finding: input number, path, what happened.
#[derive(Debug, Clone)]
pub struct Finding {
    pub index: u64,
    pub path: &'static str,
    pub what: String,
}

/// What a run did.
#[derive(Debug, Default)]
pub struct Stats {
    pub inputs: u64,
    pub findings: Vec<Finding>,
    /// Paths run per path name.
    pub runs: BTreeMap<&'static str, u64>,
    pub largest_alloc: u64,
    pub slowest: f64,
}

/// A healthy reference log for `compare`.
fn reference() -> Vec<u8> {
    let mut r = Rng::new(1);
    let _ = &mut r;
    let mut w = mcap::WriteOptions::new()
        .create(Cursor::new(Vec::new()))
        .expect("writer");
    let schema = w
        .add_schema(WAVEFORM_SCHEMA_NAME, "protobuf", WAVEFORM_DESCRIPTOR_SET)
        .expect("schema");
    let meta: BTreeMap<String, String> = [("sample_rate".to_string(), "1000".to_string())].into();
    let id = w
        .add_channel(schema, "/daq/dev1/ch0", "protobuf", &meta)
        .expect("channel");
    for b in 0..8u64 {
        let codes: Vec<u8> = (0..1000u64)
            .flat_map(|i| {
                let t = (b * 1000 + i) as f64 * 1e-3;
                ((9000.0 * (2.0 * std::f64::consts::PI * 30.0 * t).sin()) as i16).to_le_bytes()
            })
            .collect();
        let block = WaveformBlock {
            t0: Some(prost_types::Timestamp {
                seconds: b as i64,
                nanos: 0,
            }),
            dt: 1e-3,
            first_index: b * 1000,
            format: "s16le".into(),
            codes,
            scale: 1e-6,
            offset: 0.0,
            unit: "m".into(),
            channel: "ch0".into(),
        };
        let h = mcap::records::MessageHeader {
            channel_id: id,
            sequence: b as u32,
            log_time: b * 1_000_000_000,
            publish_time: b * 1_000_000_000,
        };
        w.write_to_known_channel(&h, &block.encode_to_vec())
            .expect("message");
    }
    w.finish().expect("finish");
    w.into_inner().into_inner()
}

fn now_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

/// Aborts the process when one input runs longer than [`HANG`].
fn start_watchdog() {
    if WATCHDOG.swap(true, Ordering::SeqCst) {
        return;
    }
    std::thread::spawn(|| {
        loop {
            std::thread::sleep(Duration::from_secs(1));
            let s = STARTED_MS.load(Ordering::Relaxed);
            if s != 0 && now_ms().saturating_sub(s) > HANG.as_millis() as u64 {
                eprintln!(
                    "fuzz_mcap: input {} still running after {} s: hang",
                    CURRENT.load(Ordering::Relaxed),
                    HANG.as_secs()
                );
                std::process::abort();
            }
        }
    });
}

/// Runs one path on one input, catching panics and timing it.
fn drive(stats: &mut Stats, index: u64, path: &'static str, f: impl FnOnce()) {
    LARGEST.store(0, Ordering::Relaxed);
    let t = Instant::now();
    let r = catch_unwind(AssertUnwindSafe(f));
    let secs = t.elapsed().as_secs_f64();
    let largest = LARGEST.load(Ordering::Relaxed);
    *stats.runs.entry(path).or_default() += 1;
    stats.largest_alloc = stats.largest_alloc.max(largest);
    stats.slowest = stats.slowest.max(secs);
    let mut what = Vec::new();
    if let Err(p) = r {
        let at = WHERE.lock().map(|w| w.clone()).unwrap_or_default();
        what.push(format!(
            "panic at {at}: {}",
            rotordaq::panic_text(p.as_ref())
        ));
    }
    if secs > SLOW.as_secs_f64() {
        what.push(format!("took {secs:.1} s"));
    }
    if largest > ALLOC_CAP as u64 {
        what.push(format!("allocated {largest} bytes at once"));
    }
    if !what.is_empty() {
        stats.findings.push(Finding {
            index,
            path,
            what: what.join("; "),
        });
    }
}

/// Which paths to drive.
#[derive(Clone, Copy, Debug)]
pub struct Paths {
    pub info: bool,
    pub analyze: bool,
    pub export_csv: bool,
    pub export_wav: bool,
    pub compare: bool,
}

impl Paths {
    pub const ALL: Paths = Paths {
        info: true,
        analyze: true,
        export_csv: true,
        export_wav: true,
        compare: true,
    };
}

/// Runs inputs `first..` of `seed` until `count` inputs or `budget` time,
/// whichever comes first. WAV files go to `dir`.
pub fn run(seed: u64, first: u64, count: u64, budget: Duration, paths: Paths, dir: &Path) -> Stats {
    // (one run at a time: the allocation and time records are global)
    static RUN: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _one = RUN.lock().unwrap_or_else(|e| e.into_inner());
    // Panics are findings, reported at the end: keep the default hook quiet.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|info| {
        if let Some(l) = info.location()
            && let Ok(mut w) = WHERE.lock()
        {
            *w = format!("{}:{}", l.file(), l.line());
        }
    }));
    start_watchdog();
    let reference = Recording::from_bytes(&reference(), "reference.mcap").expect("reference log");
    let mut stats = Stats::default();
    let t = Instant::now();
    let mut i = first;
    while i - first < count && t.elapsed() < budget {
        CURRENT.store(i, Ordering::Relaxed);
        STARTED_MS.store(now_ms(), Ordering::Relaxed);
        let bytes = make_input(seed, i);
        let name = format!("fuzz_{seed}_{i}.mcap");
        let mut rec = None;
        drive(&mut stats, i, "info", || {
            if let Ok(r) = Recording::from_bytes(&bytes, &name) {
                let _ = serde_json::to_string(&r.waveforms);
                for w in &r.waveforms {
                    let _ = (w.sample_rate(), w.duration());
                }
                rec = Some(r);
            }
        });
        let Some(rec) = rec else {
            i += 1;
            stats.inputs += 1;
            continue;
        };
        if paths.analyze {
            let speeds = rotordaq::report::parse_speeds("shaft=1800rpm").unwrap_or_default();
            let with_speed = i.is_multiple_of(2);
            drive(&mut stats, i, "analyze", || {
                let opts = rotordaq::report::AnalyzeOptions {
                    speeds: if with_speed { speeds } else { Vec::new() },
                    ..Default::default()
                };
                let r = match rotordaq::report::analyze(&rec, &opts) {
                    Err(_) => rec
                        .rescan_after_failure()
                        .and_then(Result::ok)
                        .map(|again| rotordaq::report::analyze(&again, &opts)),
                    ok => Some(ok),
                };
                if let Some(Ok(report)) = r {
                    let _ = report.render_text();
                }
            });
        }
        if paths.export_csv || paths.export_wav {
            // The writers of `rotordaq export`, with its retry after a
            // read failure (at most 20000 rows: the writers are linear, the
            // checks are what is fuzzed).
            let names: Vec<&str> = rec.waveforms.iter().map(|w| w.name.as_str()).collect();
            let dt = rec.waveforms.first().map_or(1.0, |w| w.dt);
            let same = rec
                .waveforms
                .iter()
                .all(|w| (w.dt - dt).abs() <= 1e-12 * dt);
            let out: PathBuf = dir.join(format!("fuzz_{seed}_{i}.out"));
            let retry = |write: &dyn Fn(&Recording) -> Result<usize, ExportError>| {
                if let Err(ExportError::Read(_)) = write(&rec)
                    && let Some(Ok(again)) = rec.rescan_after_failure()
                {
                    let _ = write(&again);
                }
            };
            if paths.export_csv && !names.is_empty() {
                drive(&mut stats, i, "export_csv", || {
                    retry(&|r| write_csv(&out, r, &names, 20_000));
                });
            }
            if paths.export_wav && same && !names.is_empty() {
                let sample =
                    [WavSample::Float32, WavSample::Int16, WavSample::Int24][(i % 3) as usize];
                drive(&mut stats, i, "export_wav", || {
                    retry(&|r| write_wav(&out, r, &names, 20_000, sample));
                });
            }
            let _ = std::fs::remove_file(&out);
        }
        // (compare is slow: every 4th input, or every input when it is
        // the only path besides info)
        let only_compare = !(paths.analyze || paths.export_csv || paths.export_wav);
        if paths.compare && (i % 4 == 1 || only_compare) {
            drive(&mut stats, i, "compare", || {
                let opts = rotordaq::compare::CompareOptions::default();
                let _ = rotordaq::compare::compare(&rec, &reference, &opts);
            });
        }
        STARTED_MS.store(0, Ordering::Relaxed);
        stats.inputs += 1;
        i += 1;
    }
    std::panic::set_hook(hook);
    stats
}

/// The figures of a run, one line per finding.
pub fn report(stats: &Stats, seed: u64) -> String {
    let mut s = format!(
        "seed {seed}: {} inputs, runs {:?}, largest allocation {} bytes, slowest path {:.2} s, {} findings\n",
        stats.inputs,
        stats.runs,
        stats.largest_alloc,
        stats.slowest,
        stats.findings.len()
    );
    for f in &stats.findings {
        s.push_str(&format!("  input {} {}: {}\n", f.index, f.path, f.what));
    }
    s
}
