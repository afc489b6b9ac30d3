//! Numeric arrays stored as raw bytes (.npy, .npz members, .mat variables):
//! element types, the channel layout of a 1-D or 2-D array, and one
//! sequential cursor per channel over its own byte stream.

use super::source::{ImportError, SampleSource, SourceChannel};
use super::{Layout, SAMPLE_FORMAT_PROPERTY};
use std::io::{self, Read};
use std::path::{Path, PathBuf};

/// Element type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Dtype {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl Dtype {
    pub(crate) fn width(self) -> usize {
        match self {
            Dtype::I8 | Dtype::U8 => 1,
            Dtype::I16 | Dtype::U16 => 2,
            Dtype::I32 | Dtype::U32 | Dtype::F32 => 4,
            Dtype::I64 | Dtype::U64 | Dtype::F64 => 8,
        }
    }

    /// How the import stores it losslessly (64-bit integers beyond 2^53
    /// are the only values that do not survive f64le).
    pub(crate) fn sample_format(self) -> &'static str {
        match self {
            Dtype::I8 | Dtype::U8 | Dtype::I16 => "s16le",
            Dtype::U16 | Dtype::I32 => "s32le",
            Dtype::F32 => "f32le",
            Dtype::U32 | Dtype::I64 | Dtype::U64 | Dtype::F64 => "f64le",
        }
    }

    /// Decodes one element.
    #[inline]
    pub(crate) fn decode(self, b: &[u8], big: bool) -> f64 {
        macro_rules! num {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                if big {
                    <$t>::from_be_bytes(a) as f64
                } else {
                    <$t>::from_le_bytes(a) as f64
                }
            }};
        }
        match self {
            Dtype::I8 => b[0] as i8 as f64,
            Dtype::U8 => b[0] as f64,
            Dtype::I16 => num!(i16, 2),
            Dtype::U16 => num!(u16, 2),
            Dtype::I32 => num!(i32, 4),
            Dtype::U32 => num!(u32, 4),
            Dtype::I64 => num!(i64, 8),
            Dtype::U64 => num!(u64, 8),
            Dtype::F32 => num!(f32, 4),
            Dtype::F64 => num!(f64, 8),
        }
    }
}

/// Opens a stream positioned at the first byte of an array's data.
pub(crate) type Opener = Box<dyn Fn() -> io::Result<Box<dyn Read>>>;

/// One array: its element type, shape (rows, cols; a vector is (n, 1)),
/// order, and how to reach its bytes.
pub(crate) struct ArrayInfo {
    /// Variable name (channels are `name`, or `name[k]` for several).
    pub name: String,
    /// Where, for messages: "variable `x`", "member `x.npy`".
    pub at: String,
    pub dtype: Dtype,
    pub big_endian: bool,
    pub rows: u64,
    pub cols: u64,
    /// Column-major (Fortran / MATLAB) rather than row-major.
    pub fortran: bool,
    pub open: Opener,
}

struct Cursor {
    array: usize,
    stream: Option<Box<dyn Read>>,
    /// Linear index of the channel's first element; distance between its
    /// consecutive elements.
    base: u64,
    stride: u64,
    remaining: u64,
    total: u64,
    started: bool,
    buf: Vec<u8>,
}

/// Channels of one or more arrays, each read through its own stream.
pub(crate) struct ArraySource {
    path: PathBuf,
    arrays: Vec<ArrayInfo>,
    channels: Vec<SourceChannel>,
    cursors: Vec<Cursor>,
}

fn skip(r: &mut dyn Read, n: u64) -> io::Result<()> {
    let got = io::copy(&mut r.take(n), &mut io::sink())?;
    if got < n {
        return Err(io::Error::new(
            io::ErrorKind::UnexpectedEof,
            "data ends early",
        ));
    }
    Ok(())
}

impl ArraySource {
    /// Lays out the channels of `arrays` per `layout`.
    pub(crate) fn new(path: &Path, arrays: Vec<ArrayInfo>, layout: Layout) -> Self {
        let mut channels = Vec::new();
        let mut cursors = Vec::new();
        for (ai, a) in arrays.iter().enumerate() {
            let rows_are_samples = match layout {
                Layout::Auto => a.rows >= a.cols,
                Layout::RowsAreSamples => true,
                Layout::RowsAreChannels => false,
            };
            let (nch, n) = if rows_are_samples {
                (a.cols, a.rows)
            } else {
                (a.rows, a.cols)
            };
            for c in 0..nch {
                // index of element (r, c): C order r * cols + c, F order c * rows + r
                let (base, stride) = match (a.fortran, rows_are_samples) {
                    (false, true) => (c, a.cols),
                    (false, false) => (c * a.cols, 1),
                    (true, true) => (c * a.rows, 1),
                    (true, false) => (c, a.rows),
                };
                let mut ch = SourceChannel {
                    name: if nch == 1 {
                        a.name.clone()
                    } else {
                        format!("{}[{c}]", a.name)
                    },
                    samples: Some(n),
                    ..Default::default()
                };
                ch.properties.insert(
                    SAMPLE_FORMAT_PROPERTY.into(),
                    a.dtype.sample_format().into(),
                );
                ch.properties
                    .insert("array".into(), format!("{} ({}x{})", a.at, a.rows, a.cols));
                channels.push(ch);
                cursors.push(Cursor {
                    array: ai,
                    stream: None,
                    base,
                    stride,
                    remaining: n,
                    total: n,
                    started: false,
                    buf: Vec::new(),
                });
            }
        }
        ArraySource {
            path: path.to_path_buf(),
            arrays,
            channels,
            cursors,
        }
    }
}

impl SampleSource for ArraySource {
    fn channels(&self) -> &[SourceChannel] {
        &self.channels
    }

    fn read_next(
        &mut self,
        index: usize,
        max: usize,
        out: &mut Vec<f64>,
    ) -> Result<(), ImportError> {
        let Some(cur) = self.cursors.get_mut(index) else {
            return Err(ImportError::Other {
                path: self.path.clone(),
                message: format!("no channel {index}"),
            });
        };
        let a = &self.arrays[cur.array];
        let n = (max as u64).min(cur.remaining);
        if n == 0 {
            cur.stream = None;
            return Ok(());
        }
        let w = a.dtype.width() as u64;
        let path = &self.path;
        let (done, total) = (cur.total - cur.remaining, cur.total);
        let fail = |e: io::Error| {
            if e.kind() == io::ErrorKind::UnexpectedEof || e.kind() == io::ErrorKind::InvalidData {
                ImportError::Format {
                    path: path.clone(),
                    at: a.at.clone(),
                    message: format!(
                        "the data ends (or is damaged: {e}) before sample {done} of {} of this \
                         channel ({}x{} {:?}): the file is truncated",
                        total, a.rows, a.cols, a.dtype
                    ),
                }
            } else {
                ImportError::Io {
                    path: path.clone(),
                    source: e,
                }
            }
        };
        if cur.stream.is_none() {
            let mut s = (a.open)().map_err(fail)?;
            if !cur.started {
                skip(&mut s, cur.base * w).map_err(fail)?;
            }
            cur.started = true;
            cur.stream = Some(s);
        }
        let s = cur.stream.as_mut().expect("opened above");
        // n elements: (n - 1) full strides plus one element; the gap to the
        // next element is skipped at the next call.
        let step = (cur.stride * w) as usize;
        let bytes = (n as usize - 1) * step + w as usize;
        cur.buf.resize(bytes, 0);
        s.read_exact(&mut cur.buf).map_err(fail)?;
        out.reserve(n as usize);
        for k in 0..n as usize {
            out.push(a.dtype.decode(&cur.buf[k * step..], a.big_endian));
        }
        cur.remaining -= n;
        if cur.remaining > 0 && cur.stride > 1 {
            skip(s, (cur.stride - 1) * w).map_err(fail)?;
        }
        if cur.remaining == 0 {
            cur.stream = None;
        }
        Ok(())
    }
}
