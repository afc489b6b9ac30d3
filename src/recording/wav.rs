//! Waveforms of a log to a WAV file (`rotordaq export --format wav`):
//! float32 in engineering units, or the ADC codes as 16- or 24-bit
//! integers. Everything a WAV header stores in a fixed-width field is
//! checked before the file is created: the sample rate (whole Hz, u32),
//! the channel count (u16), the byte rate and the data size (u32). The
//! samples are streamed row by row ([`Recording::stream_rows`]): memory
//! does not grow with the log.

use super::{ExportError, Recording, WaveformInfo};
use std::path::Path;

/// WAV sample formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WavSample {
    /// 32-bit float in engineering units.
    Float32,
    /// 16-bit integers: the ADC codes of 16-bit channels.
    Int16,
    /// 24-bit integers: ADC codes scaled to 24 bits.
    Int24,
}

impl WavSample {
    fn bits(self) -> u16 {
        match self {
            WavSample::Float32 => 32,
            WavSample::Int16 => 16,
            WavSample::Int24 => 24,
        }
    }
}

/// The WAV sample rate of `w`: `1 / dt` rounded to whole Hz, or an error
/// naming the channel when it rounds to 0 or exceeds `u32`.
pub fn wav_rate(file: &Path, w: &WaveformInfo) -> Result<u32, String> {
    let r = (1.0 / w.dt).round();
    if r >= 1.0 && r <= f64::from(u32::MAX) {
        Ok(r as u32)
    } else {
        Err(format!(
            "{}: channel `{}`: its sample rate {} Hz cannot be stored in a WAV file (whole Hz \
             from 1 to {}); export it with --format csv",
            file.display(),
            w.name,
            1.0 / w.dt,
            u32::MAX
        ))
    }
}

/// Writes the first `n` samples of the channels `names` (all at the rate
/// of the first) to `path`; returns the samples written per channel.
/// Everything the header stores is checked before `path` is created
/// (those errors are [`ExportError::Write`] naming the log).
pub fn write_wav(
    path: &Path,
    rec: &Recording,
    names: &[&str],
    n: usize,
    sample: WavSample,
) -> Result<usize, ExportError> {
    let file = &rec.path;
    let infos = names
        .iter()
        .map(|nm| rec.channel(nm))
        .collect::<Result<Vec<_>, _>>()
        .map_err(ExportError::Read)?;
    let n = infos
        .iter()
        .map(|w| usize::try_from(w.samples).unwrap_or(usize::MAX))
        .fold(n, usize::min);
    let first = infos
        .first()
        .ok_or_else(|| ExportError::Write(format!("{}: no channel to export", file.display())))?;
    let rate = wav_rate(file, first).map_err(ExportError::Write)?;
    let channels = u16::try_from(infos.len()).map_err(|_| {
        ExportError::Write(format!(
            "{}: {} channels, more than a WAV file holds ({})",
            file.display(),
            infos.len(),
            u16::MAX
        ))
    })?;
    let bytes = u64::from(sample.bits() / 8);
    let byte_rate = u64::from(rate) * bytes * u64::from(channels);
    // hound keeps the data size in a u32, with a 44..68-byte header.
    let data = (n as u64)
        .saturating_mul(bytes)
        .saturating_mul(u64::from(channels));
    if byte_rate > u64::from(u32::MAX) || data > u64::from(u32::MAX) - 100 {
        return Err(ExportError::Write(format!(
            "{}: {} channels x {n} samples at {rate} Hz do not fit a WAV file (4 GiB, {} bytes/s \
             at most); export fewer channels or use --format csv",
            file.display(),
            channels,
            u32::MAX
        )));
    }
    let spec = hound::WavSpec {
        channels,
        sample_rate: rate,
        bits_per_sample: sample.bits(),
        sample_format: if sample == WavSample::Float32 {
            hound::SampleFormat::Float
        } else {
            hound::SampleFormat::Int
        },
    };
    let io = |e: hound::Error| match e {
        hound::Error::IoError(e) => crate::fsutil::io_text(&e),
        e => e.to_string(),
    };
    let mut w = hound::WavWriter::create(path, spec).map_err(|e| ExportError::Write(io(e)))?;
    // integer WAV carries ADC codes: recover them from value = offset + scale * code
    let scales: Vec<(f64, f64, u32)> = infos
        .iter()
        .map(|x| {
            let bits = if x.format == "s16le" { 16 } else { 32 };
            let (scale, offset) = rec.block_scale(&x.topic).unwrap_or((1.0, 0.0));
            (scale, offset, bits)
        })
        .collect();
    let mut failed = None;
    let given = rec
        .stream_rows(names, n, |_, row| {
            let r = write_row(&mut w, row, &scales, sample);
            if let Err(e) = r {
                failed = Some(io(e));
                return false;
            }
            true
        })
        .map_err(ExportError::Read)?;
    if let Some(e) = failed {
        return Err(ExportError::Write(e));
    }
    // (a WAV file's channels hold the same number of samples: a channel
    // shorter than its count said ends the file there)
    w.finalize().map_err(|e| ExportError::Write(io(e)))?;
    Ok(given)
}

/// One frame: a sample of each channel, as float32 or as codes.
fn write_row<W: std::io::Write + std::io::Seek>(
    w: &mut hound::WavWriter<W>,
    row: &[f64],
    scales: &[(f64, f64, u32)],
    sample: WavSample,
) -> Result<(), hound::Error> {
    for (c, &v) in row.iter().enumerate() {
        match sample {
            WavSample::Float32 => w.write_sample(v as f32)?,
            WavSample::Int16 | WavSample::Int24 => {
                let (scale, offset, src_bits) = scales.get(c).copied().unwrap_or((1.0, 0.0, 16));
                let target = u32::from(sample.bits());
                // (clamped to the 32-bit code range first, so that the
                // shift cannot overflow; NaN gives 0)
                let code = ((v - offset) / scale)
                    .round()
                    .clamp(-(2f64.powi(31)), 2f64.powi(31) - 1.0) as i64;
                let shifted = if target >= src_bits {
                    code << (target - src_bits)
                } else {
                    code >> (src_bits - target)
                };
                let lim = 1i64 << (target - 1);
                let s = shifted.clamp(-lim, lim - 1) as i32;
                if target == 16 {
                    w.write_sample(s as i16)?
                } else {
                    w.write_sample(s)?
                }
            }
        }
    }
    Ok(())
}
