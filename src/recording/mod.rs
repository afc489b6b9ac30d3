//! One view of any rotordaq MCAP log, simulated or imported: its topics,
//! waveform channels, metadata and attachments, and the waveforms decoded to
//! engineering units.
//!
//! The file is scanned linearly record by record (chunks decompressed as
//! they come), so a file cut short by a crash, without footer or summary, is
//! read as far as it is whole and the rest is reported as a warning.

use crate::record::WaveformBlock;
use mcap::records::Record;
use prost::Message;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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
    /// Sample format ("s16le", "s32le").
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
    /// JSON messages by topic: (log time s, value).
    pub json: BTreeMap<String, Vec<(f64, serde_json::Value)>>,
    blocks: BTreeMap<String, Vec<WaveformBlock>>,
}

fn ns_to_s(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

impl Recording {
    /// Reads a log.
    pub fn open(path: &Path) -> Result<Self, RecordingError> {
        let buf = std::fs::read(path).map_err(|source| RecordingError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        if buf.len() < 8 || &buf[..8] != mcap::MAGIC {
            return Err(RecordingError::NotMcap {
                path: path.to_path_buf(),
            });
        }
        let mut rec = Recording {
            path: path.to_path_buf(),
            bytes: buf.len() as u64,
            ..Default::default()
        };
        let mut schemas: BTreeMap<u16, (String, String)> = BTreeMap::new();
        let mut channels: BTreeMap<u16, usize> = BTreeMap::new();
        let opts = mcap::read::Options::IgnoreEndMagic.into();
        let reader = match mcap::read::LinearReader::new_with_options(&buf, opts) {
            Ok(r) => r,
            Err(_) => {
                return Err(RecordingError::NotMcap {
                    path: path.to_path_buf(),
                });
            }
        };
        let mut saw_footer = false;
        for item in reader {
            match item {
                Ok(Record::Chunk { header, data }) => {
                    let inner = match mcap::read::ChunkReader::new(header, &data) {
                        Ok(r) => r,
                        Err(e) => {
                            rec.warnings.push(format!("damaged chunk skipped: {e}"));
                            continue;
                        }
                    };
                    for r in inner {
                        match r {
                            Ok(r) => rec.take(r, &mut schemas, &mut channels)?,
                            Err(e) => {
                                rec.warnings
                                    .push(format!("damaged record inside a chunk: {e}"));
                                break;
                            }
                        }
                    }
                }
                Ok(Record::Footer(_)) => saw_footer = true,
                Ok(r) => rec.take(r, &mut schemas, &mut channels)?,
                Err(e) => {
                    rec.warnings.push(format!(
                        "the file ends or is damaged after the data read so far ({e}); recovered what precedes it"
                    ));
                    break;
                }
            }
        }
        if !saw_footer && rec.warnings.is_empty() {
            rec.warnings.push(
                "no footer: the file was not finished (the recording process stopped early)".into(),
            );
        }
        for w in &mut rec.waveforms {
            if let Some(b) = rec.blocks.get(&w.topic) {
                w.blocks = b.len() as u64;
            }
        }
        Ok(rec)
    }

    fn take(
        &mut self,
        r: Record<'_>,
        schemas: &mut BTreeMap<u16, (String, String)>,
        channels: &mut BTreeMap<u16, usize>,
    ) -> Result<(), RecordingError> {
        match r {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, (header.name.clone(), header.encoding.clone()));
            }
            Record::Channel(c) => {
                // the summary section repeats every channel
                if channels.contains_key(&c.id) {
                    return Ok(());
                }
                let schema = schemas
                    .get(&c.schema_id)
                    .map(|s| s.0.clone())
                    .unwrap_or_default();
                channels.insert(c.id, self.topics.len());
                self.topics.push(Topic {
                    topic: c.topic.clone(),
                    schema,
                    encoding: c.message_encoding.clone(),
                    messages: 0,
                    first_time: f64::NAN,
                    last_time: f64::NAN,
                });
            }
            Record::Message { header, data } => {
                let Some(&ti) = channels.get(&header.channel_id) else {
                    self.warnings
                        .push(format!("message on unknown channel {}", header.channel_id));
                    return Ok(());
                };
                let t = ns_to_s(header.log_time);
                let topic = &mut self.topics[ti];
                topic.messages += 1;
                if topic.first_time.is_nan() {
                    topic.first_time = t;
                }
                topic.last_time = t;
                if topic.schema == crate::record::WAVEFORM_SCHEMA_NAME {
                    let name = topic.topic.clone();
                    let block = WaveformBlock::decode(&data[..]).map_err(|e| {
                        RecordingError::BadMessage {
                            path: self.path.clone(),
                            topic: name.clone(),
                            log_time: header.log_time,
                            message: e.to_string(),
                        }
                    })?;
                    let n = block.decode_codes().map(|c| c.len()).ok_or_else(|| {
                        RecordingError::BadMessage {
                            path: self.path.clone(),
                            topic: name.clone(),
                            log_time: header.log_time,
                            message: format!(
                                "codes of {} bytes do not fit format `{}`",
                                block.codes.len(),
                                block.format
                            ),
                        }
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
                                .map(|t| t.seconds as f64 + t.nanos as f64 * 1e-9)
                                .unwrap_or(t),
                        }),
                    }
                    self.blocks.entry(name).or_default().push(block);
                } else if topic.encoding == "json" {
                    let name = topic.topic.clone();
                    match serde_json::from_slice(&data) {
                        Ok(v) => self.json.entry(name).or_default().push((t, v)),
                        Err(e) => self.warnings.push(format!("{name}: bad JSON message: {e}")),
                    }
                }
            }
            Record::Metadata(m) => {
                // (metadata records sit in the data section only once)
                self.metadata
                    .insert(m.name.clone(), m.metadata.into_iter().collect());
            }
            Record::Attachment { header, data, .. } => {
                self.attachments.push((
                    header.name.clone(),
                    header.media_type.clone(),
                    data.into_owned(),
                ));
            }
            _ => {}
        }
        Ok(())
    }

    /// A waveform channel by name or topic, decoded to engineering units.
    pub fn waveform(&self, name: &str) -> Result<Waveform, RecordingError> {
        let info = self
            .waveforms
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
            })?;
        let mut values = Vec::with_capacity(info.samples as usize);
        for b in self.blocks.get(&info.topic).into_iter().flatten() {
            values.extend(b.values().unwrap_or_default());
        }
        Ok(Waveform {
            name: info.name.clone(),
            unit: info.unit.clone(),
            t0: info.t_start,
            dt: info.dt,
            values,
        })
    }

    /// (scale, offset) of a waveform channel's codes, from its first block.
    pub fn block_scale(&self, name: &str) -> Option<(f64, f64)> {
        let info = self
            .waveforms
            .iter()
            .find(|w| w.name == name || w.topic == name)?;
        let b = self.blocks.get(&info.topic)?.first()?;
        Some((b.scale, b.offset))
    }

    /// Whether the `run` metadata says the log was simulated.
    pub fn is_simulated(&self) -> Option<bool> {
        self.metadata
            .get("run")?
            .get("simulated")
            .map(|s| s == "true")
    }
}
