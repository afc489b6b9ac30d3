//! The interface every format reader implements.

use std::collections::BTreeMap;
use std::path::PathBuf;

/// An import error; every variant names the file and, where it applies,
/// the line, segment, record or variable.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The file could not be opened or read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The input file.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The content is not what the format requires.
    #[error("{path}: {at}: {message}")]
    Format {
        /// The input file.
        path: PathBuf,
        /// Where: "line 12", "segment 3 at byte 40960", "variable `x`", ...
        at: String,
        /// What was found and what was expected.
        message: String,
    },
    /// Anything else (an unsupported option, a bad mapping, ...).
    #[error("{path}: {message}")]
    Other {
        /// The file concerned.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// One channel as the source file describes it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SourceChannel {
    /// Name in the file (`group/channel` for TDMS, column header for CSV,
    /// `ch0`.. for WAV, variable name (and column) for .npy/.npz/.mat).
    pub name: String,
    /// Unit, if the file says (TDMS `unit_string`, ...).
    pub unit: Option<String>,
    /// Samples per second, if the file says (TDMS `wf_increment`, WAV rate,
    /// CSV time column).
    pub sample_rate_hz: Option<f64>,
    /// Absolute start time as text, if the file says (TDMS `wf_start_time`).
    pub start_time: Option<String>,
    /// Number of samples, if known before reading.
    pub samples: Option<u64>,
    /// Every other property the file gives, as text.
    pub properties: BTreeMap<String, String>,
}

/// A readable recording: channels read sequentially, each with its own
/// cursor, values in the file's engineering units (after any scaling the
/// format itself defines, e.g. TDMS DAQmx scalers).
pub trait SampleSource {
    /// The channels, in file order.
    fn channels(&self) -> &[SourceChannel];
    /// Appends up to `max` next samples of channel `index` to `out`; appends
    /// nothing once the channel is exhausted.
    fn read_next(
        &mut self,
        index: usize,
        max: usize,
        out: &mut Vec<f64>,
    ) -> Result<(), ImportError>;
}
