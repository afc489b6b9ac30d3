//! Recordings from other tools brought in as rotordaq MCAP logs: CSV, WAV,
//! LabVIEW TDMS, NumPy `.npy`/`.npz` and MATLAB level-5 `.mat`.
//!
//! Every format reader yields a [`SampleSource`]: a list of channels, each
//! read sequentially in blocks, so that a multi-GB input is converted with
//! bounded memory.

pub mod source;
pub mod tdms;

pub use source::{ImportError, SampleSource, SourceChannel};
