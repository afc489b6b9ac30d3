//! Keyphasor events from a pulse train (a keyphasor notch or a
//! tachometer), the way simulated logs carry them: one event per
//! revolution at the pulse centre, with the speed over the revolution
//! ending there.
//!
//! A Schmitt trigger around the threshold (hysteresis a tenth of the
//! signal's range) finds the pulses; the leading and trailing edges are the
//! threshold crossings, interpolated between samples, and the pulse time is
//! their midpoint. Pulses are the minority state: a signal that sits high
//! and dips (a notch under an eddy-current probe) has low pulses.

/// Level statistics of a pulse channel, from a first pass over it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PulseLevels {
    pub min: f64,
    pub max: f64,
    /// Share of samples above the midpoint.
    pub above: f64,
}

impl PulseLevels {
    #[cfg(test)]
    fn of(min: f64, max: f64, above: f64) -> Self {
        PulseLevels { min, max, above }
    }
}

/// Streaming detector of one pulse channel.
pub(crate) struct PulseDetector {
    fs: f64,
    /// Signal multiplied by `sign` has high pulses.
    sign: f64,
    mid: f64,
    hyst: f64,
    ppr: u64,
    in_pulse: bool,
    armed: bool,
    prev: Option<(u64, f64)>,
    last_up: f64,
    last_down: f64,
    lead: f64,
    pulses: u64,
    last_mark: Option<f64>,
    revolutions: u64,
}

impl PulseDetector {
    pub(crate) fn new(fs: f64, levels: PulseLevels, threshold: Option<f64>, ppr: u32) -> Self {
        let high = levels.above < 0.5;
        let sign = if high { 1.0 } else { -1.0 };
        let mid = threshold.unwrap_or(0.5 * (levels.min + levels.max));
        PulseDetector {
            fs,
            sign,
            mid: sign * mid,
            hyst: 0.1 * (levels.max - levels.min),
            ppr: ppr.max(1) as u64,
            in_pulse: false,
            armed: false,
            prev: None,
            last_up: f64::NAN,
            last_down: f64::NAN,
            lead: f64::NAN,
            pulses: 0,
            last_mark: None,
            revolutions: 0,
        }
    }

    /// Feeds samples `first_index..`; returns (time s, revolution, rpm) of
    /// the revolutions completed.
    pub(crate) fn feed(&mut self, x: &[f64], first_index: u64) -> Vec<(f64, u64, f64)> {
        let mut out = Vec::new();
        if !(self.hyst > 0.0) {
            return out;
        }
        for (k, &v) in x.iter().enumerate() {
            let i = first_index + k as u64;
            let y = self.sign * v;
            if let Some((pi, py)) = self.prev
                && (py - self.mid) * (y - self.mid) <= 0.0
                && py != y
            {
                let t = (pi as f64 + (self.mid - py) / (y - py)) / self.fs;
                if y > py {
                    self.last_up = t;
                } else {
                    self.last_down = t;
                }
            }
            self.prev = Some((i, y));
            if !self.in_pulse && y < self.mid - self.hyst {
                // Out of any pulse: the next rise is a whole pulse.
                self.armed = true;
            }
            if !self.in_pulse && self.armed && y > self.mid + self.hyst {
                self.in_pulse = true;
                self.lead = self.last_up;
            } else if self.in_pulse && y < self.mid - self.hyst {
                self.in_pulse = false;
                let t = 0.5 * (self.lead + self.last_down);
                if t.is_finite() {
                    if self.pulses.is_multiple_of(self.ppr) {
                        if let Some(prev) = self.last_mark {
                            self.revolutions += 1;
                            out.push((t, self.revolutions, 60.0 / (t - prev)));
                        }
                        self.last_mark = Some(t);
                    }
                    self.pulses += 1;
                }
            }
        }
        out
    }

    /// Pulses found so far.
    pub(crate) fn pulses(&self) -> u64 {
        self.pulses
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth notch (Gaussian dip, sigma 2 % of a revolution, low pulses)
    /// at 25 rev/s sampled at 10 kHz, edges off the sample grid: events at
    /// the notch centres, 1500 rpm.
    #[test]
    fn import_pulses_notch_train() {
        let fs = 10_000.0;
        let f = 25.0;
        let x: Vec<f64> = (0..10_000)
            .map(|i| {
                let ph = (i as f64 / fs * f + 0.3013).fract();
                let d = ph - 0.05;
                let d = d - d.round();
                -2.0 * (-0.5 * (d / 0.02).powi(2)).exp()
            })
            .collect();
        let mut d = PulseDetector::new(fs, PulseLevels::of(-2.0, 0.0, 0.9), None, 1);
        let mut ev = d.feed(&x[..3333], 0);
        ev.extend(d.feed(&x[3333..], 3333));
        assert!(ev.len() >= 23, "{}", ev.len());
        for (t, _, rpm) in &ev {
            assert!((rpm - 1500.0).abs() < 1e-4 * 1500.0, "{rpm}");
            // centre of the notch: phase 0.05 of a revolution
            let ph = (t * f + 0.3013).fract();
            assert!((ph - 0.05).abs() < 1e-4, "{ph}");
        }
        // revolutions count from the first complete pulse
        assert_eq!(ev[0].1, 1);
    }
}
