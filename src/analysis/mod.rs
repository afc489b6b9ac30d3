//! Signal analysis for recorded channels: windows, amplitude spectra and
//! Welch PSDs, peak picking and order labelling, waveform statistics and
//! shaft orbits. Conventions are fixed and written out in `docs/analysis.md`;
//! each function's doc states the ones it uses.
//!
//! All functions take plain `&[f64]` samples and a sampling rate `fs` in Hz.
//! Inputs that are too short or parameters that make no sense return
//! [`AnalysisError`] rather than panicking.

pub mod envelope;
pub mod orbit;
pub mod peaks;
pub mod spectrum;
pub mod speed;
pub mod synchronous;
pub mod vectors;
pub mod waterfall;
pub mod waveform;
pub mod window;

pub use orbit::{
    FilteredOrbit, FullSpectrum, OrbitStats, ProbePair, Whirl, filtered_orbit, full_spectrum,
    orbit_stats,
};
pub use peaks::{Interpolation, Label, Peak, PeakOptions, find_peaks, label_peak};
pub use spectrum::{
    Average, Detrend, FftPrecision, Scaling, Spectrum, WelchOptions, WelchOutput, WelchStream,
    amplitude_spectrum, welch_amplitude, welch_psd,
};
pub use waveform::{WaveformFeatures, WaveformStream, tail_asymmetry, waveform_features};
pub use window::{Symmetry, Window};

/// Why an analysis could not be carried out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    /// The input has fewer samples than the analysis needs.
    #[error("input too short: need at least {needed} samples, got {got}")]
    TooShort { needed: usize, got: usize },
    /// A parameter is out of range (message says which).
    #[error("invalid parameter: {0}")]
    Invalid(String),
}

fn invalid<T>(msg: impl Into<String>) -> Result<T, AnalysisError> {
    Err(AnalysisError::Invalid(msg.into()))
}

/// `f` of every item, in order, on up to `threads` scoped threads (the
/// items split in contiguous runs; 0 or 1: on the caller's thread). The
/// result does not depend on `threads`.
pub fn par_map<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let threads = threads.min(items.len());
    if threads <= 1 {
        return items.iter().map(f).collect();
    }
    let per = items.len().div_ceil(threads);
    let f = &f;
    std::thread::scope(|scope| {
        let runs: Vec<_> = items
            .chunks(per)
            .map(|run| scope.spawn(move || run.iter().map(f).collect::<Vec<R>>()))
            .collect();
        runs.into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect()
    })
}

/// [`par_map`] over owned items (each moved into `f`, e.g. a stream that
/// `finish` consumes): in order, contiguous runs, the same for any
/// `threads`.
pub fn par_map_owned<T: Send, R: Send>(
    items: Vec<T>,
    threads: usize,
    f: impl Fn(T) -> R + Sync,
) -> Vec<R> {
    let threads = threads.min(items.len());
    if threads <= 1 {
        return items.into_iter().map(f).collect();
    }
    let per = items.len().div_ceil(threads);
    let mut runs: Vec<Vec<T>> = Vec::with_capacity(threads);
    let mut it = items.into_iter();
    loop {
        let run: Vec<T> = it.by_ref().take(per).collect();
        if run.is_empty() {
            break;
        }
        runs.push(run);
    }
    let f = &f;
    std::thread::scope(|scope| {
        let handles: Vec<_> = runs
            .into_iter()
            .map(|run| scope.spawn(move || run.into_iter().map(f).collect::<Vec<R>>()))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect()
    })
}

#[cfg(test)]
mod par_tests {
    #[test]
    fn par_map_keeps_order_for_any_thread_count() {
        let items: Vec<u64> = (0..37).collect();
        let want: Vec<u64> = items.iter().map(|x| x * x + 1).collect();
        for threads in [0, 1, 2, 3, 8, 100] {
            assert_eq!(
                super::par_map(&items, threads, |x| x * x + 1),
                want,
                "{threads}"
            );
        }
        assert!(super::par_map(&[] as &[u64], 4, |x| *x).is_empty());
        for threads in [0, 1, 2, 3, 8, 100] {
            let owned: Vec<String> = items.iter().map(|x| x.to_string()).collect();
            let got = super::par_map_owned(owned, threads, |s| {
                s.parse::<u64>().map_or(0, |x| x * x + 1)
            });
            assert_eq!(got, want, "owned {threads}");
        }
        assert!(super::par_map_owned(Vec::<u64>::new(), 4, |x| x).is_empty());
    }
}
