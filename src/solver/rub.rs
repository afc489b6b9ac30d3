//! Rotor-stator rub: one disk against a stationary casing ring, the classic
//! penalty model (Chu & Zhang 1998, J. Sound Vib. 210; Muszynska,
//! *Rotordynamics*, ch. 7), derived in `docs/model.md`, "Rotor-stator rub".
//!
//! With `(x, y)` the disk centre relative to the ring centre (the disk's
//! node displacement minus the ring's offset from the bearing line) and
//! `r = |(x, y)|`, the disk touches once `r > c`:
//!
//! - normal force `F_n = k_r (r - c)`, along `-(x, y) / r` (inward);
//! - friction `mu F_n` along `-sign(v_t) t`, with `t = (-y, x) / r` the
//!   direction of positive spin (+X toward +Y, `docs/model.md`) and
//!   `v_t = Omega R + (x y' - y x') / r` the sliding speed of the disk's
//!   surface on the ring at the contact point (spin plus whirl);
//!
//! so `F_x = -F_n (x - mu s y) / r`, `F_y = -F_n (y + mu s x) / r`,
//! `s = sign(v_t)`. With forward spin `s = 1`, and the friction pushes the
//! contact point backward: it drives backward whirl. The friction torque on
//! the spin is taken by the drive (the speeds are prescribed).
//!
//! **Integration.** The force is evaluated from the state at the start of
//! each Newmark step and held over the step and every sub-step inside it
//! (explicitly lagged), so the cached factorizations per contact state stay
//! valid. The lag is an explicit treatment of a stiffness `k_r` acting on
//! the disk mass: stable for `omega_rub dt < 2`, `omega_rub = sqrt(k_r /
//! m_disk)`, and accurate to a few per cent of the contact frequency for
//! `omega_rub dt <= 0.2` ([`crate::config::RUB_OMEGA_DT_MAX`]), which
//! validation enforces. The modal method cannot take a state-dependent force
//! in closed form; a run with a rub is integrated by Newmark.

use crate::config::{RigConfig, RubConfig, rub_disk};
use crate::model::Model;

/// What the rub did (the ground truth), counted over the steps since the
/// last [`Rub::reset_truth`].
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct RubTruth {
    /// Contact episodes: entries into contact (`r > c` at a step's start
    /// after `r <= c` at the previous one); a contact going on when the
    /// count starts counts as one.
    pub contacts: u64,
    /// Steps that started in contact.
    pub contact_steps: u64,
    /// Steps counted.
    pub steps: u64,
    /// Largest penetration `r - c`, m (negative: the closest approach
    /// stayed that far inside the clearance).
    pub max_penetration: f64,
}

impl RubTruth {
    /// Nothing counted yet (the maximum penetration below any value).
    pub fn empty() -> Self {
        RubTruth {
            max_penetration: f64::NEG_INFINITY,
            ..RubTruth::default()
        }
    }

    /// Fraction of the time in contact (0 without steps).
    pub fn contact_fraction(&self) -> f64 {
        if self.steps == 0 {
            0.0
        } else {
            self.contact_steps as f64 / self.steps as f64
        }
    }
}

/// A configured rub and its state.
#[derive(Clone, Debug)]
pub struct Rub {
    /// Global index of the disk node's x DOF (y follows).
    pub dof: usize,
    /// Shaft index of the disk (whose speed is `Omega`).
    pub shaft: usize,
    /// Radial clearance c, m.
    pub clearance: f64,
    /// Contact stiffness k_r, N/m.
    pub stiffness: f64,
    /// Coulomb friction coefficient mu.
    pub friction: f64,
    /// Ring centre relative to the bearing line, m.
    pub offset: (f64, f64),
    /// Disk radius at the contact, m.
    pub radius: f64,
    /// Force applied over the current step, N (on x, y).
    pub force: [f64; 2],
    /// The truth so far.
    pub truth: RubTruth,
    in_contact: bool,
}

impl Rub {
    /// The rub of `cfg` (validated) on `model`, built from `rig`.
    pub fn new(model: &Model, rig: &RigConfig, cfg: &RubConfig) -> Result<Self, String> {
        let d = rub_disk(rig, &cfg.disk).ok_or_else(|| {
            format!(
                "rub.disk: `{}` is not a disk of the rig (by name or node:N)",
                cfg.disk
            )
        })?;
        let node = rig.disks[d].node;
        let n = model
            .nodes
            .iter()
            .find(|n| n.id == node)
            .ok_or_else(|| format!("rub.disk: node {node} is not in the model"))?;
        Ok(Rub {
            dof: n.dof,
            shaft: n.shaft,
            clearance: cfg.clearance,
            stiffness: cfg.contact_stiffness,
            friction: cfg.friction,
            offset: (cfg.offset_x, cfg.offset_y),
            radius: cfg.radius,
            force: [0.0; 2],
            truth: RubTruth::empty(),
            in_contact: false,
        })
    }

    /// Contact force on the disk (x, y), N, and the penetration `r - c`, m,
    /// for displacements `u`, velocities `v` and spin `omega` (rad/s).
    pub fn force_at(&self, u: &[f64], v: &[f64], omega: f64) -> ([f64; 2], f64) {
        let x = u[self.dof] - self.offset.0;
        let y = u[self.dof + 1] - self.offset.1;
        let r = x.hypot(y);
        let pen = r - self.clearance;
        if !(pen > 0.0) || r == 0.0 {
            return ([0.0; 2], pen);
        }
        let (vx, vy) = (v[self.dof], v[self.dof + 1]);
        let fnorm = self.stiffness * pen;
        let vt = omega * self.radius + (x * vy - y * vx) / r;
        let s = if vt > 0.0 {
            1.0
        } else if vt < 0.0 {
            -1.0
        } else {
            0.0
        };
        let mu = self.friction * s;
        ([-fnorm * (x - mu * y) / r, -fnorm * (y + mu * x) / r], pen)
    }

    /// Re-evaluates the force from the state at the start of a step and
    /// counts the step in the truth. Returns whether the force changed.
    pub fn update(&mut self, u: &[f64], v: &[f64], omega: f64) -> bool {
        let (f, pen) = self.force_at(u, v, omega);
        let touching = pen > 0.0;
        let t = &mut self.truth;
        t.steps += 1;
        if touching {
            t.contact_steps += 1;
            if !self.in_contact {
                t.contacts += 1;
            }
        }
        if pen > t.max_penetration {
            t.max_penetration = pen;
        }
        self.in_contact = touching;
        let changed = f != self.force;
        self.force = f;
        changed
    }

    /// Adds the held force to a load vector (nothing when it is zero, so a
    /// rub that never touches leaves every load bit for bit as without it).
    pub fn add_force(&self, f: &mut [f64]) {
        if self.force != [0.0; 2] {
            f[self.dof] += self.force[0];
            f[self.dof + 1] += self.force[1];
        }
    }

    /// Restarts the truth (after the run-in); a contact going on counts
    /// as an episode of the new count.
    pub fn reset_truth(&mut self) {
        self.in_contact = false;
        self.truth = RubTruth::empty();
    }
}
