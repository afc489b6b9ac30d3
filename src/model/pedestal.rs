//! Bearing pedestal: a rigid body with 3 DOF (Zx, Zy, theta) on two bolted
//! edges, derived from the geometry of the paper's Fig. 5 (see
//! `docs/model.md` for the derivation and where it departs from eqs. (2)-(8)).
//!
//! Coordinates are displacements from the reference configuration (the
//! pedestal seated on an unloaded foundation), so no constant offsets appear.
//! With small rotation theta (positive from +X toward +Y) a point at offset
//! (px, py) from the mass centre C moves by `(Zx - theta py, Zy + theta px)`.
//! The offsets are D = (0, H - h) (bearing centre), A = (-L/2, -h) and
//! B = (+L/2, -h) (the edges at the foundation).

use crate::config::Side;

/// Sparse gradient: a scalar `s = sum g_i q_i`.
pub type Gradient = Vec<(usize, f64)>;

/// Rigid-body kinematics of one pedestal.
#[derive(Clone, Debug)]
pub struct PedestalGeometry {
    /// Global index of Zx (Zy and theta follow).
    pub dof: usize,
    /// Edge distance L, m.
    pub width: f64,
    /// Bearing-centre height H, m.
    pub bearing_height: f64,
    /// Mass-centre height h, m.
    pub cg_height: f64,
}

impl PedestalGeometry {
    /// Offset of a point from C.
    fn offset_of(&self, p: Point) -> (f64, f64) {
        let h = self.cg_height;
        match p {
            Point::Bearing => (0.0, self.bearing_height - h),
            Point::Edge(Side::A) => (-0.5 * self.width, -h),
            Point::Edge(Side::B) => (0.5 * self.width, -h),
        }
    }

    /// Gradient of the x displacement of a point: Zx - theta py.
    pub fn x_of(&self, p: Point) -> Gradient {
        let (_, py) = self.offset_of(p);
        vec![(self.dof, 1.0), (self.dof + 2, -py)]
    }

    /// Gradient of the y displacement of a point: Zy + theta px.
    pub fn y_of(&self, p: Point) -> Gradient {
        let (px, _) = self.offset_of(p);
        vec![(self.dof + 1, 1.0), (self.dof + 2, px)]
    }

    /// Horizontal lever of an edge about C (px), m: a vertical impulse I at
    /// the edge changes J theta' by px I.
    pub fn edge_lever(&self, side: Side) -> f64 {
        self.offset_of(Point::Edge(side)).0
    }
}

/// A material point of the pedestal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Point {
    /// Bearing centre D.
    Bearing,
    /// Edge A or B at the foundation.
    Edge(Side),
}

/// Contact regime of an edge, eq. (1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Regime {
    /// Pressed into the foundation (d <= 0).
    Contact,
    /// Lifted, bolt stretching (0 <= d <= gap).
    Lifted,
    /// Lifted past the bolt-cap gap (d >= gap).
    Capped,
}

impl Regime {
    /// Short code for CSV output: 0 contact, 1 lifted, 2 capped.
    pub fn code(self) -> u8 {
        match self {
            Regime::Contact => 0,
            Regime::Lifted => 1,
            Regime::Capped => 2,
        }
    }
}

/// Vertical force law of one edge, continuous and piecewise linear in the
/// edge lift `d` (m, positive up). The force on the pedestal, positive up, is
///
/// * `-P - Kd d` for `d <= 0` (contact),
/// * `-P - Km d` for `0 <= d <= delta` (bolt stretch),
/// * `-P - Km delta - Ku (d - delta)` beyond the cap,
///
/// i.e. eq. (1)'s stiffnesses integrated so the force never jumps. The preload
/// `P` clamps the edge: it lifts only when the pull exceeds `P` plus its share
/// of the weight.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct EdgeLaw {
    /// Kd, N/m.
    pub contact_stiffness: f64,
    /// Km, N/m.
    pub bolt_stiffness: f64,
    /// Ku, N/m.
    pub cap_stiffness: f64,
    /// delta, m (infinite when there is no cap within reach).
    pub gap: f64,
    /// P, N.
    pub preload: f64,
    /// e_s for impacts at this edge; `None` for a bolted edge (no bounce).
    pub restitution: Option<f64>,
}

impl EdgeLaw {
    /// Stiffness of the regime, N/m.
    pub fn stiffness(&self, r: Regime) -> f64 {
        match r {
            Regime::Contact => self.contact_stiffness,
            Regime::Lifted => self.bolt_stiffness,
            Regime::Capped => self.cap_stiffness,
        }
    }

    /// Constant part of the force in the regime: F = -k d + constant, N.
    pub fn constant(&self, r: Regime) -> f64 {
        match r {
            Regime::Contact | Regime::Lifted => -self.preload,
            Regime::Capped => -self.preload - (self.bolt_stiffness - self.cap_stiffness) * self.gap,
        }
    }

    /// Force on the pedestal, N, positive up.
    pub fn force(&self, d: f64) -> f64 {
        let r = self.regime_of(d);
        self.constant(r) - self.stiffness(r) * d
    }

    /// The regime a lift `d` lies in.
    pub fn regime_of(&self, d: f64) -> Regime {
        if d <= 0.0 {
            Regime::Contact
        } else if d <= self.gap {
            Regime::Lifted
        } else {
            Regime::Capped
        }
    }

    /// Interval of `d` belonging to a regime.
    pub fn bounds(&self, r: Regime) -> (f64, f64) {
        match r {
            Regime::Contact => (f64::NEG_INFINITY, 0.0),
            Regime::Lifted => (0.0, self.gap),
            Regime::Capped => (self.gap, f64::INFINITY),
        }
    }

    /// Potential energy stored in the edge's springs at lift `d` relative to
    /// d = 0, excluding the preload's work, J.
    pub fn spring_energy(&self, d: f64) -> f64 {
        if d <= 0.0 {
            0.5 * self.contact_stiffness * d * d
        } else if d <= self.gap {
            0.5 * self.bolt_stiffness * d * d
        } else {
            let g = self.gap;
            0.5 * self.bolt_stiffness * g * g
                + self.bolt_stiffness * g * (d - g)
                + 0.5 * self.cap_stiffness * (d - g).powi(2)
        }
    }
}

/// Velocity jump of an impact at one edge, eqs. (13)-(18) with the impulse
/// balance solved correctly (the printed eq. (19) has J - m a^2 in the
/// denominator, which creates energy).
///
/// A vertical impulse `I` at lever `a` changes `m Zy' += I` and
/// `J theta' += a I`; the edge's normal velocity `v = Zy' + a theta'` becomes
/// `-e v`, so `I = -(1 + e) v m J / (J + m a^2)`. Returns the new
/// `(Zy', theta')` and the impulse.
pub fn impact(m: f64, j: f64, a: f64, e: f64, zy_dot: f64, theta_dot: f64) -> (f64, f64, f64) {
    let v = zy_dot + a * theta_dot;
    let imp = -(1.0 + e) * v * m * j / (j + m * a * a);
    (zy_dot + imp / m, theta_dot + a * imp / j, imp)
}

/// Impact at the edge with lever `a` while the edge with lever `b` stays
/// seated (docs/model.md, departure 5): impulses `I_a`, `I_b` such that the
/// impacting edge's normal velocity becomes `-e v` and the seated edge keeps
/// its own. With normal velocities `v_j = Zy' + a_j theta'`, impulses change
/// them by `dv_j = sum_i (1/m + a_j a_i / J) I_i`. Returns the new
/// `(Zy', theta')` and the two impulses.
pub fn impact_held(
    m: f64,
    j: f64,
    a: f64,
    b: f64,
    e: f64,
    zy_dot: f64,
    theta_dot: f64,
) -> (f64, f64, f64, f64) {
    let w = |p: f64, q: f64| 1.0 / m + p * q / j;
    let (waa, wab, wbb) = (w(a, a), w(a, b), w(b, b));
    let dva = -(1.0 + e) * (zy_dot + a * theta_dot);
    // [waa wab; wab wbb] [Ia; Ib] = [dva; 0]
    let det = waa * wbb - wab * wab;
    let ia = wbb * dva / det;
    let ib = -wab * dva / det;
    (
        zy_dot + (ia + ib) / m,
        theta_dot + (a * ia + b * ib) / j,
        ia,
        ib,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_law_is_continuous() {
        let law = EdgeLaw {
            contact_stiffness: 3.9e10,
            bolt_stiffness: 4e2,
            cap_stiffness: 4e6,
            gap: 1e-4,
            preload: 0.0,
            restitution: Some(0.6),
        };
        for b in [0.0, 1e-4] {
            let (f0, f1) = (law.force(b - 1e-15), law.force(b + 1e-15));
            assert!((f0 - f1).abs() < 1e-3, "jump at {b}: {f0} vs {f1}");
        }
        assert!((law.force(2e-4) - (-4e2 * 1e-4 - 4e6 * 1e-4)).abs() < 1e-9);
    }

    #[test]
    fn impact_restores_relative_velocity_and_conserves_energy_at_e1() {
        let (m, j, a) = (8.0, 0.035, 0.1);
        let (zy, th) = (-0.02, 0.3);
        let (zy2, th2, _) = impact(m, j, a, 1.0, zy, th);
        let e0 = 0.5 * m * zy * zy + 0.5 * j * th * th;
        let e1 = 0.5 * m * zy2 * zy2 + 0.5 * j * th2 * th2;
        assert!((e0 - e1).abs() < 1e-15 * e0.max(1.0));
        assert!(((zy2 + a * th2) + (zy + a * th)).abs() < 1e-15);
    }

    #[test]
    fn held_impact_turns_about_the_seated_edge() {
        let (m, j, a, b) = (8.0, 0.035, 0.1, -0.1);
        let (zy, th) = (-0.01, -0.2); // edge B closing at 0.03 m/s, A at +0.01
        let (zy2, th2, ia, ib) = impact_held(m, j, a, b, 0.6, zy, th);
        assert!(((zy2 + a * th2) + 0.6 * (zy + a * th)).abs() < 1e-15);
        assert!(((zy2 + b * th2) - (zy + b * th)).abs() < 1e-15);
        assert!((m * (zy2 - zy) - (ia + ib)).abs() < 1e-15);
        assert!((j * (th2 - th) - (a * ia + b * ib)).abs() < 1e-15);
    }
}
