//! MCAP record framing and the few record bodies the reader needs, parsed
//! by hand so that every length is checked against the bytes actually
//! present before it is used (no allocation from an unchecked length, no
//! panic on a short record), and every record's byte offset is known.
//!
//! Layout (MCAP spec): magic (8 bytes), then records: opcode u8, body
//! length u64 LE, body. Strings are u32 LE length + UTF-8, maps are a u32 LE
//! byte length followed by key/value string pairs.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::{Read, Seek, SeekFrom};

pub(super) const OP_HEADER: u8 = 0x01;
pub(super) const OP_FOOTER: u8 = 0x02;
pub(super) const OP_SCHEMA: u8 = 0x03;
pub(super) const OP_CHANNEL: u8 = 0x04;
pub(super) const OP_MESSAGE: u8 = 0x05;
pub(super) const OP_CHUNK: u8 = 0x06;
pub(super) const OP_MESSAGE_INDEX: u8 = 0x07;
pub(super) const OP_CHUNK_INDEX: u8 = 0x08;
pub(super) const OP_ATTACHMENT: u8 = 0x09;
pub(super) const OP_METADATA: u8 = 0x0C;
pub(super) const OP_DATA_END: u8 = 0x0F;

/// Bytes of a record's framing (opcode + length).
pub(super) const FRAME: u64 = 9;

/// Largest uncompressed chunk accepted (the recorder writes 4 MiB chunks).
pub(super) const CHUNK_LIMIT: u64 = 1 << 30;

/// Whether `op` is an opcode a record may have: the spec's 0x01..=0x0F or
/// the private range 0x80..=0xFF. Anything else means the reader is not at
/// a record boundary (damaged length field or garbage).
pub(super) fn plausible_opcode(op: u8) -> bool {
    (0x01..=0x0F).contains(&op) || op >= 0x80
}

/// Where the bytes come from: an open file (read record by record) or a
/// buffer.
pub(super) enum Input<'a> {
    File(FileInput),
    Bytes(&'a [u8]),
}

/// An open file with its size taken once (a pass over a log asks it per
/// record) and a small read-ahead window: the scan's record headers, chunk
/// headers and message indexes are tens of bytes each, a few per chunk,
/// and one read of [`AHEAD`] bytes serves a chunk's indexes together
/// instead of a seek and a read each.
pub(super) struct FileInput {
    file: std::fs::File,
    len: Option<u64>,
    ahead: Vec<u8>,
    ahead_at: u64,
}

/// Reads of at most this many bytes go through the read-ahead window.
const SMALL_READ: u64 = 1 << 10;
/// Bytes read ahead for a small read outside the window.
const AHEAD: u64 = 8 << 10;

impl FileInput {
    fn fill_ahead(&mut self, off: u64) -> std::io::Result<()> {
        self.ahead.clear();
        self.ahead_at = off;
        self.file.seek(SeekFrom::Start(off))?;
        (&mut self.file).take(AHEAD).read_to_end(&mut self.ahead)?;
        Ok(())
    }

    /// The window's bytes `off..off + n`, if it holds them.
    fn in_ahead(&self, off: u64, n: u64) -> Option<&[u8]> {
        let s = usize::try_from(off.checked_sub(self.ahead_at)?).ok()?;
        let e = s.checked_add(usize::try_from(n).ok()?)?;
        self.ahead.get(s..e)
    }
}

impl<'a> Input<'a> {
    /// A file to read from.
    pub(super) fn file(file: std::fs::File) -> Self {
        Input::File(FileInput {
            file,
            len: None,
            ahead: Vec::new(),
            ahead_at: 0,
        })
    }

    /// Size, bytes (a file's as at the first call: a file that shrinks
    /// later gives short reads, which are errors).
    pub(super) fn len(&mut self) -> std::io::Result<u64> {
        match self {
            Input::File(f) => match f.len {
                Some(n) => Ok(n),
                None => {
                    let n = f.file.metadata()?.len();
                    f.len = Some(n);
                    Ok(n)
                }
            },
            Input::Bytes(b) => Ok(b.len() as u64),
        }
    }

    /// `n` bytes at `off` (the caller has checked `off + n` against
    /// [`len`](Self::len); a file that shrank since gives an error, and the
    /// buffer grows with what is actually read).
    pub(super) fn read_at(&mut self, off: u64, n: u64) -> std::io::Result<Cow<'a, [u8]>> {
        let short = || std::io::Error::new(std::io::ErrorKind::UnexpectedEof, "file shrank");
        match self {
            Input::File(f) => {
                if n <= SMALL_READ {
                    if f.in_ahead(off, n).is_none() {
                        f.fill_ahead(off)?;
                    }
                    return f
                        .in_ahead(off, n)
                        .map(|b| Cow::Owned(b.to_vec()))
                        .ok_or_else(short);
                }
                f.file.seek(SeekFrom::Start(off))?;
                let mut v = Vec::new();
                (&mut f.file).take(n).read_to_end(&mut v)?;
                if (v.len() as u64) < n {
                    return Err(short());
                }
                Ok(Cow::Owned(v))
            }
            Input::Bytes(b) => {
                let b: &'a [u8] = b;
                let s = usize::try_from(off).ok().ok_or_else(short)?;
                let e = usize::try_from(off.saturating_add(n))
                    .ok()
                    .ok_or_else(short)?;
                b.get(s..e).map(Cow::Borrowed).ok_or_else(short)
            }
        }
    }
}

impl<'a> Input<'a> {
    /// [`read_at`](Self::read_at) into `buf`, reused from call to call (a
    /// file's chunks are read without a fresh allocation, and its page
    /// faults, each time); a buffer's bytes are borrowed.
    pub(super) fn read_at_reusing<'b>(
        &mut self,
        off: u64,
        n: u64,
        buf: &'b mut Vec<u8>,
    ) -> std::io::Result<&'b [u8]>
    where
        'a: 'b,
    {
        match self {
            Input::File(f) => {
                f.file.seek(SeekFrom::Start(off))?;
                buf.clear();
                // Room for what the caller checked, up to 64 MiB (beyond,
                // the buffer grows with the bytes actually read).
                buf.reserve(usize::try_from(n.min(64 << 20)).unwrap_or(0));
                (&mut f.file).take(n).read_to_end(buf)?;
                if (buf.len() as u64) < n {
                    return Err(std::io::Error::new(
                        std::io::ErrorKind::UnexpectedEof,
                        "file shrank",
                    ));
                }
                Ok(buf.as_slice())
            }
            Input::Bytes(_) => match self.read_at(off, n)? {
                Cow::Borrowed(b) => Ok(b),
                Cow::Owned(v) => {
                    *buf = v;
                    Ok(buf.as_slice())
                }
            },
        }
    }
}

/// One record inside a buffer (a decompressed chunk): (opcode, body, offset
/// of the next record), or what is wrong.
pub(super) fn frame(buf: &[u8], pos: usize) -> Result<(u8, &[u8], usize), String> {
    let rest = buf.get(pos..).unwrap_or_default();
    if rest.len() < FRAME as usize {
        return Err(format!(
            "record at {pos}: {} bytes left, less than a record header",
            rest.len()
        ));
    }
    let op = rest[0];
    let len = u64::from_le_bytes(rest[1..9].try_into().expect("8 bytes"));
    let avail = (rest.len() - FRAME as usize) as u64;
    if len > avail {
        return Err(format!(
            "record at {pos} (opcode 0x{op:02x}) claims {len} bytes, only {avail} remain"
        ));
    }
    let end = FRAME as usize + len as usize;
    Ok((op, &rest[FRAME as usize..end], pos + end))
}

/// A checked cursor over a record body.
pub(super) struct Cur<'a> {
    b: &'a [u8],
    p: usize,
}

impl<'a> Cur<'a> {
    pub(super) fn new(b: &'a [u8]) -> Self {
        Cur { b, p: 0 }
    }
    fn left(&self) -> usize {
        self.b.len() - self.p
    }
    pub(super) fn pos(&self) -> usize {
        self.p
    }
    pub(super) fn take(&mut self, n: u64) -> Result<&'a [u8], String> {
        if n > self.left() as u64 {
            return Err(format!(
                "a field of {n} bytes at {} runs past the end of the {}-byte record",
                self.p,
                self.b.len()
            ));
        }
        let s = &self.b[self.p..self.p + n as usize];
        self.p += n as usize;
        Ok(s)
    }
    pub(super) fn u16(&mut self) -> Result<u16, String> {
        Ok(u16::from_le_bytes(self.take(2)?.try_into().expect("2")))
    }
    pub(super) fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().expect("4")))
    }
    pub(super) fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8")))
    }
    pub(super) fn str(&mut self) -> Result<String, String> {
        let n = self.u32()?;
        let s = self.take(n as u64)?;
        String::from_utf8(s.to_vec()).map_err(|_| "a string is not UTF-8".to_string())
    }
    pub(super) fn bytes32(&mut self) -> Result<&'a [u8], String> {
        let n = self.u32()?;
        self.take(n as u64)
    }
    pub(super) fn map(&mut self) -> Result<BTreeMap<String, String>, String> {
        let n = self.u32()?;
        let mut c = Cur::new(self.take(n as u64)?);
        let mut m = BTreeMap::new();
        while c.left() > 0 {
            let k = c.str()?;
            let v = c.str()?;
            m.insert(k, v);
        }
        Ok(m)
    }
    pub(super) fn rest(&mut self) -> &'a [u8] {
        let s = &self.b[self.p..];
        self.p = self.b.len();
        s
    }
}

/// Header record: (profile, library).
pub(super) fn header(body: &[u8]) -> Result<(String, String), String> {
    let mut c = Cur::new(body);
    Ok((c.str()?, c.str()?))
}

/// Schema record.
pub(super) struct Schema {
    pub id: u16,
    pub name: String,
    pub encoding: String,
}

pub(super) fn schema(body: &[u8]) -> Result<Schema, String> {
    let mut c = Cur::new(body);
    let id = c.u16()?;
    let name = c.str()?;
    let encoding = c.str()?;
    c.bytes32()?;
    Ok(Schema { id, name, encoding })
}

/// Channel record.
pub(super) struct Channel {
    pub id: u16,
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
    /// The metadata's `sample_rate` (waveform channels), when it parses.
    pub sample_rate: Option<f64>,
    /// The metadata's `sample_interval_s` (ground-truth topics), when it
    /// parses.
    pub sample_interval: Option<f64>,
}

pub(super) fn channel(body: &[u8]) -> Result<Channel, String> {
    let mut c = Cur::new(body);
    let id = c.u16()?;
    let schema_id = c.u16()?;
    let topic = c.str()?;
    let message_encoding = c.str()?;
    let meta = c.map()?;
    Ok(Channel {
        id,
        schema_id,
        topic,
        message_encoding,
        sample_rate: meta.get("sample_rate").and_then(|r| r.parse().ok()),
        sample_interval: meta
            .get("sample_interval_s")
            .and_then(|r| r.trim().parse().ok()),
    })
}

/// Message record: (channel id, log time ns, data).
pub(super) fn message(body: &[u8]) -> Result<(u16, u64, &[u8]), String> {
    let mut c = Cur::new(body);
    let channel_id = c.u16()?;
    let _sequence = c.u32()?;
    let log_time = c.u64()?;
    let _publish_time = c.u64()?;
    Ok((channel_id, log_time, c.rest()))
}

/// Footer record: (summary start, summary offset start, summary CRC).
pub(super) fn footer(body: &[u8]) -> Result<(u64, u64, u32), String> {
    let mut c = Cur::new(body);
    Ok((c.u64()?, c.u64()?, c.u32()?))
}

/// The parts of a Chunk Index record the reader uses.
pub(super) struct ChunkIndex {
    /// File offset of the chunk record.
    pub start: u64,
    /// Channel id -> file offset of its Message Index record.
    pub indexes: Vec<(u16, u64)>,
}

pub(super) fn chunk_index(body: &[u8]) -> Result<ChunkIndex, String> {
    let mut c = Cur::new(body);
    let _start_time = c.u64()?;
    let _end_time = c.u64()?;
    let start = c.u64()?;
    let _length = c.u64()?;
    let n = c.u32()?;
    let mut m = Cur::new(c.take(n as u64)?);
    let mut indexes = Vec::new();
    while m.left() > 0 {
        indexes.push((m.u16()?, m.u64()?));
    }
    Ok(ChunkIndex { start, indexes })
}

/// Message Index record: (channel id, (log time, offset in the chunk's
/// records) of each message).
pub(super) fn message_index(body: &[u8]) -> Result<(u16, Vec<(u64, u64)>), String> {
    let mut c = Cur::new(body);
    let channel = c.u16()?;
    let n = c.u32()?;
    if n % 16 != 0 {
        return Err(format!(
            "message index of {n} bytes, not whole 16-byte entries"
        ));
    }
    let mut e = Cur::new(c.take(n as u64)?);
    let mut out = Vec::with_capacity(n as usize / 16);
    while e.left() > 0 {
        out.push((e.u64()?, e.u64()?));
    }
    Ok((channel, out))
}

/// Chunk record header: uncompressed size of its records.
pub(super) fn chunk_size(head: &[u8]) -> Result<u64, String> {
    let mut c = Cur::new(head);
    let _start = c.u64()?;
    let _end = c.u64()?;
    c.u64()
}

/// Metadata record: (name, entries).
pub(super) fn metadata(body: &[u8]) -> Result<(String, BTreeMap<String, String>), String> {
    let mut c = Cur::new(body);
    Ok((c.str()?, c.map()?))
}

/// Attachment record: (name, media type, data), CRC checked when set.
pub(super) fn attachment(body: &[u8]) -> Result<(String, String, &[u8]), String> {
    let mut c = Cur::new(body);
    let _log_time = c.u64()?;
    let _create_time = c.u64()?;
    let name = c.str()?;
    let media_type = c.str()?;
    let n = c.u64()?;
    let data = c.take(n)?;
    let covered = c.pos();
    let crc = c.u32()?;
    if crc != 0 {
        let calc = crc32fast::hash(&body[..covered]);
        if calc != crc {
            return Err(format!(
                "attachment `{name}`: CRC {crc:08x} stored, {calc:08x} computed"
            ));
        }
    }
    Ok((name, media_type, data))
}

/// Decompresses a chunk record's body and checks its CRC: the records it
/// holds, as one buffer. Allocation is bounded by the header's uncompressed
/// size up to [`BULK_LIMIT`], beyond it by the bytes actually produced (and
/// the header's size, itself capped at [`CHUNK_LIMIT`]).
pub(super) fn chunk(body: &[u8]) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    chunk_into(body, &mut out, &mut Zstd::default())?;
    Ok(out)
}

/// Chunks up to this uncompressed size are decompressed in one call into a
/// buffer reserved from the header's size (the recorder writes 4 MiB).
const BULK_LIMIT: u64 = 64 << 20;

/// A zstd decompression context kept across chunks (created on first use).
#[derive(Default)]
pub(super) struct Zstd(Option<zstd::bulk::Decompressor<'static>>);

/// [`chunk`] into a reused buffer with a reused zstd context: the data is
/// decompressed in one call straight into `out`, whose capacity is the
/// header's size, so a frame that decodes to more is an error, not a
/// reallocation.
pub(super) fn chunk_into(body: &[u8], out: &mut Vec<u8>, z: &mut Zstd) -> Result<(), String> {
    let mut c = Cur::new(body);
    let _start = c.u64()?;
    let _end = c.u64()?;
    let size = c.u64()?;
    let crc = c.u32()?;
    let compression = c.str()?;
    let csize = c.u64()?;
    let data = c.take(csize)?;
    if size > CHUNK_LIMIT {
        return Err(format!(
            "uncompressed size {size} bytes is beyond the {CHUNK_LIMIT}-byte limit"
        ));
    }
    out.clear();
    match compression.as_str() {
        "" => {
            if csize != size {
                return Err(format!(
                    "uncompressed chunk: {csize} bytes of data, header says {size}"
                ));
            }
            out.extend_from_slice(data);
        }
        "zstd" => {
            // The frame's own content size, when it states one, must fit the
            // header's (checked before any allocation).
            if let Ok(Some(n)) = zstd::zstd_safe::get_frame_content_size(data)
                && n > size
            {
                return Err(format!(
                    "zstd data decodes to {n} bytes, header says {size}"
                ));
            }
            if size <= BULK_LIMIT {
                let d = match &mut z.0 {
                    Some(d) => d,
                    None => z.0.insert(
                        zstd::bulk::Decompressor::new()
                            .map_err(|e| format!("zstd decoder: {e}"))?,
                    ),
                };
                out.reserve_exact(size as usize);
                d.decompress_to_buffer(data, out).map_err(|e| {
                    format!("zstd data does not decode (to at most {size} bytes): {e}")
                })?;
            } else {
                // Larger than any chunk rotordaq writes: stream, so that
                // memory grows only with the bytes actually produced.
                let dec = zstd::stream::read::Decoder::new(data)
                    .map_err(|e| format!("zstd decoder: {e}"))?;
                dec.take(size + 1)
                    .read_to_end(out)
                    .map_err(|e| format!("zstd data does not decode: {e}"))?;
            }
            if out.len() as u64 != size {
                return Err(format!(
                    "zstd data decodes to {} bytes, header says {size}",
                    out.len()
                ));
            }
        }
        other => return Err(format!("unsupported compression `{other}`")),
    }
    if crc != 0 {
        let calc = crc32fast::hash(out);
        if calc != crc {
            return Err(format!(
                "CRC of the uncompressed records {calc:08x}, header says {crc:08x}"
            ));
        }
    }
    Ok(())
}
