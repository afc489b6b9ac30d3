//! LabVIEW TDMS reader (to be written).

use super::source::{ImportError, SampleSource};
use std::path::Path;

/// Opens a TDMS file as a [`SampleSource`] (one channel per TDMS channel
/// that holds data, named `group/channel`).
pub fn open_source(path: &Path) -> Result<Box<dyn SampleSource>, ImportError> {
    Err(ImportError::Other {
        path: path.to_path_buf(),
        message: "TDMS import is not implemented yet".into(),
    })
}
