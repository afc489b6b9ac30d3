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
    /// Every regime, in code order.
    pub const ALL: [Regime; 3] = [Regime::Contact, Regime::Lifted, Regime::Capped];

    /// The name written in `/truth/contacts` (`contact`, `lifted`, `capped`).
    pub fn name(self) -> &'static str {
        match self {
            Regime::Contact => "contact",
            Regime::Lifted => "lifted",
            Regime::Capped => "capped",
        }
    }

    /// The regime of a `/truth/contacts` name.
    pub fn from_name(name: &str) -> Option<Regime> {
        Self::ALL.into_iter().find(|r| r.name() == name)
    }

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

/// One contact point of a pedestal taking part in an impact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImpactContact {
    /// Horizontal lever about C (`px` of the edge), m.
    pub lever: f64,
    /// Direction of the contact's push on the pedestal: +1 for the
    /// foundation below the edge, -1 for the bolt cap above it.
    pub normal: f64,
}

impl ImpactContact {
    /// Normal (gap-opening) velocity `s (Zy' + a theta')`, m/s.
    pub fn gap_velocity(&self, zy_dot: f64, theta_dot: f64) -> f64 {
        self.normal * (zy_dot + self.lever * theta_dot)
    }
}

/// Outcome of [`simultaneous_impact`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImpactOutcome {
    /// Zy' after the impact, m/s.
    pub zy_dot: f64,
    /// theta' after the impact, rad/s.
    pub theta_dot: f64,
    /// Normal impulse at each contact (>= 0, along its push), N s; unused
    /// entries are 0.
    pub impulses: [f64; 2],
}

/// Frictionless simultaneous impact of the pedestal (a rigid body with
/// vertical contact points, mass `m`, inertia `J` about C) at one or two
/// closed contacts, with Newton's restitution law and a complementarity
/// condition at each (Pfeiffer & Glocker, *Multibody Dynamics with
/// Unilateral Contacts*, 1996, ch. 7; Glocker, *Set-Valued Force Laws*,
/// 2001): with gap velocities `g` before (`-`) and after (`+`),
///
/// ```text
/// g+ = g- + W L,    W_ij = s_i s_j (1/m + a_i a_j / J),
/// xi = g+ + e g- >= 0,   L >= 0,   xi_i L_i = 0.
/// ```
///
/// `W` is positive definite (two distinct levers), so the linear
/// complementarity problem has exactly one solution, found here by
/// enumerating the active sets. With one `e` at every contact the kinetic
/// energy changes by `L'(g+ + g-)/2 = -(1 - e) / (2 (1 + e)) L'WL <= 0`
/// (use `xi_i L_i = 0` twice): none is lost at e = 1 and none is ever
/// created. The impacting edge enters with `g- < 0`; a seated edge takes an
/// impulse only if the impact would drive it into the foundation faster
/// than `e` times its own approach allows. Displacements do not change.
pub fn simultaneous_impact(
    m: f64,
    j: f64,
    contacts: &[ImpactContact],
    e: f64,
    zy_dot: f64,
    theta_dot: f64,
) -> ImpactOutcome {
    let n = contacts.len().min(2);
    let w = |p: &ImpactContact, q: &ImpactContact| {
        p.normal * q.normal * (1.0 / m + p.lever * q.lever / j)
    };
    let mut q = [0.0; 2];
    for (qi, c) in q.iter_mut().zip(&contacts[..n]) {
        *qi = (1.0 + e) * c.gap_velocity(zy_dot, theta_dot);
    }
    let mut lam = [0.0; 2];
    // active sets in order: none, {0}, {1}, {0, 1}; the first feasible one
    // is the solution (unique for a positive definite W)
    let tol = 1e-12 * q.iter().map(|x| x.abs()).fold(0.0, f64::max);
    let feasible = |l: &[f64; 2]| {
        (0..n).all(|i| {
            let xi = q[i]
                + (0..n)
                    .map(|k| w(&contacts[i], &contacts[k]) * l[k])
                    .sum::<f64>();
            l[i] >= 0.0 && xi >= -tol
        })
    };
    let mut found = feasible(&lam);
    for i in 0..n {
        if found {
            break;
        }
        let mut l = [0.0; 2];
        l[i] = -q[i] / w(&contacts[i], &contacts[i]);
        if feasible(&l) {
            lam = l;
            found = true;
        }
    }
    if !found && n == 2 {
        let (w00, w01, w11) = (
            w(&contacts[0], &contacts[0]),
            w(&contacts[0], &contacts[1]),
            w(&contacts[1], &contacts[1]),
        );
        let det = w00 * w11 - w01 * w01;
        lam = [
            (-q[0] * w11 + q[1] * w01) / det,
            (-q[1] * w00 + q[0] * w01) / det,
        ];
        // rounding only: the LCP has a solution
        lam = [lam[0].max(0.0), lam[1].max(0.0)];
    }
    let (mut dz, mut dth) = (0.0, 0.0);
    for (c, &l) in contacts[..n].iter().zip(&lam) {
        dz += c.normal * l / m;
        dth += c.normal * c.lever * l / j;
    }
    ImpactOutcome {
        zy_dot: zy_dot + dz,
        theta_dot: theta_dot + dth,
        impulses: lam,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed form for one contact, the reference for
    /// `simultaneous_impact`: velocity jump of an impact at one edge, eqs.
    /// (13)-(18) with the impulse balance solved correctly (the printed
    /// eq. (19) has J - m a^2 in the denominator, which creates energy).
    ///
    /// A vertical impulse `I` at lever `a` changes `m Zy' += I` and
    /// `J theta' += a I`; the edge's normal velocity `v = Zy' + a theta'` becomes
    /// `-e v`, so `I = -(1 + e) v m J / (J + m a^2)`. Returns the new
    /// `(Zy', theta')` and the impulse.
    fn impact(m: f64, j: f64, a: f64, e: f64, zy_dot: f64, theta_dot: f64) -> (f64, f64, f64) {
        let v = zy_dot + a * theta_dot;
        let imp = -(1.0 + e) * v * m * j / (j + m * a * a);
        (zy_dot + imp / m, theta_dot + a * imp / j, imp)
    }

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

    /// Pedestal of the reference rig: B (lever +L/2) lands while A (-L/2)
    /// is seated. An upward impulse at B drives A down (J < m L^2 / 4), so
    /// A takes an impulse too, and the pair turns about A.
    #[test]
    fn simultaneous_impact_satisfies_the_complementarity_conditions() {
        let (m, j, l) = (8.0, 0.035, 0.2);
        let b = ImpactContact {
            lever: l / 2.0,
            normal: 1.0,
        };
        let a = ImpactContact {
            lever: -l / 2.0,
            normal: 1.0,
        };
        let ke = |z: f64, t: f64| 0.5 * m * z * z + 0.5 * j * t * t;
        // (zy', theta') pairs: A at rest, A closing, A opening; B closing
        for (zy, th) in [(-0.01, -0.2), (-0.03, -0.05), (0.01, -0.4), (-0.02, 0.0)] {
            for e in [0.0, 0.3, 0.6, 1.0] {
                let o = simultaneous_impact(m, j, &[b, a], e, zy, th);
                let k0 = ke(zy, th);
                let k1 = ke(o.zy_dot, o.theta_dot);
                for (c, &lam) in [b, a].iter().zip(&o.impulses) {
                    let (g0, g1) = (
                        c.gap_velocity(zy, th),
                        c.gap_velocity(o.zy_dot, o.theta_dot),
                    );
                    let xi = g1 + e * g0;
                    assert!(lam >= 0.0 && xi >= -1e-14, "e {e}: L {lam}, xi {xi}");
                    assert!((lam * xi).abs() < 1e-14, "complementarity {lam} {xi}");
                }
                // momentum and angular momentum about C (eq. (18))
                let (lb, la) = (o.impulses[0], o.impulses[1]);
                assert!((m * (o.zy_dot - zy) - (lb + la)).abs() < 1e-14);
                assert!((j * (o.theta_dot - th) - (b.lever * lb + a.lever * la)).abs() < 1e-14);
                // energy: conserved at e = 1, never created
                assert!(k1 <= k0 * (1.0 + 1e-13), "e {e}: KE {k0} -> {k1}");
                if e == 1.0 {
                    assert!((k1 - k0).abs() < 1e-13 * k0, "KE {k0} -> {k1}");
                }
                // the impacting edge leaves at e times its approach or faster
                let gb = b.gap_velocity(o.zy_dot, o.theta_dot);
                assert!(gb >= -e * b.gap_velocity(zy, th) - 1e-14);
            }
        }
        // A at rest: it keeps zero normal velocity and B leaves at -e v
        let o = simultaneous_impact(m, j, &[b, a], 0.6, -0.01, -0.1);
        assert!(a.gap_velocity(o.zy_dot, o.theta_dot).abs() < 1e-15);
        assert!((b.gap_velocity(o.zy_dot, o.theta_dot) - 0.6 * 0.02).abs() < 1e-15);
        assert!(o.impulses[1] > 0.0);
        // one contact: the closed form of `impact`
        let o = simultaneous_impact(m, j, &[b], 0.6, -0.01, -0.1);
        let (z1, t1, i1) = impact(m, j, b.lever, 0.6, -0.01, -0.1);
        assert!((o.zy_dot - z1).abs() < 1e-15 && (o.theta_dot - t1).abs() < 1e-14);
        assert!((o.impulses[0] - i1).abs() < 1e-12 * i1.abs() && i1 > 0.0);
    }

    /// A cap impact pushes down: the normal is -1.
    #[test]
    fn cap_impact_reverses_an_upward_edge() {
        let (m, j) = (8.0, 0.035);
        let b = ImpactContact {
            lever: 0.1,
            normal: -1.0,
        };
        let o = simultaneous_impact(m, j, &[b], 0.5, 0.02, 0.1);
        let v0 = 0.02 + 0.1 * 0.1;
        assert!(((o.zy_dot + 0.1 * o.theta_dot) + 0.5 * v0).abs() < 1e-15);
        assert!(o.impulses[0] > 0.0);
    }

    #[test]
    fn regime_names_are_the_serde_names_and_round_trip() {
        for r in Regime::ALL {
            let json = serde_json::to_string(&r).unwrap();
            assert_eq!(json, format!("\"{}\"", r.name()));
            assert_eq!(Regime::from_name(r.name()), Some(r));
            assert_eq!(Regime::ALL[r.code() as usize], r);
        }
        assert_eq!(Regime::from_name("Contact"), None);
    }
}
