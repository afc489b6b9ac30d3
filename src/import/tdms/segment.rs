//! The segment scan: lead-ins and metadata only (raw data is never read),
//! turned into one [`Run`] per segment per channel.
//!
//! Follows NI's "TDMS File Format Internal Structure" and, where that
//! document is silent, what npTDMS 1.13 does (object lists carried over when
//! kTocNewObjList is clear, raw data index reuse per object path, DAQmx
//! buffer layout).

use super::value::{DataType, Properties, PropertyValue, Timestamp};
use crate::import::ImportError;
use std::collections::HashMap;
use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::Path;
use std::rc::Rc;

/// ToC flag: the segment has metadata.
pub const K_TOC_META_DATA: u32 = 1 << 1;
/// ToC flag: the segment has a new object list.
pub const K_TOC_NEW_OBJ_LIST: u32 = 1 << 2;
/// ToC flag: the segment has raw data.
pub const K_TOC_RAW_DATA: u32 = 1 << 3;
/// ToC flag: raw data is interleaved (one row per sample across channels).
pub const K_TOC_INTERLEAVED_DATA: u32 = 1 << 5;
/// ToC flag: numbers in the segment are big-endian.
pub const K_TOC_BIG_ENDIAN: u32 = 1 << 6;
/// ToC flag: the segment holds DAQmx raw data (informational: like npTDMS,
/// the reader goes by each object's raw data index).
#[allow(dead_code)]
pub const K_TOC_DAQMX_RAW_DATA: u32 = 1 << 7;

/// Bytes in a segment lead-in.
pub const LEAD_IN_LEN: u64 = 28;
/// Raw data index: the object has no data in this segment.
const INDEX_NO_DATA: u32 = 0xFFFF_FFFF;
/// Raw data index: same layout as the object's previous raw data index.
const INDEX_SAME_AS_BEFORE: u32 = 0x0000_0000;
/// Raw data index of a DAQmx format-changing scaler (bytes `69 12 00 00`).
const INDEX_DAQMX_FORMAT_CHANGING: u32 = 0x0000_1269;
/// Raw data index of a DAQmx digital-line scaler (bytes `6A 12 00 00`).
const INDEX_DAQMX_DIGITAL_LINE: u32 = 0x0000_126A;

/// One decodable value stream of a channel within a segment: for plain data
/// the channel's values, for DAQmx data one scaler's values.
#[derive(Clone, Debug)]
pub(crate) struct Stream {
    /// `None`: the channel's raw data; `Some(id)`: DAQmx scaler `id` of a
    /// channel of type DAQmx raw data.
    pub scale_id: Option<u32>,
    /// Stored type of each value.
    pub data_type: DataType,
    /// Byte offset of the first value within a chunk.
    pub offset: u64,
    /// Bytes from one value to the next.
    pub stride: u64,
    /// Byte offset of the value within its row (interleaved and DAQmx
    /// data; 0 for contiguous data), so that whole rows can be read once
    /// for all channels.
    pub in_row: u64,
    /// Digital-line scaler: the bit to extract.
    pub bit: Option<u8>,
}

/// One channel's data in one segment: `count` values in whole chunks.
#[derive(Clone, Debug)]
pub(crate) struct Run {
    /// Index of the run's first value within the channel.
    pub first: u64,
    /// Values in the run (`per_chunk` × whole chunks present).
    pub count: u64,
    /// File offset of the segment's raw data.
    pub data_start: u64,
    /// Bytes per chunk (all channels of the segment).
    pub chunk_bytes: u64,
    /// This channel's values per chunk.
    pub per_chunk: u64,
    /// Byte order of the segment.
    pub big_endian: bool,
    /// The value streams (one, except DAQmx channels with several scalers).
    pub streams: Rc<[Stream]>,
}

/// An object (root, group or channel) as accumulated over all segments.
#[derive(Debug)]
pub(crate) struct Object {
    pub path: String,
    pub group: Option<String>,
    pub channel: Option<String>,
    pub properties: Properties,
    pub data_type: Option<DataType>,
    pub scale_ids: Option<Vec<u32>>,
    pub runs: Vec<Run>,
    pub len: u64,
}

/// The result of scanning a file.
pub(crate) struct Scan {
    pub objects: Vec<Object>,
    pub warnings: Vec<String>,
    pub segments: usize,
    pub version: u32,
}

/// A DAQmx scaler from a raw data index.
#[derive(Clone, Debug)]
struct Scaler {
    data_type: DataType,
    buffer: u32,
    /// Byte offset within the raw buffer's row (digital lines: bit offset / 8).
    byte_offset: u32,
    bit: Option<u8>,
    scale_id: u32,
}

/// An object's raw data index.
#[derive(Clone, Debug)]
enum RawIndex {
    Plain {
        data_type: DataType,
        values: u64,
        bytes: u64,
    },
    Daqmx {
        data_type: DataType,
        values: u64,
        scalers: Vec<Scaler>,
        widths: Vec<u32>,
    },
}

impl RawIndex {
    fn data_type(&self) -> DataType {
        match self {
            RawIndex::Plain { data_type, .. } | RawIndex::Daqmx { data_type, .. } => *data_type,
        }
    }
    fn values(&self) -> u64 {
        match self {
            RawIndex::Plain { values, .. } | RawIndex::Daqmx { values, .. } => *values,
        }
    }
}

/// An entry of a segment's object list.
#[derive(Clone, Debug)]
struct SegObj {
    object: usize,
    index: Option<Rc<RawIndex>>,
    has_data: bool,
}

/// Reads numbers from a segment's metadata bytes; running past the end is
/// an error that names the item being read.
struct Cursor<'a> {
    buf: &'a [u8],
    pos: usize,
    big_endian: bool,
    /// File offset of `buf[0]`.
    base: u64,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        match self.pos.checked_add(n) {
            Some(end) if end <= self.buf.len() => {
                let s = &self.buf[self.pos..end];
                self.pos = end;
                Ok(s)
            }
            _ => Err(format!(
                "metadata truncated: {what} at byte {} needs {n} bytes, but the metadata \
                 (raw-data offset) ends at byte {}",
                self.base + self.pos as u64,
                self.base + self.buf.len() as u64
            )),
        }
    }
    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], String> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N, what)?);
        if self.big_endian {
            a.reverse();
        }
        Ok(a)
    }
    fn u8(&mut self, what: &str) -> Result<u8, String> {
        Ok(self.take(1, what)?[0])
    }
    fn u32(&mut self, what: &str) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }
    fn u64(&mut self, what: &str) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.array(what)?))
    }
    fn string(&mut self, what: &str) -> Result<String, String> {
        let n = self.u32(what)? as usize;
        Ok(String::from_utf8_lossy(self.take(n, what)?).into_owned())
    }
    fn byte(&self) -> u64 {
        self.base + self.pos as u64
    }
}

/// Splits an object path (`/`, `/'group'`, `/'group'/'channel'`, with `'`
/// inside names doubled) into group and channel.
pub(crate) fn parse_path(p: &str) -> Result<(Option<String>, Option<String>), String> {
    let bad = || format!("object path `{p}` is not `/`, `/'group'` or `/'group'/'channel'`");
    if p == "/" {
        return Ok((None, None));
    }
    let mut parts = Vec::new();
    let b: Vec<char> = p.chars().collect();
    let mut i = 0;
    while i < b.len() {
        if b[i] != '/' || b.get(i + 1) != Some(&'\'') {
            return Err(bad());
        }
        i += 2;
        let mut name = String::new();
        loop {
            match b.get(i) {
                None => return Err(bad()),
                Some('\'') if b.get(i + 1) == Some(&'\'') => {
                    name.push('\'');
                    i += 2;
                }
                Some('\'') => {
                    i += 1;
                    break;
                }
                Some(&c) => {
                    name.push(c);
                    i += 1;
                }
            }
        }
        parts.push(name);
    }
    match parts.len() {
        1 => Ok((parts.pop(), None)),
        2 => {
            let c = parts.pop();
            Ok((parts.pop(), c))
        }
        _ => Err(bad()),
    }
}

/// Reads one property value of type `code`.
fn read_property(cur: &mut Cursor, name: &str, code: u32) -> Result<PropertyValue, String> {
    let what = &format!("value of property `{name}`");
    let t = DataType::from_code(code).ok_or_else(|| {
        format!("property `{name}` has unknown data type code 0x{code:08X}; expected a TDMS type code (0x01..0x0A, 0x19, 0x1A, 0x20, 0x21, 0x44)")
    })?;
    Ok(match t {
        DataType::I8 => PropertyValue::Int(cur.u8(what)? as i8 as i64),
        DataType::I16 => PropertyValue::Int(i16::from_le_bytes(cur.array(what)?) as i64),
        DataType::I32 => PropertyValue::Int(i32::from_le_bytes(cur.array(what)?) as i64),
        DataType::I64 => PropertyValue::Int(i64::from_le_bytes(cur.array(what)?)),
        DataType::U8 => PropertyValue::UInt(cur.u8(what)? as u64),
        DataType::U16 => PropertyValue::UInt(u16::from_le_bytes(cur.array(what)?) as u64),
        DataType::U32 => PropertyValue::UInt(cur.u32(what)? as u64),
        DataType::U64 => PropertyValue::UInt(cur.u64(what)?),
        DataType::F32 => PropertyValue::Float(f32::from_le_bytes(cur.array(what)?) as f64),
        DataType::F64 => PropertyValue::Float(f64::from_le_bytes(cur.array(what)?)),
        DataType::String => PropertyValue::String(cur.string(what)?),
        DataType::Bool => PropertyValue::Bool(cur.u8(what)? != 0),
        DataType::Timestamp => {
            let (seconds, fractions) = if cur.big_endian {
                (cur.u64(what)? as i64, cur.u64(what)?)
            } else {
                let f = cur.u64(what)?;
                (cur.u64(what)? as i64, f)
            };
            PropertyValue::Timestamp(Timestamp { seconds, fractions })
        }
        other => {
            return Err(format!(
                "property `{name}` has data type {other} (code 0x{code:08X}), which is not supported for properties"
            ));
        }
    })
}

/// Reads a standard raw data index (after its length word).
fn read_plain_index(cur: &mut Cursor, path: &str) -> Result<RawIndex, String> {
    let code = cur.u32("raw data type")?;
    let data_type = DataType::from_code(code).ok_or_else(|| {
        format!(
            "object `{path}`: unknown data type code 0x{code:08X}; expected a TDMS type code \
             (0x01..0x0A integers and floats, 0x19/0x1A floats with unit, 0x20 string, 0x21 boolean, 0x44 timestamp)"
        )
    })?;
    match data_type {
        DataType::Extended => {
            return Err(format!(
                "object `{path}`: 80-bit extended-precision float data (code 0x{code:08X}) is not supported"
            ));
        }
        DataType::DaqmxRaw => {
            return Err(format!(
                "object `{path}`: DAQmx raw data type in a standard raw data index; expected a DAQmx index (69 12 00 00 or 6A 12 00 00)"
            ));
        }
        _ => {}
    }
    let dimension = cur.u32("array dimension")?;
    if dimension != 1 {
        return Err(format!(
            "object `{path}`: array dimension {dimension}; TDMS 2.0 requires 1"
        ));
    }
    let values = cur.u64("number of values")?;
    let bytes = match data_type.size() {
        _ if data_type == DataType::String => cur.u64("string data size")?,
        None if values == 0 => 0,
        None => {
            return Err(format!(
                "object `{path}`: {values} values of type {data_type}; void data must be empty"
            ));
        }
        Some(s) => values.checked_mul(s as u64).ok_or_else(|| {
            format!("object `{path}`: {values} values of {s} bytes overflow a 64-bit size")
        })?,
    };
    Ok(RawIndex::Plain {
        data_type,
        values,
        bytes,
    })
}

/// Reads a DAQmx raw data index (after its `69 12 00 00`/`6A 12 00 00`).
fn read_daqmx_index(cur: &mut Cursor, path: &str, digital: bool) -> Result<RawIndex, String> {
    let code = cur.u32("DAQmx data type")?;
    let data_type = DataType::from_code(code)
        .filter(|t| *t == DataType::DaqmxRaw || t.is_numeric())
        .ok_or_else(|| {
            format!("object `{path}`: DAQmx channel data type code 0x{code:08X} is not DAQmx raw (0xFFFFFFFF) or a numeric type")
        })?;
    let dimension = cur.u32("array dimension")?;
    if dimension != 1 {
        return Err(format!(
            "object `{path}`: array dimension {dimension}; TDMS 2.0 requires 1"
        ));
    }
    let values = cur.u64("DAQmx chunk size")?;
    let n_scalers = cur.u32("DAQmx scaler count")?;
    let mut scalers = Vec::new();
    for _ in 0..n_scalers {
        let code = cur.u32("DAQmx scaler data type")?;
        let buffer = cur.u32("DAQmx raw buffer index")?;
        let offset = cur.u32("DAQmx raw byte offset")?;
        let (bit, byte_offset) = if digital {
            cur.u8("DAQmx sample format bitmap")?;
            (Some((offset % 8) as u8), offset / 8)
        } else {
            cur.u32("DAQmx sample format bitmap")?;
            (None, offset)
        };
        let scale_id = cur.u32("DAQmx scale id")?;
        let st = DataType::from_daqmx_code(code).ok_or_else(|| {
            format!("object `{path}`: unknown DAQmx scaler data type code {code}; expected 0..9 or 0xFFFFFFFF")
        })?;
        scalers.push(Scaler {
            data_type: st,
            buffer,
            byte_offset,
            bit,
            scale_id,
        });
    }
    let n_widths = cur.u32("DAQmx raw data width count")?;
    let mut widths = Vec::new();
    for _ in 0..n_widths {
        widths.push(cur.u32("DAQmx raw data width")?);
    }
    if data_type != DataType::DaqmxRaw && (scalers.len() != 1 || scalers[0].data_type != data_type)
    {
        return Err(format!(
            "object `{path}`: channel of type {data_type} needs exactly one DAQmx scaler of that type, found {}",
            scalers
                .iter()
                .map(|s| s.data_type.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    Ok(RawIndex::Daqmx {
        data_type,
        values,
        scalers,
        widths,
    })
}

fn read_at(file: &File, path: &Path, buf: &mut [u8], at: u64) -> Result<(), ImportError> {
    file.read_exact_at(buf, at)
        .map_err(|source| ImportError::Io {
            path: path.to_path_buf(),
            source,
        })
}

fn hex(bytes: &[u8]) -> String {
    bytes
        .iter()
        .map(|b| format!("{b:02X}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Scans every segment's lead-in and metadata.
pub(crate) fn scan(file: &File, path: &Path) -> Result<Scan, ImportError> {
    let file_len = file
        .metadata()
        .map_err(|source| ImportError::Io {
            path: path.to_path_buf(),
            source,
        })?
        .len();
    let format = |at: String, message: String| ImportError::Format {
        path: path.to_path_buf(),
        at,
        message,
    };
    if file_len == 0 {
        return Err(format(
            "byte 0".into(),
            "empty file; a TDMS file starts with the segment tag `TDSm`".into(),
        ));
    }
    let mut objects: Vec<Object> = Vec::new();
    let mut by_path: HashMap<String, usize> = HashMap::new();
    // The most recent object-list entry of each object (npTDMS's
    // "previous segment objects"), for index reuse across object lists.
    let mut last: Vec<Option<SegObj>> = Vec::new();
    let mut prev_list: Option<Rc<Vec<SegObj>>> = None;
    let mut warnings = Vec::new();
    let mut version = 0;
    let mut pos = 0u64;
    let mut seg_no = 0usize;

    while pos < file_len {
        let at = format!("segment {seg_no} at byte {pos}");
        let avail = file_len - pos;
        let mut lead = [0u8; LEAD_IN_LEN as usize];
        let n = avail.min(LEAD_IN_LEN) as usize;
        read_at(file, path, &mut lead[..n], pos)?;
        let tag_len = n.min(4);
        if lead[..tag_len] != b"TDSm"[..tag_len] {
            let msg = if seg_no == 0 && &lead[..tag_len] == b"TDSh" {
                "this is a TDMS index file (tag `TDSh`); open the .tdms data file instead"
                    .to_string()
            } else if seg_no == 0 {
                format!(
                    "not a TDMS file: starts with {}, expected the segment tag `TDSm` (54 44 53 6D)",
                    hex(&lead[..tag_len])
                )
            } else {
                format!(
                    "expected the segment tag `TDSm` (54 44 53 6D), found {}",
                    hex(&lead[..tag_len])
                )
            };
            return Err(format(at, msg));
        }
        if avail < LEAD_IN_LEN {
            return Err(format(
                at,
                format!("truncated lead-in: {avail} bytes left in the file, a lead-in is 28 bytes"),
            ));
        }
        let toc = u32::from_le_bytes([lead[4], lead[5], lead[6], lead[7]]);
        let be = toc & K_TOC_BIG_ENDIAN != 0;
        let num = |b: &[u8]| -> u64 {
            let mut v = 0u64;
            for (i, &x) in b.iter().enumerate() {
                let sh = if be { b.len() - 1 - i } else { i };
                v |= (x as u64) << (8 * sh);
            }
            v
        };
        let seg_version = num(&lead[8..12]) as u32;
        let next_off = num(&lead[12..20]);
        let raw_off = num(&lead[20..28]);
        if seg_no == 0 {
            version = seg_version;
        }
        if seg_version != 4712 && seg_version != 4713 {
            warnings.push(format!(
                "{at}: unknown TDMS version {seg_version} (expected 4712 or 4713); reading as 4713"
            ));
        }
        let unfinished = next_off == u64::MAX;
        if !unfinished && raw_off > next_off {
            return Err(format(
                at,
                format!("raw-data offset {raw_off} exceeds the next-segment offset {next_off}"),
            ));
        }
        let data_pos = (pos + LEAD_IN_LEN)
            .checked_add(raw_off)
            .filter(|&d| d <= file_len)
            .ok_or_else(|| {
                format(
                    at.clone(),
                    format!(
                        "raw-data offset {raw_off} puts the raw data beyond the end of the file \
                         ({file_len} bytes): metadata truncated or offset corrupt"
                    ),
                )
            })?;
        let next_pos = if unfinished {
            warnings.push(format!(
                "{at}: next-segment offset is 0xFFFFFFFFFFFFFFFF (segment never finalized; the \
                 writer stopped mid-write); reading the whole chunks present"
            ));
            file_len
        } else {
            match (pos + LEAD_IN_LEN).checked_add(next_off) {
                Some(p) if p <= file_len => p,
                _ => {
                    warnings.push(format!(
                        "{at}: next-segment offset {next_off} runs past the end of the file \
                         ({file_len} bytes; the writer stopped mid-write); reading the whole chunks present"
                    ));
                    file_len
                }
            }
        };

        // The object list of this segment.
        let list: Rc<Vec<SegObj>> = if toc & K_TOC_META_DATA == 0 {
            match &prev_list {
                Some(l) => Rc::clone(l),
                None => {
                    return Err(format(
                        at,
                        "kTocMetaData is clear but there is no previous segment to take the object list from".into(),
                    ));
                }
            }
        } else {
            let mut meta = vec![0u8; (data_pos - pos - LEAD_IN_LEN) as usize];
            read_at(file, path, &mut meta, pos + LEAD_IN_LEN)?;
            let mut cur = Cursor {
                buf: &meta,
                pos: 0,
                big_endian: be,
                base: pos + LEAD_IN_LEN,
            };
            let mut list: Vec<SegObj> = match (&prev_list, toc & K_TOC_NEW_OBJ_LIST != 0) {
                (Some(l), false) => l.as_ref().clone(),
                _ => Vec::new(),
            };
            let mut in_list: HashMap<usize, usize> = list
                .iter()
                .enumerate()
                .map(|(i, o)| (o.object, i))
                .collect();
            let fail = |m: String| format(at.clone(), m);
            let n_objects = cur.u32("object count").map_err(fail)?;
            for _ in 0..n_objects {
                let obj_byte = cur.byte();
                let p = cur.string("object path").map_err(fail)?;
                let id = match by_path.get(&p) {
                    Some(&id) => id,
                    None => {
                        let (group, channel) = parse_path(&p)
                            .map_err(|m| fail(format!("object at byte {obj_byte}: {m}")))?;
                        objects.push(Object {
                            path: p.clone(),
                            group,
                            channel,
                            properties: Properties::default(),
                            data_type: None,
                            scale_ids: None,
                            runs: Vec::new(),
                            len: 0,
                        });
                        last.push(None);
                        by_path.insert(p.clone(), objects.len() - 1);
                        objects.len() - 1
                    }
                };
                let header = cur.u32("raw data index").map_err(fail)?;
                let slot = in_list.get(&id).copied();
                let prev = slot.map(|i| list[i].clone()).or_else(|| last[id].clone());
                let entry = match header {
                    INDEX_NO_DATA => SegObj {
                        object: id,
                        index: prev.and_then(|o| o.index),
                        has_data: false,
                    },
                    INDEX_SAME_AS_BEFORE => match prev.and_then(|o| o.index) {
                        Some(index) => SegObj {
                            object: id,
                            index: Some(index),
                            has_data: true,
                        },
                        None => {
                            return Err(fail(format!(
                                "object `{p}`: raw data index 0x00000000 (same as before), but the \
                                 object has no earlier raw data index"
                            )));
                        }
                    },
                    INDEX_DAQMX_FORMAT_CHANGING | INDEX_DAQMX_DIGITAL_LINE => {
                        let ix = read_daqmx_index(&mut cur, &p, header == INDEX_DAQMX_DIGITAL_LINE)
                            .map_err(fail)?;
                        SegObj {
                            object: id,
                            index: Some(Rc::new(ix)),
                            has_data: true,
                        }
                    }
                    _ => {
                        let ix = read_plain_index(&mut cur, &p).map_err(fail)?;
                        SegObj {
                            object: id,
                            index: Some(Rc::new(ix)),
                            has_data: true,
                        }
                    }
                };
                match slot {
                    Some(i) => list[i] = entry,
                    None => {
                        in_list.insert(id, list.len());
                        list.push(entry);
                    }
                }
                let n_props = cur.u32("property count").map_err(fail)?;
                for _ in 0..n_props {
                    let name = cur.string("property name").map_err(fail)?;
                    let code = cur.u32("property data type").map_err(fail)?;
                    let value = read_property(&mut cur, &name, code)
                        .map_err(|m| fail(format!("object `{p}`: {m}")))?;
                    objects[id].properties.set(name, value);
                }
            }
            Rc::new(list)
        };
        for o in list.iter() {
            last[o.object] = Some(o.clone());
        }

        if toc & K_TOC_RAW_DATA != 0 {
            let total = next_pos - data_pos;
            layout(
                &list,
                &mut objects,
                data_pos,
                total,
                be,
                toc,
                &at,
                &mut warnings,
            )
            .map_err(|m| format(at.clone(), m))?;
        }
        prev_list = Some(list);
        pos = next_pos;
        seg_no += 1;
    }
    Ok(Scan {
        objects,
        warnings,
        segments: seg_no,
        version,
    })
}

/// Lays out one segment's raw data and appends a [`Run`] to every channel
/// with data in it.
#[allow(clippy::too_many_arguments)]
fn layout(
    list: &[SegObj],
    objects: &mut [Object],
    data_start: u64,
    total: u64,
    big_endian: bool,
    toc: u32,
    at: &str,
    warnings: &mut Vec<String>,
) -> Result<(), String> {
    let data: Vec<(usize, &RawIndex)> = list
        .iter()
        .filter(|o| o.has_data)
        .filter_map(|o| o.index.as_deref().map(|ix| (o.object, ix)))
        .collect();
    if data.is_empty() {
        return Ok(());
    }
    let n_daqmx = data
        .iter()
        .filter(|(_, ix)| matches!(ix, RawIndex::Daqmx { .. }))
        .count();
    let overflow = || "raw data chunk size overflows 64 bits".to_string();
    // (object, values per chunk, streams) and the chunk size.
    let mut placed: Vec<(usize, u64, Vec<Stream>)> = Vec::new();
    let chunk_bytes: u64;
    if n_daqmx > 0 {
        if n_daqmx != data.len() {
            return Err("segment mixes DAQmx and non-DAQmx raw data".into());
        }
        let mut widths: Option<&Vec<u32>> = None;
        let mut rows: Vec<u64> = Vec::new();
        for (id, ix) in &data {
            if let RawIndex::Daqmx {
                widths: w,
                scalers,
                values,
                ..
            } = ix
            {
                match widths {
                    None => {
                        widths = Some(w);
                        rows = vec![0; w.len()];
                    }
                    Some(w0) if w0 != w => {
                        return Err(format!(
                            "object `{}`: DAQmx raw data widths {w:?} differ from {w0:?} of the other channels",
                            objects[*id].path
                        ));
                    }
                    _ => {}
                }
                for s in scalers {
                    let b = s.buffer as usize;
                    if b >= rows.len() {
                        return Err(format!(
                            "object `{}`: DAQmx scaler {} uses raw buffer {b}, but there are {} raw buffers",
                            objects[*id].path,
                            s.scale_id,
                            rows.len()
                        ));
                    }
                    rows[b] = rows[b].max(*values);
                }
            }
        }
        let widths = widths.cloned().unwrap_or_default();
        let mut starts = Vec::with_capacity(widths.len());
        let mut acc = 0u64;
        for (r, w) in rows.iter().zip(&widths) {
            starts.push(acc);
            acc = r
                .checked_mul(*w as u64)
                .and_then(|b| acc.checked_add(b))
                .ok_or_else(overflow)?;
        }
        chunk_bytes = acc;
        for (id, ix) in &data {
            if let RawIndex::Daqmx {
                data_type,
                scalers,
                values,
                ..
            } = ix
            {
                let mut streams = Vec::new();
                for s in scalers {
                    let b = s.buffer as usize;
                    let size = s.data_type.size().unwrap_or(16) as u64;
                    if s.byte_offset as u64 + size > widths[b] as u64 {
                        return Err(format!(
                            "object `{}`: DAQmx scaler {} reads {size} bytes at byte offset {} of a {}-byte raw buffer row",
                            objects[*id].path, s.scale_id, s.byte_offset, widths[b]
                        ));
                    }
                    streams.push(Stream {
                        scale_id: (*data_type == DataType::DaqmxRaw).then_some(s.scale_id),
                        data_type: s.data_type,
                        offset: starts[b] + s.byte_offset as u64,
                        stride: widths[b] as u64,
                        in_row: s.byte_offset as u64,
                        bit: s.bit,
                    });
                }
                placed.push((*id, *values, streams));
            }
        }
    } else if toc & K_TOC_INTERLEAVED_DATA != 0
        && !(data.len() == 1 && data[0].1.data_type() == DataType::String)
    {
        let values = data[0].1.values();
        let mut stride = 0u64;
        for (id, ix) in &data {
            let t = ix.data_type();
            let size = t.size().ok_or_else(|| {
                format!(
                    "object `{}`: interleaved segment holds {t} data, which has no fixed size",
                    objects[*id].path
                )
            })? as u64;
            if ix.values() != values {
                return Err(format!(
                    "object `{}`: interleaved segment with {} values per chunk, other channels have {values}",
                    objects[*id].path,
                    ix.values()
                ));
            }
            placed.push((
                *id,
                values,
                vec![Stream {
                    scale_id: None,
                    data_type: t,
                    offset: stride,
                    stride: 0,
                    in_row: stride,
                    bit: None,
                }],
            ));
            stride += size;
        }
        for p in &mut placed {
            p.2[0].stride = stride;
        }
        chunk_bytes = stride.checked_mul(values).ok_or_else(overflow)?;
    } else {
        let mut acc = 0u64;
        for (id, ix) in &data {
            if let RawIndex::Plain {
                data_type,
                values,
                bytes,
            } = ix
            {
                placed.push((
                    *id,
                    *values,
                    vec![Stream {
                        scale_id: None,
                        data_type: *data_type,
                        offset: acc,
                        stride: data_type.size().unwrap_or(0) as u64,
                        in_row: 0,
                        bit: None,
                    }],
                ));
                acc = acc.checked_add(*bytes).ok_or_else(overflow)?;
            }
        }
        chunk_bytes = acc;
    }

    if chunk_bytes == 0 {
        if total != 0 {
            warnings.push(format!(
                "{at}: {total} bytes of raw data but the channels' chunk size is 0; ignored"
            ));
        }
        return Ok(());
    }
    let chunks = total / chunk_bytes;
    let rest = total % chunk_bytes;
    if rest != 0 {
        warnings.push(format!(
            "{at}: raw data is {total} bytes, not a whole number of {chunk_bytes}-byte chunks; \
             read {chunks} whole chunks, the final {rest} bytes (a partial chunk) are skipped"
        ));
    }
    for (id, per_chunk, streams) in placed {
        let count = per_chunk.checked_mul(chunks).ok_or_else(overflow)?;
        if count == 0 {
            continue;
        }
        let obj = &mut objects[id];
        let t = data
            .iter()
            .find(|(i, _)| *i == id)
            .map(|(_, ix)| ix.data_type())
            .unwrap_or(DataType::Void);
        match obj.data_type {
            Some(old) if old != t => {
                return Err(format!(
                    "object `{}`: data type changes from {old} to {t}",
                    obj.path
                ));
            }
            _ => obj.data_type = Some(t),
        }
        let ids: Vec<u32> = streams.iter().filter_map(|s| s.scale_id).collect();
        match &obj.scale_ids {
            Some(old) if *old != ids => {
                return Err(format!(
                    "object `{}`: DAQmx scale ids change from {old:?} to {ids:?}",
                    obj.path
                ));
            }
            _ => obj.scale_ids = Some(ids),
        }
        obj.runs.push(Run {
            first: obj.len,
            count,
            data_start,
            chunk_bytes,
            per_chunk,
            big_endian,
            streams: streams.into(),
        });
        obj.len += count;
    }
    Ok(())
}
