//! MATLAB level-5 MAT-files (MATLAB v5/v6/v7, what `save -v7` and
//! `scipy.io.savemat` write), per *MAT-File Format* (MathWorks):
//!
//! - a 128-byte header: text, subsystem offset, version 0x0100 and the
//!   endian indicator `MI` (read as `IM` in a little-endian file);
//! - data elements: an 8-byte tag (type u32, byte count u32) or a small
//!   element (count in the upper 16 bits, up to 4 bytes of data in the
//!   tag), padded to 8 bytes; `miMATRIX` (14) holds one variable: array
//!   flags (class, complex bit), dimensions, name, real part;
//!   `miCOMPRESSED` (15) holds one zlib stream of a `miMATRIX` element.
//!
//! Numeric real vectors and 2-D matrices become channels (column-major, so
//! a column is contiguous); variables with fewer than 2 elements are skipped;
//! any other variable (char, cell, struct, sparse, complex, N-D) is an
//! error naming it, unless the mapping selects other variables. v7.3 files
//! are HDF5 and are refused with that explanation.

use super::OpenOptions;
use super::array::{ArrayInfo, ArraySource, Dtype, Opener};
use super::source::{ImportError, SampleSource};
use std::fs::File;
use std::io::{self, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

const MI_MATRIX: u32 = 14;
const MI_COMPRESSED: u32 = 15;

/// A reader that counts the bytes it has delivered.
struct Counting<R> {
    inner: R,
    pos: u64,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.pos += n as u64;
        Ok(n)
    }
}

fn storage_dtype(t: u32) -> Option<Dtype> {
    Some(match t {
        1 => Dtype::I8,
        2 => Dtype::U8,
        3 => Dtype::I16,
        4 => Dtype::U16,
        5 => Dtype::I32,
        6 => Dtype::U32,
        7 => Dtype::F32,
        9 => Dtype::F64,
        12 => Dtype::I64,
        13 => Dtype::U64,
        _ => return None,
    })
}

fn class_name(c: u8) -> &'static str {
    match c {
        1 => "cell array",
        2 => "struct",
        3 => "object",
        4 => "char array",
        5 => "sparse matrix",
        6 => "double",
        7 => "single",
        8 => "int8",
        9 => "uint8",
        10 => "int16",
        11 => "uint16",
        12 => "int32",
        13 => "uint32",
        14 => "int64",
        15 => "uint64",
        16 => "function handle",
        17 => "opaque object",
        _ => "unknown class",
    }
}

/// One variable as found in the file.
struct Variable {
    name: String,
    /// Why it cannot be a channel, if it cannot.
    refusal: Option<String>,
    rows: u64,
    cols: u64,
    dtype: Dtype,
    /// Offset of the real part's data: in the file, or in the inflated
    /// stream of a compressed element.
    data: u64,
    compressed: Option<(u64, u64)>,
}

/// Element tag: (type, byte count, tag length 4 (small) or 8).
fn read_tag(r: &mut impl Read, big: bool) -> io::Result<(u32, u32, u64)> {
    let mut b = [0u8; 8];
    r.read_exact(&mut b[..4])?;
    let u = |x: [u8; 4]| {
        if big {
            u32::from_be_bytes(x)
        } else {
            u32::from_le_bytes(x)
        }
    };
    let first = u([b[0], b[1], b[2], b[3]]);
    if first >> 16 != 0 {
        return Ok((first & 0xffff, first >> 16, 4));
    }
    r.read_exact(&mut b[4..])?;
    Ok((first, u([b[4], b[5], b[6], b[7]]), 8))
}

fn pad8(n: u64) -> u64 {
    n.div_ceil(8) * 8
}

/// Reads an element's body (and its padding); small elements have 4 bytes.
fn read_body(r: &mut impl Read, n: u32, tag_len: u64, limit: u32) -> io::Result<Vec<u8>> {
    if n > limit {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("element of {n} bytes where at most {limit} were expected"),
        ));
    }
    let total = if tag_len == 4 { 4 } else { pad8(n as u64) };
    let mut v = vec![0; total as usize];
    r.read_exact(&mut v)?;
    v.truncate(n as usize);
    Ok(v)
}

/// Parses the head of a miMATRIX body (after its tag) from `r`, whose
/// position counts from the same origin as the returned data offset.
fn parse_matrix<R: Read>(r: &mut Counting<R>, big: bool, nbytes: u64) -> io::Result<Variable> {
    let end = r.pos + nbytes;
    let u32at = |b: &[u8], o: usize| {
        let x = [b[o], b[o + 1], b[o + 2], b[o + 3]];
        if big {
            u32::from_be_bytes(x)
        } else {
            u32::from_le_bytes(x)
        }
    };
    let (t, n, tl) = read_tag(r, big)?;
    let flags = read_body(r, n, tl, 64)?;
    if t != 6 || flags.len() < 8 {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            "array flags missing",
        ));
    }
    let f = u32at(&flags, 0);
    let class = (f & 0xff) as u8;
    let complex = f & 0x0800 != 0;
    let (t, n, tl) = read_tag(r, big)?;
    let dims_b = read_body(r, n, tl, 4096)?;
    if t != 5 {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            "dimensions missing",
        ));
    }
    let dims: Vec<u64> = (0..dims_b.len() / 4)
        .map(|k| u32at(&dims_b, 4 * k) as u64)
        .collect();
    let (_, n, tl) = read_tag(r, big)?;
    let name_b = read_body(r, n, tl, 1 << 16)?;
    let name = String::from_utf8_lossy(&name_b).to_string();
    let mut v = Variable {
        name,
        refusal: None,
        rows: 0,
        cols: 0,
        dtype: Dtype::F64,
        data: 0,
        compressed: None,
    };
    let numel = dims
        .iter()
        .try_fold(1u64, |a, &d| a.checked_mul(d))
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidData, "dimensions overflow"))?;
    if !(6..=15).contains(&class) {
        v.refusal = Some(format!(
            "a {} (class {class}), expected a numeric array",
            class_name(class)
        ));
        return Ok(v);
    }
    if complex {
        v.refusal = Some(format!(
            "a complex {} array, expected a real numeric array",
            class_name(class)
        ));
        return Ok(v);
    }
    if dims.len() > 2 && dims[2..].iter().any(|&d| d != 1) {
        v.refusal = Some(format!(
            "a {}-D array {dims:?}, expected a vector or a 2-D matrix",
            dims.len()
        ));
        return Ok(v);
    }
    (v.rows, v.cols) = match dims.as_slice() {
        [r, c] => (*r, *c),
        [r, c, ..] => (*r, *c),
        [r] => (*r, 1),
        [] => (0, 0),
    };
    if numel < 2 {
        return Ok(v);
    }
    let (t, n, tl) = read_tag(r, big)?;
    let dtype = storage_dtype(t).ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("real part of data type {t}, expected a numeric miINT8..miUINT64 type"),
        )
    })?;
    v.dtype = dtype;
    v.data = r.pos;
    let need = numel.saturating_mul(dtype.width() as u64);
    if (n as u64) < need || (tl == 8 && r.pos + need > end) {
        return Err(io::Error::new(
            io::ErrorKind::UnexpectedEof,
            format!("real part holds {n} bytes, {need} expected for {numel} {dtype:?} elements"),
        ));
    }
    Ok(v)
}

/// Opens a MAT-file.
pub fn open_mat(path: &Path, opts: &OpenOptions) -> Result<impl SampleSource + use<>, ImportError> {
    let io_e = |source| ImportError::Io {
        path: path.to_path_buf(),
        source,
    };
    let fmt = |at: String, message: String| ImportError::Format {
        path: path.to_path_buf(),
        at,
        message,
    };
    let mut f = File::open(path).map_err(io_e)?;
    let len = f.metadata().map_err(io_e)?.len();
    let mut head = [0u8; 128];
    if len < 128 || f.read_exact(&mut head).is_err() {
        return Err(fmt(
            "header".into(),
            format!("{len} bytes, less than the 128-byte MAT-file header"),
        ));
    }
    if &head[..8] == b"\x89HDF\r\n\x1a\n" || head[..116].windows(10).any(|w| w == b"MATLAB 7.3") {
        return Err(fmt(
            "header".into(),
            "a MATLAB v7.3 (HDF5) file; save it with `save -v7` (or scipy.io.savemat) to import"
                .into(),
        ));
    }
    let big = match &head[126..128] {
        b"IM" => false,
        b"MI" => true,
        e => {
            return Err(fmt(
                "header".into(),
                format!(
                    "endian indicator {e:?} at byte 126, expected `IM` or `MI`: not a level-5 \
                     MAT-file (a v4 file, or not MATLAB at all)"
                ),
            ));
        }
    };
    let mut vars = Vec::new();
    let mut pos = 128u64;
    while pos + 8 <= len {
        f.seek(SeekFrom::Start(pos)).map_err(io_e)?;
        let (t, n, _) = read_tag(&mut f, big).map_err(io_e)?;
        let at = format!("element at byte {pos}");
        let body = pos + 8;
        if body + n as u64 > len {
            return Err(fmt(
                at,
                format!(
                    "claims {n} bytes but the file ends after {}: the file is truncated",
                    len - body
                ),
            ));
        }
        let bad = |e: io::Error| format!("{e} (the variable is damaged or truncated)");
        match t {
            MI_MATRIX => {
                let mut r = Counting {
                    inner: BufReader::new(&mut f),
                    pos: body,
                };
                let v = parse_matrix(&mut r, big, n as u64).map_err(|e| fmt(at.clone(), bad(e)))?;
                vars.push(v);
                pos = body + pad8(n as u64);
            }
            MI_COMPRESSED => {
                let mut r = Counting {
                    inner: flate2::read::ZlibDecoder::new(BufReader::new((&mut f).take(n as u64))),
                    pos: 0,
                };
                let (it, inn, _) = read_tag(&mut r, big).map_err(|e| fmt(at.clone(), bad(e)))?;
                if it != MI_MATRIX {
                    return Err(fmt(
                        at,
                        format!("compressed element holds type {it}, expected miMATRIX (14)"),
                    ));
                }
                let mut v =
                    parse_matrix(&mut r, big, inn as u64).map_err(|e| fmt(at.clone(), bad(e)))?;
                v.compressed = Some((body, n as u64));
                vars.push(v);
                pos = body + n as u64;
            }
            _ => pos = body + pad8(n as u64),
        }
    }
    let wanted = |name: &str| {
        opts.variables
            .as_ref()
            .is_none_or(|v| v.iter().any(|x| x == name))
    };
    let mut arrays = Vec::new();
    for v in vars {
        if !wanted(&v.name) {
            continue;
        }
        let at = format!("variable `{}`", v.name);
        if let Some(why) = v.refusal {
            return Err(fmt(
                at,
                format!(
                    "{why}{}",
                    if opts.variables.is_none() {
                        " (select the numeric variables with `variables` in the mapping's \
                         [source])"
                    } else {
                        ""
                    }
                ),
            ));
        }
        if v.rows * v.cols < 2 {
            continue;
        }
        let p: PathBuf = path.to_path_buf();
        let data = v.data;
        let open: Opener = match v.compressed {
            None => Box::new(move || {
                let mut f = File::open(&p)?;
                f.seek(SeekFrom::Start(data))?;
                Ok(Box::new(BufReader::with_capacity(1 << 16, f)) as Box<dyn Read>)
            }),
            Some((start, n)) => Box::new(move || {
                let mut f = File::open(&p)?;
                f.seek(SeekFrom::Start(start))?;
                let mut d: Box<dyn Read> = Box::new(flate2::read::ZlibDecoder::new(
                    BufReader::with_capacity(1 << 16, f.take(n)),
                ));
                io::copy(&mut (&mut d).take(data), &mut io::sink())?;
                Ok(d)
            }),
        };
        arrays.push(ArrayInfo {
            name: v.name.clone(),
            at,
            dtype: v.dtype,
            big_endian: big,
            rows: v.rows,
            cols: v.cols,
            fortran: true,
            open,
        });
    }
    if let Some(names) = &opts.variables {
        for n in names {
            if !arrays.iter().any(|a| &a.name == n) {
                return Err(fmt(
                    format!("variable `{n}`"),
                    "no such variable with 2 or more elements in the file".into(),
                ));
            }
        }
    }
    if arrays.is_empty() {
        return Err(fmt(
            "file".into(),
            "no numeric variables with 2 or more elements".into(),
        ));
    }
    Ok(ArraySource::new(path, arrays, opts.layout))
}
