//! MCAP recording of an acquisition run.
//!
//! One file holds everything a reader needs, decodable by generic tools
//! (mcap CLI, Foxglove, the Python `mcap` package) without our code:
//!
//! * `/daq/<device>/<channel>`: protobuf [`WaveformBlock`] messages with the
//!   raw ADC codes of one analog channel; the Schema record carries the
//!   serialized `FileDescriptorSet` ([`WAVEFORM_DESCRIPTOR_SET`]).
//! * `/daq/<device>/<channel>/overall`: JSON per-block mean, AC RMS and
//!   peak-to-peak in engineering units ([`OVERALL`]), for trend plots.
//! * `/truth/nodes`, `/truth/pedestal`, `/truth/contacts`: simulation ground
//!   truth as protobuf [`TruthBlock`] messages (blocks of consecutive samples
//!   of several signals, [`TRUTH_DESCRIPTOR_SET`]).
//! * `/daq/keyphasor/<shaft>` ([`KEYPHASOR`]), `/truth/impacts` and any
//!   other JSON topic through [`Recorder::write_json`].
//! * Metadata records (`rig`, `daq`, `run`) and attachments (config files).
//!
//! Messages go into zstd chunks. The recorder closes the open chunk and
//! flushes the file whenever the acquisition time passed to a write is
//! `flush_interval` past the last flush, so a writer killed outright loses at
//! most about that much data: everything before the last flush is complete
//! chunks that a linear reader decodes. Output is a pure function of the calls
//! (no wall clock, fixed zstd level, single-threaded compression).
//! See `docs/recording.md`.

mod json;
mod proto;

pub use json::{JsonText, quoted};
pub use proto::{
    TRUTH_DESCRIPTOR_SET, TRUTH_PROTO, TRUTH_SCHEMA_NAME, TruthBlock, TruthSignal,
    WAVEFORM_DESCRIPTOR_SET, WAVEFORM_PROTO, WAVEFORM_SCHEMA_NAME, WaveformBlock,
};

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use prost::Message as _;

/// A JSON topic's schema: MCAP Schema name and JSON Schema text
/// (schema encoding `jsonschema`, message encoding `json`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct JsonSchema {
    pub name: &'static str,
    pub json: &'static str,
}

/// Keyphasor events on `/daq/keyphasor/<shaft>`.
pub const KEYPHASOR: JsonSchema = JsonSchema {
    name: "rotordaq.Keyphasor",
    json: include_str!("../../schemas/keyphasor.json"),
};
/// Per-block overall values on `<waveform topic>/overall`.
pub const OVERALL: JsonSchema = JsonSchema {
    name: "rotordaq.Overall",
    json: include_str!("../../schemas/overall.json"),
};
/// Decimated waveform preview for one-number-per-message plotters,
/// `<waveform topic>/preview`.
pub const PREVIEW: JsonSchema = JsonSchema {
    name: "rotordaq.Preview",
    json: include_str!("../../schemas/preview.json"),
};
/// Decimated ground truth for one-number-per-message plotters,
/// `/truth/preview` (`simulate --foxglove`).
pub const TRUTH_PREVIEW: JsonSchema = JsonSchema {
    name: "rotordaq.TruthPreview",
    json: include_str!("../../schemas/truth_preview.json"),
};
/// Foxglove's well-known log message (`/log`).
pub const FOXGLOVE_LOG: JsonSchema = JsonSchema {
    name: "foxglove.Log",
    json: include_str!("../../schemas/foxglove_log.json"),
};

/// The level of a [`FOXGLOVE_LOG`] message (foxglove.LogLevel).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LogLevel {
    Debug = 1,
    Info = 2,
    Warning = 3,
    Error = 4,
    Fatal = 5,
}

/// The waveform topic of a channel: `/daq/<device>/<channel>`.
pub fn waveform_topic(device: &str, channel: &str) -> String {
    format!("/daq/{device}/{channel}")
}

/// Recorder settings, built in the style of `mcap::WriteOptions`.
#[derive(Clone, Debug, PartialEq)]
pub struct RecorderOptions {
    /// Target uncompressed chunk size, bytes; a chunk is also closed at
    /// every flush.
    pub chunk_size: u64,
    /// Acquisition time between flushes, s: the crash-loss bound.
    pub flush_interval_s: f64,
    /// zstd level, 1..=22 (fixed, so output is reproducible; default 1:
    /// on the default simulated run, with its ground truth, level 1 wrote
    /// 20.7 MB in about 1 s less than level 3's 22.3 MB; recordings of ADC
    /// codes alone come out about 12 % larger than at level 3).
    pub compression_level: i32,
    /// Epoch of t = 0, ns (message log times are `start_time_ns + t`). Fixed,
    /// never the wall clock, unless the caller passes one.
    pub start_time_ns: u64,
    /// Write `<topic>/overall` with every waveform block.
    pub overall: bool,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self {
            chunk_size: 4 << 20,
            flush_interval_s: 1.0,
            compression_level: 1,
            start_time_ns: 0,
            overall: true,
        }
    }
}

impl RecorderOptions {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn chunk_size(self, bytes: u64) -> Self {
        Self {
            chunk_size: bytes,
            ..self
        }
    }
    pub fn flush_interval(self, s: f64) -> Self {
        Self {
            flush_interval_s: s,
            ..self
        }
    }
    pub fn compression_level(self, level: i32) -> Self {
        Self {
            compression_level: level,
            ..self
        }
    }
    pub fn start_time_ns(self, ns: u64) -> Self {
        Self {
            start_time_ns: ns,
            ..self
        }
    }
    pub fn overall(self, on: bool) -> Self {
        Self {
            overall: on,
            ..self
        }
    }
}

/// A recording error; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{path}: {}", crate::fsutil::io_text(.source))]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: MCAP: {message}")]
    Mcap { path: PathBuf, message: String },
    /// A bad argument (option, channel, time, code out of range, ...).
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
}

/// How raw codes are packed in [`WaveformBlock::codes`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SampleFormat {
    /// Signed 16-bit little-endian, 2 bytes per sample.
    S16Le,
    /// Signed 32-bit little-endian, 4 bytes per sample.
    S32Le,
    /// IEEE 754 binary32 little-endian, 4 bytes per sample: float sources
    /// (imported float WAV, `<f4` arrays) kept without quantization.
    F32Le,
    /// IEEE 754 binary64 little-endian, 8 bytes per sample: float sources
    /// (imported CSV, `<f8` arrays) kept without quantization.
    F64Le,
}

impl SampleFormat {
    /// The `format` string in the message.
    pub fn name(self) -> &'static str {
        match self {
            SampleFormat::S16Le => "s16le",
            SampleFormat::S32Le => "s32le",
            SampleFormat::F32Le => "f32le",
            SampleFormat::F64Le => "f64le",
        }
    }
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "s16le" => Some(SampleFormat::S16Le),
            "s32le" => Some(SampleFormat::S32Le),
            "f32le" => Some(SampleFormat::F32Le),
            "f64le" => Some(SampleFormat::F64Le),
            _ => None,
        }
    }
    /// Bytes per sample.
    pub fn width(self) -> usize {
        match self {
            SampleFormat::S16Le => 2,
            SampleFormat::S32Le | SampleFormat::F32Le => 4,
            SampleFormat::F64Le => 8,
        }
    }
    /// Whether samples are floating point (`f32le`, `f64le`).
    pub fn is_float(self) -> bool {
        matches!(self, SampleFormat::F32Le | SampleFormat::F64Le)
    }
}

/// An analog channel to record.
#[derive(Clone, Debug, PartialEq)]
pub struct WaveformChannel {
    /// E.g. `/daq/dev1/disk1_x` (see [`waveform_topic`]).
    pub topic: String,
    pub name: String,
    /// Engineering unit of `offset + scale * code`.
    pub unit: String,
    pub scale: f64,
    pub offset: f64,
    pub format: SampleFormat,
    /// Samples per second (also stored in the MCAP Channel metadata).
    pub sample_rate: f64,
}

/// Handle of a waveform channel of one [`Recorder`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ChannelId(usize);

/// Handle of a registered JSON topic of one [`Recorder`]
/// ([`Recorder::json_topic`]): writes through it skip the lookup by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct JsonTopicId(usize);

/// Handle of a ground-truth topic of one [`Recorder`]
/// ([`Recorder::add_truth_channel`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct TruthTopicId(usize);

/// What [`Recorder::finish`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordSummary {
    pub path: PathBuf,
    /// All messages, waveform and JSON.
    pub messages: u64,
    pub waveform_blocks: u64,
    pub samples: u64,
    pub json_messages: u64,
    /// Ground-truth blocks ([`TruthBlock`]).
    pub truth_blocks: u64,
    pub chunks: u32,
    pub metadata: u32,
    pub attachments: u32,
    /// Flushes done on the way (excluding the final one).
    pub flushes: u64,
    /// File size, bytes.
    pub bytes: u64,
}

struct Waveform {
    mcap_id: u16,
    sequence: u32,
    format: SampleFormat,
    /// Reused message; only t0, first_index and codes change per block.
    template: WaveformBlock,
    /// `<topic>/overall`, if overall values are on.
    overall_topic: Option<String>,
}

struct JsonTopic {
    mcap_id: u16,
    sequence: u32,
    schema_name: String,
}

/// Writes one MCAP file. Call [`finish`](Self::finish) at the end; dropping
/// an unfinished recorder still finishes the file, best effort and silently.
pub struct Recorder {
    path: PathBuf,
    options: RecorderOptions,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    waveform_schema: Option<u16>,
    truth_schema: Option<u16>,
    waveforms: Vec<Waveform>,
    /// Every topic name (waveform ones reserved too) -> its entry in `topics`.
    json_topics: BTreeMap<String, usize>,
    topics: Vec<JsonTopic>,
    last_flush: Option<f64>,
    flushed_until: Option<f64>,
    flushes: u64,
    waveform_blocks: u64,
    samples: u64,
    json_messages: u64,
    truth_blocks: u64,
    buf: Vec<u8>,
}

impl Recorder {
    /// Creates (truncates) `path` and writes the MCAP header.
    pub fn create(path: &Path, options: RecorderOptions) -> Result<Self, RecordError> {
        let invalid = |message: String| RecordError::Invalid {
            path: path.to_owned(),
            message,
        };
        if !(options.flush_interval_s > 0.0) || !options.flush_interval_s.is_finite() {
            return Err(invalid(format!(
                "flush interval {} s is not a positive number",
                options.flush_interval_s
            )));
        }
        if !(1..=22).contains(&options.compression_level) {
            return Err(invalid(format!(
                "zstd level {} not in 1..=22",
                options.compression_level
            )));
        }
        if options.chunk_size == 0 {
            return Err(invalid("chunk size 0".into()));
        }
        let file = File::create(path).map_err(|source| RecordError::Io {
            path: path.to_owned(),
            source,
        })?;
        let write_options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(options.compression_level as u32)
            // Threads would make the output depend on the machine.
            .compression_threads(0)
            .chunk_size(Some(options.chunk_size))
            // Buffer each chunk in memory and write it whole when closed, so
            // the file never holds a chunk with a placeholder header.
            .disable_seeking(true)
            .library(format!("rotordaq {}", env!("CARGO_PKG_VERSION")));
        let writer = write_options
            .create(BufWriter::new(file))
            .map_err(|e| mcap_error(path, e))?;
        Ok(Self {
            path: path.to_owned(),
            options,
            writer: Some(writer),
            waveform_schema: None,
            truth_schema: None,
            waveforms: Vec::new(),
            json_topics: BTreeMap::new(),
            topics: Vec::new(),
            last_flush: None,
            flushed_until: None,
            flushes: 0,
            waveform_blocks: 0,
            samples: 0,
            json_messages: 0,
            truth_blocks: 0,
            buf: Vec::new(),
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Acquisition time (s) of the write that triggered the last automatic
    /// flush: everything written before that write is in complete chunks in
    /// the file (the OS has it, so a killed process does not lose it).
    /// `None` before the first flush.
    pub fn flushed_until(&self) -> Option<f64> {
        self.flushed_until
    }

    /// Flushes done so far.
    pub fn flushes(&self) -> u64 {
        self.flushes
    }

    /// Writes a Metadata record (written at once, outside chunks).
    pub fn add_metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        let metadata = mcap::records::Metadata {
            name: name.to_owned(),
            metadata: entries,
        };
        let r = self.writer()?.write_metadata(&metadata);
        self.check(r)
    }

    /// Writes a Metadata record from a JSON document: key `json` holds the
    /// whole document, each top-level string/number/bool member is also a
    /// flat key, and `software_version` is this crate's version; `extra`
    /// entries (e.g. `case`, `simulated` = "true"/"false") override these.
    pub fn add_metadata_json(
        &mut self,
        name: &str,
        json: &serde_json::Value,
        extra: &[(&str, &str)],
    ) -> Result<(), RecordError> {
        let mut entries = BTreeMap::new();
        if let serde_json::Value::Object(map) = json {
            for (k, v) in map {
                let flat = match v {
                    serde_json::Value::String(s) => s.clone(),
                    serde_json::Value::Number(n) => n.to_string(),
                    serde_json::Value::Bool(b) => b.to_string(),
                    _ => continue,
                };
                entries.insert(k.clone(), flat);
            }
        }
        entries.insert("json".into(), json.to_string());
        entries.insert(
            "software_version".into(),
            env!("CARGO_PKG_VERSION").to_owned(),
        );
        for (k, v) in extra {
            entries.insert((*k).to_owned(), (*v).to_owned());
        }
        self.add_metadata(name, entries)
    }

    /// Writes an Attachment record, e.g. a config file with media type
    /// `application/toml`; its create time is `log_time_ns` too.
    pub fn add_attachment(
        &mut self,
        name: &str,
        media_type: &str,
        data: &[u8],
        log_time_ns: u64,
    ) -> Result<(), RecordError> {
        let attachment = mcap::Attachment {
            log_time: log_time_ns,
            create_time: log_time_ns,
            name: name.to_owned(),
            media_type: media_type.to_owned(),
            data: Cow::Borrowed(data),
        };
        let r = self.writer()?.attach(&attachment);
        self.check(r)
    }

    /// Registers a waveform channel (and its `/overall` topic, if on).
    pub fn add_waveform_channel(&mut self, ch: &WaveformChannel) -> Result<ChannelId, RecordError> {
        if ch.topic.is_empty() || self.json_topics.contains_key(&ch.topic) {
            return Err(self.invalid(format!("waveform topic {:?} empty or taken", ch.topic)));
        }
        if !(ch.sample_rate > 0.0) || !ch.sample_rate.is_finite() {
            return Err(self.invalid(format!(
                "{}: sample rate {} not positive",
                ch.topic, ch.sample_rate
            )));
        }
        if !ch.scale.is_finite() || !ch.offset.is_finite() {
            return Err(self.invalid(format!("{}: scale or offset not finite", ch.topic)));
        }
        let schema = match self.waveform_schema {
            Some(id) => id,
            None => {
                let r = self.writer()?.add_schema(
                    WAVEFORM_SCHEMA_NAME,
                    "protobuf",
                    WAVEFORM_DESCRIPTOR_SET,
                );
                let id = self.check(r)?;
                self.waveform_schema = Some(id);
                id
            }
        };
        let metadata: BTreeMap<String, String> = [
            ("channel", ch.name.clone()),
            ("unit", ch.unit.clone()),
            ("scale", ch.scale.to_string()),
            ("offset", ch.offset.to_string()),
            ("format", ch.format.name().to_owned()),
            ("sample_rate", ch.sample_rate.to_string()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_owned(), v))
        .collect();
        let r = self
            .writer()?
            .add_channel(schema, &ch.topic, "protobuf", &metadata);
        let mcap_id = self.check(r)?;
        // Reserve the topic name against JSON use.
        self.json_topics.insert(ch.topic.clone(), self.topics.len());
        self.topics.push(JsonTopic {
            mcap_id,
            sequence: 0,
            schema_name: WAVEFORM_SCHEMA_NAME.into(),
        });
        self.waveforms.push(Waveform {
            mcap_id,
            sequence: 0,
            format: ch.format,
            template: WaveformBlock {
                t0: None,
                dt: 0.0,
                first_index: 0,
                format: ch.format.name().to_owned(),
                codes: Vec::new(),
                scale: ch.scale,
                offset: ch.offset,
                unit: ch.unit.clone(),
                channel: ch.name.clone(),
            },
            overall_topic: self
                .options
                .overall
                .then(|| format!("{}/overall", ch.topic)),
        });
        Ok(ChannelId(self.waveforms.len() - 1))
    }

    /// Writes one block of raw codes (packed per the channel's format; a
    /// code out of the s16le range, or not exact in f32le, is an error). `t0` is the time of
    /// `codes[0]` in s since the run start, `dt` the sample interval and
    /// `first_index` the sample index of `codes[0]`. Log and publish time is
    /// t0, which is also the acquisition time for the flush policy.
    pub fn write_block(
        &mut self,
        ch: ChannelId,
        t0: f64,
        dt: f64,
        first_index: u64,
        codes: &[i32],
    ) -> Result<(), RecordError> {
        if ch.0 >= self.waveforms.len() {
            return Err(self.invalid(format!("unknown waveform channel {}", ch.0)));
        }
        if !(dt > 0.0) || !dt.is_finite() {
            return Err(self.invalid(format!("dt {dt} not positive")));
        }
        if codes.is_empty() {
            return Err(self.invalid("empty waveform block".into()));
        }
        self.write_packed(ch, t0, dt, first_index, Codes::Int(codes))
    }

    /// Writes one block of samples given as numbers: for `f32le`/`f64le`
    /// channels the stored samples themselves (engineering value
    /// `offset + scale * sample`), for `s16le`/`s32le` channels integer
    /// codes. A sample that is not finite, not exact in the channel's
    /// format (f32le: not a binary32 value; integers: not an integer in
    /// range) is an error naming its index. Otherwise as
    /// [`write_block`](Self::write_block).
    pub fn write_block_values(
        &mut self,
        ch: ChannelId,
        t0: f64,
        dt: f64,
        first_index: u64,
        samples: &[f64],
    ) -> Result<(), RecordError> {
        if ch.0 >= self.waveforms.len() {
            return Err(self.invalid(format!("unknown waveform channel {}", ch.0)));
        }
        if !(dt > 0.0) || !dt.is_finite() {
            return Err(self.invalid(format!("dt {dt} not positive")));
        }
        if samples.is_empty() {
            return Err(self.invalid("empty waveform block".into()));
        }
        self.write_packed(ch, t0, dt, first_index, Codes::Float(samples))
    }

    fn write_packed(
        &mut self,
        ch: ChannelId,
        t0: f64,
        dt: f64,
        first_index: u64,
        codes: Codes<'_>,
    ) -> Result<(), RecordError> {
        let log_time = self.time_ns(t0)?;
        self.maybe_flush(t0)?;
        let w = &mut self.waveforms[ch.0];
        let mut block = std::mem::take(&mut w.template);
        block.codes.clear();
        let packed = match codes {
            Codes::Int(c) => pack_codes(w.format, c, &mut block.codes),
            Codes::Float(v) => pack_values(w.format, v, &mut block.codes),
        };
        block.t0 = Some(prost_types::Timestamp {
            seconds: (log_time / 1_000_000_000) as i64,
            nanos: (log_time % 1_000_000_000) as i32,
        });
        block.dt = dt;
        block.first_index = first_index;
        self.buf.clear();
        block.encode(&mut self.buf).expect("Vec grows as needed");
        let overall = w.overall_topic.clone().map(|topic| {
            let v = match codes {
                Codes::Int(c) => overall_json(&block, t0, dt, c),
                Codes::Float(v) => overall_json(&block, t0, dt, v),
            };
            (topic, v)
        });
        let header = mcap::records::MessageHeader {
            channel_id: w.mcap_id,
            sequence: w.sequence,
            log_time,
            publish_time: log_time,
        };
        w.template = block;
        if let Err(i) = packed {
            let format = w.format.name();
            let code = match codes {
                Codes::Int(c) => c[i].to_string(),
                Codes::Float(v) => v[i].to_string(),
            };
            return Err(self.invalid(format!("code {code} at index {i} does not fit {format}")));
        }
        w.sequence = w.sequence.wrapping_add(1);
        let r = self
            .writer
            .as_mut()
            .ok_or_else(|| finished(&self.path))?
            .write_to_known_channel(&header, &self.buf);
        self.check(r)?;
        self.waveform_blocks += 1;
        self.samples += codes.len() as u64;
        if let Some((topic, value)) = overall {
            self.write_json_unflushed(&topic, OVERALL.name, OVERALL.json, t0, &value)?;
        }
        Ok(())
    }

    /// Writes a JSON message on `topic` at time `t` (s since the run start;
    /// also the acquisition time for the flush policy). The first write to a
    /// topic registers its channel and its schema (`schema_name`, JSON Schema
    /// `schema_json`; one Schema record per distinct schema); later writes
    /// must use the same `schema_name`.
    pub fn write_json(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_json: &str,
        t: f64,
        value: &(impl serde::Serialize + ?Sized),
    ) -> Result<(), RecordError> {
        self.maybe_flush(t)?;
        self.write_json_unflushed(topic, schema_name, schema_json, t, value)
    }

    /// Registers the JSON `topic` with its schema and MCAP Channel
    /// `metadata` (e.g. the sample rate of a ground-truth topic) before its
    /// first write; an error if the topic exists already.
    pub fn add_json_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_json: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        if self.json_topics.contains_key(topic) {
            return Err(self.invalid(format!("{topic} is already registered")));
        }
        self.register_json(topic, schema_name, schema_json, metadata)
    }

    /// Like [`write_json`](Self::write_json) for an already serialized JSON
    /// document (not checked).
    pub fn write_json_bytes(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_json: &str,
        t: f64,
        json: &[u8],
    ) -> Result<(), RecordError> {
        self.maybe_flush(t)?;
        self.write_raw(topic, schema_name, schema_json, t, json)
    }

    /// The handle of JSON topic `topic` if it is registered (by
    /// [`add_json_channel`](Self::add_json_channel) or a first write) with
    /// schema `schema_name`, for [`write_json_with`](Self::write_json_with).
    pub fn json_topic(&self, topic: &str, schema_name: &str) -> Option<JsonTopicId> {
        let &i = self.json_topics.get(topic)?;
        (self.topics[i].schema_name == schema_name).then_some(JsonTopicId(i))
    }

    /// Like [`write_json`](Self::write_json) on a registered topic, the
    /// document written by `json` straight into the recorder's buffer (with
    /// [`JsonText`]: the bytes `serde_json` would give, not checked) with
    /// no allocation per message.
    pub fn write_json_with(
        &mut self,
        topic: JsonTopicId,
        t: f64,
        json: impl FnOnce(&mut JsonText),
    ) -> Result<(), RecordError> {
        if topic.0 >= self.topics.len() {
            return Err(self.invalid(format!("unknown JSON topic {}", topic.0)));
        }
        self.maybe_flush(t)?;
        let mut data = std::mem::take(&mut self.buf);
        data.clear();
        json(&mut JsonText(&mut data));
        let written = self
            .time_ns(t)
            .and_then(|log_time| self.write_json_known(topic.0, log_time, &data));
        self.buf = data;
        written
    }

    /// Registers a ground-truth topic of [`TruthBlock`] messages (schema
    /// [`TRUTH_SCHEMA_NAME`], encoding `protobuf`) with its MCAP Channel
    /// `metadata` (its rate, filter and bandwidth); an error if the topic
    /// exists already.
    pub fn add_truth_channel(
        &mut self,
        topic: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<TruthTopicId, RecordError> {
        if topic.is_empty() || self.json_topics.contains_key(topic) {
            return Err(self.invalid(format!("truth topic {topic:?} empty or taken")));
        }
        let schema = match self.truth_schema {
            Some(id) => id,
            None => {
                let r =
                    self.writer()?
                        .add_schema(TRUTH_SCHEMA_NAME, "protobuf", TRUTH_DESCRIPTOR_SET);
                let id = self.check(r)?;
                self.truth_schema = Some(id);
                id
            }
        };
        let r = self
            .writer()?
            .add_channel(schema, topic, "protobuf", metadata);
        let mcap_id = self.check(r)?;
        self.json_topics.insert(topic.to_owned(), self.topics.len());
        self.topics.push(JsonTopic {
            mcap_id,
            sequence: 0,
            schema_name: TRUTH_SCHEMA_NAME.into(),
        });
        Ok(TruthTopicId(self.topics.len() - 1))
    }

    /// Writes one ground-truth block on `topic`, at log time `block.t0`
    /// (also the acquisition time for the flush policy). Every signal must
    /// hold `block.count` values, at least one.
    pub fn write_truth_block(
        &mut self,
        topic: TruthTopicId,
        block: &TruthBlock,
    ) -> Result<(), RecordError> {
        let Some(entry) = self.topics.get(topic.0) else {
            return Err(self.invalid(format!("unknown truth topic {}", topic.0)));
        };
        if entry.schema_name != TRUTH_SCHEMA_NAME {
            return Err(self.invalid(format!("topic {} is not a truth topic", topic.0)));
        }
        if !(block.dt > 0.0) || !block.dt.is_finite() {
            return Err(self.invalid(format!("truth block: dt {} not positive", block.dt)));
        }
        let n = block.count as usize;
        if let Some(s) = block.signals.iter().find(|s| s.values.len() != n) {
            return Err(self.invalid(format!(
                "truth block: signal {} has {} values, count is {n}",
                s.name,
                s.values.len()
            )));
        }
        if n == 0 {
            return Err(self.invalid("empty truth block".into()));
        }
        let log_time = self.time_ns(block.t0)?;
        self.maybe_flush(block.t0)?;
        let mut data = std::mem::take(&mut self.buf);
        data.clear();
        block.encode(&mut data).expect("Vec grows as needed");
        let written = self.write_known(topic.0, log_time, &data);
        self.buf = data;
        written?;
        self.truth_blocks += 1;
        Ok(())
    }

    /// A keyphasor event on `/daq/keyphasor/<shaft>` ([`KEYPHASOR`]).
    pub fn write_keyphasor(
        &mut self,
        shaft: &str,
        t: f64,
        revolution: u64,
        speed_rpm: f64,
    ) -> Result<(), RecordError> {
        let value = serde_json::json!({
            "time": t, "shaft": shaft, "revolution": revolution, "speed_rpm": speed_rpm,
        });
        let topic = format!("/daq/keyphasor/{shaft}");
        self.write_json(&topic, KEYPHASOR.name, KEYPHASOR.json, t, &value)
    }

    /// A [`FOXGLOVE_LOG`] message on `topic` at time `t` (s since the run
    /// start), from process `name`; its `timestamp` is its log time
    /// (`start_time_ns + t`), so Foxglove's Log panel places it on the
    /// recording's timeline.
    pub fn write_log(
        &mut self,
        topic: &str,
        t: f64,
        level: LogLevel,
        name: &str,
        message: &str,
    ) -> Result<(), RecordError> {
        let ns = self.time_ns(t)?;
        let value = serde_json::json!({
            "timestamp": {"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000},
            "level": level as u8, "message": message, "name": name,
            "file": "", "line": 0,
        });
        self.write_json(topic, FOXGLOVE_LOG.name, FOXGLOVE_LOG.json, t, &value)
    }

    /// Closes the open chunk and flushes the file now.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        let r = self.writer()?.flush();
        self.check(r)?;
        self.flushes += 1;
        Ok(())
    }

    /// Closes the last chunk, writes the summary section and footer, flushes
    /// and syncs the file. Errors are returned, never swallowed.
    pub fn finish(mut self) -> Result<RecordSummary, RecordError> {
        let mut writer = self.writer.take().ok_or_else(|| finished(&self.path))?;
        let summary = writer.finish().map_err(|e| mcap_error(&self.path, e))?;
        let io = |source| RecordError::Io {
            path: self.path.clone(),
            source,
        };
        let file = writer
            .into_inner()
            .into_inner()
            .map_err(|e| io(e.into_error()))?;
        file.sync_all().map_err(io)?;
        let bytes = file.metadata().map_err(io)?.len();
        let stats = summary.stats.unwrap_or_default();
        Ok(RecordSummary {
            path: self.path.clone(),
            messages: stats.message_count,
            waveform_blocks: self.waveform_blocks,
            samples: self.samples,
            json_messages: self.json_messages,
            truth_blocks: self.truth_blocks,
            chunks: stats.chunk_count,
            metadata: stats.metadata_count,
            attachments: stats.attachment_count,
            flushes: self.flushes,
            bytes,
        })
    }

    fn write_json_unflushed(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_json: &str,
        t: f64,
        value: &(impl serde::Serialize + ?Sized),
    ) -> Result<(), RecordError> {
        // serialized into the recorder's buffer: no allocation per message
        let mut data = std::mem::take(&mut self.buf);
        data.clear();
        let written = match serde_json::to_writer(&mut data, value) {
            Ok(()) => self.write_raw(topic, schema_name, schema_json, t, &data),
            Err(e) => Err(self.invalid(format!("{topic}: {e}"))),
        };
        self.buf = data;
        written
    }

    fn write_raw(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_json: &str,
        t: f64,
        data: &[u8],
    ) -> Result<(), RecordError> {
        let log_time = self.time_ns(t)?;
        let i = match self.json_topics.get(topic) {
            Some(&i) => i,
            None => {
                self.register_json(topic, schema_name, schema_json, &BTreeMap::new())?;
                self.topics.len() - 1
            }
        };
        let entry = &self.topics[i];
        if entry.schema_name != schema_name {
            return Err(self.invalid(format!(
                "{topic} has schema {}, not {schema_name}",
                entry.schema_name
            )));
        }
        self.write_json_known(i, log_time, data)
    }

    /// [`write_known`](Self::write_known), counted as a JSON message.
    fn write_json_known(
        &mut self,
        i: usize,
        log_time: u64,
        data: &[u8],
    ) -> Result<(), RecordError> {
        self.write_known(i, log_time, data)?;
        self.json_messages += 1;
        Ok(())
    }

    /// Writes `data` on topic entry `i` (JSON or truth) at `log_time`.
    fn write_known(&mut self, i: usize, log_time: u64, data: &[u8]) -> Result<(), RecordError> {
        let path = &self.path;
        let entry = &mut self.topics[i];
        let header = mcap::records::MessageHeader {
            channel_id: entry.mcap_id,
            sequence: entry.sequence,
            log_time,
            publish_time: log_time,
        };
        entry.sequence = entry.sequence.wrapping_add(1);
        let r = self
            .writer
            .as_mut()
            .ok_or_else(|| finished(path))?
            .write_to_known_channel(&header, data);
        self.check(r)
    }

    fn register_json(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_json: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        if topic.is_empty() {
            return Err(self.invalid("empty topic".into()));
        }
        if let Err(e) = serde_json::from_str::<serde_json::Value>(schema_json) {
            return Err(self.invalid(format!("{topic}: schema {schema_name} is not JSON: {e}")));
        }
        let r = self
            .writer()?
            .add_schema(schema_name, "jsonschema", schema_json.as_bytes());
        let schema = self.check(r)?;
        let r = self.writer()?.add_channel(schema, topic, "json", metadata);
        let mcap_id = self.check(r)?;
        self.json_topics.insert(topic.to_owned(), self.topics.len());
        self.topics.push(JsonTopic {
            mcap_id,
            sequence: 0,
            schema_name: schema_name.to_owned(),
        });
        Ok(())
    }

    /// Before a write at acquisition time `t`: if `t` is a flush interval
    /// past the last flush, closes the chunk and flushes what was written so
    /// far (so with channels written in time order, all data before `t`).
    fn maybe_flush(&mut self, t: f64) -> Result<(), RecordError> {
        if !t.is_finite() {
            return Ok(()); // the write itself reports it
        }
        match self.last_flush {
            None => self.last_flush = Some(t),
            Some(last) if t >= last + self.options.flush_interval_s => {
                self.flush()?;
                self.last_flush = Some(t);
                self.flushed_until = Some(t);
            }
            Some(_) => {}
        }
        Ok(())
    }

    /// `start_time_ns + t`, rounded to the ns.
    fn time_ns(&self, t: f64) -> Result<u64, RecordError> {
        let ns = (t * 1e9).round();
        if ns.is_finite()
            && ns.abs() < 9e18
            && let Some(v) = self.options.start_time_ns.checked_add_signed(ns as i64)
        {
            return Ok(v);
        }
        Err(self.invalid(format!("time {t} s out of range")))
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, RecordError> {
        self.writer.as_mut().ok_or_else(|| finished(&self.path))
    }

    fn check<T>(&self, r: mcap::McapResult<T>) -> Result<T, RecordError> {
        r.map_err(|e| mcap_error(&self.path, e))
    }

    fn invalid(&self, message: String) -> RecordError {
        RecordError::Invalid {
            path: self.path.clone(),
            message,
        }
    }
}

impl Drop for Recorder {
    /// Finishes an unfinished file, ignoring errors (never panics): callers
    /// who care call [`Recorder::finish`].
    fn drop(&mut self) {
        if let Some(mut w) = self.writer.take() {
            let _ = w.finish();
            let _ = w.into_inner().flush();
        }
    }
}

fn mcap_error(path: &Path, e: mcap::McapError) -> RecordError {
    match e {
        mcap::McapError::Io(source) => RecordError::Io {
            path: path.to_owned(),
            source,
        },
        e => RecordError::Mcap {
            path: path.to_owned(),
            message: e.to_string(),
        },
    }
}

fn finished(path: &Path) -> RecordError {
    RecordError::Invalid {
        path: path.to_owned(),
        message: "recorder already finished".into(),
    }
}

/// The samples of one block as given to the recorder.
#[derive(Clone, Copy)]
enum Codes<'a> {
    Int(&'a [i32]),
    Float(&'a [f64]),
}

impl Codes<'_> {
    fn len(&self) -> usize {
        match self {
            Codes::Int(c) => c.len(),
            Codes::Float(v) => v.len(),
        }
    }
}

/// Appends `codes` little-endian; `Err(i)` for the first code out of range
/// (or, for f32le, not exactly representable).
fn pack_codes(format: SampleFormat, codes: &[i32], out: &mut Vec<u8>) -> Result<(), usize> {
    out.reserve(codes.len() * format.width());
    for (i, &c) in codes.iter().enumerate() {
        match format {
            SampleFormat::S16Le => {
                let c = i16::try_from(c).map_err(|_| i)?;
                out.extend_from_slice(&c.to_le_bytes());
            }
            SampleFormat::S32Le => out.extend_from_slice(&c.to_le_bytes()),
            SampleFormat::F32Le => {
                let f = c as f32;
                if f as i32 != c {
                    return Err(i);
                }
                out.extend_from_slice(&f.to_le_bytes());
            }
            SampleFormat::F64Le => out.extend_from_slice(&(c as f64).to_le_bytes()),
        }
    }
    Ok(())
}

/// Appends samples given as numbers; `Err(i)` for the first one that is not
/// finite or not exact in `format`.
fn pack_values(format: SampleFormat, v: &[f64], out: &mut Vec<u8>) -> Result<(), usize> {
    out.reserve(v.len() * format.width());
    for (i, &x) in v.iter().enumerate() {
        if !x.is_finite() {
            return Err(i);
        }
        match format {
            SampleFormat::S16Le | SampleFormat::S32Le => {
                let lim = if format == SampleFormat::S16Le {
                    32768.0
                } else {
                    2147483648.0
                };
                if x.fract() != 0.0 || x < -lim || x >= lim {
                    return Err(i);
                }
                if format == SampleFormat::S16Le {
                    out.extend_from_slice(&(x as i16).to_le_bytes());
                } else {
                    out.extend_from_slice(&(x as i32).to_le_bytes());
                }
            }
            SampleFormat::F32Le => {
                let f = x as f32;
                if f as f64 != x {
                    return Err(i);
                }
                out.extend_from_slice(&f.to_le_bytes());
            }
            SampleFormat::F64Le => out.extend_from_slice(&x.to_le_bytes()),
        }
    }
    Ok(())
}

/// The `/overall` message of a block (see `schemas/overall.json`).
fn overall_json<T: Copy + Into<f64>>(
    block: &WaveformBlock,
    t0: f64,
    dt: f64,
    codes: &[T],
) -> serde_json::Value {
    let n = codes.len() as f64;
    let (mut sum, mut lo, mut hi) = (0.0, f64::INFINITY, f64::NEG_INFINITY);
    for &c in codes {
        let c: f64 = c.into();
        sum += c;
        lo = lo.min(c);
        hi = hi.max(c);
    }
    let mean_code = sum / n;
    let var = codes
        .iter()
        .map(|&c| (c.into() - mean_code).powi(2))
        .sum::<f64>()
        / n;
    let value = |c: f64| block.offset + block.scale * c;
    let (a, b) = (value(lo), value(hi));
    serde_json::json!({
        "t0": t0,
        "duration": n * dt,
        "channel": block.channel,
        "unit": block.unit,
        "count": codes.len(),
        "mean": value(mean_code),
        "rms": block.scale.abs() * var.sqrt(),
        "peak_to_peak": (b - a).abs(),
        "min": a.min(b),
        "max": a.max(b),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn record_pack_and_overall() {
        let mut out = Vec::new();
        pack_codes(SampleFormat::S16Le, &[1, -2], &mut out).unwrap();
        assert_eq!(out, [1, 0, 0xfe, 0xff]);
        assert_eq!(
            pack_codes(SampleFormat::S16Le, &[0, 40000], &mut out),
            Err(1)
        );
        let block = WaveformBlock {
            scale: -2.0,
            offset: 1.0,
            ..Default::default()
        };
        let v = overall_json(&block, 0.0, 0.5, &[1, -1, 1, -1]);
        assert_eq!(v["mean"], 1.0);
        assert_eq!(v["rms"], 2.0);
        assert_eq!(v["peak_to_peak"], 4.0);
        assert_eq!(v["min"], -1.0);
        assert_eq!(v["duration"], 2.0);
    }

    #[test]
    fn record_pack_float_formats() {
        let mut out = Vec::new();
        pack_values(SampleFormat::F32Le, &[1.5, -0.25], &mut out).unwrap();
        assert_eq!(out, [0, 0, 0xc0, 0x3f, 0, 0, 0x80, 0xbe]);
        out.clear();
        pack_values(SampleFormat::F64Le, &[0.1], &mut out).unwrap();
        assert_eq!(out, 0.1f64.to_le_bytes());
        assert_eq!(
            pack_values(SampleFormat::F32Le, &[0.5, 0.1], &mut out),
            Err(1)
        );
        assert_eq!(
            pack_values(SampleFormat::F64Le, &[f64::NAN], &mut out),
            Err(0)
        );
        assert_eq!(
            pack_values(SampleFormat::S16Le, &[3.0, 2.5], &mut out),
            Err(1)
        );
        assert_eq!(
            pack_values(SampleFormat::S16Le, &[-32768.0, 32768.0], &mut out),
            Err(1)
        );
        assert_eq!(
            pack_codes(SampleFormat::F32Le, &[16_777_217], &mut out),
            Err(0)
        );
    }

    #[test]
    fn record_schemas_are_json_and_truth_says_so() {
        for s in [KEYPHASOR, OVERALL, PREVIEW, TRUTH_PREVIEW, FOXGLOVE_LOG] {
            let v: serde_json::Value = serde_json::from_str(s.json).unwrap();
            assert_eq!(v["title"], s.name);
        }
        assert!(TRUTH_PROTO.contains("SIMULATION GROUND TRUTH, NOT MEASURED"));
        assert!(
            TRUTH_PREVIEW
                .json
                .contains("SIMULATION GROUND TRUTH, NOT MEASURED")
        );
    }

    #[test]
    fn record_options_are_checked() {
        let dir = std::env::temp_dir().join(format!("rotordaq_rec_opt_{}", std::process::id()));
        for o in [
            RecorderOptions::new().flush_interval(0.0),
            RecorderOptions::new().compression_level(0),
            RecorderOptions::new().chunk_size(0),
        ] {
            match Recorder::create(&dir, o) {
                Err(RecordError::Invalid { path, .. }) => assert_eq!(path, dir),
                Err(e) => panic!("{e}"),
                Ok(_) => panic!("accepted"),
            }
        }
    }
}
