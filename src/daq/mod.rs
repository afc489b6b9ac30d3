//! Virtual data acquisition: emulates a LabVIEW/DAQmx proximity-probe rig on
//! top of the simulator's state.
//!
//! Per analog channel, at every solver step: physical quantity (rotor
//! displacement along the probe, absolute or relative to a pedestal; pedestal
//! acceleration or velocity; a keyphasor notch or tachometer teeth) plus
//! runout -> sensor (sensitivity, gap voltage, saturation of the linear
//! range) + sensor noise -> AC or DC coupling -> anti-alias filter; then, at
//! the device's (offset, drifting, possibly multiplexed) sample clock, cubic
//! interpolation between solver steps -> device white and 1/f noise -> ADC
//! codes, handed out in blocks of `samples_per_read` like DAQmx Read.
//! Keyphasors also emit once-per-revolution events with the speed.
//! `docs/acquisition.md` states every convention and default.

mod bank;
mod build;
pub mod config;
pub mod filter;
pub mod noise;

pub use build::max_sample_rate;
pub use config::*;

use crate::linalg::dot;
use crate::solver::SpeedProfile;
use crate::solver::excitation::ShaftSpeed;
use bank::IirBank;
use filter::Biquad;
use noise::{Gauss, Pink};
use serde::Serialize;
use std::f64::consts::PI;

/// A configuration the model or the solver step cannot support; raised by
/// [`Acquisition::new`] before any simulation.
#[derive(Debug, thiserror::Error)]
pub enum DaqError {
    /// `key` (e.g. `daq.sensors[2].node`) is invalid; `message` names the
    /// sensor or device and says what was expected.
    #[error("{key}: {message}")]
    Invalid {
        /// Config key, e.g. `daq.devices[0].sample_rate`.
        key: String,
        /// What is wrong and what was expected.
        message: String,
    },
}

/// One block of samples of one channel (a DAQmx Read of one channel).
#[derive(Clone, Debug, Serialize)]
pub struct Block {
    /// Channel index (see [`Acquisition::channels`]).
    pub channel: usize,
    /// Time stamp of the first sample, s: `first_index / fs` on the device's
    /// own clock (the true instant includes the clock offset, drift and
    /// multiplex delay).
    pub t0: f64,
    /// Nominal sample interval `1 / fs`, s.
    pub dt: f64,
    /// Index of the first sample since the start of acquisition.
    pub first_index: u64,
    /// ADC codes; value = `offset + scale * code` in the channel's unit.
    pub codes: Vec<i32>,
    /// ADC input voltages before quantization, V (only with
    /// [`Acquisition::with_analog_monitor`], else empty).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub volts: Vec<f64>,
}

impl Block {
    /// The codes converted to the channel's engineering unit.
    pub fn values(&self, info: &ChannelInfo) -> Vec<f64> {
        self.codes
            .iter()
            .map(|&c| info.offset + info.scale * c as f64)
            .collect()
    }
}

/// A keyphasor event: the notch passing under the keyphasor probe.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct KeyphasorEvent {
    /// Shaft name.
    pub shaft: String,
    /// Keyphasor channel name.
    pub channel: String,
    /// Time the notch centre is under the probe, s, on the device's clock.
    pub t: f64,
    /// Events of this keyphasor before this one (0 for the first).
    pub revolution: u64,
    /// Mean speed over the revolution ending here, `60 / (t - t_prev)`, rpm.
    pub speed_rpm: f64,
}

/// Static description of one channel.
#[derive(Clone, Debug, Serialize)]
pub struct ChannelInfo {
    /// Channel (sensor) name.
    pub name: String,
    /// Device name.
    pub device: String,
    /// Sensor kind.
    pub kind: SensorKind,
    /// Rotor node, if any.
    pub node: Option<u32>,
    /// Pedestal (measured or reference), if any.
    pub pedestal: Option<String>,
    /// Shaft (runout, keyphasor, tachometer), if any.
    pub shaft: Option<String>,
    /// Direction in the XY plane, deg from +X toward +Y.
    pub angle_deg: f64,
    /// Proximity mount.
    pub mount: Option<Mount>,
    /// Sensitivity, V per engineering unit (tachometer: the pulse voltage).
    pub sensitivity: f64,
    /// Output at the set point (gap voltage), V.
    pub gap_voltage: f64,
    /// Engineering unit of `offset + scale * code`: `m`, `m/s^2`, `m/s`, `V`.
    pub unit: &'static str,
    /// ADC input range +-, V.
    pub input_range: f64,
    /// ADC bits.
    pub bits: u32,
    /// ADC step, V.
    pub lsb: f64,
    /// Sample rate, Hz.
    pub sample_rate: f64,
    /// Sampling instant of this channel after the device's scan start, s.
    pub sample_delay: f64,
    /// Coupling.
    pub coupling: Coupling,
    /// Conditioning and anti-alias filter, in words.
    pub filter: String,
    /// Group delay of coupling plus anti-alias filter at low frequency, s.
    pub filter_delay: f64,
    /// Engineering units per code.
    pub scale: f64,
    /// Engineering value of code 0.
    pub offset: f64,
    /// Samples per block.
    pub samples_per_read: usize,
}

/// Which state vector a channel reads.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Source {
    Displacement,
    Velocity,
    /// Mean acceleration over the step, `(v_k - v_(k-1)) / dt` of the
    /// projected velocity: impulsive velocity changes included.
    Acceleration,
    /// Keyphasor notch or tachometer teeth, from the shaft angle.
    Pulse,
}

/// An angular on/off pattern turning with a shaft: on for `on` rad of every
/// `period` rad of `phi + shift`.
#[derive(Clone, Copy, Debug)]
struct Pulse {
    period: f64,
    on: f64,
    shift: f64,
    /// Measurand while on (keyphasor: minus the notch depth, m; tachometer 1).
    level: f64,
}

impl Pulse {
    /// Integral of the on-indicator from 0 to x.
    fn cumulative(&self, x: f64) -> f64 {
        let k = (x / self.period).floor();
        k * self.on + (x - k * self.period).min(self.on)
    }

    /// Fraction of the step around angle `phi` (speed `w`) spent on: the
    /// pattern is box-averaged over the step so that edges do not jitter by
    /// a whole step.
    fn fraction(&self, phi: f64, w: f64, dt: f64) -> f64 {
        let x = phi + self.shift;
        let h = 0.5 * w.abs() * dt;
        if h > 1e-12 {
            (self.cumulative(x + h) - self.cumulative(x - h)) / (2.0 * h)
        } else {
            let r = x - (x / self.period).floor() * self.period;
            if r < self.on { 1.0 } else { 0.0 }
        }
    }
}

/// The anti-alias stage after coupling.
#[derive(Clone, Debug)]
enum AntiAliasState {
    /// Cascaded sections (possibly none); outputs kept in a ring.
    Iir(Vec<Biquad>),
    /// Symmetric FIR over a doubled ring of inputs.
    Fir { taps: Vec<f64>, buf: Vec<f64> },
}

/// Ring length of filter outputs / extra inputs kept for interpolation.
const HIST: usize = 8;

/// Run-time state of one analog channel.
#[derive(Clone, Debug)]
struct Channel {
    source: Source,
    grad: [(usize, f64); 5],
    ngrad: usize,
    shaft: Option<usize>,
    /// (order n, amplitude m, phase c): runout `A cos(n phi + c)`.
    runout: Vec<(f64, f64, f64)>,
    pulse: Option<Pulse>,
    bias: f64,
    sens: f64,
    range: f64,
    sensor_sigma: f64,
    /// Sensor frequency response (seismic sensors), on the measurand.
    resp: Vec<Biquad>,
    /// Seismic sensors: the linear range is applied to the band-limited
    /// signal (after the anti-alias filter), not to the step-resolved one.
    clip_late: bool,
    /// Accelerometer: projected velocity at the previous step.
    last_v: Option<f64>,
    /// Run-in: window-weighted sums of the measurand and of the sensor
    /// output (for settling on the mean).
    acc_q: f64,
    acc_x: f64,
    coupling: Option<Biquad>,
    aa: AntiAliasState,
    /// Filtered outputs y_j at ring slot j % HIST (IIR path).
    hist: [f64; HIST],
    /// Sample period on the true time axis, s: (1 + drift) / fs.
    period: f64,
    /// True time of sample 0 after the first push, plus the filter lead, s.
    start: f64,
    next_k: u64,
    ready_at: u64,
    white: f64,
    pink: Option<Pink>,
    lsb: f64,
    code_min: f64,
    code_max: f64,
    clipped: u64,
    spr: usize,
    fs: f64,
    block: Vec<i32>,
    volts: Vec<f64>,
    block_first: u64,
    sensor_noise: Gauss,
    device_noise: Gauss,
}

/// Keyphasor event detector of one keyphasor channel.
#[derive(Clone, Debug)]
struct Keyphasor {
    channel: usize,
    shaft: usize,
    /// Shaft angle at which the notch centre is under the probe (mod 2 pi).
    base: f64,
    next_rev: i64,
    prev_t: Option<f64>,
    count: u64,
    clock_offset: f64,
    clock_scale: f64,
}

/// The acquisition chain: feed it the solver state every step, read blocks.
#[derive(Clone, Debug)]
pub struct Acquisition {
    dt: f64,
    step: u64,
    t_first: Option<f64>,
    noise: bool,
    monitor: bool,
    speeds: SpeedProfile,
    /// Per shaft: (speed rad/s, angle rad) at the current step.
    shaft_state: Vec<(f64, f64)>,
    shaft_used: Vec<bool>,
    channels: Vec<Channel>,
    info: Vec<ChannelInfo>,
    /// Per channel: (clock offset, drift factor) of its device.
    clocks: Vec<(f64, f64)>,
    keyphasors: Vec<Keyphasor>,
    ready: Vec<Block>,
    events: Vec<KeyphasorEvent>,
    /// Whether the run-in settled the chain (the first push then does not).
    warm: bool,
    /// Sum of the run-in window weights.
    run_in_weight: f64,
    /// The IIR chains of the channels that have one, four at a time.
    bank: IirBank,
}

impl Acquisition {
    /// Also records the unquantized ADC input voltage of every sample in
    /// [`Block::volts`] (for checking the chain; call before the first push).
    pub fn with_analog_monitor(mut self) -> Self {
        self.monitor = true;
        self
    }

    /// The channels, in config order.
    pub fn channels(&self) -> &[ChannelInfo] {
        &self.info
    }

    /// ADC samples clipped at the end of the range so far, per channel.
    pub fn clipped_counts(&self) -> Vec<u64> {
        self.channels.iter().map(|c| c.clipped).collect()
    }

    /// Complex response (re, im) of channel `ch` at `f_hz`, from the
    /// measurand (times the sensitivity) to the ADC input: the sensor's own
    /// response (accelerometer: the mean over the solver step, then the
    /// mounted resonance and the high-pass; velocity pickup: its high-pass),
    /// the coupling and the anti-alias filter (the FIR is delay-removed,
    /// hence real).
    pub fn filter_response(&self, ch: usize, f_hz: f64) -> (f64, f64) {
        let c = &self.channels[ch];
        let w = 2.0 * PI * f_hz * self.dt;
        let mut h = c.coupling.map_or((1.0, 0.0), |b| b.response(w));
        for b in &c.resp {
            h = filter::cmul(h, b.response(w));
        }
        if c.source == Source::Acceleration {
            h = filter::cmul(h, boxcar(w));
        }
        match &c.aa {
            AntiAliasState::Iir(s) => {
                for b in s {
                    h = filter::cmul(h, b.response(w));
                }
            }
            AntiAliasState::Fir { taps, .. } => {
                let g = filter::fir_zero_phase(taps, w);
                h = (h.0 * g, h.1 * g);
            }
        }
        h
    }

    /// Feeds the state after a solver step: displacements `u` (m),
    /// velocities `v` (m/s) and accelerations `a` (m/s^2) at time `t` (s).
    /// Call it every solver step, starting at t = 0 (the first call fixes
    /// the time origin; later calls are taken as one `solver_dt` apart).
    /// Allocates only when a block completes.
    pub fn push(&mut self, t: f64, u: &[f64], v: &[f64], a: &[f64]) {
        let first = self.t_first.is_none();
        let t0 = *self.t_first.get_or_insert(t);
        if !first {
            self.step += 1;
        }
        let m = self.step;
        let tn = t0 + m as f64 * self.dt;
        debug_assert!(
            (t - tn).abs() <= 1e-3 * self.dt + 1e-12 * tn.abs(),
            "push every solver step: expected t = {tn}, got {t}"
        );
        for (s, used) in self.shaft_used.iter().enumerate() {
            if *used {
                let (w, _, ang) = self.speeds.shafts[s].at(tn);
                self.shaft_state[s] = (w, ang);
            }
        }
        if first {
            self.start(t0);
        }
        self.keyphasor_events(tn, first);
        let (dt, noise, monitor) = (self.dt, self.noise, self.monitor);
        let settle = first && !self.warm;
        let bank = &mut self.bank;
        for (ci, ch) in self.channels.iter_mut().enumerate() {
            let q = ch.measurand(u, v, a, &self.shaft_state, dt);
            if settle {
                let r = ch.settle_response(q);
                ch.settle(ch.volts(r));
                bank.load(ci, ch.chain());
            }
            let r = ch.respond(q);
            let x = ch.volts(r);
            let xn = if noise && ch.sensor_sigma > 0.0 {
                x + ch.sensor_sigma * ch.sensor_noise.sample()
            } else {
                x
            };
            match bank.slot(ci) {
                Some(slot) => bank.set_input(slot, xn),
                None => ch.filter(m as i64, xn),
            }
        }
        bank.process();
        for (ci, ch) in self.channels.iter_mut().enumerate() {
            if let Some(slot) = bank.slot(ci) {
                ch.store(m as i64, bank.output(slot));
            }
            while m >= ch.ready_at {
                ch.sample(ci, m, dt, noise, monitor, &mut self.ready);
            }
        }
    }

    /// The model DOFs the sensors read between steps, by quantity. An
    /// accelerometer reads the velocity of its DOFs (differenced over the
    /// step) and, at the very first push only, their acceleration, which
    /// the first state a run observer is given holds for every DOF
    /// ([`crate::solver::transient::RunObserver::dofs`]).
    pub fn state_dofs(&self) -> crate::solver::Watch {
        let mut w = crate::solver::Watch::default();
        for c in &self.channels {
            let dofs = c.grad[..c.ngrad].iter().map(|&(i, _)| i);
            match c.source {
                Source::Displacement | Source::Pulse => w.u.extend(dofs),
                Source::Velocity | Source::Acceleration => w.v.extend(dofs),
            }
        }
        w
    }

    /// The first run-in step (counted from 1, of `n`; the state after step
    /// k is at t = (k - n) dt, step n being t = 0) from which
    /// [`Acquisition::push_run_in`] wants the state, or `None` if the run-in
    /// is too short (under 20 steps) to be used: the chain then starts
    /// settled on its first input, as without a run-in.
    ///
    /// The plan: steps n/2 .. 0.9 n form a Hann-weighted window over which
    /// every channel's measurand and sensor output are averaged; at 0.9 n
    /// every filter (sensor response, coupling, anti-alias) is settled on
    /// that mean, and from there to t = 0 the chain runs on the signal with
    /// its noise, emitting nothing. So at t = 0 the filters are in the state
    /// of a chain that has been running for ever (the 0.1 n steps let the
    /// anti-alias filter and the fast sensor sections forget the settling).
    pub fn run_in_from(&self, n: u64) -> Option<u64> {
        (n >= 20).then_some(n / 2 - 1)
    }

    /// Feeds the state after run-in step `k` of `n` (see
    /// [`Acquisition::run_in_from`]; call for every k from it up to n - 1,
    /// then [`Acquisition::push`] from t = 0 as usual). Emits no samples or
    /// events.
    pub fn push_run_in(&mut self, k: u64, n: u64, u: &[f64], v: &[f64], a: &[f64]) {
        let (w0, s) = (n / 2, n - n / 10);
        if n < 20 || k >= n || k + 1 < w0 {
            return;
        }
        let t = (k as f64 - n as f64) * self.dt;
        for (sh, used) in self.shaft_used.iter().enumerate() {
            if *used {
                let (w, _, ang) = self.speeds.shafts[sh].at(t);
                self.shaft_state[sh] = (w, ang);
            }
        }
        let (dt, noise) = (self.dt, self.noise);
        let weight = if (w0..s).contains(&k) {
            let x = PI * ((k - w0) as f64 + 0.5) / (s - w0) as f64;
            x.sin().powi(2)
        } else {
            0.0
        };
        self.run_in_weight += weight;
        let total = self.run_in_weight;
        let bank = &mut self.bank;
        let m = k as i64 - n as i64;
        for (ci, ch) in self.channels.iter_mut().enumerate() {
            let q = ch.measurand(u, v, a, &self.shaft_state, dt);
            if k < w0 {
                continue;
            }
            if k < s {
                ch.acc_q += weight * q;
                ch.acc_x += weight * ch.volts(q);
                continue;
            }
            if k == s {
                let qm = ch.acc_q / total;
                let r = ch.settle_response(qm);
                let xm = if ch.resp.is_empty() {
                    ch.acc_x / total
                } else {
                    ch.volts(r)
                };
                ch.settle(xm);
                bank.load(ci, ch.chain());
            }
            let r = ch.respond(q);
            let x = ch.volts(r);
            let xn = if noise && ch.sensor_sigma > 0.0 {
                x + ch.sensor_sigma * ch.sensor_noise.sample()
            } else {
                x
            };
            match bank.slot(ci) {
                Some(slot) => bank.set_input(slot, xn),
                None => ch.filter(m, xn),
            }
        }
        if k >= s {
            bank.process();
            for (ci, ch) in self.channels.iter_mut().enumerate() {
                if let Some(slot) = bank.slot(ci) {
                    ch.store(m, bank.output(slot));
                }
            }
            self.warm = true;
        }
    }

    /// Completed blocks since the last call, and keyphasor events.
    pub fn drain(&mut self) -> (Vec<Block>, Vec<KeyphasorEvent>) {
        (
            std::mem::take(&mut self.ready),
            std::mem::take(&mut self.events),
        )
    }

    /// Flushes every channel's partial last block, then drains. Samples whose
    /// interpolation would need steps after the last push are not taken.
    pub fn finish(&mut self) -> (Vec<Block>, Vec<KeyphasorEvent>) {
        for (ci, ch) in self.channels.iter_mut().enumerate() {
            if !ch.block.is_empty() {
                ch.emit(ci, &mut self.ready);
            }
        }
        self.drain()
    }

    /// At the first push: first sample of each device at or after `t0`.
    fn start(&mut self, t0: f64) {
        for (ci, ch) in self.channels.iter_mut().enumerate() {
            let (off, scale) = self.clocks[ci];
            let period = scale / ch.fs;
            let k0 = ((t0 - off) / period - 1e-9).ceil().max(0.0) as u64;
            ch.next_k = k0;
            ch.block_first = k0;
            ch.start -= t0;
            ch.ready_at = ch.ready_step(self.dt);
        }
    }

    /// Detects keyphasor events up to the current step.
    fn keyphasor_events(&mut self, tn: f64, first: bool) {
        for kp in &mut self.keyphasors {
            let speed = &self.speeds.shafts[kp.shaft];
            let phi = self.shaft_state[kp.shaft].1;
            if first {
                kp.next_rev = ((phi - kp.base) / (2.0 * PI)).ceil() as i64;
            }
            loop {
                let target = kp.base + 2.0 * PI * kp.next_rev as f64;
                if phi < target {
                    break;
                }
                let te = if first {
                    tn
                } else {
                    crossing(speed, target, tn - self.dt, tn)
                };
                let prev = match kp.prev_t {
                    Some(p) => p,
                    None => previous_crossing(speed, target - 2.0 * PI, te),
                };
                let clock = |t: f64| (t - kp.clock_offset) / kp.clock_scale;
                let info = &self.info[kp.channel];
                // Before the device's clock starts (a positive clock offset)
                // there is no time stamp and no event, as for the samples.
                if clock(te) >= 0.0 {
                    self.events.push(KeyphasorEvent {
                        shaft: info.shaft.clone().unwrap_or_default(),
                        channel: info.name.clone(),
                        t: clock(te),
                        revolution: kp.count,
                        speed_rpm: 60.0 / (clock(te) - clock(prev)),
                    });
                    kp.count += 1;
                }
                kp.prev_t = Some(te);
                kp.next_rev += 1;
            }
        }
    }
}

impl Channel {
    /// The measurand for the current state, before the sensor: displacement
    /// along the probe with runout and pulse pattern, velocity, or the mean
    /// acceleration over the step (the projected velocity differenced; the
    /// acceleration itself when there is no previous velocity).
    #[inline]
    fn measurand(
        &mut self,
        u: &[f64],
        v: &[f64],
        a: &[f64],
        shafts: &[(f64, f64)],
        dt: f64,
    ) -> f64 {
        let dot = |state: &[f64]| {
            let mut q = 0.0;
            for &(i, g) in &self.grad[..self.ngrad] {
                q += g * state[i];
            }
            q
        };
        let mut q = match self.source {
            Source::Displacement | Source::Pulse => dot(u),
            Source::Velocity => dot(v),
            Source::Acceleration => {
                let p = dot(v);
                let q = match self.last_v {
                    Some(l) => (p - l) / dt,
                    None => dot(a),
                };
                self.last_v = Some(p);
                q
            }
        };
        if let Some(s) = self.shaft {
            let (w, phi) = shafts[s];
            for &(n, amp, c) in &self.runout {
                q += amp * (n * phi + c).cos();
            }
            if let Some(p) = &self.pulse {
                q += p.level * p.fraction(phi, w, dt);
            }
        }
        q
    }

    /// Runs the sensor's frequency response on the measurand.
    #[inline]
    fn respond(&mut self, mut q: f64) -> f64 {
        for b in &mut self.resp {
            q = b.process(q);
        }
        q
    }

    /// Settles the sensor response on a constant measurand; its output.
    fn settle_response(&mut self, mut q: f64) -> f64 {
        for b in &mut self.resp {
            q = b.settle(q);
        }
        q
    }

    /// Sensor output voltage (noise-free) for the sensed quantity `r`.
    #[inline]
    fn volts(&self, r: f64) -> f64 {
        if self.clip_late {
            self.bias + self.sens * r
        } else {
            self.bias + self.sens * r.clamp(-self.range, self.range)
        }
    }

    /// Starts every filter in the steady state of a constant input `x`.
    fn settle(&mut self, x: f64) {
        let mut y = match &mut self.coupling {
            Some(b) => b.settle(x),
            None => x,
        };
        match &mut self.aa {
            AntiAliasState::Iir(s) => {
                for b in s {
                    y = b.settle(y);
                }
                self.hist = [y; HIST];
            }
            AntiAliasState::Fir { buf, .. } => buf.iter_mut().for_each(|v| *v = y),
        }
    }

    /// The IIR sections of the chain, in order (coupling, then the
    /// anti-alias sections; none for an FIR anti-alias filter).
    fn chain(&self) -> Vec<Biquad> {
        match &self.aa {
            AntiAliasState::Iir(s) => self.coupling.iter().chain(s).copied().collect(),
            AntiAliasState::Fir { .. } => Vec::new(),
        }
    }

    /// Stores the output `y` of the banked IIR chain for step `m`.
    #[inline]
    fn store(&mut self, m: i64, y: f64) {
        self.hist[m.rem_euclid(HIST as i64) as usize] = y;
    }

    /// Runs coupling and anti-alias filter on the sample of step `m`
    /// (negative during the run-in).
    #[inline]
    fn filter(&mut self, m: i64, x: f64) {
        let mut y = match &mut self.coupling {
            Some(b) => b.process(x),
            None => x,
        };
        match &mut self.aa {
            AntiAliasState::Iir(s) => {
                for b in s {
                    y = b.process(y);
                }
                self.hist[m.rem_euclid(HIST as i64) as usize] = y;
            }
            AntiAliasState::Fir { taps, buf } => {
                let r = taps.len() + HIST;
                let slot = m.rem_euclid(r as i64) as usize;
                buf[slot] = y;
                buf[slot + r] = y;
            }
        }
    }

    /// Filtered output at step j (j <= last pushed step, within reach;
    /// j = -1 is the last run-in step, or the settled start value).
    #[inline]
    fn output(&self, j: i64) -> f64 {
        match &self.aa {
            AntiAliasState::Iir(_) => self.hist[j.rem_euclid(HIST as i64) as usize],
            AntiAliasState::Fir { taps, buf } => {
                let l = taps.len();
                let r = l + HIST;
                // the window x_{j-l+1} ..= x_j, contiguous in the doubled ring
                let s = (j + 1 - l as i64).rem_euclid(r as i64) as usize;
                dot(taps, &buf[s..s + l])
            }
        }
    }

    /// Position of sample `next_k` in solver steps from the first push.
    fn position(&self, dt: f64) -> f64 {
        ((self.next_k as f64 * self.period + self.start) / dt).max(0.0)
    }

    /// The step after which sample `next_k` can be interpolated.
    fn ready_step(&self, dt: f64) -> u64 {
        self.position(dt).floor() as u64 + 2
    }

    /// Takes sample `next_k`: cubic (4-point Lagrange) interpolation of the
    /// filtered signal, device noise, quantization.
    fn sample(
        &mut self,
        ci: usize,
        m: u64,
        dt: f64,
        noise: bool,
        monitor: bool,
        ready: &mut Vec<Block>,
    ) {
        let pos = self.position(dt);
        let n = pos.floor() as u64;
        let mu = pos - n as f64;
        debug_assert!(m >= n + 2 && m - n < HIST as u64 - 2);
        let j = n as i64;
        let ym1 = self.output(j - 1);
        let y0 = self.output(j);
        let y1 = self.output(j + 1);
        let y2 = self.output(j + 2);
        let mut v = -mu * (mu - 1.0) * (mu - 2.0) / 6.0 * ym1
            + (mu + 1.0) * (mu - 1.0) * (mu - 2.0) / 2.0 * y0
            - (mu + 1.0) * mu * (mu - 2.0) / 2.0 * y1
            + (mu + 1.0) * mu * (mu - 1.0) / 6.0 * y2;
        if self.clip_late {
            let lim = self.sens * self.range;
            v = v.clamp(self.bias - lim, self.bias + lim);
        }
        if noise {
            if self.white > 0.0 {
                v += self.white * self.device_noise.sample();
            }
            if let Some(p) = &mut self.pink {
                v += p.sample(&mut self.device_noise);
            }
        }
        let q = (v / self.lsb).round();
        let code = if q >= self.code_min && q <= self.code_max {
            q
        } else {
            self.clipped += 1;
            if q > self.code_max {
                self.code_max
            } else {
                self.code_min // also NaN
            }
        };
        self.block.push(code as i32);
        if monitor {
            self.volts.push(v);
        }
        self.next_k += 1;
        self.ready_at = self.ready_step(dt);
        if self.block.len() == self.spr {
            self.emit(ci, ready);
        }
    }

    /// Hands the current block to `ready` and starts the next.
    fn emit(&mut self, ci: usize, ready: &mut Vec<Block>) {
        let n = self.block.len();
        let codes = std::mem::replace(&mut self.block, Vec::with_capacity(self.spr));
        let volts = std::mem::take(&mut self.volts);
        ready.push(Block {
            channel: ci,
            t0: self.block_first as f64 / self.fs,
            dt: 1.0 / self.fs,
            first_index: self.block_first,
            codes,
            volts,
        });
        self.block_first += n as u64;
    }
}

/// Response of the mean over one step (box-car of width dt) at `w`
/// rad/sample: `exp(-j w / 2) sin(w / 2) / (w / 2)`.
fn boxcar(w: f64) -> (f64, f64) {
    let h = 0.5 * w;
    let g = if h.abs() < 1e-12 { 1.0 } else { h.sin() / h };
    (g * h.cos(), -g * h.sin())
}

/// The time in [lo, hi] at which the shaft angle reaches `target`
/// (angle(lo) < target <= angle(hi)): Newton on the speed profile's exact
/// angle, kept inside the bracket by bisection.
fn crossing(s: &ShaftSpeed, target: f64, mut lo: f64, mut hi: f64) -> f64 {
    let (_, _, alo) = s.at(lo);
    let (_, _, ahi) = s.at(hi);
    let mut t = if ahi > alo {
        lo + (hi - lo) * ((target - alo) / (ahi - alo)).clamp(0.0, 1.0)
    } else {
        hi
    };
    for _ in 0..100 {
        let (w, _, ang) = s.at(t);
        let f = ang - target;
        if f == 0.0 {
            break;
        }
        if f > 0.0 {
            hi = t;
        } else {
            lo = t;
        }
        let newton = if w > 0.0 { t - f / w } else { f64::NAN };
        let next = if newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if (next - t).abs() <= 1e-15 * t.abs().max(1e-3) {
            t = next;
            break;
        }
        t = next;
    }
    t
}

/// The latest time before `te` at which the shaft angle was `target` (for
/// the speed of the first revolution, which may have started before t = 0).
fn previous_crossing(s: &ShaftSpeed, target: f64, te: f64) -> f64 {
    let (w, _, _) = s.at(te);
    if w <= 0.0 {
        return f64::NAN;
    }
    let mut lo = te - 2.0 * PI / w;
    for _ in 0..60 {
        if s.at(lo).2 < target {
            return crossing(s, target, lo, te);
        }
        lo -= 2.0 * (te - lo);
    }
    f64::NAN
}

#[cfg(test)]
mod tests;
