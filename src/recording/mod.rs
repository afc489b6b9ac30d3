//! One view of any rotordaq MCAP log, simulated or imported: its topics,
//! waveform channels, metadata and attachments, and the waveforms decoded to
//! engineering units.
//!
//! The file is scanned linearly record by record with its own framing
//! parser (`framing.rs`; opcode u8 + length u64 LE + body), one record or
//! one chunk in memory at a time, so that:
//! - a file cut short by a crash, without footer or summary, is read as far
//!   as it is whole and the rest is reported as a warning saying how much
//!   was recovered;
//! - a damaged chunk (bad zstd data, bad CRC, bad records inside) is
//!   reported with its byte offset and skipped: its length field says where
//!   the next record starts;
//! - a length field that cannot be right (beyond the end of the file, or
//!   landing on something that is not a record) stops the scan with a
//!   warning naming the offset;
//! - no length is trusted before it is checked against the bytes present
//!   (allocation is bounded by the file size, a chunk's by
//!   [`framing::CHUNK_LIMIT`]), and any panic while decoding one record or
//!   chunk is caught and reported as a warning with its offset.
//!
//! Waveform blocks are not kept: the scan records where each block is
//! (chunk offset, record offset inside it) and [`Recording::waveform`]
//! decodes the blocks of one channel on demand, chunk by chunk. JSON
//! messages are kept as raw text while their topic is small and otherwise
//! read back on demand ([`Recording::for_each_json`]), so that the memory
//! taken does not grow with the log (`docs/recording.md`, "Memory").
//!
//! In a finished file, chunks that hold only waveform blocks (per the
//! summary's chunk indexes) are not decompressed by the scan: their blocks
//! are located from the Message Index records, so that a long log is
//! decompressed once, by the pass that reads the samples (see
//! `Recording::lazy_chunk` and `docs/recording.md`).

pub mod csv;
mod framing;
mod rows;
mod split;
mod truth;
pub use rows::{ExportError, ROW_QUEUE_SAMPLES};
pub use truth::TruthSeries;
pub mod wav;

use crate::record::WaveformBlock;
use framing::Input;
use prost::Message;
use std::collections::BTreeMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Errors reading a log.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// Not an MCAP file at all.
    #[error("{path}: not an MCAP file (expected the magic bytes 0x89 'MCAP0' at the start)")]
    NotMcap {
        /// File.
        path: PathBuf,
    },
    /// A waveform message did not decode.
    #[error("{path}: topic {topic}: message at log time {log_time} ns: {message}")]
    BadMessage {
        /// File.
        path: PathBuf,
        /// Topic.
        topic: String,
        /// Log time, ns.
        log_time: u64,
        /// What was wrong.
        message: String,
    },
    /// No such channel.
    #[error("{path}: no waveform channel `{name}` (channels: {available})")]
    NoChannel {
        /// File.
        path: PathBuf,
        /// Requested name.
        name: String,
        /// The names present.
        available: String,
    },
}

/// A topic of the log.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Topic {
    /// Topic name.
    pub topic: String,
    /// Schema name ("" when none).
    pub schema: String,
    /// Message encoding ("protobuf", "json").
    pub encoding: String,
    /// Messages read.
    pub messages: u64,
    /// First and last log time, s.
    pub first_time: f64,
    /// Last log time, s.
    pub last_time: f64,
}

/// A waveform channel (protobuf `rotordaq.WaveformBlock` messages).
#[derive(Clone, Debug, serde::Serialize)]
pub struct WaveformInfo {
    /// Topic, e.g. `/daq/dev1/inner_x`.
    pub topic: String,
    /// Channel name from the blocks.
    pub name: String,
    /// Engineering unit.
    pub unit: String,
    /// Sample interval, s.
    pub dt: f64,
    /// Sample format ("s16le", "s32le", "f32le", "f64le").
    pub format: String,
    /// Blocks.
    pub blocks: u64,
    /// Samples.
    pub samples: u64,
    /// Time of the first sample, s.
    pub t_start: f64,
}

impl WaveformInfo {
    /// Sample rate, Hz.
    pub fn sample_rate(&self) -> f64 {
        1.0 / self.dt
    }
    /// Duration covered by the samples, s.
    pub fn duration(&self) -> f64 {
        self.samples as f64 * self.dt
    }
}

/// A decoded waveform in engineering units.
#[derive(Clone, Debug)]
pub struct Waveform {
    /// Channel name.
    pub name: String,
    /// Unit.
    pub unit: String,
    /// Time of the first sample, s.
    pub t0: f64,
    /// Sample interval, s.
    pub dt: f64,
    /// Values.
    pub values: Vec<f64>,
}

/// One waveform block handed over by [`Recording::stream_blocks`].
///
/// An `s16le` block comes as its codes only: the engineering values are
/// made on demand ([`Block::values_into`]), so that a
/// consumer working on codes does not pay for 8 bytes per sample.
#[derive(Clone, Copy, Debug)]
pub struct Block<'a> {
    /// Engineering values of a block that is not `s16le` (empty then).
    values: &'a [f64],
    /// The raw codes when the block is `s16le`.
    pub codes: Option<&'a [i16]>,
    /// The block's scale.
    pub scale: f64,
    /// The block's offset.
    pub offset: f64,
}

impl<'a> Block<'a> {
    /// A block of 16-bit codes, `value = offset + scale * code`.
    pub fn from_codes(codes: &'a [i16], scale: f64, offset: f64) -> Self {
        Block {
            values: &[],
            codes: Some(codes),
            scale,
            offset,
        }
    }

    /// A block of engineering values.
    pub fn from_values(values: &'a [f64]) -> Self {
        Block {
            values,
            codes: None,
            scale: 1.0,
            offset: 0.0,
        }
    }

    /// The engineering values of a block that is not `s16le` (None for
    /// codes: see [`values_into`](Self::values_into)).
    pub fn float_values(&self) -> Option<&'a [f64]> {
        self.codes.is_none().then_some(self.values)
    }

    /// Samples in the block.
    pub fn len(&self) -> usize {
        self.codes.map_or(self.values.len(), <[i16]>::len)
    }

    /// Whether the block holds no sample.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Appends samples `range` in engineering units to `out`.
    pub fn values_into(&self, range: std::ops::Range<usize>, out: &mut Vec<f64>) {
        match self.codes {
            Some(c) => {
                let (s, o) = (self.scale, self.offset);
                out.extend(c[range].iter().map(|&c| o + s * f64::from(c)));
            }
            None => out.extend_from_slice(&self.values[range]),
        }
    }
}

/// Offset meaning "not in a chunk" in a [`BlockRef`].
const NO_CHUNK: u64 = u64::MAX;

/// Where a waveform block is: the file offset of the chunk record holding it
/// (or [`NO_CHUNK`]) and the offset of its message record among the chunk's
/// uncompressed records (or in the file).
#[derive(Clone, Copy, Debug)]
struct BlockRef {
    chunk: u64,
    at: u64,
}

/// The blocks of one waveform topic.
#[derive(Clone, Debug, Default)]
struct WaveIndex {
    refs: Vec<BlockRef>,
    /// (scale, offset) of the first block.
    scale: (f64, f64),
    /// `first_index` of the first block decoded, and one past the last
    /// sample of the last block decoded.
    first_index: u64,
    end_index: u64,
    /// Samples of the first decoded block; decoded blocks of another
    /// length, and whether the last decoded one is of another length.
    block_len: u64,
    odd_blocks: u64,
    last_odd: bool,
    /// Blocks registered from message indexes without being decoded.
    lazy: u64,
    /// Samples the chunks holding those blocks can hold at most (their
    /// uncompressed sizes / 2 bytes): bounds the count inferred for them.
    lazy_cap: u64,
}

/// Raw JSON bytes one topic's messages may take before they are no longer
/// held in memory but read back on demand (event topics such as
/// keyphasors stay held; ground truth at the solver's rate does not).
pub const JSON_HOLD_TOPIC: u64 = 2 << 20;
/// Raw JSON bytes all held topics may take together; past it the largest
/// is dropped to on-demand reading. With [`JSON_HOLD_TOPIC`] this bounds
/// the scan's memory for JSON, whatever the log's length.
pub const JSON_HOLD_TOTAL: u64 = 8 << 20;

/// Topic prefix of the keyphasor events: `/daq/keyphasor/<shaft>`.
pub const KEYPHASOR_PREFIX: &str = "/daq/keyphasor/";

/// One keyphasor event (`schemas/keyphasor.json`); NaN where the message
/// lacks the field or it is not a number.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeyphasorEvent {
    /// Message log time, s.
    pub log_time: f64,
    /// `time`: event time, s.
    pub time: f64,
    /// `speed_rpm`: shaft speed from the last revolution, rpm.
    pub speed_rpm: f64,
}

impl KeyphasorEvent {
    /// The event time: `time`, else the log time.
    pub fn at(&self) -> f64 {
        if self.time.is_finite() {
            self.time
        } else {
            self.log_time
        }
    }
}

/// The JSON messages of one topic.
#[derive(Clone, Debug, Default)]
struct JsonIndex {
    /// Channel ids whose messages are on this topic.
    channels: Vec<u16>,
    /// Where they are, in file order: for a chunk, one entry with the offset
    /// of the topic's first message in it (later messages of the chunk are
    /// found by channel id); for an unchunked message, its record.
    refs: Vec<BlockRef>,
    /// Raw bytes of the messages that parsed.
    bytes: u64,
    /// The messages' raw JSON while the topic is small enough to hold
    /// (parsed on each read: raw text takes several times less memory than
    /// parsed values); `None` once dropped to on-demand reading.
    held: Option<HeldJson>,
}

/// Raw JSON messages held in memory.
#[derive(Clone, Debug, Default)]
struct HeldJson {
    /// The messages' bytes, one after the other.
    data: Vec<u8>,
    /// (log time s, end of the message in `data`).
    msgs: Vec<(f64, usize)>,
}

/// Where the log's bytes are, to decode waveforms on demand.
#[derive(Clone, Default)]
enum Source {
    #[default]
    None,
    File(PathBuf),
    Bytes(Arc<[u8]>),
}

impl std::fmt::Debug for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Source::None => write!(f, "None"),
            Source::File(p) => write!(f, "File({})", p.display()),
            Source::Bytes(b) => write!(f, "Bytes({} bytes)", b.len()),
        }
    }
}

impl Source {
    fn input(&self) -> std::io::Result<Input<'_>> {
        Ok(match self {
            Source::None => Input::Bytes(&[]),
            Source::File(p) => Input::file(std::fs::File::open(p)?),
            Source::Bytes(b) => Input::Bytes(b),
        })
    }
}

/// The scanned contents of a log.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    /// File.
    pub path: PathBuf,
    /// Topics in order of first appearance.
    pub topics: Vec<Topic>,
    /// Waveform channels.
    pub waveforms: Vec<WaveformInfo>,
    /// Metadata records: name -> entries.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Attachments: (name, media type, bytes).
    pub attachments: Vec<(String, String, Vec<u8>)>,
    /// File size, bytes.
    pub bytes: u64,
    /// Problems met while reading (truncation, damaged records).
    pub warnings: Vec<String>,
    /// The log's t = 0 in ns since the Unix epoch: the `run` metadata's
    /// `start_time_ns` ([`START_TIME_KEY`]; the `diagnosis` one in a
    /// diagnosis sidecar), 0 when absent (other
    /// writers' logs keep their times). Every time this type gives (topic
    /// times, waveform `t0`, keyphasor and JSON log times) is in s from it.
    pub start_time_ns: u64,
    /// JSON topics: their messages held when small, else where to read
    /// them ([`json_messages`](Self::json_messages)).
    json: BTreeMap<String, JsonIndex>,
    /// Ground-truth block topics (`rotordaq.TruthBlock`): where to read
    /// them ([`for_each_truth_block`](Self::for_each_truth_block)).
    truth: BTreeMap<String, JsonIndex>,
    /// Channel metadata `sample_interval_s` by topic, s (the truth topics).
    sample_intervals: BTreeMap<String, f64>,
    /// The keyphasor events, once read ([`keyphasor_events`](Self::keyphasor_events)).
    keyphasors: std::sync::OnceLock<BTreeMap<String, Vec<KeyphasorEvent>>>,
    /// Bytes from the start of the file read as whole records (up to the
    /// footer, or up to where the file is cut or its framing is damaged).
    pub recovered_bytes: u64,
    /// Whether the file has no footer: unfinished (the recording process
    /// stopped early) or cut.
    pub truncated: bool,
    /// Whether the metadata says the run failed before its end
    /// (`acquisition.completed = "false"`): the file is finished but its
    /// data stop at the failure.
    pub incomplete: bool,
    /// Chunks indexed from the summary and their message indexes without
    /// being decompressed during the scan (0 for a linear scan); damage
    /// inside them shows only when their blocks are read.
    pub summary_indexed_chunks: u64,
    blocks: BTreeMap<String, WaveIndex>,
    source: Source,
}

/// Scan state: schemas and channels seen so far.
#[derive(Default)]
struct Scan {
    schemas: BTreeMap<u16, (String, String)>,
    channels: BTreeMap<u16, usize>,
    unknown_channels: std::collections::BTreeSet<u16>,
    /// The summary's Channel records, for messages whose channel record in
    /// the data section was lost (damaged chunk).
    summary_channels: BTreeMap<u16, framing::Channel>,
    /// Sample interval by topic index, from the Channel record's
    /// `sample_rate` metadata (when in range).
    channel_dt: BTreeMap<usize, f64>,
    /// Raw bytes of the JSON messages held (see [`JSON_HOLD_TOTAL`]).
    json_held: u64,
}

/// A log time (ns) as s from `origin_ns`, the difference taken in integers
/// before the conversion, so that an absolute timeline (1.8e18 ns, where
/// an f64 step is 256 ns) costs no precision: the seconds are exactly
/// those of the same log recorded from 0.
fn ns_to_s(ns: u64, origin_ns: u64) -> f64 {
    (i128::from(ns) - i128::from(origin_ns)) as f64 * 1e-9
}

/// A protobuf timestamp as s from `origin_ns` (the difference in integer
/// ns, then whole seconds plus nanoseconds, as from 0).
fn timestamp_to_s(t: &prost_types::Timestamp, origin_ns: u64) -> f64 {
    let ns = i128::from(t.seconds) * 1_000_000_000 + i128::from(t.nanos) - i128::from(origin_ns);
    ns.div_euclid(1_000_000_000) as f64 + ns.rem_euclid(1_000_000_000) as f64 * 1e-9
}

/// Metadata key of the log's t = 0, ns since the Unix epoch, and the
/// records that carry it: `run` (`rotordaq simulate`, from the run's
/// `start_time`) and `diagnosis` (the `analyze --foxglove-log` sidecar,
/// repeating its log's).
pub const START_TIME_KEY: &str = "start_time_ns";
/// See [`START_TIME_KEY`].
pub const START_TIME_RECORDS: [&str; 2] = ["run", "diagnosis"];

/// Shortest sample interval accepted in a waveform block, s (1e8 Hz).
pub const MIN_DT: f64 = 1e-8;
/// Longest sample interval accepted in a waveform block, s (1e-3 Hz).
pub const MAX_DT: f64 = 1e3;
/// Relative difference allowed between a block's `dt` and its channel's
/// (the `dt` of the channel's first block).
pub const DT_TOLERANCE: f64 = 1e-4;

/// Checks the fields of one waveform block that later allocations and
/// loops depend on: `dt` finite within [`MIN_DT`]..[`MAX_DT`] and within
/// [`DT_TOLERANCE`] of the channel's `channel_dt`, `scale` a finite,
/// non-zero normal number, `offset` finite. (The sample count is bounded by
/// the bytes present: `sample_count`.) Per block, not per sample.
fn check_block(b: &WaveformBlock, channel_dt: Option<f64>) -> Result<(), String> {
    if !(b.dt >= MIN_DT && b.dt <= MAX_DT) {
        return Err(format!(
            "field dt = {:e} s is outside {MIN_DT:e}..{MAX_DT:e} s (sample rates 1e-3 Hz..1e8 Hz)",
            b.dt
        ));
    }
    if let Some(d) = channel_dt
        && (b.dt - d).abs() > DT_TOLERANCE * d
    {
        return Err(format!(
            "field dt = {:e} s differs from the channel's {d:e} s",
            b.dt
        ));
    }
    if !b.scale.is_normal() {
        return Err(format!(
            "field scale = {:e} is not a finite, non-zero normal number",
            b.scale
        ));
    }
    if !b.offset.is_finite() {
        return Err(format!("field offset = {} is not finite", b.offset));
    }
    Ok(())
}

/// From a finished file's summary: the chunks that may be indexed without
/// decompressing them (file offset -> message index offsets by channel).
/// The first and the last chunk holding each channel are left out, so that
/// each channel's first and last blocks are decoded. `None` when there is
/// no footer, no summary, its CRC does not match, or a record in it does
/// not read: the scan then decompresses every chunk.
fn summary_plan(input: &mut Input<'_>, len: u64) -> Option<BTreeMap<u64, Vec<(u16, u64)>>> {
    let summary = summary_section(input, len)?;
    let mut chunks = Vec::new();
    let mut p = 0;
    while p < summary.len() {
        let (op, b, next) = framing::frame(&summary, p).ok()?;
        if op == framing::OP_CHUNK_INDEX {
            chunks.push(framing::chunk_index(b).ok()?);
        }
        p = next;
    }
    chunks.sort_by_key(|c| c.start);
    let mut edge: BTreeMap<u16, (u64, u64)> = BTreeMap::new();
    for c in &chunks {
        for &(ch, _) in &c.indexes {
            let e = edge.entry(ch).or_insert((c.start, c.start));
            e.1 = c.start;
        }
    }
    Some(
        chunks
            .into_iter()
            .filter(|c| {
                !c.indexes.is_empty()
                    && c.indexes.iter().all(|(ch, _)| {
                        edge.get(ch)
                            .is_some_and(|&(a, b)| a != c.start && b != c.start)
                    })
            })
            .map(|c| (c.start, c.indexes))
            .collect(),
    )
}

/// What a finished file's summary repeats, for when the data section is
/// damaged: its Schema and Channel records and the chunk offsets.
#[derive(Default)]
struct SummaryRecords {
    schemas: Vec<framing::Schema>,
    channels: BTreeMap<u16, framing::Channel>,
    chunk_starts: Vec<u64>,
}

/// The records of a finished file's summary that read (`None` without a
/// footer, or when the summary's CRC does not match).
fn summary_records(input: &mut Input<'_>, len: u64) -> Option<SummaryRecords> {
    let summary = summary_section(input, len)?;
    let mut out = SummaryRecords::default();
    let mut p = 0;
    while p < summary.len() {
        let Ok((op, b, next)) = framing::frame(&summary, p) else {
            break;
        };
        match op {
            framing::OP_SCHEMA => out.schemas.extend(framing::schema(b).ok()),
            framing::OP_CHANNEL => {
                if let Ok(c) = framing::channel(b) {
                    out.channels.insert(c.id, c);
                }
            }
            framing::OP_CHUNK_INDEX => {
                if let Ok(c) = framing::chunk_index(b) {
                    out.chunk_starts.push(c.start);
                }
            }
            _ => {}
        }
        p = next;
    }
    // (only offsets where a chunk record starts: a summary without CRC may
    // be damaged too)
    out.chunk_starts
        .retain(|&c| input.read_at(c, 1).is_ok_and(|b| b[0] == framing::OP_CHUNK));
    out.chunk_starts.sort_unstable();
    Some(out)
}

/// The summary section of a finished file (from the footer's summary start
/// to the summary offsets or the footer), its CRC checked when set.
fn summary_section<'a>(input: &mut Input<'a>, len: u64) -> Option<std::borrow::Cow<'a, [u8]>> {
    let footer_at = len.checked_sub(8 + framing::FRAME + 20)?;
    if &input.read_at(len - 8, 8).ok()?[..] != mcap::MAGIC {
        return None;
    }
    let (op, body) = read_record(input, footer_at).ok()?;
    if op != framing::OP_FOOTER {
        return None;
    }
    let (start, offsets, crc) = framing::footer(&body).ok()?;
    if start < 8 || start >= footer_at || (offsets != 0 && !(start..=footer_at).contains(&offsets))
    {
        return None;
    }
    if crc != 0 {
        // From the summary start through the footer's summary_offset_start.
        let covered = input
            .read_at(start, footer_at + framing::FRAME + 16 - start)
            .ok()?;
        if crc32fast::hash(&covered) != crc {
            return None;
        }
    }
    let end = if offsets == 0 { footer_at } else { offsets };
    input.read_at(start, end - start).ok()
}

/// Reads one whole record at `off`: (opcode, body).
fn read_record<'a>(
    input: &mut Input<'a>,
    off: u64,
) -> Result<(u8, std::borrow::Cow<'a, [u8]>), String> {
    let (op, n) = record_header(input, off)?;
    let body = input
        .read_at(off + framing::FRAME, n)
        .map_err(|e| e.to_string())?;
    Ok((op, body))
}

/// Opcode and body length of the record at `off`, the length checked
/// against the bytes the file has.
fn record_header(input: &mut Input<'_>, off: u64) -> Result<(u8, u64), String> {
    let len = input.len().map_err(|e| e.to_string())?;
    let left = len.saturating_sub(off);
    if left < framing::FRAME {
        return Err(format!(
            "no record at offset {off}: the file has {len} bytes"
        ));
    }
    let h = input
        .read_at(off, framing::FRAME)
        .map_err(|e| e.to_string())?;
    let op = h[0];
    let n = u64::from_le_bytes(h[1..9].try_into().expect("8 bytes"));
    if n > left - framing::FRAME {
        return Err(format!(
            "the record at offset {off} claims {n} bytes, beyond the end of the file"
        ));
    }
    Ok((op, n))
}

/// [`read_record`] with the body read into `buf` (reused across calls).
fn read_record_reusing<'a: 'b, 'b>(
    input: &mut Input<'a>,
    off: u64,
    buf: &'b mut Vec<u8>,
) -> Result<(u8, &'b [u8]), String> {
    let (op, n) = record_header(input, off)?;
    let body = input
        .read_at_reusing(off + framing::FRAME, n, buf)
        .map_err(|e| e.to_string())?;
    Ok((op, body))
}

impl Recording {
    /// Reads a log: scans it record by record (one chunk in memory at a
    /// time), keeping topics, metadata, attachments, the raw text of small
    /// JSON topics and an index of the waveform blocks and of the other
    /// JSON messages (see [`JSON_HOLD_TOPIC`]).
    pub fn open(path: &Path) -> Result<Self, RecordingError> {
        let f = std::fs::File::open(path).map_err(|source| RecordingError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::scan(path, Input::file(f), Source::File(path.to_path_buf()))
    }

    /// Reads a log held in memory; `name` stands for its path in messages.
    pub fn from_bytes(bytes: &[u8], name: impl AsRef<Path>) -> Result<Self, RecordingError> {
        let data: Arc<[u8]> = Arc::from(bytes);
        Self::scan(
            name.as_ref(),
            Input::Bytes(&data),
            Source::Bytes(data.clone()),
        )
    }

    /// [`open`](Self::open) without the summary: every chunk is
    /// decompressed during the scan (what `open` falls back to for a file
    /// without a usable summary). For checks and diagnostics.
    pub fn open_linear(path: &Path) -> Result<Self, RecordingError> {
        let f = std::fs::File::open(path).map_err(|source| RecordingError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::scan_with(
            path,
            Input::file(f),
            Source::File(path.to_path_buf()),
            false,
        )
    }

    fn scan(path: &Path, input: Input<'_>, source: Source) -> Result<Self, RecordingError> {
        let again = source.clone();
        let rec = Self::scan_with(path, input, source, true)?;
        if rec.consistent() {
            return Ok(rec);
        }
        // Blocks skipped through the summary whose sample count cannot be
        // inferred (blocks of uneven length): read every chunk.
        let input = again.input().map_err(|source| RecordingError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::scan_with(path, input, again.clone(), false)
    }

    /// The same log scanned again without the summary, every chunk
    /// decompressed and checked (damaged ones skipped with a warning): for
    /// when reading a chunk that was indexed from the summary fails.
    pub fn rescan_linear(&self) -> Result<Self, RecordingError> {
        let input = self.source.input().map_err(|source| RecordingError::Io {
            path: self.path.clone(),
            source,
        })?;
        Self::scan_with(&self.path, input, self.source.clone(), false)
    }

    /// After a read of this log failed: the log scanned again chunk by
    /// chunk ([`rescan_linear`](Self::rescan_linear)) when some chunks were
    /// indexed from the summary without being checked, so that the read
    /// can be retried with a damaged chunk skipped (and named, with its
    /// offset, in the new recording's warnings); `None` when no chunk was
    /// indexed that way and the failure stands.
    pub fn rescan_after_failure(&self) -> Option<Result<Self, RecordingError>> {
        (self.summary_indexed_chunks > 0).then(|| self.rescan_linear())
    }

    /// The warnings of `again` (a rescan of this log) that this recording
    /// did not have.
    pub fn new_warnings<'a>(&self, again: &'a Recording) -> Vec<&'a str> {
        again
            .warnings
            .iter()
            .filter(|w| !self.warnings.contains(w))
            .map(String::as_str)
            .collect()
    }

    /// Whether every channel with lazily indexed blocks has its sample
    /// count settled (see [`Recording::lazy_chunk`]).
    fn consistent(&self) -> bool {
        self.waveforms.iter().all(|w| {
            self.blocks
                .get(&w.topic)
                .is_none_or(|ix| ix.lazy == 0 || w.samples != u64::MAX)
        })
    }

    fn scan_with(
        path: &Path,
        mut input: Input<'_>,
        source: Source,
        use_summary: bool,
    ) -> Result<Self, RecordingError> {
        let io = |source| RecordingError::Io {
            path: path.to_path_buf(),
            source,
        };
        let not_mcap = || RecordingError::NotMcap {
            path: path.to_path_buf(),
        };
        let len = input.len().map_err(io)?;
        if len < 8 || &input.read_at(0, 8).map_err(io)?[..] != mcap::MAGIC {
            return Err(not_mcap());
        }
        let mut rec = Recording {
            path: path.to_path_buf(),
            bytes: len,
            source,
            recovered_bytes: 8,
            ..Default::default()
        };
        let mut st = Scan::default();
        let summary = summary_records(&mut input, len).unwrap_or_default();
        for sc in summary.schemas {
            st.schemas.insert(sc.id, (sc.name, sc.encoding));
        }
        st.summary_channels = summary.channels;
        // Where to resume after damaged framing: the next chunk the
        // summary lists.
        let resume = |pos: u64| {
            summary
                .chunk_starts
                .iter()
                .copied()
                .find(|&c| c > pos && c < len)
        };
        let plan = if use_summary {
            summary_plan(&mut input, len).unwrap_or_default()
        } else {
            BTreeMap::new()
        };
        let mut pos = 8u64;
        let mut first = true;
        let mut in_summary = false;
        let mut saw_footer = false;
        // why the scan stopped before the end of the file
        let mut stop: Option<String> = None;
        while pos < len {
            let left = len - pos;
            if left < framing::FRAME {
                stop = Some(format!(
                    "{left} bytes at offset {pos}, less than a record header"
                ));
                break;
            }
            let h = match input.read_at(pos, framing::FRAME) {
                Ok(h) => h,
                Err(e) => {
                    stop = Some(format!("cannot read at offset {pos}: {e}"));
                    break;
                }
            };
            let op = h[0];
            let n = u64::from_le_bytes(h[1..9].try_into().expect("8 bytes"));
            let avail = left - framing::FRAME;
            if first && (op != framing::OP_HEADER || n > 1 << 20) {
                return Err(not_mcap());
            }
            let bad = if !framing::plausible_opcode(op) {
                Some(format!(
                    "no record at offset {pos} (0x{op:02x} is not an MCAP opcode: the data \
                     there, or the length field of the record before it, is damaged)"
                ))
            } else if n > avail {
                Some(format!(
                    "the record at offset {pos} (opcode 0x{op:02x}) claims {n} bytes but only \
                     {avail} follow"
                ))
            } else {
                // No record of the data section spans a chunk the summary
                // lists: this length field (or the one before) is damaged.
                resume(pos)
                    .filter(|&c| !in_summary && pos + framing::FRAME + n > c)
                    .map(|c| {
                        format!(
                            "the record at offset {pos} (opcode 0x{op:02x}) claims {n} bytes, \
                             across the chunk at offset {c}"
                        )
                    })
            };
            if let Some(why) = bad {
                match resume(pos).filter(|_| !in_summary && !first) {
                    Some(next) => {
                        rec.warnings.push(format!(
                            "{why}; the bytes up to offset {next} skipped, reading on from the \
                             chunk there (the summary's chunk index)"
                        ));
                        pos = next;
                        continue;
                    }
                    None => {
                        stop = Some(why);
                        break;
                    }
                }
            }
            let next = pos + framing::FRAME + n;
            let wanted = match op {
                framing::OP_FOOTER | framing::OP_DATA_END => true,
                framing::OP_HEADER => first,
                framing::OP_SCHEMA
                | framing::OP_CHANNEL
                | framing::OP_MESSAGE
                | framing::OP_CHUNK
                | framing::OP_ATTACHMENT
                | framing::OP_METADATA => !in_summary,
                _ => false,
            };
            if op == framing::OP_CHUNK
                && !in_summary
                && plan
                    .get(&pos)
                    .is_some_and(|ix| rec.lazy_chunk(&mut input, pos, ix, &st))
            {
                first = false;
                pos = next;
                rec.recovered_bytes = pos;
                continue;
            }
            if wanted {
                match op {
                    framing::OP_FOOTER => {
                        saw_footer = true;
                        rec.recovered_bytes = next;
                        break;
                    }
                    framing::OP_DATA_END => in_summary = true,
                    _ => {
                        let body = match input.read_at(pos + framing::FRAME, n) {
                            Ok(b) => b,
                            Err(e) => {
                                stop = Some(format!("cannot read at offset {pos}: {e}"));
                                break;
                            }
                        };
                        if op == framing::OP_HEADER {
                            if framing::header(&body).is_err() {
                                return Err(not_mcap());
                            }
                        } else {
                            rec.record(op, &body, pos, &mut st);
                        }
                    }
                }
            }
            first = false;
            pos = next;
            rec.recovered_bytes = pos;
        }
        for w in &mut rec.waveforms {
            if let Some(b) = rec.blocks.get(&w.topic) {
                w.blocks = b.refs.len() as u64;
                if b.lazy > 0 {
                    // Blocks are contiguous (`first_index`), so the count is
                    // the span from the first to the last block, provided
                    // the skipped blocks are of the one length of the
                    // decoded ones (all but a shorter or longer last block).
                    let span = b.end_index.saturating_sub(b.first_index);
                    let uniform = b.odd_blocks == 0 || (b.odd_blocks == 1 && b.last_odd);
                    let lazy = b.lazy.saturating_mul(b.block_len);
                    w.samples = if uniform
                        && lazy <= b.lazy_cap
                        && w.samples.saturating_add(lazy) == span
                    {
                        span
                    } else {
                        u64::MAX
                    };
                }
            }
        }
        if let Some(m) = rec.metadata.get("acquisition")
            && m.get("completed").is_some_and(|v| v == "false")
        {
            rec.incomplete = true;
            rec.warnings.push(
                "incomplete: the run failed before its end (metadata `acquisition`: completed \
                 = \"false\"); the data recorded up to the failure are read"
                    .into(),
            );
        }
        rec.truncated = !saw_footer;
        if !saw_footer {
            let recovered = rec.recovered_text();
            rec.warnings.push(match stop {
                Some(why) => format!("{recovered}; the rest is cut or damaged: {why}"),
                None => format!(
                    "no footer: the file was not finished (the recording process stopped \
                     early); {recovered}"
                ),
            });
        }
        Ok(rec)
    }

    /// Indexes the chunk record at `pos` from its Message Index records
    /// instead of decompressing it, when the summary says every message in
    /// it is on a waveform channel whose first block was already decoded:
    /// the blocks are registered where they are (their samples are counted
    /// once the scan ends, from `first_index`). Returns false, having
    /// changed nothing, when that does not hold or any index record does
    /// not read; the chunk is then decompressed as usual.
    fn lazy_chunk(
        &mut self,
        input: &mut Input<'_>,
        pos: u64,
        indexes: &[(u16, u64)],
        st: &Scan,
    ) -> bool {
        let Ok(head) = input.read_at(pos + framing::FRAME, 24) else {
            return false;
        };
        let Ok(size) = framing::chunk_size(&head) else {
            return false;
        };
        let mut entries: Vec<(u64, u64, usize)> = Vec::new();
        for &(channel, off) in indexes {
            let Some(&ti) = st.channels.get(&channel) else {
                return false;
            };
            let topic = &self.topics[ti];
            if topic.schema != crate::record::WAVEFORM_SCHEMA_NAME
                || !self.blocks.contains_key(&topic.topic)
            {
                return false;
            }
            let Ok((framing::OP_MESSAGE_INDEX, body)) = read_record(input, off) else {
                return false;
            };
            let Ok((id, list)) = framing::message_index(&body) else {
                return false;
            };
            if id != channel
                || list
                    .iter()
                    .any(|&(_, at)| at.checked_add(framing::FRAME).is_none_or(|e| e > size))
            {
                return false;
            }
            entries.extend(list.into_iter().map(|(t, at)| (at, t, ti)));
        }
        // In file order, as a decompressing scan meets them.
        entries.sort_unstable();
        for (at, log_time, ti) in entries {
            let t = ns_to_s(log_time, self.start_time_ns);
            let topic = &mut self.topics[ti];
            topic.messages += 1;
            if topic.first_time.is_nan() {
                topic.first_time = t;
            }
            topic.last_time = t;
            if let Some(ix) = self.blocks.get_mut(&topic.topic) {
                ix.refs.push(BlockRef { chunk: pos, at });
                ix.lazy += 1;
            }
        }
        for &(channel, _) in indexes {
            if let Some(ix) = st
                .channels
                .get(&channel)
                .and_then(|&ti| self.blocks.get_mut(&self.topics[ti].topic))
            {
                ix.lazy_cap = ix.lazy_cap.saturating_add(size / 2);
            }
        }
        self.summary_indexed_chunks += 1;
        true
    }

    /// "recovered 4.98 s of 7 waveform channels from the first 812345 of
    /// 1000000 bytes".
    fn recovered_text(&self) -> String {
        let dur = self
            .waveforms
            .iter()
            .map(WaveformInfo::duration)
            .fold(0.0, f64::max);
        let messages: u64 = self.topics.iter().map(|t| t.messages).sum();
        format!(
            "recovered {dur:.2} s of {} waveform channels ({messages} messages) from the first \
             {} of {} bytes",
            self.waveforms.len(),
            self.recovered_bytes,
            self.bytes
        )
    }

    /// Takes one data-section record at file offset `pos`; a damaged
    /// record or chunk (or a panic decoding it) becomes a warning.
    fn record(&mut self, op: u8, body: &[u8], pos: u64, st: &mut Scan) {
        let what = if op == framing::OP_CHUNK {
            "chunk"
        } else {
            "record"
        };
        let r = catch_unwind(AssertUnwindSafe(|| {
            if op == framing::OP_CHUNK {
                self.chunk(body, pos, st)
            } else {
                let at = BlockRef {
                    chunk: NO_CHUNK,
                    at: pos,
                };
                self.take(op, body, at, st)
            }
        }));
        match r {
            Ok(Ok(())) => {}
            Ok(Err(e)) => self
                .warnings
                .push(format!("damaged {what} at byte offset {pos} skipped: {e}")),
            Err(p) => self.warnings.push(format!(
                "damaged {what} at byte offset {pos} skipped: decoding it panicked ({})",
                crate::panic_text(p.as_ref())
            )),
        }
    }

    /// Takes the records of the chunk record at file offset `pos`.
    fn chunk(&mut self, body: &[u8], pos: u64, st: &mut Scan) -> Result<(), String> {
        let data = framing::chunk(body)?;
        let mut p = 0;
        while p < data.len() {
            let (op, b, next) = framing::frame(&data, p)
                .map_err(|e| format!("inside it, {e} (the records before it were kept)"))?;
            let at = BlockRef {
                chunk: pos,
                at: p as u64,
            };
            if let Err(e) = self.take(op, b, at, st) {
                self.warnings.push(format!(
                    "chunk at byte offset {pos}: damaged record at {p} inside it skipped: {e}"
                ));
            }
            p = next;
        }
        Ok(())
    }

    /// Registers a Channel record (once per id).
    fn add_channel(&mut self, c: framing::Channel, st: &mut Scan) {
        if st.channels.contains_key(&c.id) {
            return;
        }
        let schema = st
            .schemas
            .get(&c.schema_id)
            .map(|s| s.0.clone())
            .unwrap_or_default();
        if let Some(r) = c.sample_rate
            && (MIN_DT..=MAX_DT).contains(&(1.0 / r))
        {
            st.channel_dt.insert(self.topics.len(), 1.0 / r);
        }
        if let Some(d) = c.sample_interval.filter(|d| *d > 0.0 && d.is_finite()) {
            self.sample_intervals.insert(c.topic.clone(), d);
        }
        st.channels.insert(c.id, self.topics.len());
        self.topics.push(Topic {
            topic: c.topic,
            schema,
            encoding: c.message_encoding,
            messages: 0,
            first_time: f64::NAN,
            last_time: f64::NAN,
        });
    }

    fn take(&mut self, op: u8, body: &[u8], at: BlockRef, st: &mut Scan) -> Result<(), String> {
        match op {
            framing::OP_SCHEMA => {
                let s = framing::schema(body)?;
                st.schemas.insert(s.id, (s.name, s.encoding));
            }
            framing::OP_CHANNEL => {
                let c = framing::channel(body)?;
                self.add_channel(c, st);
            }
            framing::OP_MESSAGE => {
                let (channel_id, log_time, data) = framing::message(body)?;
                if !st.channels.contains_key(&channel_id)
                    && let Some(c) = st.summary_channels.remove(&channel_id)
                {
                    // Its record in the data section was lost with a
                    // damaged chunk: the summary repeats it.
                    self.warnings.push(format!(
                        "channel {channel_id} ({}): its Channel record was not read in the data \
                         section (damaged?); taken from the summary",
                        c.topic
                    ));
                    self.add_channel(c, st);
                }
                let Some(&ti) = st.channels.get(&channel_id) else {
                    if st.unknown_channels.insert(channel_id) {
                        self.warnings
                            .push(format!("message on unknown channel {channel_id}"));
                    }
                    return Ok(());
                };
                let t = ns_to_s(log_time, self.start_time_ns);
                let topic = &mut self.topics[ti];
                topic.messages += 1;
                if topic.first_time.is_nan() {
                    topic.first_time = t;
                }
                topic.last_time = t;
                if topic.schema == crate::record::WAVEFORM_SCHEMA_NAME {
                    let name = topic.topic.clone();
                    let block = WaveformBlock::decode(data).map_err(|e| {
                        format!("{name}: waveform block at log time {log_time} ns: {e}")
                    })?;
                    let index = topic.messages - 1;
                    let n = block.sample_count().ok_or_else(|| {
                        format!(
                            "{name}: waveform block {index} at log time {log_time} ns: codes \
                             of {} bytes do not fit format `{}`",
                            block.codes.len(),
                            block.format
                        )
                    })?;
                    // The channel's rate: its record's metadata, else its
                    // first block accepted.
                    let channel_dt = st.channel_dt.get(&ti).copied().or_else(|| {
                        self.waveforms
                            .iter()
                            .find(|w| w.topic == name)
                            .map(|w| w.dt)
                    });
                    check_block(&block, channel_dt).map_err(|e| {
                        format!("{name}: waveform block {index} at log time {log_time} ns: {e}")
                    })?;
                    match self.waveforms.iter_mut().find(|w| w.topic == name) {
                        Some(w) => w.samples += n as u64,
                        None => self.waveforms.push(WaveformInfo {
                            topic: name.clone(),
                            name: block.channel.clone(),
                            unit: block.unit.clone(),
                            dt: block.dt,
                            format: block.format.clone(),
                            blocks: 0,
                            samples: n as u64,
                            t_start: block
                                .t0
                                .map(|t0| timestamp_to_s(&t0, self.start_time_ns))
                                .unwrap_or(t),
                        }),
                    }
                    let ix = self.blocks.entry(name).or_insert_with(|| WaveIndex {
                        scale: (block.scale, block.offset),
                        first_index: block.first_index,
                        block_len: n as u64,
                        ..WaveIndex::default()
                    });
                    ix.refs.push(at);
                    ix.end_index = block.first_index.saturating_add(n as u64);
                    ix.last_odd = n as u64 != ix.block_len;
                    ix.odd_blocks += u64::from(ix.last_odd);
                } else if topic.schema == crate::record::TRUTH_SCHEMA_NAME
                    && topic.encoding == "protobuf"
                {
                    let name = topic.topic.clone();
                    // (checked here, decoded again when read)
                    match truth::check(data) {
                        Ok(()) => self.index_truth(name, channel_id, at),
                        Err(e) => self.warnings.push(format!(
                            "{name}: bad truth block at log time {log_time} ns: {e}"
                        )),
                    }
                } else if topic.encoding == "json" {
                    let name = topic.topic.clone();
                    // (checked here, parsed when read)
                    match serde_json::from_slice::<serde::de::IgnoredAny>(data) {
                        Ok(_) => self.hold_json(name, channel_id, at, t, data, st),
                        Err(e) => self.warnings.push(format!("{name}: bad JSON message: {e}")),
                    }
                }
            }
            framing::OP_METADATA => {
                // (metadata records sit in the data section only once)
                let (name, entries) = framing::metadata(body)?;
                if START_TIME_RECORDS.contains(&name.as_str())
                    && let Some(v) = entries.get(START_TIME_KEY)
                {
                    self.take_start_time(&name, v);
                }
                self.metadata.insert(name, entries);
            }
            framing::OP_ATTACHMENT => {
                let (name, media, data) = framing::attachment(body)?;
                self.attachments.push((name, media, data.to_vec()));
            }
            _ => {}
        }
        Ok(())
    }

    /// Sets the time origin from a `run` (or `diagnosis`) metadata
    /// record's `start_time_ns` text, unless it is not a number or messages came before it (their
    /// times are taken already; rotordaq writes the metadata first).
    fn take_start_time(&mut self, record: &str, v: &str) {
        let Ok(ns) = v.trim().parse::<u64>() else {
            self.warnings.push(format!(
                "metadata {record}.{START_TIME_KEY} = `{v}` is not a whole number of ns: times \
                 are read from 0"
            ));
            return;
        };
        if self.topics.iter().any(|t| t.messages > 0) {
            self.warnings.push(format!(
                "metadata {record}.{START_TIME_KEY} comes after messages: times are read from 0, \
                 not from it"
            ));
            return;
        }
        self.start_time_ns = ns;
    }

    /// Registers a JSON message that parsed: where it is, and its bytes
    /// while its topic is held (see [`JSON_HOLD_TOPIC`]).
    fn hold_json(
        &mut self,
        topic: String,
        channel: u16,
        at: BlockRef,
        t: f64,
        data: &[u8],
        st: &mut Scan,
    ) {
        let raw = data.len();
        let ix = self.json.entry(topic).or_insert_with(|| JsonIndex {
            held: Some(HeldJson::default()),
            ..JsonIndex::default()
        });
        if !ix.channels.contains(&channel) {
            ix.channels.push(channel);
        }
        let same_chunk =
            at.chunk != NO_CHUNK && ix.refs.last().is_some_and(|r| r.chunk == at.chunk);
        if !same_chunk {
            ix.refs.push(at);
        }
        ix.bytes += raw as u64;
        if let Some(h) = &mut ix.held {
            if ix.bytes > JSON_HOLD_TOPIC {
                st.json_held -= ix.bytes - raw as u64;
                ix.held = None;
            } else {
                h.data.extend_from_slice(data);
                h.msgs.push((t, h.data.len()));
                st.json_held += raw as u64;
            }
        }
        while st.json_held > JSON_HOLD_TOTAL {
            let Some(big) = self
                .json
                .values_mut()
                .filter(|j| j.held.is_some())
                .max_by_key(|j| j.bytes)
            else {
                break;
            };
            st.json_held -= big.bytes;
            big.held = None;
        }
    }

    /// Registers a ground-truth block that decoded: where it is.
    fn index_truth(&mut self, topic: String, channel: u16, at: BlockRef) {
        let ix = self.truth.entry(topic).or_default();
        if !ix.channels.contains(&channel) {
            ix.channels.push(channel);
        }
        if at.chunk == NO_CHUNK || ix.refs.last().is_none_or(|r| r.chunk != at.chunk) {
            ix.refs.push(at);
        }
    }

    /// The topics with JSON messages, by name.
    pub fn json_topics(&self) -> impl Iterator<Item = &str> {
        self.json.keys().map(String::as_str)
    }

    /// Whether a JSON topic's messages are held in memory (small topics)
    /// rather than read back from the file on each call.
    pub fn json_held(&self, topic: &str) -> bool {
        self.json.get(topic).is_some_and(|j| j.held.is_some())
    }

    /// Calls `each(log time s, message)` for every JSON message of `topic`
    /// in file order, until it returns false. Messages of a large topic are
    /// read back chunk by chunk (one decompressed chunk in memory), so the
    /// memory taken does not grow with the log. No messages for a topic
    /// the log does not have.
    pub fn for_each_json(
        &self,
        topic: &str,
        mut each: impl FnMut(f64, &serde_json::Value) -> bool,
    ) -> Result<(), RecordingError> {
        self.for_each_json_of(&[topic], |_, t, v| each(t, v))
    }

    /// [`for_each_json`](Self::for_each_json) for several topics in one
    /// pass over the file: `each(index into topics, log time s, message)`.
    /// Each topic's messages come in file order; held topics come first.
    pub fn for_each_json_of(
        &self,
        topics: &[&str],
        mut each: impl FnMut(usize, f64, &serde_json::Value) -> bool,
    ) -> Result<(), RecordingError> {
        let mut unheld = false;
        for (k, topic) in topics.iter().enumerate() {
            let Some(ix) = self.json.get(*topic) else {
                continue;
            };
            let Some(h) = &ix.held else {
                unheld = true;
                continue;
            };
            let mut start = 0;
            for &(t, end) in &h.msgs {
                let v = serde_json::from_slice::<serde_json::Value>(&h.data[start..end]);
                start = end;
                if let Ok(v) = v
                    && !each(k, t, &v)
                {
                    return Ok(());
                }
            }
        }
        if !unheld {
            return Ok(());
        }
        // (messages that did not parse during the scan were reported
        // there and are skipped here)
        self.read_back(
            &self.json,
            topics,
            |k, t, data| match serde_json::from_slice::<serde_json::Value>(data) {
                Ok(v) => each(k, t, &v),
                Err(_) => true,
            },
        )
    }

    /// Reads back the messages of `topics` that `index` does not hold, in
    /// one pass over the file: `each(index into topics, log time s, message
    /// bytes)` in file order, until it returns false.
    fn read_back(
        &self,
        index: &BTreeMap<String, JsonIndex>,
        topics: &[&str],
        mut each: impl FnMut(usize, f64, &[u8]) -> bool,
    ) -> Result<(), RecordingError> {
        // channel id -> topic index, and where each topic starts in each
        // of its chunks, for the topics read from the file
        let mut by_channel: BTreeMap<u16, usize> = BTreeMap::new();
        let mut chunks: BTreeMap<u64, BTreeMap<usize, u64>> = BTreeMap::new();
        let mut records: Vec<(u64, usize)> = Vec::new();
        for (k, topic) in topics.iter().enumerate() {
            let Some(ix) = index.get(*topic) else {
                continue;
            };
            if ix.held.is_some() {
                continue;
            }
            for &c in &ix.channels {
                by_channel.insert(c, k);
            }
            for r in &ix.refs {
                if r.chunk == NO_CHUNK {
                    records.push((r.at, k));
                } else {
                    chunks.entry(r.chunk).or_default().insert(k, r.at);
                }
            }
        }
        if by_channel.is_empty() {
            return Ok(());
        }
        let mut input = self.source.input().map_err(|source| RecordingError::Io {
            path: self.path.clone(),
            source,
        })?;
        let fail = |k: usize, message: String| RecordingError::BadMessage {
            path: self.path.clone(),
            topic: topics[k].to_string(),
            log_time: 0,
            message: format!("reading it back: {message}"),
        };
        let mut take = |body: &[u8], from: Option<&BTreeMap<usize, u64>>, at: u64| {
            let (channel, log_time, data) = framing::message(body)?;
            let Some(&k) = by_channel.get(&channel) else {
                return Ok(true);
            };
            if from.is_some_and(|f| f.get(&k).is_none_or(|&a| at < a)) {
                return Ok(true);
            }
            Ok::<_, String>(each(k, ns_to_s(log_time, self.start_time_ns), data))
        };
        // File order: chunks and unchunked records by offset.
        let mut order: Vec<(u64, Option<usize>)> = chunks.keys().map(|&c| (c, None)).collect();
        order.extend(records.iter().map(|&(at, k)| (at, Some(k))));
        order.sort_unstable_by_key(|&(at, _)| at);
        let mut cache = ChunkCache::default();
        for (at, record) in order {
            if let Some(k) = record {
                let (op, body) = read_record(&mut input, at).map_err(|e| fail(k, e))?;
                if op != framing::OP_MESSAGE {
                    return Err(fail(k, format!("no message at offset {at} any more")));
                }
                if !take(&body, None, 0).map_err(|e| fail(k, e))? {
                    return Ok(());
                }
                continue;
            }
            let starts = &chunks[&at];
            let first_k = *starts.keys().next().unwrap_or(&0);
            load_chunk(&mut input, &mut cache, at).map_err(|e| fail(first_k, e))?;
            let from = starts.values().copied().min().unwrap_or(0);
            let mut p = usize::try_from(from).map_err(|e| fail(first_k, e.to_string()))?;
            // (a damaged record ends the chunk, as it did in the scan)
            while p < cache.data.len() {
                let Ok((op, body, next)) = framing::frame(&cache.data, p) else {
                    break;
                };
                if op == framing::OP_MESSAGE
                    && !take(body, Some(starts), p as u64).map_err(|e| fail(first_k, e))?
                {
                    return Ok(());
                }
                p = next;
            }
        }
        Ok(())
    }

    /// The keyphasor events of every shaft (`/daq/keyphasor/<shaft>`,
    /// `schemas/keyphasor.json`), read once in one pass and kept: 24 bytes
    /// an event. A topic that cannot be read back gives the events read
    /// before the failure.
    pub fn keyphasor_events(&self) -> &BTreeMap<String, Vec<KeyphasorEvent>> {
        self.keyphasors.get_or_init(|| {
            let topics: Vec<&str> = self
                .json
                .keys()
                .filter(|t| t.starts_with(KEYPHASOR_PREFIX))
                .map(String::as_str)
                .collect();
            let mut out: BTreeMap<String, Vec<KeyphasorEvent>> = topics
                .iter()
                .map(|t| (t[KEYPHASOR_PREFIX.len()..].to_string(), Vec::new()))
                .collect();
            let num = |v: &serde_json::Value, key: &str| {
                v.get(key)
                    .and_then(serde_json::Value::as_f64)
                    .unwrap_or(f64::NAN)
            };
            let _ = self.for_each_json_of(&topics, |k, t, v| {
                let shaft = &topics[k][KEYPHASOR_PREFIX.len()..];
                if let Some(list) = out.get_mut(shaft) {
                    list.push(KeyphasorEvent {
                        log_time: t,
                        time: num(v, "time"),
                        speed_rpm: num(v, "speed_rpm"),
                    });
                }
                true
            });
            out
        })
    }

    /// Every JSON message of `topic`: (log time s, value), in file order
    /// (see [`for_each_json`](Self::for_each_json)).
    pub fn json_messages(
        &self,
        topic: &str,
    ) -> Result<Vec<(f64, serde_json::Value)>, RecordingError> {
        let mut out = Vec::new();
        self.for_each_json(topic, |t, v| {
            out.push((t, v.clone()));
            true
        })?;
        Ok(out)
    }

    /// A waveform channel by name or topic, decoded to engineering units.
    /// The blocks are read back from the file (or buffer) chunk by chunk.
    pub fn waveform(&self, name: &str) -> Result<Waveform, RecordingError> {
        self.waveform_head(name, usize::MAX)
    }

    /// A waveform channel's description, by name or topic (the error
    /// lists the channels there are).
    pub fn channel(&self, name: &str) -> Result<&WaveformInfo, RecordingError> {
        self.info(name)
    }

    fn info(&self, name: &str) -> Result<&WaveformInfo, RecordingError> {
        self.waveforms
            .iter()
            .find(|w| w.name == name || w.topic == name)
            .ok_or_else(|| RecordingError::NoChannel {
                path: self.path.clone(),
                name: name.to_string(),
                available: self
                    .waveforms
                    .iter()
                    .map(|w| w.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// The first `max` samples (at most) of a waveform channel; only the
    /// blocks needed are decoded.
    pub fn waveform_head(&self, name: &str, max: usize) -> Result<Waveform, RecordingError> {
        let info = self.info(name)?;
        // (capacity from the count, bounded by what the file can hold; the
        // vector grows with the samples actually decoded beyond it)
        let cap = info.samples.min(self.bytes.saturating_mul(4)).min(1 << 27);
        let mut values = Vec::with_capacity((cap as usize).min(max));
        self.stream_waveforms(&[name], |_, v| {
            let k = v.len().min(max - values.len());
            values.extend_from_slice(&v[..k]);
            values.len() < max
        })?;
        Ok(Waveform {
            name: info.name.clone(),
            unit: info.unit.clone(),
            t0: info.t_start,
            dt: info.dt,
            values,
        })
    }

    /// Decodes the blocks of the channels `names` (names or topics) in
    /// file order, each compressed chunk once, and hands each block's
    /// values (engineering units) to `each(index into names, values)`;
    /// `each` returns false to stop early. One chunk is in memory at a
    /// time, so a log of any length streams with bounded memory. Blocks of
    /// one channel arrive in the order they were written.
    pub fn stream_waveforms(
        &self,
        names: &[&str],
        mut each: impl FnMut(usize, &[f64]) -> bool,
    ) -> Result<(), RecordingError> {
        let mut values = Vec::new();
        self.stream_blocks(names, |i, b| {
            if let Some(v) = b.float_values() {
                return each(i, v);
            }
            values.clear();
            b.values_into(0..b.len(), &mut values);
            each(i, &values)
        })
    }

    /// [`stream_waveforms`](Self::stream_waveforms) with each block's raw
    /// 16-bit codes and scale as well ([`Block`]), for consumers that work
    /// on codes (exact histograms and moments).
    pub fn stream_blocks(
        &self,
        names: &[&str],
        mut each: impl FnMut(usize, Block<'_>) -> bool,
    ) -> Result<(), RecordingError> {
        let (refs, topics) = self.block_refs(names)?;
        if refs.is_empty() {
            return Ok(());
        }
        let mut input = self.source.input().map_err(|source| RecordingError::Io {
            path: self.path.clone(),
            source,
        })?;
        let mut cache = ChunkCache::default();
        let mut values = Vec::new();
        let mut codes = Vec::new();
        for (r, i) in refs {
            // Blocks indexed from the summary were not checked by the scan
            // (the others were, and pass again): a bad one fails the read,
            // and the caller's rescan skips it with a warning.
            let block = self.checked_block(&mut input, &mut cache, r, &topics[i])?;
            values.clear();
            codes.clear();
            let s16 = block.format == "s16le" && block.codes.len().is_multiple_of(2);
            if s16 {
                codes.resize(block.codes.len() / 2, 0i16);
                decode_s16(&block.codes, &mut codes);
            } else {
                block.values_into(&mut values);
            }
            let b = Block {
                values: &values,
                codes: s16.then_some(codes.as_slice()),
                scale: block.scale,
                offset: block.offset,
            };
            if !each(i, b) {
                break;
            }
        }
        Ok(())
    }

    /// Block `r` of the channel `topic` (name, sample interval) read back
    /// and checked: blocks indexed from the summary are checked here for
    /// the first time.
    fn checked_block(
        &self,
        input: &mut Input<'_>,
        cache: &mut ChunkCache,
        r: BlockRef,
        topic: &(String, f64),
    ) -> Result<WaveformBlock, RecordingError> {
        load_block(input, cache, r)
            .and_then(|b| check_block(&b, Some(topic.1)).map(|()| b))
            .map_err(|message| RecordingError::BadMessage {
                path: self.path.clone(),
                topic: topic.0.clone(),
                log_time: 0,
                message: format!("reading it back: {message}"),
            })
    }

    /// The blocks of the channels `names` in file order, each with its
    /// index into `names`, and each channel's (topic, sample interval).
    #[allow(clippy::type_complexity)]
    fn block_refs(
        &self,
        names: &[&str],
    ) -> Result<(Vec<(BlockRef, usize)>, Vec<(String, f64)>), RecordingError> {
        let mut refs: Vec<(BlockRef, usize)> = Vec::new();
        let mut topics = Vec::with_capacity(names.len());
        for (i, name) in names.iter().enumerate() {
            let info = self.info(name)?;
            topics.push((info.topic.clone(), info.dt));
            if let Some(b) = self.blocks.get(&info.topic) {
                refs.extend(b.refs.iter().map(|r| (*r, i)));
            }
        }
        // File order: by chunk, then by position inside it (a stable sort
        // keeps each channel's own order for unchunked messages too).
        refs.sort_by_key(|(r, _)| (r.chunk, r.at));
        Ok((refs, topics))
    }

    /// (scale, offset) of a waveform channel's codes, from its first block.
    pub fn block_scale(&self, name: &str) -> Option<(f64, f64)> {
        let info = self
            .waveforms
            .iter()
            .find(|w| w.name == name || w.topic == name)?;
        Some(self.blocks.get(&info.topic)?.scale)
    }

    /// Whether the `run` metadata says the log was simulated.
    pub fn is_simulated(&self) -> Option<bool> {
        self.metadata
            .get("run")?
            .get("simulated")
            .map(|s| s == "true")
    }
}

/// Little-endian s16 `bytes` to codes, with AVX2 when present
/// (`crate::analysis::spectrum::simd`).
fn decode_s16(bytes: &[u8], codes: &mut [i16]) {
    #[inline(always)]
    fn run(bytes: &[u8], codes: &mut [i16]) {
        // An index loop over a presized buffer (it vectorizes).
        for (c, b) in codes.iter_mut().zip(bytes.chunks_exact(2)) {
            *c = i16::from_le_bytes([b[0], b[1]]);
        }
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(bytes: &[u8], codes: &mut [i16]) {
        run(bytes, codes)
    }
    #[cfg(target_arch = "x86_64")]
    if crate::analysis::spectrum::simd::avx2() {
        // SAFETY: AVX2 is present (checked at run time).
        return unsafe { run_avx2(bytes, codes) };
    }
    run(bytes, codes)
}

/// The last decompressed chunk (file offset, records) and the buffers
/// reused for the next one.
#[derive(Default)]
struct ChunkCache {
    at: Option<u64>,
    /// The chunk record as read from the file (reused).
    raw: Vec<u8>,
    data: Vec<u8>,
    zstd: framing::Zstd,
}

/// Decompresses the chunk record at file offset `chunk` into the cache
/// (unless it is the one there).
fn load_chunk(input: &mut Input<'_>, cache: &mut ChunkCache, chunk: u64) -> Result<(), String> {
    if cache.at != Some(chunk) {
        cache.at = None;
        let (op, body) = read_record_reusing(input, chunk, &mut cache.raw)?;
        if op != framing::OP_CHUNK {
            return Err(format!("no chunk at offset {chunk} any more"));
        }
        framing::chunk_into(body, &mut cache.data, &mut cache.zstd)
            .map_err(|e| format!("chunk at {chunk}: {e}"))?;
        cache.at = Some(chunk);
    }
    Ok(())
}

/// Reads back one waveform block (the last decompressed chunk is cached).
fn load_block(
    input: &mut Input<'_>,
    cache: &mut ChunkCache,
    r: BlockRef,
) -> Result<WaveformBlock, String> {
    let decode = |body: &[u8]| -> Result<WaveformBlock, String> {
        let (_, _, data) = framing::message(body)?;
        WaveformBlock::decode(data).map_err(|e| e.to_string())
    };
    if r.chunk == NO_CHUNK {
        let (op, body) = read_record(input, r.at)?;
        if op != framing::OP_MESSAGE {
            return Err(format!("no message at offset {} any more", r.at));
        }
        return decode(&body);
    }
    load_chunk(input, cache, r.chunk)?;
    let at = usize::try_from(r.at).map_err(|e| e.to_string())?;
    let (_, body, _) = framing::frame(&cache.data, at)?;
    decode(body)
}
