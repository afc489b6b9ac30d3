//! Several channels of a log read back as rows (one sample of each channel
//! per row), for writers of interleaved formats (CSV, WAV) whose memory
//! must not grow with the log.
//!
//! The blocks are decoded in file order ([`Recording::stream_waveforms`])
//! into one queue per channel, and rows leave as soon as every channel has
//! a sample. A log whose channels are interleaved in time (every log
//! rotordaq writes, and MCAP writers that order by log time) is read in one
//! pass with queues of about one chunk. A log whose channels are written
//! one after the other would need the whole log in the queues: there each
//! queue is bounded ([`ROW_QUEUE_SAMPLES`]) and samples beyond it are read
//! again by a further pass over the file, so memory stays bounded at the
//! price of more passes.

use super::{Recording, RecordingError};
use std::collections::VecDeque;

/// Samples all the channels' queues may hold together (32 MiB of f64); each
/// channel gets an equal share.
pub const ROW_QUEUE_SAMPLES: usize = 4 << 20;

impl Recording {
    /// Hands the first `n` rows of the channels `names` (names or topics)
    /// to `row(k, values)`, `values[i]` being sample `k` of `names[i]` in
    /// engineering units, in order of `k`; `row` returns false to stop.
    /// Rows beyond the shortest channel are not given. Returns the number
    /// of rows given.
    pub fn stream_rows(
        &self,
        names: &[&str],
        n: usize,
        row: impl FnMut(usize, &[f64]) -> bool,
    ) -> Result<usize, RecordingError> {
        self.stream_rows_within(names, n, ROW_QUEUE_SAMPLES, row)
    }

    /// [`stream_rows`](Self::stream_rows) with the queues bounded to
    /// `queue_samples` samples over all channels (each channel an equal
    /// share, at least 1): a smaller bound takes more passes over a log
    /// whose channels are not interleaved in time.
    pub fn stream_rows_within(
        &self,
        names: &[&str],
        n: usize,
        queue_samples: usize,
        mut row: impl FnMut(usize, &[f64]) -> bool,
    ) -> Result<usize, RecordingError> {
        let m = names.len();
        if m == 0 {
            return Ok(0);
        }
        let shortest = names
            .iter()
            .map(|nm| self.info(nm).map(|w| w.samples))
            .collect::<Result<Vec<_>, _>>()?
            .into_iter()
            .min()
            .unwrap_or(0);
        let n = n.min(usize::try_from(shortest).unwrap_or(usize::MAX));
        let cap = (queue_samples / m).max(1);
        let mut start = 0usize; // rows given so far
        let mut values = vec![0.0; m];
        let mut stopped = false;
        while start < n && !stopped {
            let mut queues: Vec<VecDeque<f64>> = vec![VecDeque::new(); m];
            // per channel: samples met in this pass, and whether its queue
            // overflowed (its later samples wait for the next pass)
            let mut seen = vec![0usize; m];
            let mut full = vec![false; m];
            let before = start;
            self.stream_waveforms(names, |i, v| {
                let first = seen[i];
                seen[i] += v.len();
                if full[i] {
                    return true;
                }
                // (samples before `start` were given in an earlier pass)
                let skip = start.saturating_sub(first).min(v.len());
                for &x in &v[skip..] {
                    if queues[i].len() >= cap {
                        full[i] = true;
                        break;
                    }
                    queues[i].push_back(x);
                }
                while start < n && queues.iter().all(|q| !q.is_empty()) {
                    for (c, q) in queues.iter_mut().enumerate() {
                        values[c] = q.pop_front().unwrap_or(f64::NAN);
                    }
                    if !row(start, &values) {
                        stopped = true;
                        return false;
                    }
                    start += 1;
                }
                start < n
            })?;
            if start == before {
                // (cannot happen for channels holding `n` samples: each
                // pass gives at least `cap` rows; a channel shorter than
                // its count ends the rows there)
                break;
            }
        }
        Ok(start)
    }
}

/// Why writing channels out (CSV, WAV) failed: reading the log (the caller
/// may rescan it and retry, see [`Recording::rescan_after_failure`]) or
/// writing the output (the text says why, disk full included; the caller
/// names the output).
#[derive(Debug)]
pub enum ExportError {
    /// Reading the log failed.
    Read(RecordingError),
    /// Writing the output failed, or it cannot hold the channels.
    Write(String),
}

impl std::fmt::Display for ExportError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ExportError::Read(e) => write!(f, "{e}"),
            ExportError::Write(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for ExportError {}
