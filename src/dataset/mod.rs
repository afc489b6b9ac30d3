//! Labelled synthetic datasets: a sweep file expands a base run config over
//! axes (grids and seeded random draws over config key paths) into runs,
//! each simulated to its own MCAP with a manifest row holding its
//! parameters, its labels (the configured fault and what the ground truth
//! shows happened), its split and its checksum. Runs go in parallel, resume
//! after an interruption, and split deterministically into shards for
//! clusters (`docs/datasets.md`).

pub mod baseline;
pub mod card;
pub mod features;
pub mod hash;
pub mod manifest;
pub mod paths;
pub mod runner;
pub mod shard;
pub mod split;
pub mod sweep;
pub mod table;
pub mod windows;

pub use features::{Features, features};
pub use manifest::Row;
pub use paths::KeyPath;
pub use runner::{
    Confusion, DatasetOptions, DatasetSummary, MergeSummary, PlanFile, merge, run_sweep,
};
pub use shard::Shard;
pub use split::Split;
pub use sweep::{Axis, AxisKind, LabelRule, PlannedRun, Sweep, SweepError};
