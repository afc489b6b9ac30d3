//! LabVIEW TDMS reader.
//!
//! [`TdmsFile::open`] scans only the segment lead-ins and metadata (never
//! the raw data) and keeps one small index entry per segment per channel;
//! [`TdmsFile::read`] then seeks straight to the bytes of the requested
//! values, so reading a multi-GB file needs memory for one block only.
//!
//! Covered: all ToC flags (metadata, new object list, raw data, interleaved,
//! big-endian, DAQmx raw data), versions 4712/4713, object lists carried
//! over from the previous segment, raw data indexes `0x00000000` (same as
//! before) and `0xFFFFFFFF` (no data), chunk repetition, integer/float/
//! boolean channel data, string and timestamp properties, DAQmx
//! format-changing and digital-line scalers with several raw buffers, and
//! the NI scaling properties listed in `scaling`. A final segment that
//! LabVIEW never finished (next-segment offset `0xFFFFFFFFFFFFFFFF` or past
//! the end of the file) yields its whole chunks and a warning.
//!
//! Values come out as `f64` in engineering units (after scaling); 64-bit
//! integers beyond ±2^53 are rounded to the nearest `f64`.

mod scaling;
mod segment;
mod value;

pub use value::{DataType, Properties, PropertyValue, Timestamp};

use super::source::{ImportError, SampleSource, SourceChannel};
use segment::{Run, Stream};
use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

/// Largest block of raw bytes read at once (bounds memory per read).
const MAX_BLOCK_BYTES: u64 = 4 << 20;

/// A TDMS group.
#[derive(Clone, Debug)]
pub struct Group {
    /// Group name.
    pub name: String,
    /// Group properties (empty if the file has no group object).
    pub properties: Properties,
}

/// A TDMS channel: its metadata and where its values are.
#[derive(Debug)]
pub struct Channel {
    /// Group name.
    pub group: String,
    /// Channel name.
    pub name: String,
    /// TDMS object path, e.g. `/'Measured'/'Accel X'`.
    pub path: String,
    /// Stored data type ([`DataType::Void`] if the channel never had data).
    pub data_type: DataType,
    /// Number of values (whole chunks present in the file).
    pub len: u64,
    /// Channel properties (`wf_increment`, `unit_string`, `NI_Scale[..]`, ...).
    pub properties: Properties,
    runs: Vec<Run>,
    scaling: Result<Option<scaling::Scaling>, String>,
}

impl Channel {
    /// Whether [`TdmsFile::read`] can return this channel's values (numeric,
    /// boolean or DAQmx data).
    pub fn is_numeric(&self) -> bool {
        self.data_type.is_numeric() || self.data_type == DataType::DaqmxRaw
    }

    /// Whether NI scaling applies to this channel's values.
    pub fn is_scaled(&self) -> bool {
        matches!(self.scaling, Ok(Some(_)))
    }
}

/// Bytes read most recently, so that interleaved channels read in turn over
/// the same rows share one read.
#[derive(Default)]
struct Window {
    offset: u64,
    bytes: Vec<u8>,
}

impl Window {
    /// Bytes `lo..lo + len`; on a miss reads `span_lo..span_lo + span_len`
    /// (which contains them: the whole rows).
    fn get(
        &mut self,
        file: &File,
        path: &Path,
        (lo, len): (u64, usize),
        (span_lo, span_len): (u64, usize),
    ) -> Result<&[u8], ImportError> {
        let inside = lo >= self.offset
            && lo + len as u64 <= self.offset + self.bytes.len() as u64
            && !self.bytes.is_empty();
        if !inside {
            self.bytes.resize(span_len, 0);
            self.offset = span_lo;
            if let Err(source) = file.read_exact_at(&mut self.bytes, span_lo) {
                self.bytes.clear();
                return Err(ImportError::Io {
                    path: path.to_path_buf(),
                    source,
                });
            }
        }
        let s = (lo - self.offset) as usize;
        Ok(&self.bytes[s..s + len])
    }
}

/// An open TDMS file.
pub struct TdmsFile {
    path: PathBuf,
    file: File,
    version: u32,
    segments: usize,
    properties: Properties,
    groups: Vec<Group>,
    channels: Vec<Channel>,
    warnings: Vec<String>,
    window: Window,
}

impl TdmsFile {
    /// Opens `path` and indexes it from the segment metadata.
    pub fn open(path: impl AsRef<Path>) -> Result<TdmsFile, ImportError> {
        let path = path.as_ref().to_path_buf();
        let file = File::open(&path).map_err(|source| ImportError::Io {
            path: path.clone(),
            source,
        })?;
        let scan = segment::scan(&file, &path)?;
        let mut properties = Properties::default();
        let mut groups: Vec<Group> = Vec::new();
        let mut channels = Vec::new();
        for o in &scan.objects {
            match (&o.group, &o.channel) {
                (None, _) => properties = o.properties.clone(),
                (Some(g), None) => match groups.iter_mut().find(|x| x.name == *g) {
                    Some(x) => x.properties = o.properties.clone(),
                    None => groups.push(Group {
                        name: g.clone(),
                        properties: o.properties.clone(),
                    }),
                },
                (Some(g), Some(_)) => {
                    if !groups.iter().any(|x| x.name == *g) {
                        groups.push(Group {
                            name: g.clone(),
                            properties: Properties::default(),
                        });
                    }
                }
            }
        }
        for o in scan.objects {
            let (Some(group), Some(name)) = (o.group, o.channel) else {
                continue;
            };
            let gp = groups
                .iter()
                .find(|g| g.name == group)
                .map(|g| &g.properties);
            let scaling = scaling::find(&o.properties, gp, Some(&properties));
            channels.push(Channel {
                group,
                name,
                path: o.path,
                data_type: o.data_type.unwrap_or(DataType::Void),
                len: o.len,
                properties: o.properties,
                runs: o.runs,
                scaling,
            });
        }
        Ok(TdmsFile {
            path,
            file,
            version: scan.version,
            segments: scan.segments,
            properties,
            groups,
            channels,
            warnings: scan.warnings,
            window: Window::default(),
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// TDMS version of the first segment (4712 or 4713).
    pub fn version(&self) -> u32 {
        self.version
    }

    /// Number of segments.
    pub fn segments(&self) -> usize {
        self.segments
    }

    /// File (root object) properties.
    pub fn properties(&self) -> &Properties {
        &self.properties
    }

    /// Groups in file order.
    pub fn groups(&self) -> &[Group] {
        &self.groups
    }

    /// Channels in file order; [`TdmsFile::read`] takes an index into this.
    pub fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// Index of channel `name` in group `group`.
    pub fn channel_index(&self, group: &str, name: &str) -> Option<usize> {
        self.channels
            .iter()
            .position(|c| c.group == group && c.name == name)
    }

    /// What the scan found questionable but readable (unfinished final
    /// segment, partial chunks, unknown version numbers).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Reads values `start..start + out.len()` of channel `channel` (scaled),
    /// returns how many were read (fewer at the end of the channel).
    pub fn read(
        &mut self,
        channel: usize,
        start: u64,
        out: &mut [f64],
    ) -> Result<usize, ImportError> {
        let TdmsFile {
            path,
            file,
            channels,
            window,
            ..
        } = self;
        let Some(ch) = channels.get(channel) else {
            return Err(ImportError::Other {
                path: path.clone(),
                message: format!(
                    "channel index {channel} out of range ({} channels)",
                    channels.len()
                ),
            });
        };
        let at = || format!("channel `{}`", ch.path);
        let fail = |message: String| ImportError::Format {
            path: path.clone(),
            at: at(),
            message,
        };
        if !ch.is_numeric() && ch.len > 0 {
            return Err(fail(format!(
                "{} data cannot be read as numbers",
                ch.data_type
            )));
        }
        let scaling = ch.scaling.as_ref().map_err(|m| fail(m.clone()))?;
        // DAQmx raw data without NI scaling: the values of its one scaler
        // (npTDMS's `raw_data`); with several scalers nothing says which.
        let mut unscaled = None;
        if scaling.is_none() && ch.data_type == DataType::DaqmxRaw && ch.len > 0 {
            match ch.runs.first().map(|r| &r.streams[..]) {
                Some([s]) => unscaled = s.scale_id,
                _ => {
                    return Err(fail(
                        "DAQmx raw data with several scalers but no NI scaling properties \
                         (NI_Number_Of_Scales) to say which gives the values"
                            .into(),
                    ));
                }
            }
        }
        if start >= ch.len {
            return Ok(0);
        }
        let n = (out.len() as u64).min(ch.len - start) as usize;
        let mut done = 0usize;
        let mut r = ch.runs.partition_point(|r| r.first + r.count <= start);
        while done < n {
            let Some(run) = ch.runs.get(r) else { break };
            let pos = start + done as u64 - run.first;
            if pos >= run.count {
                r += 1;
                continue;
            }
            let (chunk, within) = (pos / run.per_chunk, pos % run.per_chunk);
            let stride = run
                .streams
                .iter()
                .map(|s| s.stride)
                .max()
                .unwrap_or(1)
                .max(1);
            let cap = (MAX_BLOCK_BYTES / stride).max(1);
            let take = ((n - done) as u64).min(run.per_chunk - within).min(cap) as usize;
            let dst = &mut out[done..done + take];
            let mut fetch = |sid: Option<u32>, dst: &mut [f64]| -> Result<(), String> {
                let s = run
                    .streams
                    .iter()
                    .find(|s| s.scale_id == sid)
                    .ok_or_else(|| match sid {
                        None => "NI scaling takes the raw data as input, but DAQmx raw data has only scaler data".to_string(),
                        Some(id) => format!("NI scaling refers to DAQmx scaler {id}, which the channel does not have"),
                    })?;
                decode_stream(file, path, window, run, s, chunk, within, dst)
            };
            match scaling {
                None => fetch(unscaled, dst).map_err(fail)?,
                Some(sc) => sc.eval(&mut fetch, dst).map_err(fail)?,
            }
            done += take;
        }
        Ok(done)
    }
}

/// Decodes `dst.len()` values of one stream starting at value `within` of
/// chunk `chunk` of `run`.
#[allow(clippy::too_many_arguments)]
fn decode_stream(
    file: &File,
    path: &Path,
    window: &mut Window,
    run: &Run,
    s: &Stream,
    chunk: u64,
    within: u64,
    dst: &mut [f64],
) -> Result<(), String> {
    let Some(width) = s.data_type.size().filter(|_| s.data_type.is_numeric()) else {
        return Err(format!("{} values cannot be read as numbers", s.data_type));
    };
    let lo = run.data_start + chunk * run.chunk_bytes + s.offset + within * s.stride;
    let len = (dst.len() - 1) * s.stride as usize + width;
    let rows = (
        lo - s.in_row,
        dst.len() * s.stride.max(width as u64) as usize,
    );
    let bytes = window
        .get(file, path, (lo, len), rows)
        .map_err(|e| e.to_string())?;
    decode(s.data_type, run.big_endian, bytes, s.stride as usize, dst);
    if let Some(b) = s.bit {
        for x in dst.iter_mut() {
            *x = ((*x as i64 >> b) & 1) as f64;
        }
    }
    Ok(())
}

/// Converts values `stride` bytes apart to `f64`.
fn decode(t: DataType, big_endian: bool, bytes: &[u8], stride: usize, dst: &mut [f64]) {
    // Direct (inlined) conversions in both byte orders; `bytes` holds
    // `dst.len()` rows, the last one only `$w` bytes long.
    macro_rules! run {
        ($ty:ty, $w:expr) => {{
            if big_endian {
                run!(@ $ty, $w, from_be_bytes)
            } else {
                run!(@ $ty, $w, from_le_bytes)
            }
        }};
        (@ $ty:ty, $w:expr, $conv:ident) => {{
            if stride == $w {
                for (o, c) in dst.iter_mut().zip(bytes.chunks_exact($w)) {
                    if let Some(a) = c.first_chunk::<$w>() {
                        *o = <$ty>::$conv(*a) as f64;
                    }
                }
            } else if let Some((last, body)) = dst.split_last_mut() {
                // Full rows through `chunks_exact` (no per-row length
                // logic), then the final, shorter one.
                for (o, c) in body.iter_mut().zip(bytes.chunks_exact(stride)) {
                    if let Some(a) = c.first_chunk::<$w>() {
                        *o = <$ty>::$conv(*a) as f64;
                    }
                }
                if let Some(a) = bytes[body.len() * stride..].first_chunk::<$w>() {
                    *last = <$ty>::$conv(*a) as f64;
                }
            }
        }};
    }
    match t {
        DataType::I8 => run!(i8, 1),
        DataType::U8 => run!(u8, 1),
        DataType::Bool => {
            for (i, o) in dst.iter_mut().enumerate() {
                *o = if bytes[i * stride] != 0 { 1.0 } else { 0.0 };
            }
        }
        DataType::I16 => run!(i16, 2),
        DataType::U16 => run!(u16, 2),
        DataType::I32 => run!(i32, 4),
        DataType::U32 => run!(u32, 4),
        DataType::I64 => run!(i64, 8),
        DataType::U64 => run!(u64, 8),
        DataType::F32 => run!(f32, 4),
        DataType::F64 => run!(f64, 8),
        _ => {}
    }
}

/// [`TdmsFile`] as a [`SampleSource`].
struct TdmsSource {
    file: TdmsFile,
    ids: Vec<usize>,
    channels: Vec<SourceChannel>,
    cursors: Vec<u64>,
}

impl SampleSource for TdmsSource {
    fn channels(&self) -> &[SourceChannel] {
        &self.channels
    }

    fn read_next(
        &mut self,
        index: usize,
        max: usize,
        out: &mut Vec<f64>,
    ) -> Result<(), ImportError> {
        let (Some(&id), Some(cursor)) = (self.ids.get(index), self.cursors.get_mut(index)) else {
            return Err(ImportError::Other {
                path: self.file.path.clone(),
                message: format!(
                    "channel index {index} out of range ({} channels)",
                    self.ids.len()
                ),
            });
        };
        let left = self.file.channels[id].len.saturating_sub(*cursor);
        let n = (max as u64).min(left) as usize;
        let old = out.len();
        out.resize(old + n, 0.0);
        let got = self.file.read(id, *cursor, &mut out[old..])?;
        out.truncate(old + got);
        *cursor += got as u64;
        Ok(())
    }
}

/// Describes a channel for the importer: `group/channel`, `unit_string`,
/// 1/`wf_increment`, `wf_start_time`, all properties as text.
fn source_channel(c: &Channel) -> SourceChannel {
    let p = &c.properties;
    SourceChannel {
        name: format!("{}/{}", c.group, c.name),
        unit: p
            .get("unit_string")
            .map(|v| v.to_string())
            .filter(|u| !u.is_empty()),
        sample_rate_hz: p
            .get("wf_increment")
            .and_then(PropertyValue::as_f64)
            .filter(|dt| dt.is_finite() && *dt > 0.0)
            .map(|dt| 1.0 / dt),
        start_time: p.get("wf_start_time").map(|v| v.to_string()),
        samples: Some(c.len),
        properties: p
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect(),
    }
}

/// Opens a TDMS file as a [`SampleSource`] (one channel per TDMS channel
/// that holds numeric data, named `group/channel`). Warnings (unfinished
/// final segment, skipped string or timestamp channels) go to stderr.
pub fn open_source(path: &Path) -> Result<Box<dyn SampleSource>, ImportError> {
    let file = TdmsFile::open(path)?;
    for w in file.warnings() {
        eprintln!("warning: {}: {w}", path.display());
    }
    let mut ids = Vec::new();
    let mut channels = Vec::new();
    for (i, c) in file.channels().iter().enumerate() {
        if c.len == 0 {
            continue;
        }
        if !c.is_numeric() {
            eprintln!(
                "warning: {}: channel `{}` holds {} data, not numbers; skipped",
                path.display(),
                c.path,
                c.data_type
            );
            continue;
        }
        ids.push(i);
        channels.push(source_channel(c));
    }
    Ok(Box::new(TdmsSource {
        cursors: vec![0; ids.len()],
        file,
        ids,
        channels,
    }))
}
