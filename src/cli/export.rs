//! `rotordaq export FILE.mcap --format wav|csv -o OUT`: waveforms out of a
//! log, in engineering units (CSV, float32 WAV) or as ADC codes (int WAV).

use super::common::{CliResult, check_outputs};
use rotordaq::fsutil::{io_error, remove_stale_partials, split_out};
use rotordaq::recording::{ExportError, Recording, csv, wav};
use std::path::PathBuf;

/// Output formats.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Format {
    /// Multichannel WAV (hound).
    Wav,
    /// CSV with a time column.
    Csv,
}

/// WAV sample formats.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum WavSample {
    /// 32-bit float in engineering units.
    Float32,
    /// 16-bit integers: the ADC codes of 16-bit channels.
    Int16,
    /// 24-bit integers: ADC codes scaled to 24 bits.
    Int24,
}

/// Arguments of `export`.
#[derive(clap::Args)]
pub struct Args {
    /// The MCAP log.
    file: PathBuf,
    /// Output format.
    #[arg(long, value_enum)]
    format: Format,
    /// Channels (names or topics), comma separated; default: all.
    #[arg(long, value_delimiter = ',')]
    channels: Vec<String>,
    /// WAV sample format.
    #[arg(long, value_enum, default_value = "float32")]
    wav_sample: WavSample,
    /// Output file.
    #[arg(short, long)]
    out: PathBuf,
}

/// Runs `export`.
pub fn run(args: Args) -> CliResult {
    check_outputs(
        &[("the input", Some(&args.file))],
        &[("-o", Some(&args.out))],
    )?;
    let rec = Recording::open(&args.file)?;
    for w in &rec.warnings {
        eprintln!("warning: {}: {w}", args.file.display());
    }
    let names: Vec<String> = if args.channels.is_empty() {
        rec.waveforms.iter().map(|w| w.name.clone()).collect()
    } else {
        args.channels.clone()
    };
    if names.is_empty() {
        return Err(format!("{}: no waveform channels to export", args.file.display()).into());
    }
    let infos = names
        .iter()
        .map(|n| rec.channel(n))
        .collect::<Result<Vec<_>, _>>()?;
    let dt = infos[0].dt;
    if let Some(w) = infos.iter().find(|w| (w.dt - dt).abs() > 1e-12 * dt) {
        return Err(format!(
            "channels `{}` ({} Hz) and `{}` ({} Hz) have different sample rates; export them separately",
            infos[0].name,
            1.0 / dt,
            w.name,
            1.0 / w.dt
        )
        .into());
    }
    if matches!(args.format, Format::Wav) {
        // (checked before the file is created: no partial file)
        wav::wav_rate(&args.file, infos[0])?;
    }
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    // The hidden `.NAME.PID.partial` next to OUT, renamed into place when
    // whole (concurrent exports do not share it; those of killed runs are
    // removed here).
    let (dir, file_name) = split_out(&args.out)?;
    remove_stale_partials(&dir, &file_name);
    let tmp = dir.join(format!(".{file_name}.{}.partial", std::process::id()));
    let write = |r: &Recording| match args.format {
        Format::Csv => csv::write_csv(&tmp, r, &names, usize::MAX),
        Format::Wav => {
            let sample = match args.wav_sample {
                WavSample::Float32 => wav::WavSample::Float32,
                WavSample::Int16 => wav::WavSample::Int16,
                WavSample::Int24 => wav::WavSample::Int24,
            };
            wav::write_wav(&tmp, r, &names, usize::MAX, sample)
        }
    };
    let fail = |e: String| {
        let _ = std::fs::remove_file(&tmp);
        format!("{}: cannot write: {e}", args.out.display())
    };
    let rows = match write(&rec) {
        Ok(n) => n,
        Err(ExportError::Write(e)) => return Err(fail(e).into()),
        // A damaged chunk the summary scan did not check: read the log
        // chunk by chunk, which skips it with a warning, and write again.
        Err(ExportError::Read(e)) => {
            let _ = std::fs::remove_file(&tmp);
            let Some(again) = rec.rescan_after_failure() else {
                return Err(e.into());
            };
            let again = again?;
            for w in rec.new_warnings(&again) {
                eprintln!("warning: {}: {w}", args.file.display());
            }
            match write(&again) {
                Ok(n) => n,
                Err(ExportError::Write(e)) => return Err(fail(e).into()),
                Err(ExportError::Read(e)) => {
                    let _ = std::fs::remove_file(&tmp);
                    return Err(e.into());
                }
            }
        }
    };
    std::fs::rename(&tmp, &args.out)
        .map_err(|e| io_error(&args.out, "cannot rename into place", &e))?;
    eprintln!(
        "wrote {} ({} channels x {} samples at {} Hz)",
        args.out.display(),
        names.len(),
        rows,
        1.0 / dt
    );
    Ok(())
}
