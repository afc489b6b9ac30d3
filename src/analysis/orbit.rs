//! Shaft orbits from a pair of proximity probes.
//!
//! Axes: `+X` and `+Y` form a right-handed pair seen from the driver end,
//! and angles are measured from `+X` toward `+Y`. **Forward** whirl is
//! motion from `+X` toward `+Y` (counter-clockwise in that view); the rig's
//! shafts are taken to spin in that sense. Phases follow
//! `x(t) = A cos(2 pi f t + phi)`, `t = 0` at the first sample.

use super::spectrum::plan;
use super::{AnalysisError, Window, invalid};
use rustfft::num_complex::Complex;
use std::f64::consts::PI;

/// Mounting angles of the two probes (degrees from `+X` toward `+Y`).
/// A probe at angle `a` reads `x cos a + y sin a`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbePair {
    pub angle_1_deg: f64,
    pub angle_2_deg: f64,
}

impl Default for ProbePair {
    /// Probe 1 on `+X` (0 deg), probe 2 on `+Y` (90 deg).
    fn default() -> Self {
        ProbePair {
            angle_1_deg: 0.0,
            angle_2_deg: 90.0,
        }
    }
}

impl ProbePair {
    /// Resolve the probe readings into `(x, y)` by inverting the 2x2
    /// projection (any two non-parallel angles; not only 90 deg apart).
    /// Errors on unequal lengths or (near-)parallel probes.
    pub fn to_xy(&self, p1: &[f64], p2: &[f64]) -> Result<(Vec<f64>, Vec<f64>), AnalysisError> {
        if p1.len() != p2.len() {
            return invalid("probe records differ in length");
        }
        let (s1, c1) = self.angle_1_deg.to_radians().sin_cos();
        let (s2, c2) = self.angle_2_deg.to_radians().sin_cos();
        let det = c1 * s2 - s1 * c2;
        if !(det.abs() > 1e-6) {
            return invalid("probe angles are parallel");
        }
        let x = p1
            .iter()
            .zip(p2)
            .map(|(a, b)| (s2 * a - s1 * b) / det)
            .collect();
        let y = p1
            .iter()
            .zip(p2)
            .map(|(a, b)| (c1 * b - c2 * a) / det)
            .collect();
        Ok((x, y))
    }
}

/// Unfiltered orbit statistics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitStats {
    /// Average centreline position.
    pub mean_x: f64,
    pub mean_y: f64,
    /// Semi-axes `sqrt(2 lambda)` of the covariance eigenvalues `lambda`:
    /// the ellipse a purely sinusoidal orbit with that covariance traces.
    pub major: f64,
    pub minor: f64,
    /// Major axis angle from `+X` toward `+Y`, in `(-90, 90]` deg.
    pub inclination_deg: f64,
    /// `minor / major` (1 for a circle, 0 for a line; NaN if no motion).
    pub ratio: f64,
}

fn check_xy(x: &[f64], y: &[f64], needed: usize) -> Result<(), AnalysisError> {
    if x.len() != y.len() {
        return invalid("x and y differ in length");
    }
    if x.len() < needed {
        return Err(AnalysisError::TooShort {
            needed,
            got: x.len(),
        });
    }
    Ok(())
}

/// Wrap an angle in degrees into `(-90, 90]` (an axis has no sense).
fn wrap_axis(deg: f64) -> f64 {
    let mut d = deg.rem_euclid(180.0);
    if d > 90.0 {
        d -= 180.0;
    }
    d
}

/// Centreline and covariance ellipse of the raw orbit (at least 2 samples).
pub fn orbit_stats(x: &[f64], y: &[f64]) -> Result<OrbitStats, AnalysisError> {
    check_xy(x, y, 2)?;
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let (mut cxx, mut cyy, mut cxy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        let (dx, dy) = (a - mx, b - my);
        cxx += dx * dx;
        cyy += dy * dy;
        cxy += dx * dy;
    }
    let (cxx, cyy, cxy) = (cxx / n, cyy / n, cxy / n);
    let h = ((0.5 * (cxx - cyy)).powi(2) + cxy * cxy).sqrt();
    let l1 = 0.5 * (cxx + cyy) + h;
    let l2 = (0.5 * (cxx + cyy) - h).max(0.0);
    let (major, minor) = ((2.0 * l1).sqrt(), (2.0 * l2).sqrt());
    Ok(OrbitStats {
        mean_x: mx,
        mean_y: my,
        major,
        minor,
        inclination_deg: wrap_axis(0.5 * (2.0 * cxy).atan2(cxx - cyy).to_degrees()),
        ratio: if major > 0.0 { minor / major } else { f64::NAN },
    })
}

/// Direction of whirl of a filtered orbit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Whirl {
    /// `|X_f| > |X_b|`: from `+X` toward `+Y`.
    Forward,
    /// `|X_b| > |X_f|`.
    Backward,
    /// Equal within 1e-9 relative: a straight line.
    Linear,
}

/// The orbit filtered to one frequency (e.g. 1X).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilteredOrbit {
    /// `x(t) ~ x_amplitude cos(2 pi f t + x_phase)`.
    pub x_amplitude: f64,
    pub x_phase_deg: f64,
    pub y_amplitude: f64,
    pub y_phase_deg: f64,
    /// `|X_f|` with `X_f = (X + iY)/2`, `X = A_x e^{i phi_x}`, `Y` likewise:
    /// the radius of the forward-rotating circle of `x + iy`.
    pub forward: f64,
    /// `|X_b|` with `X_b = (conj X + i conj Y)/2`: the backward circle.
    pub backward: f64,
    /// `|X_f| + |X_b|`.
    pub semi_major: f64,
    /// `||X_f| - |X_b||`.
    pub semi_minor: f64,
    /// `(arg X_f + arg X_b)/2`, wrapped into `(-90, 90]` deg.
    pub inclination_deg: f64,
    /// `semi_minor / semi_major` (NaN if no motion).
    pub ratio: f64,
    pub whirl: Whirl,
}

/// Least-squares fit of `c + a cos(w t) + b sin(w t)`; returns the phasor
/// `a - i b` (so that the fitted tone is `Re(X e^{i w t})`).
fn fit_tone(v: &[f64], w: f64) -> Option<Complex<f64>> {
    let mut m = [[0.0f64; 3]; 3];
    let mut r = [0.0f64; 3];
    // The phasor e^{i w k} by recurrence, re-anchored exactly every 256
    // samples (drift stays at rounding level, with a sin_cos per 256).
    let step = Complex::new(w.cos(), w.sin());
    let mut ph = Complex::new(1.0, 0.0);
    for (k, &s) in v.iter().enumerate() {
        if k % 256 == 0 {
            let (sn, cs) = (w * k as f64).sin_cos();
            ph = Complex::new(cs, sn);
        }
        let (cs, sn) = (ph.re, ph.im);
        ph *= step;
        let b = [1.0, cs, sn];
        for i in 0..3 {
            r[i] += b[i] * s;
            for j in 0..3 {
                m[i][j] += b[i] * b[j];
            }
        }
    }
    // Gaussian elimination with partial pivoting on the 3x3 normal matrix.
    for c in 0..3 {
        let p = (c..3).max_by(|&i, &j| m[i][c].abs().total_cmp(&m[j][c].abs()))?;
        m.swap(c, p);
        r.swap(c, p);
        if !(m[c][c].abs() > 1e-12 * (m[0][0].abs() + 1.0)) {
            return None;
        }
        for i in c + 1..3 {
            let f = m[i][c] / m[c][c];
            for j in c..3 {
                m[i][j] -= f * m[c][j];
            }
            r[i] -= f * r[c];
        }
    }
    let mut s = [0.0f64; 3];
    for i in (0..3).rev() {
        let acc: f64 = (i + 1..3).map(|j| m[i][j] * s[j]).sum();
        s[i] = (r[i] - acc) / m[i][i];
    }
    Some(Complex::new(s[1], -s[2]))
}

/// Orbit filtered at `f` Hz by a least-squares sinusoid fit to each probe
/// (mean fitted too; no need for whole cycles, although leakage from other
/// components is smallest over whole cycles). Needs `0 < f < fs/2` and at
/// least 3 samples.
pub fn filtered_orbit(
    x: &[f64],
    y: &[f64],
    fs: f64,
    f: f64,
) -> Result<FilteredOrbit, AnalysisError> {
    check_xy(x, y, 3)?;
    if !(fs > 0.0 && f > 0.0 && f < 0.5 * fs) {
        return invalid(format!("need 0 < f < fs/2, got f = {f}, fs = {fs}"));
    }
    let w = 2.0 * PI * f / fs;
    let bad = || AnalysisError::Invalid("tone fit is singular (record too short for f)".into());
    let cx = fit_tone(x, w).ok_or_else(bad)?;
    let cy = fit_tone(y, w).ok_or_else(bad)?;
    let i = Complex::new(0.0, 1.0);
    let xf = 0.5 * (cx + i * cy);
    let xb = 0.5 * (cx.conj() + i * cy.conj());
    let (a, b) = (xf.norm(), xb.norm());
    let major = a + b;
    let whirl = if (a - b).abs() <= 1e-9 * major {
        Whirl::Linear
    } else if a > b {
        Whirl::Forward
    } else {
        Whirl::Backward
    };
    Ok(FilteredOrbit {
        x_amplitude: cx.norm(),
        x_phase_deg: cx.arg().to_degrees(),
        y_amplitude: cy.norm(),
        y_phase_deg: cy.arg().to_degrees(),
        forward: a,
        backward: b,
        semi_major: major,
        semi_minor: (a - b).abs(),
        inclination_deg: wrap_axis(0.5 * (xf.arg() + xb.arg()).to_degrees()),
        ratio: if major > 0.0 {
            (a - b).abs() / major
        } else {
            f64::NAN
        },
        whirl,
    })
}

/// Full (two-sided) spectrum of an orbit.
#[derive(Debug, Clone, PartialEq)]
pub struct FullSpectrum {
    /// `k fs / N`, `k = 0 ..= N/2`.
    pub freqs: Vec<f64>,
    /// Radius of the forward-whirling circle at each frequency.
    pub forward: Vec<f64>,
    /// Radius of the reverse-whirling circle (0 at DC and at Nyquist, which
    /// are reported in `forward`).
    pub reverse: Vec<f64>,
}

/// Full spectrum: FFT of `w (z - mean z)` with `z = x + i y`, scaled by
/// `1 / sum(w)`. Bin `+k` is forward whirl, bin `N-k` (negative frequency)
/// reverse, each the radius of that circle (not doubled), so on-bin
/// `forward + reverse` is the filtered ellipse's semi-major axis and a line
/// orbit `x = a cos` reads `a/2` in both. Needs at least 2 samples.
pub fn full_spectrum(
    x: &[f64],
    y: &[f64],
    fs: f64,
    window: Window,
) -> Result<FullSpectrum, AnalysisError> {
    check_xy(x, y, 2)?;
    if !(fs > 0.0) {
        return invalid("sampling rate must be positive");
    }
    let n = x.len();
    let mx = x.iter().sum::<f64>() / n as f64;
    let my = y.iter().sum::<f64>() / n as f64;
    let win = window.periodic(n);
    let s: f64 = win.iter().sum();
    let mut buf: Vec<Complex<f64>> = x
        .iter()
        .zip(y)
        .zip(&win)
        .map(|((a, b), w)| Complex::new((a - mx) * w, (b - my) * w))
        .collect();
    plan(n).process(&mut buf);
    let half = n / 2;
    let forward = (0..=half).map(|k| buf[k].norm() / s).collect();
    let reverse = (0..=half)
        .map(|k| {
            if k == 0 || 2 * k == n {
                0.0
            } else {
                buf[n - k].norm() / s
            }
        })
        .collect();
    Ok(FullSpectrum {
        freqs: (0..=half).map(|k| k as f64 * fs / n as f64).collect(),
        forward,
        reverse,
    })
}
