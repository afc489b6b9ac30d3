//! A whole transient run: initial state, run-in, stepping and sampling.

use super::{
    Integrator, NewmarkParams, SolverError, SpeedProfile, Watch, static_equilibrium,
    unbalance_response,
};
use crate::config::{LoadedRun, StartMode};
use crate::model::{Model, ModelError, Regime};
use std::time::Instant;

/// Displacements, velocities and edge regimes.
pub type InitialState = (Vec<f64>, Vec<f64>, Vec<Regime>);

/// Initial displacements, velocities and edge regimes at time `t0`.
pub fn initial_state(
    model: &Model,
    speeds: &SpeedProfile,
    start: StartMode,
    t0: f64,
) -> Result<InitialState, SolverError> {
    let n = model.ndof;
    if start == StartMode::Rest {
        let regimes = model.edges.iter().map(|e| e.law.regime_of(0.0)).collect();
        return Ok((vec![0.0; n], vec![0.0; n], regimes));
    }
    let eq = static_equilibrium(model)?;
    let mut u = eq.u.clone();
    let mut v = vec![0.0; n];
    if start == StartMode::SteadyState {
        let k = model.stiffness_in(&eq.regimes);
        let omegas = speeds.omegas(t0);
        let resp = unbalance_response(model, &k, &omegas)?;
        for (s, us) in resp.iter().enumerate() {
            let (w, _, ang) = speeds.shafts[s].at(t0);
            let (sn, cs) = ang.sin_cos();
            for i in 0..n {
                let (re, im) = us[i];
                // Re(U e^{i ang}) and Re(i w U e^{i ang})
                u[i] += re * cs - im * sn;
                v[i] += -w * (re * sn + im * cs);
            }
        }
    }
    // the linear steady state may already lift an edge: start each edge in
    // the regime its lift lies in
    let regimes = model
        .edges
        .iter()
        .zip(model.edge_lifts(&u))
        .map(|(e, d)| e.law.regime_of(d))
        .collect();
    Ok((u, v, regimes))
}

/// Errors of a run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Building the model failed.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The solver failed.
    #[error(transparent)]
    Solver(#[from] SolverError),
    /// The observer (writer) failed.
    #[error("{0}")]
    Output(String),
}

/// What a run did.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RunSummary {
    /// Whole steps, including the run-in.
    pub steps: u64,
    /// Wall-clock time of the stepping, s.
    pub wall_time: f64,
    /// Solver counters.
    pub stats: super::Stats,
    /// Impacts with rebound.
    pub impacts: u64,
    /// Largest lift of each edge, m (after the run-in).
    pub max_lift: Vec<f64>,
    /// Whether each edge left contact after the run-in.
    pub lifted_off: Vec<bool>,
    /// Impacts after the run-in.
    pub impacts_in_output: u64,
    /// What the rotor-stator rub did after the run-in (`None`: no rub).
    pub rub: Option<super::RubTruth>,
}

/// Receives a run's state. Times count from the start of output (t = 0
/// after the run-in).
pub trait RunObserver {
    /// After every solver step of the output period, and once at t = 0.
    fn step(&mut self, _t: f64, _it: &Integrator) -> Result<(), String> {
        Ok(())
    }
    /// At every output sample: t = 0, interval, 2 interval, ...
    fn sample(&mut self, _t: f64, _it: &Integrator) -> Result<(), String> {
        Ok(())
    }
    /// The DOFs whose `u`, `v`, `a` this observer reads (`None`: any). The
    /// modal method keeps only these up to date between events; the first
    /// state an observer is given (its first run-in step, or t = 0) has
    /// every DOF up to date.
    fn dofs(&self) -> Option<Watch> {
        None
    }
    /// Whether `step` reads the state (false: only `sample` does).
    fn observes_steps(&self) -> bool {
        true
    }
    /// The first run-in step (1..n of the run-in's `n` steps) after which
    /// `run_in_step` wants the state (`None`, the default: none).
    fn run_in_from(&self, _n: u64) -> Option<u64> {
        None
    }
    /// After run-in step `k` of `n` (the state at t = (k - n) dt), for every
    /// k from `run_in_from(n)` to n - 1 (step n is t = 0, given to `step`).
    fn run_in_step(&mut self, _k: u64, _n: u64, _it: &Integrator) -> Result<(), String> {
        Ok(())
    }
    /// Every [`PROGRESS_STEPS`] steps and at the end: `done` of `total`
    /// steps (run-in included), `run_in` while in the run-in. Reads no state.
    fn progress(&mut self, _done: u64, _total: u64, _run_in: bool) {}
    /// Whether the solver may use a helper thread to build modal bases
    /// ahead of use ([`NewmarkParams::prebuild_bases`]): by default when
    /// the machine has a second core. An observer that shares the cores
    /// with other runs (dataset workers) says no.
    fn prebuild_bases(&self) -> bool {
        std::thread::available_parallelism().is_ok_and(|n| n.get() > 1)
    }
}

/// Steps between two [`RunObserver::progress`] calls.
pub const PROGRESS_STEPS: u64 = 1024;

/// An observer of output samples only: `observe`, `progress`, and whether
/// the modal bases may be built on a helper thread.
struct SampleFn<F, P>(F, P, bool);

impl<F, P> RunObserver for SampleFn<F, P>
where
    F: FnMut(f64, &Integrator) -> Result<(), String>,
    P: FnMut(u64, u64, bool),
{
    fn sample(&mut self, t: f64, it: &Integrator) -> Result<(), String> {
        (self.0)(t, it)
    }
    fn observes_steps(&self) -> bool {
        false
    }
    fn progress(&mut self, done: u64, total: u64, run_in: bool) {
        (self.1)(done, total, run_in)
    }
    fn prebuild_bases(&self) -> bool {
        self.2
    }
}

/// Runs `loaded`, calling `observe(t, integrator)` at every output sample
/// (t = 0, interval, ..., duration; the run-in before t = 0 is not sampled).
pub fn run<F>(loaded: &LoadedRun, observe: F) -> Result<(Model, RunSummary), RunError>
where
    F: FnMut(f64, &Integrator) -> Result<(), String>,
{
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    run_reporting(loaded, threads, observe, |_, _, _| {})
}

/// [`run`], also calling `progress(done, total, run_in)` as
/// [`RunObserver::progress`], on at most `threads` threads (2 or more: the
/// modal bases of the states next to the first are built on a helper,
/// [`super::NewmarkParams::prebuild_bases`]).
pub fn run_reporting<F, P>(
    loaded: &LoadedRun,
    threads: usize,
    observe: F,
    progress: P,
) -> Result<(Model, RunSummary), RunError>
where
    F: FnMut(f64, &Integrator) -> Result<(), String>,
    P: FnMut(u64, u64, bool),
{
    let model = Model::build(&loaded.rig, loaded.run.fault.as_ref())?;
    let mut obs = SampleFn(observe, progress, threads > 1);
    let summary = run_model(loaded, &model, &mut obs)?;
    Ok((model, summary))
}

/// Runs `loaded` on an already built `model` with an observer of every
/// step and every output sample.
pub fn run_model(
    loaded: &LoadedRun,
    model: &Model,
    obs: &mut dyn RunObserver,
) -> Result<RunSummary, RunError> {
    let speeds = SpeedProfile::from_run(&loaded.run, model);
    let s = &loaded.run.solver;
    let params = NewmarkParams {
        dt: s.dt,
        gamma: s.gamma,
        beta: s.beta,
        impact_velocity_min: s.impact_velocity_min,
        divergence_limit: s.divergence_limit,
        method: loaded.run.method(),
        prebuild_bases: obs.prebuild_bases(),
    };
    let run_in_steps = (s.run_in / s.dt).round() as u64;
    let t0 = -(run_in_steps as f64) * s.dt;
    let (u, v, regimes) = initial_state(model, &speeds, s.start, t0)?;
    let out_steps = (s.duration / s.dt).round() as u64;
    let stride = ((loaded.run.output.interval / s.dt).round() as u64).max(1);
    let mut it = Integrator::new(model, speeds, params, t0, u, v, regimes)?;
    if let Some(rc) = loaded.run.active_rub() {
        let rub = super::Rub::new(model, &loaded.rig, rc).map_err(RunError::Output)?;
        it.set_rub(rub)?;
    }
    it.watch(obs.dofs());
    let steps_observed = obs.observes_steps();
    let start = Instant::now();
    let run_in_from = obs.run_in_from(run_in_steps);
    let total_steps = run_in_steps + out_steps;
    for k in 1..=run_in_steps {
        it.step()?;
        if k.is_multiple_of(PROGRESS_STEPS) {
            obs.progress(k, total_steps, true);
        }
        if run_in_from.is_some_and(|f| k >= f) && k < run_in_steps {
            if run_in_from == Some(k) {
                it.expand_all();
            } else {
                it.expand();
            }
            obs.run_in_step(k, run_in_steps, &it)
                .map_err(RunError::Output)?;
        }
    }
    let impacts_before = it.stats.impacts;
    it.max_lift.iter_mut().for_each(|m| *m = f64::NEG_INFINITY);
    it.lifted_off.iter_mut().for_each(|l| *l = false);
    if let Some(r) = &mut it.rub {
        r.reset_truth();
    }
    it.t = 0.0;
    if run_in_from.is_some_and(|f| f < run_in_steps) {
        it.expand();
    } else {
        it.expand_all();
    }
    obs.step(0.0, &it).map_err(RunError::Output)?;
    obs.sample(0.0, &it).map_err(RunError::Output)?;
    for k in 1..=out_steps {
        it.step()?;
        let t = k as f64 * s.dt;
        if steps_observed {
            it.expand();
            obs.step(t, &it).map_err(RunError::Output)?;
        }
        if k.is_multiple_of(stride) {
            it.expand();
            obs.sample(t, &it).map_err(RunError::Output)?;
        }
        if (run_in_steps + k).is_multiple_of(PROGRESS_STEPS) {
            obs.progress(run_in_steps + k, total_steps, false);
        }
    }
    obs.progress(total_steps, total_steps, false);
    Ok(RunSummary {
        steps: it.stats.steps,
        wall_time: start.elapsed().as_secs_f64(),
        stats: it.stats,
        impacts: it.stats.impacts,
        max_lift: it.max_lift.clone(),
        lifted_off: it.lifted_off.clone(),
        impacts_in_output: it.stats.impacts - impacts_before,
        rub: it.rub.as_ref().map(|r| r.truth),
    })
}

/// Sampled ground truth of a run, for tests and CSV output.
#[derive(Clone, Debug, Default)]
pub struct Trace {
    /// Sample times, s.
    pub t: Vec<f64>,
    /// Channel names.
    pub names: Vec<String>,
    /// One vector per channel.
    pub data: Vec<Vec<f64>>,
}

impl Trace {
    /// Channel names for the given output nodes of `model`.
    pub fn channel_names(model: &Model, nodes: &[u32]) -> Vec<String> {
        let mut names = Vec::new();
        for n in nodes {
            names.push(format!("node{n}_x"));
            names.push(format!("node{n}_y"));
        }
        for p in &model.pedestals {
            for q in ["Zx", "Zy", "theta"] {
                names.push(format!("{}_{q}", p.name));
            }
        }
        for e in &model.edges {
            let p = &model.pedestals[e.pedestal].name;
            names.push(format!("{p}_{:?}_lift", e.side));
            names.push(format!("{p}_{:?}_state", e.side));
        }
        names
    }

    /// Appends the current state of `it`.
    pub fn push(&mut self, t: f64, it: &Integrator, nodes: &[u32]) {
        let model = it.model();
        if self.names.is_empty() {
            self.names = Self::channel_names(model, nodes);
            self.data = vec![Vec::new(); self.names.len()];
        }
        let mut row = Vec::with_capacity(self.names.len());
        for &n in nodes {
            let d = model.node_dof(n).unwrap_or(0);
            row.push(it.u[d]);
            row.push(it.u[d + 1]);
        }
        for p in &model.pedestals {
            let d = p.geometry.dof;
            row.extend_from_slice(&it.u[d..d + 3]);
        }
        let lifts = it.lifts();
        for (e, r) in it.regimes().iter().enumerate() {
            row.push(lifts[e]);
            row.push(r.code() as f64);
        }
        self.t.push(t);
        for (c, v) in self.data.iter_mut().zip(row) {
            c.push(v);
        }
    }

    /// A channel by name.
    pub fn channel(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.data[i].as_slice())
    }
}

struct TraceObserver<'a> {
    trace: Trace,
    nodes: Vec<u32>,
    model: &'a Model,
}

impl RunObserver for TraceObserver<'_> {
    fn sample(&mut self, t: f64, it: &Integrator) -> Result<(), String> {
        self.trace.push(t, it, &self.nodes);
        Ok(())
    }
    fn dofs(&self) -> Option<Watch> {
        let mut u = Vec::new();
        for &n in &self.nodes {
            if let Some(j) = self.model.node_dof(n) {
                u.extend([j, j + 1]);
            }
        }
        for p in &self.model.pedestals {
            let g = p.geometry.dof;
            u.extend(g..g + 3);
        }
        Some(Watch {
            u,
            ..Watch::default()
        })
    }
    fn observes_steps(&self) -> bool {
        false
    }
}

/// Runs and collects the ground truth at the output nodes.
pub fn run_trace(loaded: &LoadedRun) -> Result<(Model, RunSummary, Trace), RunError> {
    let model = Model::build(&loaded.rig, loaded.run.fault.as_ref())?;
    let mut obs = TraceObserver {
        trace: Trace::default(),
        nodes: loaded.run.output.nodes.clone(),
        model: &model,
    };
    let summary = run_model(loaded, &model, &mut obs)?;
    let trace = obs.trace;
    Ok((model, summary, trace))
}
