//! NumPy `.npy` (format versions 1, 2 and 3) and `.npz` (a zip of `.npy`
//! members, stored or deflated, zip64 included).
//!
//! The `.npy` header (magic, version, the Python-literal dict `{'descr':
//! '<f8', 'fortran_order': False, 'shape': (25000, 4), }`) is parsed by
//! `npyz`; the `.npz` central directory and local headers (zip64 sizes and
//! offsets included) by the `zip` crate. Vectors are one channel; 2-D arrays
//! one channel per column or row (see [`Layout`](super::Layout)). Each
//! channel is read through its own stream (a seek into the file, or its own
//! inflater over the member's bytes), so memory stays bounded whatever the
//! array size.

use super::OpenOptions;
use super::array::{ArrayInfo, ArraySource, Dtype, Opener};
use super::source::{ImportError, SampleSource};
use npyz::{DType, Endianness, Order, TypeChar, TypeStr};
use std::fs::File;
use std::io::{self, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use zip::CompressionMethod;

/// What the importer needs from a `.npy` header.
#[derive(Clone, Debug, PartialEq)]
struct NpyHeader {
    /// `descr` as numpy writes it, e.g. `<f8` (for messages).
    descr: String,
    dtype: Dtype,
    big_endian: bool,
    fortran_order: bool,
    shape: Vec<u64>,
    /// Bytes from the start of the `.npy` to the first element.
    data_offset: u64,
}

/// Longest header text accepted: numpy writes well under 1 KB for any
/// array; the cap keeps a damaged length field from allocating gigabytes.
const MAX_HEADER_TEXT: u64 = 1 << 20;

/// Counts the bytes read through it (the header's length in the stream).
struct Counting<R> {
    inner: R,
    n: u64,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let k = self.inner.read(buf)?;
        self.n += k as u64;
        Ok(k)
    }
}

/// Parses the `.npy` header at the start of `r` through `npyz`. The outer
/// `Err` is an I/O failure; the inner one says what is wrong with the
/// header.
fn read_header(r: &mut dyn Read) -> io::Result<Result<NpyHeader, String>> {
    // The fixed prefix (magic, version, text length) is checked first so
    // that a damaged length is refused before anything is allocated.
    let mut pre = [0u8; 12];
    let mut got = 0;
    while got < pre.len() {
        match r.read(&mut pre[got..])? {
            0 => break,
            k => got += k,
        }
    }
    if got < 10 || &pre[..6] != b"\x93NUMPY" {
        return Ok(Err(
            "not a .npy array (expected the magic bytes \\x93NUMPY)".into(),
        ));
    }
    let text_len = match pre[6] {
        1 => u64::from(u16::from_le_bytes([pre[8], pre[9]])),
        2 | 3 if got == 12 => u64::from(u32::from_le_bytes([pre[8], pre[9], pre[10], pre[11]])),
        2 | 3 => return Ok(Err("header cut short: the file is truncated".into())),
        v => return Ok(Err(format!("format version {v}, expected 1, 2 or 3"))),
    };
    if text_len > MAX_HEADER_TEXT {
        return Ok(Err(format!(
            "header of {text_len} bytes, expected at most {MAX_HEADER_TEXT}: damaged"
        )));
    }
    let mut c = Counting {
        inner: (&pre[..got]).chain(r.take(text_len + 12 - got as u64)),
        n: 0,
    };
    let h = match npyz::NpyHeader::from_reader(&mut c) {
        Ok(h) => h,
        Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => {
            return Ok(Err(format!(
                "header of {text_len} bytes cut short: the file is truncated"
            )));
        }
        Err(e) if e.kind() == io::ErrorKind::InvalidData => {
            return Ok(Err(format!(
                "damaged header ({e}); expected a dict of 'descr', 'fortran_order' and 'shape'"
            )));
        }
        Err(e) => return Err(e),
    };
    let dtype = h.dtype();
    let descr = match &dtype {
        DType::Plain(t) => t.to_string(),
        d => d.descr(),
    };
    let (dtype, big_endian) = match &dtype {
        DType::Plain(t) => match dtype_of(t) {
            Ok(v) => v,
            Err(m) => return Ok(Err(m)),
        },
        _ => {
            return Ok(Err(format!(
                "descr `{}` is not a simple type (structured arrays are not waveforms)",
                descr.chars().take(80).collect::<String>()
            )));
        }
    };
    Ok(Ok(NpyHeader {
        descr,
        dtype,
        big_endian,
        fortran_order: h.order() == Order::Fortran,
        shape: h.shape().to_vec(),
        data_offset: c.n,
    }))
}

/// `<f8` -> (f64, little-endian): the real number types a waveform can be.
fn dtype_of(t: &TypeStr) -> Result<(Dtype, bool), String> {
    let dt = match (t.type_char(), t.size_field()) {
        (TypeChar::Float, 8) => Dtype::F64,
        (TypeChar::Float, 4) => Dtype::F32,
        (TypeChar::Int, 1) => Dtype::I8,
        (TypeChar::Uint, 1) => Dtype::U8,
        (TypeChar::Int, 2) => Dtype::I16,
        (TypeChar::Uint, 2) => Dtype::U16,
        (TypeChar::Int, 4) => Dtype::I32,
        (TypeChar::Uint, 4) => Dtype::U32,
        (TypeChar::Int, 8) => Dtype::I64,
        (TypeChar::Uint, 8) => Dtype::U64,
        _ => {
            return Err(format!(
                "element type `{t}`, expected a real number type (<f8, <f4, <i2, <i4, <i8, \
                 u1, ...)"
            ));
        }
    };
    Ok((dt, t.endianness() == Endianness::Big))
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
    let (dtype, big_endian) = (h.dtype, h.big_endian);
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

/// Opens a `.npy` file: channel `stem` (or `stem[k]`).
pub fn open_npy(path: &Path, opts: &OpenOptions) -> Result<impl SampleSource + use<>, ImportError> {
    let io = io_err(path);
    let mut f = BufReader::new(File::open(path).map_err(&io)?);
    let len = f.get_ref().metadata().map_err(&io)?.len();
    let h = read_header(&mut f)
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

/// The zip crate's error on the archive's directory, in our words.
fn zip_dir_err(path: &Path, e: zip::result::ZipError) -> ImportError {
    use zip::result::ZipError;
    match e {
        ZipError::Io(source) => ImportError::Io {
            path: path.to_path_buf(),
            source,
        },
        ZipError::InvalidArchive(m)
            if m.contains("end of central directory") || m.contains("EOCD") =>
        {
            format_err(
                path,
                "zip directory",
                format!(
                    "no end-of-central-directory record: not a zip (.npz) file, or truncated \
                     ({m})"
                ),
            )
        }
        e => format_err(
            path,
            "zip directory",
            format!("damaged or unsupported zip (.npz) archive: {e}"),
        ),
    }
}

/// Opens a `.npz` file: one channel per vector member (`DE.npy` -> `DE`),
/// `name[k]` for 2-D members; members with fewer than 2 elements are
/// skipped. The directory and each member's header are read through the
/// `zip` crate; a channel's samples stream from the member's data (stored:
/// a seek into the file; deflated: an inflater of its own), never the
/// whole member in memory.
pub fn open_npz(path: &Path, opts: &OpenOptions) -> Result<impl SampleSource + use<>, ImportError> {
    let io = io_err(path);
    let f = File::open(path).map_err(&io)?;
    let file_len = f.metadata().map_err(&io)?.len();
    let mut zip = zip::ZipArchive::new(BufReader::new(f)).map_err(|e| zip_dir_err(path, e))?;
    let mut arrays = Vec::new();
    for i in 0..zip.len() {
        let entry = zip.by_index_data(i).map_err(|e| zip_dir_err(path, e))?;
        let name = String::from_utf8_lossy(entry.name_raw()).to_string();
        let Some(var) = name.strip_suffix(".npy").map(str::to_string) else {
            continue;
        };
        if let Some(v) = &opts.variables
            && !v.contains(&var)
        {
            continue;
        }
        let at = format!("member `{name}`");
        let method = entry.compression();
        let (comp, size, encrypted) = (entry.compressed_size(), entry.size(), entry.encrypted());
        if encrypted {
            return Err(format_err(
                path,
                &at,
                "encrypted, expected a plain member".into(),
            ));
        }
        if method != CompressionMethod::Stored && method != CompressionMethod::Deflated {
            return Err(format_err(
                path,
                &at,
                format!("compression method {method}, expected 0 (stored) or 8 (deflate)"),
            ));
        }
        let mut member = zip.by_index(i).map_err(|e| {
            format_err(
                path,
                &at,
                format!("damaged local header, or its data beyond the end: truncated ({e})"),
            )
        })?;
        let Some(start) = member.data_start() else {
            return Err(format_err(path, &at, "damaged local header".into()));
        };
        if start.saturating_add(comp) > file_len {
            return Err(format_err(
                path,
                &at,
                format!(
                    "{comp} bytes of data at {start} beyond the {file_len}-byte file: truncated"
                ),
            ));
        }
        let h = read_header(&mut member)
            .map_err(|err| format_err(path, &at, format!("cannot read its header: {err}")))?
            .map_err(|m| format_err(path, &at, m))?;
        drop(member);
        let off = h.data_offset;
        let deflated = method == CompressionMethod::Deflated;
        let data_len = if deflated {
            size.saturating_sub(off)
        } else {
            comp.saturating_sub(off)
        };
        let p: PathBuf = path.to_path_buf();
        // A stream of the member's elements (its bytes after the header).
        let open: Opener = Box::new(move || {
            let mut f = File::open(&p)?;
            if deflated {
                f.seek(SeekFrom::Start(start))?;
                let mut d: Box<dyn Read> = Box::new(flate2::read::DeflateDecoder::new(
                    BufReader::with_capacity(1 << 16, f.take(comp)),
                ));
                io::copy(&mut (&mut d).take(off), &mut io::sink())?;
                Ok(d)
            } else {
                f.seek(SeekFrom::Start(start + off))?;
                Ok(Box::new(BufReader::with_capacity(
                    1 << 16,
                    f.take(comp.saturating_sub(off)),
                )))
            }
        });
        let info = array_info(path, &var, &at, &h, Some(data_len), open)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn npy_v(version: u8, dict: &str) -> Vec<u8> {
        let mut v = b"\x93NUMPY".to_vec();
        v.extend([version, 0]);
        let mut text = dict.to_string();
        let pre = if version == 1 { 10 } else { 12 };
        while !(pre + text.len() + 1).is_multiple_of(64) {
            text.push(' ');
        }
        text.push('\n');
        if version == 1 {
            v.extend((text.len() as u16).to_le_bytes());
        } else {
            v.extend((text.len() as u32).to_le_bytes());
        }
        v.extend(text.as_bytes());
        v
    }

    /// Versions 1-3 give the same header; the data starts right after it
    /// (64-byte aligned as numpy pads it).
    #[test]
    fn npy_headers_of_every_version_parse() {
        for version in [1u8, 2, 3] {
            let b = npy_v(
                version,
                "{'descr': '>i2', 'fortran_order': True, 'shape': (3, 7), }",
            );
            let h = read_header(&mut &b[..]).unwrap().unwrap();
            assert_eq!(h.data_offset, b.len() as u64);
            assert_eq!(h.data_offset % 64, 0);
            assert_eq!((h.dtype, h.big_endian), (Dtype::I16, true));
            assert!(h.fortran_order);
            assert_eq!(h.shape, [3, 7]);
            assert_eq!(h.descr, ">i2");
        }
    }

    #[test]
    fn npy_header_errors_say_what_was_expected() {
        let err = |b: &[u8]| read_header(&mut &b[..]).unwrap().unwrap_err();
        assert!(err(b"PK\x03\x04 not npy").contains("expected the magic bytes"));
        assert!(err(&npy_v(4, "{}")).contains("format version 4, expected 1, 2 or 3"));
        let mut huge = npy_v(2, "{}");
        huge[8..12].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(err(&huge).contains("expected at most"));
        let full = npy_v(
            1,
            "{'descr': '<f8', 'fortran_order': False, 'shape': (4,), }",
        );
        assert!(err(&full[..30]).contains("cut short: the file is truncated"));
        let m = err(&npy_v(
            1,
            "{'descr': '<c16', 'fortran_order': False, 'shape': (4,), }",
        ));
        assert!(
            m.contains("element type `<c16`, expected a real number type"),
            "{m}"
        );
        let m = err(&npy_v(
            1,
            "{'descr': [('a', '<f8'), ('b', '<i4')], 'fortran_order': False, 'shape': (4,), }",
        ));
        assert!(m.contains("not a simple type"), "{m}");
        let m = err(&npy_v(1, "{'descr': '<f8', 'shape': (4,), }"));
        assert!(m.contains("fortran_order"), "{m}");
        let m = err(&npy_v(
            1,
            "{'descr': '<f8', 'fortran_order': False, 'shape': 7, }",
        ));
        assert!(m.contains("damaged header"), "{m}");
    }
}
