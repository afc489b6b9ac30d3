//! Run description: which rig, speeds, fault state, solver and output.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One simulation run.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Rig file, relative to this file (embedded configs resolve to the
    /// embedded rig of that name).
    pub rig: String,
    /// Case name, e.g. "paper case 1, loose".
    #[serde(default)]
    pub case: String,
    /// Constant (initial) speed of each shaft, rpm, by shaft name.
    pub speeds: BTreeMap<String, f64>,
    /// Optional linear speed ramps (run-up or coast-down).
    #[serde(default)]
    pub speed_ramps: Vec<SpeedRampConfig>,
    /// Pedestal fault state.
    #[serde(default)]
    pub fault: Option<FaultConfig>,
    /// Optional rotor-stator rub of one disk against a casing ring.
    #[serde(default)]
    pub rub: Option<RubConfig>,
    /// Time integration.
    #[serde(default)]
    pub solver: SolverConfig,
    /// What the ground-truth output holds.
    #[serde(default)]
    pub output: OutputConfig,
    /// Master seed for everything random in the run (noise, draws).
    #[serde(default)]
    pub seed: u64,
    /// Wall-clock time of t = 0 (the start of output), RFC 3339 UTC, e.g.
    /// `2026-01-01T00:00:00Z`: the log's message times are this plus t.
    /// Fixed, never the wall clock, so the same config and seed give the
    /// same bytes (default [`DEFAULT_START_TIME`]).
    #[serde(default = "default_start_time")]
    pub start_time: String,
    /// The acquisition chain (default: the reference proximity-probe setup,
    /// `docs/acquisition.md`).
    #[serde(default)]
    pub daq: crate::daq::DaqConfig,
}

/// Default `start_time`: a fixed instant, so that logs are dated
/// (not 1970-01-01) and still reproducible.
pub const DEFAULT_START_TIME: &str = "2026-01-01T00:00:00Z";

fn default_start_time() -> String {
    DEFAULT_START_TIME.to_string()
}

impl RunConfig {
    /// `start_time` in ns since the Unix epoch (validated with the config,
    /// see [`super::timestamp::parse_rfc3339_utc`]).
    pub fn start_time_ns(&self) -> Result<u64, String> {
        super::timestamp::parse_rfc3339_utc(&self.start_time)
    }

    /// The integration method that runs (`solver.method` with `auto`
    /// resolved: modal without speed ramps and without a rub, Newmark
    /// otherwise; the rub force depends on the state, which the modal
    /// method's closed form cannot follow).
    pub fn method(&self) -> Method {
        self.solver
            .method
            .resolve(self.speed_ramps.is_empty() && self.active_rub().is_none())
    }

    /// The rub section when present and `enabled`.
    pub fn active_rub(&self) -> Option<&RubConfig> {
        self.rub.as_ref().filter(|r| r.enabled)
    }
}

/// A rotor-stator rub (`[rub]`): one disk can touch a stationary casing
/// ring; penalty normal force plus Coulomb friction (docs/model.md,
/// "Rotor-stator rub").
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RubConfig {
    /// Whether the rub acts (default true; false is the same as no
    /// section, so that a sweep can switch it).
    #[serde(default = "default_true")]
    pub enabled: bool,
    /// The rubbing disk: a disk name of the rig, or `"node:N"`.
    pub disk: String,
    /// Radial clearance c between the disk and the ring, m (default 1e-4).
    #[serde(default = "default_rub_clearance")]
    pub clearance: f64,
    /// Contact (penalty) stiffness k_r, N/m (default 1e7).
    #[serde(default = "default_rub_stiffness")]
    pub contact_stiffness: f64,
    /// Coulomb friction coefficient mu (default 0.2).
    #[serde(default = "default_rub_friction")]
    pub friction: f64,
    /// Horizontal offset of the ring centre from the bearing line, m
    /// (default 0).
    #[serde(default)]
    pub offset_x: f64,
    /// Vertical offset of the ring centre from the bearing line, m
    /// (default 0; negative: the casing sits low, toward the sagging rotor).
    #[serde(default)]
    pub offset_y: f64,
    /// Disk radius at the contact, m, for the surface speed Omega R
    /// (default 0.1).
    #[serde(default = "default_rub_radius")]
    pub radius: f64,
    /// Casing (stator) mass at the ring, kg: with `casing_stiffness` the
    /// ring moves as a 2-DOF body on its support (default 0: rigid ring).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub casing_mass: f64,
    /// Support stiffness of the casing ring, N/m, each direction (default
    /// 0: the ring is rigid and fixed; then the casing keys do nothing).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub casing_stiffness: f64,
    /// Support damping of the casing ring, N s/m, each direction (default
    /// 0).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub casing_damping: f64,
}

/// Whether a default-zero key is at its default (left out of the recorded
/// config, so that configs without it keep their bytes and run ids).
fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn default_true() -> bool {
    true
}

fn default_rub_clearance() -> f64 {
    1e-4
}

fn default_rub_stiffness() -> f64 {
    1e7
}

fn default_rub_friction() -> f64 {
    0.2
}

fn default_rub_radius() -> f64 {
    0.1
}

/// A linear change of one shaft's speed between two times.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedRampConfig {
    /// Shaft name.
    pub shaft: String,
    /// Speed reached at `end`, rpm.
    pub to_rpm: f64,
    /// Ramp start, s (time 0 is the start of output, after the run-in).
    pub start: f64,
    /// Ramp end, s.
    pub end: f64,
}

/// Which side of a pedestal is loose.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
pub enum Side {
    /// Edge A (x = -L/2).
    A,
    /// Edge B (x = +L/2).
    B,
}

/// Pedestal fault state.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum PedestalState {
    /// Both sides tightened.
    Normal,
    /// One side loosened.
    Loose,
}

/// The fault applied to one pedestal, with optional overrides of the rig's
/// loosened-bolt parameters.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FaultConfig {
    /// Pedestal name.
    pub pedestal: String,
    /// `"normal"` or `"loose"`.
    pub state: PedestalState,
    /// Loose side, `"A"` or `"B"` (default B).
    #[serde(default = "default_side")]
    pub loose_side: Side,
    /// Override of the bolt-cap gap delta, m.
    #[serde(default)]
    pub gap: Option<f64>,
    /// Override of the loosened bolt stiffness, N/m.
    #[serde(default)]
    pub bolt_stiffness: Option<f64>,
    /// Override of the cap stiffness, N/m.
    #[serde(default)]
    pub cap_stiffness: Option<f64>,
    /// Override of the remaining preload, N.
    #[serde(default)]
    pub preload: Option<f64>,
    /// Override of the restitution coefficient e_s.
    #[serde(default)]
    pub restitution: Option<f64>,
}

fn default_side() -> Side {
    Side::B
}

/// How a run starts.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum StartMode {
    /// Static equilibrium plus the linear steady-state unbalance response.
    SteadyState,
    /// Static equilibrium under gravity, at rest.
    Static,
    /// Undeformed and at rest (the rig drops under gravity).
    Rest,
}

/// How eq. (12) is integrated.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// `Modal` when the shaft speeds are constant, else `Newmark` (the
    /// default; see [`Method::resolve`]).
    #[default]
    Auto,
    /// Newmark-beta with `gamma` and `beta`, events located inside the step.
    Newmark,
    /// Piecewise-exact: in each contact state the closed-form solution in the
    /// state's complex modes (constant shaft speeds only).
    Modal,
}

impl Method {
    /// The method that runs: `Auto` is `Modal` (exact between contact
    /// events, every crossing inside a step found, several times faster)
    /// when the speeds are constant, and `Newmark` when the run has speed
    /// ramps, which the modal method cannot follow.
    pub fn resolve(self, constant_speeds: bool) -> Method {
        match self {
            Method::Auto if constant_speeds => Method::Modal,
            Method::Auto => Method::Newmark,
            m => m,
        }
    }

    /// Config spelling: `"auto"`, `"newmark"` or `"modal"`.
    pub fn name(self) -> &'static str {
        match self {
            Method::Auto => "auto",
            Method::Newmark => "newmark",
            Method::Modal => "modal",
        }
    }
}

/// Time-integration settings (eq. (12)); every field has a default.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverConfig {
    /// Time step, s (default 1e-5: resolves the seated pedestal's contact
    /// modes at 10 to 26 kHz).
    pub dt: f64,
    /// Output duration after the run-in, s (default 10).
    pub duration: f64,
    /// Simulated time discarded before output, s (default 1).
    pub run_in: f64,
    /// Integration method (default `auto`: `modal`, exact between contact
    /// events and several times faster, when the speeds are constant;
    /// `newmark` for speed ramps).
    pub method: Method,
    /// Newmark gamma (default 1/2).
    pub gamma: f64,
    /// Newmark beta (default 1/4: average acceleration, no numerical damping).
    pub beta: f64,
    /// Initial state (default `steady_state`).
    pub start: StartMode,
    /// Closing speeds below this, m/s, end an impact sequence: the edge seats
    /// (or rests on the cap) instead of bouncing (default 1e-4).
    pub impact_velocity_min: f64,
    /// A displacement beyond this, m, is divergence (default 0.05).
    pub divergence_limit: f64,
}

impl Default for SolverConfig {
    fn default() -> Self {
        Self {
            dt: 1e-5,
            duration: 10.0,
            run_in: 1.0,
            method: Method::Auto,
            gamma: 0.5,
            beta: 0.25,
            start: StartMode::SteadyState,
            impact_velocity_min: 1e-4,
            divergence_limit: 0.05,
        }
    }
}

/// Ground-truth output.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Nodes whose x and y are written.
    pub nodes: Vec<u32>,
    /// Output interval, s (default 1e-4; a multiple of the time step).
    pub interval: f64,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            nodes: vec![13, 14],
            interval: 1e-4,
        }
    }
}
