//! Waveforms of a log to CSV (`rotordaq export --format csv`): a time
//! column, then one column per channel in engineering units, streamed row
//! by row ([`Recording::stream_rows`]) so that memory does not grow with
//! the log.

use super::{ExportError, Recording};
use crate::fsutil::io_text;
use crate::import::csv::text_cell;
use std::io::Write;
use std::path::Path;

/// Writes the first `n` samples of the channels `names` (all at the rate
/// of the first) to `path` and syncs it; returns the rows written. The
/// header cells are `NAME (UNIT)`, quoted per RFC 4180 with formula
/// characters neutralised ([`text_cell`]), so that the file imports again.
/// Time is `t0 + k dt` of the first channel, 9 decimals; values `{:.9e}`.
pub fn write_csv(
    path: &Path,
    rec: &Recording,
    names: &[&str],
    n: usize,
) -> Result<usize, ExportError> {
    let infos = names
        .iter()
        .map(|nm| rec.channel(nm))
        .collect::<Result<Vec<_>, _>>()
        .map_err(ExportError::Read)?;
    let Some(first) = infos.first() else {
        return Err(ExportError::Write(format!(
            "{}: no channel to export",
            rec.path.display()
        )));
    };
    let (t0, dt) = (first.t_start, first.dt);
    let write = |e: std::io::Error| ExportError::Write(io_text(&e));
    let f = std::fs::File::create(path).map_err(write)?;
    let mut w = std::io::BufWriter::new(f);
    let head: Vec<String> = infos
        .iter()
        .map(|c| text_cell(&format!("{} ({})", c.name, c.unit), ','))
        .collect();
    writeln!(w, "time (s),{}", head.join(",")).map_err(write)?;
    let mut line = String::new();
    let mut failed = None;
    let rows = rec
        .stream_rows(names, n, |k, row| {
            use std::fmt::Write as _;
            line.clear();
            let _ = write!(line, "{:.9}", t0 + k as f64 * dt);
            for v in row {
                let _ = write!(line, ",{v:.9e}");
            }
            line.push('\n');
            if let Err(e) = w.write_all(line.as_bytes()) {
                failed = Some(e);
                return false;
            }
            true
        })
        .map_err(ExportError::Read)?;
    if let Some(e) = failed {
        return Err(write(e));
    }
    w.flush().map_err(write)?;
    w.get_ref().sync_all().map_err(write)?;
    Ok(rows)
}
