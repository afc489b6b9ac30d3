//! Newmark-beta time stepping of eq. (12) with exact handling of the
//! piecewise edge laws and of impacts.
//!
//! Within one contact state (the regime of every edge) the system is linear,
//! so its effective stiffness `K + a0 M + a1 C` is factorized once per state
//! and sub-step length and cached; sub-steps are whole multiples of
//! `dt / QUANTA`. After each trial step the edge lifts are checked against
//! the state's intervals; when an edge has left its interval, a Hermite
//! estimate of the crossing picks the last grid point before it, a cached
//! Newmark sub-step reaches that point and a Taylor sliver (on which the
//! crossing is solved exactly) reaches the crossing; the state is switched
//! (and the impact applied, eqs. (13)-(18)), a sliver returns to the grid and
//! cached sub-steps finish the step. The contact state therefore never lags.

use super::SolverError;
use super::exact::ModalBasis;
use super::excitation::{SpeedProfile, add_unbalance};
use crate::config::{Method, Side};
use crate::linalg::{BandLu, BandMatrix, Dense};
use crate::model::{Model, Regime, dot, pedestal};

/// An edge is out of its regime's interval once beyond it by this much, m.
pub const EVENT_TOL: f64 = 1e-12;

/// Sub-steps split a step only at multiples of `dt / QUANTA`, so that every
/// sub-step length has a factorization cached per contact state; the last
/// stretch to an event (shorter than one quantum) is a second-order Taylor
/// sliver on which the crossing is solved exactly.
pub const QUANTA: usize = 64;

/// Integration parameters (rapier-style: every field with unit and default).
#[derive(Clone, Copy, Debug)]
pub struct NewmarkParams {
    /// Time step, s (default 1e-5).
    pub dt: f64,
    /// gamma (default 1/2).
    pub gamma: f64,
    /// beta (default 1/4).
    pub beta: f64,
    /// Impacts slower than this (m/s) seat the edge instead of bouncing
    /// (default 1e-4), which ends the otherwise infinite sequence of ever
    /// smaller bounces.
    pub impact_velocity_min: f64,
    /// |u| beyond this (m or rad) is divergence (default 0.05).
    pub divergence_limit: f64,
    /// Newmark-beta, or piecewise-exact modal stepping (default Newmark;
    /// `Auto` is modal when the speeds are constant).
    pub method: Method,
    /// Modal method: build the bases of the contact states next to the
    /// first one on a helper thread while the solver runs (default off;
    /// [`super::transient::run_model`] turns it on when the observer
    /// leaves a core free). The bases are the same bits on any thread.
    pub prebuild_bases: bool,
}

impl Default for NewmarkParams {
    fn default() -> Self {
        Self {
            dt: 1e-5,
            gamma: 0.5,
            beta: 0.25,
            impact_velocity_min: 1e-4,
            divergence_limit: 0.05,
            method: Method::Newmark,
            prebuild_bases: false,
        }
    }
}

/// Where an impact happened.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ImpactKind {
    /// The lifted edge came down on the foundation.
    Foundation,
    /// The lifted edge reached the bolt cap.
    Cap,
}

/// One impact, with the momentum bookkeeping of eq. (18).
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct ImpactEvent {
    /// Time, s.
    pub t: f64,
    /// Edge index in the model.
    pub edge: usize,
    /// Foundation or cap.
    pub kind: ImpactKind,
    /// Edge normal velocity before and after, m/s.
    pub normal_velocity: (f64, f64),
    /// Pedestal Zy' before and after, m/s.
    pub zy_dot: (f64, f64),
    /// Pedestal theta' before and after, rad/s.
    pub theta_dot: (f64, f64),
    /// Vertical impulse at the impacting edge, N s.
    pub impulse: f64,
    /// The seated edge that took part in the impact as a second closed
    /// contact, and its impulse (>= 0, upward; 0 when it stayed seated
    /// without one), N s.
    pub held_impulse: Option<(usize, f64)>,
    /// Restitution applied (0 for a seating arrival).
    pub restitution: f64,
    /// Edge lift at the impact, m (0 or the gap, within the event tolerance).
    pub lift: f64,
}

/// Counters of a run.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Stats {
    /// Whole steps taken.
    pub steps: u64,
    /// Extra sub-steps and trial solves spent locating events.
    pub event_solves: u64,
    /// Changes of an edge's regime.
    pub regime_changes: u64,
    /// Impacts with rebound.
    pub impacts: u64,
    /// Factorizations of an effective stiffness.
    pub factorizations: u64,
    /// Event locations that did not converge to the tolerance, and
    /// (modal method) searches inside a step stopped at their depth.
    pub locate_fallbacks: u64,
    /// Contact events the modal method found inside a step whose end lies
    /// in the regime it started in (a bounce and a landing in one step).
    pub interior_events: u64,
}

pub(super) struct ContactState {
    pub(super) regimes: Vec<Regime>,
    k: BandMatrix,
    f_const: Vec<f64>,
    /// Modes and particular solution (modal method), built on first use.
    pub(super) modal: Option<std::sync::Arc<ModalBasis>>,
    /// Effective-stiffness factors for sub-step lengths `m dt / QUANTA`,
    /// index m (QUANTA is the whole step), built on first use, each with
    /// the damping version ([`Integrator::c_version`]) it was built for; a
    /// stale one is refactorized in its own storage.
    lus: Vec<Option<(u64, BandLu)>>,
}

/// The time integrator: state (t, u, v, a) and the machinery to advance it.
pub struct Integrator<'a> {
    pub(super) model: &'a Model,
    pub(super) speeds: SpeedProfile,
    pub(super) p: NewmarkParams,
    m: BandMatrix,
    m_lu: BandLu,
    c: BandMatrix,
    c_omegas: Vec<f64>,
    /// Incremented whenever `c` changes (speed ramps): factors built for an
    /// older version are stale.
    c_version: u64,
    /// The bands of the damping without gyroscopics and of each shaft's
    /// gyroscopic matrix: `c` at new speeds is their sum, without a dense
    /// matrix (speed ramps update it every few steps at low speed).
    c_parts: (BandMatrix, Vec<BandMatrix>),
    pub(super) states: Vec<ContactState>,
    pub(super) cur: usize,
    pub(super) t0: f64,
    /// Time, s.
    pub t: f64,
    /// Displacements.
    pub u: Vec<f64>,
    /// Velocities.
    pub v: Vec<f64>,
    /// Accelerations.
    pub a: Vec<f64>,
    u1: Vec<f64>,
    v1: Vec<f64>,
    a1: Vec<f64>,
    pv: Vec<f64>,
    pp: Vec<f64>,
    qp: Vec<f64>,
    rp: Vec<f64>,
    f: Vec<f64>,
    /// Counters.
    pub stats: Stats,
    /// Every impact so far.
    pub impacts: Vec<ImpactEvent>,
    /// Largest lift reached by each edge, m.
    pub max_lift: Vec<f64>,
    /// Whether each edge has ever left contact.
    pub lifted_off: Vec<bool>,
    /// State of the modal method (None for Newmark).
    pub(super) modal: Option<Box<super::exact::ModalRun>>,
    /// Modal bases being built ahead of use ([`NewmarkParams::prebuild_bases`]).
    pub(super) prebuilt: Option<super::exact::Prebuilt>,
    /// Rotor-stator rub, when configured (Newmark only; its force is held
    /// over each step, see [`super::rub`]).
    pub rub: Option<super::rub::Rub>,
}

fn band(a: &Dense, b: usize) -> BandMatrix {
    BandMatrix::from_dense(a, b)
}

/// The band of [`Model::damping_at`] at shaft speeds `omega` (rad/s) from
/// the bands of its parts: the same sum, entry by entry, so the same bits.
fn damping_band((base, gyro): &(BandMatrix, Vec<BandMatrix>), omega: &[f64]) -> BandMatrix {
    BandMatrix::plus_scaled(base, &gyro_terms(gyro, omega))
}

/// The nonzero-speed terms `(omega_s, G_s)` of the damping sum.
fn gyro_terms<'g>(gyro: &'g [BandMatrix], omega: &[f64]) -> Vec<(f64, &'g BandMatrix)> {
    gyro.iter()
        .zip(omega)
        .filter(|&(_, &w)| w != 0.0)
        .map(|(g, &w)| (w, g))
        .collect()
}

impl<'a> Integrator<'a> {
    /// Starts at time `t0` from displacements `u0`, velocities `v0` and edge
    /// regimes `regimes` (accelerations follow from equilibrium).
    pub fn new(
        model: &'a Model,
        speeds: SpeedProfile,
        p: NewmarkParams,
        t0: f64,
        u0: Vec<f64>,
        v0: Vec<f64>,
        regimes: Vec<Regime>,
    ) -> Result<Self, SolverError> {
        let n = model.ndof;
        let b = model.half_bandwidth().max(1);
        let m = band(&model.mass, b);
        let m_lu = BandLu::factor(&m).ok_or_else(|| SolverError::Singular("mass matrix".into()))?;
        let omegas = speeds.omegas(t0);
        let c_parts = (
            band(&model.damping, b),
            model.gyroscopic.iter().map(|g| band(g, b)).collect(),
        );
        let c = damping_band(&c_parts, &omegas);
        let ne = model.edges.len();
        let mut it = Integrator {
            model,
            speeds,
            p,
            m,
            m_lu,
            c,
            c_omegas: omegas,
            c_version: 0,
            c_parts,
            states: Vec::new(),
            cur: 0,
            t0,
            t: t0,
            u: u0,
            v: v0,
            a: vec![0.0; n],
            u1: vec![0.0; n],
            v1: vec![0.0; n],
            a1: vec![0.0; n],
            pv: vec![0.0; n],
            pp: vec![0.0; n + 2 * b],
            qp: vec![0.0; n + 2 * b],
            rp: vec![0.0; n + 2 * b],
            f: vec![0.0; n],
            stats: Stats::default(),
            impacts: Vec::new(),
            max_lift: vec![f64::NEG_INFINITY; ne],
            lifted_off: vec![false; ne],
            modal: None,
            prebuilt: None,
            rub: None,
        };
        it.cur = it.state_index(&regimes);
        it.update_acceleration();
        it.check_finite()?;
        if p.method.resolve(it.speeds.is_constant()) == Method::Modal {
            it.start_modal()?;
        }
        Ok(it)
    }

    /// Adds a rotor-stator rub (Newmark only: the modal method's closed form
    /// cannot take its state-dependent force) and applies its force at the
    /// current state.
    pub fn set_rub(&mut self, rub: super::rub::Rub) -> Result<(), SolverError> {
        if self.modal.is_some() {
            return Err(SolverError::Unsupported(
                "a rotor-stator rub needs solver.method = \"newmark\" (the modal method cannot take a state-dependent force)".into(),
            ));
        }
        self.rub = Some(rub);
        self.update_rub();
        Ok(())
    }

    /// The rub force from the state now, held until the next step; the
    /// accelerations follow a change of it.
    fn update_rub(&mut self) {
        if let Some(rub) = &mut self.rub {
            let omega = self.speeds.shafts[rub.shaft].at(self.t).0;
            if rub.update(self.t, &self.u, &self.v, omega) {
                self.update_acceleration();
            }
        }
    }

    /// Current regime of each edge.
    pub fn regimes(&self) -> &[Regime] {
        &self.states[self.cur].regimes
    }

    /// The model being integrated.
    pub fn model(&self) -> &Model {
        self.model
    }

    fn state_index(&mut self, regimes: &[Regime]) -> usize {
        if let Some(i) = self.states.iter().position(|s| s.regimes == regimes) {
            return i;
        }
        let b = self.m.half_bandwidth();
        self.states.push(ContactState {
            regimes: regimes.to_vec(),
            k: band(&self.model.stiffness_in(regimes), b),
            f_const: self.model.edge_constant_force(regimes),
            lus: (0..=QUANTA).map(|_| None).collect(),
            modal: None,
        });
        self.states.len() - 1
    }

    /// The terms of the effective stiffness `K + a0 M + a1 C` of eq. (12)'s
    /// Newmark form for a step of length `h`.
    fn effective_terms<'m>(&'m self, k: &'m BandMatrix, h: f64) -> [(f64, &'m BandMatrix); 3] {
        let (g, bt) = (self.p.gamma, self.p.beta);
        [
            (1.0, k),
            (1.0 / (bt * h * h), &self.m),
            (g / (bt * h), &self.c),
        ]
    }

    fn effective(&self, k: &BandMatrix, h: f64) -> Option<BandLu> {
        BandLu::combination(&self.effective_terms(k, h))
    }

    /// Load at time t in the current state: gravity + edge constants + unbalance.
    fn load(&mut self, t: f64) {
        let st = &self.states[self.cur];
        for ((f, g), c) in self.f.iter_mut().zip(&self.model.gravity).zip(&st.f_const) {
            *f = g + c;
        }
        add_unbalance(self.model, &self.speeds, t, &mut self.f);
        if let Some(rub) = &self.rub {
            rub.add_force(&mut self.f);
        }
    }

    /// `a = M^-1 (f - C v - K u)` in the current state.
    pub(super) fn update_acceleration(&mut self) {
        self.load(self.t);
        self.accelerations_from_equilibrium(false);
    }

    /// `a = M^-1 (f - C v - K u)` for the committed (`trial` false) or the
    /// trial state, with the load already in `self.f`.
    fn accelerations_from_equilibrium(&mut self, trial: bool) {
        let b = self.m.half_bandwidth();
        let n = self.u.len();
        for i in 0..n {
            let (u, v) = if trial {
                (self.u1[i], self.v1[i])
            } else {
                (self.u[i], self.v[i])
            };
            self.pp[b + i] = u;
            self.qp[b + i] = v;
        }
        let st = &self.states[self.cur];
        BandMatrix::mul_vec2_padded(&st.k, &self.pp, &self.c, &self.qp, &mut self.pv);
        for i in 0..n {
            self.rp[b + i] = self.f[i] - self.pv[i];
        }
        self.m_lu.solve_padded(&mut self.rp);
        let dst = if trial { &mut self.a1 } else { &mut self.a };
        dst.copy_from_slice(&self.rp[b..b + n]);
    }

    /// Trial Newmark step of length h from (u, v, a) into (u1, v1, a1).
    fn trial(&mut self, h: f64) -> Result<(), SolverError> {
        let nominal = (h - self.p.dt).abs() <= 1e-9 * self.p.dt;
        if h < 1e-3 * self.p.dt {
            // A sliver of a step (between two events): the Newmark update
            // would divide round-off by h^2. Second-order Taylor instead; its
            // error O(h^3) is far below that of the step.
            self.load(self.t + h);
            for i in 0..self.u.len() {
                self.u1[i] = self.u[i] + h * self.v[i] + 0.5 * h * h * self.a[i];
                self.v1[i] = self.v[i] + h * self.a[i];
            }
            self.accelerations_from_equilibrium(true);
            return Ok(());
        }
        if nominal {
            return self.trial_grid(QUANTA);
        }
        let lu = self
            .effective(&self.states[self.cur].k, h)
            .ok_or_else(|| SolverError::Singular("effective stiffness".into()))?;
        self.stats.factorizations += 1;
        self.load(self.t + h);
        self.newmark_update(h, &lu, false);
        Ok(())
    }

    /// Trial Newmark step of length `m dt / QUANTA` with the cached factors.
    fn trial_grid(&mut self, m: usize) -> Result<(), SolverError> {
        self.ensure_lu(m)?;
        let h = m as f64 * self.quantum();
        self.load(self.t + h);
        let cur = self.cur;
        if let Some(lu) = self.states[cur].lus[m].take() {
            self.newmark_update(h, &lu.1, m == QUANTA);
            self.states[cur].lus[m] = Some(lu);
        }
        Ok(())
    }

    /// Length of one quantum, s (exact: QUANTA is a power of two).
    fn quantum(&self) -> f64 {
        self.p.dt / QUANTA as f64
    }

    /// Factorizes the effective stiffness of the current state for the
    /// sub-step `m dt / QUANTA` unless cached.
    fn ensure_lu(&mut self, m: usize) -> Result<(), SolverError> {
        let version = self.c_version;
        let cur = self.cur;
        let cached = self.states[cur].lus[m].take();
        let lu = match cached {
            Some((v, lu)) if v == version => Some(lu),
            stale => {
                self.stats.factorizations += 1;
                let h = m as f64 * self.quantum();
                let terms = self.effective_terms(&self.states[cur].k, h);
                match stale {
                    Some((_, mut lu)) => lu.refactor_combination(&terms).then_some(lu),
                    None => BandLu::combination(&terms),
                }
            }
        };
        let lu = lu.ok_or_else(|| SolverError::Singular("effective stiffness".into()))?;
        self.states[cur].lus[m] = Some((version, lu));
        Ok(())
    }

    /// Second-order Taylor sliver of length `s` (shorter than a quantum)
    /// from (u, v, a) into (u1, v1, a1): `u1 = u + s v + s^2 a / 2` (the
    /// displacement on which crossings are solved exactly), trapezoidal
    /// velocity `v1 = v + s (a + a1) / 2`, and `a1` from equilibrium.
    fn trial_taylor(&mut self, s: f64) {
        self.load(self.t + s);
        for i in 0..self.u.len() {
            self.u1[i] = self.u[i] + s * self.v[i] + 0.5 * s * s * self.a[i];
            self.v1[i] = self.v[i] + s * self.a[i];
        }
        self.accelerations_from_equilibrium(true);
        for i in 0..self.u.len() {
            self.v1[i] = self.v[i] + 0.5 * s * (self.a[i] + self.a1[i]);
        }
        self.accelerations_from_equilibrium(true);
    }

    /// The earliest crossing of an interval boundary on the Taylor path of
    /// length `l` (see `trial_taylor`): (edge, upper?, s). An edge counts
    /// when it ends the sliver beyond its interval by more than EVENT_TOL;
    /// its crossing is the first root of `violation - EVENT_TOL / 2` of the
    /// quadratic lift path, found by bisection to rounding.
    fn taylor_event(&self, l: f64) -> Option<(usize, bool, f64)> {
        let mut best: Option<(usize, bool, f64)> = None;
        for (e, edge) in self.model.edges.iter().enumerate() {
            let (d0, d1, d2) = (
                dot(&edge.lift, &self.u),
                dot(&edge.lift, &self.v),
                0.5 * dot(&edge.lift, &self.a),
            );
            let (lo, hi) = edge.law.bounds(self.states[self.cur].regimes[e]);
            for upper in [false, true] {
                let bound = if upper { hi } else { lo };
                if !bound.is_finite() {
                    continue;
                }
                let sg = if upper { 1.0 } else { -1.0 };
                let f = |s: f64| sg * (d0 + s * (d1 + s * d2) - bound) - 0.5 * EVENT_TOL;
                if f(l) <= 0.5 * EVENT_TOL {
                    continue;
                }
                let s = if f(0.0) >= 0.0 {
                    0.0
                } else {
                    // first sign change: before the turning point if the
                    // path is already outside there
                    let turn = if d2 != 0.0 { -d1 / (2.0 * d2) } else { -1.0 };
                    let mut hi_s = if turn > 0.0 && turn < l && f(turn) > 0.0 {
                        turn
                    } else {
                        l
                    };
                    let mut lo_s = 0.0;
                    for _ in 0..200 {
                        let mid = 0.5 * (lo_s + hi_s);
                        if mid <= lo_s || mid >= hi_s {
                            break;
                        }
                        if f(mid) > 0.0 {
                            hi_s = mid;
                        } else {
                            lo_s = mid;
                        }
                    }
                    // land just inside the tolerance band beyond the boundary
                    if f(hi_s).abs() <= f(lo_s).abs() {
                        hi_s
                    } else {
                        lo_s
                    }
                };
                if best.is_none_or(|b| s < b.2) {
                    best = Some((e, upper, s));
                }
            }
        }
        best
    }

    /// Advances by the Taylor sliver `l`, stopping at (and handling) the
    /// first crossing inside it. Returns whether an event happened.
    fn advance_taylor(&mut self, l: f64) -> bool {
        match self.taylor_event(l) {
            Some((e, upper, s)) => {
                self.trial_taylor(s);
                self.stats.event_solves += 1;
                self.commit(s);
                self.handle_event(e, upper);
                true
            }
            None => {
                self.trial_taylor(l);
                self.stats.event_solves += 1;
                self.commit(l);
                false
            }
        }
    }

    /// The Newmark update of length `h` with the factors `lu` of its
    /// effective stiffness; the load at the end is already in `self.f`.
    fn newmark_update(&mut self, h: f64, lu: &BandLu, nominal: bool) {
        let (g, bt) = (self.p.gamma, self.p.beta);
        let a0 = 1.0 / (bt * h * h);
        let a1 = g / (bt * h);
        let a2 = 1.0 / (bt * h);
        let a3 = 0.5 / bt - 1.0;
        let a4 = g / bt - 1.0;
        let a5 = 0.5 * h * (g / bt - 2.0);
        let b = self.m.half_bandwidth();
        let n = self.u.len();
        // element-wise loops over zipped slices (no index checks, so they
        // vectorize; each element's operations are unchanged: the same bits)
        let state = self.u.iter().zip(&self.v).zip(&self.a);
        let pq = self.pp[b..b + n].iter_mut().zip(&mut self.qp[b..b + n]);
        for ((p, q), ((&u, &v), &a)) in pq.zip(state) {
            *p = a0 * u + a2 * v + a3 * a;
            *q = a1 * u + a4 * v + a5 * a;
        }
        BandMatrix::mul_vec2_padded(&self.m, &self.pp, &self.c, &self.qp, &mut self.rp[b..b + n]);
        for (r, f) in self.rp[b..b + n].iter_mut().zip(&self.f) {
            *r += f;
        }
        lu.solve_padded(&mut self.rp);
        self.u1.copy_from_slice(&self.rp[b..b + n]);
        let state = self.u1.iter().zip(&self.u).zip(&self.v).zip(&self.a);
        for ((a1, v1), (((&u1, &u), &v), &a)) in self.a1.iter_mut().zip(&mut self.v1).zip(state) {
            let an = a0 * (u1 - u) - a2 * v - a3 * a;
            *a1 = an;
            *v1 = v + h * ((1.0 - g) * a + g * an);
        }
        if !nominal {
            // A short sub-step (event location) recovers a1 from a0 (u1 - u)
            // with a0 = 1/(beta h^2): for h far below dt the difference loses
            // all its digits. Equilibrium at the end of the sub-step gives the
            // same a1 in exact arithmetic, without the cancellation.
            self.accelerations_from_equilibrium(true);
        }
    }

    fn commit(&mut self, h: f64) {
        std::mem::swap(&mut self.u, &mut self.u1);
        std::mem::swap(&mut self.v, &mut self.v1);
        std::mem::swap(&mut self.a, &mut self.a1);
        self.t += h;
    }

    /// Violation of edge `e`'s interval by displacement `u`: (lower, upper),
    /// positive when outside.
    fn violation(&self, e: usize, u: &[f64]) -> (f64, f64) {
        let edge = &self.model.edges[e];
        let d = dot(&edge.lift, u);
        let (lo, hi) = edge.law.bounds(self.states[self.cur].regimes[e]);
        (lo - d, d - hi)
    }

    /// The earliest edge (by Hermite estimate) that left its interval during
    /// the trial step of length h: (edge, upper?, estimated fraction).
    fn find_violation(&self, h: f64) -> Option<(usize, bool, f64)> {
        let mut best: Option<(usize, bool, f64)> = None;
        for e in 0..self.model.edges.len() {
            let (lo1, hi1) = self.violation(e, &self.u1);
            if lo1 <= EVENT_TOL && hi1 <= EVENT_TOL {
                continue;
            }
            let upper = hi1 > EVENT_TOL;
            let (lo0, hi0) = self.violation(e, &self.u);
            let g = &self.model.edges[e].lift;
            let sgn = if upper { 1.0 } else { -1.0 };
            // violation as a function of tau by cubic Hermite
            let v0 = if upper { hi0 } else { lo0 };
            let v1 = if upper { hi1 } else { lo1 };
            let s0 = sgn * dot(g, &self.v) * h;
            let s1 = sgn * dot(g, &self.v1) * h;
            let tau = hermite_root(v0 - 0.5 * EVENT_TOL, s0, v1 - 0.5 * EVENT_TOL, s1);
            if best.is_none_or(|b| tau < b.2) {
                best = Some((e, upper, tau));
            }
        }
        best
    }

    /// Finds the sub-step fraction at which edge `e` reaches its boundary
    /// (within EVENT_TOL / 10 of half the tolerance beyond it) and leaves
    /// (u1, v1, a1) at that sub-step. Returns the fraction.
    fn locate(&mut self, e: usize, upper: bool, h: f64, guess: f64) -> Result<f64, SolverError> {
        let target = |s: &Self| {
            let (lo, hi) = s.violation(e, &s.u1);
            (if upper { hi } else { lo }) - 0.5 * EVENT_TOL
        };
        let (lo0, hi0) = self.violation(e, &self.u);
        let fa = (if upper { hi0 } else { lo0 }) - 0.5 * EVENT_TOL;
        let fb = target(self);
        let mut br = Bracket::new(0.0, fa, 1.0, fb);
        let mut tau = guess.clamp(1e-6, 1.0);
        let mut best = (1.0, fb);
        for _ in 0..40 {
            self.trial(tau * h)?;
            self.stats.event_solves += 1;
            let ft = target(self);
            if ft.abs() < 0.4 * EVENT_TOL {
                return Ok(tau);
            }
            if ft.abs() < best.1.abs() {
                best = (tau, ft);
            }
            br.narrow(tau, ft);
            if (br.tb - br.ta) * h < 1e-14 * self.p.dt {
                break;
            }
            // Newton on the sub-step length (the slope of the violation is
            // the edge's outward velocity at the sub-step's end).
            let sgn = if upper { 1.0 } else { -1.0 };
            let slope = sgn * dot(&self.model.edges[e].lift, &self.v1) * h;
            tau = br.next(tau, ft, slope);
        }
        let ta = br.ta;
        // accept the closest inside-or-boundary point found
        let t = if best.1 <= 0.5 * EVENT_TOL {
            best.0
        } else {
            ta.max(1e-9)
        };
        self.trial(t * h)?;
        Ok(t)
    }

    /// Edge `e` sits on the boundary of its regime (upper or lower): switch
    /// regime or bounce.
    pub(super) fn handle_event(&mut self, e: usize, upper: bool) {
        self.apply_event(e, upper);
        self.update_acceleration();
    }

    /// The regime switch or impact of `handle_event`, without recomputing
    /// the accelerations (the modal method does not need them).
    pub(super) fn apply_event(&mut self, e: usize, upper: bool) {
        let edge = &self.model.edges[e];
        let r = self.states[self.cur].regimes[e];
        let ddot = dot(&edge.lift, &self.v);
        let next = match (r, upper) {
            (Regime::Lifted, false) => Regime::Contact,
            (Regime::Lifted, true) => Regime::Capped,
            (Regime::Contact, _) => Regime::Lifted,
            (Regime::Capped, _) => Regime::Lifted,
        };
        let closing = match (r, upper) {
            (Regime::Lifted, false) => ddot < 0.0,
            (Regime::Lifted, true) => ddot > 0.0,
            _ => false,
        };
        let mut new_regime = next;
        if let (true, Some(es)) = (closing, edge.law.restitution) {
            let bounce = ddot.abs() >= self.p.impact_velocity_min;
            let e_used = if bounce { es } else { 0.0 };
            let ped = &self.model.pedestals[edge.pedestal];
            let dof = ped.geometry.dof;
            let lever = ped.geometry.edge_lever(edge.side);
            let (zy, th) = (self.v[dof + 1], self.v[dof + 2]);
            // the other edge of the pedestal, when seated, takes part in the
            // impact as a second closed contact with the same restitution
            // (docs/model.md, section 2, "Impacts")
            let held = self.model.edges.iter().enumerate().find(|&(k, o)| {
                k != e
                    && o.pedestal == edge.pedestal
                    && self.states[self.cur].regimes[k] == Regime::Contact
            });
            let bouncing = pedestal::ImpactContact {
                lever,
                normal: if upper { -1.0 } else { 1.0 },
            };
            let mut contacts = [bouncing; 2];
            if let Some((_, o)) = held {
                contacts[1] = pedestal::ImpactContact {
                    lever: ped.geometry.edge_lever(o.side),
                    normal: 1.0,
                };
            }
            let n = 1 + usize::from(held.is_some());
            let out = pedestal::simultaneous_impact(
                ped.mass,
                ped.inertia,
                &contacts[..n],
                e_used,
                zy,
                th,
            );
            let (zy2, th2) = (out.zy_dot, out.theta_dot);
            // signed vertical impulses (positive up)
            let imp = contacts[0].normal * out.impulses[0];
            let held_impulse = held.map(|(k, _)| (k, out.impulses[1]));
            self.v[dof + 1] = zy2;
            self.v[dof + 2] = th2;
            if bounce && e_used > 0.0 {
                new_regime = r;
                self.stats.impacts += 1;
            }
            self.impacts.push(ImpactEvent {
                t: self.t,
                edge: e,
                kind: if upper {
                    ImpactKind::Cap
                } else {
                    ImpactKind::Foundation
                },
                normal_velocity: (ddot, zy2 + lever * th2),
                zy_dot: (zy, zy2),
                theta_dot: (th, th2),
                impulse: imp,
                held_impulse,
                restitution: e_used,
                lift: dot(&edge.lift, &self.u),
            });
        }
        if new_regime != r {
            self.stats.regime_changes += 1;
            let mut regs = self.states[self.cur].regimes.clone();
            regs[e] = new_regime;
            if new_regime != Regime::Contact {
                self.lifted_off[e] = true;
            }
            self.cur = self.state_index(&regs);
        }
    }

    /// Advances one time step (with any events inside it).
    pub fn step(&mut self) -> Result<(), SolverError> {
        if self.modal.is_some() {
            return self.step_modal();
        }
        if !self.speeds.is_constant() {
            self.update_speeds();
        }
        self.update_rub();
        let t_end = self.t0 + (self.stats.steps + 1) as f64 * self.p.dt;
        let q = self.quantum();
        let tiny = super::time_floor(self.p.dt, t_end);
        let mut events = 0;
        loop {
            let h = t_end - self.t;
            if h <= tiny {
                break;
            }
            // Off the quantum grid (after an event): a Taylor sliver back on it.
            let m = ((h / q + 1e-6).floor() as usize).min(QUANTA);
            let r = h - m as f64 * q;
            if m == 0 || r > tiny {
                if self.advance_taylor(if m == 0 { h } else { r }) {
                    events += 1;
                }
            } else {
                self.trial_grid(m)?;
                match self.find_violation(m as f64 * q) {
                    None => {
                        self.commit(m as f64 * q);
                        // land exactly on the step's end
                        if m == QUANTA || t_end - self.t <= tiny {
                            break;
                        }
                        continue;
                    }
                    Some((_, _, tau)) => {
                        // Newmark (cached factors) to the last grid point
                        // before the crossing, then locate it inside one
                        // quantum on the Taylor path.
                        let mut j = ((tau * m as f64).floor() as usize).min(m - 1);
                        while j > 0 {
                            self.trial_grid(j)?;
                            self.stats.event_solves += 1;
                            if self.find_violation(j as f64 * q).is_none() {
                                self.commit(j as f64 * q);
                                break;
                            }
                            j /= 2;
                        }
                        if let Some((e, upper, s)) = self.taylor_event(q) {
                            self.trial_taylor(s);
                            self.stats.event_solves += 1;
                            self.commit(s);
                            self.handle_event(e, upper);
                        } else {
                            // the Taylor path stays inside over this quantum:
                            // locate on the Newmark path (refactorizes)
                            self.trial_grid(1)?;
                            self.stats.event_solves += 1;
                            match self.find_violation(q) {
                                None => {
                                    self.commit(q);
                                    continue;
                                }
                                Some((e, upper, guess)) => {
                                    self.stats.locate_fallbacks += 1;
                                    let tau = self.locate(e, upper, q, guess)?;
                                    self.commit(tau * q);
                                    self.handle_event(e, upper);
                                }
                            }
                        }
                    }
                }
                events += 1;
            }
            if events > 200 {
                return Err(SolverError::Chatter { t: self.t });
            }
        }
        self.t = t_end;
        self.stats.steps += 1;
        for (e, edge) in self.model.edges.iter().enumerate() {
            let d = dot(&edge.lift, &self.u);
            if d > self.max_lift[e] {
                self.max_lift[e] = d;
            }
        }
        self.check_finite()
    }

    fn update_speeds(&mut self) {
        let t = self.t + 0.5 * self.p.dt;
        // (checked shaft by shaft: no allocation on the steps that keep C)
        let changed = self
            .speeds
            .shafts
            .iter()
            .zip(&self.c_omegas)
            .any(|(s, b)| (s.at(t).0 - b).abs() > 1e-4 * b.abs().max(1.0));
        if changed {
            let w = self.speeds.omegas(t);
            let (base, gyro) = &self.c_parts;
            self.c.set_plus_scaled(base, &gyro_terms(gyro, &w));
            self.c_omegas = w;
            // every state's factors are now stale (refactorized on use)
            self.c_version += 1;
        }
    }

    pub(super) fn check_finite(&self) -> Result<(), SolverError> {
        let lim = self.p.divergence_limit;
        // one branch-free pass (vectorizable) in the common case; the DOF
        // is looked up only when something is wrong
        let bad = |x: f64| !x.is_finite() || x.abs() > lim;
        if !self.u.iter().fold(false, |acc, &x| acc | bad(x)) {
            return Ok(());
        }
        for (i, &x) in self.u.iter().enumerate() {
            if bad(x) {
                return Err(SolverError::Diverged {
                    t: self.t,
                    dof: self.model.dofs[i].to_string(),
                    value: x,
                });
            }
        }
        Ok(())
    }

    /// Kinetic plus elastic energy `v'Mv/2 + u'Ku/2` with the linear
    /// stiffness of the current state (for conservation checks), J.
    pub fn energy(&self) -> f64 {
        let n = self.u.len();
        let mut mv = vec![0.0; n];
        let mut ku = vec![0.0; n];
        self.m.mul_vec(&self.v, &mut mv);
        self.states[self.cur].k.mul_vec(&self.u, &mut ku);
        0.5 * (dot_dense(&self.v, &mv) + dot_dense(&self.u, &ku))
    }

    /// Lift of each edge now, m (under the modal method from the followed
    /// displacements: stale between events if the observer's
    /// [`super::Watch::without_edge_lifts`] is set).
    pub fn lifts(&self) -> Vec<f64> {
        self.model.edge_lifts(&self.u)
    }

    /// Side of edge e.
    pub fn edge_side(&self, e: usize) -> Side {
        self.model.edges[e].side
    }
}

fn dot_dense(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// A sign-change bracket `[ta, tb]` of an event function (`f(ta) <= 0 <
/// f(tb)`), narrowed by Newton steps kept inside it, with regula falsi
/// (Illinois: the endpoint that stays twice in a row has its value halved)
/// when Newton would leave it, and bisection as the last resort. Shared by
/// the Newmark and the modal event location.
pub(super) struct Bracket {
    pub(super) ta: f64,
    pub(super) fa: f64,
    pub(super) tb: f64,
    pub(super) fb: f64,
    side: i8,
}

impl Bracket {
    pub(super) fn new(ta: f64, fa: f64, tb: f64, fb: f64) -> Self {
        Bracket {
            ta,
            fa,
            tb,
            fb,
            side: 0,
        }
    }

    /// Moves the endpoint on the side of `f(tau) = ft`.
    pub(super) fn narrow(&mut self, tau: f64, ft: f64) {
        if ft > 0.0 {
            self.tb = tau;
            self.fb = ft;
            if self.side == 1 {
                self.fa *= 0.5;
            }
            self.side = 1;
        } else {
            self.ta = tau;
            self.fa = ft;
            if self.side == -1 {
                self.fb *= 0.5;
            }
            self.side = -1;
        }
    }

    /// The next trial point after `tau`, where `f = ft` with slope `slope`.
    pub(super) fn next(&self, tau: f64, ft: f64, slope: f64) -> f64 {
        let (ta, fa, tb, fb) = (self.ta, self.fa, self.tb, self.fb);
        let newton = tau - ft / slope;
        let t = if slope > 0.0 && newton > ta && newton < tb {
            newton
        } else {
            (ta * fb - tb * fa) / (fb - fa)
        };
        if t > ta && t < tb { t } else { 0.5 * (ta + tb) }
    }
}

/// First root in (0, 1] of the cubic Hermite p with p(0) = y0 < 0 (inside),
/// p'(0) = s0, p(1) = y1 > 0, p'(1) = s1; 1 if none is found.
fn hermite_root(y0: f64, s0: f64, y1: f64, s1: f64) -> f64 {
    let p = |t: f64| {
        let t2 = t * t;
        let t3 = t2 * t;
        (2.0 * t3 - 3.0 * t2 + 1.0) * y0
            + (t3 - 2.0 * t2 + t) * s0
            + (-2.0 * t3 + 3.0 * t2) * y1
            + (t3 - t2) * s1
    };
    let n = 16;
    let mut a = 0.0;
    let mut pa = p(0.0);
    for k in 1..=n {
        let b = k as f64 / n as f64;
        let pb = p(b);
        if pa <= 0.0 && pb > 0.0 {
            let (mut lo, mut hi) = (a, b);
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                if p(mid) > 0.0 {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            return 0.5 * (lo + hi);
        }
        a = b;
        pa = pb;
    }
    1.0
}
