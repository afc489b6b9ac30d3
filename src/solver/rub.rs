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
//! **Casing.** With `casing_stiffness > 0` the ring is a 2-DOF body on a
//! damped support ([`Casing`]) loaded by the force's reaction, and `(x,
//! y)`, `(x', y')` above are relative to it; its damping dissipates the
//! backward whirl a full annular rub drives (Muszynska, ch. 7).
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
    /// The moving casing ring, when it has a support stiffness.
    pub casing: Option<Casing>,
    /// The truth so far.
    pub truth: RubTruth,
    in_contact: bool,
}

/// A casing ring on an elastic, damped support (isotropic): `m_s x'' + c_s
/// x' + k_s x = -F` per direction, `F` the rub force on the disk (its
/// reaction loads the ring). Integrated by average-acceleration Newmark
/// with the force held over each step, like the rotor's rub force.
#[derive(Clone, Debug)]
pub struct Casing {
    /// Mass m_s, kg.
    pub mass: f64,
    /// Support stiffness k_s, N/m.
    pub stiffness: f64,
    /// Support damping c_s, N s/m.
    pub damping: f64,
    /// Displacement of the ring from its offset, m (x, y).
    pub x: [f64; 2],
    /// Velocity, m/s.
    pub v: [f64; 2],
    /// Acceleration, m/s^2.
    pub a: [f64; 2],
    /// Time of the state, s (`None`: not yet started).
    pub t: Option<f64>,
}

impl Casing {
    /// Advances the ring to time `t` under the force `p` on it (N, held
    /// since its last time): average-acceleration Newmark, unconditionally
    /// stable for the support's own stiffness.
    fn advance(&mut self, t: f64, p: [f64; 2]) {
        let Some(t0) = self.t else {
            self.t = Some(t);
            return;
        };
        let h = t - t0;
        if h <= 0.0 {
            return;
        }
        let (m, c, k) = (self.mass, self.damping, self.stiffness);
        let lhs = m + 0.5 * h * c + 0.25 * h * h * k;
        for i in 0..2 {
            let (x, v, a) = (self.x[i], self.v[i], self.a[i]);
            let a1 = (p[i] - c * (v + 0.5 * h * a) - k * (x + h * v + 0.25 * h * h * a)) / lhs;
            self.x[i] = x + h * v + 0.25 * h * h * (a + a1);
            self.v[i] = v + 0.5 * h * (a + a1);
            self.a[i] = a1;
        }
        self.t = Some(t);
    }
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
            casing: (cfg.casing_stiffness > 0.0).then_some(Casing {
                mass: cfg.casing_mass,
                stiffness: cfg.casing_stiffness,
                damping: cfg.casing_damping,
                x: [0.0; 2],
                v: [0.0; 2],
                a: [0.0; 2],
                t: None,
            }),
            truth: RubTruth::empty(),
            in_contact: false,
        })
    }

    /// Contact force on the disk (x, y), N, and the penetration `r - c`, m,
    /// for displacements `u`, velocities `v` and spin `omega` (rad/s).
    /// The ring's displacement and velocity are the casing's, when it moves.
    pub fn force_at(&self, u: &[f64], v: &[f64], omega: f64) -> ([f64; 2], f64) {
        let (rx, rv) = match &self.casing {
            Some(c) => (c.x, c.v),
            None => ([0.0; 2], [0.0; 2]),
        };
        let x = u[self.dof] - self.offset.0 - rx[0];
        let y = u[self.dof + 1] - self.offset.1 - rx[1];
        let r = x.hypot(y);
        let pen = r - self.clearance;
        if !(pen > 0.0) || r == 0.0 {
            return ([0.0; 2], pen);
        }
        let (vx, vy) = (v[self.dof] - rv[0], v[self.dof + 1] - rv[1]);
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

    /// Re-evaluates the force from the state at the start of a step (at
    /// time `t`; a moving casing is first advanced to `t` under the
    /// reaction of the force held since its last update) and counts the
    /// step in the truth. Returns whether the force changed.
    pub fn update(&mut self, t: f64, u: &[f64], v: &[f64], omega: f64) -> bool {
        if let Some(c) = &mut self.casing {
            c.advance(t, [-self.force[0], -self.force[1]]);
        }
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

#[cfg(test)]
mod tests {
    use super::Casing;

    #[test]
    fn casing_free_decay_follows_the_damped_oscillator() {
        // 5 kg on 1e7 N/m (omega 1414 rad/s), zeta 0.05, released from
        // 10 um: x(t) = e^(-zeta w t) (x0 cos wd t + zeta w x0 / wd sin wd t).
        // Average-acceleration Newmark's period error (w h)^2 / 12 = 1.7e-5
        // gives 1e-3 rad of phase after 0.05 s (11 periods).
        let (m, k, zeta, x0, h): (f64, f64, f64, f64, f64) = (5.0, 1e7, 0.05, 1e-5, 1e-5);
        let w = (k / m).sqrt();
        let mut c = Casing {
            mass: m,
            stiffness: k,
            damping: 2.0 * zeta * (k * m).sqrt(),
            x: [x0, 0.0],
            v: [0.0; 2],
            a: [-k * x0 / m, 0.0],
            t: Some(0.0),
        };
        let wd = w * (1.0 - zeta * zeta).sqrt();
        let mut worst: f64 = 0.0;
        for n in 1..=5000 {
            let t = n as f64 * h;
            c.advance(t, [0.0; 2]);
            let want =
                (-zeta * w * t).exp() * (x0 * (wd * t).cos() + zeta * w * x0 / wd * (wd * t).sin());
            worst = worst.max((c.x[0] - want).abs());
        }
        assert!(worst < 2e-3 * x0, "largest error {worst:e} m");
        assert_eq!(c.x[1], 0.0);
        // no time passed: nothing moves
        let before = c.x;
        c.advance(0.05, [1.0, 1.0]);
        assert_eq!(c.x, before);
    }
}
