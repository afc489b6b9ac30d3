//! RIFF WAVE through hound: channels `ch0`, `ch1`, ...; integer samples are
//! the integer codes themselves (8/16-bit stored as s16le, 24/32-bit as
//! s32le, losslessly), float samples their values (stored as f32le). The
//! mapping's `sensitivity`/`bias` turn them into engineering units.

use super::SAMPLE_FORMAT_PROPERTY;
use super::source::{ImportError, SampleSource, SourceChannel};
use std::collections::VecDeque;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// Frames decoded per refill of the queues.
const BATCH_FRAMES: usize = 8192;

/// A WAV file open for reading.
pub struct WavSource {
    path: PathBuf,
    reader: hound::WavReader<BufReader<File>>,
    channels: Vec<SourceChannel>,
    float: bool,
    queues: Vec<VecDeque<f64>>,
    /// Samples (all channels) decoded so far.
    decoded: u64,
    done: bool,
}

impl WavSource {
    /// Opens `path` and reads its format chunk.
    pub fn open(path: &Path) -> Result<Self, ImportError> {
        let reader = hound::WavReader::open(path).map_err(|e| hound_error(path, e, 0))?;
        let spec = reader.spec();
        let float = spec.sample_format == hound::SampleFormat::Float;
        let format = match (float, spec.bits_per_sample) {
            (true, 32) => "f32le",
            (false, b) if b <= 16 => "s16le",
            (false, _) => "s32le",
            (true, b) => {
                return Err(ImportError::Format {
                    path: path.to_path_buf(),
                    at: "fmt chunk".into(),
                    message: format!("{b}-bit float samples, expected 32-bit float or integers"),
                });
            }
        };
        let frames = reader.duration() as u64;
        let channels = (0..spec.channels)
            .map(|c| {
                let mut ch = SourceChannel {
                    name: format!("ch{c}"),
                    sample_rate_hz: Some(spec.sample_rate as f64),
                    samples: Some(frames),
                    ..Default::default()
                };
                ch.properties
                    .insert(SAMPLE_FORMAT_PROPERTY.into(), format.into());
                ch.properties
                    .insert("bits_per_sample".into(), spec.bits_per_sample.to_string());
                ch.properties.insert(
                    "wav_sample_format".into(),
                    if float { "float" } else { "int" }.into(),
                );
                ch
            })
            .collect::<Vec<_>>();
        Ok(WavSource {
            path: path.to_path_buf(),
            reader,
            queues: vec![VecDeque::new(); channels.len()],
            channels,
            float,
            decoded: 0,
            done: false,
        })
    }

    fn fill(&mut self) -> Result<(), ImportError> {
        let nch = self.channels.len().max(1);
        let want = BATCH_FRAMES * nch;
        let mut got = 0;
        if self.float {
            for s in self.reader.samples::<f32>().take(want) {
                let v = s.map_err(|e| hound_error(&self.path, e, self.decoded))?;
                self.queues[(self.decoded % nch as u64) as usize].push_back(v as f64);
                self.decoded += 1;
                got += 1;
            }
        } else {
            for s in self.reader.samples::<i32>().take(want) {
                let v = s.map_err(|e| hound_error(&self.path, e, self.decoded))?;
                self.queues[(self.decoded % nch as u64) as usize].push_back(v as f64);
                self.decoded += 1;
                got += 1;
            }
        }
        if got < want {
            self.done = true;
        }
        Ok(())
    }
}

fn hound_error(path: &Path, e: hound::Error, sample: u64) -> ImportError {
    match e {
        hound::Error::IoError(source) if source.kind() != std::io::ErrorKind::UnexpectedEof => {
            ImportError::Io {
                path: path.to_path_buf(),
                source,
            }
        }
        e => ImportError::Format {
            path: path.to_path_buf(),
            at: format!("sample {sample}"),
            message: format!("{e} (expected a RIFF WAVE file)"),
        },
    }
}

impl SampleSource for WavSource {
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
