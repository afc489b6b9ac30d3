//! Timoshenko beam element with 4 DOF per node (x, y, theta_x, theta_y).
//!
//! Formulation of Nelson (1980) and Friswell et al., *Dynamics of Rotating
//! Machines* (2010), sec. 5.4: the "interdependent" cubic/quadratic shape
//! functions that solve the homogeneous Timoshenko equations exactly, with
//! shear parameter `Phi = 12 E I / (kappa G A L^2)`. Translational and rotary
//! consistent mass, bending stiffness with shear deformation and the
//! gyroscopic matrix are integrated from these shape functions by Gauss
//! quadrature (exact: the integrands are polynomials of degree <= 6).
//!
//! Sign conventions: bending in the x-z plane uses (x, theta_y) with
//! theta_y = dx/dz; in the y-z plane (y, theta_x) with theta_x = -dy/dz
//! (right-hand rotations about +x and +y). The shaft spins about +z; the
//! equations of motion are `M q'' + (C + Omega G) q' + K q = f`, where a rigid
//! disk contributes `G = Ip [[0, 1], [-1, 0]]` on (theta_x, theta_y), so
//! that forward whirl stiffens with speed.

/// Element DOF order: [x1, y1, tx1, ty1, x2, y2, tx2, ty2].
pub const NDOF: usize = 8;

/// An 8x8 element matrix, row-major.
pub type ElementMatrix = [[f64; NDOF]; NDOF];

/// Cross-section and material of one element.
#[derive(Clone, Copy, Debug)]
pub struct Section {
    /// Outer diameter, m.
    pub outer_diameter: f64,
    /// Inner diameter, m.
    pub inner_diameter: f64,
    /// Young's modulus, Pa.
    pub youngs_modulus: f64,
    /// Poisson's ratio.
    pub poisson_ratio: f64,
    /// Density, kg/m^3.
    pub density: f64,
}

impl Section {
    /// Area A, m^2.
    pub fn area(&self) -> f64 {
        std::f64::consts::PI / 4.0 * (self.outer_diameter.powi(2) - self.inner_diameter.powi(2))
    }
    /// Second moment of area I, m^4.
    pub fn second_moment(&self) -> f64 {
        std::f64::consts::PI / 64.0 * (self.outer_diameter.powi(4) - self.inner_diameter.powi(4))
    }
    /// Shear modulus G = E / (2 (1 + nu)), Pa.
    pub fn shear_modulus(&self) -> f64 {
        self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))
    }
    /// Cowper's (1966) shear coefficient for a hollow circular section,
    /// `kappa = 6 (1 + nu) (1 + m^2)^2 / ((7 + 6 nu)(1 + m^2)^2 + (20 + 12 nu) m^2)`
    /// with `m = d_i / d_o`; `6 (1 + nu) / (7 + 6 nu)` for a solid one.
    pub fn shear_factor(&self) -> f64 {
        let nu = self.poisson_ratio;
        let m = self.inner_diameter / self.outer_diameter;
        let m2 = m * m;
        let a = (1.0 + m2).powi(2);
        6.0 * (1.0 + nu) * a / ((7.0 + 6.0 * nu) * a + (20.0 + 12.0 * nu) * m2)
    }
    /// Shear parameter Phi = 12 E I / (kappa G A L^2) for length `l`.
    pub fn shear_parameter(&self, l: f64) -> f64 {
        12.0 * self.youngs_modulus * self.second_moment()
            / (self.shear_factor() * self.shear_modulus() * self.area() * l * l)
    }
}

/// Element matrices of one Timoshenko element.
#[derive(Clone, Debug)]
pub struct ElementMatrices {
    /// Consistent mass (translational + rotary).
    pub mass: ElementMatrix,
    /// Bending + shear stiffness.
    pub stiffness: ElementMatrix,
    /// Gyroscopic matrix per unit spin speed (N m s per rad/s units).
    pub gyroscopic: ElementMatrix,
    /// Consistent load of a unit downward (-Y) acceleration, N per m/s^2.
    pub gravity_load: [f64; NDOF],
}

/// Plane shape functions at xi in [0, 1] for (w1, phi1, w2, phi2):
/// returns (N_w, N_w', N_psi, N_psi') with derivatives per metre.
fn plane_shape(xi: f64, l: f64, phi: f64) -> ([f64; 4], [f64; 4], [f64; 4], [f64; 4]) {
    let d = 1.0 / (1.0 + phi);
    let (x, x2, x3) = (xi, xi * xi, xi * xi * xi);
    let nw = [
        d * (1.0 - 3.0 * x2 + 2.0 * x3 + phi * (1.0 - x)),
        d * l * (x - 2.0 * x2 + x3 + 0.5 * phi * (x - x2)),
        d * (3.0 * x2 - 2.0 * x3 + phi * x),
        d * l * (-x2 + x3 + 0.5 * phi * (x2 - x)),
    ];
    // d/dz = (1/L) d/dxi
    let dnw = [
        d * (-6.0 * x + 6.0 * x2 - phi) / l,
        d * (1.0 - 4.0 * x + 3.0 * x2 + 0.5 * phi * (1.0 - 2.0 * x)),
        d * (6.0 * x - 6.0 * x2 + phi) / l,
        d * (-2.0 * x + 3.0 * x2 + 0.5 * phi * (2.0 * x - 1.0)),
    ];
    let npsi = [
        d * 6.0 * (x2 - x) / l,
        d * (1.0 - 4.0 * x + 3.0 * x2 + phi * (1.0 - x)),
        d * 6.0 * (x - x2) / l,
        d * (-2.0 * x + 3.0 * x2 + phi * x),
    ];
    let dnpsi = [
        d * 6.0 * (2.0 * x - 1.0) / (l * l),
        d * (-4.0 + 6.0 * x - phi) / l,
        d * 6.0 * (1.0 - 2.0 * x) / (l * l),
        d * (-2.0 + 6.0 * x + phi) / l,
    ];
    (nw, dnw, npsi, dnpsi)
}

/// Scatters plane functions (w1, phi1, w2, phi2) to the 8 element DOFs of
/// the x-z plane (x, theta_y), where phi = theta_y.
fn to_xz(p: [f64; 4]) -> [f64; NDOF] {
    [p[0], 0.0, 0.0, p[1], p[2], 0.0, 0.0, p[3]]
}

/// Scatters plane functions to the y-z plane (y, theta_x), where the plane
/// rotation phi = dy/dz = -theta_x.
fn to_yz(p: [f64; 4]) -> [f64; NDOF] {
    [0.0, p[0], -p[1], 0.0, 0.0, p[2], -p[3], 0.0]
}

fn add_outer(m: &mut ElementMatrix, s: f64, a: &[f64; NDOF], b: &[f64; NDOF]) {
    for i in 0..NDOF {
        if a[i] == 0.0 {
            continue;
        }
        for j in 0..NDOF {
            m[i][j] += s * a[i] * b[j];
        }
    }
}

/// Five-point Gauss-Legendre rule on [0, 1].
const GAUSS: [(f64, f64); 5] = [
    (0.046_910_077_030_668, 0.118_463_442_528_094_5),
    (0.230_765_344_947_158_5, 0.239_314_335_249_683_2),
    (0.5, 0.284_444_444_444_444_4),
    (0.769_234_655_052_841_5, 0.239_314_335_249_683_2),
    (0.953_089_922_969_332, 0.118_463_442_528_094_5),
];

/// Builds the matrices of an element of length `l` (m).
pub fn element(sec: &Section, l: f64) -> ElementMatrices {
    let a = sec.area();
    let i = sec.second_moment();
    let e = sec.youngs_modulus;
    let rho = sec.density;
    let kga = sec.shear_factor() * sec.shear_modulus() * a;
    let phi = sec.shear_parameter(l);
    let mut mass = [[0.0; NDOF]; NDOF];
    let mut stiffness = [[0.0; NDOF]; NDOF];
    let mut gyro = [[0.0; NDOF]; NDOF];
    let mut grav = [0.0; NDOF];
    for &(xi, w) in &GAUSS {
        let wl = w * l;
        let (nw, dnw, npsi, dnpsi) = plane_shape(xi, l, phi);
        let nx = to_xz(nw);
        let dnx = to_xz(dnw);
        let nty = to_xz(npsi);
        let dnty = to_xz(dnpsi);
        let ny = to_yz(nw);
        let dny = to_yz(dnw);
        // theta_x = -psi_y
        let ntx = to_yz(npsi).map(|v| -v);
        let dntx = to_yz(dnpsi).map(|v| -v);
        // mass: rho A (x^2 + y^2) + rho I (tx^2 + ty^2)
        add_outer(&mut mass, wl * rho * a, &nx, &nx);
        add_outer(&mut mass, wl * rho * a, &ny, &ny);
        add_outer(&mut mass, wl * rho * i, &ntx, &ntx);
        add_outer(&mut mass, wl * rho * i, &nty, &nty);
        // bending
        add_outer(&mut stiffness, wl * e * i, &dntx, &dntx);
        add_outer(&mut stiffness, wl * e * i, &dnty, &dnty);
        // shear strains: x' - theta_y and y' + theta_x
        let gx: [f64; NDOF] = std::array::from_fn(|k| dnx[k] - nty[k]);
        let gy: [f64; NDOF] = std::array::from_fn(|k| dny[k] + ntx[k]);
        add_outer(&mut stiffness, wl * kga, &gx, &gx);
        add_outer(&mut stiffness, wl * kga, &gy, &gy);
        // gyroscopic: polar inertia per length 2 rho I
        add_outer(&mut gyro, wl * 2.0 * rho * i, &ntx, &nty);
        add_outer(&mut gyro, -wl * 2.0 * rho * i, &nty, &ntx);
        for k in 0..NDOF {
            grav[k] -= wl * rho * a * ny[k];
        }
    }
    ElementMatrices {
        mass,
        stiffness,
        gyroscopic: gyro,
        gravity_load: grav,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steel(d: f64) -> Section {
        Section {
            outer_diameter: d,
            inner_diameter: 0.0,
            youngs_modulus: 2.1e11,
            poisson_ratio: 0.3,
            density: 7850.0,
        }
    }

    #[test]
    fn stiffness_matches_closed_form() {
        // Friswell et al. (2010) eq. (5.57): K = EI/(L^3 (1+Phi)) [[12, 6L, -12, 6L], ...]
        let s = steel(0.05);
        let l = 0.07;
        let m = element(&s, l);
        let phi = s.shear_parameter(l);
        let c = s.youngs_modulus * s.second_moment() / (l.powi(3) * (1.0 + phi));
        let kx = [
            [12.0, 6.0 * l, -12.0, 6.0 * l],
            [6.0 * l, (4.0 + phi) * l * l, -6.0 * l, (2.0 - phi) * l * l],
        ];
        let idx = [0, 3, 4, 7];
        for r in 0..2 {
            for q in 0..4 {
                let got = m.stiffness[idx[r]][idx[q]];
                let want = c * kx[r][q];
                assert!(
                    (got - want).abs() < 1e-9 * c * l * l,
                    "{r},{q}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn mass_total_and_symmetry() {
        let s = steel(0.025);
        let l = 0.08;
        let m = element(&s, l);
        // rigid translation in x: q = [1,0,0,0,1,0,0,0] carries total mass
        let q = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
        let mut t = 0.0;
        for i in 0..NDOF {
            for j in 0..NDOF {
                t += q[i] * m.mass[i][j] * q[j];
                assert!((m.mass[i][j] - m.mass[j][i]).abs() < 1e-15);
                assert!((m.stiffness[i][j] - m.stiffness[j][i]).abs() < 1e-3);
                assert!((m.gyroscopic[i][j] + m.gyroscopic[j][i]).abs() < 1e-18);
            }
        }
        let mt = s.density * s.area() * l;
        assert!((t - mt).abs() < 1e-12 * mt);
        let g: f64 =
            m.gravity_load.iter().step_by(4).sum::<f64>() + m.gravity_load[1] + m.gravity_load[5];
        assert!(
            (m.gravity_load[1] + m.gravity_load[5] + mt).abs() < 1e-12 * mt,
            "{g}"
        );
    }

    #[test]
    fn cowper_solid_and_thin_tube() {
        let s = steel(0.025);
        assert!((s.shear_factor() - 6.0 * 1.3 / 8.8).abs() < 1e-15);
        let tube = Section {
            inner_diameter: 0.0499,
            ..steel(0.05)
        };
        // thin-walled limit 2 (1 + nu) / (4 + 3 nu)
        assert!((tube.shear_factor() - 2.6 / 4.9).abs() < 1e-4);
    }
}
