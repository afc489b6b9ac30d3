//! The reference rig with the pedestal rigidly bolted (normal state), checked
//! against an independent model written here from the textbook.
//!
//! The independent path builds the rig's matrices without touching the
//! library's element, assembly, pedestal or modal code:
//!
//! * its own Timoshenko element, from the closed-form matrices of
//!   Friswell, Penny, Garvey and Lees, *Dynamics of Rotating Machines*
//!   (Cambridge University Press, 2010), sec. 5.4 (Timoshenko beam element;
//!   the same matrices as Nelson, "A finite rotating shaft element using
//!   Timoshenko beam theory", J. Mech. Des. 102 (1980) 793-803): translational
//!   mass, rotary mass, gyroscopic and stiffness matrices in the shear
//!   parameter `Phi = 12 E I / (kappa G A L^2)`, with Cowper's (1966) shear
//!   factor for a hollow circular section;
//! * its own rigid disks, bearings and 3-DOF pedestal (small-rotation
//!   kinematics of the pedestal's mass centre, edges and bearing centre);
//! * its own DOF ordering: rotor nodes by increasing node id (the library
//!   orders them along Z and puts the pedestal after node 13), the pedestal
//!   last;
//! * its own eigen-solution: the eigenvalues `mu = 1 / lambda` of the inverse
//!   state matrix, whose largest eigenvalues are the lowest modes (the
//!   library factors `M` and solves the forward state matrix).
//!
//! The rig's numbers are read from `configs/reference_rig.toml` as plain data.
//! The lowest ten damped natural frequencies, their damping ratios and their
//! whirl directions must agree with `rotordaq::solver::modal::complex_modes`
//! on the library's model at rest and at the paper's two speed pairs, within
//! 0.1% (they agree to ~1e-11). The lowest modes barely feel the pedestal's
//! joints (a tenfold contact stiffness moves them by ~1e-5), so one more test
//! matches every lightly damped mode, up to the pedestal's own modes at
//! 10-26 kHz, to 1e-6. Two further tests check the independent element alone
//! (exact pinned Timoshenko beam, rigid-body properties).

use std::f64::consts::PI;

use faer::Mat;
use faer::linalg::solvers::Solve;
use rotordaq::config::{FaultConfig, PedestalState, RigConfig, Side, parse_rig};
use rotordaq::model::{Model, Regime};
use rotordaq::solver::modal::{Mode, Whirl, complex_modes};
use rotordaq::solver::static_equilibrium;

/// The rig under test.
const RIG: &str = include_str!("../configs/reference_rig.toml");
/// The pedestal the normal-state fault names.
const PEDESTAL: &str = "inner_roller_pedestal";
/// How many of the lowest modes are compared.
const N_MODES: usize = 10;
/// Required relative agreement of the damped natural frequencies.
const FREQ_TOL: f64 = 1e-3;

fn rpm_to_rad_s(rpm: f64) -> f64 {
    rpm * 2.0 * PI / 60.0
}

// ---------------------------------------------------------------------------
// Timoshenko element (Friswell et al. 2010, sec. 5.4; Nelson 1980)
// ---------------------------------------------------------------------------

/// Cowper's shear factor of a hollow circular section with bore ratio
/// `m = ID / OD` (Friswell et al. 2010, sec. 5.4):
/// `kappa = 6 (1 + nu)(1 + m^2)^2 / ((7 + 6 nu)(1 + m^2)^2 + (20 + 12 nu) m^2)`.
fn cowper_shear_factor(nu: f64, m: f64) -> f64 {
    let s = (1.0 + m * m).powi(2);
    6.0 * (1.0 + nu) * s / ((7.0 + 6.0 * nu) * s + (20.0 + 12.0 * nu) * m * m)
}

/// A uniform tube of one material.
#[derive(Clone, Copy, Debug)]
struct Tube {
    od: f64,
    id: f64,
    e: f64,
    nu: f64,
    rho: f64,
}

impl Tube {
    fn area(&self) -> f64 {
        PI * (self.od * self.od - self.id * self.id) / 4.0
    }

    fn second_moment(&self) -> f64 {
        PI * (self.od.powi(4) - self.id.powi(4)) / 64.0
    }

    /// `Phi = 12 E I / (kappa G A L^2)`, `G = E / (2 (1 + nu))`.
    fn shear_parameter(&self, l: f64) -> f64 {
        let g = self.e / (2.0 * (1.0 + self.nu));
        let kappa = cowper_shear_factor(self.nu, self.id / self.od);
        12.0 * self.e * self.second_moment() / (kappa * g * self.area() * l * l)
    }
}

/// 4x4 matrices of one bending plane, DOFs `(w1, phi1, w2, phi2)` with the
/// section rotation `phi` positive where `dw/dz` is (so `phi = dw/dz` in the
/// Euler-Bernoulli limit).
struct PlaneMatrices {
    /// Translational plus rotary mass.
    mass: [[f64; 4]; 4],
    /// Rotary mass per unit `rho I`, i.e. `int N_phi^T N_phi dz`: the
    /// gyroscopic matrix is built from it.
    rotary_unit: [[f64; 4]; 4],
    /// Bending and shear stiffness.
    stiffness: [[f64; 4]; 4],
}

/// Closed-form Timoshenko plane matrices (Friswell et al. 2010, sec. 5.4):
///
/// * `K = E I / ((1 + Phi) L^3) [[12, 6L, -12, 6L], [6L, (4 + Phi) L^2,
///   -6L, (2 - Phi) L^2], [-12, -6L, 12, -6L], [6L, (2 - Phi) L^2, -6L,
///   (4 + Phi) L^2]]`;
/// * `M_T = rho A L / (1 + Phi)^2 [[m1, L m4, m2, -L m5], [L m4, L^2 m3,
///   L m5, -L^2 m6], [m2, L m5, m1, -L m4], [-L m5, -L^2 m6, -L m4, L^2 m3]]`
///   with `m1 = 13/35 + 7 Phi/10 + Phi^2/3`, `m2 = 9/70 + 3 Phi/10 + Phi^2/6`,
///   `m3 = 1/105 + Phi/60 + Phi^2/120`, `m4 = 11/210 + 11 Phi/120 + Phi^2/24`,
///   `m5 = 13/420 + 3 Phi/40 + Phi^2/24`, `m6 = 1/140 + Phi/60 + Phi^2/120`;
/// * `M_R = rho I / (L (1 + Phi)^2) [[m7, L m8, -m7, L m8], [L m8, L^2 m9,
///   -L m8, -L^2 m10], [-m7, -L m8, m7, -L m8], [L m8, -L^2 m10, -L m8,
///   L^2 m9]]` with `m7 = 6/5`, `m8 = 1/10 - Phi/2`,
///   `m9 = 2/15 + Phi/6 + Phi^2/3`, `m10 = 1/30 + Phi/6 - Phi^2/6`.
fn plane_matrices(t: &Tube, l: f64) -> PlaneMatrices {
    let phi = t.shear_parameter(l);
    let p2 = phi * phi;
    let d = 1.0 + phi;

    let ks = t.e * t.second_moment() / (d * l.powi(3));
    let (a, b) = ((4.0 + phi) * l * l, (2.0 - phi) * l * l);
    let k6 = 6.0 * l;
    let stiffness = [
        [12.0, k6, -12.0, k6],
        [k6, a, -k6, b],
        [-12.0, -k6, 12.0, -k6],
        [k6, b, -k6, a],
    ]
    .map(|row| row.map(|v| ks * v));

    let m1 = 13.0 / 35.0 + 7.0 * phi / 10.0 + p2 / 3.0;
    let m2 = 9.0 / 70.0 + 3.0 * phi / 10.0 + p2 / 6.0;
    let m3 = 1.0 / 105.0 + phi / 60.0 + p2 / 120.0;
    let m4 = 11.0 / 210.0 + 11.0 * phi / 120.0 + p2 / 24.0;
    let m5 = 13.0 / 420.0 + 3.0 * phi / 40.0 + p2 / 24.0;
    let m6 = 1.0 / 140.0 + phi / 60.0 + p2 / 120.0;
    let mt = t.rho * t.area() * l / (d * d);
    let translational = [
        [m1, l * m4, m2, -l * m5],
        [l * m4, l * l * m3, l * m5, -l * l * m6],
        [m2, l * m5, m1, -l * m4],
        [-l * m5, -l * l * m6, -l * m4, l * l * m3],
    ]
    .map(|row| row.map(|v| mt * v));

    let m7 = 6.0 / 5.0;
    let m8 = 0.1 - phi / 2.0;
    let m9 = 2.0 / 15.0 + phi / 6.0 + p2 / 3.0;
    let m10 = 1.0 / 30.0 + phi / 6.0 - p2 / 6.0;
    let mr = 1.0 / (l * d * d);
    let rotary_unit = [
        [m7, l * m8, -m7, l * m8],
        [l * m8, l * l * m9, -l * m8, -l * l * m10],
        [-m7, -l * m8, m7, -l * m8],
        [l * m8, -l * l * m10, -l * m8, l * l * m9],
    ]
    .map(|row| row.map(|v| mr * v));

    let rho_i = t.rho * t.second_moment();
    let mass = std::array::from_fn(|i| {
        std::array::from_fn(|j| translational[i][j] + rho_i * rotary_unit[i][j])
    });
    PlaneMatrices {
        mass,
        rotary_unit,
        stiffness,
    }
}

/// 8x8 element matrices on `(x1, y1, theta_x1, theta_y1, x2, y2, theta_x2,
/// theta_y2)`.
struct ElementMatrices {
    mass: [[f64; 8]; 8],
    stiffness: [[f64; 8]; 8],
    /// Gyroscopic matrix per rad/s of spin about +z.
    gyroscopic: [[f64; 8]; 8],
}

/// The x-z plane `(x, theta_y)`, `theta_y = dx/dz`: element DOFs and signs
/// mapping the plane DOFs `(w1, phi1, w2, phi2)`.
const XZ: ([usize; 4], [f64; 4]) = ([0, 3, 4, 7], [1.0, 1.0, 1.0, 1.0]);
/// The y-z plane `(y, theta_x)`, `theta_x = -dy/dz`, so `phi = -theta_x`.
const YZ: ([usize; 4], [f64; 4]) = ([1, 2, 5, 6], [1.0, -1.0, 1.0, -1.0]);

/// The rotating Timoshenko element (Friswell et al. 2010, sec. 5.4): both
/// bending planes, and the gyroscopic matrix from the polar inertia
/// `2 rho I` per unit length,
/// `G = 2 rho I int (N_tx^T N_ty - N_ty^T N_tx) dz`, in the convention
/// `M q'' + (C + Omega G) q' + K q = 0` where a rigid disk has
/// `G = Ip [[0, 1], [-1, 0]]` on `(theta_x, theta_y)` (Friswell's disk
/// gyroscopic matrix). With `theta_y = sum N_phi,j q_XZ,j` and
/// `theta_x = -sum s_i N_phi,i q_YZ,i`:
/// `G[YZ_i][XZ_j] = -2 rho I s_i R_ij` and `G[XZ_j][YZ_i] = -G[YZ_i][XZ_j]`,
/// `R = int N_phi^T N_phi dz` (Friswell's gyroscopic matrix is twice the
/// rotary mass pattern, arranged skew-symmetrically).
fn timoshenko_element(t: &Tube, l: f64) -> ElementMatrices {
    let p = plane_matrices(t, l);
    let mut mass = [[0.0; 8]; 8];
    let mut stiffness = [[0.0; 8]; 8];
    let mut gyroscopic = [[0.0; 8]; 8];
    for (idx, sgn) in [XZ, YZ] {
        for i in 0..4 {
            for j in 0..4 {
                let s = sgn[i] * sgn[j];
                mass[idx[i]][idx[j]] += s * p.mass[i][j];
                stiffness[idx[i]][idx[j]] += s * p.stiffness[i][j];
            }
        }
    }
    let polar = 2.0 * t.rho * t.second_moment();
    let (ix, _) = XZ;
    let (iy, sy) = YZ;
    for i in 0..4 {
        for j in 0..4 {
            let g = -polar * sy[i] * p.rotary_unit[i][j];
            gyroscopic[iy[i]][ix[j]] += g;
            gyroscopic[ix[j]][iy[i]] -= g;
        }
    }
    ElementMatrices {
        mass,
        stiffness,
        gyroscopic,
    }
}

// ---------------------------------------------------------------------------
// Independent assembly of the bolted rig
// ---------------------------------------------------------------------------

/// The bolted rig's matrices in the independent DOF order: node `k`-th
/// smallest id at `4 k .. 4 k + 4` as `(x, y, theta_x, theta_y)`, then the
/// pedestal's `(Zx, Zy, theta)`.
struct Independent {
    n: usize,
    mass: Mat<f64>,
    stiffness: Mat<f64>,
    /// Shaft material damping, bearings and pedestal joints.
    damping: Mat<f64>,
    /// Gyroscopic matrix per rad/s of each shaft's speed, in config order.
    gyroscopic: Vec<Mat<f64>>,
    /// Number of rotor nodes (x of node k at `4 k`, y at `4 k + 1`).
    n_nodes: usize,
}

/// A scalar coordinate `sum g_i q_i`.
type Coordinate = Vec<(usize, f64)>;

/// Adds `k g g^T`.
fn add_rank_one(a: &mut Mat<f64>, k: f64, g: &Coordinate) {
    for &(i, gi) in g {
        for &(j, gj) in g {
            a[(i, j)] += k * gi * gj;
        }
    }
}

/// Builds the rig with the pedestal bolted on both sides, its edges seated
/// (contact stiffness, as in the normal state's static equilibrium).
fn build_independent(rig: &RigConfig) -> Independent {
    let mut ids: Vec<u32> = rig.shafts.iter().flat_map(|s| s.nodes.clone()).collect();
    ids.sort_unstable();
    let n_nodes = ids.len();
    let base = |id: u32| 4 * ids.binary_search(&id).expect("node exists");
    let ped = 4 * n_nodes;
    assert_eq!(rig.pedestals.len(), 1, "the reference rig has one pedestal");
    let n = ped + 3;

    let mut mass = Mat::<f64>::zeros(n, n);
    let mut stiffness = Mat::<f64>::zeros(n, n);
    let mut damping = Mat::<f64>::zeros(n, n);
    let mut gyroscopic = vec![Mat::<f64>::zeros(n, n); rig.shafts.len()];

    // shafts
    let mut shaft_of = std::collections::HashMap::new();
    for (s, sh) in rig.shafts.iter().enumerate() {
        assert!(sh.sections.is_empty(), "no section overrides expected");
        let mat = rig
            .materials
            .iter()
            .find(|m| m.name == sh.material)
            .expect("material exists");
        let tube = Tube {
            od: sh.outer_diameter,
            id: sh.inner_diameter,
            e: mat.youngs_modulus,
            nu: mat.poisson_ratio,
            rho: mat.density,
        };
        for &id in &sh.nodes {
            shaft_of.insert(id, s);
        }
        for k in 0..sh.nodes.len() - 1 {
            let el = timoshenko_element(&tube, sh.z[k + 1] - sh.z[k]);
            let (b1, b2) = (base(sh.nodes[k]), base(sh.nodes[k + 1]));
            let g = |i: usize| if i < 4 { b1 + i } else { b2 + i - 4 };
            for i in 0..8 {
                for j in 0..8 {
                    mass[(g(i), g(j))] += el.mass[i][j];
                    stiffness[(g(i), g(j))] += el.stiffness[i][j];
                    damping[(g(i), g(j))] += sh.damping_stiffness_factor * el.stiffness[i][j];
                    gyroscopic[s][(g(i), g(j))] += el.gyroscopic[i][j];
                }
            }
        }
    }

    // rigid disks: m on x, y; Id on the tilts; Ip [[0, 1], [-1, 0]] on
    // (theta_x, theta_y) at the speed of the disk's shaft
    for d in &rig.disks {
        let b = base(d.node);
        let s = shaft_of[&d.node];
        mass[(b, b)] += d.mass;
        mass[(b + 1, b + 1)] += d.mass;
        mass[(b + 2, b + 2)] += d.diametral_inertia;
        mass[(b + 3, b + 3)] += d.diametral_inertia;
        gyroscopic[s][(b + 2, b + 3)] += d.polar_inertia;
        gyroscopic[s][(b + 3, b + 2)] -= d.polar_inertia;
    }

    // pedestal: rigid body (Zx, Zy, theta) at its mass centre C; a point at
    // (px, py) from C moves by (Zx - theta py, Zy + theta px)
    let pc = &rig.pedestals[0];
    assert_eq!(pc.name, PEDESTAL);
    mass[(ped, ped)] += pc.mass;
    mass[(ped + 1, ped + 1)] += pc.mass;
    mass[(ped + 2, ped + 2)] += pc.inertia;
    let point_x = |py: f64| -> Coordinate { vec![(ped, 1.0), (ped + 2, -py)] };
    let point_y = |px: f64| -> Coordinate { vec![(ped + 1, 1.0), (ped + 2, px)] };
    let h = pc.cg_height;
    for (px, joint) in [(-0.5 * pc.width, &pc.edge_a), (0.5 * pc.width, &pc.edge_b)] {
        let (ex, ey) = (point_x(-h), point_y(px));
        add_rank_one(&mut stiffness, joint.lateral_stiffness, &ex);
        add_rank_one(&mut damping, joint.lateral_damping, &ex);
        // bolted and seated: the edge rests on the foundation
        add_rank_one(&mut stiffness, joint.contact_stiffness, &ey);
        add_rank_one(&mut damping, joint.vertical_damping, &ey);
    }
    let (dx_ped, dy_ped) = (point_x(pc.bearing_height - h), point_y(0.0));

    // bearings on the relative displacement of their two rings
    for bc in &rig.bearings {
        assert!(
            bc.kxy == 0.0 && bc.kyx == 0.0 && bc.cxy == 0.0 && bc.cyx == 0.0 && bc.k_tilt == 0.0,
            "only direct, point bearings expected"
        );
        let a = base(bc.node);
        let mut dx: Coordinate = vec![(a, 1.0)];
        let mut dy: Coordinate = vec![(a + 1, 1.0)];
        match bc.to.split_once(':') {
            None if bc.to == "ground" => {}
            Some(("node", other)) => {
                let o = base(other.parse().expect("node number"));
                dx.push((o, -1.0));
                dy.push((o + 1, -1.0));
            }
            Some(("pedestal", name)) => {
                assert_eq!(name, PEDESTAL);
                dx.extend(dx_ped.iter().map(|&(i, g)| (i, -g)));
                dy.extend(dy_ped.iter().map(|&(i, g)| (i, -g)));
            }
            _ => panic!("unknown bearing target `{}`", bc.to),
        }
        add_rank_one(&mut stiffness, bc.kxx, &dx);
        add_rank_one(&mut stiffness, bc.kyy, &dy);
        add_rank_one(&mut damping, bc.cxx, &dx);
        add_rank_one(&mut damping, bc.cyy, &dy);
    }

    Independent {
        n,
        mass,
        stiffness,
        damping,
        gyroscopic,
        n_nodes,
    }
}

// ---------------------------------------------------------------------------
// Independent eigen-solution
// ---------------------------------------------------------------------------

/// One mode of the independent path.
#[derive(Clone, Copy, Debug)]
struct RefMode {
    /// `(re, im)` of `lambda`, s^-1, `im > 0`.
    eigenvalue: (f64, f64),
    /// `im(lambda) / (2 pi)`, Hz.
    frequency_hz: f64,
    /// `|lambda| / (2 pi)`, Hz.
    undamped_hz: f64,
    /// `-re(lambda) / |lambda|`.
    damping_ratio: f64,
    whirl: Whirl,
}

/// Oscillatory modes of `M q'' + C q' + K q = 0` sorted by `|lambda|`.
///
/// With `z = [q; q']`, `z' = A z`, the inverse state matrix is
/// `A^-1 = [[-K^-1 C, -K^-1 M], [I, 0]]`; its eigenvalues are `mu = 1 /
/// lambda` and its eigenvectors those of `A`, whose top half is the mode
/// shape `q`. The lowest modes are the largest `mu`, which the QR algorithm
/// resolves to `eps ||A^-1||`. The similarity `diag(I, s I)` with
/// `s = 1 / sqrt(max |K^-1 M|)` balances the two block rows first.
///
/// Whirl: with `q(t) = Re(Q e^{lambda t})`, the orbit of a node turns from +x
/// toward +y when `-Im(conj(X) Y) > 0`; summed over the rotor nodes it is
/// Forward above 1% of `sum (|X|^2 + |Y|^2) / 2`, Backward below -1%.
fn independent_modes(sys: &Independent, c: &Mat<f64>) -> Vec<RefMode> {
    let n = sys.n;
    let lu = sys.stiffness.partial_piv_lu();
    let kc = lu.solve(c);
    let km = lu.solve(&sys.mass);
    let mut peak = 0.0_f64;
    for j in 0..n {
        for i in 0..n {
            peak = peak.max(km[(i, j)].abs());
        }
    }
    let s = 1.0 / peak.sqrt();
    let b = Mat::<f64>::from_fn(2 * n, 2 * n, |i, j| match (i < n, j < n) {
        (true, true) => -kc[(i, j)],
        (true, false) => -s * km[(i, j - n)],
        (false, true) => {
            if i - n == j {
                1.0 / s
            } else {
                0.0
            }
        }
        (false, false) => 0.0,
    });
    let eig = b
        .eigen()
        .expect("eigen-decomposition of the inverse state matrix");
    let mu = eig.S().column_vector();
    let u = eig.U();
    let mut modes = Vec::new();
    for k in 0..2 * n {
        let (mr, mi) = (mu[k].re, mu[k].im);
        let m2 = mr * mr + mi * mi;
        // lambda = conj(mu) / |mu|^2: im(lambda) > 0 iff im(mu) < 0
        let (lr, li) = (mr / m2, -mi / m2);
        let abs = lr.hypot(li);
        if !(li > 1e-9 * abs) {
            continue;
        }
        let (mut area, mut norm) = (0.0, 0.0);
        for node in 0..sys.n_nodes {
            let (x, y) = (u[(4 * node, k)], u[(4 * node + 1, k)]);
            area -= x.re * y.im - x.im * y.re;
            norm += 0.5 * (x.re * x.re + x.im * x.im + y.re * y.re + y.im * y.im);
        }
        let whirl = if area > 0.01 * norm {
            Whirl::Forward
        } else if area < -0.01 * norm {
            Whirl::Backward
        } else {
            Whirl::Planar
        };
        modes.push(RefMode {
            eigenvalue: (lr, li),
            frequency_hz: li / (2.0 * PI),
            undamped_hz: abs / (2.0 * PI),
            damping_ratio: -lr / abs,
            whirl,
        });
    }
    modes.sort_by(|p, q| p.undamped_hz.total_cmp(&q.undamped_hz));
    modes
}

// ---------------------------------------------------------------------------
// The comparison
// ---------------------------------------------------------------------------

fn rig() -> RigConfig {
    parse_rig(RIG, "reference_rig.toml").expect("reference rig parses")
}

fn normal_fault() -> FaultConfig {
    FaultConfig {
        pedestal: PEDESTAL.into(),
        state: PedestalState::Normal,
        loose_side: Side::B,
        gap: None,
        bolt_stiffness: None,
        cap_stiffness: None,
        preload: None,
        restitution: None,
    }
}

/// Speeds (rad/s) of the rig's shafts in config order.
fn speeds(rig: &RigConfig, inner_rpm: f64, outer_rpm: f64) -> Vec<f64> {
    rig.shafts
        .iter()
        .map(|s| match s.name.as_str() {
            "inner" => rpm_to_rad_s(inner_rpm),
            "outer" => rpm_to_rad_s(outer_rpm),
            other => panic!("unexpected shaft `{other}`"),
        })
        .collect()
}

/// The modes of both paths at the given speeds (rpm): the library's
/// `complex_modes` on `Model::build` linearized at its static equilibrium,
/// and [`independent_modes`] on [`build_independent`].
fn both_paths(inner_rpm: f64, outer_rpm: f64) -> (Vec<Mode>, Vec<RefMode>) {
    let rig = rig();
    let omega = speeds(&rig, inner_rpm, outer_rpm);

    // library path
    let model = Model::build(&rig, Some(&normal_fault())).expect("model builds");
    let eq = static_equilibrium(&model).expect("static equilibrium");
    assert_eq!(eq.regimes.len(), 2);
    assert!(
        eq.regimes.iter().all(|&r| r == Regime::Contact),
        "bolted pedestal must stay seated: {:?}",
        eq.regimes
    );
    let k = model.stiffness_in(&eq.regimes);
    let c = model.damping_at(&omega);
    let lib = complex_modes(&model.mass, &c, &k, &model.whirl_pairs()).expect("library modes");

    // independent path
    let sys = build_independent(&rig);
    assert_eq!(sys.n, model.ndof, "same number of DOFs");
    let mut c_ind = sys.damping.clone();
    for (g, &w) in sys.gyroscopic.iter().zip(&omega) {
        for j in 0..sys.n {
            for i in 0..sys.n {
                c_ind[(i, j)] += w * g[(i, j)];
            }
        }
    }
    (lib, independent_modes(&sys, &c_ind))
}

/// Compares the lowest [`N_MODES`] modes of both paths at the given speeds:
/// damped frequency within [`FREQ_TOL`], damping ratio within 1% (or 1e-6
/// absolute), same whirl. Returns the largest relative frequency difference.
fn compare_at(inner_rpm: f64, outer_rpm: f64) -> f64 {
    let (lib, ind) = both_paths(inner_rpm, outer_rpm);
    assert!(lib.len() >= N_MODES && ind.len() >= N_MODES);
    println!("{inner_rpm} / {outer_rpm} rpm (inner / outer):");
    println!(
        "  {:>3} {:>14} {:>14} {:>10} {:>12} {:>12} {:>9} {:>9}",
        "#", "library Hz", "independent Hz", "rel diff", "zeta lib", "zeta ind", "whirl", "whirl"
    );
    let mut worst = 0.0_f64;
    for (i, (l, r)) in lib.iter().zip(&ind).take(N_MODES).enumerate() {
        let rel = (l.frequency_hz - r.frequency_hz).abs() / r.frequency_hz;
        worst = worst.max(rel);
        println!(
            "  {:>3} {:>14.6} {:>14.6} {:>10.2e} {:>12.4e} {:>12.4e} {:>9?} {:>9?}",
            i + 1,
            l.frequency_hz,
            r.frequency_hz,
            rel,
            l.damping_ratio,
            r.damping_ratio,
            l.whirl,
            r.whirl
        );
    }
    for (i, (l, r)) in lib.iter().zip(&ind).take(N_MODES).enumerate() {
        let rel = (l.frequency_hz - r.frequency_hz).abs() / r.frequency_hz;
        assert!(
            rel < FREQ_TOL,
            "mode {}: library {} Hz, independent {} Hz (rel {rel:e})",
            i + 1,
            l.frequency_hz,
            r.frequency_hz
        );
        let dz = (l.damping_ratio - r.damping_ratio).abs();
        assert!(
            dz < 1e-6 || dz < 1e-2 * r.damping_ratio.abs(),
            "mode {}: damping ratio library {}, independent {}",
            i + 1,
            l.damping_ratio,
            r.damping_ratio
        );
        assert_eq!(l.whirl, r.whirl, "mode {}: whirl", i + 1);
    }
    println!("  max relative frequency difference: {worst:.3e}");
    worst
}

/// At rest: no gyroscopic coupling.
#[test]
fn bolted_rig_frequencies_at_rest() {
    compare_at(0.0, 0.0);
}

/// Case 1 of the paper: 4200 rpm inner, 5400 rpm outer.
#[test]
fn bolted_rig_frequencies_at_case1_speeds() {
    compare_at(4200.0, 5400.0);
}

/// Case 2 of the paper: 5200 rpm inner, 6500 rpm outer.
#[test]
fn bolted_rig_frequencies_at_case2_speeds() {
    compare_at(5200.0, 6500.0);
}

/// Beyond the lowest modes: every lightly damped mode (`zeta < 0.5`) of
/// either path has a partner in the other whose eigenvalue agrees to 1e-6
/// relative, and the same whirl. This reaches the pedestal's own modes on its
/// joints (10-26 kHz, the only lightly damped modes above ~10 kHz), which
/// the lowest modes hardly feel. Matching by the nearest eigenvalue instead
/// of by rank keeps near-critically damped modes, which either path may call
/// real or oscillatory, out of the way.
#[test]
fn bolted_rig_full_spectrum_at_case1_speeds() {
    let (lib, ind) = both_paths(4200.0, 5400.0);
    let lib_pts: Vec<((f64, f64), Whirl)> = lib.iter().map(|m| (m.eigenvalue, m.whirl)).collect();
    let ind_pts: Vec<((f64, f64), Whirl)> = ind.iter().map(|m| (m.eigenvalue, m.whirl)).collect();
    let nearest = |z: (f64, f64), set: &[((f64, f64), Whirl)]| {
        set.iter()
            .map(|&(w, whirl)| ((z.0 - w.0).hypot(z.1 - w.1), whirl))
            .min_by(|p, q| p.0.total_cmp(&q.0))
            .expect("non-empty")
    };
    let mut checked = 0;
    let mut pedestal_modes = 0;
    for (from, to, name) in [
        (&lib_pts, &ind_pts, "library"),
        (&ind_pts, &lib_pts, "independent"),
    ] {
        for &(z, whirl) in from.iter() {
            let abs = z.0.hypot(z.1);
            if -z.0 / abs >= 0.5 {
                continue;
            }
            let (dist, partner_whirl) = nearest(z, to);
            assert!(
                dist < 1e-6 * abs,
                "{name} mode at {} Hz has no partner (nearest {:e} relative)",
                z.1 / (2.0 * PI),
                dist / abs
            );
            assert_eq!(
                whirl,
                partner_whirl,
                "{name} mode at {} Hz",
                z.1 / (2.0 * PI)
            );
            checked += 1;
            if z.1 / (2.0 * PI) > 1e4 && -z.0 / abs < 0.01 {
                pedestal_modes += 1;
            }
        }
    }
    println!("{checked} lightly damped modes matched ({pedestal_modes} pedestal modes)");
    assert!(checked >= 2 * 50, "{checked}");
    assert_eq!(pedestal_modes, 2 * 3, "three pedestal modes from each path");
}

// ---------------------------------------------------------------------------
// Checks of the independent element itself
// ---------------------------------------------------------------------------

/// Lowest natural frequencies (rad/s) of a pinned-pinned uniform beam of
/// length `len` meshed with `ne` independent elements, in one bending plane.
fn pinned_beam_frequencies(t: &Tube, len: f64, ne: usize) -> Vec<f64> {
    let p = plane_matrices(t, len / ne as f64);
    // plane DOFs (w, phi) per node
    let n = 2 * (ne + 1);
    let mut m = Mat::<f64>::zeros(n, n);
    let mut k = Mat::<f64>::zeros(n, n);
    for e in 0..ne {
        for i in 0..4 {
            for j in 0..4 {
                m[(2 * e + i, 2 * e + j)] += p.mass[i][j];
                k[(2 * e + i, 2 * e + j)] += p.stiffness[i][j];
            }
        }
    }
    // w = 0 at both ends; the end rotations are free (no moment)
    let free: Vec<usize> = (0..n).filter(|&i| i != 0 && i != n - 2).collect();
    let nf = free.len();
    let mf = Mat::<f64>::from_fn(nf, nf, |i, j| m[(free[i], free[j])]);
    let kf = Mat::<f64>::from_fn(nf, nf, |i, j| k[(free[i], free[j])]);
    // the eigenvalues of K^-1 M are 1 / omega^2
    let a = kf.partial_piv_lu().solve(&mf);
    let mut w: Vec<f64> = a
        .eigenvalues()
        .expect("eigenvalues")
        .iter()
        .map(|z| 1.0 / z.re.sqrt())
        .collect();
    w.sort_by(f64::total_cmp);
    w
}

/// The independent element against the exact Timoshenko solution of a
/// pinned-pinned uniform beam: the modes are `sin(n pi z / L)` and, with
/// `k = n pi / L`, `w = omega^2` is the lower root of
///
/// `(rho^2 I / (kappa G)) w^2 - (rho A + rho I k^2 (1 + E / (kappa G))) w + E I k^4 = 0`
///
/// (Timoshenko's frequency equation). A stubby steel tube (L / D = 8) makes
/// shear and rotary inertia matter (up to ~10% on modes 2-4 against
/// Euler-Bernoulli).
///
/// The interdependent element's shear strain is constant over an element
/// (exact statically, where the shear force is), so the frequencies converge
/// as `h^2` (error ~1e-4 on mode 2 with 48 elements): the check is the
/// convergence ratio on halving `h` and the Richardson extrapolation
/// `(4 w(h/2) - w(h)) / 3`, which must hit the exact value to ~1e-6.
#[test]
fn independent_element_matches_exact_pinned_timoshenko_beam() {
    let t = Tube {
        od: 0.05,
        id: 0.02,
        e: 2.1e11,
        nu: 0.3,
        rho: 7850.0,
    };
    let len = 0.4;
    let coarse = pinned_beam_frequencies(&t, len, 48);
    let fine = pinned_beam_frequencies(&t, len, 96);

    let (area, i2) = (t.area(), t.second_moment());
    let kg = cowper_shear_factor(t.nu, t.id / t.od) * t.e / (2.0 * (1.0 + t.nu));
    for mode in 0..4 {
        let kn = (mode + 1) as f64 * PI / len;
        let qa = t.rho * t.rho * i2 / kg;
        let qb = t.rho * area + t.rho * i2 * kn * kn * (1.0 + t.e / kg);
        let qc = t.e * i2 * kn.powi(4);
        let exact = ((qb - (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa)).sqrt();
        let euler = (t.e * i2 / (t.rho * area)).sqrt() * kn * kn;
        assert!(exact < 0.99 * euler, "shear and rotary inertia must matter");

        let (e1, e2) = (coarse[mode] - exact, fine[mode] - exact);
        let extrapolated = (4.0 * fine[mode] - coarse[mode]) / 3.0;
        let msg = format!(
            "mode {}: exact Timoshenko {exact} rad/s (Euler-Bernoulli {euler}), FE {} / {} \
             (48 / 96 elements), extrapolated {extrapolated}",
            mode + 1,
            coarse[mode],
            fine[mode]
        );
        assert!(e2 > 0.0 && e2 < 5e-4 * exact, "{msg}");
        assert!((e1 / e2 - 4.0).abs() < 0.1, "{msg}: not O(h^2)");
        assert!((extrapolated - exact).abs() < 2e-6 * exact, "{msg}");
    }
}

/// A rigid tilt of the element carries the element's polar inertia in the
/// gyroscopic matrix, and rigid translations carry its mass and no strain.
#[test]
fn independent_element_rigid_body_checks() {
    let t = Tube {
        od: 0.05,
        id: 0.036,
        e: 2.1e11,
        nu: 0.3,
        rho: 7850.0,
    };
    let l = 0.05;
    let el = timoshenko_element(&t, l);
    let quad = |a: &[[f64; 8]; 8], u: &[f64; 8], v: &[f64; 8]| -> f64 {
        (0..8)
            .map(|i| (0..8).map(|j| u[i] * a[i][j] * v[j]).sum::<f64>())
            .sum()
    };
    // rigid tilt about x: y = -theta z (theta_x = -dy/dz = 1); about y:
    // x = theta z (theta_y = dx/dz = 1)
    let tilt_x = [0.0, 0.0, 1.0, 0.0, 0.0, -l, 1.0, 0.0];
    let tilt_y = [0.0, 0.0, 0.0, 1.0, l, 0.0, 0.0, 1.0];
    let ip = 2.0 * t.rho * t.second_moment() * l;
    let g = quad(&el.gyroscopic, &tilt_x, &tilt_y);
    assert!((g - ip).abs() < 1e-12 * ip, "{g} vs {ip}");
    let mass = t.rho * t.area() * l;
    let shift_x = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
    let shift_y = [0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0];
    for q in [&shift_x, &shift_y] {
        assert!((quad(&el.mass, q, q) - mass).abs() < 1e-12 * mass);
    }
    let kscale = t.e * t.second_moment() / l.powi(3);
    for q in [&shift_x, &shift_y, &tilt_x, &tilt_y] {
        for i in 0..8 {
            let f: f64 = (0..8).map(|j| el.stiffness[i][j] * q[j]).sum();
            assert!(f.abs() < 1e-9 * kscale, "rigid motion strains the element");
        }
    }
    for i in 0..8 {
        for j in 0..8 {
            assert!((el.mass[i][j] - el.mass[j][i]).abs() < 1e-15);
            assert!((el.stiffness[i][j] - el.stiffness[j][i]).abs() < 1e-12 * kscale);
            assert!((el.gyroscopic[i][j] + el.gyroscopic[j][i]).abs() < 1e-18);
        }
    }
}
