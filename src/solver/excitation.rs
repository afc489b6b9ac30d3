//! Shaft speed profiles and the unbalance forces they drive.

use crate::config::RunConfig;
use crate::model::Model;
use std::f64::consts::PI;

/// Speed history of one shaft: a constant speed changed by linear ramps.
#[derive(Clone, Debug)]
pub struct ShaftSpeed {
    /// Speed before the first ramp, rad/s.
    pub omega0: f64,
    /// Ramps as (start s, end s, final speed rad/s), sorted by start.
    pub ramps: Vec<(f64, f64, f64)>,
}

impl ShaftSpeed {
    /// Constant speed in rpm.
    pub fn constant_rpm(rpm: f64) -> Self {
        Self {
            omega0: rpm * 2.0 * PI / 60.0,
            ramps: Vec::new(),
        }
    }

    /// (speed rad/s, acceleration rad/s^2, angle rad) at time `t` (angle 0
    /// at t = 0; negative times run the first segment backward).
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        let mut w = self.omega0;
        let mut angle = 0.0;
        let mut t_prev = 0.0f64.min(t);
        if t < 0.0 {
            return (w, 0.0, w * t);
        }
        for &(s, e, w1) in &self.ramps {
            if t <= s {
                break;
            }
            angle += w * (s - t_prev);
            let alpha = (w1 - w) / (e - s);
            if t < e {
                let tau = t - s;
                return (
                    w + alpha * tau,
                    alpha,
                    angle + w * tau + 0.5 * alpha * tau * tau,
                );
            }
            angle += 0.5 * (w + w1) * (e - s);
            w = w1;
            t_prev = e;
        }
        (w, 0.0, angle + w * (t - t_prev))
    }

    /// Whether the speed ever changes.
    pub fn is_constant(&self) -> bool {
        self.ramps.iter().all(|&(_, _, w1)| w1 == self.omega0)
    }
}

/// Speeds of every shaft of a model.
#[derive(Clone, Debug)]
pub struct SpeedProfile {
    /// One entry per shaft, in model order.
    pub shafts: Vec<ShaftSpeed>,
}

impl SpeedProfile {
    /// From a run config (validated: every shaft has a speed).
    pub fn from_run(run: &RunConfig, model: &Model) -> Self {
        let shafts = model
            .shafts
            .iter()
            .map(|name| {
                let rpm = run.speeds.get(name).copied().unwrap_or(0.0);
                let mut s = ShaftSpeed::constant_rpm(rpm);
                let mut ramps: Vec<_> = run
                    .speed_ramps
                    .iter()
                    .filter(|r| &r.shaft == name)
                    .map(|r| (r.start, r.end, r.to_rpm * 2.0 * PI / 60.0))
                    .collect();
                ramps.sort_by(|a, b| a.0.total_cmp(&b.0));
                s.ramps = ramps;
                s
            })
            .collect();
        Self { shafts }
    }

    /// Constant speeds in rpm, one per shaft.
    pub fn constant(rpm: &[f64]) -> Self {
        Self {
            shafts: rpm.iter().map(|&r| ShaftSpeed::constant_rpm(r)).collect(),
        }
    }

    /// Speeds at time t, rad/s.
    pub fn omegas(&self, t: f64) -> Vec<f64> {
        self.shafts.iter().map(|s| s.at(t).0).collect()
    }

    /// Whether every shaft turns at constant speed.
    pub fn is_constant(&self) -> bool {
        self.shafts.iter().all(ShaftSpeed::is_constant)
    }
}

/// Adds the unbalance forces at time `t` to `f`: for an unbalance `me` at
/// angle `phi` with speed `w` and acceleration `alpha`,
/// `F = me (w^2 cos phi + alpha sin phi, w^2 sin phi - alpha cos phi)`.
pub fn add_unbalance(model: &Model, speeds: &SpeedProfile, t: f64, f: &mut [f64]) {
    let mut cache: [(usize, (f64, f64, f64)); 4] = [(usize::MAX, (0.0, 0.0, 0.0)); 4];
    for u in &model.unbalances {
        let slot = u.shaft % 4;
        if cache[slot].0 != u.shaft {
            cache[slot] = (u.shaft, speeds.shafts[u.shaft].at(t));
        }
        let (w, alpha, ang) = cache[slot].1;
        let (s, c) = (u.phase + ang).sin_cos();
        f[u.dof] += u.me * (w * w * c + alpha * s);
        f[u.dof + 1] += u.me * (w * w * s - alpha * c);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_angle_is_integral_of_speed() {
        let s = ShaftSpeed {
            omega0: 10.0,
            ramps: vec![(1.0, 3.0, 30.0)],
        };
        let (w, a, ang) = s.at(2.0);
        assert!((w - 20.0).abs() < 1e-12 && (a - 10.0).abs() < 1e-12);
        assert!((ang - (10.0 + 10.0 + 5.0)).abs() < 1e-12);
        let (w, a, ang) = s.at(4.0);
        assert!((w - 30.0).abs() < 1e-12 && a == 0.0);
        assert!((ang - (10.0 + 40.0 + 30.0)).abs() < 1e-12);
    }
}
