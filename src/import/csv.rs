//! Delimited text: a header row of column names (`name`, `name (unit)` or
//! `name [unit]`), then one row per sample instant.
//!
//! Fields are split by the `csv` crate (RFC 4180: quoted fields with
//! delimiters, doubled quotes and line breaks inside; LF or CRLF line
//! ends); files whose columns are runs of blanks are split per line. What
//! sits on top is ours: the delimiter (tab, `;`, `,`, `|`, blanks) and the
//! decimal separator (`.` or `,`, as European loggers write with `;`) are
//! detected from the header and the first data rows unless given; a time
//! column (named `time`, `t`, `timestamp`, `time (s)`, `time [ms]`, ...)
//! gives the sample rate and must be uniform; units come from the header
//! cells. Rows are parsed in batches into per-channel queues, so channels
//! read in step (as the import does) hold a bounded amount.

use super::source::{ImportError, SampleSource, SourceChannel};
use super::{OpenOptions, SAMPLE_FORMAT_PROPERTY};
use std::collections::VecDeque;
use std::fs::File;
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Rows parsed per refill of the queues.
const BATCH_ROWS: usize = 4096;
/// Data rows looked at to detect the delimiter and decimal separator.
const PEEK_ROWS: usize = 20;
/// Bytes at the start of the file looked at for the header and those rows.
const PEEK_BYTES: u64 = 1 << 20;
/// Rows used to measure the sample rate from the time column.
const RATE_ROWS: usize = 1024;

/// Where the data rows come from.
enum Rows {
    /// One delimiter byte: the `csv` crate's reader.
    Csv {
        reader: csv::Reader<File>,
        record: csv::ByteRecord,
    },
    /// Runs of blanks (spaces or tabs): one row per line.
    Blanks {
        reader: BufReader<File>,
        buf: Vec<u8>,
        /// Lines read so far.
        lines: u64,
    },
}

/// A CSV file open for reading.
pub struct CsvSource {
    path: PathBuf,
    rows_in: Rows,
    channels: Vec<SourceChannel>,
    /// Column of each channel.
    cols: Vec<usize>,
    ncols: usize,
    header_line: u64,
    /// Lines before the first data line (the header's last line).
    line_base: u64,
    delimiter: u8,
    decimal: u8,
    time_col: Option<usize>,
    /// Seconds per time-column unit.
    time_factor: f64,
    /// (t of row 0, dt) once measured.
    clock: Option<(f64, f64)>,
    /// Sample rate from the time column, Hz.
    rate: f64,
    /// Time values (and their lines) of the first rows, until the rate is
    /// measured.
    first_times: Vec<(f64, u64)>,
    rows: u64,
    /// Line of the last row read.
    line: u64,
    queues: Vec<VecDeque<f64>>,
    done: bool,
    cell: Vec<u8>,
    values: Vec<f64>,
}

/// `name (unit)` / `name [unit]` -> (name, unit).
fn split_unit(h: &str) -> (String, Option<String>) {
    let h = h.trim();
    for (open, close) in [('(', ')'), ('[', ']')] {
        if h.ends_with(close)
            && let Some(i) = h.rfind(open)
        {
            let name = h[..i].trim();
            let unit = h[i + 1..h.len() - 1].trim();
            if !name.is_empty() && !unit.is_empty() {
                return (name.to_string(), Some(unit.to_string()));
            }
        }
    }
    (h.to_string(), None)
}

/// First characters that a spreadsheet reads as a formula.
const FORMULA_START: [char; 6] = ['=', '+', '-', '@', '\t', '\r'];

/// One field as the `csv` crate writes it with delimiter `delim`: quoted
/// (RFC 4180) when it holds the delimiter, `"` or a line break, or always
/// when `always`.
pub fn csv_quoted(s: &str, delim: u8, always: bool) -> String {
    if s.is_empty() && !always {
        return String::new(); // (a record of one empty field would be `""`)
    }
    let mut w = csv::WriterBuilder::new()
        .delimiter(delim)
        .quote_style(if always {
            csv::QuoteStyle::Always
        } else {
            csv::QuoteStyle::Necessary
        })
        .from_writer(Vec::new());
    // A record of one field (the quote closes with the record), its line
    // end taken off. Writing to memory cannot fail.
    let mut bytes = w
        .write_record([s])
        .ok()
        .and_then(|()| w.into_inner().ok())
        .unwrap_or_default();
    if bytes.last() == Some(&b'\n') {
        bytes.pop();
    }
    String::from_utf8(bytes).unwrap_or_default()
}

/// A text cell for CSV: quoted per RFC 4180 (by the `csv` crate) when it
/// holds the delimiter, `"`, a line break or leading/trailing blanks, and
/// with a `'` put before a leading `=`, `+`, `-`, `@`, tab or CR so that a
/// spreadsheet does not run it as a formula (OWASP). The importer takes the
/// `'` off again ([`header_cell`]).
pub fn text_cell(s: &str, delim: char) -> String {
    let needs_mark = s.starts_with(FORMULA_START)
        || (s.starts_with('\'') && s[1..].starts_with(FORMULA_START.as_slice()))
        || s.starts_with("''");
    let s = if needs_mark {
        format!("'{s}")
    } else {
        s.to_string()
    };
    let mut d = [0u8; 4];
    let d = delim.encode_utf8(&mut d).as_bytes();
    if d.len() != 1 {
        // Not a one-byte delimiter: RFC 4180 quoting of everything.
        return format!("\"{}\"", s.replace('"', "\"\""));
    }
    csv_quoted(&s, d[0], s.trim() != s)
}

/// A header cell as read (unquoted by the `csv` crate) to a column name:
/// blanks around it trimmed, a `"name"` written after blanks (`a, "b"`)
/// unquoted, and the `'` that [`text_cell`] puts before a formula
/// character taken off.
fn header_cell(raw: &[u8]) -> String {
    let c = String::from_utf8_lossy(raw);
    let mut t = c.trim().to_string();
    if c.starts_with([' ', '\t']) && t.len() >= 2 && t.starts_with('"') && t.ends_with('"') {
        t = t[1..t.len() - 1].replace("\"\"", "\"");
    }
    match t.strip_prefix('\'') {
        Some(r) if r.starts_with(FORMULA_START) || r.starts_with('\'') => r.to_string(),
        _ => t,
    }
}

/// Whether a field is empty or blanks only.
fn blank(f: &[u8]) -> bool {
    f.iter().all(|b| matches!(b, b' ' | b'\t' | b'\r' | b'\n'))
}

/// The fields of a record that count: with a tab delimiter trailing blank
/// fields are dropped (loggers end lines with a tab); a record that is one
/// blank field is a blank line (0).
fn used_fields(rec: &csv::ByteRecord, delim: u8) -> usize {
    let mut n = rec.len();
    if delim == b'\t' {
        while n > 0 && blank(&rec[n - 1]) {
            n -= 1;
        }
    } else if n == 1 && blank(&rec[0]) {
        n = 0;
    }
    n
}

/// A `csv` reader of the data after the header, with `delim`.
fn csv_builder(delim: u8) -> csv::ReaderBuilder {
    let mut b = csv::ReaderBuilder::new();
    b.delimiter(delim)
        .has_headers(false)
        .flexible(true)
        .buffer_capacity(1 << 16);
    b
}

/// The header and first rows of the file's start as one delimiter splits
/// them.
struct Sample {
    /// Header cells (column names, unquoted and trimmed).
    header: Vec<String>,
    /// Bytes of the header (to the start of the first data line), and its
    /// lines.
    header_bytes: u64,
    header_lines: u64,
    /// The first non-blank data rows: their fields.
    rows: Vec<Vec<Vec<u8>>>,
    /// Whether the file ends inside the header's quotes.
    open_quote: bool,
}

/// Splits `body` (the file from the header on, cut at a line end) with
/// delimiter `delim` (`b' '`: runs of blanks).
fn sample(body: &[u8], delim: u8, complete: bool) -> Sample {
    if delim == b' ' {
        return sample_blanks(body);
    }
    let mut r = csv_builder(delim).from_reader(body);
    let mut rec = csv::ByteRecord::new();
    let mut header = Vec::new();
    let ok = r.read_byte_record(&mut rec).unwrap_or(false);
    if ok {
        let n = used_fields(&rec, delim);
        header = rec.iter().take(n).map(header_cell).collect();
    }
    let pos = r.position().clone();
    let end_quote = ok && pos.byte() as usize >= body.len() && complete;
    let open_quote = end_quote && body.iter().filter(|&&b| b == b'"').count() % 2 == 1;
    let mut rows = Vec::new();
    while rows.len() < PEEK_ROWS && r.read_byte_record(&mut rec).unwrap_or(false) {
        let n = used_fields(&rec, delim);
        if n > 0 {
            rows.push(rec.iter().take(n).map(<[u8]>::to_vec).collect());
        }
    }
    Sample {
        header,
        header_bytes: pos.byte(),
        header_lines: pos.line().saturating_sub(1),
        rows,
        open_quote,
    }
}

/// [`sample`] for columns separated by runs of blanks: the header is one
/// line (its cells may be quoted), each row one line.
fn sample_blanks(body: &[u8]) -> Sample {
    let mut lines = body.split_inclusive(|&b| b == b'\n');
    let first = lines.next().unwrap_or_default();
    let header = blank_cells(first);
    let rows = lines
        .map(|l| {
            l.split(|&b| matches!(b, b' ' | b'\t' | b'\r' | b'\n'))
                .filter(|f| !f.is_empty())
                .map(<[u8]>::to_vec)
                .collect::<Vec<_>>()
        })
        .filter(|r| !r.is_empty())
        .take(PEEK_ROWS)
        .collect();
    Sample {
        header,
        header_bytes: first.len() as u64,
        header_lines: u64::from(first.ends_with(b"\n")),
        rows,
        open_quote: false,
    }
}

/// The cells of a header line whose columns are runs of blanks; quoted
/// names (with blanks inside) are unquoted by the `csv` crate.
fn blank_cells(line: &[u8]) -> Vec<String> {
    let text = String::from_utf8_lossy(line);
    if !text.contains('"') {
        return text.split_whitespace().map(str::to_string).collect();
    }
    let mut r = csv_builder(b' ').from_reader(text.trim().as_bytes());
    let mut rec = csv::ByteRecord::new();
    let mut out = Vec::new();
    if r.read_byte_record(&mut rec).unwrap_or(false) {
        out = rec
            .iter()
            .filter(|f| !f.is_empty())
            .map(header_cell)
            .collect();
    }
    out
}

fn is_time_name(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    matches!(
        n.as_str(),
        "time" | "t" | "timestamp" | "time_s" | "times" | "seconds" | "sec" | "elapsed"
    ) || n.starts_with("time ")
        || n.starts_with("time_")
}

/// Exact powers of ten representable in f64.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// Clinger's fast path: a decimal `[+-]digits[.digits][(e|E)[+-]digits]`
/// with at most 19 significant digits whose value is `m * 10^e` with
/// `m <= 2^53` and `|e| <= 22` is one correctly rounded multiplication or
/// division of two exact doubles. `None` for anything else (the caller
/// falls back to the standard parser).
#[inline]
fn parse_fast(s: &[u8], decimal: u8) -> Option<f64> {
    match parse_prefix(s, decimal) {
        Some((v, n)) if n == s.len() => Some(v),
        _ => None,
    }
}

/// [`parse_fast`] on the longest numeric prefix of `s`: (value, bytes used).
#[inline]
fn parse_prefix(s: &[u8], decimal: u8) -> Option<(f64, usize)> {
    let mut i = 0;
    let neg = match s.first() {
        Some(b'-') => {
            i = 1;
            true
        }
        Some(b'+') => {
            i = 1;
            false
        }
        _ => false,
    };
    let mut mant: u64 = 0;
    let mut sig = 0u32;
    let mut exp: i32 = 0;
    let mut digits = 0;
    while i < s.len() && s[i].is_ascii_digit() {
        mant = mant.wrapping_mul(10).wrapping_add((s[i] - b'0') as u64);
        sig += (mant != 0) as u32;
        digits += 1;
        i += 1;
    }
    if i < s.len() && s[i] == decimal {
        i += 1;
        while i < s.len() && s[i].is_ascii_digit() {
            mant = mant.wrapping_mul(10).wrapping_add((s[i] - b'0') as u64);
            sig += (mant != 0) as u32;
            exp -= 1;
            digits += 1;
            i += 1;
        }
    }
    if digits == 0 || sig > 19 {
        return None;
    }
    if i < s.len() && (s[i] == b'e' || s[i] == b'E') {
        i += 1;
        let eneg = match s.get(i) {
            Some(b'-') => {
                i += 1;
                true
            }
            Some(b'+') => {
                i += 1;
                false
            }
            _ => false,
        };
        let start = i;
        let mut e: i32 = 0;
        while i < s.len() && s[i].is_ascii_digit() && i - start < 5 {
            e = e * 10 + (s[i] - b'0') as i32;
            i += 1;
        }
        if i == start {
            return None;
        }
        exp += if eneg { -e } else { e };
    }
    if mant > 1 << 53 || !(-22..=22).contains(&exp) {
        return None;
    }
    let m = mant as f64;
    let v = if exp >= 0 {
        m * POW10[exp as usize]
    } else {
        m / POW10[(-exp) as usize]
    };
    Some((if neg { -v } else { v }, i))
}

/// Parses one numeric cell (bytes, trimmed) with the given decimal mark.
#[inline]
fn parse_cell(raw: &[u8], decimal: u8, scratch: &mut Vec<u8>) -> Option<f64> {
    let mut s = raw;
    while let [b' ' | b'\t' | b'\r', rest @ ..] = s {
        s = rest;
    }
    while let [rest @ .., b' ' | b'\t' | b'\r'] = s {
        s = rest;
    }
    if let [b'"', inner @ .., b'"'] = s {
        s = inner;
    }
    if let Some(v) = parse_fast(s, decimal) {
        return Some(v);
    }
    if decimal == b',' {
        scratch.clear();
        scratch.extend(s.iter().map(|&b| if b == b',' { b'.' } else { b }));
        s = scratch;
    }
    if s.is_empty() {
        return None;
    }
    std::str::from_utf8(s).ok()?.parse::<f64>().ok()
}

impl CsvSource {
    /// Opens `path`, reads its header and the first rows.
    pub fn open(path: &Path, opts: &OpenOptions) -> Result<Self, ImportError> {
        let io = |source| ImportError::Io {
            path: path.to_path_buf(),
            source,
        };
        let fmt = |line: u64, message: String| ImportError::Format {
            path: path.to_path_buf(),
            at: format!("line {line}"),
            message,
        };
        let mut head = Vec::new();
        File::open(path)
            .map_err(io)?
            .take(PEEK_BYTES)
            .read_to_end(&mut head)
            .map_err(io)?;
        let complete = (head.len() as u64) < PEEK_BYTES;
        // Header: the first line that is neither blank nor a `#` comment.
        let mut start = 0usize;
        let mut line = 0u64;
        loop {
            if start >= head.len() {
                return Err(fmt(
                    line.max(1),
                    "no header row (expected a row of column names)".into(),
                ));
            }
            if start == 0 && head.starts_with("\u{feff}".as_bytes()) {
                start = 3;
            }
            let end = head[start..]
                .iter()
                .position(|&b| b == b'\n')
                .map_or(head.len(), |p| start + p + 1);
            let text = String::from_utf8_lossy(&head[start..end]);
            let text = text.trim();
            if !text.is_empty() && !text.starts_with('#') {
                break;
            }
            line += 1;
            start = end;
        }
        let header_line = line + 1;
        // The rows looked at: up to the last whole line in the buffer.
        let mut body = &head[start..];
        if !complete && let Some(p) = body.iter().rposition(|&b| b == b'\n') {
            body = &body[..=p];
        }
        let delimiter = match opts.delimiter {
            Some(d) => d,
            None => detect_delimiter(body, complete),
        };
        let s = sample(body, delimiter, complete);
        if s.open_quote {
            return Err(fmt(
                header_line,
                "the header ends inside a quoted name".into(),
            ));
        }
        let decimal = match opts.decimal {
            Some(d) => d,
            None => {
                let cells = || s.rows.iter().flatten();
                if delimiter != b','
                    && cells().any(|c| c.contains(&b','))
                    && !cells().any(|c| c.contains(&b'.'))
                {
                    b','
                } else {
                    b'.'
                }
            }
        };
        if decimal == delimiter {
            return Err(fmt(
                header_line,
                format!(
                    "the decimal separator `{}` is also the delimiter",
                    decimal as char
                ),
            ));
        }
        let raw: Vec<String> = s.header.clone();
        let names: Vec<(String, Option<String>)> = raw.iter().map(|h| split_unit(h)).collect();
        if names
            .iter()
            .any(|(n, _)| n.parse::<f64>().is_ok() || n.replace(',', ".").parse::<f64>().is_ok())
        {
            let first = body
                .split(|&b| b == b'\n')
                .next()
                .map(String::from_utf8_lossy)
                .unwrap_or_default();
            return Err(fmt(
                header_line,
                format!(
                    "expected a header row of column names, found `{}`",
                    first.trim()
                ),
            ));
        }
        let ncols = names.len();
        let time_col = match opts.time_column.as_deref() {
            Some("none") => None,
            Some(t) => Some(
                names
                    .iter()
                    .zip(&raw)
                    .position(|((n, _), r)| n == t || *r == t)
                    .ok_or_else(|| {
                        fmt(
                            header_line,
                            format!(
                                "no time column `{t}` (columns: {})",
                                names
                                    .iter()
                                    .map(|(n, _)| n.as_str())
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            ),
                        )
                    })?,
            ),
            None => names.iter().position(|(n, _)| is_time_name(n)),
        };
        let time_factor = match time_col.and_then(|c| names[c].1.as_deref()) {
            Some("ms") => 1e-3,
            Some("us") | Some("µs") => 1e-6,
            Some("ns") => 1e-9,
            Some("min") => 60.0,
            _ => 1.0,
        };
        let mut channels = Vec::new();
        let mut cols = Vec::new();
        for (i, (n, u)) in names.iter().enumerate() {
            if Some(i) == time_col {
                continue;
            }
            let mut ch = SourceChannel {
                name: if n.is_empty() {
                    format!("column{}", i + 1)
                } else {
                    n.clone()
                },
                unit: u.clone(),
                ..Default::default()
            };
            ch.properties.insert("column".into(), (i + 1).to_string());
            ch.properties
                .insert(SAMPLE_FORMAT_PROPERTY.into(), "f64le".into());
            channels.push(ch);
            cols.push(i);
        }
        if channels.is_empty() {
            return Err(fmt(
                header_line,
                "no data columns besides the time column".into(),
            ));
        }
        if channels.len() > super::MAX_CHANNELS {
            return Err(fmt(
                header_line,
                format!(
                    "{} data columns; an import takes at most {} channels (is the file \
                     transposed, with time along a row?)",
                    channels.len(),
                    super::MAX_CHANNELS
                ),
            ));
        }
        // The data rows: from the end of the header on.
        let mut file = File::open(path).map_err(io)?;
        file.seek(SeekFrom::Start(start as u64 + s.header_bytes))
            .map_err(io)?;
        let rows_in = if delimiter == b' ' {
            Rows::Blanks {
                reader: BufReader::with_capacity(1 << 20, file),
                buf: Vec::new(),
                lines: 0,
            }
        } else {
            Rows::Csv {
                reader: csv_builder(delimiter).from_reader(file),
                record: csv::ByteRecord::new(),
            }
        };
        let line_base = line + s.header_lines;
        let n = channels.len();
        let mut s = CsvSource {
            path: path.to_path_buf(),
            rows_in,
            channels,
            cols,
            ncols,
            header_line,
            line_base,
            delimiter,
            decimal,
            time_col,
            time_factor,
            clock: None,
            rate: 0.0,
            first_times: Vec::new(),
            rows: 0,
            line: line_base,
            queues: vec![VecDeque::new(); n],
            done: false,
            cell: Vec::new(),
            values: vec![0.0; ncols],
        };
        for ch in &mut s.channels {
            ch.properties
                .insert("delimiter".into(), (delimiter as char).to_string());
            ch.properties
                .insert("decimal".into(), (decimal as char).to_string());
        }
        if s.time_col.is_some() {
            while s.clock.is_none() && !s.done {
                s.fill()?;
            }
            if let Some((t0, _)) = s.clock {
                for ch in &mut s.channels {
                    ch.sample_rate_hz = Some(s.rate);
                    ch.start_time = Some(format!("{t0} s"));
                }
            }
        }
        Ok(s)
    }

    fn err(&self, line: u64, message: String) -> ImportError {
        ImportError::Format {
            path: self.path.clone(),
            at: format!("line {line}"),
            message,
        }
    }

    /// Measures the sample interval from the first rows' times.
    fn measure_clock(&mut self) -> Result<(), ImportError> {
        let t: Vec<f64> = self.first_times.iter().map(|&(t, _)| t).collect();
        if t.len() < 2 {
            return Err(self.err(
                self.line,
                "fewer than 2 rows: cannot tell the sample rate from the time column".into(),
            ));
        }
        let dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
        if !(dt > 0.0) || !dt.is_finite() {
            return Err(self.err(
                self.first_times[0].1,
                format!(
                    "the time column does not increase ({} s .. {} s over the first {} rows)",
                    t[0],
                    t[t.len() - 1],
                    t.len()
                ),
            ));
        }
        // Times printed with a few decimals: snap a rate within 1e-6 of an
        // integer number of Hz to it.
        let fs = 1.0 / dt;
        if (fs - fs.round()).abs() < 1e-6 * fs {
            self.rate = fs.round();
            self.clock = Some((t[0], 1.0 / fs.round()));
        } else {
            self.rate = fs;
            self.clock = Some((t[0], dt));
        }
        let first = std::mem::take(&mut self.first_times);
        for (k, &(tk, line)) in first.iter().enumerate() {
            self.check_time(k as u64, tk, line)?;
        }
        Ok(())
    }

    fn check_time(&self, row: u64, t: f64, line: u64) -> Result<(), ImportError> {
        let Some((t0, dt)) = self.clock else {
            return Ok(());
        };
        let want = t0 + row as f64 * dt;
        if !((t - want).abs() <= 0.25 * dt) {
            return Err(self.err(
                line,
                format!(
                    "time {t} s, expected {want} s: samples must be uniform at {} Hz (measured \
                     from the first rows)",
                    self.rate
                ),
            ));
        }
        Ok(())
    }

    /// Parses up to [`BATCH_ROWS`] rows into the queues.
    fn fill(&mut self) -> Result<(), ImportError> {
        let mut rows = 0;
        // Fewer rows per batch for wide files: memory per batch is bounded
        // by MAX_ROUND_SAMPLES values whatever the column count.
        let batch = BATCH_ROWS
            .min(super::MAX_ROUND_SAMPLES / self.ncols.max(1))
            .max(1);
        let io = |path: &Path, source| ImportError::Io {
            path: path.to_path_buf(),
            source,
        };
        while rows < batch {
            // The next row's fields, parsed into `values`.
            let parsed = match &mut self.rows_in {
                Rows::Csv { reader, record } => {
                    let more =
                        reader
                            .read_byte_record(record)
                            .map_err(|e| match e.into_kind() {
                                csv::ErrorKind::Io(source) => io(&self.path, source),
                                k => ImportError::Format {
                                    path: self.path.clone(),
                                    at: format!("line {}", self.line + 1),
                                    message: format!("{k:?}"),
                                },
                            })?;
                    if !more {
                        None
                    } else {
                        self.line = self.line_base + record.position().map_or(0, |p| p.line());
                        let n = used_fields(record, self.delimiter);
                        if n == 0 {
                            continue; // blank line
                        }
                        Some(parse_row(
                            record.iter().take(n),
                            self.decimal,
                            &mut self.values,
                            &mut self.cell,
                        ))
                    }
                }
                Rows::Blanks { reader, buf, lines } => {
                    buf.clear();
                    let got = reader
                        .read_until(b'\n', buf)
                        .map_err(|source| io(&self.path, source))?;
                    if got == 0 {
                        None
                    } else {
                        *lines += 1;
                        self.line = self.line_base + *lines;
                        let fields = buf
                            .split(|&b| matches!(b, b' ' | b'\t' | b'\r' | b'\n'))
                            .filter(|f| !f.is_empty());
                        let r = parse_row(fields, self.decimal, &mut self.values, &mut self.cell);
                        if r == Ok(0) {
                            continue; // blank line
                        }
                        Some(r)
                    }
                }
            };
            let Some(parsed) = parsed else {
                self.done = true;
                if self.clock.is_none() && self.time_col.is_some() {
                    self.measure_clock()?;
                }
                return Ok(());
            };
            let line = self.line;
            let k = match parsed {
                Ok(k) => k,
                Err((k, text)) => {
                    let col = self.column_name(k);
                    return Err(self.err(
                        line,
                        format!(
                            "column {} ({col}): `{text}` is not a number (decimal separator \
                             `{}`)",
                            k + 1,
                            self.decimal as char
                        ),
                    ));
                }
            };
            if k != self.ncols {
                return Err(self.err(
                    line,
                    format!(
                        "{k} fields, expected {} as in the header on line {} (delimiter `{}`)",
                        self.ncols,
                        self.header_line,
                        match self.delimiter {
                            b'\t' => "\\t".to_string(),
                            d => (d as char).to_string(),
                        }
                    ),
                ));
            }
            if let Some(tc) = self.time_col {
                let t = self.values[tc] * self.time_factor;
                if self.clock.is_none() {
                    self.first_times.push((t, line));
                    if self.first_times.len() >= RATE_ROWS {
                        self.measure_clock()?;
                    }
                } else {
                    self.check_time(self.rows, t, line)?;
                }
            }
            for (q, &c) in self.queues.iter_mut().zip(&self.cols) {
                q.push_back(self.values[c]);
            }
            self.rows += 1;
            rows += 1;
        }
        Ok(())
    }

    fn column_name(&self, k: usize) -> String {
        if Some(k) == self.time_col {
            return "the time column".into();
        }
        self.cols
            .iter()
            .position(|&c| c == k)
            .map(|i| format!("`{}`", self.channels[i].name))
            .unwrap_or_default()
    }
}

/// Parses the fields of one row into `values` (those past its length are
/// counted, not parsed): the number of fields, or the index and text of
/// the first that is not a number.
fn parse_row<'a>(
    fields: impl Iterator<Item = &'a [u8]>,
    decimal: u8,
    values: &mut [f64],
    scratch: &mut Vec<u8>,
) -> Result<usize, (usize, String)> {
    let mut k = 0;
    for f in fields {
        if let Some(slot) = values.get_mut(k) {
            match parse_cell(f, decimal, scratch) {
                Some(v) => *slot = v,
                None => return Err((k, String::from_utf8_lossy(f).trim().to_string())),
            }
        }
        k += 1;
    }
    Ok(k)
}

/// Picks the delimiter that splits the header and the first data rows into
/// the same number (> 1) of fields, preferring tab, `;`, `,`, `|`, then
/// runs of blanks; `,` if none does.
fn detect_delimiter(body: &[u8], complete: bool) -> u8 {
    [b'\t', b';', b',', b'|', b' ']
        .into_iter()
        .find(|&d| {
            let s = sample(body, d, complete);
            let a = s.header.len();
            a > 1 && s.rows.iter().all(|r| r.len() == a)
        })
        .unwrap_or(b',')
}

impl SampleSource for CsvSource {
    fn channels(&self) -> &[SourceChannel] {
        &self.channels
    }

    fn read_next(
        &mut self,
        index: usize,
        max: usize,
        out: &mut Vec<f64>,
    ) -> Result<(), ImportError> {
        if index >= self.queues.len() {
            return Err(ImportError::Other {
                path: self.path.clone(),
                message: format!("no channel {index}"),
            });
        }
        while self.queues[index].len() < max && !self.done {
            self.fill()?;
        }
        let q = &mut self.queues[index];
        let n = max.min(q.len());
        out.extend(q.drain(..n));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_cells_round_trip_through_the_header() {
        let names = [
            "plain",
            "a,b",
            "say \"hi\"",
            "two\nlines",
            "=1+2",
            "+x",
            "-x",
            "@x",
            "'=x",
            "''a",
            "'a",
            "'",
            "x;y",
        ];
        let line: Vec<String> = names.iter().map(|n| text_cell(n, ',')).collect();
        let line = line.join(",") + "\r\n1,2,3,4,5,6,7,8,9,10,11,12,13\r\n";
        assert!(!line.contains(",=") && !line.starts_with('='), "{line}");
        let back = sample(line.as_bytes(), b',', true);
        assert_eq!(
            back.header,
            names.iter().map(|s| s.to_string()).collect::<Vec<_>>()
        );
        assert_eq!(back.rows.len(), 1);
        assert_eq!(back.rows[0].len(), names.len());
        let back = sample(b" a ;\"b;c\"; \"d\" \n1;2;3\n", b';', true);
        assert_eq!(back.header, ["a", "b;c", "d"]);
        // A file that ends inside the header's quotes.
        assert!(sample(b"t,\"a\n1,2\n", b',', true).open_quote);
        assert!(!sample(b"t,\"a\nb\"\n1,2\n", b',', true).open_quote);
    }

    #[test]
    fn import_csv_helpers() {
        assert_eq!(
            split_unit("prox13x (m)"),
            ("prox13x".into(), Some("m".into()))
        );
        assert_eq!(split_unit("a [m/s^2]"), ("a".into(), Some("m/s^2".into())));
        assert_eq!(split_unit("sensor_1"), ("sensor_1".into(), None));
        assert_eq!(detect_delimiter(b"t;a;b\n0;1;2\n0,1;2,5;3\n", true), b';');
        assert_eq!(detect_delimiter(b"t,a,b\n0.1,2.5,3\n", true), b',');
        assert_eq!(detect_delimiter(b"t\ta\n0,1\t2\n", true), b'\t');
        assert_eq!(detect_delimiter(b"t a\n0.1   2\n", true), b' ');
        // Trailing tabs (as LabVIEW writes) do not add columns.
        assert_eq!(detect_delimiter(b"t\ta\t\n0\t2\t\n", true), b'\t');
        assert_eq!(sample(b"t\ta\t\n0\t2\t\n", b'\t', true).header, ["t", "a"]);
        let mut s = Vec::new();
        assert_eq!(parse_cell(b" 2,5 \r", b',', &mut s), Some(2.5));
        assert_eq!(parse_cell(b"-1.5e-3", b'.', &mut s), Some(-1.5e-3));
        assert_eq!(parse_cell(b"x", b'.', &mut s), None);
        assert_eq!(parse_cell(b"", b'.', &mut s), None);
        assert_eq!(parse_cell(b"1e", b'.', &mut s), None);
        assert_eq!(parse_cell(b"-", b'.', &mut s), None);
        assert_eq!(parse_cell(b".", b'.', &mut s), None);
        assert_eq!(
            parse_cell(b"NaN", b'.', &mut s).map(f64::is_nan),
            Some(true)
        );
    }

    /// The fast path gives the same bits as the standard library's
    /// (correctly rounded) parser, or defers to it.
    #[test]
    fn import_csv_fast_parse_matches_std() {
        let mut cases: Vec<String> = [
            "0",
            "-0",
            "1",
            "0.1",
            "-1.5e-3",
            "3.051757812e-4",
            "9007199254740993",
            "123456789012345678901",
            "1e22",
            "1e23",
            "4.9e-324",
            "1.7976931348623157e308",
            "+2.5",
            ".5",
            "5.",
            "0.000000000000000000001",
            "2.2250738585072014e-308",
            "00001.2500",
            "7.755420108e-8",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        // deterministic pseudo-random decimals
        let mut x: u64 = 0x9e3779b97f4a7c15;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        for _ in 0..200_000 {
            let digits = 1 + next() % 19;
            let m: String = (0..digits)
                .map(|_| (b'0' + (next() % 10) as u8) as char)
                .collect();
            let dot = (next() % (digits + 1)) as usize;
            let e = (next() % 60) as i64 - 30;
            let sign = if next() % 2 == 0 { "-" } else { "" };
            cases.push(format!("{sign}{}.{}e{e}", &m[..dot], &m[dot..]));
            cases.push(format!("{sign}{}.{}", &m[..dot], &m[dot..]));
        }
        let mut fast = 0;
        for c in &cases {
            let want: f64 = c.parse().unwrap();
            if let Some(v) = parse_fast(c.as_bytes(), b'.') {
                assert_eq!(v.to_bits(), want.to_bits(), "{c}");
                fast += 1;
            }
            let mut s = Vec::new();
            assert_eq!(
                parse_cell(c.as_bytes(), b'.', &mut s).map(f64::to_bits),
                Some(want.to_bits()),
                "{c}"
            );
            let comma = c.replace('.', ",");
            assert_eq!(
                parse_cell(comma.as_bytes(), b',', &mut s).map(f64::to_bits),
                Some(want.to_bits()),
                "{c}"
            );
        }
        assert!(fast > cases.len() / 2, "{fast} of {}", cases.len());
    }
}
