//! Complex modal analysis of `M q'' + C q' + K q = 0` and Campbell-diagram mode tracking.
//!
//! The second-order system (possibly gyroscopic, non-symmetric) is cast in first-order
//! state-space form `z' = A z`, `z = [q; q']`, with
//! `A = [[0, I], [-M^-1 K, -M^-1 C]]`, and the eigenproblem of the real non-symmetric `A`
//! is solved by faer's Schur-based eigendecomposition after a diagonal balancing step.
//!
//! Convention: free motion is `q(t) = Re(phi e^{lambda t})` with
//! `lambda = -zeta w_n + i w_d`, `w_n = |lambda|`, `w_d = w_n sqrt(1 - zeta^2)`.
//! Only oscillatory eigenvalues with `im(lambda) > 0` (one of each conjugate pair) are
//! reported; rigid-body (zero) and real (overdamped) eigenvalues are dropped.

use std::f64::consts::PI;

use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef};

use crate::linalg::Dense;

/// An eigenvalue is oscillatory only if `im > IM_ABS_TOL` (s^-1) ...
const IM_ABS_TOL: f64 = 1e-6;
/// ... and `im > IM_REL_TOL * |lambda|`.
const IM_REL_TOL: f64 = 1e-9;
/// Eigenvalues with `|lambda| <= ZERO_REL_TOL * max |lambda|` are rigid-body modes. Rigid-body
/// modes form 2x2 Jordan blocks in `A`, so rounding scatters them by about `sqrt(eps)`
/// relative to the largest eigenvalue; an absolute tolerance alone would not catch them.
const ZERO_REL_TOL: f64 = 1e-8;
/// ... but never above this, rad/s (0.16 Hz): with very stiff supports on
/// light nodes `max |lambda|` reaches 1e12 s^-1, and the relative test alone
/// would drop the physical modes of the rotor.
const ZERO_ABS_CAP: f64 = 1.0;
/// Whirl is Planar when `|signed area| < PLANAR_TOL * total`.
const PLANAR_TOL: f64 = 0.01;

/// Direction of the orbit of the node centres relative to the spin (+z, from +x toward +y).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Whirl {
    /// Orbit turns in the spin direction (counterclockwise, +x toward +y).
    Forward,
    /// Orbit turns against the spin.
    Backward,
    /// No clear direction: straight-line orbits, balanced mix, or no x/y pairs given.
    Planar,
}

/// One oscillatory mode (eigenvalue with `im(lambda) > 0`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Mode {
    /// `(re, im)` of `lambda = -zeta w_n + i w_d`, s^-1, `im > 0`.
    pub eigenvalue: (f64, f64),
    /// Damped natural frequency `im(lambda) / (2 pi)`.
    pub frequency_hz: f64,
    /// Undamped natural frequency `|lambda| / (2 pi)`.
    pub undamped_frequency_hz: f64,
    /// `-re(lambda) / |lambda|` (negative for an unstable mode).
    pub damping_ratio: f64,
    /// Whirl direction from the `whirl_pairs` given to [`complex_modes`].
    pub whirl: Whirl,
    /// Displacement part of the eigenvector (`n` complex entries `(re, im)`), normalized so
    /// that the largest-modulus entry is exactly `1 + 0i`.
    pub shape: Vec<(f64, f64)>,
}

/// Failure of [`complex_modes`].
#[derive(Debug, thiserror::Error)]
pub enum ModalError {
    /// `M` cannot be inverted (zero or negligible LU pivot, non-finite entries).
    #[error("mass matrix is singular: {0}")]
    SingularMass(String),
    /// The eigenvalue iteration did not converge or produced non-finite values.
    #[error("eigenvalue solver failed: {0}")]
    Eigen(String),
}

/// Complex modes of `M q'' + C q' + K q = 0`, sorted by `undamped_frequency_hz`
/// ascending (overdamped-like high modes, whose damped frequency is small, sort last).
///
/// `whirl_pairs`: (x_dof, y_dof) index pairs of the translational DOFs of each node used to
/// classify whirl (see [`whirl_direction`]). Tilt pairs `(theta_x, theta_y)` may be used as
/// well: the disk normal `(theta_y, -theta_x)` is a +90 degree rotation of `(theta_x, theta_y)`,
/// so the sense of rotation is the same.
///
/// # Panics
/// If the three matrices differ in order or a whirl-pair index is out of range.
pub fn complex_modes(
    m: &Dense,
    c: &Dense,
    k: &Dense,
    whirl_pairs: &[(usize, usize)],
) -> Result<Vec<Mode>, ModalError> {
    let n = m.n();
    assert!(
        c.n() == n && k.n() == n,
        "matrix orders differ: M {n}, C {}, K {}",
        c.n(),
        k.n()
    );
    for &(ix, iy) in whirl_pairs {
        assert!(
            ix < n && iy < n,
            "whirl pair ({ix}, {iy}) out of range for {n} DOFs"
        );
    }
    if n == 0 {
        return Ok(Vec::new());
    }

    let mut a = state_matrix(m, c, k)?;
    // B = D^-1 A D; eigenvectors of A are D times those of B.
    let d = balance(&mut a);

    let eig = a
        .as_ref()
        .eigen()
        .map_err(|e| ModalError::Eigen(format!("{e:?}")))?;
    let s = eig.S().column_vector();
    let u = eig.U();
    let mut lam_max = 0.0_f64;
    for z in s.iter() {
        let abs = z.re.hypot(z.im);
        if !abs.is_finite() {
            return Err(ModalError::Eigen("non-finite eigenvalue".into()));
        }
        lam_max = lam_max.max(abs);
    }

    let mut modes = Vec::new();
    for j in 0..2 * n {
        let (re, im) = (s[j].re, s[j].im);
        let abs = re.hypot(im);
        if abs <= (ZERO_REL_TOL * lam_max).min(ZERO_ABS_CAP)
            || im <= IM_ABS_TOL
            || im <= IM_REL_TOL * abs
        {
            continue;
        }
        let raw: Vec<(f64, f64)> = (0..n)
            .map(|i| {
                let z = u[(i, j)];
                (z.re * d[i], z.im * d[i])
            })
            .collect();
        let shape = normalize_shape(raw);
        let whirl = whirl_direction(&shape, whirl_pairs);
        modes.push(Mode {
            eigenvalue: (re, im),
            frequency_hz: im / (2.0 * PI),
            undamped_frequency_hz: abs / (2.0 * PI),
            damping_ratio: -re / abs,
            whirl,
            shape,
        });
    }
    modes.sort_by(|p, q| {
        p.undamped_frequency_hz
            .total_cmp(&q.undamped_frequency_hz)
            .then(q.damping_ratio.total_cmp(&p.damping_ratio))
    });
    Ok(modes)
}

/// Whirl direction of a mode shape from its `(x_dof, y_dof)` pairs.
///
/// The orbit `x = Re(X e^{i w t})`, `y = Re(Y e^{i w t})` turns from +x toward +y (Forward)
/// when `Im(conj(X) Y) < 0`. With `s = sum -Im(conj(X) Y)` and
/// `a = sum (|X|^2 + |Y|^2) / 2` (so `|s| <= a`, equality for circular orbits):
/// Forward if `s > 0.01 a`, Backward if `s < -0.01 a`, else Planar.
pub fn whirl_direction(shape: &[(f64, f64)], pairs: &[(usize, usize)]) -> Whirl {
    let (mut s, mut a) = (0.0, 0.0);
    for &(ix, iy) in pairs {
        let (xr, xi) = shape[ix];
        let (yr, yi) = shape[iy];
        // Im((xr - i xi)(yr + i yi)) = xr yi - xi yr
        s -= xr * yi - xi * yr;
        a += 0.5 * (xr * xr + xi * xi + yr * yr + yi * yi);
    }
    if a <= 0.0 || !(s.is_finite() && a.is_finite()) {
        Whirl::Planar
    } else if s > PLANAR_TOL * a {
        Whirl::Forward
    } else if s < -PLANAR_TOL * a {
        Whirl::Backward
    } else {
        Whirl::Planar
    }
}

/// Complex modal assurance criterion `|a^H b|^2 / ((a^H a)(b^H b))`, in [0, 1]
/// (0 if either vector is zero).
pub fn mac(a: &[(f64, f64)], b: &[(f64, f64)]) -> f64 {
    let (mut re, mut im, mut na, mut nb) = (0.0, 0.0, 0.0, 0.0);
    for (&(ar, ai), &(br, bi)) in a.iter().zip(b) {
        // conj(a) b = (ar - i ai)(br + i bi)
        re += ar * br + ai * bi;
        im += ar * bi - ai * br;
        na += ar * ar + ai * ai;
        nb += br * br + bi * bi;
    }
    if na > 0.0 && nb > 0.0 {
        (re * re + im * im) / (na * nb)
    } else {
        0.0
    }
}

/// Modes at one rotor speed of a Campbell diagram.
#[derive(Clone, Debug, serde::Serialize)]
pub struct CampbellPoint {
    /// Rotor speed, rpm.
    pub speed_rpm: f64,
    /// Modes at this speed (after [`track_modes`]: index j is branch j).
    pub modes: Vec<Mode>,
}

/// A critical speed read off a Campbell diagram: where the line of an
/// excitation of `order` times a shaft's speed crosses a forward-whirl
/// branch.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CampbellCritical {
    /// Branch index (after [`track_modes`]).
    pub branch: usize,
    /// Speed of the swept shaft at the crossing, rpm.
    pub swept_rpm: f64,
    /// Speed of the exciting shaft there, rpm (`ratio * swept_rpm`).
    pub exciting_rpm: f64,
    /// Damped natural frequency at the crossing, Hz.
    pub frequency_hz: f64,
}

/// Crossings of the excitation line `f = order * ratio * rpm / 60` (the
/// exciting shaft turning at `ratio` times the swept one) with the forward
/// branches of tracked Campbell `points` (speeds increasing), by linear
/// interpolation between points: the critical speeds a synchronous
/// (unbalance, `order` 1) or harmonic excitation meets.
pub fn campbell_criticals(
    points: &[CampbellPoint],
    ratio: f64,
    order: f64,
) -> Vec<CampbellCritical> {
    let mut out = Vec::new();
    for w in points.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        for (j, (ma, mb)) in a.modes.iter().zip(&b.modes).enumerate() {
            if ma.whirl != Whirl::Forward || mb.whirl != Whirl::Forward {
                continue;
            }
            let line = |rpm: f64| order * ratio * rpm / 60.0;
            let ga = ma.frequency_hz - line(a.speed_rpm);
            let gb = mb.frequency_hz - line(b.speed_rpm);
            if ga == 0.0 || ga * gb < 0.0 {
                let u = ga / (ga - gb);
                let rpm = a.speed_rpm + u * (b.speed_rpm - a.speed_rpm);
                out.push(CampbellCritical {
                    branch: j,
                    swept_rpm: rpm,
                    exciting_rpm: ratio * rpm,
                    frequency_hz: ma.frequency_hz + u * (mb.frequency_hz - ma.frequency_hz),
                });
            }
        }
    }
    out.sort_by(|x, y| x.swept_rpm.total_cmp(&y.swept_rpm));
    out
}

/// A Campbell diagram of a rig: `shaft` swept over `rpms`, every other
/// shaft at its speed ratio to it in `run` (the run's initial speeds; its
/// ramps are ignored), the modes linearized about static equilibrium and
/// tracked into `count` branches.
#[derive(Clone, Debug, serde::Serialize)]
pub struct CampbellSweep {
    pub swept_shaft: String,
    /// Speed of each shaft over the swept one's.
    pub ratios: Vec<(String, f64)>,
    pub points: Vec<CampbellPoint>,
}

impl CampbellSweep {
    /// Sweeps `shaft` of `model` (built from `run`'s rig and fault).
    pub fn new(
        model: &crate::model::Model,
        run: &crate::config::RunConfig,
        shaft: &str,
        rpms: &[f64],
        count: usize,
    ) -> Result<Self, Box<dyn std::error::Error + Send + Sync>> {
        let ref_rpm = *run
            .speeds
            .get(shaft)
            .ok_or_else(|| format!("no shaft `{shaft}` in the run's speeds"))?;
        let ratios: Vec<(String, f64)> = run
            .speeds
            .iter()
            .map(|(k, v)| (k.clone(), if ref_rpm != 0.0 { v / ref_rpm } else { 1.0 }))
            .collect();
        let eq = super::static_equilibrium(model)?;
        let k = model.stiffness_in(&eq.regimes);
        let mut points = Vec::with_capacity(rpms.len());
        let mut run = run.clone();
        run.speed_ramps.clear();
        for &rpm in rpms {
            for (name, r) in &ratios {
                run.speeds.insert(name.clone(), rpm * r);
            }
            let omegas = super::SpeedProfile::from_run(&run, model).omegas(0.0);
            let c = model.damping_at(&omegas);
            points.push(CampbellPoint {
                speed_rpm: rpm,
                modes: complex_modes(&model.mass, &c, &k, &model.whirl_pairs())?,
            });
        }
        track_modes(&mut points, count);
        Ok(CampbellSweep {
            swept_shaft: shaft.to_string(),
            ratios,
            points,
        })
    }

    /// Where each shaft's 1X line crosses a forward branch.
    pub fn criticals_1x(&self) -> Vec<(String, Vec<CampbellCritical>)> {
        self.ratios
            .iter()
            .map(|(k, r)| (k.clone(), campbell_criticals(&self.points, *r, 1.0)))
            .collect()
    }
}

/// Tracks modes across successive speed points by the modal assurance criterion (MAC) of
/// shapes, so that mode index j of every point is the same physical branch.
///
/// The first `n_modes` modes of the first point define the branches. Each next point is
/// matched against the (already reordered) previous point: branch/mode pairs are assigned
/// greedily by decreasing complex MAC (ties broken by closer frequency), then the modes are
/// reordered by branch and truncated. If some point has fewer than `n_modes` modes, the
/// number of branches is reduced to the smallest mode count so every point has the same
/// branches.
pub fn track_modes(points: &mut [CampbellPoint], n_modes: usize) {
    let n_branches = points
        .iter()
        .map(|p| p.modes.len())
        .min()
        .unwrap_or(0)
        .min(n_modes);
    let Some((first, rest)) = points.split_first_mut() else {
        return;
    };
    first.modes.truncate(n_branches);
    let mut prev: Vec<Mode> = first.modes.clone();
    for point in rest {
        let candidates = std::mem::take(&mut point.modes);
        let mut pairs: Vec<(f64, f64, usize, usize)> =
            Vec::with_capacity(n_branches * candidates.len());
        for (b, reference) in prev.iter().enumerate() {
            for (j, cand) in candidates.iter().enumerate() {
                let df = (cand.frequency_hz - reference.frequency_hz).abs();
                pairs.push((mac(&reference.shape, &cand.shape), df, b, j));
            }
        }
        pairs.sort_by(|p, q| q.0.total_cmp(&p.0).then(p.1.total_cmp(&q.1)));
        let mut assigned: Vec<Option<usize>> = vec![None; n_branches];
        let mut used = vec![false; candidates.len()];
        for &(_, _, b, j) in &pairs {
            if assigned[b].is_none() && !used[j] {
                assigned[b] = Some(j);
                used[j] = true;
            }
        }
        let mut slots: Vec<Option<Mode>> = candidates.into_iter().map(Some).collect();
        point.modes = assigned
            .iter()
            .map(|j| {
                let j = j.expect("every branch is assigned: candidates >= branches");
                slots[j].take().expect("each candidate is used once")
            })
            .collect();
        prev.clone_from(&point.modes);
    }
}

/// The state matrix `A = [[0, I], [-M^-1 K, -M^-1 C]]` of `z = [q; q']`.
pub(crate) fn state_matrix(m: &Dense, c: &Dense, k: &Dense) -> Result<Mat<f64>, ModalError> {
    let n = m.n();
    let x = solve_mass(m, c, k)?;
    let mut a = Mat::<f64>::zeros(2 * n, 2 * n);
    for i in 0..n {
        a[(i, n + i)] = 1.0;
        for j in 0..n {
            a[(n + i, j)] = -x[(i, j)];
            a[(n + i, n + j)] = -x[(i, n + j)];
        }
    }
    Ok(a)
}

/// `M^-1 [K | C]` (n x 2n) by partial-pivoting LU of `M`.
fn solve_mass(m: &Dense, c: &Dense, k: &Dense) -> Result<Mat<f64>, ModalError> {
    let n = m.n();
    let scale = m.as_slice().iter().fold(0.0_f64, |s, v| s.max(v.abs()));
    if !scale.is_finite() {
        return Err(ModalError::SingularMass("non-finite entries".into()));
    }
    if scale == 0.0 {
        return Err(ModalError::SingularMass("all entries are zero".into()));
    }
    let mm = MatRef::from_row_major_slice(m.as_slice(), n, n);
    let lu = mm.partial_piv_lu();
    let tol = n as f64 * f64::EPSILON * scale;
    let pivots = lu.U().diagonal().column_vector();
    if let Some(i) = (0..n).find(|&i| pivots[i].abs() <= tol) {
        return Err(ModalError::SingularMass(format!(
            "LU pivot {i} is {:e} (tolerance {tol:e})",
            pivots[i]
        )));
    }
    let mut x = Mat::<f64>::zeros(n, 2 * n);
    for i in 0..n {
        for j in 0..n {
            x[(i, j)] = k.get(i, j);
            x[(i, n + j)] = c.get(i, j);
        }
    }
    lu.solve_in_place(x.as_mut());
    for j in 0..2 * n {
        for i in 0..n {
            if !x[(i, j)].is_finite() {
                return Err(ModalError::SingularMass(
                    "M^-1 [K C] has non-finite entries (check K, C too)".into(),
                ));
            }
        }
    }
    Ok(x)
}

/// Parlett-Reinsch balancing: replaces `a` by `D^-1 a D` with `D` diagonal (powers of 2, so
/// exact) such that off-diagonal row and column 1-norms are comparable, and returns `D`.
/// The state matrix mixes `I` with `M^-1 K` (~ w^2) and rotational with translational DOFs,
/// so without balancing the eigenvalue accuracy of the low modes would suffer.
pub(crate) fn balance(a: &mut Mat<f64>) -> Vec<f64> {
    const RADIX: f64 = 2.0;
    const MAX_SWEEPS: usize = 100;
    let n = a.nrows();
    let mut d = vec![1.0; n];
    for _ in 0..MAX_SWEEPS {
        let mut done = true;
        for i in 0..n {
            let (mut r, mut c) = (0.0_f64, 0.0_f64);
            for j in 0..n {
                if j != i {
                    r += a[(i, j)].abs();
                    c += a[(j, i)].abs();
                }
            }
            if r == 0.0 || c == 0.0 {
                continue;
            }
            let s = r + c;
            let mut f = 1.0;
            let lo = r / RADIX;
            while c < lo {
                f *= RADIX;
                c *= RADIX * RADIX;
            }
            let hi = r * RADIX;
            while c > hi {
                f /= RADIX;
                c /= RADIX * RADIX;
            }
            if (c + r) / f < 0.95 * s {
                done = false;
                d[i] *= f;
                let g = 1.0 / f;
                for j in 0..n {
                    a[(i, j)] *= g;
                }
                for j in 0..n {
                    a[(j, i)] *= f;
                }
            }
        }
        if done {
            break;
        }
    }
    d
}

/// Divides by the largest-modulus entry (first one on ties), which becomes exactly `1 + 0i`.
fn normalize_shape(mut v: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    let mut best = 0;
    let mut best_abs = 0.0;
    for (i, &(re, im)) in v.iter().enumerate() {
        let abs = re.hypot(im);
        if abs > best_abs {
            best = i;
            best_abs = abs;
        }
    }
    if best_abs == 0.0 {
        return v;
    }
    let (pr, pi) = v[best];
    let den = pr * pr + pi * pi;
    for z in v.iter_mut() {
        // z / p = z conj(p) / |p|^2
        let (zr, zi) = *z;
        *z = ((zr * pr + zi * pi) / den, (zi * pr - zr * pi) / den);
    }
    v[best] = (1.0, 0.0);
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dense(n: usize, rows: &[f64]) -> Dense {
        assert_eq!(rows.len(), n * n);
        let mut a = Dense::zeros(n);
        for i in 0..n {
            for j in 0..n {
                *a.at(i, j) = rows[i * n + j];
            }
        }
        a
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn isotropic_damped_oscillator() {
        let (m, c, k) = (2.0, 3.0, 5000.0);
        let mm = dense(2, &[m, 0.0, 0.0, m]);
        let cc = dense(2, &[c, 0.0, 0.0, c]);
        let kk = dense(2, &[k, 0.0, 0.0, k]);
        let modes = complex_modes(&mm, &cc, &kk, &[(0, 1)]).unwrap();
        assert_eq!(modes.len(), 2);
        let wd = (k / m - (c / (2.0 * m)).powi(2)).sqrt();
        let zeta = c / (2.0 * (k * m).sqrt());
        for mode in &modes {
            assert!(rel(mode.frequency_hz, wd / (2.0 * PI)) < 1e-10, "{mode:?}");
            assert!(rel(mode.undamped_frequency_hz, (k / m).sqrt() / (2.0 * PI)) < 1e-10);
            assert!(rel(mode.damping_ratio, zeta) < 1e-10, "{mode:?}");
            assert!(rel(mode.eigenvalue.0, -c / (2.0 * m)) < 1e-10);
        }
    }

    /// Rigid disk tilt in the disk-normal coordinates (a, b) = (theta_y, -theta_x).
    /// Substituting into Id th_x'' + Ip W th_y' + kt th_x = 0 and
    /// Id th_y'' - Ip W th_x' + kt th_y = 0 gives
    /// Id a'' + Ip W b' + kt a = 0 and Id b'' - Ip W a' + kt b = 0, i.e.
    /// C = W [[0, Ip], [-Ip, 0]] again. With a = cos wt, b = sin wt (forward):
    /// Id w^2 - Ip W w - kt = 0, so the forward root is the higher one.
    #[test]
    fn gyroscopic_disk_forward_backward() {
        let (id, ip, kt, w) = (0.01, 0.02, 1000.0, 300.0);
        let mm = dense(2, &[id, 0.0, 0.0, id]);
        let cc = dense(2, &[0.0, w * ip, -w * ip, 0.0]);
        let kk = dense(2, &[kt, 0.0, 0.0, kt]);
        let h = ((ip * w).powi(2) + 4.0 * id * kt).sqrt();
        let w_fwd = (ip * w + h) / (2.0 * id);
        let w_bwd = (-ip * w + h) / (2.0 * id);

        let modes = complex_modes(&mm, &cc, &kk, &[(0, 1)]).unwrap();
        assert_eq!(modes.len(), 2);
        assert!(rel(modes[0].frequency_hz, w_bwd / (2.0 * PI)) < 1e-9);
        assert!(rel(modes[1].frequency_hz, w_fwd / (2.0 * PI)) < 1e-9);
        assert_eq!(modes[0].whirl, Whirl::Backward);
        assert_eq!(modes[1].whirl, Whirl::Forward);
        for mode in &modes {
            assert!(mode.damping_ratio.abs() < 1e-9);
            // circular orbit: |a| = |b| = 1
            for &(re, im) in &mode.shape {
                assert!((re.hypot(im) - 1.0).abs() < 1e-9);
            }
        }

        // Same system in the original (theta_x, theta_y) DOFs with the pair (theta_x, theta_y):
        // a rotation of (a, b) by +90 degrees, so the classification is unchanged.
        let cc_theta = dense(2, &[0.0, ip * w, -ip * w, 0.0]);
        let modes = complex_modes(&mm, &cc_theta, &kk, &[(0, 1)]).unwrap();
        assert_eq!(modes[0].whirl, Whirl::Backward);
        assert_eq!(modes[1].whirl, Whirl::Forward);
    }

    /// Uniform fixed-fixed chain of N masses: w_j = 2 sqrt(k/m) sin(j pi / (2 (N+1))),
    /// shape_i = sin(i j pi / (N+1)).
    #[test]
    fn fixed_fixed_chain() {
        let (m, k) = (1.5, 2000.0);
        let mm = dense(3, &[m, 0.0, 0.0, 0.0, m, 0.0, 0.0, 0.0, m]);
        let cc = Dense::zeros(3);
        let kk = dense(3, &[2.0 * k, -k, 0.0, -k, 2.0 * k, -k, 0.0, -k, 2.0 * k]);
        let modes = complex_modes(&mm, &cc, &kk, &[]).unwrap();
        assert_eq!(modes.len(), 3);
        for (idx, mode) in modes.iter().enumerate() {
            let j = (idx + 1) as f64;
            let w = 2.0 * (k / m).sqrt() * (j * PI / 8.0).sin();
            assert!(rel(mode.frequency_hz, w / (2.0 * PI)) < 1e-10, "{mode:?}");
            assert!(mode.damping_ratio.abs() < 1e-10);
            assert_eq!(mode.whirl, Whirl::Planar);
            let exact: Vec<f64> = (1..=3).map(|i| (i as f64 * j * PI / 4.0).sin()).collect();
            let peak = exact.iter().fold(0.0_f64, |a, &b| a.max(b.abs()));
            let ipeak = exact.iter().position(|v| v.abs() == peak).unwrap();
            for (i, &(re, im)) in mode.shape.iter().enumerate() {
                assert!((re - exact[i] / exact[ipeak]).abs() < 1e-8, "{mode:?}");
                assert!(im.abs() < 1e-8);
            }
        }
    }

    /// Free-free chain: the rigid-body double zero is dropped,
    /// w_j = 2 sqrt(k/m) sin(j pi / (2 N)), j = 1..N-1.
    #[test]
    fn free_free_chain_drops_rigid_body() {
        let (m, k) = (3.0, 4.0e8);
        let n = 4;
        let mut mm = Dense::zeros(n);
        let mut kk = Dense::zeros(n);
        for i in 0..n {
            *mm.at(i, i) = m;
        }
        for i in 0..n - 1 {
            kk.add_rank_one(k, &[(i, 1.0), (i + 1, -1.0)]);
        }
        let modes = complex_modes(&mm, &Dense::zeros(n), &kk, &[]).unwrap();
        assert_eq!(modes.len(), n - 1, "{modes:?}");
        for (idx, mode) in modes.iter().enumerate() {
            let j = (idx + 1) as f64;
            let w = 2.0 * (k / m).sqrt() * (j * PI / (2.0 * n as f64)).sin();
            assert!(rel(mode.frequency_hz, w / (2.0 * PI)) < 1e-9, "{mode:?}");
        }
    }

    #[test]
    fn singular_mass_is_an_error() {
        let mm = dense(2, &[1.0, 2.0, 2.0, 4.0]);
        let kk = dense(2, &[1.0, 0.0, 0.0, 1.0]);
        let r = complex_modes(&mm, &Dense::zeros(2), &kk, &[]);
        assert!(matches!(r, Err(ModalError::SingularMass(_))), "{r:?}");
    }

    /// A banded, damped, gyroscopic test system with x/y pairs (2 DOFs per node).
    fn banded_system(n: usize, omega: f64) -> (Dense, Dense, Dense) {
        let mut m = Dense::zeros(n);
        let mut c = Dense::zeros(n);
        let mut k = Dense::zeros(n);
        for i in 0..n {
            let t = i as f64;
            *m.at(i, i) = 2.0 + (0.7 * t).sin();
            *k.at(i, i) = 3.0e6 * (2.5 + (1.3 * t).cos());
            if i + 2 < n {
                m.add(i, i + 2, 0.1);
                m.add(i + 2, i, 0.1);
                k.add_rank_one(1.0e6 * (1.5 + (0.9 * t).sin()), &[(i, 1.0), (i + 2, -1.0)]);
            }
            if i + 1 < n {
                k.add(i, i + 1, 2.0e5 * (0.3 * t).cos());
                k.add(i + 1, i, 1.5e5 * (0.3 * t).cos()); // non-symmetric (cross-coupled)
            }
        }
        c.axpy(1.0e-5, &k);
        c.axpy(2.0, &m);
        for p in 0..n / 2 {
            let ip = 0.05 + 0.01 * p as f64;
            c.add(2 * p, 2 * p + 1, omega * ip);
            c.add(2 * p + 1, 2 * p, -omega * ip);
        }
        (m, c, k)
    }

    fn residual(m: &Dense, c: &Dense, k: &Dense, mode: &Mode) -> f64 {
        let n = m.n();
        let (lr, li) = mode.eigenvalue;
        let (l2r, l2i) = (lr * lr - li * li, 2.0 * lr * li);
        let norm = |a: &Dense| {
            (0..n)
                .map(|i| (0..n).map(|j| a.get(i, j).abs()).sum::<f64>())
                .fold(0.0, f64::max)
        };
        let lam = lr.hypot(li);
        let scale = lam * lam * norm(m) + lam * norm(c) + norm(k);
        let mut worst = 0.0_f64;
        for i in 0..n {
            let (mut rr, mut ri) = (0.0, 0.0);
            for j in 0..n {
                let pr = l2r * m.get(i, j) + lr * c.get(i, j) + k.get(i, j);
                let pi = l2i * m.get(i, j) + li * c.get(i, j);
                let (vr, vi) = mode.shape[j];
                rr += pr * vr - pi * vi;
                ri += pr * vi + pi * vr;
            }
            worst = worst.max(rr.hypot(ri));
        }
        worst / scale
    }

    #[test]
    fn banded_gyroscopic_residuals() {
        let n = 12;
        let (m, c, k) = banded_system(n, 500.0);
        let pairs: Vec<(usize, usize)> = (0..n / 2).map(|p| (2 * p, 2 * p + 1)).collect();
        let modes = complex_modes(&m, &c, &k, &pairs).unwrap();
        assert_eq!(modes.len(), n);
        for w in modes.windows(2) {
            assert!(w[0].undamped_frequency_hz <= w[1].undamped_frequency_hz);
        }
        for mode in &modes {
            assert!(residual(&m, &c, &k, mode) < 1e-12, "{mode:?}");
            let peak = mode
                .shape
                .iter()
                .fold(0.0_f64, |a, &(re, im)| a.max(re.hypot(im)));
            assert_eq!(peak, 1.0);
            assert!(mode.shape.contains(&(1.0, 0.0)));
        }
    }

    /// Two uncoupled oscillators whose frequencies cross: sorting by frequency swaps them,
    /// tracking keeps each branch on its DOF.
    #[test]
    fn tracking_follows_crossing_branches() {
        let mm = dense(2, &[1.0, 0.0, 0.0, 1.0]);
        let cc = dense(2, &[0.1, 0.0, 0.0, 0.1]);
        let mut points: Vec<CampbellPoint> = [500.0, 800.0, 1100.0, 1400.0]
            .iter()
            .enumerate()
            .map(|(i, &k1)| {
                let kk = dense(2, &[1000.0, 0.0, 0.0, k1]);
                CampbellPoint {
                    speed_rpm: 1000.0 * i as f64,
                    modes: complex_modes(&mm, &cc, &kk, &[]).unwrap(),
                }
            })
            .collect();
        // before tracking, index 0 is DOF 1 at low k1 and DOF 0 at high k1
        assert!(points[0].modes[0].shape[1] == (1.0, 0.0));
        assert!(points[3].modes[0].shape[0] == (1.0, 0.0));
        track_modes(&mut points, 5);
        for p in &points {
            assert_eq!(p.modes.len(), 2);
            assert_eq!(p.modes[0].shape[1], (1.0, 0.0));
            assert_eq!(p.modes[1].shape[0], (1.0, 0.0));
        }
        let f0: Vec<f64> = points.iter().map(|p| p.modes[0].frequency_hz).collect();
        assert!(f0.windows(2).all(|w| w[0] < w[1]));

        track_modes(&mut points, 1);
        assert!(points.iter().all(|p| p.modes.len() == 1));
    }

    #[test]
    fn whirl_and_mac_conventions() {
        // X = 1, Y = -i: x = cos wt, y = sin wt, counterclockwise.
        let fwd = [(1.0, 0.0), (0.0, -1.0)];
        let bwd = [(1.0, 0.0), (0.0, 1.0)];
        assert_eq!(whirl_direction(&fwd, &[(0, 1)]), Whirl::Forward);
        assert_eq!(whirl_direction(&bwd, &[(0, 1)]), Whirl::Backward);
        assert_eq!(
            whirl_direction(&[(1.0, 0.0), (0.5, 0.0)], &[(0, 1)]),
            Whirl::Planar
        );
        assert_eq!(whirl_direction(&fwd, &[]), Whirl::Planar);
        assert!(mac(&fwd, &bwd).abs() < 1e-15);
        let rotated: Vec<(f64, f64)> = fwd.iter().map(|&(r, i)| (-i * 2.0, r * 2.0)).collect();
        assert!((mac(&fwd, &rotated) - 1.0).abs() < 1e-15);
    }

    /// `cargo test --release -- --ignored --nocapture timing` prints the time for n = 83.
    #[test]
    #[ignore]
    fn timing_83_dofs() {
        let n = 83;
        let (m, c, k) = banded_system(n, 1000.0);
        let pairs: Vec<(usize, usize)> = (0..n / 2).map(|p| (2 * p, 2 * p + 1)).collect();
        let _ = complex_modes(&m, &c, &k, &pairs).unwrap();
        let reps = 10;
        let t0 = std::time::Instant::now();
        let mut modes = Vec::new();
        for _ in 0..reps {
            modes = complex_modes(&m, &c, &k, &pairs).unwrap();
        }
        let dt = t0.elapsed().as_secs_f64() / reps as f64;
        let worst = modes
            .iter()
            .map(|md| residual(&m, &c, &k, md))
            .fold(0.0, f64::max);
        println!(
            "complex_modes n={n} (state {}x{}): {:.2} ms/call, {} modes, worst residual {worst:.1e}",
            2 * n,
            2 * n,
            dt * 1e3,
            modes.len()
        );
    }
}
