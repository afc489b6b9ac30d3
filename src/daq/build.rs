//! Validation of a [`DaqConfig`] against the model and the solver step, and
//! construction of the run-time chain.

use super::*;
use crate::model::{Model, Pedestal};
use std::collections::HashMap;

fn invalid(key: String, message: String) -> DaqError {
    DaqError::Invalid { key, message }
}

fn positive(x: f64) -> bool {
    x > 0.0 && x.is_finite()
}

/// `x` to 6 significant digits, without float noise (25000, not 24999.99..).
fn num(x: f64) -> String {
    format!("{x:.5e}")
        .parse::<f64>()
        .map_or_else(|_| x.to_string(), |v| v.to_string())
}

/// Highest sample rate the solver step supports: at least 4 solver steps
/// per sample period, so the anti-alias filter (run at the solver rate) and
/// the cubic interpolation between steps stay accurate.
pub fn max_sample_rate(solver_dt: f64) -> f64 {
    0.25 / solver_dt
}

/// Resolved anti-alias stage of a device.
struct DeviceChain {
    coupling: Option<Biquad>,
    aa: AntiAliasState,
    /// Delay removed by sampling later, s (delta-sigma FIR).
    lead: f64,
    description: String,
}

/// Checks device `i` and designs its filters.
fn device_chain(i: usize, d: &DeviceConfig, dt: f64) -> Result<DeviceChain, DaqError> {
    let key = |f: &str| format!("daq.devices[{i}].{f}");
    let who = format!("device `{}`", d.name);
    if d.name.trim().is_empty() {
        return Err(invalid(
            key("name"),
            "a device needs a non-empty name".into(),
        ));
    }
    let fs = d.sample_rate;
    if !positive(fs) {
        return Err(invalid(
            key("sample_rate"),
            format!("{who}: expected a positive sample rate in Hz, got {fs}"),
        ));
    }
    if fs > max_sample_rate(dt) {
        return Err(invalid(
            key("sample_rate"),
            format!(
                "{who}: {fs} S/s is not supported with solver.dt = {dt:e} s: the chain needs \
                 at least 4 solver steps per sample (sample_rate <= 1 / (4 dt) = {} S/s); \
                 lower the sample rate or the solver step",
                num(max_sample_rate(dt))
            ),
        ));
    }
    if !(8..=32).contains(&d.bits) {
        return Err(invalid(
            key("bits"),
            format!(
                "{who}: expected an ADC resolution of 8 to 32 bits, got {}",
                d.bits
            ),
        ));
    }
    if !positive(d.input_range) {
        return Err(invalid(
            key("input_range"),
            format!(
                "{who}: expected a positive input range (+- V), got {}",
                d.input_range
            ),
        ));
    }
    if d.samples_per_read == 0 {
        return Err(invalid(
            key("samples_per_read"),
            format!("{who}: expected at least 1 sample per read"),
        ));
    }
    if !d.clock_offset.is_finite() {
        return Err(invalid(
            key("clock_offset"),
            format!("{who}: expected a finite clock offset in s"),
        ));
    }
    if !(d.clock_drift_ppm.abs() <= 1e4) {
        return Err(invalid(
            key("clock_drift_ppm"),
            format!(
                "{who}: expected a clock drift within +-10000 ppm, got {}",
                d.clock_drift_ppm
            ),
        ));
    }
    for (f, v) in [
        ("noise_v_rms", d.noise_v_rms),
        ("pink_noise_v_rms", d.pink_noise_v_rms),
    ] {
        if !(v >= 0.0 && v.is_finite()) {
            return Err(invalid(
                key(f),
                format!("{who}: expected a noise level >= 0 V rms, got {v}"),
            ));
        }
    }
    if let Sampling::Multiplexed {
        inter_channel_delay,
    } = d.sampling
        && !(inter_channel_delay >= 0.0 && inter_channel_delay.is_finite())
    {
        return Err(invalid(
            key("sampling.inter_channel_delay"),
            format!("{who}: expected a delay >= 0 s, got {inter_channel_delay}"),
        ));
    }
    let coupling = match d.coupling {
        Coupling::Dc => None,
        Coupling::Ac => {
            let fc = d.ac_corner_hz;
            if !(positive(fc) && fc < 0.5 * fs) {
                return Err(invalid(
                    key("ac_corner_hz"),
                    format!("{who}: expected an AC-coupling corner in (0, fs/2) Hz, got {fc}"),
                ));
            }
            Some(filter::highpass1(fc, dt))
        }
    };
    let ac = match d.coupling {
        Coupling::Dc => "DC".to_string(),
        Coupling::Ac => format!("AC {} Hz (1st-order high-pass)", d.ac_corner_hz),
    };
    let (aa, lead, what) = match &d.anti_alias {
        AntiAlias::Butterworth { order, corner_hz } => {
            let fc = corner_hz.unwrap_or(0.25 * fs);
            if !(1..=16).contains(order) {
                return Err(invalid(
                    key("anti_alias.order"),
                    format!("{who}: expected a Butterworth order of 1 to 16, got {order}"),
                ));
            }
            if !(positive(fc) && fc <= 0.25 / dt) {
                return Err(invalid(
                    key("anti_alias.corner_hz"),
                    format!(
                        "{who}: expected a corner in (0, {}] Hz (a quarter of the solver \
                         rate), got {fc}",
                        num(0.25 / dt)
                    ),
                ));
            }
            let s = filter::butterworth(*order, fc, dt);
            let what = format!(
                "Butterworth order {order}, corner {fc} Hz ({} sections, bilinear with \
                 pre-warping at {} Hz)",
                s.len(),
                num(1.0 / dt)
            );
            (AntiAliasState::Iir(s), 0.0, what)
        }
        AntiAlias::IdealDeltaSigma => {
            let taps = filter::delta_sigma_taps(fs, dt);
            let lead = 0.5 * (taps.len() - 1) as f64 * dt;
            let what = format!(
                "ideal delta-sigma: linear-phase FIR of {} taps at {} Hz, flat to 0.45 fs, \
                 >= {} dB down from 0.55 fs, delay removed",
                taps.len(),
                num(1.0 / dt),
                filter::DELTA_SIGMA_ATTENUATION_DB
            );
            let buf = vec![0.0; 2 * (taps.len() + HIST)];
            (AntiAliasState::Fir { taps, buf }, lead, what)
        }
        AntiAlias::None => (
            AntiAliasState::Iir(Vec::new()),
            0.0,
            "no anti-alias filter".into(),
        ),
    };
    Ok(DeviceChain {
        coupling,
        aa,
        lead,
        description: format!("{ac}; {what}"),
    })
}

/// Fields of a sensor config that only some kinds accept.
fn check_applicable(s: &SensorConfig, key: &dyn Fn(&str) -> String) -> Result<(), DaqError> {
    use SensorKind::*;
    let all_analog: &[SensorKind] = &[Proximity, Accelerometer, Velocity, Keyphasor];
    let seismic: &[SensorKind] = &[Accelerometer, Velocity];
    let fields: [(&str, bool, &[SensorKind]); 17] = [
        (
            "node",
            s.node.is_some(),
            &[Proximity, Accelerometer, Velocity],
        ),
        (
            "pedestal",
            s.pedestal.is_some(),
            &[Proximity, Accelerometer, Velocity],
        ),
        ("shaft", s.shaft.is_some(), &[Keyphasor, Tachometer]),
        ("mount", s.mount.is_some(), &[Proximity]),
        ("sensitivity", s.sensitivity.is_some(), all_analog),
        (
            "gap_voltage",
            s.gap_voltage.is_some(),
            &[Proximity, Keyphasor],
        ),
        ("linear_range", s.linear_range.is_some(), all_analog),
        ("highpass_hz", s.highpass_hz.is_some(), seismic),
        ("highpass_order", s.highpass_order.is_some(), seismic),
        ("resonance_hz", s.resonance_hz.is_some(), seismic),
        ("resonance_q", s.resonance_q.is_some(), seismic),
        ("runout", !s.runout.is_empty(), &[Proximity]),
        (
            "notch_angle_deg",
            s.notch_angle_deg.is_some(),
            &[Keyphasor, Tachometer],
        ),
        ("notch_width_deg", s.notch_width_deg.is_some(), &[Keyphasor]),
        ("notch_depth", s.notch_depth.is_some(), &[Keyphasor]),
        ("pulses_per_rev", s.pulses_per_rev.is_some(), &[Tachometer]),
        ("pulse_voltage", s.pulse_voltage.is_some(), &[Tachometer]),
    ];
    for (f, set, kinds) in fields {
        if set && !kinds.contains(&s.kind) {
            let names: Vec<&str> = kinds.iter().map(|k| k.name()).collect();
            return Err(invalid(
                key(f),
                format!(
                    "sensor `{}`: `{f}` does not apply to a {} sensor (only to {})",
                    s.name,
                    s.kind.name(),
                    names.join(", ")
                ),
            ));
        }
    }
    Ok(())
}

/// The sensor response sections of a seismic sensor and their description.
fn sensor_response(
    s: &SensorConfig,
    dt: f64,
    key: &dyn Fn(&str) -> String,
) -> Result<(Vec<Biquad>, Option<String>), DaqError> {
    if !matches!(s.kind, SensorKind::Accelerometer | SensorKind::Velocity) {
        return Ok((Vec::new(), None));
    }
    let who = format!("sensor `{}`", s.name);
    let (d_hp, d_order, d_res, d_q) = response_defaults(s.kind);
    let hp = s.highpass_hz.unwrap_or(d_hp);
    let order = s.highpass_order.unwrap_or(d_order);
    let q = s.resonance_q.unwrap_or(d_q);
    let nyquist = 0.5 / dt;
    if !(hp >= 0.0 && hp < 0.25 / dt) {
        return Err(invalid(
            key("highpass_hz"),
            format!(
                "{who}: expected a high-pass corner >= 0 Hz (0 = none) below a quarter of the                  solver rate ({} Hz), got {hp}",
                num(0.25 / dt)
            ),
        ));
    }
    if !(1..=2).contains(&order) {
        return Err(invalid(
            key("highpass_order"),
            format!("{who}: expected a high-pass order of 1 or 2, got {order}"),
        ));
    }
    if !positive(q) {
        return Err(invalid(
            key("resonance_q"),
            format!("{who}: expected a positive resonance quality factor, got {q}"),
        ));
    }
    let res = match s.resonance_hz {
        Some(f) if !(f >= 0.0 && f < 0.45 / dt) => {
            return Err(invalid(
                key("resonance_hz"),
                format!(
                    "{who}: expected a mounted resonance >= 0 Hz (0 = none) below 0.45 of the                      solver rate ({} Hz; solver Nyquist {} Hz), got {f}",
                    num(0.45 / dt),
                    num(nyquist)
                ),
            ));
        }
        Some(f) => f,
        // the default resonance is left out when the solver step cannot
        // represent it (it is then far above any device's band anyway)
        None if d_res >= 0.45 / dt => 0.0,
        None => d_res,
    };
    let mut sections = Vec::new();
    let mut what = Vec::new();
    if res > 0.0 {
        sections.push(filter::lowpass2(res, q, dt));
        what.push(format!("mounted resonance {res} Hz, Q {q}"));
    }
    if hp > 0.0 {
        sections.push(if order == 1 {
            filter::highpass1(hp, dt)
        } else {
            filter::highpass2(hp, std::f64::consts::FRAC_1_SQRT_2, dt)
        });
        what.push(format!("high-pass {hp} Hz (order {order})"));
    }
    let lead = if s.kind == SensorKind::Accelerometer {
        format!(
            "sensor: mean acceleration over the solver step ({} s box-car)",
            num(dt)
        )
    } else {
        "sensor: velocity".to_string()
    };
    let text = if what.is_empty() {
        format!("{lead}, no frequency response")
    } else {
        format!("{lead}, {}", what.join(", "))
    };
    Ok((sections, Some(text)))
}

/// Where a channel reads the state: gradient, state vector and shaft.
/// `(sin a, cos a)` of `a` degrees, exact (0 and +-1) on the axes: a
/// probe at 90 deg reads y alone, not y plus 6.1e-17 x as
/// `to_radians().sin_cos()` gives.
pub(super) fn sin_cos_deg(a: f64) -> (f64, f64) {
    let r = a.rem_euclid(360.0);
    if r == 0.0 {
        (0.0, 1.0)
    } else if r == 90.0 {
        (1.0, 0.0)
    } else if r == 180.0 {
        (0.0, -1.0)
    } else if r == 270.0 {
        (-1.0, 0.0)
    } else {
        a.to_radians().sin_cos()
    }
}

struct Location {
    grad: Vec<(usize, f64)>,
    source: Source,
    shaft: Option<usize>,
    pedestal: Option<String>,
    mount: Option<Mount>,
}

fn locate(
    s: &SensorConfig,
    model: &Model,
    key: &dyn Fn(&str) -> String,
) -> Result<Location, DaqError> {
    let who = format!("sensor `{}`", s.name);
    let (sn, cs) = sin_cos_deg(s.angle_deg);
    let node = |id: u32| {
        model.nodes.iter().find(|n| n.id == id).ok_or_else(|| {
            let mut ids: Vec<u32> = model.nodes.iter().map(|n| n.id).collect();
            ids.sort_unstable();
            invalid(
                key("node"),
                format!(
                    "{who}: node {id} does not exist; expected one of the rig's {} rotor nodes \
                     ({} to {})",
                    ids.len(),
                    ids.first().copied().unwrap_or(0),
                    ids.last().copied().unwrap_or(0)
                ),
            )
        })
    };
    let pedestal = |name: Option<&String>| -> Result<&Pedestal, DaqError> {
        let names: Vec<&str> = model.pedestals.iter().map(|p| p.name.as_str()).collect();
        match name {
            Some(n) => model
                .pedestals
                .iter()
                .find(|p| &p.name == n)
                .ok_or_else(|| {
                    invalid(
                        key("pedestal"),
                        format!(
                            "{who}: pedestal `{n}` does not exist; expected one of [{}]",
                            names.join(", ")
                        ),
                    )
                }),
            None if model.pedestals.len() == 1 => Ok(&model.pedestals[0]),
            None => Err(invalid(
                key("pedestal"),
                format!(
                    "{who}: mount = \"pedestal\" needs `pedestal`, one of [{}]",
                    names.join(", ")
                ),
            )),
        }
    };
    let at_d = |p: &Pedestal, sign: f64| {
        let g = &p.geometry;
        let py = g.bearing_height - g.cg_height;
        // D moves by (Zx - theta py, Zy)
        vec![
            (g.dof, sign * cs),
            (g.dof + 2, -sign * cs * py),
            (g.dof + 1, sign * sn),
        ]
    };
    match s.kind {
        SensorKind::Proximity => {
            let Some(id) = s.node else {
                return Err(invalid(
                    key("node"),
                    format!("{who}: a proximity probe needs the rotor `node` it looks at"),
                ));
            };
            let nd = node(id)?;
            let mut grad = vec![(nd.dof, cs), (nd.dof + 1, sn)];
            let mount = s.mount.unwrap_or_default();
            let mut ped = None;
            match mount {
                Mount::Pedestal => {
                    let p = pedestal(s.pedestal.as_ref())?;
                    grad.extend(at_d(p, -1.0));
                    ped = Some(p.name.clone());
                }
                Mount::Foundation if s.pedestal.is_some() => {
                    return Err(invalid(
                        key("pedestal"),
                        format!(
                            "{who}: `pedestal` applies to a proximity probe only with \
                             mount = \"pedestal\""
                        ),
                    ));
                }
                Mount::Foundation => {}
            }
            Ok(Location {
                grad,
                source: Source::Displacement,
                shaft: Some(nd.shaft),
                pedestal: ped,
                mount: Some(mount),
            })
        }
        SensorKind::Accelerometer | SensorKind::Velocity => {
            let source = if s.kind == SensorKind::Velocity {
                Source::Velocity
            } else {
                Source::Acceleration
            };
            let (grad, ped) = match (s.node, &s.pedestal) {
                (Some(id), None) => {
                    let nd = node(id)?;
                    (vec![(nd.dof, cs), (nd.dof + 1, sn)], None)
                }
                (None, Some(_)) => {
                    let p = pedestal(s.pedestal.as_ref())?;
                    (at_d(p, 1.0), Some(p.name.clone()))
                }
                _ => {
                    return Err(invalid(
                        key("pedestal"),
                        format!(
                            "{who}: a {} needs exactly one of `pedestal` (measured at its \
                             bearing centre) or `node`",
                            s.kind.name()
                        ),
                    ));
                }
            };
            Ok(Location {
                grad,
                source,
                shaft: None,
                pedestal: ped,
                mount: None,
            })
        }
        SensorKind::Keyphasor | SensorKind::Tachometer => {
            let Some(name) = &s.shaft else {
                return Err(invalid(
                    key("shaft"),
                    format!(
                        "{who}: a {} needs the `shaft` it watches, one of [{}]",
                        s.kind.name(),
                        model.shafts.join(", ")
                    ),
                ));
            };
            let sh = model.shaft_index(name).ok_or_else(|| {
                invalid(
                    key("shaft"),
                    format!(
                        "{who}: shaft `{name}` does not exist; expected one of [{}]",
                        model.shafts.join(", ")
                    ),
                )
            })?;
            Ok(Location {
                grad: Vec::new(),
                source: Source::Pulse,
                shaft: Some(sh),
                pedestal: None,
                mount: None,
            })
        }
    }
}

impl Acquisition {
    /// Validates `cfg` against the model and the solver step and builds the
    /// chain; every error comes before any simulation and names the key,
    /// the sensor or device and what was expected. Rules: sample rates at
    /// most `1 / (4 solver_dt)`; bits 8..=32; positive ranges,
    /// sensitivities and rates; unique channel names; existing devices,
    /// nodes, pedestals and shafts; multiplexed channels scanned within one
    /// sample period. `seed` seeds all noise (see [`noise`]).
    pub fn new(
        cfg: &DaqConfig,
        model: &Model,
        speeds: &SpeedProfile,
        solver_dt: f64,
        seed: u64,
    ) -> Result<Self, DaqError> {
        let dt = solver_dt;
        if !positive(dt) {
            return Err(invalid(
                "solver.dt".into(),
                format!("expected a positive solver step, got {dt}"),
            ));
        }
        if speeds.shafts.len() != model.shafts.len() {
            return Err(invalid(
                "speeds".into(),
                format!(
                    "expected a speed profile for each of the model's {} shafts, got {}",
                    model.shafts.len(),
                    speeds.shafts.len()
                ),
            ));
        }
        let mut chains = Vec::new();
        let mut device_names: HashMap<&str, usize> = HashMap::new();
        for (i, d) in cfg.devices.iter().enumerate() {
            chains.push(device_chain(i, d, dt)?);
            if let Some(j) = device_names.insert(d.name.as_str(), i) {
                return Err(invalid(
                    format!("daq.devices[{i}].name"),
                    format!("duplicate device name `{}` (also daq.devices[{j}])", d.name),
                ));
            }
        }
        let mut acq = Acquisition {
            dt,
            step: 0,
            t_first: None,
            noise: cfg.noise,
            monitor: false,
            speeds: speeds.clone(),
            shaft_state: vec![(0.0, 0.0); model.shafts.len()],
            shaft_used: vec![false; model.shafts.len()],
            channels: Vec::new(),
            info: Vec::new(),
            clocks: Vec::new(),
            keyphasors: Vec::new(),
            ready: Vec::new(),
            events: Vec::new(),
            warm: false,
            run_in_weight: 0.0,
            bank: IirBank::default(),
        };
        let mut names: HashMap<&str, usize> = HashMap::new();
        let mut per_device = vec![0usize; cfg.devices.len()];
        for (i, s) in cfg.sensors.iter().enumerate() {
            let key = |f: &str| format!("daq.sensors[{i}].{f}");
            let who = format!("sensor `{}`", s.name);
            if s.name.trim().is_empty() {
                return Err(invalid(
                    key("name"),
                    "a sensor needs a non-empty name".into(),
                ));
            }
            if let Some(j) = names.insert(s.name.as_str(), i) {
                return Err(invalid(
                    key("name"),
                    format!(
                        "duplicate channel name `{}` (also daq.sensors[{j}]); channel names \
                         must be unique",
                        s.name
                    ),
                ));
            }
            let dev_names: Vec<&str> = cfg.devices.iter().map(|d| d.name.as_str()).collect();
            let di = match &s.device {
                Some(n) => device_names.get(n.as_str()).copied().ok_or_else(|| {
                    invalid(
                        key("device"),
                        format!(
                            "{who}: device `{n}` does not exist; expected one of [{}]",
                            dev_names.join(", ")
                        ),
                    )
                })?,
                None if cfg.devices.len() == 1 => 0,
                None => {
                    return Err(invalid(
                        key("device"),
                        format!(
                            "{who}: expected `device`, one of [{}] (it may be left out only \
                             when there is exactly one device)",
                            dev_names.join(", ")
                        ),
                    ));
                }
            };
            let d = &cfg.devices[di];
            check_applicable(s, &key)?;
            let loc = locate(s, model, &key)?;
            let (resp, resp_text) = sensor_response(s, dt, &key)?;
            let (d_sens, d_gap, d_range, d_noise) = kind_defaults(s.kind);
            let sens = match s.kind {
                SensorKind::Tachometer => s.pulse_voltage.unwrap_or(5.0),
                _ => s.sensitivity.unwrap_or(d_sens),
            };
            let gap = s.gap_voltage.unwrap_or(d_gap);
            let range = s.linear_range.unwrap_or(d_range);
            let density = s.noise_density.unwrap_or(d_noise);
            let checks = [
                (
                    "sensitivity",
                    positive(sens) || s.kind == SensorKind::Tachometer,
                ),
                ("pulse_voltage", sens.is_finite()),
                ("gap_voltage", gap.is_finite()),
                ("linear_range", range > 0.0),
                ("noise_density", density >= 0.0 && density.is_finite()),
                ("angle_deg", s.angle_deg.is_finite()),
            ];
            for (f, ok) in checks {
                if !ok {
                    return Err(invalid(
                        key(f),
                        format!("{who}: expected a positive finite (noise: >= 0) `{f}`"),
                    ));
                }
            }
            let theta = s.angle_deg.to_radians();
            let mut runout = Vec::new();
            for (h, r) in s.runout.iter().enumerate() {
                if r.order == 0 || !(r.amplitude >= 0.0 && r.amplitude.is_finite()) {
                    return Err(invalid(
                        key(&format!("runout[{h}]")),
                        format!(
                            "{who}: expected a runout harmonic with order >= 1 and amplitude \
                             >= 0 m"
                        ),
                    ));
                }
                let n = r.order as f64;
                runout.push((n, r.amplitude, r.phase_deg.to_radians() - n * theta));
            }
            let notch = s.notch_angle_deg.unwrap_or(0.0).to_radians();
            let pulse = match s.kind {
                SensorKind::Keyphasor => {
                    let w = s.notch_width_deg.unwrap_or(10.0);
                    let depth = s.notch_depth.unwrap_or(1.5e-3);
                    if !(w > 0.0 && w < 360.0 && positive(depth) && notch.is_finite()) {
                        return Err(invalid(
                            key("notch_width_deg"),
                            format!(
                                "{who}: expected a notch width in (0, 360) deg, a positive \
                                 depth in m and a finite notch angle"
                            ),
                        ));
                    }
                    let on = w.to_radians();
                    Some(Pulse {
                        period: 2.0 * PI,
                        on,
                        shift: 0.5 * on + notch - theta,
                        level: -depth,
                    })
                }
                SensorKind::Tachometer => {
                    let n = s.pulses_per_rev.unwrap_or(60);
                    if n == 0 || !notch.is_finite() {
                        return Err(invalid(
                            key("pulses_per_rev"),
                            format!("{who}: expected at least 1 pulse per revolution"),
                        ));
                    }
                    let period = 2.0 * PI / n as f64;
                    Some(Pulse {
                        period,
                        on: 0.5 * period,
                        shift: notch - theta,
                        level: 1.0,
                    })
                }
                _ => None,
            };
            let (bias, range) = match s.kind {
                SensorKind::Proximity | SensorKind::Keyphasor => (gap, range),
                SensorKind::Tachometer => (0.0, f64::INFINITY),
                _ => (0.0, range),
            };
            if let Some(sh) = loc.shaft
                && (!runout.is_empty() || pulse.is_some())
            {
                acq.shaft_used[sh] = true;
            }

            let chain = &chains[di];
            let ci = acq.channels.len();
            let within = per_device[di];
            per_device[di] += 1;
            let mux = match d.sampling {
                Sampling::Simultaneous => 0.0,
                Sampling::Multiplexed {
                    inter_channel_delay,
                } => inter_channel_delay * within as f64,
            };
            if mux >= 1.0 / d.sample_rate {
                return Err(invalid(
                    format!("daq.devices[{di}].sampling.inter_channel_delay"),
                    format!(
                        "device `{}`: {} channels {} s apart do not fit in one sample period \
                         ({} s)",
                        d.name,
                        within + 1,
                        mux / within as f64,
                        1.0 / d.sample_rate
                    ),
                ));
            }
            let scale_clock = 1.0 + d.clock_drift_ppm * 1e-6;
            let lsb = 2.0 * d.input_range / 2f64.powi(d.bits as i32);
            let half = 2f64.powi(d.bits as i32 - 1);
            let sensor_noise = Gauss::new(seed, noise::fnv1a(&[s.name.as_bytes(), b"sensor"]));
            let mut device_noise = Gauss::new(seed, noise::fnv1a(&[s.name.as_bytes(), b"device"]));
            let noisy = cfg.noise;
            let pink = (noisy && d.pink_noise_v_rms > 0.0)
                .then(|| Pink::new(d.pink_noise_v_rms, &mut device_noise));
            // a zero weight (a probe along an axis) reads nothing: the
            // DOF is left out of the state the channel watches
            let mut grad = [(0usize, 0.0f64); 5];
            let mut ngrad = 0;
            for &g in loc.grad.iter().filter(|g| g.1 != 0.0) {
                grad[ngrad] = g;
                ngrad += 1;
            }
            acq.channels.push(Channel {
                source: loc.source,
                grad,
                ngrad,
                shaft: loc.shaft,
                runout,
                pulse,
                bias,
                sens,
                range,
                sensor_sigma: if noisy {
                    density * (0.5 / dt).sqrt()
                } else {
                    0.0
                },
                clip_late: matches!(s.kind, SensorKind::Accelerometer | SensorKind::Velocity),
                resp,
                last_v: None,
                acc_q: 0.0,
                acc_x: 0.0,
                coupling: chain.coupling,
                aa: chain.aa.clone(),
                hist: [0.0; HIST],
                period: scale_clock / d.sample_rate,
                start: d.clock_offset + mux + chain.lead,
                next_k: 0,
                ready_at: 0,
                white: if noisy { d.noise_v_rms } else { 0.0 },
                pink,
                lsb,
                code_min: -half,
                code_max: half - 1.0,
                clipped: 0,
                spr: d.samples_per_read,
                fs: d.sample_rate,
                block: Vec::with_capacity(d.samples_per_read),
                volts: Vec::new(),
                block_first: 0,
                sensor_noise,
                device_noise,
            });
            acq.clocks.push((d.clock_offset, scale_clock));
            let (unit, scale, offset) = match s.kind {
                SensorKind::Proximity => {
                    let off = if d.coupling == Coupling::Dc {
                        -gap / sens
                    } else {
                        0.0
                    };
                    ("m", lsb / sens, off)
                }
                SensorKind::Accelerometer => ("m/s^2", lsb / sens, 0.0),
                SensorKind::Velocity => ("m/s", lsb / sens, 0.0),
                SensorKind::Keyphasor | SensorKind::Tachometer => ("V", lsb, 0.0),
            };
            acq.info.push(ChannelInfo {
                name: s.name.clone(),
                device: d.name.clone(),
                kind: s.kind,
                node: s.node,
                pedestal: loc.pedestal,
                shaft: loc.shaft.map(|i| model.shafts[i].clone()),
                angle_deg: s.angle_deg,
                mount: loc.mount,
                sensitivity: sens,
                gap_voltage: bias,
                unit,
                input_range: d.input_range,
                bits: d.bits,
                lsb,
                sample_rate: d.sample_rate,
                sample_delay: mux,
                coupling: d.coupling,
                filter: match resp_text {
                    Some(t) => format!("{t}; {}", chain.description),
                    None => chain.description.clone(),
                },
                filter_delay: 0.0,
                scale,
                offset,
                samples_per_read: d.samples_per_read,
            });
            if s.kind == SensorKind::Keyphasor
                && let Some(sh) = loc.shaft
            {
                acq.shaft_used[sh] = true;
                acq.keyphasors.push(Keyphasor {
                    channel: ci,
                    shaft: sh,
                    base: theta - notch,
                    next_rev: 0,
                    prev_t: None,
                    count: 0,
                    clock_offset: d.clock_offset,
                    clock_scale: scale_clock,
                });
            }
        }
        for ci in 0..acq.channels.len() {
            // group delay near DC of the low-pass parts: the sensor's mean
            // over the step and mounted resonance, the anti-alias stage
            // (high-passes, the AC coupling and the sensor's, excluded)
            let c = &acq.channels[ci];
            let f = 1e-4 * c.fs;
            let w = 2.0 * PI * f * dt;
            let mut h = (1.0, 0.0);
            if let AntiAliasState::Iir(s) = &c.aa {
                for b in s {
                    h = filter::cmul(h, b.response(w));
                }
            }
            for b in c.resp.iter().filter(|b| b.b[1] > 0.0) {
                h = filter::cmul(h, b.response(w));
            }
            let boxcar = if c.source == Source::Acceleration {
                0.5 * dt
            } else {
                0.0
            };
            acq.info[ci].filter_delay = -h.1.atan2(h.0) / (2.0 * PI * f) + boxcar;
        }
        let chains: Vec<Option<Vec<Biquad>>> = acq
            .channels
            .iter()
            .map(|c| matches!(c.aa, AntiAliasState::Iir(_)).then(|| c.chain()))
            .collect();
        acq.bank = IirBank::new(&chains);
        Ok(acq)
    }
}
