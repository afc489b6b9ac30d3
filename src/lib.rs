//! rotordaq: a virtual data-acquisition system and analyzer for a dual-rotor
//! test rig whose bearing pedestal can work loose.
//!
//! Data flows one way: [`config`] (TOML, validated) -> [`model`] (Timoshenko
//! elements, disks, bearings, pedestals) -> [`solver`] (static equilibrium,
//! Newmark stepping, modal and harmonic analysis) -> [`spectrum`] (line
//! amplitudes used by the checks and summaries).

pub mod analysis;
pub mod compare;
pub mod config;
pub mod daq;
pub mod dataset;
pub mod diagnosis;
pub mod fsutil;
pub mod import;
pub mod linalg;
pub mod model;
pub mod pipeline;
pub mod progress;
pub mod record;
pub mod recording;
pub mod report;
pub mod schemas;
pub mod solver;
pub mod spectrum;
pub mod summary;

/// The crate version (`Cargo.toml`).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The git commit the binary was built from (12 hex digits), or `unknown`
/// outside a git checkout (set by `build.rs`).
pub const GIT_COMMIT: &str = env!("ROTORDAQ_GIT_COMMIT");

/// `VERSION (GIT_COMMIT)`, e.g. `0.1.0 (1a2b3c4d5e6f)`: what made a file.
pub fn version_long() -> String {
    format!("{VERSION} ({GIT_COMMIT})")
}

/// A caught panic's payload as text (`&str` or `String` payloads, else
/// "panic"), for reporting a panic caught with `catch_unwind`.
pub fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic".into()
    }
}
