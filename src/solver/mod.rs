//! Solvers: static equilibrium, Newmark-beta time stepping, harmonic
//! (unbalance) response and complex modal analysis.

mod exact;
pub mod excitation;
pub mod modal;
pub mod newmark;
pub mod rub;
pub mod statics;
pub mod transient;

pub(crate) use exact::ModalBasis;
pub use exact::{ModalState, Watch};
pub use excitation::SpeedProfile;
pub use newmark::{ImpactEvent, ImpactKind, Integrator, NewmarkParams, Stats};
pub use rub::{Rub, RubTruth};
pub use statics::{Equilibrium, harmonic_response, static_equilibrium, unbalance_response};

/// An error of a solver.
#[derive(Debug, thiserror::Error)]
pub enum SolverError {
    /// A matrix could not be factorized.
    #[error("singular matrix: {0}")]
    Singular(String),
    /// The active-set iteration for static equilibrium did not settle.
    #[error("no static equilibrium: the edge contact states kept changing after 50 iterations")]
    NoEquilibrium,
    /// The state became non-finite or exploded.
    #[error(
        "the solution diverged at t = {t:.6} s: {dof} = {value:e} (check the time step and the supports)"
    )]
    Diverged {
        /// Time, s.
        t: f64,
        /// The DOF, e.g. "node 13 y".
        dof: String,
        /// Its value.
        value: f64,
    },
    /// Too many contact events inside one step.
    #[error(
        "more than 200 contact events inside one step at t = {t:.6} s (chatter); reduce solver.dt or raise solver.impact_velocity_min"
    )]
    Chatter {
        /// Time, s.
        t: f64,
    },
    /// The run asks for something this solver cannot do.
    #[error("{0}")]
    Unsupported(String),
    /// Modal analysis failed.
    #[error(transparent)]
    Modal(#[from] modal::ModalError),
}

/// The shortest remainder of a time step that still advances the clock:
/// `1e-9 dt`, or a few ulps of the time itself once `t` is large. (`t + h`
/// rounds back to `t` for `h` below half an ulp of `t`, which exceeds
/// `1e-9 dt` = 1e-14 s from `t` = 128 s on at `dt` = 1e-5 s: a remainder
/// that small never closes the step, and the step loop would spin.)
pub(crate) fn time_floor(dt: f64, t: f64) -> f64 {
    (1e-9 * dt).max(8.0 * f64::EPSILON * t.abs())
}
