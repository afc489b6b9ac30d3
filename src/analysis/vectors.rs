//! Filtered vectors: amplitude and phase of a shaft's integer orders (1X,
//! 2X, ...) against that shaft's keyphasor, block by block of revolutions,
//! and the critical speeds a run-up's or coast-down's Bode plot shows.
//!
//! **Phase convention** (Bently Nevada / API 670 practice): the phase of
//! order `n` is the *phase lag* from the keyphasor event to the next
//! positive peak of the order's filtered signal, in degrees of that
//! order's cycle, in `[0, 360)`. A signal `x(theta) = A cos(n theta - phi)`,
//! with `theta` the shaft angle since the keyphasor event, has amplitude
//! `A` (0-pk) and phase lag `phi`. The lag grows by about 180 degrees
//! through a resonance of forward whirl.
//!
//! **Method.** Each channel is resampled to `samples_per_rev` points per
//! revolution between consecutive keyphasor events
//! ([`super::synchronous::order_track`]: the angle taken as linear in time
//! within a revolution). A block of `block_revs` consecutive revolutions is
//! windowed (periodic 4-term Blackman-Harris by default) and bin
//! `n block_revs` of its DFT, scaled by `2 / sum(w)`, is `A e^{-i phi}`.
//! On a dual-rotor machine one shaft's revolution is no period of the
//! other's lines: the other shaft's order `m` at a speed ratio `r` lies
//! `|m r - n| block_revs` bins from order `n`. Blackman-Harris puts every
//! line 4 or more bins away at least 92 dB down, so [`block_revs_for`]
//! makes the block long enough for `|r - 1| block_revs >= 4.5` (12
//! revolutions at least; 16 for the paper's 9/7 in the inner shaft's
//! orders, 21 for 7/9 in the outer's; at most [`MAX_BLOCK_REVS`], so a
//! ratio within 0.07 of 1 is not separated).
//!
//! **Delay.** A channel whose samples lag the physical motion by `delay`
//! seconds (anti-alias filter group delay) shows an extra lag of
//! `n Omega delay`; [`filtered_vectors`] removes it at each block's speed.

use super::{AnalysisError, invalid};
use std::f64::consts::PI;

/// Settings of [`filtered_vectors`].
#[derive(Debug, Clone, PartialEq)]
pub struct VectorOptions {
    /// Orders computed (default 1 and 2).
    pub orders: Vec<u32>,
    /// Revolutions per block (default 12).
    pub block_revs: usize,
    /// Revolutions from one block's start to the next (default 3: blocks
    /// overlap by three quarters).
    pub hop_revs: usize,
    /// Resampled points per revolution (default 128).
    pub samples_per_rev: usize,
    /// Window of a block (default 4-term Blackman-Harris).
    pub window: super::Window,
}

/// Longest block [`block_revs_for`] asks for, revolutions.
pub const MAX_BLOCK_REVS: usize = 64;

/// Revolutions per block that keep the other shafts' 1X lines (speed
/// `ratios` to this shaft) 4.5 bins or more from this shaft's orders under
/// the Blackman-Harris window: `max(12, ceil(4.5 / |r - 1|))`, at most
/// [`MAX_BLOCK_REVS`]. With the second boolean `false` when some ratio is
/// too close to 1 for that.
pub fn block_revs_for(ratios: &[f64]) -> (usize, bool) {
    let mut b = 12usize;
    let mut separated = true;
    for &r in ratios.iter().filter(|r| r.is_finite() && **r > 0.0) {
        let need = (4.5 / (r - 1.0).abs()).ceil();
        if need > MAX_BLOCK_REVS as f64 {
            separated = false;
            b = MAX_BLOCK_REVS;
        } else {
            b = b.max(need as usize);
        }
    }
    (b, separated)
}

impl Default for VectorOptions {
    fn default() -> Self {
        VectorOptions {
            orders: vec![1, 2],
            block_revs: 12,
            hop_revs: 3,
            samples_per_rev: 128,
            window: super::Window::BlackmanHarris,
        }
    }
}

/// One filtered vector.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct VectorPoint {
    /// Middle of the block, s (the keyphasor clock).
    pub time: f64,
    /// Mean shaft speed over the block, rpm.
    pub rpm: f64,
    /// 0-pk amplitude of the order, signal units.
    pub amplitude: f64,
    /// Phase lag, deg in `[0, 360)` (module doc).
    pub phase_deg: f64,
}

impl VectorPoint {
    /// The vector as a complex number `A e^{-i phi}`: (re, im).
    pub fn complex(&self) -> (f64, f64) {
        let a = -self.phase_deg.to_radians();
        (self.amplitude * a.cos(), self.amplitude * a.sin())
    }
}

/// Amplitude and phase lag (deg, `[0, 360)`) of the complex `A e^{-i phi}`.
pub fn polar(re: f64, im: f64) -> (f64, f64) {
    (re.hypot(im), wrap_deg((-im.atan2(re)).to_degrees()))
}

/// Whether `n` points over `lo..=hi` rpm are a speed sweep (run-up or
/// coast-down): 5 points or more over 10 % of speed or more.
pub fn is_speed_sweep(lo: f64, hi: f64, n: usize) -> bool {
    n >= 5 && hi >= 1.1 * lo
}

/// The vectors of one order.
#[derive(Debug, Clone, PartialEq)]
pub struct OrderVectors {
    pub order: u32,
    pub points: Vec<VectorPoint>,
}

/// Wraps degrees to `[0, 360)`.
pub fn wrap_deg(d: f64) -> f64 {
    let w = d.rem_euclid(360.0);
    if w >= 360.0 { 0.0 } else { w }
}

/// Filtered vectors of `values` (sampled at `fs`, first sample at `t0`, in
/// the keyphasor's clock) for the revolutions between consecutive
/// `keyphasor` times (s, increasing), with the channel's `delay` (s)
/// removed. A block is left out when a revolution in it lasts more than 1.5
/// times another (a missed or doubled keyphasor event).
pub fn filtered_vectors(
    values: &[f64],
    fs: f64,
    t0: f64,
    keyphasor: &[f64],
    delay: f64,
    o: &VectorOptions,
) -> Result<Vec<OrderVectors>, AnalysisError> {
    if o.block_revs < 2 || o.hop_revs == 0 {
        return invalid("block_revs must be at least 2 and hop_revs at least 1");
    }
    if !delay.is_finite() {
        return invalid("delay must be finite");
    }
    let s = o.samples_per_rev;
    if let Some(&n) = o.orders.iter().find(|&&n| n == 0 || 2 * n as usize >= s) {
        return invalid(format!(
            "order {n}: orders must be >= 1 and below samples_per_rev / 2 = {}",
            s / 2
        ));
    }
    let revs = super::synchronous::order_track_indexed(values, fs, t0, keyphasor, s)?;
    let len = s * o.block_revs;
    let w = o.window.periodic(len);
    let wsum: f64 = w.iter().sum();
    // e^{-i n theta_j} per order, theta_j = 2 pi j / s
    let rot: Vec<Vec<(f64, f64)>> = o
        .orders
        .iter()
        .map(|&n| {
            (0..s)
                .map(|j| {
                    let (sn, cs) = (-2.0 * PI * (n as usize * j) as f64 / s as f64).sin_cos();
                    (cs, sn)
                })
                .collect()
        })
        .collect();
    let mut out: Vec<OrderVectors> = o
        .orders
        .iter()
        .map(|&order| OrderVectors {
            order,
            points: Vec::new(),
        })
        .collect();
    let mut start = 0;
    while start + o.block_revs <= revs.len() {
        let block = &revs[start..start + o.block_revs];
        let (k0, k1) = (block[0].0, block[o.block_revs - 1].0);
        start += o.hop_revs;
        // consecutive revolutions only, none lasting 1.5 times another
        if k1 - k0 != o.block_revs - 1 {
            continue;
        }
        let periods = block.iter().map(|(k, _)| keyphasor[k + 1] - keyphasor[*k]);
        let (lo, hi) = periods.fold((f64::INFINITY, 0.0f64), |(l, h), p| (l.min(p), h.max(p)));
        if hi > 1.5 * lo {
            continue;
        }
        let (ta, tb) = (keyphasor[k0], keyphasor[k1 + 1]);
        let rpm = 60.0 * o.block_revs as f64 / (tb - ta);
        let omega = 2.0 * PI * rpm / 60.0;
        for (ov, r) in out.iter_mut().zip(&rot) {
            let (mut re, mut im) = (0.0, 0.0);
            for (b, (_, row)) in block.iter().enumerate() {
                for (j, (x, &(c, sn))) in row.iter().zip(r).enumerate() {
                    let wx = w[b * s + j] * x;
                    re += wx * c;
                    im += wx * sn;
                }
            }
            let (amplitude, lag) = polar(2.0 * re / wsum, 2.0 * im / wsum);
            ov.points.push(VectorPoint {
                time: 0.5 * (ta + tb),
                rpm,
                amplitude,
                phase_deg: wrap_deg(lag - (ov.order as f64 * omega * delay).to_degrees()),
            });
        }
    }
    Ok(out)
}

/// The complex mean of `points` as (amplitude, phase lag in deg) and the
/// RMS distance of the points from it relative to the mean's amplitude
/// (the scatter of a steady vector; 0 for one point).
pub fn mean_vector(points: &[VectorPoint]) -> Option<(f64, f64, f64)> {
    if points.is_empty() {
        return None;
    }
    let n = points.len() as f64;
    let (mr, mi) = points
        .iter()
        .map(VectorPoint::complex)
        .fold((0.0, 0.0), |(a, b), (r, i)| (a + r / n, b + i / n));
    let (amp, phase) = polar(mr, mi);
    let ss: f64 = points
        .iter()
        .map(VectorPoint::complex)
        .map(|(r, i)| (r - mr).powi(2) + (i - mi).powi(2))
        .sum();
    let scatter = if amp > 0.0 {
        (ss / n).sqrt() / amp
    } else {
        0.0
    };
    Some((amp, phase, scatter))
}

/// Slow-roll compensation: the complex mean of the `points` whose speed is
/// within `[lo, hi]` rpm (the runout, electrical and mechanical, that the
/// probe sees when the rotor turns too slowly to respond dynamically) is
/// subtracted from every point. Returns the compensated points and the
/// subtracted vector as (amplitude, phase lag deg, blocks averaged), or
/// `None` when no point lies in the range.
pub fn slow_roll_compensate(
    points: &[VectorPoint],
    lo: f64,
    hi: f64,
) -> Option<(Vec<VectorPoint>, (f64, f64, usize))> {
    let inside: Vec<VectorPoint> = points
        .iter()
        .copied()
        .filter(|p| p.rpm >= lo && p.rpm <= hi)
        .collect();
    let (a, ph, _) = mean_vector(&inside)?;
    let sr = VectorPoint {
        amplitude: a,
        phase_deg: ph,
        ..inside[0]
    }
    .complex();
    let out = points
        .iter()
        .map(|p| {
            let q = p.complex();
            let (amplitude, phase_deg) = polar(q.0 - sr.0, q.1 - sr.1);
            VectorPoint {
                amplitude,
                phase_deg,
                ..*p
            }
        })
        .collect();
    Some((out, (a, ph, inside.len())))
}

/// A resonance seen in one channel's Bode plot.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct BodeCritical {
    /// Speed at the amplitude peak, rpm (parabola through the three points
    /// around the largest one).
    pub rpm: f64,
    /// Peak amplitude, signal units 0-pk.
    pub amplitude: f64,
    /// Half-power speeds (amplitude `peak / sqrt 2`, interpolated), rpm.
    pub half_power_rpm: [f64; 2],
    /// Phase-lag change between the half-power speeds, deg (unwrapped;
    /// 90 for a single-degree-of-freedom resonance).
    pub phase_change_deg: f64,
    /// Amplification factor `rpm / (N2 - N1)` (API 684 half-power method).
    pub amplification_factor: f64,
}

/// Fewest degrees of phase change across the half-power band for a peak to
/// count as a resonance: half of a single mode's 90, leaving room for a
/// neighbouring mode, runout and noise; a peak made by beating or by an
/// amplitude-only artefact changes phase far less.
pub const MIN_PHASE_CHANGE_DEG: f64 = 45.0;

/// Fewest noise standard deviations a resonance peak reaches. The noise
/// `sigma` of one vector component is estimated as the median of
/// `|z_i - z_{i+lag}| / sqrt 2` over blocks `lag` apart (independent
/// blocks; the response itself changes slowly between them away from a
/// resonance, so the median sees the noise). Noise alone exceeds `8 sigma`
/// in amplitude with probability `exp(-32)`.
pub const MIN_PEAK_OVER_NOISE: f64 = 8.0;

/// Smallest amplification factor of a critical speed (API 684: below 2.5
/// the response is critically damped).
pub const MIN_AMPLIFICATION_FACTOR: f64 = 2.5;

/// Resonances in a Bode plot (`points` in time order of a run-up or a
/// coast-down): every local amplitude maximum with half-power points on
/// both sides (the amplitude falls below `peak / sqrt 2` before it rises
/// above the peak), at least 3 blocks within that band (a resolved peak),
/// at least [`MIN_PHASE_CHANGE_DEG`] of phase change across it, a peak of
/// [`MIN_PEAK_OVER_NOISE`] times the noise and an amplification factor of
/// [`MIN_AMPLIFICATION_FACTOR`]. `lag`: blocks from one block to the next
/// that shares no revolution with it (`ceil(block_revs / hop_revs)`).
/// Points are sorted by speed first; an empty list when the speed spans
/// less than 10 %.
///
/// A run-up moves the peak above the steady-state critical speed and
/// lowers it, the more the faster the run-up (dimensionless rate
/// `alpha / omega_n^2`, `alpha` the angular acceleration; about 3 % at
/// 6.6e-4 on the reference rig): compare with a prediction only for slow
/// ramps, or average a run-up with a coast-down.
pub fn bode_criticals(points: &[VectorPoint], lag: usize) -> Vec<BodeCritical> {
    let lag = lag.max(1);
    let mut diffs: Vec<f64> = points
        .iter()
        .zip(points.iter().skip(lag))
        .map(|(a, b)| {
            let (za, zb) = (a.complex(), b.complex());
            (za.0 - zb.0).hypot(za.1 - zb.1) / 2f64.sqrt()
        })
        .filter(|d| d.is_finite())
        .collect();
    diffs.sort_by(f64::total_cmp);
    let sigma = diffs.get(diffs.len() / 2).copied().unwrap_or(0.0);
    let mut p: Vec<VectorPoint> = points
        .iter()
        .copied()
        .filter(|q| q.rpm.is_finite() && q.amplitude.is_finite())
        .collect();
    p.sort_by(|a, b| a.rpm.total_cmp(&b.rpm));
    let n = p.len();
    if n == 0 || !is_speed_sweep(p[0].rpm, p[n - 1].rpm, n) {
        return Vec::new();
    }
    // phase unwrapped along speed
    let mut ph = vec![p[0].phase_deg; n];
    for i in 1..n {
        let mut d = p[i].phase_deg - p[i - 1].phase_deg;
        d -= 360.0 * (d / 360.0).round();
        ph[i] = ph[i - 1] + d;
    }
    let mut out = Vec::new();
    for i in 1..n - 1 {
        let a = p[i].amplitude;
        if !(a > p[i - 1].amplitude && a >= p[i + 1].amplitude) || a < MIN_PEAK_OVER_NOISE * sigma {
            continue;
        }
        let half = a / 2f64.sqrt();
        let side = |dir: isize| -> Option<(f64, f64)> {
            let mut j = i as isize;
            loop {
                let k = j + dir;
                if k < 0 || k >= n as isize {
                    return None;
                }
                let (pj, pk) = (&p[j as usize], &p[k as usize]);
                if pk.amplitude > a {
                    return None;
                }
                if pk.amplitude <= half {
                    let u = (pj.amplitude - half) / (pj.amplitude - pk.amplitude);
                    let rpm = pj.rpm + u * (pk.rpm - pj.rpm);
                    let phase = ph[j as usize] + u * (ph[k as usize] - ph[j as usize]);
                    return Some((rpm, phase));
                }
                j = k;
            }
        };
        let (Some((n1, p1)), Some((n2, p2))) = (side(-1), side(1)) else {
            continue;
        };
        let inside = p.iter().filter(|q| q.rpm >= n1 && q.rpm <= n2).count();
        let change = p2 - p1;
        if change.abs() < MIN_PHASE_CHANGE_DEG || inside < 3 {
            continue;
        }
        let rpm = parabola_peak(
            (p[i - 1].rpm, p[i - 1].amplitude),
            (p[i].rpm, a),
            (p[i + 1].rpm, p[i + 1].amplitude),
        );
        if rpm / (n2 - n1) < MIN_AMPLIFICATION_FACTOR {
            continue;
        }
        out.push(BodeCritical {
            rpm,
            amplitude: a,
            half_power_rpm: [n1, n2],
            phase_change_deg: change,
            amplification_factor: rpm / (n2 - n1),
        });
    }
    out
}

/// Abscissa of the vertex of the parabola through three points (the middle
/// one the largest), clamped to the outer two.
fn parabola_peak(a: (f64, f64), b: (f64, f64), c: (f64, f64)) -> f64 {
    let d1 = (b.1 - a.1) / (b.0 - a.0);
    let d2 = (c.1 - b.1) / (c.0 - b.0);
    let curv = (d2 - d1) / (c.0 - a.0);
    if !(curv < 0.0) || !curv.is_finite() {
        return b.0;
    }
    // y' = d1 + curv (2 x - a - b) = 0
    let x = 0.5 * (a.0 + b.0) - d1 / (2.0 * curv);
    x.clamp(a.0, c.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Keyphasor times of a shaft whose speed ramps linearly from `f0` to
    /// `f1` Hz over `t1` s: angle `2 pi (f0 t + (f1 - f0) t^2 / (2 t1))`,
    /// event `k` at angle `2 pi k`.
    fn ramp_kp(f0: f64, f1: f64, t1: f64) -> Vec<f64> {
        let a = (f1 - f0) / (2.0 * t1);
        let revs = (f0 * t1 + a * t1 * t1).floor() as usize;
        (0..=revs)
            .map(|k| {
                let k = k as f64;
                if a == 0.0 {
                    k / f0
                } else {
                    (-f0 + (f0 * f0 + 4.0 * a * k).sqrt()) / (2.0 * a)
                }
            })
            .collect()
    }

    #[test]
    fn recovers_amplitude_and_lag_on_a_ramp_beside_another_shaft() {
        let (fs, t1) = (10_240.0, 6.0);
        let (f0, f1) = (20.0, 60.0);
        let a = (f1 - f0) / (2.0 * t1);
        let kp = ramp_kp(f0, f1, t1);
        // 1X 3 at 40 deg lag, 2X 0.5 at 300 deg, and a second shaft at
        // 9/7 of the speed with a larger 1X
        let x: Vec<f64> = (0..(fs * t1) as usize)
            .map(|i| {
                let t = i as f64 / fs;
                let th = 2.0 * PI * (f0 * t + a * t * t);
                3.0 * (th - 40f64.to_radians()).cos()
                    + 0.5 * (2.0 * th - 300f64.to_radians()).cos()
                    + 5.0 * (th * 9.0 / 7.0 + 1.0).cos()
            })
            .collect();
        let (block_revs, separated) = block_revs_for(&[9.0 / 7.0]);
        assert_eq!((block_revs, separated), (16, true));
        let o = VectorOptions {
            block_revs,
            ..VectorOptions::default()
        };
        let v = filtered_vectors(&x, fs, 0.0, &kp, 0.0, &o).expect("ok");
        assert_eq!(v.len(), 2);
        assert!(v[0].points.len() > 40, "{}", v[0].points.len());
        // the other shaft's line, 5/3 of the measured one, >= 92 dB down
        // (what is left is the speed change within a revolution)
        let (mut ea, mut ep) = (0.0f64, 0.0f64);
        for p in &v[0].points {
            ea = ea.max((p.amplitude / 3.0 - 1.0).abs());
            ep = ep.max((wrap_deg(p.phase_deg - 40.0 + 180.0) - 180.0).abs());
        }
        assert!(ea < 2e-3 && ep < 0.6, "1X: {ea} {ep} deg");
        let (mut ea, mut ep) = (0.0f64, 0.0f64);
        for p in &v[1].points {
            ea = ea.max((p.amplitude / 0.5 - 1.0).abs());
            ep = ep.max((wrap_deg(p.phase_deg - 300.0 + 180.0) - 180.0).abs());
        }
        // 2X is more sensitive to the angle taken as linear within a
        // revolution on this fast ramp (40 Hz in 6 s)
        assert!(ea < 0.02 && ep < 1.5, "2X: {ea} {ep} deg");
        // the speed of each block is the ramp's at its middle
        for p in &v[0].points {
            let want = 60.0 * (f0 + 2.0 * a * p.time);
            assert!((p.rpm / want - 1.0).abs() < 2e-3, "{p:?} vs {want}");
        }
    }

    #[test]
    fn a_stated_delay_is_removed_at_the_blocks_speed() {
        let (fs, f) = (5000.0, 25.0);
        let kp: Vec<f64> = (0..100).map(|k| k as f64 / f).collect();
        let delay = 1e-3; // 9 deg of 1X at 25 Hz
        let x: Vec<f64> = (0..(fs * 4.0) as usize)
            .map(|i| (2.0 * PI * f * (i as f64 / fs - delay) - 0.5).cos())
            .collect();
        let o = VectorOptions::default();
        let raw = filtered_vectors(&x, fs, 0.0, &kp, 0.0, &o).expect("ok");
        let fixed = filtered_vectors(&x, fs, 0.0, &kp, delay, &o).expect("ok");
        let want = 0.5f64.to_degrees();
        assert!((raw[0].points[0].phase_deg - want - 9.0).abs() < 0.05);
        assert!((fixed[0].points[0].phase_deg - want).abs() < 0.05);
    }

    #[test]
    fn bode_critical_of_a_single_mode_run_up() {
        // SDOF unbalance response: A = r^2 / sqrt((1 - r^2)^2 + (2 z r)^2),
        // lag atan2(2 z r, 1 - r^2); peak at r = 1 / sqrt(1 - 2 z^2)
        let (nc, z) = (2650.0, 0.05);
        let pts: Vec<VectorPoint> = (0..200)
            .map(|i| {
                let rpm = 1000.0 + 15.0 * i as f64;
                let r = rpm / nc;
                VectorPoint {
                    time: i as f64,
                    rpm,
                    amplitude: r * r / ((1.0 - r * r).powi(2) + (2.0 * z * r).powi(2)).sqrt(),
                    phase_deg: (2.0 * z * r).atan2(1.0 - r * r).to_degrees(),
                }
            })
            .collect();
        let c = bode_criticals(&pts, 4);
        assert_eq!(c.len(), 1, "{c:?}");
        let want = nc / (1.0 - 2.0 * z * z).sqrt();
        assert!((c[0].rpm / want - 1.0).abs() < 1e-3, "{:?} vs {want}", c[0]);
        // half-power: AF about 1 / (2 z), phase change about 90 deg
        assert!(
            (c[0].amplification_factor * 2.0 * z - 1.0).abs() < 0.05,
            "{c:?}"
        );
        assert!((c[0].phase_change_deg - 90.0).abs() < 6.0, "{c:?}");
        // an amplitude bump without the phase change is no critical
        let flat: Vec<VectorPoint> = pts
            .iter()
            .map(|p| VectorPoint {
                phase_deg: 10.0,
                ..*p
            })
            .collect();
        assert!(bode_criticals(&flat, 4).is_empty());
        // nor is the largest of a series of noise vectors
        let mut seed = 7u64;
        let mut uniform = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let noise: Vec<VectorPoint> = pts
            .iter()
            .map(|p| {
                let (u, v) = (uniform().max(1e-300), uniform());
                let r = (-2.0 * u.ln()).sqrt();
                VectorPoint {
                    amplitude: r,
                    phase_deg: 360.0 * v,
                    ..*p
                }
            })
            .collect();
        assert!(bode_criticals(&noise, 1).is_empty());
    }

    #[test]
    fn slow_roll_compensation_removes_a_constant_runout_vector() {
        let (nc, z) = (2650.0, 0.05);
        let sdof = |rpm: f64| {
            let r = rpm / nc;
            let a = r * r / ((1.0 - r * r).powi(2) + (2.0 * z * r).powi(2)).sqrt();
            (a, (2.0 * z * r).atan2(1.0 - r * r).to_degrees())
        };
        // runout 0.3 at 200 deg lag, constant with speed
        let run = (
            0.3 * (-200f64).to_radians().cos(),
            0.3 * (-200f64).to_radians().sin(),
        );
        let pts: Vec<VectorPoint> = (0..200)
            .map(|i| {
                let rpm = 300.0 + 15.0 * i as f64;
                let (a, d) = sdof(rpm);
                let (re, im) = (
                    a * (-d).to_radians().cos() + run.0,
                    a * (-d).to_radians().sin() + run.1,
                );
                VectorPoint {
                    time: i as f64,
                    rpm,
                    amplitude: re.hypot(im),
                    phase_deg: wrap_deg((-im.atan2(re)).to_degrees()),
                }
            })
            .collect();
        let (c, (a, ph, n)) = slow_roll_compensate(&pts, 300.0, 500.0).expect("points in range");
        assert_eq!(n, 14);
        // the slow-roll vector is the runout plus the (small, r^2) response
        // there, which the compensation then takes off every point too
        let cz = |rpm: f64| {
            let (a, d) = sdof(rpm);
            (a * (-d).to_radians().cos(), a * (-d).to_radians().sin())
        };
        let m = pts[..14]
            .iter()
            .map(|p| cz(p.rpm))
            .fold((0.0, 0.0), |s, z| (s.0 + z.0 / 14.0, s.1 + z.1 / 14.0));
        let sr = (run.0 + m.0, run.1 + m.1);
        assert!((a - sr.0.hypot(sr.1)).abs() < 1e-12, "{a}");
        assert!(
            (ph - wrap_deg((-sr.1.atan2(sr.0)).to_degrees())).abs() < 1e-9,
            "{ph}"
        );
        assert!(
            (a - 0.3).abs() < 0.03 && (ph - 200.0).abs() < 2.0,
            "{a} {ph}"
        );
        for (p, q) in c.iter().zip(&pts) {
            let z = cz(q.rpm);
            let want = (z.0 - m.0).hypot(z.1 - m.1);
            assert!(
                (p.amplitude - want).abs() < 1e-9,
                "{} {} vs {want}",
                p.rpm,
                p.amplitude
            );
        }
        // at the critical the compensated amplitude is the response's within
        // the slow-roll response (2 %)
        let k = pts
            .iter()
            .position(|p| p.rpm >= 2650.0)
            .expect("passes 2650");
        assert!((c[k].amplitude / sdof(pts[k].rpm).0 - 1.0).abs() < 0.03);
        assert!(slow_roll_compensate(&pts, 10.0, 20.0).is_none());
    }

    #[test]
    fn rejects_bad_settings() {
        let x = vec![0.0; 1000];
        let kp: Vec<f64> = (0..10).map(|k| k as f64 * 0.01).collect();
        let mut o = VectorOptions {
            orders: vec![64],
            ..VectorOptions::default()
        };
        assert!(filtered_vectors(&x, 1000.0, 0.0, &kp, 0.0, &o).is_err());
        o.orders = vec![1];
        o.block_revs = 1;
        assert!(filtered_vectors(&x, 1000.0, 0.0, &kp, 0.0, &o).is_err());
    }

    #[test]
    fn mean_vector_averages_complex_values() {
        let p = |a: f64, d: f64| VectorPoint {
            time: 0.0,
            rpm: 1.0,
            amplitude: a,
            phase_deg: d,
        };
        let (a, d, s) = mean_vector(&[p(1.0, 350.0), p(1.0, 10.0)]).expect("two");
        assert!((a - 10f64.to_radians().cos()).abs() < 1e-12);
        assert!(d.abs() < 1e-9 || (d - 360.0).abs() < 1e-9, "{d}");
        assert!((s - 10f64.to_radians().tan()).abs() < 1e-9, "{s}");
    }
}
