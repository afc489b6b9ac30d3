//! NumPy `.npy` (format versions 1, 2 and 3) and `.npz` (a zip of `.npy`
//! members, stored or deflated, zip64 sizes included).
//!
//! A `.npy` is the magic `\x93NUMPY`, a version, a header length and a
//! Python-literal dict `{'descr': '<f8', 'fortran_order': False, 'shape':
//! (25000, 4), }`, then the raw elements. Vectors are one channel; 2-D
//! arrays one channel per column or row (see [`Layout`](super::Layout)). Each channel is
//! read through its own stream (a seek into the file, or its own inflater).

use super::OpenOptions;
use super::array::{ArrayInfo, ArraySource, Dtype, Opener};
use super::source::{ImportError, SampleSource};
use std::fs::File;
use std::io::{self, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// A parsed `.npy` header.
#[derive(Clone, Debug, PartialEq)]
pub struct NpyHeader {
    /// `descr`, e.g. `<f8`.
    pub descr: String,
    pub fortran_order: bool,
    pub shape: Vec<u64>,
    /// Bytes from the start of the `.npy` to the first element.
    pub data_offset: u64,
}

/// The `.npy` header at the start of `bytes` (at least the first 12 bytes
/// plus the header length). `Err` says what is wrong.
pub fn parse_npy_header(bytes: &[u8]) -> Result<NpyHeader, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not a .npy array (expected the magic bytes \\x93NUMPY)".into());
    }
    let major = bytes[6];
    let (hlen, start) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err("header cut short".into());
            }
            (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            )
        }
        v => return Err(format!("format version {v}, expected 1, 2 or 3")),
    };
    if bytes.len() < start + hlen {
        return Err(format!(
            "header of {hlen} bytes cut short: the file is truncated"
        ));
    }
    let text = std::str::from_utf8(&bytes[start..start + hlen])
        .map_err(|_| "header is not text".to_string())?;
    let value = |key: &str| -> Result<&str, String> {
        let k = format!("'{key}'");
        let i = text
            .find(&k)
            .ok_or_else(|| format!("header has no {k}: `{}`", text.trim()))?;
        let rest = text[i + k.len()..].trim_start();
        rest.strip_prefix(':')
            .map(str::trim_start)
            .ok_or_else(|| format!("header: no `:` after {k}"))
    };
    let d = value("descr")?;
    let q = d.chars().next().unwrap_or(' ');
    if q != '\'' && q != '"' {
        return Err(format!(
            "descr `{}` is not a simple type (structured arrays are not waveforms)",
            d.split(',').next().unwrap_or(d)
        ));
    }
    let descr = d[1..]
        .split(q)
        .next()
        .ok_or_else(|| "header: unterminated descr".to_string())?
        .to_string();
    let fo = value("fortran_order")?;
    let fortran_order = if fo.starts_with("True") {
        true
    } else if fo.starts_with("False") {
        false
    } else {
        return Err(format!("header: fortran_order `{fo}`"));
    };
    let sh = value("shape")?;
    let sh = sh
        .strip_prefix('(')
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| format!("header: shape `{sh}` is not a tuple"))?;
    let shape = sh
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.trim_end_matches('L').parse::<u64>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|_| format!("header: shape `({sh})` is not a tuple of integers"))?;
    Ok(NpyHeader {
        descr,
        fortran_order,
        shape,
        data_offset: (start + hlen) as u64,
    })
}

/// `<f8` -> (f64, little-endian).
fn dtype_of(descr: &str) -> Result<(Dtype, bool), String> {
    let (order, code) = match descr.as_bytes().first() {
        Some(b'<' | b'>' | b'|' | b'=') => (descr.as_bytes()[0], &descr[1..]),
        _ => (b'=', descr),
    };
    let dt = match code {
        "f8" => Dtype::F64,
        "f4" => Dtype::F32,
        "i1" | "b" => Dtype::I8,
        "u1" | "B" => Dtype::U8,
        "i2" => Dtype::I16,
        "u2" => Dtype::U16,
        "i4" => Dtype::I32,
        "u4" => Dtype::U32,
        "i8" => Dtype::I64,
        "u8" => Dtype::U64,
        _ => {
            return Err(format!(
                "element type `{descr}`, expected a real number type (<f8, <f4, <i2, <i4, <i8, \
                 u1, ...)"
            ));
        }
    };
    Ok((dt, order == b'>'))
}

/// Array shape -> (rows, cols).
fn rows_cols(shape: &[u64]) -> Result<(u64, u64), String> {
    match shape {
        [n] => Ok((*n, 1)),
        [r, c] => Ok((*r, *c)),
        s => Err(format!(
            "shape {s:?}: expected a vector or a 2-D array of samples"
        )),
    }
}

fn format_err(path: &Path, at: &str, message: String) -> ImportError {
    ImportError::Format {
        path: path.to_path_buf(),
        at: at.to_string(),
        message,
    }
}

fn io_err(path: &Path) -> impl Fn(io::Error) -> ImportError + '_ {
    move |source| ImportError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Builds the array description of a `.npy` whose header is `h`.
fn array_info(
    path: &Path,
    name: &str,
    at: &str,
    h: &NpyHeader,
    data_len: Option<u64>,
    open: Opener,
) -> Result<ArrayInfo, ImportError> {
    let (dtype, big_endian) = dtype_of(&h.descr).map_err(|m| format_err(path, at, m))?;
    let (rows, cols) = rows_cols(&h.shape).map_err(|m| format_err(path, at, m))?;
    let need = rows
        .checked_mul(cols)
        .and_then(|n| n.checked_mul(dtype.width() as u64))
        .ok_or_else(|| format_err(path, at, format!("shape {:?} is too large", h.shape)))?;
    if let Some(have) = data_len
        && have < need
    {
        return Err(format_err(
            path,
            at,
            format!(
                "shape {:?} of `{}` needs {need} bytes of data, only {have} present: the file \
                 is truncated",
                h.shape, h.descr
            ),
        ));
    }
    Ok(ArrayInfo {
        name: name.to_string(),
        at: at.to_string(),
        dtype,
        big_endian,
        rows,
        cols,
        fortran: h.fortran_order,
        open,
    })
}

/// Reads the first `max` bytes (or fewer, to the end) of `r`.
fn read_prefix(r: &mut dyn Read, max: usize) -> io::Result<Vec<u8>> {
    let mut v = Vec::new();
    r.take(max as u64).read_to_end(&mut v)?;
    Ok(v)
}

/// Header bytes read to parse a `.npy` header (numpy pads it to 64 bytes;
/// large headers of v2/v3 are re-read in full).
const HEADER_PREFIX: usize = 4096;

fn header_from(
    mut r: impl FnMut(usize) -> io::Result<Vec<u8>>,
) -> io::Result<Result<NpyHeader, String>> {
    let b = r(HEADER_PREFIX)?;
    let h = parse_npy_header(&b);
    if h.is_err() && b.len() >= 12 && b.len() == HEADER_PREFIX && b[6] >= 2 {
        let hlen = u32::from_le_bytes([b[8], b[9], b[10], b[11]]) as usize;
        return Ok(parse_npy_header(&r(12 + hlen)?));
    }
    Ok(h)
}

/// Opens a `.npy` file: channel `stem` (or `stem[k]`).
pub fn open_npy(path: &Path, opts: &OpenOptions) -> Result<impl SampleSource + use<>, ImportError> {
    let io = io_err(path);
    let len = std::fs::metadata(path).map_err(&io)?.len();
    let p = path.to_path_buf();
    let h = header_from(|n| read_prefix(&mut File::open(&p)?, n))
        .map_err(&io)?
        .map_err(|m| format_err(path, "header", m))?;
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "x".into());
    let off = h.data_offset;
    let p = path.to_path_buf();
    let open: Opener = Box::new(move || {
        let mut f = File::open(&p)?;
        f.seek(SeekFrom::Start(off))?;
        Ok(Box::new(BufReader::with_capacity(1 << 16, f)) as Box<dyn Read>)
    });
    let info = array_info(
        path,
        &stem,
        "array",
        &h,
        Some(len.saturating_sub(off)),
        open,
    )?;
    let src = ArraySource::new(path, vec![info], opts.layout);
    if src.channels().iter().any(|c| c.samples.unwrap_or(0) < 2) {
        return Err(format_err(
            path,
            "array",
            format!("shape {:?}: fewer than 2 samples per channel", h.shape),
        ));
    }
    Ok(src)
}

/// A zip member.
#[derive(Clone, Debug)]
struct ZipEntry {
    name: String,
    method: u16,
    compressed: u64,
    uncompressed: u64,
    local_offset: u64,
}

fn u16le(b: &[u8], o: usize) -> u16 {
    u16::from_le_bytes([b[o], b[o + 1]])
}
fn u32le(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}
fn u64le(b: &[u8], o: usize) -> u64 {
    u64::from_le_bytes(b[o..o + 8].try_into().unwrap_or([0; 8]))
}

/// Reads the central directory of a zip file.
fn zip_entries(path: &Path, f: &mut File) -> Result<Vec<ZipEntry>, ImportError> {
    let io = io_err(path);
    let bad = |m: String| format_err(path, "zip directory", m);
    let len = f.metadata().map_err(&io)?.len();
    let tail_len = len.min(65_557 + 20);
    f.seek(SeekFrom::Start(len - tail_len)).map_err(&io)?;
    let mut tail = vec![0; tail_len as usize];
    f.read_exact(&mut tail).map_err(&io)?;
    let eocd = (0..tail.len().saturating_sub(21))
        .rev()
        .find(|&i| tail[i..i + 4] == [0x50, 0x4b, 0x05, 0x06])
        .ok_or_else(|| {
            bad("no end-of-central-directory record: not a zip (.npz) file, or truncated".into())
        })?;
    let mut count = u16le(&tail, eocd + 10) as u64;
    let mut cd_size = u32le(&tail, eocd + 12) as u64;
    let mut cd_off = u32le(&tail, eocd + 16) as u64;
    // zip64 end of central directory locator just before
    if eocd >= 20 && tail[eocd - 20..eocd - 16] == [0x50, 0x4b, 0x06, 0x07] {
        let z64 = u64le(&tail, eocd - 20 + 8);
        let mut rec = [0u8; 56];
        f.seek(SeekFrom::Start(z64)).map_err(&io)?;
        f.read_exact(&mut rec).map_err(&io)?;
        if rec[..4] != [0x50, 0x4b, 0x06, 0x06] {
            return Err(bad("bad zip64 end-of-central-directory record".into()));
        }
        count = u64le(&rec, 32);
        cd_size = u64le(&rec, 40);
        cd_off = u64le(&rec, 48);
    }
    if cd_off + cd_size > len || cd_size > 1 << 30 {
        return Err(bad(format!(
            "central directory at {cd_off} (+{cd_size} bytes) beyond the {len}-byte file: truncated"
        )));
    }
    f.seek(SeekFrom::Start(cd_off)).map_err(&io)?;
    let mut cd = vec![0; cd_size as usize];
    f.read_exact(&mut cd).map_err(&io)?;
    let mut out = Vec::new();
    let mut p = 0usize;
    for _ in 0..count {
        if p + 46 > cd.len() || cd[p..p + 4] != [0x50, 0x4b, 0x01, 0x02] {
            return Err(bad(format!("damaged central directory entry at {p}")));
        }
        let method = u16le(&cd, p + 10);
        let mut compressed = u32le(&cd, p + 20) as u64;
        let mut uncompressed = u32le(&cd, p + 24) as u64;
        let nlen = u16le(&cd, p + 28) as usize;
        let xlen = u16le(&cd, p + 30) as usize;
        let clen = u16le(&cd, p + 32) as usize;
        let mut local_offset = u32le(&cd, p + 42) as u64;
        if p + 46 + nlen + xlen > cd.len() {
            return Err(bad(format!("damaged central directory entry at {p}")));
        }
        let name = String::from_utf8_lossy(&cd[p + 46..p + 46 + nlen]).to_string();
        // zip64 extra field: the 0xffffffff fields, in order
        let mut x = p + 46 + nlen;
        let xend = x + xlen;
        while x + 4 <= xend {
            let (id, sz) = (u16le(&cd, x), u16le(&cd, x + 2) as usize);
            if id == 1 {
                let mut q = x + 4;
                for field in [&mut uncompressed, &mut compressed, &mut local_offset] {
                    if *field == 0xffff_ffff && q + 8 <= (x + 4 + sz).min(cd.len()) {
                        *field = u64le(&cd, q);
                        q += 8;
                    }
                }
            }
            x += 4 + sz;
        }
        out.push(ZipEntry {
            name,
            method,
            compressed,
            uncompressed,
            local_offset,
        });
        p += 46 + nlen + xlen + clen;
    }
    Ok(out)
}

/// Opens a `.npz` file: one channel per vector member (`DE.npy` -> `DE`),
/// `name[k]` for 2-D members; members with fewer than 2 elements are
/// skipped.
pub fn open_npz(path: &Path, opts: &OpenOptions) -> Result<impl SampleSource + use<>, ImportError> {
    let io = io_err(path);
    let mut f = File::open(path).map_err(&io)?;
    let file_len = f.metadata().map_err(&io)?.len();
    let entries = zip_entries(path, &mut f)?;
    let mut arrays = Vec::new();
    for e in entries {
        let Some(var) = e.name.strip_suffix(".npy") else {
            continue;
        };
        if let Some(v) = &opts.variables
            && !v.iter().any(|x| x == var)
        {
            continue;
        }
        let at = format!("member `{}`", e.name);
        let mut lh = [0u8; 30];
        f.seek(SeekFrom::Start(e.local_offset)).map_err(&io)?;
        f.read_exact(&mut lh)
            .map_err(|_| format_err(path, &at, "local header beyond the end: truncated".into()))?;
        if lh[..4] != [0x50, 0x4b, 0x03, 0x04] {
            return Err(format_err(path, &at, "damaged local header".into()));
        }
        let start = e.local_offset + 30 + u16le(&lh, 26) as u64 + u16le(&lh, 28) as u64;
        if start + e.compressed > file_len {
            return Err(format_err(
                path,
                &at,
                format!(
                    "{} bytes of data at {start} beyond the {file_len}-byte file: truncated",
                    e.compressed
                ),
            ));
        }
        let method = e.method;
        if method != 0 && method != 8 {
            return Err(format_err(
                path,
                &at,
                format!("compression method {method}, expected 0 (stored) or 8 (deflate)"),
            ));
        }
        let p: PathBuf = path.to_path_buf();
        let comp = e.compressed;
        // A stream of the member's (uncompressed) bytes from `skip`.
        let member = move |skip_bytes: u64| -> io::Result<Box<dyn Read>> {
            let mut f = File::open(&p)?;
            if method == 0 {
                f.seek(SeekFrom::Start(start + skip_bytes))?;
                Ok(Box::new(BufReader::with_capacity(
                    1 << 16,
                    f.take(comp.saturating_sub(skip_bytes)),
                )))
            } else {
                f.seek(SeekFrom::Start(start))?;
                let mut d: Box<dyn Read> = Box::new(flate2::read::DeflateDecoder::new(
                    BufReader::with_capacity(1 << 16, f.take(comp)),
                ));
                io::copy(&mut (&mut d).take(skip_bytes), &mut io::sink())?;
                Ok(d)
            }
        };
        let h = header_from(|n| read_prefix(&mut member(0)?, n))
            .map_err(|err| format_err(path, &at, format!("cannot read its header: {err}")))?
            .map_err(|m| format_err(path, &at, m))?;
        let off = h.data_offset;
        let data_len = if method == 0 {
            Some(e.compressed.saturating_sub(off))
        } else {
            Some(e.uncompressed.saturating_sub(off))
        };
        let open: Opener = Box::new(move || member(off));
        let info = array_info(path, var, &at, &h, data_len, open)?;
        if info.rows * info.cols < 2 {
            continue;
        }
        arrays.push(info);
    }
    if let Some(v) = &opts.variables {
        for name in v {
            if !arrays.iter().any(|a| &a.name == name) {
                return Err(format_err(
                    path,
                    &format!("member `{name}.npy`"),
                    "no such numeric array in the archive".into(),
                ));
            }
        }
    }
    if arrays.is_empty() {
        return Err(format_err(
            path,
            "zip directory",
            "no .npy arrays with 2 or more elements".into(),
        ));
    }
    Ok(ArraySource::new(path, arrays, opts.layout))
}
