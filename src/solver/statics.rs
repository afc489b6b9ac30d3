//! Static equilibrium under gravity with the piecewise edge laws, and the
//! linear steady-state (harmonic) response to unbalance.

use super::SolverError;
use crate::linalg::Dense;
use crate::model::{Model, Regime};

/// A static equilibrium.
#[derive(Clone, Debug)]
pub struct Equilibrium {
    /// Displacements, m and rad.
    pub u: Vec<f64>,
    /// Regime of each edge.
    pub regimes: Vec<Regime>,
}

/// Solves `K(s) u = f_g + f_s(s)` for the regimes `s` consistent with `u`
/// (an active-set iteration; the edge laws are piecewise linear, so each
/// pass is exact and the iteration ends when no edge changes regime).
pub fn static_equilibrium(model: &Model) -> Result<Equilibrium, SolverError> {
    let mut regimes = vec![Regime::Contact; model.edges.len()];
    for _ in 0..50 {
        let k = model.stiffness_in(&regimes);
        let mut f = model.gravity.clone();
        for (fi, ci) in f.iter_mut().zip(model.edge_constant_force(&regimes)) {
            *fi += ci;
        }
        let u = k.solve(&f).ok_or_else(|| {
            SolverError::Singular("static stiffness (is every shaft supported?)".into())
        })?;
        let lifts = model.edge_lifts(&u);
        let next: Vec<Regime> = model
            .edges
            .iter()
            .zip(&lifts)
            .map(|(e, &d)| e.law.regime_of(d))
            .collect();
        if next == regimes {
            return Ok(Equilibrium { u, regimes });
        }
        regimes = next;
    }
    Err(SolverError::NoEquilibrium)
}

/// Complex response `U` (as (re, im) pairs) of `(K + i w C - w^2 M) U = F`.
pub fn harmonic_response(
    m: &Dense,
    c: &Dense,
    k: &Dense,
    w: f64,
    f: &[(f64, f64)],
) -> Result<Vec<(f64, f64)>, SolverError> {
    let n = m.n();
    // real form [[A, -B], [B, A]] [Ur; Ui] = [Fr; Fi], A = K - w^2 M, B = w C
    let mut big = Dense::zeros(2 * n);
    for i in 0..n {
        for j in 0..n {
            let a = k.get(i, j) - w * w * m.get(i, j);
            let b = w * c.get(i, j);
            *big.at(i, j) = a;
            *big.at(i, j + n) = -b;
            *big.at(i + n, j) = b;
            *big.at(i + n, j + n) = a;
        }
    }
    let mut rhs = vec![0.0; 2 * n];
    for (i, &(re, im)) in f.iter().enumerate() {
        rhs[i] = re;
        rhs[i + n] = im;
    }
    let x = big
        .solve(&rhs)
        .ok_or_else(|| SolverError::Singular(format!("dynamic stiffness at {w} rad/s")))?;
    Ok((0..n).map(|i| (x[i], x[i + n])).collect())
}

/// Steady-state unbalance response of each shaft's disks at that shaft's
/// speed: `u(t) = Re(U e^{i w t})`, one complex vector per shaft.
/// The force of an unbalance `me` at phase `phi` is
/// `me w^2 (cos(wt + phi), sin(wt + phi))`, i.e. `F_x = me w^2 e^{i phi}`,
/// `F_y = -i me w^2 e^{i phi}`.
pub fn unbalance_response(
    model: &Model,
    k: &Dense,
    omegas: &[f64],
) -> Result<Vec<Vec<(f64, f64)>>, SolverError> {
    let c = model.damping_at(omegas);
    let mut out = Vec::new();
    for (s, &w) in omegas.iter().enumerate() {
        let mut f = vec![(0.0, 0.0); model.ndof];
        let mut any = false;
        for u in model.unbalances.iter().filter(|u| u.shaft == s) {
            let a = u.me * w * w;
            let (sn, cs) = u.phase.sin_cos();
            f[u.dof].0 += a * cs;
            f[u.dof].1 += a * sn;
            f[u.dof + 1].0 += a * sn;
            f[u.dof + 1].1 += -a * cs;
            any = true;
        }
        if !any || w == 0.0 {
            out.push(vec![(0.0, 0.0); model.ndof]);
            continue;
        }
        out.push(harmonic_response(&model.mass, &c, k, w, &f)?);
    }
    Ok(out)
}
